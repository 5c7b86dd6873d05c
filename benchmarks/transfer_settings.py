"""What each transfer speed-up costs in success: grasp / place / overall success, steps and
seconds a pose of the same trials under several optimiser settings. Feeds docs/evaluation.md,
"Search failure or descriptor failure?" and "Per pose: starts, steps and query points", and
docs/model.md, "The descriptor design study" (the cache band table).

    .venv/bin/python benchmarks/transfer_settings.py --task mug_rack --test-class mug --pose upright --trials 8
    .venv/bin/python benchmarks/transfer_settings.py --task bowl_shelf --test-class bowl --pose upright \\
        --trials 20 --threads 1 --settings coarse_200_m10 coarse coarse8000_200_m10 coarse_200_m10_cos
    .venv/bin/python benchmarks/transfer_settings.py --method elndf --task mug_rack --test-class mug \\
        --settings method_default band_2cm band_4cm

The same trials (objects, poses, seeds) run under each setting. Medians over trials; one
process, ``--threads`` torch threads (default 1, as an eval worker).
"""

from __future__ import annotations

import json
import statistics
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import tyro

from lndf.tasks import Category, FieldMethod, PoseKind, TaskName

SETTINGS = {
    "reference": dict(n_init=20, iterations=500, tolerance=0.0, coarse_candidates=0, loop_points=0),
    "early_stop": dict(n_init=20, iterations=500, tolerance=1e-4, coarse_candidates=0),
    "coarse": dict(n_init=20, iterations=500, tolerance=1e-4, coarse_candidates=2000),
    "coarse_200": dict(n_init=20, iterations=200, tolerance=1e-4, coarse_candidates=2000),
    "coarse_100": dict(n_init=20, iterations=100, tolerance=1e-4, coarse_candidates=2000),
    "coarse_50": dict(n_init=20, iterations=50, tolerance=1e-4, coarse_candidates=2000),
    "coarse_200_m10": dict(n_init=10, iterations=200, tolerance=1e-4, coarse_candidates=2000),
    "coarse_200_m10_q500": dict(n_init=10, iterations=200, tolerance=1e-4, coarse_candidates=2000, loop_points=500),
    "coarse_200_m10_q300": dict(n_init=10, iterations=200, tolerance=1e-4, coarse_candidates=2000, loop_points=300),
    "coarse8000_200_m10": dict(n_init=10, iterations=200, tolerance=1e-4, coarse_candidates=8000),
    "coarse_200_m10_l1": dict(n_init=10, iterations=200, tolerance=1e-4, coarse_candidates=2000, energy="l1"),
    "coarse_200_m10_cos": dict(n_init=10, iterations=200, tolerance=1e-4, coarse_candidates=2000, energy="cos"),
    "method_default": dict(),
    "band_2cm": dict(cache_band_m=0.02),
    "band_4cm": dict(cache_band_m=0.04),
    "res_40": dict(cache_resolution=40),
    "res_32": dict(cache_resolution=32),
    "res_24": dict(cache_resolution=24),
    "res_24_pca_16": dict(cache_resolution=24, cache_components=16),
    "pca_16": dict(cache_components=16),
    "pca_32": dict(cache_components=32),
    "pca_48": dict(cache_components=48),
    "cos_pca_32": dict(energy="cos", cache_components=32),
    "iters_100": dict(iterations=100),
    "iters_150": dict(iterations=150),
    "iters_100_refine_300": dict(iterations=100, refine_points=300),
    "refine_10": dict(refine_iterations=10),
}
"""Each names every field it changes, so it means the same whatever the library's defaults;
``method_default``, the ``band_*`` and the ``res_*`` ones change the method's own settings
(``optimizer_config_for``): the bands evaluate the cached field only within that distance of
the cloud, the ``res_*`` ones sample it on a coarser grid (vertices a side; the default 56), the
``pca_*`` ones search on the cached descriptors' first principal components, ``*_refine_300``
refines on the true network with 300 of the query points."""


SettingName = Literal[tuple(SETTINGS)]  # type: ignore[valid-type]


@dataclass
class Args:
    """Run the same trials under several transfer optimiser settings and compare success and time."""

    task: TaskName = "mug_rack"
    """Task of the column."""
    test_class: Category = "mug"
    """Test class of the column."""
    pose: PoseKind = "upright"
    """Pose kind."""
    method: FieldMethod = "lndf"
    """Transfer method."""
    checkpoint: Path | None = None
    """The method's network (default: its shipped checkpoint)."""
    trials: int = 10
    """Trials per setting."""
    seed: int = 0
    """Evaluation seed."""
    split: Literal["test", "val"] = "test"
    """Objects from the class's test split, or "val" (train-split seeds training never sees: choose
    settings on these, never on the test split)."""
    settings: tuple[SettingName, ...] = tuple(SETTINGS)
    """Optimiser settings to run (names in ``SETTINGS``)."""
    threads: int = 1
    """Torch threads (1, as an eval worker)."""
    out: Path | None = None
    """Also append the rows as JSON lines to this file."""


def main(args: Args) -> None:

    from lndf.transfer import load_task_demos
    from lndf.evaluation import TrialSpec, run_trial
    from lndf.model import load_model
    from lndf.transfer import Transferer
    import torch

    torch.set_num_threads(args.threads)
    demos = load_task_demos(args.task)
    model = load_model(args.checkpoint, kind=args.method)
    rows = []
    print(f"{'setting':12s} {'grasp':>6s} {'place':>6s} {'overall':>7s} {'s/pose':>7s} {'steps':>6s}")
    for name in args.settings:
        tr = Transferer(args.task, demos, args.method, model, optimizer_overrides=SETTINGS[name])
        recs = []
        t0 = time.perf_counter()
        for i in range(args.trials):
            spec = TrialSpec(args.task, args.method, args.pose, i, args.seed, test_class=args.test_class, split=args.split)
            recs.append(run_trial(spec, tr))
        poses = [r[k] for r in recs for k in ("grasp", "place") if k in r and "seconds" in r[k]]
        row = {"setting": name, **SETTINGS[name], "task": args.task, "test_class": args.test_class, "pose": args.pose,
               "threads": args.threads, "trials": len(recs),
               "grasp": sum(r["grasp"]["success"] for r in recs) / len(recs),
               "place": sum(r.get("place", {}).get("success", False) for r in recs) / len(recs),
               "overall": sum(r["overall"] for r in recs) / len(recs),
               "median_s_per_pose": statistics.median(p["seconds"] for p in poses),
               "median_steps": statistics.median(p["steps"] for p in poses),
               "wall_s": round(time.perf_counter() - t0, 1)}
        rows.append(row)
        print(f"{name:12s} {row['grasp']:6.2f} {row['place']:6.2f} {row['overall']:7.2f} {row['median_s_per_pose']:7.2f} {row['median_steps']:6.0f}")
        if args.out:
            with open(args.out, "a") as fh:
                fh.write(json.dumps(row) + "\n")


if __name__ == "__main__":
    main(tyro.cli(Args))
