"""Convex decomposition for collision: coacd for any mesh (cached on disk, in worker processes),
and an exact, millisecond decomposition for our procedural solids of revolution.

MuJoCo collides convex geoms; a mug must stay hollow, so its collision model is a set of
convex hulls whose union is the mug (its cavity left empty).
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Literal, Sequence

import coacd
import numpy as np
import shapely
import trimesh
from scipy.spatial import ConvexHull
from shapely.geometry import box
from tqdm import tqdm

from lndf.errors import GeometryError, MeshError
from lndf.objects._handles import tube_mesh

_CACHE_FORMAT = 1


def default_cache_dir() -> Path:
    """``$LNDF_CACHE_DIR/coacd`` or ``~/.cache/lndf/coacd``."""
    root = os.environ.get("LNDF_CACHE_DIR") or os.path.join(os.path.expanduser("~"), ".cache", "lndf")
    return Path(root) / "coacd"


@dataclass(frozen=True)
class CoacdParams:
    """coacd settings. The defaults keep a mug's cavity open (hulls hug the walls)."""

    threshold: float = 0.05
    """Concavity threshold: lower gives more, tighter hulls (0.01-1)."""
    max_convex_hull: int = -1
    """Cap on the number of hulls (-1: no cap)."""
    preprocess_mode: Literal["auto", "on", "off"] = "auto"
    """Manifold pre-processing: "auto" repairs non-manifold input, "off" keeps the exact surface."""
    resolution: int = 2000
    """Sampling resolution of the concavity metric."""
    mcts_iterations: int = 100
    mcts_nodes: int = 15
    max_ch_vertex: int = 64
    """Vertices per hull after decimation."""
    decimate: bool = False
    seed: int = 0

    def validate(self) -> None:
        if not 0.001 <= self.threshold <= 1.0:
            raise GeometryError(f"coacd threshold must be in [0.001, 1], got {self.threshold}")


def mesh_hash(mesh: trimesh.Trimesh) -> str:
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(mesh.vertices, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(mesh.faces, dtype=np.int64).tobytes())
    return h.hexdigest()


def cache_key(mesh: trimesh.Trimesh, params: CoacdParams) -> str:
    blob = json.dumps({"mesh": mesh_hash(mesh), "params": asdict(params), "coacd": coacd.__version__ if hasattr(coacd, "__version__") else "1", "format": _CACHE_FORMAT}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:32]


def _save_hulls(path: Path, hulls: Sequence[trimesh.Trimesh]) -> None:
    arrays = {}
    for i, hull in enumerate(hulls):
        arrays[f"v{i}"] = hull.vertices
        arrays[f"f{i}"] = hull.faces
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".npz.tmp")
    os.close(fd)
    try:
        with open(tmp, "wb") as f:
            np.savez_compressed(f, count=len(hulls), **arrays)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def _load_hulls(path: Path) -> list[trimesh.Trimesh]:
    with np.load(path) as data:
        return [trimesh.Trimesh(data[f"v{i}"], data[f"f{i}"], process=False) for i in range(int(data["count"]))]


def _run_coacd(vertices: np.ndarray, faces: np.ndarray, params: CoacdParams) -> list[tuple[np.ndarray, np.ndarray]]:
    coacd.set_log_level("error")
    kwargs = asdict(params)
    parts = coacd.run_coacd(coacd.Mesh(vertices, faces), **kwargs)
    return [(np.asarray(v, dtype=np.float64), np.asarray(f, dtype=np.int64)) for v, f in parts]


def decompose(mesh: trimesh.Trimesh, params: CoacdParams | None = None, cache_dir: Path | None = None) -> list[trimesh.Trimesh]:
    """coacd decomposition of ``mesh`` into convex hulls, cached by mesh content and params."""
    params = params or CoacdParams()
    params.validate()
    if len(mesh.faces) == 0:
        raise MeshError("cannot decompose an empty mesh")
    cache_dir = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    path = cache_dir / f"{cache_key(mesh, params)}.npz"
    if path.exists():
        try:
            return _load_hulls(path)
        except Exception:
            path.unlink(missing_ok=True)  # a corrupt cache entry is recomputed
    parts = _run_coacd(mesh.vertices, mesh.faces, params)
    hulls = [trimesh.Trimesh(v, f, process=False).convex_hull for v, f in parts]
    _save_hulls(path, hulls)
    return hulls


def _decompose_job(args):
    vertices, faces, params, cache_dir = args
    return decompose(trimesh.Trimesh(vertices, faces, process=False), params, cache_dir)


def decompose_many(meshes: Sequence[trimesh.Trimesh], params: CoacdParams | None = None, workers: int = 2,
                   cache_dir: Path | None = None, progress: bool = True) -> list[list[trimesh.Trimesh]]:
    """Decompose several meshes in worker processes (coacd holds the GIL)."""
    params = params or CoacdParams()
    jobs = [(m.vertices, m.faces, params, cache_dir) for m in meshes]
    if workers <= 1 or len(jobs) <= 1:
        return [_decompose_job(j) for j in tqdm(jobs, desc="coacd", disable=not progress)]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        return list(tqdm(pool.map(_decompose_job, jobs), total=len(jobs), desc="coacd", disable=not progress))


# ----------------------------------------------------------------------------------------
# Exact decomposition of solids of revolution (+ handle tubes)


def _bands(polygon, tol_m: float) -> list[np.ndarray]:
    """Split a profile polygon into convex (r, z) quadrilaterals by horizontal cuts, then
    merge vertically stacked ones while the merged piece stays within ``tol_m`` of convex."""
    simple = polygon.simplify(tol_m, preserve_topology=True)
    zs = np.unique(np.round(np.asarray(simple.exterior.coords)[:, 1], 9))
    pieces: list[list[np.ndarray]] = []
    for z0, z1 in zip(zs[:-1], zs[1:]):
        # An opening by 20 um drops the slivers a cut leaves where an edge runs (almost) along
        # it: a floor edge on the cut would otherwise make a wall band reach the axis, and its
        # revolved hull would fill the cavity.
        band = shapely.intersection(simple, box(-1.0, z0, 10.0, z1)).buffer(-2e-5, join_style="mitre").buffer(
            2e-5, join_style="mitre")
        for g in getattr(band, "geoms", [band]):
            if g.geom_type != "Polygon" or g.area < 1e-12:
                continue
            pieces.append([np.asarray(g.exterior.coords)[:-1]])
    # Greedy merge of touching pieces while the union of the *original* pieces in a group stays
    # within tol_m of its convex hull (comparing against accumulated hulls would let the error
    # creep up a wall, one thin band at a time, until a hull fills the cavity).
    groups = [shapely.Polygon(p[0]) for p in pieces]
    merged = True
    while merged:
        merged = False
        for i in range(len(groups)):
            for j in range(i + 1, len(groups)):
                a, b = groups[i], groups[j]
                if not a.intersects(b):
                    continue
                u = shapely.union(a, b)
                if u.geom_type != "Polygon":
                    continue
                if u.convex_hull.exterior.hausdorff_distance(u.exterior) <= tol_m:
                    groups[i] = u
                    groups.pop(j)
                    merged = True
                    break
            if merged:
                break
    return [np.asarray(g.convex_hull.exterior.coords)[:-1] for g in groups]


def _arc_count(radius_m: float, span_rad: float, tol_m: float) -> int:
    """Points on an arc so that its chords stay within ``tol_m`` of the true arc."""
    if radius_m <= tol_m:
        return 2
    step = 2.0 * np.arccos(1.0 - tol_m / radius_m)
    return int(np.ceil(span_rad / step)) + 1


def _revolve_piece(rz: np.ndarray, tol_m: float) -> list[np.ndarray]:
    """Point sets whose convex hulls approximate the revolution of a convex (r, z) piece.

    A piece on the axis revolves into one convex solid. An annular piece is cut into angular
    sectors fine enough that each sector's hull fills the concave inner side by <= ``tol_m``.
    Arcs are sampled so chords stay within ``tol_m / 3`` of the surface.
    """
    r_min, r_max = rz[:, 0].min(), rz[:, 0].max()
    on_axis = rz[rz[:, 0] < 1e-9, 1]
    if len(on_axis) >= 2 and np.ptp(on_axis) > 1e-6:  # an edge along the axis: revolve whole
        phi = np.linspace(0, 2 * np.pi, max(_arc_count(r_max, 2 * np.pi, tol_m / 3) - 1, 12), endpoint=False)
        return [np.concatenate([np.column_stack([r * np.cos(phi), r * np.sin(phi), np.full_like(phi, z)]) for r, z in rz])]
    sector = 2.0 * np.arccos(1.0 - min(tol_m / max(r_min, 1e-9), 1.0))
    count = int(np.clip(np.ceil(2 * np.pi / sector), 8, 96))
    edges = np.linspace(0, 2 * np.pi, count + 1)
    n_arc = _arc_count(r_max, edges[1], tol_m / 3)
    out = []
    for a0, a1 in zip(edges[:-1], edges[1:]):
        phi = np.linspace(a0, a1, n_arc)
        out.append(np.concatenate([np.column_stack([r * np.cos(phi), r * np.sin(phi), np.full_like(phi, z)]) for r, z in rz]))
    return out


def revolved_convex_parts(obj, tol_m: float = 6e-4) -> list[trimesh.Trimesh]:
    """Convex hulls covering a procedural object (profile solid + handle tube) to within
    about ``tol_m``; the cavity stays open. Milliseconds instead of coacd's seconds."""
    point_sets: list[np.ndarray] = []
    for piece in _bands(obj.profile.polygon, tol_m):
        point_sets += _revolve_piece(piece, tol_m)
    if obj.handle is not None:
        point_sets += _tube_point_sets(obj.handle)
    hulls = [_hull(p) for p in point_sets]
    return [h for h in hulls if h.volume > 1e-12]


def _tube_point_sets(handle) -> list[np.ndarray]:
    line = handle.embedded_line
    ring_count = len(line)
    tube = tube_mesh(line, handle.tube_radius_m)
    rings = tube.vertices[:-2].reshape(ring_count, -1, 3)
    step = 2
    out = []
    for i in range(0, ring_count - 1, step):
        j = min(i + step, ring_count - 1)
        out.append(rings[i : j + 1].reshape(-1, 3))
    return out


def handle_hulls(handle) -> list[trimesh.Trimesh]:
    """Convex hulls covering a ``HandleGeometry``'s tube (consecutive rings), as for the
    handles of procedural objects: a handle attached to a procedural object keeps the exact
    decomposition instead of a coacd run on the union (minutes on a loaded machine)."""
    hulls = [_hull(p) for p in _tube_point_sets(handle)]
    return [h for h in hulls if h.volume > 1e-12]


def _hull(points: np.ndarray) -> trimesh.Trimesh:
    """Convex hull as a closed, outward-facing triangle mesh (qhull, triangulated output)."""
    points = np.unique(np.round(points, 7), axis=0)
    qh = ConvexHull(points, qhull_options="Qt")
    faces = qh.simplices.copy()
    # Orient each triangle along its facet's outward normal.
    normals = np.cross(points[faces[:, 1]] - points[faces[:, 0]], points[faces[:, 2]] - points[faces[:, 0]])
    flip = np.einsum("ij,ij->i", normals, qh.equations[:, :3]) < 0
    faces[flip] = faces[flip][:, ::-1]
    mesh = trimesh.Trimesh(points, faces, process=False)
    mesh.remove_unreferenced_vertices()
    return mesh


def collision_hulls(obj_or_mesh, params: CoacdParams | None = None, cache_dir: Path | None = None) -> list[trimesh.Trimesh]:
    """Convex hulls for collision: exact for a ``ProceduralObject``, coacd for any mesh."""
    if hasattr(obj_or_mesh, "profile"):
        return revolved_convex_parts(obj_or_mesh)
    return decompose(obj_or_mesh, params, cache_dir)
