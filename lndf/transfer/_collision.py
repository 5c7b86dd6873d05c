"""Collision as an energy the pose search can follow: how deep the observed cloud's points sit
inside the known solids (the open gripper and the table for a grasp, the rack or the shelf for a
placement), differentiable in the query frame's pose.

Clearance (``lndf.transfer._clearance``) moves a finished pose out of collision by a few
centimetres at most and never turns it; when the descriptors' minimum is deep in collision (a mug
placed with half its height through the shelf plate) there is nothing left for it to repair.
With ``PoseOptimizerConfig.collision_weight`` the search itself pays for penetration, so it
settles on the best pose the descriptors allow among those a robot could execute. Only the
observed cloud and the scene's known solids are used, never the object's mesh.
"""

from __future__ import annotations

import copy
import functools

import numpy as np
import torch

from lndf.errors import ParameterError
from lndf.geometry import invert_T, make_T, transform_points
from lndf.sim._solids import Box, Solid, fixture_solids, gripper_corners_tcp, gripper_solids_tcp
from lndf.transfer._clearance import ClearanceConfig
from lndf.transfer._grid_field import scalar_trilinear

_MAX_RESOLUTION = 160
"""Grid vertices per side at most (16 MB of depths)."""

__all__ = ["CollisionEnergy", "grasp_collision", "place_collision"]


class CollisionEnergy:
    """Mean depth (metres) of a cloud's points inside solids fixed in the query frame, each solid
    grown by its margin, plus, with ``corners_query`` and ``floor_z_m``, the mean depth of those
    corner points (the gripper's) below the world plane z = ``floor_z_m``. Called with the query
    frame's poses, rotations ``R`` (M, 3, 3) and translations ``t`` (M, 3) of ``T_world_query``;
    returns (M,). ``with_cloud`` gives the same solids for a cloud (a fixed random ``points`` of
    it are used; a call with ``points`` reads only the first that many of them).

    The depth is sampled once on a grid around the solids (``cell_m`` apart) and read by
    trilinear interpolation: the search calls this at every step for every start, and evaluating
    each solid's distance in torch instead made a pose's search take twice as long."""

    def __init__(self, solids: list[Solid], margins_m: list[float], T_query_frame: np.ndarray,
                 corners_query: np.ndarray | None = None, floor_z_m: float | None = None, cell_m: float = 0.0025):
        T_frame_query = invert_T(np.asarray(T_query_frame, dtype=np.float64))
        corners = np.concatenate([transform_points(T_query_frame, s.corners()) for s in solids])
        grow = max(margins_m) + 2 * cell_m
        lo, hi = corners.min(axis=0) - grow, corners.max(axis=0) + grow
        self.resolution = int(min(_MAX_RESOLUTION, np.ceil((hi - lo).max() / cell_m) + 1))
        axes = [np.linspace(lo[k], hi[k], self.resolution) for k in range(3)]
        zz, yy, xx = np.meshgrid(axes[2], axes[1], axes[0], indexing="ij")
        grid_frame = transform_points(T_frame_query, np.stack([xx, yy, zz], -1).reshape(-1, 3))
        depth = np.zeros(len(grid_frame))
        for solid, margin_m in zip(solids, margins_m, strict=True):
            depth = np.maximum(depth, margin_m - solid.signed_distance(grid_frame))
        self.depth = torch.as_tensor(depth, dtype=torch.float32)  # (R^3,), z-major, x fastest
        self.lo = torch.as_tensor(lo, dtype=torch.float32)
        self.scale = torch.as_tensor((self.resolution - 1) / (hi - lo), dtype=torch.float32)
        self.corners = None if corners_query is None else torch.as_tensor(corners_query, dtype=torch.float32)
        self.floor_z_m = floor_z_m
        self.cloud: torch.Tensor | None = None

    def with_cloud(self, cloud_world: np.ndarray, points: int = 300, seed: int = 0) -> "CollisionEnergy":
        """This energy for ``cloud_world`` (the grid is shared)."""
        cloud = np.asarray(cloud_world, dtype=np.float64)
        if len(cloud) > points:
            cloud = cloud[np.random.default_rng(seed).choice(len(cloud), size=points, replace=False)]
        out = copy.copy(self)
        out.cloud = torch.as_tensor(cloud, dtype=torch.float32)
        return out

    def __call__(self, R: torch.Tensor, t: torch.Tensor, points: int | None = None) -> torch.Tensor:
        if self.cloud is None:
            raise ParameterError("CollisionEnergy needs a cloud: call with_cloud(cloud_world) first")
        on = dict(device=R.device, dtype=R.dtype)  # the search's device (no copy on the CPU)
        # The cloud in each pose's query frame (M, N, 3).
        local = (self.cloud.to(**on)[None, :points] - t[:, None, :]) @ R
        g = (local.reshape(-1, 3) - self.lo.to(**on)) * self.scale.to(**on)
        energy = scalar_trilinear(self.depth.to(**on), g, self.resolution).view(local.shape[:2]).mean(-1)
        if self.corners is not None and self.floor_z_m is not None:
            z = self.corners.to(**on) @ R[:, 2, :].T + t[:, 2]  # (K, M): each corner's world height under each pose
            energy = energy + (self.floor_z_m - z).clamp_min(0).mean(0)
        return energy


@functools.lru_cache(maxsize=16)
def grasp_collision(config: ClearanceConfig | None = None, table_top_z_m: float | None = 0.0) -> CollisionEnergy:
    """The open gripper (query frame = TCP frame) enclosing observed points, and its corners going
    below the table top (unless ``table_top_z_m`` is None). Built once a process (about a second):
    ``with_cloud`` copies it."""
    cfg = config or ClearanceConfig()
    solids = gripper_solids_tcp()
    corners = gripper_corners_tcp() if table_top_z_m is not None else None
    return CollisionEnergy(solids, [cfg.grasp_margin_m] * len(solids), np.eye(4), corners, table_top_z_m)


def _below_plate(solid: Solid) -> Solid:
    """The shelf plate grown down to the table top (z = 0): the plate is 5 mm thick, so an object
    sunk through it has few observed points inside the slab itself, while every point under the
    plate's top within its outline belongs to an object that crosses the plate."""
    if solid.name != "shelf_plate":
        return solid
    half = np.asarray(solid.half_m, dtype=np.float64)
    top_z = solid.T_frame_box[2, 3] + half[2]
    centre = solid.T_frame_box[:3, 3].copy()
    centre[2] = top_z / 2
    return Box(solid.name, make_T(solid.T_frame_box[:3, :3], centre), (half[0], half[1], top_z / 2))


def place_collision(fixture: str, T_world_fixture_frame: np.ndarray,
                    config: ClearanceConfig | None = None) -> CollisionEnergy:
    """Observed points carried into the fixture: the query frame found on the observed object is
    put on the fixture's frame ``T_world_fixture_frame``, so the fixture's solids sit fixed in it.
    The shelf's plate counts as solid down to the table (``_below_plate``). Built once a process
    for each fixture, frame and config."""
    frame = tuple(np.asarray(T_world_fixture_frame, dtype=np.float64).reshape(-1).tolist())
    return _place_collision(fixture, frame, config or ClearanceConfig())


@functools.lru_cache(maxsize=16)
def _place_collision(fixture: str, frame: tuple[float, ...], cfg: ClearanceConfig) -> CollisionEnergy:
    T_world_fixture_frame = np.asarray(frame).reshape(4, 4)
    solids = [_below_plate(s) for s in fixture_solids(fixture)]
    margins = [cfg.peg_margin_m if s.name == "rack_peg" else cfg.place_margin_m for s in solids]
    if not solids:
        raise ParameterError(f"fixture {fixture!r} has no solids to collide with")
    return CollisionEnergy(solids, margins, invert_T(T_world_fixture_frame))
