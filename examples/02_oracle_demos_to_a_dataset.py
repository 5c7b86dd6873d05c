"""Oracle demos to a LeRobot dataset

Generates verified oracle demos of a task (a landmark grasp and placement on a procedural
object, each checked in physics and recorded as a trajectory), writes them as one LeRobot v3.0
dataset, reads the dataset back and prints its summary.

No camera video by default (the export is then a few seconds); ``--cameras all`` renders every
scene camera and the wrist camera as RGB video (MuJoCo needs OpenGL for that; without it the
export says so and writes no video).

    .venv/bin/python examples/02_oracle_demos_to_a_dataset.py
    .venv/bin/python examples/02_oracle_demos_to_a_dataset.py --task bottle_shelf --count 3
    .venv/bin/python examples/02_oracle_demos_to_a_dataset.py --cameras cam_yaw020 wrist --image-size 160 120
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Literal

import lndf  # noqa: F401  (first: pins the CPU code paths before numpy loads)
import numpy as np
import tyro

from lndf.dataset import dataset_info, export_demos, load_demos
from lndf.demos import generate_oracle_demos
from lndf.tasks import PoseKind, TaskName, get_task


@dataclasses.dataclass
class Config:
    """Generate oracle demos of a task, export them as a LeRobot dataset and load it back."""

    task: TaskName = "mug_rack"
    """Task to demonstrate."""
    count: int = 10
    """Demos (episodes) to generate."""
    seed: int = 0
    """The same seed gives the same demos."""
    pose: PoseKind = "upright"
    """Initial pose of the demo objects."""
    out: Path = Path("runs/examples/02")
    """The dataset is written to <out>/<task>_oracle."""
    cameras: tuple[str, ...] = ()
    """Cameras to render as RGB video: names such as cam_yaw020 or wrist, or "all"; none by default."""
    image_size: tuple[int, int] = (320, 240)
    """Video frame width and height, pixels."""
    depth: bool = False
    """Also write metric depth video for each camera."""
    rotation: Literal["quat", "rot6d"] = "quat"
    """Orientation in the policy features: sign-continuous quaternions or the 6-D representation."""
    overwrite: bool = True
    """Replace a dataset already at the output folder."""


def main(cfg: Config) -> None:
    task = get_task(cfg.task)
    print(f"task {task.name}: {task.description}")
    t0 = time.perf_counter()
    demos = generate_oracle_demos(cfg.task, cfg.count, cfg.seed, pose_kind=cfg.pose)
    print(f"{len(demos)} verified demos in {time.perf_counter() - t0:.1f} s")
    print(f"{'#':>2}  {'object':<22} {'scale':>5}  {'cloud pts':>9}  {'frames':>6}  {'pad force':>9}  grasp at (mm)")
    for i, demo in enumerate(demos):
        grasp = demo.grasp_check
        force = sum(grasp["pad_force_n"].values())
        xyz = demo.T_world_tcp_grasp[:3, 3] * 1000
        print(f"{i:>2}  {demo.object_ref['object_id']:<22} {demo.object_ref['scale']:5.2f}  {len(demo.cloud_world):>9}  "
              f"{len(demo.trajectory.qpos):>6}  {force:7.1f} N  ({xyz[0]:.0f}, {xyz[1]:.0f}, {xyz[2]:.0f})")

    folder = cfg.out / f"{cfg.task}_oracle"
    t0 = time.perf_counter()
    cameras = "all" if cfg.cameras == ("all",) else cfg.cameras
    export_demos(demos, folder, repo_id=f"local/{cfg.task}_oracle", cameras=cameras, image_size=cfg.image_size,
                 depth=cfg.depth, rotation=cfg.rotation, overwrite=cfg.overwrite)
    print(f"exported to {folder} in {time.perf_counter() - t0:.1f} s")

    info = dataset_info(folder)
    print(f"dataset: LeRobot {info['codebase_version']}, {info['episodes']} episodes, {info['frames']} frames "
          f"at {info['fps']} fps, {info['size_mb']:.2f} MB, cameras: {', '.join(info['cameras']) or 'none'}")
    print(f"objects: {info['objects']} ({info['object_classes']}), successful episodes: {info['successful_episodes']}")
    policy = [f"{k} {shape}" for k, shape in info["features"].items() if not k.startswith("lndf.")]
    print(f"policy features: {', '.join(policy)}")

    back = load_demos(folder)
    worst_mm = max(float(np.linalg.norm(a.T_world_tcp_grasp[:3, 3] - b.T_world_tcp_grasp[:3, 3])) * 1000
                   for a, b in zip(demos, back))
    print(f"loaded back {len(back)} demos; grasp positions agree to {worst_mm:.2g} mm")


if __name__ == "__main__":
    main(tyro.cli(Config))
