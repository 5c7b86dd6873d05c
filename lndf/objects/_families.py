"""Procedural object families: mugs, bowls, bottles, and bowls/bottles with a handle.

Every object is a solid of revolution about +z with its base at z = 0 (the canonical frame),
optionally unioned with a handle toward +x. The same (category, seed) gives the same bytes.
Each object knows its landmarks (rim, neck, handle, axis) and answers an exact ``contains``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import trimesh
from shapely.geometry import Point, Polygon, box

from lndf.errors import GeometryError, ParameterError
from lndf.objects._handles import (
    MIN_CLEARANCE_M,
    HandleGeometry,
    HandleSpec,
    ProfileWall,
    TubeSolid,
    design_handle,
    union_with_handle,
)
from lndf.objects._profile import RevolvedProfile, mirrored, right_half, smooth_section
from lndf.tasks import CATEGORIES

"""The handle variants are test-only (as in the paper)."""
_CATEGORY_CODE = {name: i for i, name in enumerate(CATEGORIES)}
_MESH_SECTIONS = 72


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


# ----------------------------------------------------------------------------------------
# Parameters


@dataclass(frozen=True)
class HandleParams:
    shape: str
    height_frac: float
    span_frac: float
    reach_m: float
    tube_radius_m: float
    tilt: float

    @staticmethod
    def sample(rng: np.random.Generator, height_m: float, wall_lo_z: float, wall_hi_z: float,
               tube_range_m: tuple[float, float] = (0.0045, 0.0075)) -> "HandleParams":
        """Sample a handle whose two ends land on the usable wall ``[wall_lo_z, wall_hi_z]``
        and whose hole admits a Panda finger. Raises ``ParameterError`` if none fits."""
        shape = str(rng.choice(["round", "D", "angled"]))
        tube = _u(rng, *tube_range_m)
        margin = tube + 0.0025
        span_lo = MIN_CLEARANCE_M + 2 * tube + 0.003
        span_hi = min(0.10, 0.8 * (wall_hi_z - wall_lo_z), wall_hi_z - wall_lo_z - 2 * margin)
        if span_hi < span_lo:
            raise ParameterError("the wall is too short for a handle with a finger-sized hole")
        span = _u(rng, span_lo, span_hi)
        z_lo, z_hi = wall_lo_z + span / 2 + margin, wall_hi_z - span / 2 - margin
        centre = (z_lo + z_hi) / 2 + _u(rng, -0.25, 0.25) * (z_hi - z_lo)
        return HandleParams(
            shape=shape,
            height_frac=centre / height_m,
            span_frac=span / height_m,
            reach_m=_u(rng, MIN_CLEARANCE_M + tube + 0.004, 0.042),
            tube_radius_m=tube,
            tilt=_u(rng, 0.15, 0.5),
        )

    def spec(self, height_m: float) -> HandleSpec:
        return HandleSpec(
            height_frac=self.height_frac,
            azimuth_deg=0.0,
            span_m=self.span_frac * height_m,
            reach_m=self.reach_m,
            tube_radius_m=self.tube_radius_m,
            shape=self.shape,  # type: ignore[arg-type]
            tilt=self.tilt,
        )


@dataclass(frozen=True)
class MugParams:
    height_m: float
    radius_top_m: float
    """Outer radius at the rim."""
    taper: float
    """Bottom outer radius / top outer radius (< 1 narrows toward the base)."""
    wall_m: float
    base_m: float
    lip_m: float
    """How far the rounded rim bead stands out from the wall."""
    fillet_m: float
    handle: HandleParams

    @staticmethod
    def sample(rng: np.random.Generator) -> "MugParams":
        height = _u(rng, 0.08, 0.12)
        return MugParams(
            height_m=height,
            radius_top_m=_u(rng, 0.035, 0.05),
            taper=_u(rng, 0.78, 1.12),
            wall_m=_u(rng, 0.003, 0.006),
            base_m=_u(rng, 0.005, 0.012),
            lip_m=_u(rng, 0.0, 0.003),
            fillet_m=_u(rng, 0.002, 0.008),
            handle=HandleParams.sample(rng, height, 0.0, height),
        )


@dataclass(frozen=True)
class BowlParams:
    radius_m: float
    """Outer radius at the rim (bowls are 12-20 cm across)."""
    depth_m: float
    floor_frac: float
    """Floor radius / rim radius: small flares out strongly, large is near-cylindrical."""
    curvature: float
    """Wall profile exponent: 1 is a straight cone, smaller is a rounder belly."""
    wall_m: float
    floor_m: float
    foot_height_m: float
    foot_frac: float
    foot_width_m: float
    lip_m: float

    @staticmethod
    def sample(rng: np.random.Generator) -> "BowlParams":
        radius = _u(rng, 0.06, 0.10)
        return BowlParams(
            radius_m=radius,
            depth_m=float(np.clip(_u(rng, 0.5, 0.95) * radius, 0.04, 0.09)),
            floor_frac=_u(rng, 0.3, 0.65),
            curvature=_u(rng, 0.35, 1.0),
            wall_m=_u(rng, 0.003, 0.006),
            floor_m=_u(rng, 0.004, 0.008),
            foot_height_m=float(rng.choice([0.0, _u(rng, 0.003, 0.01)])),
            foot_frac=_u(rng, 0.6, 0.95),
            foot_width_m=_u(rng, 0.004, 0.008),
            lip_m=_u(rng, 0.0, 0.002),
        )


@dataclass(frozen=True)
class BottleParams:
    height_m: float
    body_radius_m: float
    body_taper: float
    """Radius at the base / radius at the shoulder."""
    body_height_m: float
    shoulder_height_m: float
    shoulder_shape: float
    """Exponent of the shoulder curve: < 1 domed, 1 conical, > 1 concave (a long taper)."""
    neck_radius_m: float
    neck_length_m: float
    lip_height_m: float
    lip_m: float
    fillet_m: float

    @staticmethod
    def sample(rng: np.random.Generator) -> "BottleParams":
        height = _u(rng, 0.15, 0.30)
        neck_len = _u(rng, 0.03, 0.075)
        lip_h = _u(rng, 0.006, 0.012)
        rest = height - neck_len - lip_h
        shoulder = _u(rng, 0.15, 0.35) * rest
        return BottleParams(
            height_m=height,
            body_radius_m=_u(rng, 0.03, 0.045),
            body_taper=_u(rng, 0.92, 1.05),
            body_height_m=rest - shoulder,
            shoulder_height_m=shoulder,
            shoulder_shape=_u(rng, 0.4, 1.8),
            neck_radius_m=_u(rng, 0.011, 0.019),
            neck_length_m=neck_len,
            lip_height_m=lip_h,
            lip_m=_u(rng, 0.001, 0.003),
            fillet_m=_u(rng, 0.002, 0.008),
        )


# ----------------------------------------------------------------------------------------
# Profiles


def _section(curve_rz: list | np.ndarray) -> Polygon:
    """Full axial section of the region between the axis and an (r, z) curve (bottom->top)."""
    curve = np.asarray(curve_rz, dtype=np.float64)
    ring = np.vstack([[0.0, curve[0, 1]], curve, [0.0, curve[-1, 1]]])
    return mirrored(Polygon(ring).buffer(0))


def _shell(outer_curve: np.ndarray, top_z: float, wall_m: float, floor_z: float, fillet_m: float) -> Polygon:
    """Open-topped shell: the region under ``outer_curve`` minus the cavity ``wall_m`` inside it.

    The curve is extended 5 cm past the rim along its last direction so the cavity (an inward
    offset) stays open at the top, then everything is cut at ``top_z``.
    """
    direction = outer_curve[-1] - outer_curve[-2]
    direction /= np.linalg.norm(direction)
    extended = np.vstack([outer_curve, outer_curve[-1] + 0.05 * direction])
    outer = _section(extended)
    if fillet_m > 0:
        outer = outer.buffer(-fillet_m, quad_segs=6).buffer(fillet_m, quad_segs=6)
    cavity = outer.buffer(-wall_m, quad_segs=8).intersection(box(-1, floor_z, 1, 1))
    solid = outer.intersection(box(-1, -1, 1, top_z)).difference(cavity)
    return solid


def _rim_bead(r_outer_top: float, top_z: float, wall_m: float, lip_m: float) -> Polygon:
    """Rounded rim: a disc that spans the wall and stands ``lip_m`` proud of the outside."""
    radius = (wall_m + lip_m) / 2.0
    centre_r = r_outer_top - wall_m + radius
    return mirrored(Point(centre_r, top_z - radius).buffer(radius, quad_segs=8))


def mug_profile(p: MugParams) -> RevolvedProfile:
    r_top, r_bot = p.radius_top_m, p.radius_top_m * p.taper
    curve = np.array([[r_bot, 0.0], [r_top, p.height_m]])
    solid = _shell(curve, p.height_m, p.wall_m, p.base_m, p.fillet_m)
    solid = solid.union(_rim_bead(r_top, p.height_m, p.wall_m, p.lip_m))
    solid = smooth_section(solid, round_convex_m=0.0, round_concave_m=0.0015)
    return RevolvedProfile(right_half(solid))


def _bowl_curve(p: BowlParams) -> np.ndarray:
    z0 = p.foot_height_m
    s = np.linspace(0.0, 1.0, 40)
    r_floor = p.floor_frac * p.radius_m
    r = r_floor + (p.radius_m - r_floor) * s**p.curvature
    z = z0 + s * (p.depth_m - z0)
    return np.column_stack([r, z])


def bowl_profile(p: BowlParams) -> RevolvedProfile:
    curve = _bowl_curve(p)
    z0 = p.foot_height_m
    solid = _shell(curve, p.depth_m, p.wall_m, z0 + p.floor_m, fillet_m=0.0)
    solid = solid.union(_rim_bead(p.radius_m, p.depth_m, p.wall_m, p.lip_m))
    if p.foot_height_m > 0:
        r_out = p.foot_frac * p.floor_frac * p.radius_m
        foot = box(r_out - p.foot_width_m, 0.0, r_out, z0 + 0.002)
        solid = solid.union(mirrored(foot))
    solid = smooth_section(solid, round_convex_m=0.0, round_concave_m=0.0015)
    return RevolvedProfile(right_half(solid))


def bottle_profile(p: BottleParams) -> RevolvedProfile:
    r_body = p.body_radius_m
    r_base = r_body * p.body_taper
    z_sh = p.body_height_m
    z_neck = z_sh + p.shoulder_height_m
    z_lip = z_neck + p.neck_length_m
    s = np.linspace(0.0, 1.0, 30)[1:]
    shoulder = np.column_stack([
        p.neck_radius_m + (r_body - p.neck_radius_m) * (1.0 - s**p.shoulder_shape),
        z_sh + s * p.shoulder_height_m,
    ])
    curve = np.vstack([
        [[r_base, 0.0], [r_body, z_sh]],
        shoulder,
        [[p.neck_radius_m, z_lip], [p.neck_radius_m + p.lip_m, z_lip], [p.neck_radius_m + p.lip_m, p.height_m]],
    ])
    solid = _section(curve)
    solid = smooth_section(solid, round_convex_m=min(p.fillet_m, 0.45 * p.lip_height_m), round_concave_m=0.003)
    return RevolvedProfile(right_half(solid))


# ----------------------------------------------------------------------------------------
# Objects


@dataclass
class ProceduralObject:
    """A generated object: mesh (metres, canonical frame), parameters and landmarks."""

    category: str
    seed: int
    params: dict[str, Any]
    mesh: trimesh.Trimesh
    profile: RevolvedProfile
    handle: HandleGeometry | None
    landmarks: dict[str, Any] = field(default_factory=dict)

    @property
    def object_id(self) -> str:
        return f"{self.category}-{self.seed:07d}"

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Exact inside test for (N, 3) object-frame points (metres), from the construction."""
        inside = self.profile.contains(points)
        if self.handle is not None:
            inside |= self._tube.contains(points)
        return inside

    @property
    def _tube(self) -> TubeSolid:
        if not hasattr(self, "_tube_cache"):
            self._tube_cache = TubeSolid(self.handle.embedded_line, self.handle.tube_radius_m)
        return self._tube_cache

    def metadata(self) -> dict[str, Any]:
        return {
            "id": self.object_id,
            "category": self.category,
            "seed": self.seed,
            "params": self.params,
            "landmarks": self.landmarks,
            "extents_m": np.round(self.mesh.extents, 6).tolist(),
            "volume_m3": round(float(self.mesh.volume), 9),
        }


def _rim_landmark(profile: RevolvedProfile, outer_r: float, wall_m: float) -> dict:
    top = profile.height()
    return {"centre": [0.0, 0.0, round(top, 6)], "radius": round(outer_r - wall_m / 2, 6),
            "normal": [0.0, 0.0, 1.0], "wall_thickness": round(wall_m, 6)}


def _axis_landmark() -> dict:
    return {"origin": [0.0, 0.0, 0.0], "direction": [0.0, 0.0, 1.0]}


def _with_handle(profile: RevolvedProfile, body: trimesh.Trimesh, spec: HandleSpec):
    handle = design_handle(ProfileWall(profile, math.radians(spec.azimuth_deg)), spec)
    return union_with_handle(body, handle), handle


def _rng(category: str, seed: int) -> np.random.Generator:
    return np.random.default_rng([int(seed), _CATEGORY_CODE[category]])


def make_object(category: str, seed: int) -> ProceduralObject:
    """Build object ``seed`` of ``category`` (one of ``CATEGORIES``)."""
    if category not in CATEGORIES:
        raise ParameterError(f"unknown category {category!r}; choose one of {', '.join(CATEGORIES)}")
    if not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ParameterError(f"seed must be a non-negative integer, got {seed!r}")
    seed = int(seed)
    rng = _rng(category, seed)
    # A few sampled shapes cannot carry a finger-sized handle, and rarely manifold3d's union of a
    # tangent-grazing tube is not closed: draw again from the same stream (still deterministic).
    for _ in range(50):
        try:
            return _build(category, seed, rng)
        except (ParameterError, GeometryError):
            continue
    raise GeometryError(f"could not build {category} seed {seed}: no valid handle in 50 draws")


def _build(category: str, seed: int, rng: np.random.Generator) -> ProceduralObject:
    base = category.removesuffix("_handle")
    landmarks: dict[str, Any] = {"axis": _axis_landmark()}
    handle = None
    if base == "mug":
        p = MugParams.sample(rng)
        profile = mug_profile(p)
        body = profile.mesh(_MESH_SECTIONS)
        mesh, handle = _with_handle(profile, body, p.handle.spec(p.height_m))
        landmarks["rim"] = _rim_landmark(profile, p.radius_top_m, p.wall_m)
        params = asdict(p)
    elif base == "bowl":
        p = BowlParams.sample(rng)
        profile = bowl_profile(p)
        mesh = profile.mesh(_MESH_SECTIONS)
        landmarks["rim"] = _rim_landmark(profile, p.radius_m, p.wall_m)
        params = asdict(p)
    else:
        p = BottleParams.sample(rng)
        profile = bottle_profile(p)
        mesh = profile.mesh(_MESH_SECTIONS)
        z_mid = p.body_height_m + p.shoulder_height_m + p.neck_length_m / 2
        landmarks["neck"] = {"centre": [0.0, 0.0, round(z_mid, 6)], "radius": round(p.neck_radius_m, 6),
                             "axis": [0.0, 0.0, 1.0], "length": round(p.neck_length_m, 6)}
        params = asdict(p)
    if category in ("bowl_handle", "bottle_handle"):
        hp = _handle_for_body(rng, base, p)
        mesh, handle = _with_handle(profile, mesh, hp.spec(profile.height()))
        params["handle"] = asdict(hp)
    if handle is not None:
        landmarks["handle"] = handle.to_json()
    landmarks["height_m"] = round(profile.height(), 6)
    landmarks["max_radius_m"] = round(profile.max_radius(), 6)
    return ProceduralObject(category, seed, params, mesh, profile, handle, landmarks)


def _handle_for_body(rng: np.random.Generator, base: str, p: BowlParams | BottleParams) -> HandleParams:
    """Handle parameters that fit the body: on a bowl's wall above its foot, or on a bottle's
    body and lower shoulder (like a jug)."""
    if base == "bowl":
        if p.depth_m - p.foot_height_m < 0.052:
            raise ParameterError("bowl too shallow for a handle")
        return HandleParams.sample(rng, p.depth_m, p.foot_height_m + 0.003, p.depth_m, (0.004, 0.0055))
    return HandleParams.sample(rng, p.height_m, 0.01, p.body_height_m + 0.5 * p.shoulder_height_m)
