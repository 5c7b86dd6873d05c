"""Small real-world-like mesh files, generated (deterministically) for the tests: the defects
that users' scans and artist-made models bring, each in a file format and unit they come in.

Every builder writes one file into ``folder`` and returns (path, facts): what a correct import
must find (``up``: the file's up axis, ``units``, ``height_m``: the object's height once upright
in metres, ``max_hausdorff_m``: how far the repaired surface may be from the file's, None where
no surface is added or moved), and, for
authoring a demo on it, ``rim_top_m`` (a container's rim height) or ``neck`` (centre and radius).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import trimesh

import lndf  # noqa: F401  (pins the CPU code paths before numpy work)
from lndf.objects._families import make_object

Z_TO_Y_UP = trimesh.transformations.rotation_matrix(-math.pi / 2, [1, 0, 0])
"""Turns a Z-up mesh into the Y-up convention (+z becomes +y)."""


def _cup(radius_m=0.04, height_m=0.09, wall_m=0.004, floor_m=0.006, sections=48) -> trimesh.Trimesh:
    profile = np.array([[0, 0], [radius_m, 0], [radius_m, height_m], [radius_m - wall_m, height_m],
                        [radius_m - wall_m, floor_m], [0, floor_m]])
    return trimesh.creation.revolve(profile, sections=sections)


def _write_obj_split_per_face(mesh: trimesh.Trimesh, path: Path, scale: float = 1.0) -> None:
    """An OBJ as texturing tools write it: every face has its own vertices and its own UVs and
    normals, so positions repeat along every seam (trimesh keeps them apart unless told to merge
    across texture coordinates)."""
    lines = ["# split per face, like a textured export"]
    rng = np.random.default_rng(3)
    for tri in mesh.triangles * scale:
        lines += [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in tri]
    for _ in range(len(mesh.faces)):
        lines += [f"vt {u:.6f} {v:.6f}" for u, v in rng.random((3, 2))]
    for n in mesh.face_normals:
        lines.append(f"vn {n[0]:.6f} {n[1]:.6f} {n[2]:.6f}")
    for i in range(len(mesh.faces)):
        a, b, c = 3 * i + 1, 3 * i + 2, 3 * i + 3
        lines.append(f"f {a}/{a}/{i + 1} {b}/{b}/{i + 1} {c}/{c}/{i + 1}")
    path.write_text("\n".join(lines) + "\n")


def _scan_like(mesh: trimesh.Trimesh, seed: int, noise_m=0.0003, dome_m=0.002) -> trimesh.Trimesh:
    """Noisy vertices and a base pushed up in the middle (not planar), as a scan's bottom is."""
    rng = np.random.default_rng(seed)
    m = mesh.copy()
    v = m.vertices.copy()
    r = np.linalg.norm(v[:, :2], axis=1)
    r_base = max(float(np.max(r[v[:, 2] < 1e-4])) if np.any(v[:, 2] < 1e-4) else 0.0, 1e-6)
    base = (v[:, 2] < 1e-4) & (r < r_base)
    v[base, 2] += dome_m * (1 - (r[base] / r_base) ** 2)
    v += rng.normal(0.0, noise_m, v.shape)
    m.vertices = v
    return m


def open_bottom_cup(folder: Path) -> tuple[Path, dict]:
    """A textured OBJ of a cup whose outer base was never modelled (open at the bottom), split per
    face along UV seams; metres, Z-up."""
    cup = _cup()
    base = (cup.face_normals[:, 2] < -0.99) & (cup.triangles_center[:, 2] < 1e-6)
    cup.update_faces(~base)
    cup.remove_unreferenced_vertices()
    path = folder / "open_bottom_cup.obj"
    _write_obj_split_per_face(cup, path)
    return path, {"up": "z", "units": "m", "height_m": 0.09, "max_hausdorff_m": 0.0065, "rim_top_m": 0.09}


def cm_y_up_mug(folder: Path, seed: int = 1_000_003) -> tuple[Path, dict]:
    """A scanned mug exported in centimetres, Y-up, with noise and a domed bottom (OBJ)."""
    mug = _scan_like(make_object("mug", seed).mesh, seed)
    height = float(mug.extents[2])
    top = float(mug.bounds[1, 2])
    mug.apply_transform(Z_TO_Y_UP)
    mug.apply_scale(100.0)
    path = folder / "mug_cm_yup.obj"
    mug.export(path)
    return path, {"up": "y", "units": "cm", "height_m": height, "max_hausdorff_m": None, "rim_top_m": top}


def two_part_bottle(folder: Path, seed: int = 1_000_007) -> tuple[Path, dict]:
    """A bottle and its screw cap as two parts of one glTF binary: the cap a shell open at the
    bottom, pushed over the neck; metres, Z-up (though glTF's convention is Y-up)."""
    obj = make_object("bottle", seed)
    neck = obj.landmarks["neck"]
    top = float(obj.mesh.bounds[1, 2])
    r_cap = float(neck["radius"]) + 0.003
    cap = trimesh.creation.cylinder(radius=r_cap, height=0.016, sections=40)
    cap.apply_translation([0, 0, top - 0.01 + 0.008])
    cap.update_faces(~((cap.face_normals[:, 2] < -0.99)))
    cap.remove_unreferenced_vertices()
    path = folder / "bottle_two_parts.glb"
    trimesh.Scene({"body": obj.mesh, "cap": cap}).export(path)
    c = np.asarray(neck["centre"], dtype=np.float64)
    # The union hides the neck's top under the cap (6 mm below its top): that much is not on the result.
    return path, {"up": "z", "units": "m", "height_m": top + 0.006, "max_hausdorff_m": 0.0065,
                  "neck": {"centre": c.tolist(), "radius": float(neck["radius"])}}


def duplicate_and_degenerate_faces(folder: Path, seed: int = 1_000_011) -> tuple[Path, dict]:
    """A bowl in millimetres (PLY) with repeated faces, faces with a repeated corner and
    zero-area slivers."""
    bowl = make_object("bowl", seed).mesh
    rng = np.random.default_rng(seed)
    v = bowl.vertices * 1000.0
    f = bowl.faces
    dup = f[rng.choice(len(f), 40, replace=False)]
    repeated = f[rng.choice(len(f), 10, replace=False)].copy()
    repeated[:, 2] = repeated[:, 1]
    # Slivers: a midpoint of an edge joined to the edge's ends (collinear, zero area).
    e = f[rng.choice(len(f), 10, replace=False)][:, :2]
    mids = (v[e[:, 0]] + v[e[:, 1]]) / 2
    mid_idx = np.arange(len(v), len(v) + len(mids))
    slivers = np.column_stack([e[:, 0], mid_idx, e[:, 1]])
    mesh = trimesh.Trimesh(np.vstack([v, mids]), np.vstack([f, dup, repeated, slivers]), process=False)
    path = folder / "bowl_mm_dup_faces.ply"
    mesh.export(path)
    return path, {"up": "z", "units": "mm", "height_m": float(bowl.extents[2]), "max_hausdorff_m": None,
                  "rim_top_m": float(bowl.bounds[1, 2])}


def scan_with_holes(folder: Path, seed: int = 1_000_013) -> tuple[Path, dict]:
    """A scanned bowl (binary STL, millimetres, Z-up): noisy, domed bottom, three holes where the
    scanner saw nothing, and a few stray triangles floating beside it."""
    bowl = _scan_like(make_object("bowl", seed).mesh, seed)
    rng = np.random.default_rng(seed)
    centres = bowl.triangles_center
    outer = np.flatnonzero((np.linalg.norm(centres[:, :2], axis=1) > 0.6 * bowl.extents[0] / 2)
                           & (centres[:, 2] > 0.2 * bowl.extents[2]) & (centres[:, 2] < 0.8 * bowl.extents[2]))
    keep = np.ones(len(bowl.faces), dtype=bool)
    for c in centres[rng.choice(outer, 3, replace=False)]:
        keep &= np.linalg.norm(centres - c, axis=1) > 0.006
    holed = bowl.copy()
    holed.update_faces(keep)
    holed.remove_unreferenced_vertices()
    junk = trimesh.Trimesh(rng.normal(0, 0.002, (6, 3)) + [0.15, 0.0, 0.02], [[0, 1, 2], [3, 4, 5]], process=False)
    scan = trimesh.util.concatenate([holed, junk])
    scan.apply_scale(1000.0)
    path = folder / "bowl_scan_holes.stl"
    scan.export(path)
    return path, {"up": "z", "units": "mm", "height_m": float(bowl.extents[2]), "max_hausdorff_m": 0.008,
                  "rim_top_m": float(bowl.bounds[1, 2]), "holes": int((~keep).sum())}


CORPUS = {
    "open_bottom_cup": open_bottom_cup,
    "cm_y_up_mug": cm_y_up_mug,
    "two_part_bottle": two_part_bottle,
    "duplicate_and_degenerate_faces": duplicate_and_degenerate_faces,
    "scan_with_holes": scan_with_holes,
}


def write_corpus(folder: Path) -> dict[str, tuple[Path, dict]]:
    folder.mkdir(parents=True, exist_ok=True)
    return {name: build(folder) for name, build in CORPUS.items()}


def use_coarse_coacd(monkeypatch, **params) -> None:
    """Decompose with coarser coacd ``params`` than the default (which takes minutes on a loaded
    2-core machine); the physics still runs on real hulls of the mesh."""
    from lndf.objects import _decompose as D

    original, coarse = D.decompose, D.CoacdParams(preprocess_mode="off", **params)
    monkeypatch.setattr(D, "decompose", lambda mesh, params=None, cache_dir=None: original(mesh, coarse, cache_dir))

