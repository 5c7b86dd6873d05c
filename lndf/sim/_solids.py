"""The known rigid parts of a scene as simple solids: the open gripper (in the TCP frame), the
rack and the shelf (world frame) and the table top, with point-inside tests.

They let a transferred pose be checked against an observed point cloud without the object's
mesh (which a robot does not have): how many observed points the gripper's palm, fingers or
pads would enclose, or how many points of an object moved to its placement would sit inside the
fixture. The sizes are the scene builder's constants (``lndf.sim._gripper``, ``lndf.sim._scene``);
tests/test_sim_solids.py checks them against the compiled MuJoCo model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lndf.errors import ParameterError
from lndf.geometry import invert_T, make_T, transform_points
from lndf.sim import _gripper as G
from lndf.sim import _scene as S

__all__ = ["Box", "Cylinder", "Capsule", "Solid", "gripper_solids_tcp", "gripper_corners_tcp", "fixture_solids",
           "count_inside"]


_SIGNS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64)


@dataclass(frozen=True)
class Box:
    """Box with half sizes ``half_m`` about its frame ``T_frame_box`` (its centre and axes)."""

    name: str
    T_frame_box: np.ndarray
    half_m: tuple[float, float, float]

    def inside(self, points: np.ndarray, margin_m: float = 0.0) -> np.ndarray:
        local = np.abs(transform_points(invert_T(self.T_frame_box), points))
        return np.all(local <= np.asarray(self.half_m) + margin_m, axis=-1)

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Distance to the surface, negative inside."""
        excess = np.abs(transform_points(invert_T(self.T_frame_box), points)) - np.asarray(self.half_m)
        return np.linalg.norm(np.maximum(excess, 0), axis=1) + np.minimum(excess.max(axis=1), 0)

    def corners(self) -> np.ndarray:
        """The 8 corners (their convex hull is the box)."""
        return transform_points(self.T_frame_box, _SIGNS * np.asarray(self.half_m))


@dataclass(frozen=True)
class Cylinder:
    """Solid cylinder along the z axis of ``T_frame_cyl``, centred on its origin."""

    name: str
    T_frame_cyl: np.ndarray
    radius_m: float
    half_height_m: float

    def inside(self, points: np.ndarray, margin_m: float = 0.0) -> np.ndarray:
        local = transform_points(invert_T(self.T_frame_cyl), points)
        radial = np.linalg.norm(local[:, :2], axis=1)
        return (radial <= self.radius_m + margin_m) & (np.abs(local[:, 2]) <= self.half_height_m + margin_m)

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Distance to the surface, negative inside."""
        local = transform_points(invert_T(self.T_frame_cyl), points)
        excess = np.column_stack([np.linalg.norm(local[:, :2], axis=1) - self.radius_m,
                                  np.abs(local[:, 2]) - self.half_height_m])
        return np.linalg.norm(np.maximum(excess, 0), axis=1) + np.minimum(excess.max(axis=1), 0)

    def corners(self) -> np.ndarray:
        """Corners of the box around the cylinder (their convex hull contains it)."""
        half = np.array([self.radius_m, self.radius_m, self.half_height_m])
        return transform_points(self.T_frame_cyl, _SIGNS * half)


@dataclass(frozen=True)
class Capsule:
    """Points within ``radius_m`` of the segment ``a_m``-``b_m``."""

    name: str
    a_m: np.ndarray
    b_m: np.ndarray
    radius_m: float

    def inside(self, points: np.ndarray, margin_m: float = 0.0) -> np.ndarray:
        return self.signed_distance(points) <= margin_m

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Distance to the surface, negative inside."""
        ab = self.b_m - self.a_m
        t = np.clip(((points - self.a_m) @ ab) / float(ab @ ab), 0.0, 1.0)
        nearest = self.a_m + t[:, None] * ab
        return np.linalg.norm(points - nearest, axis=1) - self.radius_m

    def corners(self) -> np.ndarray:
        """Corners of the axis-aligned box around the capsule (their convex hull contains it)."""
        ends = np.stack([self.a_m, self.b_m])
        lo, hi = ends.min(axis=0) - self.radius_m, ends.max(axis=0) + self.radius_m
        return lo + (_SIGNS + 1) / 2 * (hi - lo)


Solid = Box | Cylinder | Capsule


def _tcp_box(name: str, centre_tcp: tuple[float, float, float], half_m: tuple[float, float, float]) -> Box:
    return Box(name, make_T(None, np.asarray(centre_tcp, dtype=np.float64)), tuple(float(h) for h in half_m))


def gripper_solids_tcp(opening_m: float = G.MAX_OPENING_M) -> list[Box]:
    """Palm, fingers and pads of the gripper opened to ``opening_m`` (pad faces at +/- half of it
    across y), as boxes in the TCP frame (+z: the approach, toward the object)."""
    if not 0.0 <= opening_m <= G.MAX_OPENING_M:
        raise ParameterError(f"opening_m must be in [0, {G.MAX_OPENING_M}], got {opening_m}")
    q = opening_m / 2
    solids = [_tcp_box("palm", (0.0, 0.0, G.FINGER_BASE_Z_M - G.PALM_HALF_M[2] - G.TCP_OFFSET_M), G.PALM_HALF_M)]
    finger_z = G.FINGER_BASE_Z_M + G.FINGER_LENGTH_M / 2 - G.TCP_OFFSET_M
    for side, sign in (("left", 1.0), ("right", -1.0)):
        finger_y = sign * (q + G.PAD_THICKNESS_M + G.FINGER_THICKNESS_M / 2)
        solids.append(_tcp_box(f"finger_{side}", (0.0, finger_y, finger_z),
                               (G.FINGER_HALF_X_M, G.FINGER_THICKNESS_M / 2, G.FINGER_LENGTH_M / 2)))
        solids.append(_tcp_box(f"pad_{side}", (0.0, sign * (q + G.PAD_THICKNESS_M / 2), 0.0),
                               (G.FINGER_HALF_X_M, G.PAD_THICKNESS_M / 2, G.PAD_HALF_Z_M)))
    return solids


def gripper_corners_tcp(opening_m: float = G.MAX_OPENING_M) -> np.ndarray:
    """Corners (N, 3) of every gripper box, TCP frame: the gripper is above the table top
    exactly when all of them are."""
    return np.concatenate([box.corners() for box in gripper_solids_tcp(opening_m)])


def fixture_solids(fixture: str) -> list[Solid]:
    """The fixture's parts in the world frame ("rack": base, pole, peg; "shelf": plate, wall;
    "none": nothing)."""
    if fixture == "none":
        return []
    if fixture == "rack":
        T = S.T_WORLD_RACK
        return [Box("rack_base", T @ make_T(None, [0, 0, S.RACK_BASE_HALF_M[2]]), S.RACK_BASE_HALF_M),
                Cylinder("rack_pole", T @ make_T(None, [0, 0, S.RACK_POLE_HEIGHT_M / 2]), S.RACK_POLE_RADIUS_M,
                         S.RACK_POLE_HEIGHT_M / 2),
                Capsule("rack_peg", transform_points(T, S.RACK_PEG_BASE_RACK[None])[0],
                        transform_points(T, S.RACK_PEG_TIP_RACK[None])[0], S.RACK_PEG_RADIUS_M)]
    if fixture == "shelf":
        T = S.T_WORLD_SHELF
        plate_z = S.SHELF_PLATE_TOP_Z_M - S.SHELF_PLATE_HALF_M[2]
        return [Box("shelf_plate", T @ make_T(None, [0, S.SHELF_PLATE_HALF_M[1], plate_z]), S.SHELF_PLATE_HALF_M),
                Box("shelf_wall", T @ make_T(None, [0, -S.SHELF_WALL_HALF_M[1], S.SHELF_WALL_HALF_M[2]]),
                    S.SHELF_WALL_HALF_M)]
    raise ParameterError(f"unknown fixture {fixture!r}; choose one of {', '.join(S.FIXTURES)}")


def count_inside(points: np.ndarray, solids: list[Solid], margin_m: float = 0.0) -> int:
    """How many of ``points`` (N, 3, in the solids' frame) lie inside any solid (grown by ``margin_m``)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    hit = np.zeros(len(points), dtype=bool)
    for solid in solids:
        hit |= solid.inside(points, margin_m)
    return int(hit.sum())
