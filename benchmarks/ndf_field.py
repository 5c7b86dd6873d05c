"""Seconds a pose and true-network energy of NDF's optimiser with the network at every step
against a cached descriptor grid. Feeds docs/evaluation.md, "Per pose: starts, steps and query
points" (the **NDF** paragraph).

    .venv/bin/python benchmarks/ndf_field.py --trials 2

The reference (the network at every step) and cached grids (as L-NDF's default) run on the same
Table I trial clouds, interleaved so machine load hits each setting alike. Per setting: median
seconds per pose, and the median of the best pose's energy on the true network (lower is
better), so a faster field is only taken if it finds poses that are as good.
"""

from __future__ import annotations

import lndf  # noqa: F401, I001  first: pins the CPU code paths before numpy and torch load
import statistics
from dataclasses import dataclass
from typing import Literal

import numpy as np
import tyro

from lndf.tasks import Category, PoseKind, TaskName

SETTINGS = {
    "network": {"field": "network"},
    "cached_32": {"field": "cached", "cache_resolution": 32},
    "cached_40": {"field": "cached", "cache_resolution": 40},
    "cached_48": {"field": "cached", "cache_resolution": 48},
}


@dataclass
class Args:
    """Compare NDF's network-at-every-step field with cached descriptor grids on Table I trials."""

    task: TaskName = "mug_rack"
    """Task of the column."""
    test_class: Category = "mug"
    """Test class of the column."""
    pose: PoseKind = "upright"
    """Pose kind."""
    trials: int = 4
    """Trials (each transfers a grasp and, where the task has one, a placement)."""
    threads: int = 1
    """Torch threads (1, as an eval worker)."""
    settings: tuple[Literal["network", "cached_32", "cached_40", "cached_48"], ...] = (
        "network", "cached_32", "cached_40", "cached_48")
    """Fields to compare: the network, or a cached grid of 32, 40 or 48 vertices a side."""


def main(args: Args) -> None:
    import torch

    from lndf.transfer import load_task_demos
    from lndf.evaluation import TrialSpec, sample_world
    from lndf.model import load_model
    from lndf.transfer._optimizer import _energies
    from lndf.transfer import Transferer

    torch.set_num_threads(args.threads)
    demos = load_task_demos(args.task)
    model = load_model(kind="ndf")
    transferers = {name: Transferer(args.task, demos, "ndf", model, optimizer_overrides=SETTINGS[name])
                   for name in args.settings}
    any_tr = next(iter(transferers.values()))
    seconds: dict[str, list[float]] = {n: [] for n in args.settings}
    energy: dict[str, list[float]] = {n: [] for n in args.settings}
    for trial in range(args.trials):
        world = sample_world(TrialSpec(args.task, "ndf", args.pose, trial, 0, test_class=args.test_class))
        world.scene.close()
        cloud = world.cloud_world
        with torch.no_grad():
            latent = model.encode(torch.as_tensor(cloud[np.random.default_rng(0).choice(len(cloud), 1500)],
                                                  dtype=torch.float32)[None])
        for kind in any_tr.sets:
            q = any_tr.sets[kind].points
            target = torch.as_tensor(any_tr.targets[kind], dtype=torch.float32)
            for name, tr in transferers.items():
                pred = getattr(tr, kind)(cloud, seed=world.method_seed)
                X = q @ pred.T_world_query[:3, :3].T + pred.T_world_query[:3, 3]
                with torch.no_grad():
                    desc = model.query(latent, torch.as_tensor(X, dtype=torch.float32)[None]).descriptors
                e = float(_energies(desc, target, "l1"))
                seconds[name].append(pred.seconds)
                energy[name].append(e)
                print(f"trial {trial} {kind:5s} {name:10s} {pred.seconds:7.2f} s  energy {e:.4f}  steps {pred.iterations}",
                      flush=True)
    print(f"\n{'setting':12s} {'s/pose':>8s} {'energy':>8s}   (medians of {len(next(iter(seconds.values())))} poses, "
          f"threads={args.threads}, true-network L1 energy of the best pose)")
    for name in args.settings:
        print(f"{name:12s} {statistics.median(seconds[name]):8.2f} {statistics.median(energy[name]):8.4f}")


if __name__ == "__main__":
    main(tyro.cli(Args))
