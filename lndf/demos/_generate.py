"""Oracle demos: landmark grasps and placements, verified by the sim checks, recorded as
trajectories, observed by the four reference cameras."""

from __future__ import annotations

import numpy as np
from tqdm import tqdm

from lndf.demos._oracle import grasp_candidates, placement_candidates
from lndf.demos._record import Demo, build_demo
from lndf.errors import LndfError, ParameterError
from lndf.objects._families import make_object
from lndf.objects._ref import ObjectRef
from lndf.sim._cameras import DEFAULT_FOCUS_WORLD, reference_cameras
from lndf.sim._checks import GraspResult, PlaceResult, grasp_check, place_check
from lndf.sim._poses import sample_object_pose, sample_scale
from lndf.sim._scene import Scene, SceneConfig, SimObject
from lndf.sim._trajectory import simulate_trajectory
from lndf.tasks import POSE_KINDS, Task, get_task

__all__ = ["oracle_grasp", "oracle_grasps", "oracle_placement", "oracle_placements", "oracle_demo", "generate_oracle_demos", "TRAIN_SEED_LIMIT"]

TRAIN_SEED_LIMIT = 1_000_000
"""Oracle demos use train-split object seeds, [0, 1_000_000)."""


def oracle_grasps(scene: Scene, T_world_obj: np.ndarray, kind: str, max_candidates: int = 6, want: int = 1
                  ) -> tuple[list[tuple[np.ndarray, GraspResult]], GraspResult | None]:
    """Up to ``want`` landmark grasps ``(T_obj_tcp, result)`` that pass ``grasp_check``, and the
    last result tried. Candidates go from the most downward approach (hand highest above the
    table) to the most upward, so a tipped-over object is not grasped from under the table."""
    last, found = None, []
    candidates = grasp_candidates(scene.obj, kind)
    approach_z = [float((T_world_obj @ G)[2, 2]) for G in candidates]
    for j in np.argsort(approach_z, kind="stable")[:max_candidates]:
        last = grasp_check(scene, T_world_obj, T_world_obj @ candidates[j])
        if last.success:
            found.append((candidates[j], last))
            if len(found) >= want:
                break
    return found, last


def oracle_grasp(scene: Scene, T_world_obj: np.ndarray, kind: str, max_candidates: int = 6
                 ) -> tuple[np.ndarray | None, GraspResult | None]:
    """The first verified landmark grasp ``T_obj_tcp`` (None and the last result if none)."""
    found, last = oracle_grasps(scene, T_world_obj, kind, max_candidates)
    return found[0] if found else (None, last)


def oracle_placements(scene: Scene, kind: str, max_candidates: int = 4, want: int = 1
                      ) -> tuple[list[tuple[np.ndarray, PlaceResult]], PlaceResult | None]:
    """Up to ``want`` landmark placements ``(T_world_obj, result)`` that pass ``place_check``."""
    last, found = None, []
    for T in placement_candidates(scene.obj, kind)[:max_candidates]:
        last = place_check(scene, T)
        if last.success:
            found.append((T, last))
            if len(found) >= want:
                break
    return found, last


def oracle_placement(scene: Scene, kind: str, max_candidates: int = 4) -> tuple[np.ndarray | None, PlaceResult | None]:
    """The first verified landmark placement ``T_world_obj``."""
    found, last = oracle_placements(scene, kind, max_candidates)
    return found[0] if found else (None, last)


def oracle_demo(task: Task | str, object_seed: int, rng: np.random.Generator, *, pose_kind: str = "upright",
                category: str | None = None, backend: str = "auto", scene_config: SceneConfig | None = None
                ) -> tuple[Demo | None, str]:
    """One verified demo for ``task`` on object ``object_seed`` (or None and why not)."""
    task = get_task(task) if isinstance(task, str) else task
    if pose_kind not in POSE_KINDS:
        raise ParameterError(f"unknown pose kind {pose_kind!r}; choose one of {', '.join(POSE_KINDS)}")
    category = category or task.demo_category
    obj = make_object(category, object_seed)
    scale = sample_scale(rng)
    sim_obj = SimObject.from_procedural(obj, scale)
    config = scene_config or SceneConfig(fixture=task.fixture)
    if config.fixture != task.fixture:
        raise ParameterError(f"task {task.name} needs fixture {task.fixture!r}, scene_config has {config.fixture!r}")
    scene = Scene(sim_obj, config)
    try:
        pose = sample_object_pose(sim_obj.mesh, pose_kind, rng)
        grasps, grasp_last = oracle_grasps(scene, pose.T_world_obj, task.grasp_kind, want=3)
        if not grasps:
            return None, f"no verified {task.grasp_kind} grasp ({grasp_last.reason if grasp_last else 'no candidates'})"
        places: list = [(None, None)]
        if task.has_place:
            places, place_last = oracle_placements(scene, task.place_kind, max_candidates=8, want=2)
            if not places:
                return None, f"no verified placement ({place_last.reason if place_last else 'no candidates'})"
        # The first grasp/placement pair whose whole trajectory succeeds.
        traj, why = None, ""
        for T_obj_tcp, grasp_res in grasps:
            for T_place, place_res in places:
                T_world_tcp = pose.T_world_obj @ T_obj_tcp
                traj = simulate_trajectory(scene, pose.T_world_obj, T_world_tcp,
                                           None if T_place is None else T_place @ T_obj_tcp, object_held=pose.held,
                                           T_world_obj_place=T_place)
                if traj.success:
                    break
                why = traj.reason
            if traj.success:
                break
        if not traj.success:
            return None, f"trajectory failed ({why})"
        cameras = reference_cameras(DEFAULT_FOCUS_WORLD)
        scene.reset(pose.T_world_obj)
        cloud = scene.object_cloud(cameras, backend)
        demo = build_demo(
            task.name, ObjectRef.procedural(category, int(object_seed), scale, object_id=obj.object_id),
            pose_kind=pose_kind, T_world_obj_start=pose.T_world_obj, cloud_world=cloud, cameras=cameras,
            T_world_tcp_grasp=T_world_tcp, T_world_obj_place=T_place, trajectory=traj,
            grasp_check=grasp_res.to_dict(), place_check=None if place_res is None else place_res.to_dict(),
            info={"object_landmarks": sim_obj.landmarks, "object_held": pose.held},
        )
        return demo, "ok"
    finally:
        scene.close()


def generate_oracle_demos(task: str, count: int, seed: int, *, pose_kind: str = "upright", backend: str = "auto",
                          max_attempts: int = 6, progress: bool = True) -> list[Demo]:
    """``count`` verified demos of ``task`` (in memory; ``lndf demos oracle`` writes them as a
    LeRobot dataset). Demo ``i`` draws its objects from ``np.random.default_rng([seed, i])``,
    so the same seed gives the same demos. Each demo's ``info["failed_attempts"]`` lists the
    objects tried before it."""
    task_spec = get_task(task)
    if count < 1:
        raise ParameterError(f"count must be >= 1, got {count}")
    if seed < 0:
        raise ParameterError(f"seed must be >= 0, got {seed}")

    demos = []
    for i in tqdm(range(count), desc=f"oracle demos {task}", unit="demo", disable=not progress):
        rng = np.random.default_rng([seed, i])
        failures = []
        for _ in range(max_attempts):
            object_seed = int(rng.integers(0, TRAIN_SEED_LIMIT))
            demo, why = oracle_demo(task_spec, object_seed, rng, pose_kind=pose_kind, backend=backend)
            if demo is not None:
                demo.info["failed_attempts"] = failures
                demos.append(demo)
                break
            failures.append({"object_seed": object_seed, "why": why})
        else:
            raise LndfError(f"demo {i}: no verified demo in {max_attempts} objects: {failures}")
    return demos
