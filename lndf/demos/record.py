"""The ``Demo`` record: everything a demo needs, independent of how it is stored.

On disk it is an episode of a LeRobot v3.0 dataset (``lndf.dataset.export_demos`` /
``load_demos``, which round-trip it exactly); transfer reads ``cloud_world``, ``T_world_obj_start``, ``T_world_tcp_grasp``,
``T_world_obj_place`` and ``T_world_fixture``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lndf.sim.cameras import Camera
from lndf.sim.trajectory import Trajectory

__all__ = ["Demo"]


@dataclass
class Demo:
    task: str
    object_ref: dict[str, Any]
    """How to rebuild the object: {"kind": "procedural", "category", "seed", "scale", "object_id"}."""
    pose_kind: str
    """'upright' or 'arbitrary'."""
    T_world_obj_start: np.ndarray
    cloud_world: np.ndarray
    """(N, 3) segmented object cloud observed at the start by ``cameras`` (fixture occludes)."""
    cameras: list[Camera]
    T_world_tcp_grasp: np.ndarray
    T_world_obj_place: np.ndarray | None
    """Where the object ends up placed (None for grasp-only tasks)."""
    T_world_fixture: np.ndarray | None
    """The rack or shelf frame (the place query frame)."""
    grasp_check: dict[str, Any]
    place_check: dict[str, Any] | None
    trajectory: Trajectory
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def T_obj_tcp_grasp(self) -> np.ndarray:
        from lndf.geometry import invert_T

        return invert_T(self.T_world_obj_start) @ self.T_world_tcp_grasp

    @property
    def cloud_obj(self) -> np.ndarray:
        """The observed cloud in the object's frame at the start."""
        from lndf.geometry import invert_T, transform_points

        return transform_points(invert_T(self.T_world_obj_start), self.cloud_world)
