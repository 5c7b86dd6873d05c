"""Object pose and scale sampling.

``upright``: random yaw, base resting on the table (z = 0) near the origin.
``arbitrary``: uniform random SO(3), floating (held) with its lowest point 15-25 cm above the table (the
reference floats objects 0.19-0.44 m up), so a gripper fits under it.
Scale: uniform in [0.95, 1.05], the range the reference's configs intend; its formula
``u * (low - high) + low`` actually drew from (0.85, 0.95].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from lndf.errors import ParameterError
from lndf.geometry import make_T, random_rotation, rotation_about_axis
from lndf.tasks import POSE_KINDS

__all__ = ["SCALE_RANGE", "PoseSample", "sample_scale",
           "sample_object_pose"]

SCALE_RANGE = (0.95, 1.05)
WORKSPACE_HALF_M = 0.03
ARBITRARY_CLEARANCE_M = (0.15, 0.25)


@dataclass(frozen=True)
class PoseSample:
    kind: str
    T_world_obj: np.ndarray
    held: bool
    """True when the object floats and must be held (``arbitrary``)."""


def sample_scale(rng: np.random.Generator, scale_range: tuple[float, float] = SCALE_RANGE) -> float:
    lo, hi = scale_range
    if not 0 < lo <= hi:
        raise ParameterError(f"scale range must satisfy 0 < low <= high, got {scale_range}")
    return float(rng.uniform(lo, hi))


def sample_object_pose(mesh: trimesh.Trimesh, kind: str, rng: np.random.Generator,
                       workspace_half_m: float = WORKSPACE_HALF_M) -> PoseSample:
    """A pose of ``mesh`` (already scaled; canonical frame with the base at z = 0)."""
    if kind not in POSE_KINDS:
        raise ParameterError(f"unknown pose kind {kind!r}; choose one of {', '.join(POSE_KINDS)}")
    xy = rng.uniform(-workspace_half_m, workspace_half_m, size=2)
    if kind == "upright":
        R = rotation_about_axis([0, 0, 1], float(rng.uniform(-np.pi, np.pi)))
        z = -float(mesh.vertices[:, 2].min())
        return PoseSample(kind, make_T(R, [xy[0], xy[1], z]), held=False)
    R = random_rotation(rng)
    lowest = float((mesh.vertices @ R.T)[:, 2].min())
    z = float(rng.uniform(*ARBITRARY_CLEARANCE_M)) - lowest
    return PoseSample(kind, make_T(R, [xy[0], xy[1], z]), held=True)
