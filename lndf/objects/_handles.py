"""Handles: a tube swept along a loop whose two ends are embedded in an object's outer wall.

The handle lies in the vertical half-plane at a chosen azimuth about the object's axis. In that
plane, with coordinates (v = distance from the axis, z = height), the loop leaves the wall at
A (lower) and B (upper) perpendicular to the chord AB, bulges out by ``reach`` and returns. Each
end continues straight into the wall to mid-wall depth, so the tube's flat end caps sit inside
the solid wall: never floating, never piercing the cavity. The union is made by manifold3d.

Walls are queried through a small interface with two implementations: exact for our solids of
revolution (``ProfileWall``) and ray casts for any watertight mesh (``MeshWall``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Literal

import numpy as np
import trimesh

from lndf.errors import GeometryError, MeshError, ParameterError
from lndf.objects._profile import RevolvedProfile

HandleShape = Literal["round", "D", "angled"]

MIN_CLEARANCE_M = 0.02
"""Smallest inner gap of the loop: a Panda finger (about 2 cm wide) must pass through."""

_TUBE_SEGMENTS = 24
_CURVE_SAMPLES = 48


@dataclass(frozen=True)
class HandleSpec:
    """Parameters of a handle. ``None`` means "scale with the object" (see ``resolve``)."""

    height_frac: float | None = None
    """Height of the handle's centre as a fraction of the object's height (0-1); default
    0.5, moved up or down if the handle does not fit there."""
    azimuth_deg: float = 0.0
    """Direction of the handle around the vertical axis; 0 is +x (the canonical frame)."""
    span_m: float | None = None
    """Vertical distance between the two ends on the wall."""
    reach_m: float | None = None
    """How far the loop's centre line bulges out from the chord between the two ends."""
    tube_radius_m: float | None = None
    """Radius of the handle's circular cross-section."""
    shape: HandleShape = "round"
    """round: elliptic loop; D: squarer loop; angled: the loop leans out at the top."""
    tilt: float = 0.35
    """For ``angled``: how much more the upper half reaches out than the lower (0-0.8)."""

    def resolve(self, object_height_m: float, wall_span_m: float) -> "HandleSpec":
        """Fill unset sizes from the object's height and the usable wall height."""
        h = object_height_m
        tube = self.tube_radius_m if self.tube_radius_m is not None else float(np.clip(0.055 * h, 0.004, 0.008))
        span = self.span_m
        if span is None:
            span = float(np.clip(0.55 * h, MIN_CLEARANCE_M + 2 * tube + 0.004, 0.10))
            span = min(span, wall_span_m)
        reach = self.reach_m
        if reach is None:
            reach = max(MIN_CLEARANCE_M + tube + 0.006, 0.45 * span)
        frac = 0.5 if self.height_frac is None else self.height_frac
        return HandleSpec(frac, self.azimuth_deg, span, reach, tube, self.shape, self.tilt)

    def validate(self) -> None:
        if self.height_frac is not None and not 0.0 < self.height_frac < 1.0:
            raise ParameterError(f"handle height_frac must be in (0, 1), got {self.height_frac}")
        if self.shape not in ("round", "D", "angled"):
            raise ParameterError(f"handle shape must be round, D or angled, got {self.shape!r}")
        if not 0.0 <= self.tilt <= 0.8:
            raise ParameterError(f"handle tilt must be in [0, 0.8], got {self.tilt}")
        for name in ("span_m", "reach_m", "tube_radius_m"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0):
                raise ParameterError(f"handle {name} must be a positive number of metres, got {value}")
        if self.tube_radius_m is not None and not 0.002 <= self.tube_radius_m <= 0.02:
            raise ParameterError(f"handle tube_radius_m must be 0.002-0.02 m, got {self.tube_radius_m}")


# ----------------------------------------------------------------------------------------
# Walls


class _Wall:
    """The body as seen in the handle's half-plane (v, z)."""

    height: float
    z_min: float

    def outer_v(self, z: float) -> float:
        raise NotImplementedError

    def crossings(self, origin_vz: np.ndarray, direction_vz: np.ndarray, length_m: float) -> np.ndarray:
        raise NotImplementedError

    def distance(self, points_vz: np.ndarray) -> np.ndarray:
        """Distance from plane points (outside the body) to the body's surface."""
        raise NotImplementedError

    def inside(self, points_vz: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def to_world(self, points_vz: np.ndarray) -> np.ndarray:
        raise NotImplementedError


class ProfileWall(_Wall):
    """Exact wall queries on a solid of revolution (our procedural bodies)."""

    def __init__(self, profile: RevolvedProfile, azimuth_rad: float):
        self.profile = profile
        self.height = profile.height()
        self.z_min = float(profile.polygon.bounds[1])
        self.dir_xy = np.array([math.cos(azimuth_rad), math.sin(azimuth_rad)])

    def outer_v(self, z: float) -> float:
        return self.profile.outer_radius_at(z)

    def crossings(self, origin_vz, direction_vz, length_m):
        return self.profile.crossings_along(origin_vz, direction_vz, length_m)

    def distance(self, points_vz):
        return self.profile.distance_to_boundary(points_vz)

    def inside(self, points_vz):
        return self.profile.contains(self.to_world(points_vz))

    def to_world(self, points_vz):
        points_vz = np.asarray(points_vz, dtype=np.float64)
        return np.column_stack([points_vz[:, 0] * self.dir_xy[0], points_vz[:, 0] * self.dir_xy[1], points_vz[:, 1]])


class MeshWall(_Wall):
    """Wall queries on any watertight mesh by ray casting; the axis is vertical through the
    centre of the mesh's bounding box."""

    def __init__(self, mesh: trimesh.Trimesh, azimuth_rad: float):
        if not mesh.is_watertight:
            raise MeshError("the mesh is not watertight; a handle needs a closed outer wall")
        self.mesh = mesh
        lo, hi = mesh.bounds
        self.centre_xy = (lo[:2] + hi[:2]) / 2.0
        self.z_min = float(lo[2])
        self.height = float(hi[2] - lo[2])
        self.far = float(np.linalg.norm(hi - lo)) * 2.0 + 0.1
        self.dir_xy = np.array([math.cos(azimuth_rad), math.sin(azimuth_rad)])

    def to_world(self, points_vz):
        points_vz = np.asarray(points_vz, dtype=np.float64)
        xy = self.centre_xy + points_vz[:, :1] * self.dir_xy
        return np.column_stack([xy, points_vz[:, 1]])

    def _direction_world(self, direction_vz):
        d = np.array([direction_vz[0] * self.dir_xy[0], direction_vz[0] * self.dir_xy[1], direction_vz[1]])
        return d / np.linalg.norm(d)

    def crossings(self, origin_vz, direction_vz, length_m):
        origin = self.to_world(np.asarray(origin_vz, dtype=np.float64)[None])[0]
        direction = self._direction_world(direction_vz)
        locations, _, _ = self.mesh.ray.intersects_location([origin], [direction], multiple_hits=True)
        if len(locations) == 0:
            return np.zeros(0)
        d = (locations - origin) @ direction
        d = np.unique(np.round(d[(d >= -1e-9) & (d <= length_m)], 9))
        return d

    def outer_v(self, z):
        d = self.crossings(np.array([self.far, z]), np.array([-1.0, 0.0]), 2 * self.far)
        if len(d) == 0:
            raise GeometryError(f"the mesh has no wall at height z = {z:.4f} m in that direction")
        return float(self.far - d[0])

    def distance(self, points_vz):
        _, dist, _ = trimesh.proximity.closest_point(self.mesh, self.to_world(points_vz))
        return dist

    def inside(self, points_vz):
        return self.mesh.contains(self.to_world(points_vz))


# ----------------------------------------------------------------------------------------
# Geometry of the loop and the tube


def _loop_curve(a_vz: np.ndarray, b_vz: np.ndarray, spec: HandleSpec) -> tuple[np.ndarray, np.ndarray]:
    """Centre line from A to B in the plane and the outward unit normal ``m`` of the chord."""
    chord = b_vz - a_vz
    c = chord / np.linalg.norm(chord)
    m = np.array([c[1], -c[0]])
    if m[0] < 0:
        m = -m
    theta = np.linspace(-math.pi / 2, math.pi / 2, _CURVE_SAMPLES)
    exponent = {"round": 2.0, "D": 3.2, "angled": 3.0}[spec.shape]
    bulge = np.abs(np.cos(theta)) ** (2.0 / exponent)
    if spec.shape == "angled":
        bulge = bulge * (1.0 + spec.tilt * np.sin(theta))
        bulge /= bulge.max()
    along = (1.0 + np.sin(theta)) / 2.0
    curve = a_vz + along[:, None] * chord + (spec.reach_m * bulge)[:, None] * m
    curve[0], curve[-1] = a_vz, b_vz
    return curve, m


def _resample(polyline: np.ndarray, n: int) -> np.ndarray:
    seg = np.linalg.norm(np.diff(polyline, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    targets = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(targets, s, polyline[:, k]) for k in range(polyline.shape[1])])


def tube_mesh(centre_line: np.ndarray, radius_m: float, segments: int = _TUBE_SEGMENTS) -> trimesh.Trimesh:
    """Watertight tube of circular cross-section swept along a 3-D polyline, flat end caps.

    Rings lie across the bisector of neighbouring segments and are carried along by parallel
    transport, so the tube does not twist. Bends must be gentle relative to the radius.
    """
    p = np.asarray(centre_line, dtype=np.float64)
    n = len(p)
    seg = np.diff(p, axis=0)
    seg /= np.linalg.norm(seg, axis=1, keepdims=True)
    tangents = np.empty_like(p)
    tangents[0], tangents[-1] = seg[0], seg[-1]
    tangents[1:-1] = seg[:-1] + seg[1:]
    tangents /= np.linalg.norm(tangents, axis=1, keepdims=True)
    helper = np.array([0.0, 0.0, 1.0]) if abs(tangents[0, 2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    normal = np.cross(tangents[0], helper)
    normal /= np.linalg.norm(normal)
    angles = np.linspace(0.0, 2 * math.pi, segments, endpoint=False)
    rings = np.empty((n, segments, 3))
    for i in range(n):
        if i > 0:
            normal = normal - np.dot(normal, tangents[i]) * tangents[i]
            normal /= np.linalg.norm(normal)
        binormal = np.cross(tangents[i], normal)
        offsets = np.cos(angles)[:, None] * normal + np.sin(angles)[:, None] * binormal
        rings[i] = p[i] + radius_m * offsets
    vertices = np.concatenate([rings.reshape(-1, 3), p[:1], p[-1:]])
    faces = []
    for i in range(n - 1):
        for j in range(segments):
            a = i * segments + j
            b = i * segments + (j + 1) % segments
            c = (i + 1) * segments + j
            d = (i + 1) * segments + (j + 1) % segments
            faces += [[a, b, d], [a, d, c]]
    start, end = n * segments, n * segments + 1
    last = (n - 1) * segments
    for j in range(segments):
        faces.append([start, (j + 1) % segments, j])
        faces.append([end, last + j, last + (j + 1) % segments])
    mesh = trimesh.Trimesh(vertices, np.asarray(faces), process=False)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


class TubeSolid:
    """Exact inside test for a tube of radius r around a polyline with flat end caps: the
    union of capsules around the segments, cut by the two end-cap planes near the ends."""

    def __init__(self, centre_line: np.ndarray, radius_m: float):
        self.p = np.asarray(centre_line, dtype=np.float64)
        self.r = float(radius_m)
        self.lo = self.p.min(axis=0) - self.r
        self.hi = self.p.max(axis=0) + self.r
        d0 = self.p[1] - self.p[0]
        d1 = self.p[-1] - self.p[-2]
        self._caps = [(self.p[0], d0 / np.linalg.norm(d0)), (self.p[-1], -d1 / np.linalg.norm(d1))]

    def contains(self, points: np.ndarray) -> np.ndarray:
        points = np.asarray(points, dtype=np.float64)
        out = np.zeros(len(points), dtype=bool)
        near = np.all((points >= self.lo) & (points <= self.hi), axis=1)
        q = points[near]
        if len(q) == 0:
            return out
        a, ab = self.p[:-1], np.diff(self.p, axis=0)
        ab2 = np.einsum("ij,ij->i", ab, ab)
        inside = np.zeros(len(q), dtype=bool)
        for k in range(len(a)):
            t = np.clip(((q - a[k]) @ ab[k]) / ab2[k], 0.0, 1.0)
            inside |= np.sum((q - (a[k] + t[:, None] * ab[k])) ** 2, axis=1) <= self.r**2
        for centre, inward in self._caps:
            rel = q - centre
            beyond = (rel @ inward < 0.0) & (np.einsum("ij,ij->i", rel, rel) <= 4.0 * self.r**2)
            inside &= ~beyond
        out[near] = inside
        return out


# ----------------------------------------------------------------------------------------
# Building and attaching


@dataclass(frozen=True)
class HandleGeometry:
    """What was built: the resolved parameters and the landmarks an oracle needs."""

    spec: HandleSpec
    centre_line: np.ndarray
    """(K, 3) centre line of the exposed loop, from the lower to the upper end, object frame."""
    embedded_line: np.ndarray
    """(K + 2, 3) the full swept line including the two ends inside the wall."""
    tube_radius_m: float
    clearance_m: float
    """Largest gap between the loop's inner surface and the body (the finger hole's width)."""
    opening_m: float
    """Inner length of the hole along the body (span minus the tube's diameter)."""

    def to_json(self) -> dict:
        return {
            "spec": asdict(self.spec),
            "centre_line": self.centre_line.round(6).tolist(),
            "embedded_line": self.embedded_line.round(6).tolist(),
            "tube_radius_m": round(self.tube_radius_m, 6),
            "clearance_m": round(self.clearance_m, 6),
            "opening_m": round(self.opening_m, 6),
        }


def design_handle(wall: _Wall, spec: HandleSpec) -> HandleGeometry:
    """Lay out a handle on ``wall``; raises ``ParameterError`` if it cannot fit."""
    spec.validate()
    usable = 0.9 * wall.height
    spec = spec.resolve(wall.height, usable)
    z_c = wall.z_min + spec.height_frac * wall.height
    z_lo, z_hi = z_c - spec.span_m / 2, z_c + spec.span_m / 2
    margin = spec.tube_radius_m + 0.002
    needed = MIN_CLEARANCE_M + 4 * spec.tube_radius_m + 0.004
    if wall.height < needed:
        raise ParameterError(
            f"the object is only {wall.height * 100:.1f} cm tall; a handle with a "
            f"{MIN_CLEARANCE_M * 100:.0f} cm finger hole and a {spec.tube_radius_m * 1000:.1f} mm tube needs "
            f"at least {needed * 100:.1f} cm of wall"
        )
    if z_lo < wall.z_min + margin or z_hi > wall.z_min + wall.height - margin:
        raise ParameterError(
            f"handle span {spec.span_m * 100:.1f} cm at height fraction {spec.height_frac:.2f} "
            f"does not fit on a {wall.height * 100:.1f} cm tall object; reduce span or move it"
        )
    a = np.array([wall.outer_v(z_lo), z_lo])
    b = np.array([wall.outer_v(z_hi), z_hi])
    curve, m = _loop_curve(a, b, spec)
    curve = _resample(curve, _CURVE_SAMPLES)

    ends = []
    for point in (a, b):
        d = wall.crossings(point + 1e-4 * m, -m, 1.0)
        if len(d) < 1:
            raise GeometryError("could not find the wall under a handle end")
        thickness = (d[1] - d[0]) if len(d) >= 2 else 2 * spec.tube_radius_m
        depth = min(thickness / 2.0, 2.0 * spec.tube_radius_m)
        ends.append(point - depth * m)
    full = np.vstack([ends[0], curve, ends[1]])
    if full[:, 1].min() - spec.tube_radius_m < wall.z_min + 0.001:
        raise ParameterError(
            "the handle would hang below the object's base (the wall flares out); "
            "raise height_frac or reduce span_m/reach_m"
        )

    # The exposed loop, away from its two ends, must stay clear of the body.
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(curve, axis=0), axis=1))])
    away = (s > 2.5 * spec.tube_radius_m) & (s < s[-1] - 2.5 * spec.tube_radius_m)
    mid = curve[away]
    if np.any(wall.inside(mid)) or np.any(wall.distance(mid) < spec.tube_radius_m + 0.001):
        raise ParameterError(
            "the handle would cut into the body's wall (the wall bulges between the ends); "
            "increase reach_m or reduce span_m"
        )
    clearance = float(wall.distance(mid).max() - spec.tube_radius_m)
    opening = float(np.linalg.norm(b - a) - 2 * spec.tube_radius_m)
    if clearance < MIN_CLEARANCE_M - 1e-6 or opening < MIN_CLEARANCE_M - 1e-6:
        raise ParameterError(
            f"the handle's hole would be {clearance * 100:.1f} x {opening * 100:.1f} cm; a Panda finger "
            f"needs {MIN_CLEARANCE_M * 100:.0f} cm each way: increase reach_m/span_m or reduce tube_radius_m"
        )
    return HandleGeometry(
        spec=spec,
        centre_line=wall.to_world(curve),
        embedded_line=wall.to_world(full),
        tube_radius_m=spec.tube_radius_m,
        clearance_m=clearance,
        opening_m=opening,
    )


def union_with_handle(body: trimesh.Trimesh, handle: HandleGeometry) -> trimesh.Trimesh:
    """Boolean union of a body with a handle's tube; checks one watertight component, genus + 1."""
    tube = tube_mesh(handle.embedded_line, handle.tube_radius_m)
    out = trimesh.boolean.union([body, tube], engine="manifold")
    out.merge_vertices()
    if not out.is_watertight or not out.is_winding_consistent:
        raise GeometryError("the union with the handle is not watertight")
    if out.body_count != body.body_count:
        raise GeometryError("the handle did not join the body (the union has a part more)")
    if out.euler_number != body.euler_number - 2:
        raise GeometryError(
            f"the handle changed the topology unexpectedly (Euler number {body.euler_number} -> "
            f"{out.euler_number}, expected {body.euler_number - 2})"
        )
    return out


def _candidates(spec: HandleSpec, wall: _Wall) -> list[HandleSpec]:
    """The requested handle first; where a size was left to default, nearby variants that may
    fit better (higher on a flaring wall, a shorter span, a longer reach)."""
    fracs = [spec.height_frac] if spec.height_frac is not None else [0.5, 0.56, 0.62, 0.44, 0.68, 0.38, 0.74]
    base = spec.resolve(wall.height, 0.9 * wall.height)
    spans = [spec.span_m] if spec.span_m is not None else [base.span_m, 0.85 * base.span_m,
                                                           MIN_CLEARANCE_M + 2 * base.tube_radius_m + 0.003]
    reaches = [spec.reach_m] if spec.reach_m is not None else [base.reach_m, base.reach_m + 0.006, base.reach_m + 0.012]
    out = []
    for reach in reaches:
        for span in spans:
            for frac in fracs:
                out.append(HandleSpec(frac, spec.azimuth_deg, span, reach, spec.tube_radius_m, spec.shape, spec.tilt))
    return out


def attach_handle(mesh: trimesh.Trimesh, spec: HandleSpec | None = None) -> tuple[trimesh.Trimesh, HandleGeometry]:
    """Attach a handle to any watertight, Z-up mesh (metres). Returns the new mesh and the
    handle's geometry. The axis is vertical through the centre of the bounding box. Sizes
    left as ``None`` scale with the object; if the default placement does not fit (a flaring
    bowl, a sloping shoulder), nearby placements are tried before giving up."""
    spec = spec or HandleSpec()
    spec.validate()
    wall = MeshWall(mesh, math.radians(spec.azimuth_deg))
    first_error: ParameterError | None = None
    union_error: GeometryError | None = None
    for candidate in _candidates(spec, wall):
        try:
            handle = design_handle(wall, candidate)
        except ParameterError as exc:
            first_error = first_error or exc
            continue
        try:
            return union_with_handle(mesh, handle), handle
        except GeometryError as exc:
            # A real mesh's wall can be thinner or rougher where this placement lands (the union
            # then changes the topology): a nearby placement may join cleanly.
            union_error = union_error or exc
            continue
    if union_error is not None:
        raise GeometryError(f"no handle placement joins this mesh cleanly: {union_error}; try another "
                            "--height-frac or --azimuth-deg")
    raise ParameterError(f"no handle with a {MIN_CLEARANCE_M * 100:.0f} cm finger hole fits this mesh: {first_error}")
