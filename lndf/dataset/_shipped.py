"""The demo datasets the project ships in ``datasets/`` at the top of the repository: for each
task, the 10 oracle demos (seed 0, upright) that ``lndf eval``, ``lndf transfer`` and
``lndf dataset generate`` use by default, as LeRobot datasets with their cards.

``lndf demos ship`` (``lndf.dataset._export.write_shipped``) regenerates them (deterministically: demo ``i`` of a task depends only on
the seed and ``i``); ``shipped_demo_dir`` finds a task's dataset when the package runs from a
checkout of the repository (an installed wheel has no ``datasets/`` and falls back to
generating the same demos once into a cache).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from lndf.tasks import TASK_NAMES, TaskName

__all__ = ["SHIPPED_DIR", "ShipConfig", "SHIPPED_COUNT", "SHIPPED_SEED", "SHIPPED_IMAGE_SIZE", "shipped_demo_dir",
           "shipped_repo_id"]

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
    tasks: tuple[TaskName, ...] = TASK_NAMES
    """Tasks to regenerate."""
    video: bool = True
    """Store camera video; --no-video writes states, actions and object poses only."""
