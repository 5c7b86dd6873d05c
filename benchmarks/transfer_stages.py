"""Where a transferred pose's time goes: the median seconds a pose of each stage of the pose
optimiser (``PoseResult.stage_seconds``: encoding the observed cloud, sampling the cached
field, the coarse start, the main loop, the network refinement) over the grasps and placements
of a few trials. Feeds docs/model.md, "The descriptor design study" (what is left of a pose's
time).

    .venv/bin/python benchmarks/transfer_stages.py --method elndf --split val --trials 4 --threads 2
    .venv/bin/python benchmarks/transfer_stages.py --task bowl_shelf --test-class bowl --optimizer refine_iterations=10

Objects from the validation split by default; one process, ``--threads`` torch threads.
"""

from __future__ import annotations

import lndf  # noqa: F401, I001  first: pins the CPU code paths before numpy and torch load
import statistics
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import torch
import tyro

from lndf.evaluation import TrialSpec, sample_world
from lndf.model import load_model
from lndf.tasks import Category, FieldMethod, PoseKind, TaskName, get_task
from lndf.transfer import PoseOptimizerConfig, Transferer, load_task_demos


@dataclass
class Args:
    """Time each stage of the pose optimiser on the grasps and placements of a few trials."""

    task: TaskName = "mug_rack"
    """Task of the column."""
    test_class: Category = "mug"
    """Test class of the column."""
    pose: PoseKind = "upright"
    """Pose kind."""
    method: FieldMethod = "elndf"
    """Transfer method (a descriptor field)."""
    checkpoint: Path | None = None
    """The method's network (default: its shipped checkpoint)."""
    trials: int = 4
    """Trials (each a grasp and, where the task has one, a placement)."""
    seed: int = 0
    """Evaluation seed."""
    split: Literal["test", "val"] = "val"
    """Objects from the class's "val" split (train-split seeds training never sees) or "test"."""
    threads: int = 2
    """Torch threads."""
    optimizer: tuple[str, ...] = ()
    """Optimiser settings over the method's own, FIELD=VALUE (as ``lndf eval --optimizer``)."""


def main(args: Args) -> None:
    torch.set_num_threads(args.threads)
    overrides = PoseOptimizerConfig.parse_overrides(args.optimizer)
    transferer = Transferer(args.task, load_task_demos(args.task), args.method,
                            load_model(args.checkpoint, kind=args.method), optimizer_overrides=overrides)
    poses = []
    for trial in range(args.trials):
        world = sample_world(TrialSpec(args.task, args.method, args.pose, trial, args.seed,
                                       test_class=args.test_class, split=args.split))
        try:
            poses.append(transferer.grasp(world.cloud_world, seed=world.method_seed))
            if get_task(args.task).has_place:
                poses.append(transferer.place(world.cloud_world, seed=world.method_seed + 1))
        finally:
            world.scene.close()
    total = statistics.median(p.seconds for p in poses)
    print(f"{args.task} / {args.test_class} / {args.pose}, {args.method}, {len(poses)} poses, {args.threads} threads")
    print(f"{'stage':8s} {'median s':>9s} {'share':>6s}")
    for stage in poses[0].stage_seconds:
        seconds = statistics.median(p.stage_seconds[stage] for p in poses)
        print(f"{stage:8s} {seconds:9.3f} {seconds / total:6.0%}")
    print(f"{'pose':8s} {total:9.3f}")


if __name__ == "__main__":
    main(tyro.cli(Args))
