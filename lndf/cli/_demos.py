"""``lndf demos ...`` commands."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal, Union

import tyro

from lndf.dataset import ShipConfig
from lndf.tasks import PoseKind, TaskName


@dataclass
class Oracle:
    """Generate verified oracle demos (landmark grasps/placements checked in simulation) and write
    them as a LeRobot v3.0 dataset."""

    task: TaskName
    """Task to demonstrate."""
    out: Path
    """Output dataset folder (must not exist unless --overwrite)."""
    count: int = 10
    """Number of demos."""
    seed: int = 0
    """Seed for objects, scales and poses; the same seed gives the same demos."""
    pose: PoseKind = "upright"
    """Initial object pose kind."""
    backend: Literal["auto", "gl", "ray"] = "auto"
    """Depth backend for the observed clouds."""
    repo_id: str | None = None
    """Dataset id recorded in the dataset (default local/<task>_oracle)."""
    cameras: tuple[str, ...] = ("all",)
    """Cameras rendered as RGB video observation.images.<name>: 'all' (the four scene cameras and
    the wrist camera on the gripper) or names (cam_yaw020 cam_yaw160 cam_yaw210 cam_yaw330 wrist)."""
    video: bool = True
    """Store camera video; --no-video writes states, actions and object poses only (fast, small)."""
    image_size: tuple[int, int] = (320, 240)
    """Rendered image width and height (pixels)."""
    video_codec: Literal["h264", "hevc", "libsvtav1"] = "h264"
    """Video codec (a software encoder; never 'auto', which picks a GPU encoder)."""
    rotation: Literal["quat", "rot6d"] = "quat"
    """Orientations in observation.state, observation.environment_state and action: sign-continuous
    quaternions (w x y z) or the continuous 6-D representation (the rotation matrix's first two columns)."""
    overwrite: bool = False
    """Replace an existing dataset at --out (only once the new one is complete)."""

    def run(self) -> int:
        # lazy: the library loads when the command runs, so `lndf --help` stays light
        from lndf.dataset import DatasetError, export_demos
        from lndf.demos import generate_oracle_demos

        if self.out.exists() and not self.overwrite:
            raise DatasetError(f"{self.out} already exists; choose another --out or pass --overwrite")
        t0 = time.perf_counter()
        demos = generate_oracle_demos(self.task, self.count, self.seed, pose_kind=self.pose, backend=self.backend)
        t1 = time.perf_counter()
        export_demos(demos, self.out, repo_id=self.repo_id or f"local/{self.task}_oracle",
                     cameras=list(self.cameras) if self.video else [], image_size=self.image_size,
                     video_codec=self.video_codec, rotation=self.rotation, overwrite=self.overwrite)
        t2 = time.perf_counter()
        frames = sum(len(d.trajectory) for d in demos)
        print(f"wrote {len(demos)} verified {self.task} demos ({frames} frames) to {self.out} in {t2 - t0:.1f} s "
              f"(demos {t1 - t0:.1f} s, dataset {t2 - t1:.1f} s: {frames / max(t2 - t1, 1e-9):.0f} frames/s)")
        return 0


@dataclass
class List:
    """List the demos (episodes) of a demo dataset: task, object, scale, pose, frames, success."""

    dataset: tyro.conf.Positional[Path]
    """A LeRobot dataset written by lndf (studio, `lndf demos oracle`, `lndf dataset ...`)."""

    def run(self) -> int:
        # lazy: the library loads when the command runs, so `lndf --help` stays light
        from lndf.dataset import load_demos

        for i, d in enumerate(load_demos(self.dataset)):
            t = d.trajectory
            print(f"episode {i:3d}  {d.task}  {d.object_ref.get('object_id')} x{d.object_ref.get('scale', 1.0):.3f}  "
                  f"{d.pose_kind}  cloud {len(d.cloud_world)} pts  {len(t)} frames @ {t.fps:.0f} fps  "
                  f"success={t.success}")
        return 0


@dataclass
class Ship(ShipConfig):
    __doc__ = ShipConfig.__doc__

    def run(self) -> int:
        # lazy: the library loads when the command runs, so `lndf --help` stays light
        from lndf.dataset import write_shipped

        for task, r in write_shipped(self).items():
            print(f"{task}: {r['episodes']} demos, {r['frames']} frames, {r['size_mb']} MB in {r['seconds']} s "
                  f"-> {r['path']}")
        return 0


DemosCommand = Union[
    Annotated[Oracle, tyro.conf.subcommand("oracle")],
    Annotated[List, tyro.conf.subcommand("list")],
    Annotated[Ship, tyro.conf.subcommand("ship")],
]
