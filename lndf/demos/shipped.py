"""The demo datasets the project ships in ``datasets/`` at the top of the repository: for each
task, the 10 oracle demos (seed 0, upright) that ``lndf eval``, ``lndf transfer`` and
``lndf dataset generate`` use by default, as LeRobot datasets with their cards.

``lndf demos ship`` regenerates them (deterministically: demo ``i`` of a task depends only on
the seed and ``i``); ``default_demo_dir`` finds a task's dataset when the package runs from a
checkout of the repository (an installed wheel has no ``datasets/`` and falls back to
generating the same demos once into a cache).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

__all__ = ["SHIPPED_DIR", "ShipConfig", "SHIPPED_COUNT", "SHIPPED_SEED", "SHIPPED_IMAGE_SIZE", "shipped_demo_dir",
           "shipped_repo_id", "write_shipped"]

SHIPPED_DIR = Path(__file__).resolve().parents[2] / "datasets"
"""``datasets/`` beside the ``lndf`` package in a checkout of the repository."""
SHIPPED_COUNT = 10
SHIPPED_SEED = 0
SHIPPED_IMAGE_SIZE = (128, 96)
"""Width and height of the shipped videos: small enough to commit (all five cameras), enough to
see the gripper, object and fixture."""


def shipped_repo_id(task: str) -> str:
    return f"lndf/{task}_oracle"


def shipped_demo_dir(task: str, root: Path | None = None) -> Path | None:
    """The shipped dataset of ``task`` if it is there (a checkout of the repository), else None."""
    folder = (SHIPPED_DIR if root is None else Path(root)) / task
    return folder if (folder / "meta" / "info.json").is_file() else None


@dataclass
class ShipConfig:
    """Regenerate the demo datasets shipped in datasets/: each task's 10 oracle demos (seed 0,
    upright; the demos lndf eval, lndf transfer and lndf dataset generate use by default) as a
    LeRobot dataset with video of the four scene cameras and the wrist camera at 128x96."""

    out: Path = SHIPPED_DIR
    """Folder that holds one dataset per task (replaced only once each new one is complete)."""
    tasks: tuple[Literal["mug_rack", "bowl_shelf", "bottle_shelf", "handle_grasp"], ...] = (
        "mug_rack", "bowl_shelf", "bottle_shelf", "handle_grasp")
    """Tasks to regenerate."""
    video: bool = True
    """Store camera video; --no-video writes states, actions and object poses only."""


def write_shipped(cfg: ShipConfig) -> dict[str, dict]:
    """Generate and write the datasets; per task: path, episodes, frames, MB and seconds."""
    from lndf.dataset import dataset_info, export_demos
    from lndf.demos.generate import generate_oracle_demos
    from lndf.tasks import get_task

    for task in cfg.tasks:
        get_task(task)  # an unknown task fails before anything is generated
    report = {}
    for task in cfg.tasks:
        t0 = time.perf_counter()
        demos = generate_oracle_demos(task, SHIPPED_COUNT, SHIPPED_SEED)
        out = export_demos(demos, Path(cfg.out) / task, repo_id=shipped_repo_id(task),
                           cameras="all" if cfg.video else (), image_size=SHIPPED_IMAGE_SIZE, overwrite=True)
        info = dataset_info(out)
        report[task] = {"path": str(out), "episodes": info["episodes"], "frames": info["frames"],
                        "size_mb": info["size_mb"], "seconds": round(time.perf_counter() - t0, 1)}
    return report
