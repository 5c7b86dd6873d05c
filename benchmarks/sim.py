"""Scene build, grasp and place checks, full trajectories and camera clouds of the simulation
layer, against its targets. Feeds docs/sim.md, "Performance".

    .venv/bin/python benchmarks/sim.py --objects 5 --repeats 3

Targets on a 2-core CPU machine: grasp check <= 0.5 s per trial, place check <= 0.5 s,
4-camera cloud <= 0.3 s, full trajectory <= 1 s. Prints medians over the objects of the median
of ``--repeats`` runs each.
"""

from __future__ import annotations

import statistics
import time
from dataclasses import dataclass

import numpy as np
import tyro


@dataclass
class Args:
    """Time the simulation layer (scene, checks, trajectory, clouds) against its targets."""

    objects: int = 6
    """Objects per task."""
    repeats: int = 3
    """Runs of each measurement per object (the median is kept)."""


def _median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main(args: Args) -> None:

    from lndf.demos import oracle_grasp, oracle_placement
    from lndf.objects import make_object
    from lndf.sim import DEFAULT_FOCUS_WORLD, gl_available, object_cloud_standalone, reference_cameras
    from lndf.sim import grasp_check, place_check
    from lndf.sim import sample_object_pose
    from lndf.sim import Scene, SceneConfig, SimObject
    from lndf.sim import simulate_trajectory
    from lndf.tasks import TASKS

    rows: dict[str, list[float]] = {k: [] for k in ("build", "grasp", "place", "trajectory")}
    clouds: dict[str, list[float]] = {}
    backends = ["ray"] + (["gl"] if gl_available() else [])
    rng = np.random.default_rng(0)
    for task in TASKS.values():
        for i in range(args.objects):
            obj = make_object(task.demo_category, i)
            t0 = time.perf_counter()
            sim_obj = SimObject.from_procedural(obj)
            scene = Scene(sim_obj, SceneConfig(fixture=task.fixture))
            rows["build"].append(time.perf_counter() - t0)
            pose = sample_object_pose(sim_obj.mesh, "upright", rng)
            G, _ = oracle_grasp(scene, pose.T_world_obj, task.grasp_kind)
            if G is None:
                continue
            T_tcp = pose.T_world_obj @ G
            rows["grasp"].append(_median_time(lambda: grasp_check(scene, pose.T_world_obj, T_tcp), args.repeats))
            P = None
            if task.has_place:
                P, _ = oracle_placement(scene, task.place_kind)
                if P is not None:
                    rows["place"].append(_median_time(lambda: place_check(scene, P), args.repeats))
            rows["trajectory"].append(_median_time(
                lambda: simulate_trajectory(scene, pose.T_world_obj, T_tcp, None if P is None else P @ G,
                                            T_world_obj_place=P), args.repeats))
            scene.reset(pose.T_world_obj)
            for backend in backends:
                for w, h in ((640, 480), (320, 240)):
                    cams = reference_cameras(DEFAULT_FOCUS_WORLD, w, h)
                    scene.object_cloud(cams, backend)  # warm-up (GL context, buffers)
                    clouds.setdefault(f"scene cloud {backend} {w}x{h}", []).append(
                        _median_time(lambda: scene.object_cloud(cams, backend), args.repeats))
                object_cloud_standalone(sim_obj.mesh, pose.T_world_obj, backend=backend)
                clouds.setdefault(f"object_cloud_standalone {backend} 320x240", []).append(
                    _median_time(lambda: object_cloud_standalone(sim_obj.mesh, pose.T_world_obj, backend=backend),
                                 args.repeats))
            scene.close()

    print(f"{'measure':45s} {'median s':>9s} {'max s':>8s}  n   target")
    targets = {"grasp": "<= 0.5", "place": "<= 0.5", "trajectory": "<= 1.0"}
    for name, values in rows.items():
        if values:
            print(f"{name + ' (per trial)':45s} {statistics.median(values):9.3f} {max(values):8.3f} {len(values):3d}   "
                  f"{targets.get(name, '')}")
    for name, values in clouds.items():
        print(f"{name:45s} {statistics.median(values):9.3f} {max(values):8.3f} {len(values):3d}   <= 0.3")


if __name__ == "__main__":
    main(tyro.cli(Args))
