"""MuJoCo simulation layer: scenes, gripper, depth cameras, grasp/place checks, trajectories.

Without a working GL (``import lndf`` defaults ``MUJOCO_GL`` to ``egl``, headless) the depth
cameras fall back to ray casting (``lndf.sim._cameras``).
"""

from lndf._lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "_cameras": ("DEFAULT_FOCUS_WORLD", "Camera", "DepthImage", "DepthRenderer", "fuse_cloud", "gl_available", "look_at",
        "object_cloud_standalone", "reference_cameras", "resolve_backend",),
    "_checks": ("GraspCheckConfig", "GraspResult", "PlaceCheckConfig", "PlaceResult", "describe_outcome", "grasp_check",
        "judge_place", "place_check", "start_penetration",),
    "_gripper": ("MAX_OPENING_M", "TCP_OFFSET_M", "GripperConfig",),
    "_poses": ("SCALE_RANGE", "PoseSample", "sample_object_pose", "sample_scale",),
    "_scene": ("FIXTURES", "SHELF_PLATE_CENTRE_WORLD", "T_WORLD_RACK", "T_WORLD_SHELF", "Contact", "Scene", "SceneConfig", "SimObject",
        "build_scene",),
    "_trajectory": ("Trajectory", "TrajectoryConfig", "Waypoint", "plan_waypoints", "simulate_trajectory",),
})
