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

import numpy as np
import pymeshfix
import trimesh
from scipy.spatial import cKDTree

from lndf.errors import MeshError, ParameterError
from lndf.objects._formats import READ_FORMATS, WRITE_FORMATS, Units, UpAxis

UNIT_SCALES = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254}
_TYPICAL_SIZE_M = 0.15
"""Tabletop objects are a few centimetres to a metre; the unit guess aims near this."""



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
    up_reason: str = ""
    """Why the up axis guess is what it is (or that ``--up`` gave it)."""
    hausdorff_m: float | None = None
    """Symmetric Hausdorff distance between the file's surface and the repaired one (sampled;
    None when the repair did not move or add surface)."""
    components: int = 1
    watertight: bool = False
    extents_m: list[float] = field(default_factory=list)
    volume_m3: float | None = None

    def lines(self) -> list[str]:
        out = [
            f"file        {self.path}",
            f"parts       {self.parts}",
            f"units       {self.units_used} (guess: {self.units_guess})",
            f"up axis     {self.up_used} (guess: {self.up_guess}; {self.up_reason})",
            f"scale       {self.scale:g}",
            f"extents     {' x '.join(f'{e * 100:.2f}' for e in self.extents_m)} cm",
            f"components  {self.components}",
            f"watertight  {'yes' if self.watertight else 'no'}",
        ]
        if self.volume_m3 is not None:
            out.append(f"volume      {self.volume_m3 * 1e6:.1f} cm^3")
        out.append("repairs     " + ("; ".join(self.repairs) if self.repairs else "none"))
        if self.hausdorff_m is not None:
            out.append(f"hausdorff   {self.hausdorff_m * 1000:.2f} mm between the file's surface and the repaired one")
        return out

    def summary(self) -> str:
        """One line: units, up axis and why, what the repair did."""
        up = f"up {self.up_used}: " + ("given" if self.up_used != self.up_guess else self.up_reason)
        repair = "; ".join(self.repairs) if self.repairs else "no repair needed"
        if self.hausdorff_m is not None:
            repair += f" (surface within {self.hausdorff_m * 1000:.1f} mm of the file's)"
        return f"{self.units_used}, {up}; {repair}"

    def to_json(self) -> dict:
        return asdict(self)


def _check_path(path: Path, formats: tuple[str, ...], verb: str) -> None:
    if path.suffix.lower() not in formats:
        raise MeshError(f"{path}: unsupported format {path.suffix or '(none)'!r}; {verb} {', '.join(formats)}")


def check_writable_path(path: str | os.PathLike) -> None:
    """Raise ``MeshError`` naming ``path`` if ``save_mesh`` cannot write its format (check
    before the work that makes the mesh)."""
    _check_path(Path(path), WRITE_FORMATS, "writable formats are")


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
        raise MeshError(f"{path}: the mesh is empty (no triangles), not an object")
    if not np.all(np.isfinite(mesh.vertices)):
        raise MeshError(f"{path}: the mesh has NaN or infinite vertex coordinates")
    if mesh.area <= 0:
        raise MeshError(f"{path}: the mesh is degenerate (all its triangles have zero area), not an object")
    thickness, size = _thickness(mesh)
    if thickness <= 1e-3 * size:
        raise MeshError(f"{path}: the mesh is a flat sheet ({size:g} file units across, no thickness), not an object")
    return mesh, parts


def _thickness(mesh: trimesh.Trimesh) -> tuple[float, float]:
    """(smallest, largest) extent of the vertices along their principal axes."""
    v = mesh.vertices[np.unique(mesh.faces)] - mesh.vertices[np.unique(mesh.faces)].mean(axis=0)
    _, _, axes = np.linalg.svd(v[:: max(1, len(v) // 20000)], full_matrices=False)
    spans = np.ptp(v @ axes.T, axis=0)
    return float(spans.min()), float(spans.max())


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


_AXES = {"z": 2, "y": 1}
_SYMMETRY_ANGLES_DEG = (45.0, 90.0, 135.0, 250.0)
"""Turns about a candidate axis that map a solid of revolution onto itself; 180 degrees is left
out, since it also maps a cylinder lying on its side onto itself."""


def _axis_centre(points_2d: np.ndarray, heights: np.ndarray) -> np.ndarray:
    """Where a vertical axis pierces the cross-sections: circle fits to height slices, taking
    the median centre of the three slices that are the most circular (a handle or a spout makes
    a slice less circular, and would pull its centre, as it pulls a bounding box's)."""
    fits = []
    edges = np.quantile(heights, np.linspace(0.0, 1.0, 13))
    for lo, hi in zip(edges[:-1], edges[1:]):
        p = points_2d[(heights >= lo) & (heights <= hi)]
        if len(p) < 20:
            continue
        A = np.column_stack([p, np.ones(len(p))])
        sol, *_ = np.linalg.lstsq(A, (p ** 2).sum(axis=1), rcond=None)
        centre = sol[:2] / 2
        r = np.linalg.norm(p - centre, axis=1)
        # Inner and outer walls are two circles about one centre: score each point against the
        # nearer of the slice's radius quartiles.
        q1, q3 = np.quantile(r, [0.25, 0.75])
        misfit = float(np.median(np.minimum(np.abs(r - q1), np.abs(r - q3)))) / max(float(np.median(r)), 1e-12)
        fits.append((misfit, centre))
    if not fits:
        return np.median(points_2d, axis=0)
    fits.sort(key=lambda f: f[0])
    return np.median([c for _, c in fits[:3]], axis=0)


def rotation_residual(mesh: trimesh.Trimesh, axis: int, samples: int = 20000, queries: int = 2000) -> float:
    """How far the surface is from being a solid of revolution about ``axis`` (0, 1, 2): the
    median distance, as a fraction of the largest extent, from surface points turned about the
    axis (through the fitted centre) to the unturned surface, averaged over a few angles. Small
    (under 1 %) for a mug, bowl or bottle about its up axis, handle or not, noisy base or not;
    several per cent about any other axis. Deterministic (fixed sampling seed)."""
    points, _ = trimesh.sample.sample_surface(mesh, samples, seed=0)
    points = np.asarray(points, dtype=np.float64)
    others = [i for i in range(3) if i != axis]
    centre = _axis_centre(points[:, others], points[:, axis])
    tree = cKDTree(points)
    q = points[:: max(1, samples // queries)]
    rel = q[:, others] - centre
    size = float(np.max(mesh.extents))
    out = []
    for angle in np.radians(_SYMMETRY_ANGLES_DEG):
        c, s_ = math.cos(angle), math.sin(angle)
        turned = q.copy()
        turned[:, others[0]] = centre[0] + c * rel[:, 0] - s_ * rel[:, 1]
        turned[:, others[1]] = centre[1] + s_ * rel[:, 0] + c * rel[:, 1]
        out.append(float(np.median(tree.query(turned)[0])) / size)
    return float(np.mean(out))


def guess_up(mesh: trimesh.Trimesh, prefer_y: bool = False) -> str:
    """"z" or "y"; ``explain_up`` also says why."""
    return explain_up(mesh, prefer_y)[0]


def explain_up(mesh: trimesh.Trimesh, prefer_y: bool = False) -> tuple[str, str]:
    """The file's up axis ("z" or "y") and why, in words.

    First choice: the axis the object is round about (``rotation_residual``; tabletop
    containers are solids of revolution, give or take a handle), when one axis is clearly
    rounder than the other: that holds on scans with noisy or domed bottoms and on mugs whose
    handle makes the extents misleading. Failing that: the axis with the larger flat base;
    then the axis across which the extents are equal; then the format's convention (glTF is
    Y-up, the others Z-up by default)."""
    residual = {name: rotation_residual(mesh, i) for name, i in _AXES.items()}
    best, other = sorted(residual, key=residual.get)
    ratio = residual[best] / max(residual[other], 1e-12)
    why_round = (f"round about {best} (turned about it, the surface is off by {residual[best] * 100:.1f} % "
                 f"of its size; about {other}, {residual[other] * 100:.1f} %)")
    if residual[best] < 0.03 and ratio < 0.6:
        return best, why_round
    area = {"z": _base_area(mesh, 2), "y": _base_area(mesh, 1)}
    total = mesh.area
    if max(area.values()) > 0.01 * total and abs(area["z"] - area["y"]) > 0.2 * max(area.values()):
        axis = max(area, key=area.get)
        return axis, f"flat base facing -{axis} ({area[axis] / total * 100:.0f} % of the surface)"
    if residual[best] < 0.05 and ratio < 0.85:
        return best, "roughly " + why_round
    e = mesh.extents
    roundness = {"z": abs(e[0] - e[1]) / max(e[0], e[1]), "y": abs(e[0] - e[2]) / max(e[0], e[2])}
    if abs(roundness["z"] - roundness["y"]) > 0.05:
        axis = min(roundness, key=roundness.get)
        return axis, f"equal extents across {axis} (neither round nor with a flat base)"
    axis = "y" if prefer_y else "z"
    return axis, f"no clear sign: the format's convention ({axis.upper()}-up); pass --up to say"


def _open_edges(mesh: trimesh.Trimesh) -> int:
    return len(trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1))


def _close_component(part: trimesh.Trimesh, done: list[str]) -> trimesh.Trimesh | None:
    """One connected piece made watertight: trimesh's winding fix and small-hole filling, then
    MeshFix (pymeshfix: fills any hole, removes self-intersections) if it is still open.
    None if it cannot be closed (a sheet with nothing to enclose)."""
    if not part.is_winding_consistent:
        trimesh.repair.fix_winding(part)
    if not part.is_watertight:
        trimesh.repair.fill_holes(part)
    if part.is_watertight:
        return part

    open_edges = _open_edges(part)

    def meshfix(full: bool) -> trimesh.Trimesh | None:
        try:
            fixer = pymeshfix.MeshFix(np.asarray(part.vertices, dtype=np.float64),
                                      np.asarray(part.faces, dtype=np.int32))
            if full:  # also removes self-intersections; seconds on a noisy scan, so only when needed
                fixer.repair(joincomp=False, remove_smallest_components=True)
            else:
                fixer.fill_holes()
            points, faces = np.asarray(fixer.points, dtype=np.float64), np.asarray(fixer.faces, dtype=np.int64)
        except Exception:  # MeshFix gives up on some inputs with its own error types: not closable
            return None
        if faces.ndim != 2 or len(faces) == 0:
            return None
        out = trimesh.Trimesh(points, faces, process=False)
        if len(out.faces) < 4 or not out.is_watertight or not out.is_winding_consistent or out.area < 0.5 * part.area:
            return None
        return out

    fixed = meshfix(full=False)
    if fixed is not None:
        done.append(f"filled holes ({open_edges} open edges) with MeshFix")
        return fixed
    fixed = meshfix(full=True)
    if fixed is None:
        return None
    done.append(f"rebuilt the surface with MeshFix ({open_edges} open edges closed, self-intersections removed)")
    return fixed


def _hausdorff(a: trimesh.Trimesh, b: trimesh.Trimesh, samples: int = 1500) -> float:
    """Symmetric Hausdorff distance between two surfaces, from ``samples`` points on each
    (fixed seed) to the other surface."""
    pa, _ = trimesh.sample.sample_surface(a, samples, seed=1)
    pb, _ = trimesh.sample.sample_surface(b, samples, seed=2)
    d_ab = trimesh.proximity.closest_point(b, pa)[1]
    d_ba = trimesh.proximity.closest_point(a, pb)[1]
    return float(max(np.max(d_ab), np.max(d_ba)))


def repair_mesh(mesh: trimesh.Trimesh) -> tuple[trimesh.Trimesh, list[str], float | None]:
    """Make ``mesh`` one watertight, consistently wound, outward-facing solid, as close to the
    input as the holes allow. Returns (repaired mesh, what was done, Hausdorff distance in file
    units between the input surface and the result, None if no surface was moved or added).

    Steps: merge duplicated vertices, including those a textured file splits along UV seams and
    normal creases; drop degenerate and duplicate faces; per connected piece, fix the winding
    and close holes (trimesh's small-hole filling, then MeshFix); drop loose pieces that cannot
    be closed (sheets, stray triangles) if the rest can; flip inside-out pieces; union pieces
    that overlap (manifold3d). Separate closed pieces that do not touch (a cap over a neck) stay
    one rigid object. Raises ``MeshError`` only if nothing closed is left."""
    done: list[str] = []
    original = mesh.copy()
    n_vertices = len(mesh.vertices)
    mesh = mesh.copy()
    mesh.merge_vertices(merge_tex=True, merge_norm=True)
    if len(mesh.vertices) < n_vertices:
        done.append(f"merged {n_vertices - len(mesh.vertices)} duplicate vertices")
    n_faces = len(mesh.faces)
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.update_faces(mesh.unique_faces())
    # Slivers: three corners on one line, up to the file's precision (a float32 file's midpoint).
    edges = np.linalg.norm(mesh.triangles - np.roll(mesh.triangles, 1, axis=1), axis=2).max(axis=1)
    heights = 2 * mesh.area_faces / np.maximum(edges, 1e-300)
    mesh.update_faces(heights > 1e-5 * float(np.max(mesh.extents)))
    if len(mesh.faces) < n_faces:
        done.append(f"removed {n_faces - len(mesh.faces)} degenerate or duplicate faces")
    mesh.remove_unreferenced_vertices()
    if len(mesh.faces) == 0:
        raise MeshError("every face is degenerate: not an object")
    moved = False
    if mesh.is_watertight:
        if not mesh.is_winding_consistent:
            trimesh.repair.fix_winding(mesh)
            done.append("made face winding consistent")
        pieces = mesh.split(only_watertight=False) if mesh.body_count > 1 else [mesh]
    else:
        pieces = []
        raw_pieces = mesh.split(only_watertight=False)
        total_area = float(mesh.area)
        dropped = 0
        for k, piece in enumerate(sorted(raw_pieces, key=lambda p: -p.area)):
            was_open = not piece.is_watertight
            if k > 0 and was_open and piece.area < 0.01 * total_area:
                dropped += 1  # a stray fragment (scanner noise), not worth closing
                continue
            winding = piece.is_winding_consistent
            open_edges = _open_edges(piece)
            steps: list[str] = []
            closed = _close_component(piece, steps)
            if closed is None:
                dropped += 1
                continue
            if was_open:
                moved = True
                if not steps:
                    steps.append(f"filled small holes ({open_edges} open edges closed)")
            if not winding:
                steps.insert(0, "made face winding consistent")
            done += steps
            pieces.append(closed)
        if not pieces:
            raise MeshError("no part of the mesh encloses a volume (open sheets only): not an object")
        if dropped:
            kept_area = sum(p.area for p in pieces)
            done.append(f"dropped {dropped} loose open piece(s) that enclose nothing "
                        f"({(1 - min(kept_area, total_area) / total_area) * 100:.1f} % of the surface)")
            moved = True
    fixed, cavities = [], 0
    for i, piece in enumerate(pieces):
        if piece.volume < 0:
            # An inward-facing shell inside another piece is a cavity (a hollow solid), not a mistake.
            point = piece.vertices[:1]
            if any(j != i and other.volume > 0 and other.contains(point).all() for j, other in enumerate(pieces)):
                cavities += 1
            else:
                piece.invert()
                done.append("flipped inward-facing normals")
        fixed.append(piece)
    if len(fixed) > 1 and cavities:
        mesh = trimesh.util.concatenate(fixed)
    elif len(fixed) > 1:
        try:
            merged = trimesh.boolean.union(fixed, engine="manifold")
            merged.merge_vertices()
        except Exception:  # manifold3d refuses what it does not take as a manifold: keep the parts
            merged = trimesh.Trimesh()
        if len(merged.faces) and merged.is_watertight and merged.volume > 0:
            if merged.body_count < len(fixed):
                done.append(f"merged {len(fixed)} overlapping parts into one solid" if merged.body_count == 1 else
                            f"merged {len(fixed)} parts into {merged.body_count} solids")
            if merged.body_count > 1:
                done.append(f"kept {merged.body_count} separate closed parts as one rigid object")
            mesh = merged
        else:
            mesh = trimesh.util.concatenate(fixed)
            done.append(f"kept {len(fixed)} closed parts as one rigid object (their union did not come out closed)")
    else:
        mesh = fixed[0]
    if not mesh.is_watertight:
        raise MeshError("the mesh could not be closed into a solid (MeshFix left open edges): not an object")
    hausdorff = _hausdorff(original, mesh) if moved else None
    return mesh, done, hausdorff


def import_mesh(path: str | os.PathLike, options: ImportOptions | None = None) -> tuple[trimesh.Trimesh, ImportReport]:
    """Read a mesh file and bring it into the canonical frame; see ``ImportOptions``. Anything
    that can be made a closed object is (``repair_mesh``); only a file that is not an object
    (no faces, a point set, a flat sheet, open sheets only) raises ``MeshError``, in one line."""
    options = options or ImportOptions()
    options.validate()
    path = Path(path)
    mesh, parts = read_mesh_file(path)
    if options.repair:
        try:
            mesh, repairs, hausdorff = repair_mesh(mesh)
        except MeshError as exc:
            raise MeshError(f"{path}: {exc}") from None
    else:
        repairs, hausdorff = [], None
    up_guess, up_reason = explain_up(mesh, prefer_y=path.suffix.lower() in (".glb", ".gltf"))
    report = ImportReport(path=str(path), parts=parts, units_guess=guess_units(mesh), units_used="",
                          up_guess=up_guess, up_used="", scale=1.0, up_reason=up_reason)
    report.units_used = report.units_guess if options.units == "auto" else options.units
    report.up_used = report.up_guess if options.up == "auto" else options.up
    if options.up != "auto":
        report.up_reason = f"given (--up {options.up}); the guess was {up_guess}: {up_reason}"
    report.repairs += repairs
    scale = UNIT_SCALES[report.units_used]
    report.hausdorff_m = None if hausdorff is None else hausdorff * scale
    if report.up_used == "y":
        mesh.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, [1, 0, 0]))
    if scale != 1.0:
        mesh.apply_scale(scale)
    if options.normalize_extent_sum_m is not None:
        extra = options.normalize_extent_sum_m / float(np.sum(mesh.extents))
        mesh.apply_scale(extra)
        scale *= extra
        if report.hausdorff_m is not None:
            report.hausdorff_m *= extra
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
    """Refuse a mesh that is still open (only possible when imported with ``repair=False``)."""
    if not mesh.is_watertight:
        raise MeshError(f"{name}: the mesh is not watertight (it has open edges); import it with repair on")
    if not mesh.is_winding_consistent:
        raise MeshError(f"{name}: the mesh's faces are inconsistently oriented after repair")


def save_mesh(mesh: trimesh.Trimesh, path: str | os.PathLike) -> Path:
    """Write ``mesh`` atomically (temp file, then rename); the format follows the suffix."""
    path = Path(path)
    check_writable_path(path)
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
