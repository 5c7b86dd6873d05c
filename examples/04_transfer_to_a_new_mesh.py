"""Transfer to a new mesh

Takes a task's shipped demos (ten oracle demos), puts a new object on the table, observes it
with the four reference depth cameras, transfers the demos' grasp (and placement) to the fused
cloud and tests both in physics: the gripper closes, lifts and shakes; the object is released
at the predicted placement on the fixture.

The new object is procedural (any category and seed from the test split, which no demo and no
training run has seen) or your own mesh file (``--mesh``), imported like any user mesh: units
and up axis guessed, holes repaired, collision hulls from coacd. A mug of the test split hangs
on the rack; a bowl with a handle (``--category bowl_handle``) is grasped, but hanging it by its
handle mostly fails, as in the paper's Table I.

    .venv/bin/python examples/04_transfer_to_a_new_mesh.py
    .venv/bin/python examples/04_transfer_to_a_new_mesh.py --category bowl_handle --method geom
    .venv/bin/python examples/04_transfer_to_a_new_mesh.py --task handle_grasp --mesh my_cup.stl --units mm
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import lndf  # noqa: F401  (first: pins the CPU code paths before numpy and torch load)
import numpy as np
import tyro

from lndf.objects import ImportOptions, Units, UpAxis, import_mesh, make_object, save_mesh
from lndf.sim import (
    DEFAULT_FOCUS_WORLD,
    Scene,
    SceneConfig,
    SimObject,
    grasp_check,
    place_check,
    reference_cameras,
    sample_object_pose,
)
from lndf.tasks import Category, MethodName, PoseKind, TaskName, get_task
from lndf.transfer import make_transferer


@dataclasses.dataclass
class Config:
    """Transfer a task's demos to one new object and check the grasp and placement in physics."""

    task: TaskName = "mug_rack"
    """Task whose demos are transferred."""
    method: MethodName = "lndf"
    """Transfer method: lndf, ndf or elndf (descriptor fields), or geom (point-cloud registration, fastest)."""
    category: Category = "mug"
    """Category of the procedural object (ignored with --mesh)."""
    seed: int = 1_000_000
    """Seed of the procedural object; 1000000 and up is the test split, which no demo or training used."""
    scale: float = 1.0
    """Isotropic scale of the procedural object."""
    mesh: Path | None = None
    """Or: your own mesh file (obj/stl/ply/glb/off), in the object's canonical frame after import."""
    units: Units = "auto"
    """Units of --mesh; "auto" guesses from its size."""
    up: UpAxis = "auto"
    """Up axis of --mesh; "auto" looks for its flat base and its axis of symmetry."""
    pose: PoseKind = "upright"
    """Standing on the table, or in any orientation above it (floating, as in the paper's arbitrary-pose trials)."""
    pose_seed: int = 0
    """Seed of the object's position and yaw on the table (and of the optimiser)."""
    clearance: bool = False
    """Move the predicted poses the shortest distance out of collision with the cloud, table and fixture."""
    out: Path = Path("runs/examples/04")
    """Folder for result.json and the object's mesh."""


def main(cfg: Config) -> None:
    task = get_task(cfg.task)
    print(f"task {task.name}: {task.description}; method {cfg.method}")

    if cfg.mesh is not None:
        mesh, report = import_mesh(cfg.mesh, ImportOptions(units=cfg.units, up=cfg.up))
        print(f"imported {cfg.mesh}: {report.summary()}")
        t0 = time.perf_counter()
        sim_obj = SimObject.from_mesh(mesh, cfg.mesh.stem)  # collision hulls from coacd (cached)
        print(f"{len(sim_obj.hulls)} collision hulls in {time.perf_counter() - t0:.1f} s")
    else:
        obj = make_object(cfg.category, cfg.seed)
        sim_obj = SimObject.from_procedural(obj, cfg.scale)  # exact hulls from the construction
    ext = sim_obj.mesh.extents * 1000
    print(f"object {sim_obj.name}: {ext[0]:.0f} x {ext[1]:.0f} x {ext[2]:.0f} mm, {len(sim_obj.hulls)} hulls")

    rng = np.random.default_rng(cfg.pose_seed)
    pose = sample_object_pose(sim_obj.mesh, cfg.pose, rng)
    scene = Scene(sim_obj, SceneConfig(fixture=task.fixture))
    scene.reset(pose.T_world_obj)
    cloud = scene.object_cloud(reference_cameras(DEFAULT_FOCUS_WORLD))  # (N, 3) world frame, metres
    print(f"observed {len(cloud)} points with the 4 reference cameras; object at "
          f"{np.round(pose.T_world_obj[:3, 3] * 1000).tolist()} mm")

    t0 = time.perf_counter()
    transferer = make_transferer(cfg.task, cfg.method, seed=cfg.pose_seed, clearance=cfg.clearance)
    print(f"demos encoded in {time.perf_counter() - t0:.1f} s")

    result: dict = {"task": cfg.task, "method": cfg.method, "object": sim_obj.name, "cloud_points": len(cloud)}
    grasp = transferer.grasp(cloud)
    g = grasp_check(scene, pose.T_world_obj, grasp.T_world_tcp)
    approach = grasp.T_world_tcp[:3, 2]  # the TCP's z axis points from the hand toward the fingertips
    print(f"grasp: TCP at {np.round(grasp.T_world_tcp[:3, 3] * 1000).tolist()} mm, approach "
          f"{np.round(approach, 2).tolist()}, found in {grasp.seconds:.1f} s "
          f"-> {'SUCCESS' if g.success else 'failure'} ({g.reason}); pad forces "
          f"{', '.join(f'{k} {v:.1f} N' for k, v in g.pad_force_after_shake_n.items()) or 'none'}")
    result["grasp"] = {"T_world_tcp": grasp.T_world_tcp.round(5).tolist(), "energy": grasp.energy,
                       "seconds": round(grasp.seconds, 2), **g.to_dict()}
    overall = g.success
    if task.has_place:
        place = transferer.place(cloud)
        T_world_obj_place = place.T_world_motion @ pose.T_world_obj  # where the object is released
        p = place_check(scene, T_world_obj_place)
        print(f"place: object at {np.round(T_world_obj_place[:3, 3] * 1000).tolist()} mm, found in "
              f"{place.seconds:.1f} s -> {'SUCCESS' if p.success else 'failure'} ({p.reason}); moved "
              f"{p.displacement_m * 1000:.0f} mm and {p.rotation_deg:.0f} deg after release")
        result["place"] = {"T_world_obj": T_world_obj_place.round(5).tolist(), "energy": place.energy,
                           "seconds": round(place.seconds, 2), **p.to_dict()}
        overall = overall and p.success
    scene.close()
    result["overall"] = bool(overall)
    print(f"overall: {'SUCCESS' if overall else 'failure'}")

    cfg.out.mkdir(parents=True, exist_ok=True)
    save_mesh(sim_obj.mesh, cfg.out / "object.obj")
    (cfg.out / "result.json").write_text(json.dumps(result, indent=1, default=float))
    print(f"wrote {cfg.out / 'result.json'} and {cfg.out / 'object.obj'}")


if __name__ == "__main__":
    main(tyro.cli(Config))
