"""What ``lndf studio`` is asked to serve (light: the CLI parses it without loading the app)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from lndf.errors import ParameterError
from lndf.tasks import TASK_NAMES, TaskName

__all__ = ["StudioConfig"]


@dataclass(frozen=True)
class StudioConfig:
    """Start the demo-authoring studio and print its URL; stop with Ctrl-C."""

    host: str = "127.0.0.1"
    """Interface to bind; anything but 127.0.0.1 exposes the studio to the network (a warning says so)."""
    port: int = 8080
    """TCP port of the web page (refused, not moved, when it is taken)."""
    task: TaskName = "mug_rack"
    """Task to author demos for."""
    session: Path = Path("lndf-studio-session")
    """Session folder: demos, uploads and exports are kept here and restored on restart."""
    export_video: bool = True
    """Export writes RGB video of the four scene cameras and the wrist camera (Record never
    renders); --no-export-video: states only."""

    def validate(self) -> None:
        if self.task not in TASK_NAMES:
            raise ParameterError(f"unknown task {self.task!r}; choose one of {', '.join(TASK_NAMES)}")
        if not 0 <= self.port <= 65535:
            raise ParameterError(f"port must be in 0..65535, got {self.port}")
