"""Where the demos agree: for each task's query sets, the spread of the demos' descriptors at each
query point (v = 1 - |mean of the demos' unit descriptors|^2, 0 where all are equal) against the
point's distance from the demo object (the median over demos of the distance to its cloud). Also
how far out the query points reach: the median and 90th percentile of that distance, and the share
of points outside the box in which training draws its uniform queries (the object's bounding box
grown by ``DataConfig.box_padding`` per side; here the demo cloud's axis-aligned one). Feeds
docs/evaluation.md, "How the demos make the target", and docs/model.md (`elndf_far`).

    .venv/bin/python benchmarks/demo_spread.py
    .venv/bin/python benchmarks/demo_spread.py --method lndf --tasks mug_rack
"""

from __future__ import annotations

import lndf  # noqa: F401, I001  first: pins the CPU code paths before numpy and torch load
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import tyro
from scipy.spatial import cKDTree

from lndf.tasks import FieldMethod, TaskName


@dataclass
class Args:
    """Print, per task and query set, how the demos' descriptor spread follows the distance from
    the demo object."""

    tasks: tuple[TaskName, ...] = ("mug_rack", "bowl_shelf", "bottle_shelf", "handle_grasp")
    """Tasks whose default demos are read."""
    method: FieldMethod = "elndf"
    """Descriptor method (its network encodes the demos)."""
    checkpoint: Path | None = None
    """The method's network (default: its shipped checkpoint)."""


def main(args: Args) -> None:
    import torch

    from lndf.geometry import transform_points
    from lndf.model import load_model
    from lndf.training import DataConfig
    from lndf.transfer import Transferer, load_task_demos

    torch.set_num_threads(2)
    model = load_model(args.checkpoint, kind=args.method)
    padding = DataConfig().box_padding
    print(f"{'task':13s} {'set':6s} {'mm from object: least-spread quarter':>38s} {'most-spread quarter':>20s} {'corr':>6s}"
          f" {'mm: median':>10s} {'p90':>5s} {'outside the training box':>24s}")
    for task in args.tasks:
        demos = load_task_demos(task)
        transferer = Transferer(task, demos, args.method, model)
        for kind, target in transferer.targets.items():
            spread = 1.0 - (target.astype(np.float64) ** 2).sum(-1)
            query_set = transferer.sets[kind]
            distances, outside = [], []
            for i, demo in enumerate(demos):
                if kind == "grasp":
                    points, cloud = transform_points(demo.T_world_tcp_grasp, query_set.points), demo.cloud_world
                else:  # the fixture's points against the cloud where the demo placed it
                    points = query_set.points_world
                    cloud = transform_points(transferer.demo_motions[i], demo.cloud_world)
                cloud = np.asarray(cloud)
                distances.append(cKDTree(cloud).query(points)[0])
                lo, hi = cloud.min(axis=0), cloud.max(axis=0)
                pad = padding * (hi - lo)
                outside.append(np.any((points < lo - pad) | (points > hi + pad), axis=1).mean())
            distance_mm = np.median(distances, axis=0) * 1000
            order = np.argsort(spread)
            quarter = len(order) // 4
            print(f"{task:13s} {kind:6s} {np.median(distance_mm[order[:quarter]]):38.1f} "
                  f"{np.median(distance_mm[order[-quarter:]]):20.1f} {np.corrcoef(spread, distance_mm)[0, 1]:+6.2f}"
                  f" {np.median(distances) * 1000:10.1f} {np.percentile(distances, 90) * 1000:5.1f}"
                  f" {np.mean(outside):24.2f}")


if __name__ == "__main__":
    main(tyro.cli(Args))
