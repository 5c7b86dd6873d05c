"""The studio's session folder: what is on screen, the recorded demos (``demos/``, a LeRobot
dataset that every Record appends to; delete and undo only change which episodes count), uploads
and exports.

Everything the studio writes stays inside the session folder: paths from the page are resolved
against it and refused if they escape. ``session.json`` is rewritten atomically after every
change, so a crash loses at most the action in flight, and a restart restores the session.
"""

from __future__ import annotations

import json
import os
import re
import tempfile
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from lndf.errors import LndfError
from lndf.objects.io import READ_FORMATS

FORMAT = "lndf-studio-session"
VERSION = 1
MAX_UPLOAD_BYTES = 50 * 1024 * 1024
"""Largest mesh upload accepted (50 MB)."""


MAX_UPLOAD_STEM = 100
"""Characters of an uploaded file's name kept before its extension."""


class SessionError(LndfError):
    """A request the session refuses (a path outside it, an oversized or wrong-type upload)."""


@dataclass
class ObjectChoice:
    """What object is in the scene: a procedural one or a mesh file in the session."""

    kind: str = "procedural"
    category: str = "mug"
    seed: int = 1_000_000
    scale: float = 1.0
    mesh_file: str | None = None
    """For kind == "mesh": path relative to the session folder."""
    handle: dict[str, Any] | None = None
    """HandleSpec fields if a handle was attached in the studio."""


@dataclass
class DemoEntry:
    demo_id: str
    episode_index: int
    """Episode of the session's demo dataset (``demos/``, a LeRobot dataset)."""
    uid: int
    """Content hash of the demo (``lndf.dataset.export.episode_uid``): the same demo, the same uid."""
    created: float
    object_id: str
    grasp_success: bool
    place_success: bool | None


@dataclass
class SessionState:
    task: str = "mug_rack"
    object: ObjectChoice = field(default_factory=ObjectChoice)
    T_world_tcp: list[list[float]] | None = None
    opening_m: float = 0.08
    T_world_obj_place: list[list[float]] | None = None
    demos: list[DemoEntry] = field(default_factory=list)
    deleted: list[DemoEntry] = field(default_factory=list)
    """Deleted demos (files kept) so that delete can be undone."""
    undo: list[list[str]] = field(default_factory=list)
    """Stack of ["record" | "delete", demo_id]."""
    next_demo: int = 0


class Session:
    """A session folder and its state. All methods are thread-safe."""

    def __init__(self, root: str | os.PathLike, task: str | None = None):
        self.root = Path(root).resolve()
        self.root.mkdir(parents=True, exist_ok=True)
        self._lock = threading.RLock()
        self.state = self._load()
        if task is not None and task != self.state.task:
            if self.state.demos:
                raise SessionError(f"{self.root} holds {len(self.state.demos)} demos of task {self.state.task!r}; "
                                   f"use another --session folder for {task!r}")
            self.state.task = task
            self.save()

    # -- persistence ------------------------------------------------------------------------
    @property
    def state_path(self) -> Path:
        return self.root / "session.json"

    def _load(self) -> SessionState:
        if not self.state_path.exists():
            return SessionState()
        try:
            raw = json.loads(self.state_path.read_text())
        except json.JSONDecodeError as exc:
            raise SessionError(f"{self.state_path} is corrupt ({exc}); move it away to start a fresh session") from None
        if raw.get("format") != FORMAT:
            raise SessionError(f"{self.state_path} is not a studio session file")
        s = raw["state"]
        state = SessionState(**{k: v for k, v in s.items() if k not in ("object", "demos", "deleted")})
        state.object = ObjectChoice(**s.get("object", {}))
        state.demos = [DemoEntry(**d) for d in s.get("demos", [])]
        state.deleted = [DemoEntry(**d) for d in s.get("deleted", [])]
        return state

    def save(self) -> None:
        with self._lock:
            blob = json.dumps({"format": FORMAT, "version": VERSION, "saved": time.time(), "state": asdict(self.state)},
                              indent=1)
            fd, tmp = tempfile.mkstemp(dir=self.root, prefix=".session.", suffix=".json")
            with os.fdopen(fd, "w") as f:
                f.write(blob)
            os.replace(tmp, self.state_path)

    # -- paths --------------------------------------------------------------------------------
    def resolve(self, path: str | os.PathLike) -> Path:
        """``path`` (relative to the session, or absolute) if it lies inside the session folder."""
        p = Path(path)
        full = (p if p.is_absolute() else self.root / p).resolve()
        if full != self.root and self.root not in full.parents:
            raise SessionError(f"{path}: outside the session folder {self.root}; copy the file into it first")
        return full

    def relative(self, path: Path) -> str:
        return str(self.resolve(path).relative_to(self.root))

    # -- uploads ------------------------------------------------------------------------------
    def store_upload(self, name: str, content: bytes) -> Path:
        """Save an uploaded mesh into ``uploads/`` after checking its size, type and contents."""
        from lndf.objects.io import read_mesh_file

        if len(content) > MAX_UPLOAD_BYTES:
            raise SessionError(f"{name[:60]}: {len(content) / 1e6:.1f} MB is over the "
                               f"{MAX_UPLOAD_BYTES // 2**20} MB upload limit")
        safe = re.sub(r"[^A-Za-z0-9._-]", "_", Path(name).name).lstrip(".") or "upload"
        suffix = Path(safe).suffix.lower()
        # File systems take names of at most 255 bytes: a long upload name is shortened.
        safe = Path(safe).stem[:MAX_UPLOAD_STEM] + Path(safe).suffix
        if suffix not in READ_FORMATS:
            raise SessionError(f"{name[:60]}: not a mesh file; upload one of {', '.join(READ_FORMATS)}")
        folder = self.resolve("uploads")
        folder.mkdir(exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=".upload.", suffix=suffix)
        with os.fdopen(fd, "wb") as f:
            f.write(content)
        try:
            read_mesh_file(tmp)
        except LndfError as exc:
            os.remove(tmp)
            raise SessionError(f"{name[:60]}: {str(exc).split(': ', 1)[-1]}") from None
        target = folder / safe
        try:
            os.replace(tmp, target)
        except OSError as exc:
            os.remove(tmp)
            raise SessionError(f"{name[:60]}: could not be stored as {target.name} ({exc.strerror})") from None
        return target

    # -- demos --------------------------------------------------------------------------------
    @property
    def demos_dir(self) -> Path:
        return self.resolve("demos")

    def add_demo(self, demo) -> DemoEntry:
        """Append ``demo`` to the session's demo dataset (a LeRobot dataset, written atomically)."""
        from lndf.dataset import append_demos, dataset_info, export_demos
        from lndf.dataset.export import episode_uid

        uid = episode_uid(demo)
        with self._lock:
            for entry in self.state.demos:
                if entry.uid == uid:
                    raise SessionError(f"this demo is identical to {entry.demo_id}; change the grasp or the placement")
            for entry in self.state.deleted:
                if entry.uid == uid:  # recorded before, then deleted or undone: bring it back
                    self.state.deleted.remove(entry)
                    self.state.demos.append(entry)
                    self.state.demos.sort(key=lambda d: d.demo_id)
                    self.state.undo.append(["record", entry.demo_id])
                    self.save()
                    return entry
            if (self.demos_dir / "meta" / "info.json").is_file():
                index = int(dataset_info(self.demos_dir)["episodes"])
                append_demos(self.demos_dir, [demo], progress=False)
            else:
                index = 0
                export_demos([demo], self.demos_dir, repo_id="local/lndf_studio_session", progress=False)
            demo_id = f"demo_{self.state.next_demo:03d}"
            traj = demo.trajectory
            entry = DemoEntry(demo_id, index, uid, time.time(), demo.object_ref.get("object_id", "?"),
                              bool(traj.grasp_success), None if traj.place_success is None else bool(traj.place_success))
            self.state.demos.append(entry)
            self.state.next_demo += 1
            self.state.undo.append(["record", demo_id])
            self.save()
            return entry

    def delete_demo(self, demo_id: str) -> None:
        with self._lock:
            entry = self._find(demo_id)
            self.state.demos.remove(entry)
            self.state.deleted.append(entry)
            self.state.undo.append(["delete", demo_id])
            self.save()

    def undo(self) -> str | None:
        """Undo the last record or delete; returns what was undone."""
        with self._lock:
            if not self.state.undo:
                return None
            action, demo_id = self.state.undo.pop()
            if action == "record":
                entry = self._find(demo_id)
                self.state.demos.remove(entry)
                self.state.deleted.append(entry)
            else:
                entry = next(d for d in self.state.deleted if d.demo_id == demo_id)
                self.state.deleted.remove(entry)
                self.state.demos.append(entry)
                self.state.demos.sort(key=lambda d: d.demo_id)
            self.save()
            return f"{action} {demo_id}"

    def load_demo(self, demo_id: str):
        from lndf.dataset import load_demos

        return load_demos(self.demos_dir, episodes=[self._find(demo_id).episode_index])[0]

    def load_demos(self) -> list:
        """The session's current demos (deleted ones left out), in recording order."""
        from lndf.dataset import load_demos

        entries = list(self.state.demos)
        if not entries:
            return []
        return load_demos(self.demos_dir, episodes=[e.episode_index for e in entries])

    def _find(self, demo_id: str) -> DemoEntry:
        for d in self.state.demos:
            if d.demo_id == demo_id:
                return d
        raise SessionError(f"no demo {demo_id!r} in this session")
