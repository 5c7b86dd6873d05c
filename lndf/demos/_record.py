"""The ``Demo`` record: everything a demo needs, independent of how it is stored.

On disk it is an episode of a LeRobot v3.0 dataset (``lndf.dataset.export_demos`` /
``load_demos``, which round-trip it exactly); transfer reads ``cloud_world``, ``T_world_obj_start``, ``T_world_tcp_grasp``,
``T_world_obj_place`` and ``T_world_fixture``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lndf.geometry import invert_T, transform_points
from lndf.objects._ref import ObjectRef
from lndf.sim._cameras import Camera
from lndf.sim._scene import fixture_frame
from lndf.sim._trajectory import Trajectory
from lndf.tasks import get_task

__all__ = ["Demo", "OBJECTS_DIR", "build_demo", "mesh_file"]


@dataclass
class Demo:
    task: str
    object_ref: dict[str, Any]
    """How to rebuild the object: ``ObjectRef.to_dict()`` (``demo.object`` reads it back)."""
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
    source_dir: Path | None = field(default=None, compare=False, repr=False)
    """The dataset folder ``load_demos`` read this demo from (not stored): its shipped mesh
    stands in for a mesh file that is gone, so a loaded dataset can always be re-exported."""

    @property
    def object(self):
        """The ``ObjectRef`` of ``object_ref``: ``demo.object.mesh()`` rebuilds the simulated object."""
        return ObjectRef.from_dict(self.object_ref)

    @property
    def T_obj_tcp_grasp(self) -> np.ndarray:
        return invert_T(self.T_world_obj_start) @ self.T_world_tcp_grasp

    @property
    def cloud_obj(self) -> np.ndarray:
        """The observed cloud in the object's frame at the start."""
        return transform_points(invert_T(self.T_world_obj_start), self.cloud_world)


OBJECTS_DIR = "lndf/objects"
"""Folder of a LeRobot dataset that holds the meshes of its non-procedural objects."""


def mesh_file(object_id: str) -> str:
    """Where a dataset ships an object's mesh (``OBJECTS_DIR``/a file name safe on every file
    system); a demo names it, so the dataset rebuilds the object where the source is gone."""
    return f"{OBJECTS_DIR}/{re.sub(r'[^A-Za-z0-9._-]', '_', object_id)}.obj"


def build_demo(task: str, obj, *, pose_kind: str, T_world_obj_start: np.ndarray, cloud_world: np.ndarray,
               cameras: list[Camera], T_world_tcp_grasp: np.ndarray, T_world_obj_place: np.ndarray | None,
               trajectory: Trajectory, grasp_check: dict[str, Any] | None = None,
               place_check: dict[str, Any] | None = None, info: dict[str, Any] | None = None) -> Demo:
    """The one way a ``Demo`` is made (oracle demos, the studio, ``dataset generate``).

    ``obj`` is the ``ObjectRef`` of the simulated object; the fixture frame comes from the task.
    An object that is not a plain procedural one (a mesh file, or a handle attached) also names
    where a dataset ships its mesh, so the dataset still rebuilds it where the source is gone."""
    if obj.kind != "procedural" or obj.handle is not None:
        obj = obj.with_shipped_mesh(mesh_file(obj.object_id))
    return Demo(task=task, object_ref=obj.to_dict(), pose_kind=pose_kind,
                T_world_obj_start=np.asarray(T_world_obj_start, dtype=np.float64),
                cloud_world=np.asarray(cloud_world, dtype=np.float64), cameras=list(cameras),
                T_world_tcp_grasp=np.asarray(T_world_tcp_grasp, dtype=np.float64),
                T_world_obj_place=None if T_world_obj_place is None else np.asarray(T_world_obj_place, dtype=np.float64),
                T_world_fixture=fixture_frame(get_task(task).fixture), grasp_check=dict(grasp_check or {}),
                place_check=None if place_check is None else dict(place_check), trajectory=trajectory,
                info=dict(info or {}))
