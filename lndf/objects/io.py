"""Reading, normalising, repairing and writing meshes.

User meshes arrive in centimetres or millimetres, Y-up or Z-up, in several parts, not quite
closed. ``import_mesh`` brings them into the canonical frame (metres, Z-up, centred on the
vertical axis through the bounding-box centre, base at z = 0) and says what it did.
"""

from __future__ import annotations

import math
import os
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
import trimesh

from lndf.errors import MeshError, ParameterError

READ_FORMATS = (".obj", ".stl", ".ply", ".glb", ".gltf", ".off")
WRITE_FORMATS = (".obj", ".stl", ".ply", ".glb")
UNIT_SCALES = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254}
_TYPICAL_SIZE_M = 0.15
"""Tabletop objects are a few centimetres to a metre; the unit guess aims near this."""

Units = Literal["auto", "m", "cm", "mm", "in"]
UpAxis = Literal["auto", "z", "y"]


@dataclass(frozen=True)
class ImportOptions:
    """How to bring a mesh file into the canonical frame."""

    units: Units = "auto"
    """Units of the file; "auto" guesses from its size (m, cm or mm)."""
    up: UpAxis = "auto"
    """The file's up axis; "auto" looks for the flat base and the axis of symmetry."""
    recentre: bool = True
    """Centre on the vertical axis through the bounding-box centre, base at z = 0."""
    normalize_extent_sum_m: float | None = None
    """Scale so the bounding-box extents sum to this (the reference used 0.5-0.55 m)."""
    repair: bool = True
    """Merge duplicate vertices, drop degenerate faces, fix winding, fill small holes."""

    def validate(self) -> None:
        if self.units not in ("auto", *UNIT_SCALES):
            raise ParameterError(f"units must be auto, m, cm, mm or in, got {self.units!r}")
        if self.up not in ("auto", "z", "y"):
            raise ParameterError(f"up must be auto, z or y, got {self.up!r}")
        s = self.normalize_extent_sum_m
        if s is not None and not (math.isfinite(s) and 0.01 <= s <= 5.0):
            raise ParameterError(f"normalize_extent_sum_m must be 0.01-5 m, got {s}")


@dataclass
class ImportReport:
    """What ``import_mesh`` found and did."""

    path: str
    parts: int
    units_guess: str
    units_used: str
    up_guess: str
    up_used: str
    scale: float
    """Total uniform scale applied (units x normalisation)."""
    repairs: list[str] = field(default_factory=list)
    components: int = 1
    watertight: bool = False
    extents_m: list[float] = field(default_factory=list)
    volume_m3: float | None = None

    def lines(self) -> list[str]:
        out = [
            f"file        {self.path}",
            f"parts       {self.parts}",
            f"units       {self.units_used} (guess: {self.units_guess})",
            f"up axis     {self.up_used} (guess: {self.up_guess})",
            f"scale       {self.scale:g}",
            f"extents     {' x '.join(f'{e * 100:.2f}' for e in self.extents_m)} cm",
            f"components  {self.components}",
            f"watertight  {'yes' if self.watertight else 'no'}",
        ]
        if self.volume_m3 is not None:
            out.append(f"volume      {self.volume_m3 * 1e6:.1f} cm^3")
        out.append("repairs     " + ("; ".join(self.repairs) if self.repairs else "none"))
        return out

    def to_json(self) -> dict:
        return asdict(self)


def _check_path(path: Path, formats: tuple[str, ...], verb: str) -> None:
    if path.suffix.lower() not in formats:
        raise MeshError(f"{path}: unsupported format {path.suffix or '(none)'!r}; {verb} {', '.join(formats)}")


def read_mesh_file(path: str | os.PathLike) -> tuple[trimesh.Trimesh, int]:
    """Load a mesh file as one Trimesh (scene parts merged with their transforms) and the
    number of parts it had. Raises ``MeshError`` naming the file for anything unusable."""
    path = Path(path)
    _check_path(path, READ_FORMATS, "readable formats are")
    if not path.is_file():
        raise MeshError(f"{path}: no such file")
    try:
        loaded = trimesh.load(str(path), process=False)
    except Exception as exc:  # trimesh raises many types for garbage input
        raise MeshError(f"{path}: not a readable {path.suffix} mesh ({type(exc).__name__}: {exc})") from None
    if isinstance(loaded, trimesh.Scene):
        geoms = [g for g in loaded.dump() if isinstance(g, trimesh.Trimesh) and len(g.faces)]
        parts = len(geoms)
        mesh = trimesh.util.concatenate(geoms) if geoms else trimesh.Trimesh()
    elif isinstance(loaded, trimesh.Trimesh):
        mesh, parts = loaded, 1
    else:
        raise MeshError(f"{path}: contains no triangle mesh (found {type(loaded).__name__})")
    if len(mesh.faces) == 0 or len(mesh.vertices) < 4:
        raise MeshError(f"{path}: the mesh is empty (no triangles)")
    if not np.all(np.isfinite(mesh.vertices)):
        raise MeshError(f"{path}: the mesh has NaN or infinite vertex coordinates")
    if np.min(mesh.extents) <= 0 or mesh.area <= 0:
        raise MeshError(f"{path}: the mesh is degenerate (flat or zero-area)")
    return mesh, parts


def guess_units(mesh: trimesh.Trimesh) -> str:
    """The unit among m / cm / mm that puts the largest extent nearest a tabletop size."""
    size = float(np.max(mesh.extents))
    candidates = {u: UNIT_SCALES[u] for u in ("m", "cm", "mm")}
    return min(candidates, key=lambda u: abs(math.log(size * candidates[u] / _TYPICAL_SIZE_M)))


def _base_area(mesh: trimesh.Trimesh, axis: int) -> float:
    """Area of faces facing down along ``axis`` that lie on the lowest 2 % of the mesh."""
    normals = mesh.face_normals[:, axis]
    low = mesh.bounds[0, axis] + 0.02 * mesh.extents[axis]
    centres = mesh.triangles_center[:, axis]
    return float(mesh.area_faces[(normals < -0.97) & (centres <= low)].sum())


def guess_up(mesh: trimesh.Trimesh, prefer_y: bool = False) -> str:
    """"z" or "y": the axis with the flat base; failing that, the one whose cross-section
    is roundest (equal extents across it)."""
    area = {"z": _base_area(mesh, 2), "y": _base_area(mesh, 1)}
    total = mesh.area
    if max(area.values()) > 0.01 * total and abs(area["z"] - area["y"]) > 0.2 * max(area.values()):
        return max(area, key=area.get)
    e = mesh.extents
    roundness = {"z": abs(e[0] - e[1]) / max(e[0], e[1]), "y": abs(e[0] - e[2]) / max(e[0], e[2])}
    if abs(roundness["z"] - roundness["y"]) > 0.05:
        return min(roundness, key=roundness.get)
    return "y" if prefer_y else "z"


def repair_mesh(mesh: trimesh.Trimesh) -> list[str]:
    """Repair in place what can be repaired; returns what was done."""
    done = []
    n_vertices = len(mesh.vertices)
    mesh.merge_vertices()
    if len(mesh.vertices) < n_vertices:
        done.append(f"merged {n_vertices - len(mesh.vertices)} duplicate vertices")
    n_faces = len(mesh.faces)
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.update_faces(mesh.unique_faces())
    if len(mesh.faces) < n_faces:
        done.append(f"removed {n_faces - len(mesh.faces)} degenerate or duplicate faces")
    mesh.remove_unreferenced_vertices()
    if not mesh.is_winding_consistent:
        trimesh.repair.fix_winding(mesh)
        done.append("made face winding consistent")
    if not mesh.is_watertight:
        boundary_before = len(trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1))
        trimesh.repair.fill_holes(mesh)
        boundary_after = len(trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1))
        if boundary_after < boundary_before:
            done.append(f"filled small holes ({boundary_before - boundary_after} open edges closed)")
    if mesh.is_watertight and mesh.volume < 0:
        mesh.invert()
        done.append("flipped inward-facing normals")
    return done


def import_mesh(path: str | os.PathLike, options: ImportOptions | None = None) -> tuple[trimesh.Trimesh, ImportReport]:
    """Read a mesh file and bring it into the canonical frame; see ``ImportOptions``."""
    options = options or ImportOptions()
    options.validate()
    path = Path(path)
    mesh, parts = read_mesh_file(path)
    report = ImportReport(path=str(path), parts=parts, units_guess=guess_units(mesh), units_used="",
                          up_guess=guess_up(mesh, prefer_y=path.suffix.lower() in (".glb", ".gltf")),
                          up_used="", scale=1.0)
    report.units_used = report.units_guess if options.units == "auto" else options.units
    report.up_used = report.up_guess if options.up == "auto" else options.up
    if options.repair:
        report.repairs += repair_mesh(mesh)
    if parts > 1 or mesh.body_count > 1:
        pieces = mesh.split(only_watertight=False)
        if len(pieces) > 1 and all(p.is_watertight for p in pieces):
            merged = trimesh.boolean.union(pieces, engine="manifold")
            report.repairs.append(f"merged {len(pieces)} overlapping parts into one solid")
            mesh = merged
    scale = UNIT_SCALES[report.units_used]
    if report.up_used == "y":
        mesh.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, [1, 0, 0]))
    if scale != 1.0:
        mesh.apply_scale(scale)
    if options.normalize_extent_sum_m is not None:
        extra = options.normalize_extent_sum_m / float(np.sum(mesh.extents))
        mesh.apply_scale(extra)
        scale *= extra
    if options.recentre:
        lo, hi = mesh.bounds
        mesh.apply_translation([-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]])
    report.scale = scale
    report.components = int(mesh.body_count)
    report.watertight = bool(mesh.is_watertight)
    report.extents_m = [round(float(e), 6) for e in mesh.extents]
    report.volume_m3 = float(mesh.volume) if mesh.is_watertight else None
    return mesh, report


def require_watertight(mesh: trimesh.Trimesh, name: str) -> None:
    if not mesh.is_watertight:
        raise MeshError(f"{name}: the mesh is not watertight after repair (it has open edges); "
                        "close it in a mesh editor, or export it as one closed solid")
    if not mesh.is_winding_consistent:
        raise MeshError(f"{name}: the mesh's faces are inconsistently oriented after repair")


def save_mesh(mesh: trimesh.Trimesh, path: str | os.PathLike) -> Path:
    """Write ``mesh`` atomically (temp file, then rename); the format follows the suffix."""
    path = Path(path)
    _check_path(path, WRITE_FORMATS, "writable formats are")
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=path.suffix)
    os.close(fd)
    try:
        mesh.export(tmp, file_type=path.suffix.lower().lstrip("."))
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
    return path
