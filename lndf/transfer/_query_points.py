"""Query-point sets: where descriptors are compared when a pose is transferred.

- Grasp: a box in the TCP frame (x across the fingers' width, y along the closing axis, z along
  the approach: from ``z_back_m`` behind the TCP toward the palm to ``z_front_m`` ahead of it).
- Place on the rack: a disc around the peg, its axis along the peg, in the peg frame.
- Place on the shelf: an upright cylinder standing on the plate, in the plate frame.

Each set is points in its own frame plus the world pose of that frame (``T_world_frame``) for
fixtures; grasp sets are posed by the gripper (``T_world_tcp``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lndf.errors import ParameterError
from lndf.geometry import make_T
from lndf.sim._scene import RACK_PEG_BASE_RACK, RACK_PEG_TIP_RACK, SHELF_PLATE_CENTRE_WORLD, T_WORLD_RACK, T_WORLD_SHELF
from lndf.tasks import get_task

__all__ = ["GripperBox", "Cylinder", "QuerySet", "grasp_query_set", "place_query_set", "TASK_QUERY_SHAPES"]


@dataclass(frozen=True)
class GripperBox:
    """Box in the TCP frame: x in [-x/2, x/2], y in [-y/2, y/2], z in [-z_back, z_front]."""

    x_m: float
    y_m: float
    z_back_m: float
    z_front_m: float

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        lo = np.array([-self.x_m / 2, -self.y_m / 2, -self.z_back_m])
        hi = np.array([self.x_m / 2, self.y_m / 2, self.z_front_m])
        return rng.uniform(lo, hi, size=(n, 3))


@dataclass(frozen=True)
class Cylinder:
    """Solid cylinder along +z of its frame, area-uniform in radius, from ``z0_m`` to
    ``z0_m + height_m``."""

    radius_m: float
    height_m: float
    z0_m: float = 0.0

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        r = self.radius_m * np.sqrt(rng.uniform(0, 1, n))
        phi = rng.uniform(0, 2 * np.pi, n)
        z = self.z0_m + rng.uniform(0, self.height_m, n)
        return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


# Sizes from the reference configs; the rack disc is centred on the peg.
TASK_QUERY_SHAPES: dict[str, dict[str, object]] = {
    "mug_rack": {"grasp": GripperBox(0.06, 0.09, 0.06, 0.02), "place": Cylinder(0.05, 0.04, -0.02)},
    "bowl_shelf": {"grasp": GripperBox(0.06, 0.04, 0.05, 0.02), "place": Cylinder(0.06, 0.10)},
    "bottle_shelf": {"grasp": GripperBox(0.04, 0.05, 0.04, 0.01), "place": Cylinder(0.03, 0.30)},
    "handle_grasp": {"grasp": GripperBox(0.08, 0.04, 0.05, 0.02)},
}


@dataclass(frozen=True)
class QuerySet:
    """``points`` (N, 3) in the query frame; ``T_world_frame`` places that frame in the world
    (identity for grasp sets, which the gripper pose places)."""

    task: str
    kind: str
    points: np.ndarray
    T_world_frame: np.ndarray

    @property
    def points_world(self) -> np.ndarray:
        return self.points @ self.T_world_frame[:3, :3].T + self.T_world_frame[:3, 3]


def _check_count(n: int) -> None:
    if not 10 <= n <= 100_000:
        raise ParameterError(f"query point count must be 10-100000, got {n}")


def grasp_query_set(task: str, n: int = 1000, seed: int = 0) -> QuerySet:
    """Gripper query points for ``task`` in the TCP frame."""
    _check_count(n)
    get_task(task)
    box = TASK_QUERY_SHAPES[task]["grasp"]
    return QuerySet(task, "grasp", box.sample(n, np.random.default_rng(seed)), np.eye(4))


def _peg_frame() -> np.ndarray:
    base = T_WORLD_RACK[:3, :3] @ RACK_PEG_BASE_RACK + T_WORLD_RACK[:3, 3]
    tip = T_WORLD_RACK[:3, :3] @ RACK_PEG_TIP_RACK + T_WORLD_RACK[:3, 3]
    z = (tip - base) / np.linalg.norm(tip - base)
    x = np.cross([0.0, 0.0, 1.0], z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return make_T(np.column_stack([x, y, z]), (base + tip) / 2)


def _plate_frame() -> np.ndarray:
    return make_T(T_WORLD_SHELF[:3, :3], SHELF_PLATE_CENTRE_WORLD)


def place_query_set(task: str, n: int = 1000, seed: int = 0) -> QuerySet:
    """Fixture query points for ``task``: the rack peg disc or the shelf cylinder."""
    _check_count(n)
    spec = get_task(task)
    if not spec.has_place:
        raise ParameterError(f"task {task!r} has no placement")
    shape = TASK_QUERY_SHAPES[task]["place"]
    frame = _peg_frame() if spec.fixture == "rack" else _plate_frame()
    return QuerySet(task, "place", shape.sample(n, np.random.default_rng(seed + 1)), frame)
