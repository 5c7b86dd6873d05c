"""MuJoCo simulation layer: scenes, gripper, depth cameras, grasp/place checks, trajectories.

MuJoCo picks its OpenGL platform when it is first imported; unless ``MUJOCO_GL`` is set we
default it to ``egl`` (headless) here, before any submodule imports mujoco. Without a working
GL the depth cameras fall back to ray casting (``lndf.sim.cameras``).
"""

import os as _os
import sys as _sys

if "mujoco" not in _sys.modules:
    _os.environ.setdefault("MUJOCO_GL", "egl")

from lndf.sim.cameras import (  # noqa: E402
    DEFAULT_FOCUS_WORLD,
    Camera,
    DepthImage,
    DepthRenderer,
    fuse_cloud,
    gl_available,
    look_at,
    object_cloud_standalone,
    reference_cameras,
    resolve_backend,
)
from lndf.sim.checks import (  # noqa: E402
    GraspCheckConfig,
    GraspResult,
    PlaceCheckConfig,
    PlaceResult,
    grasp_check,
    judge_place,
    place_check,
)
from lndf.sim.gripper import MAX_OPENING_M, TCP_OFFSET_M, GripperConfig  # noqa: E402
from lndf.sim.poses import POSE_KINDS, SCALE_RANGE, PoseSample, sample_object_pose, sample_scale  # noqa: E402
from lndf.sim.scene import (  # noqa: E402
    FIXTURES,
    T_WORLD_RACK,
    T_WORLD_SHELF,
    Contact,
    Scene,
    SceneConfig,
    SimObject,
    build_scene,
)
from lndf.sim.trajectory import Trajectory, TrajectoryConfig, Waypoint, plan_waypoints, simulate_trajectory  # noqa: E402

__all__ = [
    "DEFAULT_FOCUS_WORLD", "Camera", "DepthImage", "DepthRenderer", "fuse_cloud", "gl_available", "look_at",
    "object_cloud_standalone", "reference_cameras", "resolve_backend",
    "GraspCheckConfig", "GraspResult", "PlaceCheckConfig", "PlaceResult", "grasp_check", "judge_place", "place_check",
    "MAX_OPENING_M", "TCP_OFFSET_M", "GripperConfig",
    "POSE_KINDS", "SCALE_RANGE", "PoseSample", "sample_object_pose", "sample_scale",
    "FIXTURES", "T_WORLD_RACK", "T_WORLD_SHELF", "Contact", "Scene", "SceneConfig", "SimObject", "build_scene",
    "Trajectory", "TrajectoryConfig", "Waypoint", "plan_waypoints", "simulate_trajectory",
]
