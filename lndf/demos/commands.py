"""``lndf demos ...`` commands."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal, Union

import tyro

TaskName = Literal["mug_rack", "bowl_shelf", "bottle_shelf", "handle_grasp"]


@dataclass
class Oracle:
    """Generate verified oracle demos (landmark grasps/placements checked in simulation)."""

    task: TaskName
    """Task to demonstrate."""
    out: Path
    """Output folder; existing demos in it are kept (the run resumes)."""
    count: int = 10
    """Number of demos."""
    seed: int = 0
    """Seed for objects, scales and poses; the same seed gives the same demos."""
    pose: Literal["upright", "arbitrary"] = "upright"
    """Initial object pose kind."""
    backend: Literal["auto", "gl", "ray"] = "auto"
    """Depth backend for the observed clouds."""

    def run(self) -> int:
        from lndf.demos.generate import generate_oracle_demos

        t0 = time.perf_counter()
        paths = generate_oracle_demos(self.task, self.count, self.seed, self.out, pose_kind=self.pose,
                                      backend=self.backend)
        print(f"wrote {len(paths)} verified {self.task} demos to {self.out} in {time.perf_counter() - t0:.1f} s")
        return 0


@dataclass
class Info:
    """Summarise a folder of demos (task, object, checks, frames)."""

    folder: tyro.conf.Positional[Path]
    """Folder written by ``lndf demos oracle``."""

    def run(self) -> int:
        from lndf.demos.io import load_demo
        from lndf.errors import LndfError

        stems = sorted(p.with_suffix("") for p in self.folder.glob("demo_*.json"))
        if not stems:
            raise LndfError(f"{self.folder}: no demo_*.json files; pass a folder written by 'lndf demos oracle'")
        for stem in stems:
            d = load_demo(stem)
            t = d.trajectory
            print(f"{stem.name}  {d.task}  {d.object_ref.get('object_id')} x{d.object_ref.get('scale', 1.0):.3f}  "
                  f"{d.pose_kind}  cloud {len(d.cloud_world)} pts  {len(t)} frames @ {t.fps:.0f} fps  "
                  f"success={t.success}")
        return 0


DemosCommand = Union[
    Annotated[Oracle, tyro.conf.subcommand("oracle")],
    Annotated[Info, tyro.conf.subcommand("info")],
]
