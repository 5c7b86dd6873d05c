"""``lndf studio``: the studio's command (light to import; the app loads inside ``run``)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass
class StudioCommand:
    """Start the demo-authoring studio and print its URL; stop with Ctrl-C."""

    host: str = "127.0.0.1"
    """Interface to bind; anything but 127.0.0.1 exposes the studio to the network (a warning says so)."""
    port: int = 8080
    """Port of the web page."""
    task: str = "mug_rack"
    """Task to author demos for: mug_rack, bowl_shelf, bottle_shelf or handle_grasp."""
    session: Path = Path("lndf-studio-session")
    """Session folder (created; restored on restart)."""
    export_video: bool = True
    """Export writes RGB video of the four scene cameras and the wrist camera; --no-export-video: states only."""

    def run(self) -> int:
        import time

        from studio.app import StudioConfig, serve

        studio = serve(StudioConfig(self.host, self.port, self.task, self.session, self.export_video))
        try:
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            print("stopping the studio")
        finally:
            studio.close()
        return 0
