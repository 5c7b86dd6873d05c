"""Solids of revolution from a 2-D (r, z) profile.

A profile is a shapely polygon in the half-plane r >= 0 that touches the axis r = 0 along one
contiguous run. Revolving it about +z gives a watertight mesh, and "is this 3-D point inside?"
is answered exactly by a 2-D point-in-polygon test on (sqrt(x^2 + y^2), z).
"""

from __future__ import annotations

import numpy as np
import shapely
import shapely.affinity
import trimesh
from shapely.geometry import LineString, Polygon, box
from shapely.geometry.polygon import orient

from lndf.errors import GeometryError

_BIG = 10.0  # metres; larger than any object we build


def mirrored(section_right: Polygon) -> Polygon:
    """Full axial section (both sides of the axis) from its r >= 0 half."""
    coords = np.asarray(section_right.exterior.coords)
    left = Polygon(np.column_stack([-coords[:, 0], coords[:, 1]]))
    return shapely.union(section_right, left).buffer(0)


def right_half(section: Polygon) -> Polygon:
    """Clip a full axial section to r >= 0."""
    half = shapely.intersection(section, box(0.0, -_BIG, _BIG, _BIG))
    if half.geom_type != "Polygon":
        raise GeometryError(f"profile split into {half.geom_type}; expected one polygon")
    return half


def smooth_section(section: Polygon, round_convex_m: float, round_concave_m: float) -> Polygon:
    """Round convex corners (opening) and fill concave corners (closing) of a full section.

    Works on the full (mirrored) section so that the points on the axis are left alone.
    """
    out = section
    if round_concave_m > 0:
        out = out.buffer(round_concave_m, quad_segs=6).buffer(-round_concave_m, quad_segs=6)
    if round_convex_m > 0:
        out = out.buffer(-round_convex_m, quad_segs=6).buffer(round_convex_m, quad_segs=6)
    if out.geom_type != "Polygon" or out.is_empty:
        raise GeometryError("profile rounding removed part of the shape; walls too thin")
    return out


class RevolvedProfile:
    """A solid of revolution about +z, defined by its (r, z) profile polygon (metres)."""

    def __init__(self, polygon_rz: Polygon, simplify_tol_m: float = 1.5e-4):
        poly = polygon_rz.simplify(simplify_tol_m, preserve_topology=True)
        # Rounding can lift the lowest point by a few micrometres: put the base exactly at z = 0.
        poly = shapely.affinity.translate(poly, yoff=-poly.bounds[1])
        poly = orient(poly, sign=1.0)
        if not poly.is_valid or poly.is_empty or poly.geom_type != "Polygon":
            raise GeometryError("profile polygon is not a single valid polygon")
        if len(poly.interiors) > 0:
            raise GeometryError("profile polygon has holes (a sealed internal void)")
        r_min = poly.bounds[0]
        if r_min < -1e-12 or r_min > 1e-12:
            raise GeometryError("profile must touch the axis r = 0 and stay in r >= 0")
        self.polygon = poly
        shapely.prepare(self.polygon)
        self._boundary = poly.exterior

    # -- geometry -------------------------------------------------------------------------
    def linestring(self) -> np.ndarray:
        """Open (r, z) polyline from axis to axis, the part of the boundary off the axis."""
        ring = np.asarray(self.polygon.exterior.coords)[:-1]
        on_axis = np.abs(ring[:, 0]) < 1e-12
        n = len(ring)
        leave = [i for i in range(n) if on_axis[i] and not on_axis[(i + 1) % n]]
        arrive = [i for i in range(n) if not on_axis[i] and on_axis[(i + 1) % n]]
        if len(leave) != 1 or len(arrive) != 1:
            raise GeometryError("profile must touch the axis along exactly one run")
        start, end = leave[0], (arrive[0] + 1) % n
        idx = [(start + k) % n for k in range((end - start) % n + 1)]
        line = ring[idx].copy()
        line[0, 0] = 0.0
        line[-1, 0] = 0.0
        return line

    def mesh(self, sections: int = 72) -> trimesh.Trimesh:
        """Watertight triangle mesh of the revolved solid, outward normals."""
        mesh = trimesh.creation.revolve(self.linestring(), sections=sections)
        mesh.merge_vertices()
        if mesh.volume < 0:
            mesh.invert()
        if not mesh.is_watertight or not mesh.is_winding_consistent:
            raise GeometryError("revolved profile is not watertight")
        return mesh

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Exact inside test for (N, 3) points in the object frame."""
        points = np.asarray(points, dtype=np.float64)
        r = np.hypot(points[:, 0], points[:, 1])
        return shapely.contains_xy(self.polygon, r, points[:, 2])

    # -- queries used to build handles and landmarks --------------------------------------
    def height(self) -> float:
        return float(self.polygon.bounds[3])

    def max_radius(self) -> float:
        return float(self.polygon.bounds[2])

    def crossings_along(self, origin_rz: np.ndarray, direction_rz: np.ndarray, length_m: float):
        """Distances along a 2-D ray at which it crosses the profile boundary, sorted."""
        origin_rz = np.asarray(origin_rz, dtype=np.float64)
        direction_rz = np.asarray(direction_rz, dtype=np.float64)
        direction_rz = direction_rz / np.linalg.norm(direction_rz)
        seg = LineString([origin_rz, origin_rz + length_m * direction_rz])
        hit = shapely.intersection(seg, self._boundary)
        pts = [p for g in getattr(hit, "geoms", [hit]) if not g.is_empty for p in np.asarray(g.coords)]
        d = sorted({round(float(np.dot(np.asarray(p) - origin_rz, direction_rz)), 12) for p in pts})
        return np.asarray(d)

    def outer_radius_at(self, z: float) -> float:
        """Largest r at which the horizontal line at height ``z`` meets the solid."""
        d = self.crossings_along(np.array([_BIG, z]), np.array([-1.0, 0.0]), _BIG)
        if len(d) == 0:
            raise GeometryError(f"the profile has no wall at height z = {z:.4f} m")
        return float(_BIG - d[0])

    def distance_to_boundary(self, rz: np.ndarray) -> np.ndarray:
        """Unsigned distance of (N, 2) profile-plane points to the profile boundary."""
        rz = np.asarray(rz, dtype=np.float64)
        return shapely.distance(self._boundary, shapely.points(rz[:, 0], rz[:, 1]))
