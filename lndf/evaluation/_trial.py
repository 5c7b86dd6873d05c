"""One evaluation trial, as a pure function: (trial spec, task context) -> record.

A trial samples a test object (from a class's test split, or a folder of user meshes), a pose
and a scale; captures the 4-camera cloud; transfers the grasp and the placement; and runs the
physics checks (definitions in docs/sim.md). As in the reference protocol the placement is judged by
teleporting the object to the predicted pose, whatever the grasp did, and overall success needs
both in the same trial. For procedural objects the record also holds the error to the nearest
valid oracle grasp / placement, which tells a near miss from a wild one.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from lndf.demos._oracle import grasp_candidates, placement_candidates
from lndf.errors import LndfError
from lndf.geometry import rotation_angle_deg
from lndf.objects._families import make_object
from lndf.objects._formats import mesh_files
from lndf.objects._ref import ObjectRef
from lndf.sim._cameras import DEFAULT_FOCUS_WORLD, reference_cameras
from lndf.sim._checks import grasp_check, place_check
from lndf.sim._poses import sample_object_pose, sample_scale
from lndf.sim._scene import Scene, SceneConfig, SimObject
from lndf.tasks import get_task

__all__ = ["TrialSpec", "TrialWorld", "sample_world", "run_trial", "TEST_SEED_BASE", "VAL_SEED_BASE",
           "TEST_POOL"]

TEST_SEED_BASE = 1_000_000
VAL_SEED_BASE = 900_000
TEST_POOL = 200
"""Test objects of a class are drawn (with replacement) from its first 200 test-split seeds (or,
with ``split="val"``, the first 200 validation seeds: the part of the train split that training
never sees, for choosing between models without looking at the test split)."""


@dataclass(frozen=True)
class TrialSpec:
    task: str
    method: str
    pose_kind: str
    trial: int
    seed: int
    test_class: str | None = None
    objects_dir: str | None = None
    """A folder of user meshes (normalised on load like the shipped sets) instead of a class."""
    split: str = "test"
    """Where a class's objects come from: "test" or "val" (see ``TEST_POOL``)."""

    @property
    def key(self) -> str:
        return f"{self.trial:05d}"


def _trial_rng(spec: TrialSpec) -> tuple[np.random.Generator, np.random.Generator]:
    method_code = {"lndf": 0, "ndf": 1, "geom": 2, "elndf": 3}[spec.method]
    # Objects, poses and scales depend on (seed, trial) only, so every method sees the same trials.
    return np.random.default_rng([spec.seed, spec.trial, 7]), np.random.default_rng([spec.seed, spec.trial, 11, method_code])


def _sample_object(spec: TrialSpec, rng: np.random.Generator):
    """(SimObject, ProceduralObject or None, ObjectRef) of the trial's object."""
    scale = sample_scale(rng)
    if spec.objects_dir is not None:
        files = mesh_files(spec.objects_dir)
        path = files[int(rng.integers(len(files)))]
        ref = ObjectRef.from_file(path.resolve(), scale)
        return SimObject.from_ref(ref), None, ref
    seed = (TEST_SEED_BASE if spec.split == "test" else VAL_SEED_BASE) + int(rng.integers(TEST_POOL))
    obj = make_object(spec.test_class, seed)
    return (SimObject.from_procedural(obj, scale), obj,
            ObjectRef.procedural(spec.test_class, seed, scale, object_id=obj.object_id))


def _nearest_pose_error(T_world: np.ndarray, candidates_world: list[np.ndarray], symmetric_z: bool) -> dict:
    """Smallest (mm, deg) distance to a valid pose; a parallel-jaw grasp equals itself turned
    180 degrees about its approach axis."""
    best = (np.inf, np.inf)
    flip = np.diag([-1.0, -1.0, 1.0, 1.0])
    for C in candidates_world:
        for D in ((C, C @ flip) if symmetric_z else (C,)):
            mm = float(np.linalg.norm(T_world[:3, 3] - D[:3, 3]) * 1000)
            deg = rotation_angle_deg(T_world[:3, :3], D[:3, :3])
            if mm + deg < best[0] + best[1]:
                best = (mm, deg)
    return {"mm": round(best[0], 2), "deg": round(best[1], 2)}


@dataclass
class TrialWorld:
    """A sampled test object in its scene, and what the cameras saw of it."""

    scene: Any
    sim_obj: Any
    procedural: Any
    """The ``ProceduralObject`` (None for a user mesh)."""
    object_ref: Any
    """The object's ``ObjectRef``."""
    pose: Any
    """``PoseSample``: ``T_world_obj`` and whether the object floats (held)."""
    cloud_world: np.ndarray
    cameras: list
    method_seed: int


def sample_world(spec: TrialSpec) -> TrialWorld:
    """Sample the trial's object, scale and pose, build its scene and capture the 4-camera
    cloud. The caller closes ``world.scene``."""
    task = get_task(spec.task)
    world_rng, method_rng = _trial_rng(spec)
    sim_obj, proc, object_ref = _sample_object(spec, world_rng)
    pose = sample_object_pose(sim_obj.mesh, spec.pose_kind, world_rng)
    scene = Scene(sim_obj, SceneConfig(fixture=task.fixture))
    scene.reset(pose.T_world_obj)
    cameras = reference_cameras(DEFAULT_FOCUS_WORLD)
    cloud = scene.object_cloud(cameras)
    return TrialWorld(scene, sim_obj, proc, object_ref, pose, cloud, cameras, int(method_rng.integers(2**31)))


def run_trial(spec: TrialSpec, transferer) -> dict[str, Any]:
    """Run one trial with a prepared ``Transferer`` (demos encoded, network loaded)."""
    task = get_task(spec.task)
    t0 = time.perf_counter()
    world = sample_world(spec)
    scene, sim_obj, proc, pose, cloud = world.scene, world.sim_obj, world.procedural, world.pose, world.cloud_world
    record: dict[str, Any] = {"trial": spec.trial, "task": spec.task, "method": spec.method, "pose": spec.pose_kind,
                              "object": world.object_ref.to_dict(), "T_world_obj": pose.T_world_obj.round(6).tolist()}
    if world.object_ref.kind == "mesh":
        # Units, the up axis and why, the repairs: what to check first when a user mesh fails.
        record["object_import"] = world.object_ref.mesh_and_repair()[1].summary()
    try:
        record["cloud_points"] = int(len(cloud))
        if len(cloud) < 50:
            record.update(grasp={"success": False, "reason": "no_cloud"}, overall=False)
            if task.has_place:
                record["place"] = {"success": False, "reason": "no_cloud"}
            return record
        grasp = transferer.grasp(cloud, seed=world.method_seed)
        g = grasp_check(scene, pose.T_world_obj, grasp.T_world_tcp)
        record["grasp"] = {"success": bool(g.success), "reason": g.reason, "energy": grasp.energy,
                           "seconds": round(grasp.seconds, 3), "steps": grasp.iterations, "T_world_tcp": grasp.T_world_tcp.round(6).tolist()}
        if grasp.clearance is not None:
            record["grasp"]["clearance"] = grasp.clearance.to_dict()
        if proc is not None:
            try:
                cands = [pose.T_world_obj @ C for C in grasp_candidates(sim_obj, task.grasp_kind)]
            except LndfError:  # e.g. a handle grasp on a bowl without a handle
                cands = []
            if cands:
                record["grasp"]["error_to_oracle"] = _nearest_pose_error(grasp.T_world_tcp, cands, symmetric_z=True)
        overall = bool(g.success)
        if task.has_place:
            place = transferer.place(cloud, seed=world.method_seed + 1)
            T_place = place.T_world_motion @ pose.T_world_obj
            p = place_check(scene, T_place)
            record["place"] = {"success": bool(p.success), "reason": p.reason, "success_lax": bool(p.success_lax),
                               "energy": place.energy, "seconds": round(place.seconds, 3), "steps": place.iterations,
                               "T_world_obj_place": T_place.round(6).tolist()}
            if place.clearance is not None:
                record["place"]["clearance"] = place.clearance.to_dict()
            if proc is not None:
                try:
                    cands = placement_candidates(sim_obj, task.place_kind)
                except LndfError:  # the oracle has no placement for this object (e.g. no handle)
                    cands = []
                if cands:
                    record["place"]["error_to_oracle"] = _nearest_pose_error(T_place, cands, symmetric_z=False)
            overall = overall and bool(p.success)
        record["overall"] = overall
    finally:
        scene.close()
    record["seconds"] = round(time.perf_counter() - t0, 3)
    return record
