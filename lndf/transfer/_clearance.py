"""Clearance: move a transferred pose the shortest distance out of collision with what the robot
observes and knows, before it is executed.

Descriptor matching places a gripper or an object to within a few millimetres to centimetres;
a grasp whose fingers end 5 mm inside the mug's wall, or a bowl placed 2 cm into the shelf
plate, is the right pose slightly off, and a robot would never execute it: its planner collision-
checks the target against the observed cloud and the known fixtures. Here that check is made
with the observed object cloud only (never the object's mesh): the open gripper's palm, fingers
and pads (``lndf.sim._solids``) must enclose no cloud point and stay above the table top; an
object moved to its placement must have no cloud point inside the rack or the shelf. When the
predicted pose fails, the smallest translation on a lattice (``step_m`` apart, at most
``max_shift_m`` long) that passes is applied; if none passes the pose is left as it was.

The grasp is shifted in the TCP frame, the placement in the world frame. The rotation is never
changed, so a wrongly turned pose stays wrong: clearance fixes precision, not a descriptor
failure.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lndf.errors import ParameterError
from lndf.geometry import invert_T, make_T, transform_points
from lndf.sim._gripper import MAX_OPENING_M
from lndf.sim._solids import Box, Capsule, Cylinder, Solid, fixture_solids, gripper_corners_tcp, gripper_solids_tcp

__all__ = ["ClearanceConfig", "Clearance", "clear_grasp", "clear_place"]


@dataclass(frozen=True)
class ClearanceConfig:
    """Collision clearance of transferred poses against the observed cloud and the fixtures."""

    enabled: bool = True
    """Shift colliding poses out of collision (off: execute poses as the descriptors put them)."""
    grasp_margin_m: float = 0.002
    """Cloud points closer than this to the gripper count as inside."""
    place_margin_m: float = 0.005
    """Cloud points closer than this to the fixture count as inside. Larger than the grasp's:
    the cameras do not see the underside the object stood on, and an object released a few
    millimetres high simply settles."""
    peg_margin_m: float = 0.002
    """The same for the rack's peg, which a hung mug's handle is meant to touch: with the
    place margin there, clearance pushed a correctly hung mug's handle off the peg
    (docs/evaluation.md)."""
    max_shift_m: float = 0.03
    """Longest translation tried."""
    step_m: float = 0.002
    """Lattice spacing of the translations tried."""
    search_weight: float = 100.0
    """The field methods' pose search also pays this much energy per metre of the observed
    cloud's mean depth inside the gripper, the table or the fixture
    (``PoseOptimizerConfig.collision_weight``, unless an optimizer override sets that), so it
    settles among poses a robot could execute instead of on a minimum deep in collision that no
    shift within ``max_shift_m`` repairs (0: only the shift). Chosen on validation objects with
    E-L-NDF (docs/evaluation.md)."""

    def validate(self) -> "ClearanceConfig":
        margins_ok = min(self.grasp_margin_m, self.place_margin_m, self.peg_margin_m) >= 0
        if not margins_ok or not self.max_shift_m > 0 or not 0 < self.step_m <= self.max_shift_m:
            raise ParameterError("clearance needs margins >= 0 and 0 < step_m <= max_shift_m")
        if not self.search_weight >= 0:
            raise ParameterError(f"clearance search_weight must be >= 0, got {self.search_weight}")
        if self.max_shift_m / self.step_m > 40:
            raise ParameterError(f"max_shift_m / step_m must be <= 40 (got {self.max_shift_m / self.step_m:.0f}): "
                                 "the lattice grows with its cube")
        return self


@dataclass(frozen=True)
class Clearance:
    """What clearance did: ``shift_m`` (3,) applied (TCP frame for a grasp, world for a
    placement), the cloud points in collision before and after, and whether the result is clear."""

    shift_m: np.ndarray
    points_before: int
    points_after: int
    clear: bool

    @property
    def distance_m(self) -> float:
        return float(np.linalg.norm(self.shift_m))

    def to_dict(self) -> dict:
        return {"shift_mm": round(self.distance_m * 1000, 2), "points_before": self.points_before,
                "points_after": self.points_after, "clear": self.clear}


def _lattice_axis(cfg: ClearanceConfig) -> np.ndarray:
    n = int(np.floor(cfg.max_shift_m / cfg.step_m + 1e-9))
    return np.arange(-n, n + 1) * cfg.step_m


def _aligned_half(solid: Solid) -> tuple[np.ndarray, np.ndarray] | None:
    """Centre and half extents of a box whose axes are the frame's axes (in any order), else None."""
    if not isinstance(solid, Box):
        return None
    abs_R = np.abs(solid.T_frame_box[:3, :3])
    if not np.allclose(np.sort(abs_R, axis=1)[:, :2], 0, atol=1e-9):
        return None
    return solid.T_frame_box[:3, 3], abs_R @ np.asarray(solid.half_m)


def _blocked_by_box(points: np.ndarray, centre: np.ndarray, half: np.ndarray, axis: np.ndarray,
                    step: float) -> np.ndarray:
    """Lattice cells (shifts of the points) that put any point inside an axis-aligned box. Each
    point forbids a box of shifts; they are summed into a difference array (+1 / -1 at the 8
    corners of each), whose running sums along the three axes count the forbidding points."""
    n, size = len(axis) // 2, len(axis)
    lo = np.ceil((centre - half - points) / step - 1e-9).astype(np.int64) + n
    hi = np.floor((centre + half - points) / step + 1e-9).astype(np.int64) + n
    lo, hi = np.maximum(lo, 0), np.minimum(hi, size - 1)
    keep = np.all(lo <= hi, axis=1)
    lo, hi = lo[keep], hi[keep] + 1
    diff = np.zeros((size + 1,) * 3, dtype=np.int64)
    for cx in (0, 1):
        for cy in (0, 1):
            for cz in (0, 1):
                idx = tuple(np.where(c, hi[:, k], lo[:, k]) for k, c in enumerate((cx, cy, cz)))
                np.add.at(diff, idx, (-1) ** (cx + cy + cz))
    return diff.cumsum(0).cumsum(1).cumsum(2)[:size, :size, :size] > 0


def _blocked_by_upright_cylinder(points: np.ndarray, cyl: Cylinder, grow_m: float, axis: np.ndarray,
                                 step: float) -> np.ndarray:
    """As ``_blocked_by_box`` for a cylinder along the frame's z: each point forbids the shifts in
    a disc (x, y) times an interval (z), summed along z in a difference array."""
    n, size = len(axis) // 2, len(axis)
    centre, r, h = cyl.T_frame_cyl[:3, 3], cyl.radius_m + grow_m, cyl.half_height_m + grow_m
    rel = centre - points  # the shift that brings each point to the axis
    dx = axis[None, :, None] - rel[:, 0, None, None]
    dy = axis[None, None, :] - rel[:, 1, None, None]
    p, i, j = np.nonzero(dx * dx + dy * dy <= r * r)
    lo = np.maximum(np.ceil((rel[p, 2] - h) / step - 1e-9).astype(np.int64) + n, 0)
    hi = np.minimum(np.floor((rel[p, 2] + h) / step + 1e-9).astype(np.int64) + n, size - 1)
    keep = lo <= hi
    diff = np.zeros((size, size, size + 1), dtype=np.int64)
    np.add.at(diff, (i[keep], j[keep], lo[keep]), 1)
    np.add.at(diff, (i[keep], j[keep], hi[keep] + 1), -1)
    return diff.cumsum(2)[:, :, :size] > 0


def _quadratic_interval(a: np.ndarray | float, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where ``a t^2 + 2 b t + c <= 0`` (``a > 0``): the interval ``[lo, hi]``, NaN where empty."""
    disc = b * b - a * c
    root = np.sqrt(np.where(disc >= 0, disc, np.nan))
    return (-b - root) / a, (-b + root) / a


def _blocked_by_capsule(points: np.ndarray, cap: Capsule, grow_m: float, axis: np.ndarray,
                        step: float) -> np.ndarray:
    """As ``_blocked_by_box`` for a capsule in any orientation (the rack's tilted peg). A capsule
    is convex, so each lattice column (x and y shifts fixed) meets the shifts that bring a point
    inside in one interval of z shifts: the union of where the line crosses its two end balls and
    its finite cylinder, solved in closed form; the intervals are summed along z in a difference
    array."""
    n, size = len(axis) // 2, len(axis)
    r = cap.radius_m + grow_m
    seg = cap.b_m - cap.a_m
    length = float(np.linalg.norm(seg))
    u = seg / length
    # Only the columns whose line passes within the capsule's bounding box in x and y can meet
    # it. w0: the point shifted by such a column's (x, y), relative to the capsule's first end;
    # the z shift t moves it along +z.
    box_lo = np.minimum(cap.a_m[:2], cap.b_m[:2]) - r
    box_hi = np.maximum(cap.a_m[:2], cap.b_m[:2]) + r
    qx = points[:, 0, None] + axis[None, :]  # (N, S)
    qy = points[:, 1, None] + axis[None, :]
    p, i, j = np.nonzero(((qx >= box_lo[0]) & (qx <= box_hi[0]))[:, :, None]
                         & ((qy >= box_lo[1]) & (qy <= box_hi[1]))[:, None, :])
    w0 = np.column_stack([qx[p, i] - cap.a_m[0], qy[p, j] - cap.a_m[1], points[p, 2] - cap.a_m[2]])
    lo = np.full(len(w0), np.inf)
    hi = np.full(len(w0), -np.inf)

    def merge(l, h):
        ok = np.isfinite(l) & np.isfinite(h) & (l <= h)
        np.minimum(lo, np.where(ok, l, np.inf), out=lo)
        np.maximum(hi, np.where(ok, h, -np.inf), out=hi)

    with np.errstate(invalid="ignore", divide="ignore"):
        for end in (np.zeros(3), seg):  # |w0 - end + t z| <= r
            w = w0 - end
            merge(*_quadratic_interval(1.0, w[:, 2], (w * w).sum(-1) - r * r))
        along = w0 @ u  # position along the axis at t = 0; it moves by u_z per unit t
        if abs(u[2]) < 1.0 - 1e-12:  # distance to the infinite axis <= r, and 0 <= along <= length
            l, h = _quadratic_interval(1.0 - u[2] ** 2, w0[:, 2] - along * u[2],
                                       (w0 * w0).sum(-1) - along ** 2 - r * r)
        else:  # a vertical capsule: the distance to the axis does not change with t
            inside = (w0[:, :2] ** 2).sum(-1) <= r * r
            l, h = np.where(inside, -np.inf, np.nan), np.where(inside, np.inf, np.nan)
        if abs(u[2]) > 1e-12:
            ends = np.stack([-along / u[2], (length - along) / u[2]])
            l, h = np.maximum(l, ends.min(0)), np.minimum(h, ends.max(0))
        else:
            within = (along >= 0) & (along <= length)
            l, h = np.where(within, l, np.nan), np.where(within, h, np.nan)
        merge(l, h)
    hit = np.isfinite(lo)
    i, j = i[hit], j[hit]
    k_lo = np.maximum(np.ceil(lo[hit] / step - 1e-9), -n - 1).astype(np.int64) + n
    k_hi = np.minimum(np.floor(hi[hit] / step + 1e-9), n + 1).astype(np.int64) + n
    k_lo, k_hi = np.maximum(k_lo, 0), np.minimum(k_hi, size - 1)
    keep = k_lo <= k_hi
    diff = np.zeros((size, size, size + 1), dtype=np.int64)
    np.add.at(diff, (i[keep], j[keep], k_lo[keep]), 1)
    np.add.at(diff, (i[keep], j[keep], k_hi[keep] + 1), -1)
    return diff.cumsum(2)[:, :, :size] > 0


def _upright(solid: Solid) -> bool:
    return isinstance(solid, Cylinder) and np.allclose(np.abs(solid.T_frame_cyl[:3, 2]), [0, 0, 1], atol=1e-9)


def _first_clear(points: np.ndarray, solids: list[Solid], shifts: np.ndarray, margins_m: list[float],
                 batch: int = 256) -> int | None:
    """Index of the first of ``shifts`` (tried in order) that puts no point inside any of
    ``solids`` (each grown by its margin), point by point; None if none does."""
    for i in range(0, len(shifts), batch):
        part = shifts[i:i + batch]
        hit = np.zeros(len(part), dtype=bool)
        for solid, pts, margin_m in zip(solids, points, margins_m):
            if len(pts):
                moved = (pts[None, :, :] + part[:, None, :]).reshape(-1, 3)
                hit |= solid.inside(moved, margin_m).reshape(len(part), len(pts)).any(axis=1)
        if not hit.all():
            return i + int(np.argmin(hit))
    return None


def _near(points: np.ndarray, corners: np.ndarray, reach_m: float) -> np.ndarray:
    """The points within ``reach_m`` of the axis-aligned box around ``corners``: only they can
    collide under a shift of at most ``reach_m`` minus the margin."""
    lo, hi = corners.min(axis=0) - reach_m, corners.max(axis=0) + reach_m
    return points[np.all((points >= lo) & (points <= hi), axis=1)]


def _thinned(points: np.ndarray, voxel_m: float) -> np.ndarray:
    """One point per ``voxel_m`` cell (the point-by-point test's cost follows the count)."""
    if len(points) == 0:
        return points
    _, first = np.unique(np.floor(points / voxel_m).astype(np.int64), axis=0, return_index=True)
    return points[np.sort(first)]


def _search(points: np.ndarray, solids: list[Solid], cfg: ClearanceConfig, margins_m: list[float],
            allowed=None) -> Clearance:
    """The shortest lattice shift of ``points`` (the points move, not the solids) that leaves no
    point inside a solid (each grown by its margin in ``margins_m``) and that ``allowed``
    (shifts (K, 3) -> (K,) bool) accepts; no shift if none does."""
    margin = dict(zip(map(id, solids), margins_m, strict=True))
    near, before, stuck = {}, 0, False
    for solid in solids:
        margin_m = margin[id(solid)]
        pts = _near(points, solid.corners(), cfg.max_shift_m + margin_m)
        sd = solid.signed_distance(pts)
        before += int(solid.inside(pts, margin_m).sum())
        # A distance changes by at most the shift: a point deeper than the longest shift stays
        # inside whatever the shift, and one farther than it (plus the margin, grown at a
        # box's corner by sqrt 3) can never enter.
        stuck |= bool(len(sd)) and float(sd.min()) + cfg.max_shift_m <= margin_m
        near[id(solid)] = pts[sd - cfg.max_shift_m <= margin_m * np.sqrt(3)]
    zero = np.zeros((1, 3))
    if before == 0 and (allowed is None or bool(allowed(zero)[0])):
        return Clearance(np.zeros(3), 0, 0, True)
    if stuck:
        return Clearance(np.zeros(3), before, before, False)
    axis = _lattice_axis(cfg)
    shifts = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), -1).reshape(-1, 3)
    norms = np.linalg.norm(shifts, axis=1)
    free = norms <= cfg.max_shift_m + 1e-12
    if allowed is not None:
        free &= allowed(shifts)
    others = []
    for solid in solids:
        aligned, margin_m = _aligned_half(solid), margin[id(solid)]
        if aligned is not None:
            free &= ~_blocked_by_box(near[id(solid)], aligned[0], aligned[1] + margin_m, axis, cfg.step_m).reshape(-1)
        elif _upright(solid):
            free &= ~_blocked_by_upright_cylinder(near[id(solid)], solid, margin_m, axis, cfg.step_m).reshape(-1)
        elif isinstance(solid, Capsule):
            free &= ~_blocked_by_capsule(near[id(solid)], solid, margin_m, axis, cfg.step_m).reshape(-1)
        else:
            others.append(solid)
    options = np.flatnonzero(free)
    options = options[np.lexsort((shifts[options, 2], shifts[options, 1], shifts[options, 0], norms[options]))]
    if others and len(options):
        # Other solids (a tilted box or cylinder) point by point, shortest shifts first, until one is clear.
        first = _first_clear([_thinned(near[id(s)], cfg.step_m) for s in others], others, shifts[options],
                             [margin[id(s)] for s in others])
        options = options[first:first + 1] if first is not None else options[:0]
    if not len(options):
        return Clearance(np.zeros(3), before, before, False)
    best = options[0]
    return Clearance(shifts[best].copy(), before, 0, True)


def clear_grasp(cloud_world: np.ndarray, T_world_tcp: np.ndarray, config: ClearanceConfig | None = None,
                opening_m: float = MAX_OPENING_M, table_top_z_m: float | None = 0.0) -> tuple[np.ndarray, Clearance]:
    """``T_world_tcp`` moved (in its own frame) the shortest distance that leaves the open
    gripper enclosing no point of ``cloud_world`` and, unless ``table_top_z_m`` is None, above
    the table top."""
    cfg = (config or ClearanceConfig()).validate()
    T_world_tcp = np.asarray(T_world_tcp, dtype=np.float64)
    solids = gripper_solids_tcp(opening_m)
    corners_tcp = gripper_corners_tcp(opening_m)
    # Shifting the gripper by s in its frame is shifting the points by -s.
    cloud_tcp = transform_points(invert_T(T_world_tcp), np.asarray(cloud_world, dtype=np.float64))
    allowed = None
    if table_top_z_m is not None:
        R, t = T_world_tcp[:3, :3], T_world_tcp[:3, 3]
        corner_z = corners_tcp @ R[2] + t[2]

        def allowed(shifts_points: np.ndarray) -> np.ndarray:  # gripper shifted by -shift
            return (corner_z[None, :] - (shifts_points @ R[2])[:, None]).min(axis=1) >= table_top_z_m

    result = _search(cloud_tcp, solids, cfg, [cfg.grasp_margin_m] * len(solids), allowed)
    shift_tcp = -result.shift_m
    return T_world_tcp @ make_T(None, shift_tcp), Clearance(shift_tcp, result.points_before, result.points_after,
                                                            result.clear)


def clear_place(cloud_world: np.ndarray, T_world_motion: np.ndarray, fixture: str,
                config: ClearanceConfig | None = None) -> tuple[np.ndarray, Clearance]:
    """``T_world_motion`` (observed object -> placement) followed by the shortest world
    translation that leaves no point of the moved ``cloud_world`` inside the fixture."""
    cfg = (config or ClearanceConfig()).validate()
    T_world_motion = np.asarray(T_world_motion, dtype=np.float64)
    solids = fixture_solids(fixture)
    moved = transform_points(T_world_motion, np.asarray(cloud_world, dtype=np.float64))
    if not solids:
        return T_world_motion, Clearance(np.zeros(3), 0, 0, True)
    margins = [cfg.peg_margin_m if s.name == "rack_peg" else cfg.place_margin_m for s in solids]
    result = _search(moved, solids, cfg, margins)
    return make_T(None, result.shift_m) @ T_world_motion, result

