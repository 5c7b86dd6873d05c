"""How the Geom baseline picks its demo: the rotation error of each demo's registration and of the
one Geom picks by ICP fitness, per trial of one Table I column. Feeds docs/evaluation.md, "The
baselines" (Geom on mugs).

    .venv/bin/python benchmarks/geom_registration.py --task mug_rack --test-class mug --trials 10

For each trial the test cloud is registered to every demo cloud (FPFH + RANSAC + point-to-plane
ICP, exactly as ``lndf.transfer._geom``) and each registration's rotation is compared with the
true one (procedural objects share a canonical frame, handle toward +x). Prints, per trial, the
demo Geom picks by ICP fitness, its rotation error, and how many of the demos' registrations
were right; then the fraction of trials where the pick was right against the fraction where any
demo was. For a rotationally symmetric test class (bowl, bottle) only the tilt of the axis counts.
"""

from __future__ import annotations

import lndf  # noqa: F401, I001  first: pins the CPU code paths before numpy and torch load
from dataclasses import dataclass

import numpy as np
import tyro

from lndf.tasks import Category, PoseKind, TaskName


@dataclass
class Args:
    """Check Geom's registrations and its pick of demo against the true rotation, per trial."""

    task: TaskName = "mug_rack"
    """Task of the column."""
    test_class: Category = "mug"
    """Test class of the column."""
    pose: PoseKind = "upright"
    """Pose kind."""
    trials: int = 10
    """Trials 0 to N-1 of the column."""
    seed: int = 0
    """Evaluation seed (the column's)."""
    right_deg: float = 20.0
    """A registration within this many degrees of the true rotation is right."""


def main(args: Args) -> None:

    from lndf.transfer import load_task_demos
    from lndf.evaluation import TrialSpec, sample_world
    from lndf.geometry import rotation_angle_deg
    from lndf.transfer import GeomConfig, prepare, register_to_demos

    symmetric = args.test_class in ("bowl", "bottle")
    demos = load_task_demos(args.task)
    cfg = GeomConfig()
    prepared = [prepare(d.cloud_world, cfg) for d in demos]

    def error_deg(R_found: np.ndarray, R_true: np.ndarray) -> float:
        if symmetric:
            return float(np.degrees(np.arccos(np.clip(R_found[:, 2] @ R_true[:, 2], -1.0, 1.0))))
        return rotation_angle_deg(R_found, R_true)

    picked_right, any_right, inliers = [], [], []
    print(f"{'trial':>5s} {'picked':>6s} {'err deg':>7s} {'fitness':>8s} {'inliers':>7s} {'right/demos':>11s}")
    for i in range(args.trials):
        world = sample_world(TrialSpec(args.task, "geom", args.pose, i, args.seed, test_class=args.test_class))
        try:
            cloud, T_world_test = world.cloud_world, world.pose.T_world_obj
            res = register_to_demos(cloud, prepared, GeomConfig(seed=world.method_seed))
        finally:
            world.scene.close()
        errs = [error_deg(T[:3, :3], d.T_world_obj_start[:3, :3] @ T_world_test[:3, :3].T)
                for d, T in zip(demos, res.transforms)]
        n_right = sum(e <= args.right_deg for e in errs)
        pick_err = errs[res.demo_index]
        picked_right.append(pick_err <= args.right_deg)
        any_right.append(n_right > 0)
        inliers.append(res.fitness * len(cloud))
        print(f"{i:5d} {res.demo_index:6d} {pick_err:7.1f} {res.fitness:8.5f} {inliers[-1]:7.0f} {n_right:5d}/{len(demos):<5d}")
    print(f"\npicked registration right (<= {args.right_deg:g} deg): {np.mean(picked_right):.2f} of {args.trials} trials; "
          f"some demo right: {np.mean(any_right):.2f}; median ICP inliers of the pick: {np.median(inliers):.0f}")


if __name__ == "__main__":
    main(tyro.cli(Args))
