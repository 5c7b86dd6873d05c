"""How the L-NDF grid cube covers real-size objects: surface and landmarks outside the cube, and
the voxel edge, per extent setting. Feeds docs/model.md, "The grid extent".

    nice -n 10 .venv/bin/python benchmarks/measure_extent.py --samples-per-category 20

For camera clouds of train-split objects (random pose, scale 0.8-1.2): the fraction of the
object's surface (and of grasp-relevant landmark points) that falls outside the grid cube, and
the voxel edge, for fixed half extents and for the adaptive extent (margin x cloud radius).
"""

from __future__ import annotations

import lndf  # noqa: F401, I001  first: pins the CPU code paths before numpy and torch load
from dataclasses import dataclass

import numpy as np
import trimesh
import tyro

from lndf.geometry import make_T, random_rotation, transform_points
from lndf.objects import make_object
from lndf.tasks import TRAIN_CATEGORIES
from lndf.training import camera_cloud
from lndf.training import landmark_points


@dataclass
class Args:
    """Measure how much of each object falls outside the L-NDF grid cube, per extent setting."""

    samples_per_category: int = 20
    """Camera clouds per training category."""
    resolution: int = 32
    """Grid vertices a side, for the voxel edge."""


def main(args: Args) -> None:
    rng = np.random.default_rng(0)
    fixed = (0.055, 0.10, 0.15, 0.20)
    margin = 1.1
    print(f"{'category':<8} {'setting':<14} {'surface out %':>13} {'landmark out %':>14} {'voxel mm':>9}")
    for cat in TRAIN_CATEGORIES:
        rows: dict[str, list] = {}
        for i in range(args.samples_per_category):
            obj = make_object(cat, int(rng.integers(900_000)))
            s = rng.uniform(0.8, 1.2)
            mesh = obj.mesh.copy()
            mesh.apply_scale(s)
            T = make_T(random_rotation(rng), [0, 0, 0.15])
            cloud = camera_cloud(mesh, T, int(rng.integers(2**31)))
            centre = cloud.mean(0)
            surf = transform_points(T, trimesh.sample.sample_surface(mesh, 5000, seed=i)[0]) - centre
            kind = "neck" if cat == "bottle" else "rim"
            lms = [landmark_points(obj, kind, 64) * s]
            if cat == "mug":
                lms.append(landmark_points(obj, "handle", 64) * s)
            lm = transform_points(T, np.concatenate(lms)) - centre
            radius = np.linalg.norm(cloud - centre, axis=1).max()
            settings = {f"fixed {h:.3f} m": h for h in fixed}
            settings[f"adaptive x{margin}"] = margin * radius
            for name, h in settings.items():
                out_s = (np.abs(surf).max(1) > h).mean()
                out_l = (np.abs(lm).max(1) > h).mean()
                rows.setdefault(name, []).append((out_s, out_l, 2 * h / args.resolution * 1000))
        for name, vals in rows.items():
            v = np.array(vals)
            print(f"{cat:<8} {name:<14} {100 * v[:, 0].mean():13.1f} {100 * v[:, 1].mean():14.1f} "
                  f"{v[:, 2].mean():6.1f} ({v[:, 2].min():.1f}-{v[:, 2].max():.1f})")


if __name__ == "__main__":
    main(tyro.cli(Args))
