"""Objects and handles

Builds a few procedural objects of every category, attaches a handle to a plain bowl, saves
every mesh, and prints what a simulation needs to know about each: its size, its volume,
whether it is watertight, and how many convex hulls stand in for it in collision.

Procedural objects get exact convex pieces from their construction (fast); any other mesh, such
as the bowl with the attached handle, goes through coacd (tens of seconds, cached).

    .venv/bin/python examples/01_objects_and_handles.py
    .venv/bin/python examples/01_objects_and_handles.py --per-category 1 --no-coacd
    .venv/bin/python examples/01_objects_and_handles.py --handle.shape D --handle.azimuth-deg 90
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import field
from pathlib import Path
from typing import Literal

import lndf  # noqa: F401  (first: pins the CPU code paths before numpy loads)
import tyro

from lndf.objects import CATEGORIES, HandleSpec, attach_handle, collision_hulls, make_object, save_mesh


@dataclasses.dataclass
class Config:
    """Build procedural objects, attach a handle to a bowl, save the meshes and report them."""

    out: Path = Path("runs/examples/01")
    """Folder for the meshes (and the coacd cache)."""
    per_category: int = 3
    """Objects built per category (seeds 0, 1, ...)."""
    bowl_seed: int = 0
    """Seed of the plain bowl that gets a handle."""
    handle: HandleSpec = field(default_factory=HandleSpec)
    """The handle; sizes left unset scale with the bowl."""
    coacd: bool = True
    """Also decompose the handled bowl with coacd, as any mesh that is not procedural is."""
    fmt: Literal["obj", "stl", "ply", "glb"] = "obj"
    """Mesh file format."""


def describe(name: str, mesh, hulls: int | None, path: Path) -> str:
    ex_mm = mesh.extents * 1000
    hull_text = "-" if hulls is None else str(hulls)
    return (f"{name:<24} {ex_mm[0]:6.1f} x {ex_mm[1]:6.1f} x {ex_mm[2]:6.1f} mm  "
            f"{mesh.volume * 1e6:8.1f} cm^3  {'yes' if mesh.is_watertight else 'NO':>10}  {hull_text:>5}  {path.name}")


def main(cfg: Config) -> None:
    meshes = cfg.out / "meshes"
    print(f"{'object':<24} {'extents x, y, z':^30} {'volume':>13}  {'watertight':>10}  {'hulls':>5}  file")

    for category in CATEGORIES:
        for seed in range(cfg.per_category):
            obj = make_object(category, seed)  # the same (category, seed) always gives the same mesh
            hulls = collision_hulls(obj)  # exact convex pieces of the solid of revolution (+ handle)
            path = save_mesh(obj.mesh, meshes / f"{obj.object_id}.{cfg.fmt}")
            print(describe(obj.object_id, obj.mesh, len(hulls), path))

    # A handle on a bowl that was made without one: attach_handle works on any watertight,
    # Z-up mesh in metres (the axis is the vertical line through its bounding-box centre).
    bowl = make_object("bowl", cfg.bowl_seed)
    handled, handle = attach_handle(bowl.mesh, cfg.handle)
    path = save_mesh(handled, meshes / f"{bowl.object_id}+handle.{cfg.fmt}")
    hulls = None
    if cfg.coacd:
        t0 = time.perf_counter()
        hulls = len(collision_hulls(handled, cache_dir=cfg.out / "coacd-cache"))
        coacd_s = time.perf_counter() - t0
    print(describe(f"{bowl.object_id}+handle", handled, hulls, path))
    print(f"\nhandle on {bowl.object_id}: {handle.spec.shape}, at {handle.spec.azimuth_deg:.0f} deg azimuth, "
          f"span {handle.spec.span_m * 1000:.1f} mm, reach {handle.spec.reach_m * 1000:.1f} mm, "
          f"tube radius {handle.tube_radius_m * 1000:.1f} mm")
    print(f"finger hole: {handle.clearance_m * 1000:.1f} mm from the wall, {handle.opening_m * 1000:.1f} mm "
          f"along it (a Panda finger needs 20 mm)")
    if hulls is not None:
        print(f"coacd: {hulls} hulls in {coacd_s:.1f} s (cached under {cfg.out / 'coacd-cache'})")
    print(f"meshes: {meshes}")


if __name__ == "__main__":
    main(tyro.cli(Config))
