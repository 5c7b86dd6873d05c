"""The studio's session folder: what is on screen, the recorded demos (``demos/``, a LeRobot
dataset that every Record appends to; delete and undo only change which episodes count), uploads
and exports.

Everything the studio writes stays inside the session folder: paths from the page are resolved
against it and refused if they escape. ``session.json`` is rewritten atomically after every
change, so a crash loses at most the action in flight, and a restart restores the session.

One studio at a time works on a session: ``session.lock`` names the process that holds it (pid,
host, the process's start time), and a second studio is refused. A lock left by a process that
is gone is taken over, with a notice. Even without that lock (a second studio started on
another host that shares the folder, or a hand-deleted lock), the demo list is changed only
inside a short ``flock`` on ``.registry.lock`` that re-reads it from disk first: two writers get
different demo ids and episodes, and neither's demo is dropped from ``session.json``.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import re
import socket
import tempfile
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from lndf.dataset import append_demos, dataset_info, export_demos, load_demos
from lndf.dataset import episode_uid
from lndf.errors import LndfError
from lndf.objects import READ_FORMATS
from lndf.objects import read_mesh_file
from lndf.tasks import get_task

FORMAT = "lndf-studio-session"
VERSION = 1
MAX_UPLOAD_BYTES = 50 * 1024 * 1024
"""Largest mesh upload accepted (50 MB)."""


MAX_UPLOAD_STEM = 100
"""Characters of an uploaded file's name kept before its extension."""


class SessionError(LndfError):
    """A request the session refuses (a path outside it, an oversized or wrong-type upload)."""


class SessionLocked(SessionError):
    """Another live studio holds the session folder."""


LOCK_NAME = "session.lock"
_REGISTRY_FIELDS = ("demos", "deleted", "undo", "next_demo")
"""The parts of the state that every studio on the folder shares (the rest is what one page shows)."""


def _process_start(pid: int) -> str | None:
    """Start time of process ``pid`` in clock ticks since boot (Linux ``/proc``), or None if
    there is no such process. With the pid it tells a live holder from a reused pid."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return stat.rsplit(")", 1)[1].split()[19]


def _alive(pid: int, start: str | None) -> bool:
    """Whether the lock holder ``pid`` still runs. Without ``/proc`` it cannot be told: taken as
    alive (the user is told which lock file to delete)."""
    if not Path("/proc/self/stat").exists():
        return True
    now = _process_start(pid)
    return now is not None and (start is None or now == start)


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
    """Content hash of the demo (``lndf.dataset.episode_uid``): the same demo, the same uid."""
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

    def __init__(self, root: str | os.PathLike, task: str | None = None, lock: bool = True):
        self.root = Path(root).resolve()
        self.root.mkdir(parents=True, exist_ok=True)
        self._lock = threading.RLock()
        self.notice = ""
        """Something the user should be told about opening the session (a stale lock taken over)."""
        self._holds_lock = False
        if lock:
            self._acquire()
        try:
            fresh = not self.state_path.exists()
            self.state = self._load()
            if task is not None and (fresh or task != self.state.task):
                if self.state.demos:
                    raise SessionError(f"{self.root} holds {len(self.state.demos)} demos of task {self.state.task!r}; "
                                       f"use another --session folder for {task!r}")
                self.state.task = task
                self.state.object = ObjectChoice(category=get_task(task).demo_category)  # the bowl task starts with a bowl
                self.save()
        except BaseException:
            self.close()
            raise

    # -- the session lock -------------------------------------------------------------------
    @property
    def lock_path(self) -> Path:
        return self.root / LOCK_NAME

    def _acquire(self) -> None:
        """Take ``session.lock`` (created with O_EXCL, so of two studios starting at once one
        wins), or refuse if a live studio holds it; a lock whose process is gone is taken over."""
        me = {"pid": os.getpid(), "host": socket.gethostname(), "start": _process_start(os.getpid()),
              "since": time.time()}
        for _ in range(3):
            try:
                fd = os.open(self.lock_path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
            except FileExistsError:
                holder = self._read_lock()
                if holder is None:  # being written by a studio starting right now, or garbage
                    time.sleep(0.05)
                    holder = self._read_lock()
                host = holder.get("host", "?") if holder else "?"
                pid = holder.get("pid") if holder else None
                if holder and host == me["host"] and isinstance(pid, int) and not _alive(pid, holder.get("start")):
                    self.notice = f"took over the lock of a studio that is gone (pid {pid} on {host})"
                    with contextlib.suppress(FileNotFoundError):
                        os.remove(self.lock_path)
                    continue
                where = f"pid {pid} on {host}" if holder else "a lock file that cannot be read"
                raise SessionLocked(f"session {self.root} is open in another studio ({where}); stop that studio, "
                                    f"or pass another --session folder (if it is gone, delete {self.lock_path})")
            with os.fdopen(fd, "w") as f:
                json.dump(me, f)
            self._holds_lock = True
            return
        raise SessionLocked(f"session {self.root}: could not take {self.lock_path}; is another studio starting?")

    def _read_lock(self) -> dict | None:
        try:
            holder = json.loads(self.lock_path.read_text())
        except (OSError, ValueError):
            return None
        return holder if isinstance(holder, dict) else None

    def close(self) -> None:
        """Give the session lock back (only if this session holds it)."""
        if self._holds_lock:
            holder = self._read_lock()
            if holder and holder.get("pid") == os.getpid():
                with contextlib.suppress(FileNotFoundError):
                    os.remove(self.lock_path)
            self._holds_lock = False

    @contextlib.contextmanager
    def _registry(self):
        """Change the demo list: under an exclusive ``flock`` (across processes), re-read it
        from ``session.json`` first and save after. Keeps two writers from reusing a demo id or
        dropping each other's demo even if both work on the folder."""
        with self._lock, open(self.root / ".registry.lock", "a+") as lockfile:
            fcntl.flock(lockfile, fcntl.LOCK_EX)
            try:
                self._refresh_registry()
                yield
                self._write()
            finally:
                fcntl.flock(lockfile, fcntl.LOCK_UN)

    def _refresh_registry(self) -> None:
        if not self.state_path.exists():
            return
        disk = self._load()
        for name in _REGISTRY_FIELDS:
            setattr(self.state, name, getattr(disk, name))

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
        """Write what is on screen, with the demo list as it is on disk (another writer's demos
        are kept)."""
        with self._registry():
            pass

    def _write(self) -> None:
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
        try:  # nothing half-written stays: the temp file goes whatever fails (a full disk included)
            with os.fdopen(fd, "wb") as f:
                f.write(content)
            read_mesh_file(tmp)
        except LndfError as exc:
            os.remove(tmp)
            raise SessionError(f"{name[:60]}: {str(exc).split(': ', 1)[-1]}") from None
        except BaseException:
            os.remove(tmp)
            raise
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
        uid = episode_uid(demo)
        with self._registry():
            for entry in self.state.demos:
                if entry.uid == uid:
                    raise SessionError(f"this demo is identical to {entry.demo_id}; change the grasp or the placement")
            for entry in self.state.deleted:
                if entry.uid == uid:  # recorded before, then deleted or undone: bring it back
                    self.state.deleted.remove(entry)
                    self.state.demos.append(entry)
                    self.state.demos.sort(key=lambda d: d.demo_id)
                    self.state.undo.append(["record", entry.demo_id])
                    return entry
            demo_id = self._claim_demo_id()
            if (self.demos_dir / "meta" / "info.json").is_file():
                index = int(dataset_info(self.demos_dir)["episodes"])
                append_demos(self.demos_dir, [demo], progress=False)
            else:
                index = 0
                export_demos([demo], self.demos_dir, repo_id="local/lndf_studio_session", progress=False)
            traj = demo.trajectory
            entry = DemoEntry(demo_id, index, uid, time.time(), demo.object_ref.get("object_id", "?"),
                              bool(traj.grasp_success), None if traj.place_success is None else bool(traj.place_success))
            self.state.demos.append(entry)
            self.state.undo.append(["record", demo_id])
            return entry

    def _claim_demo_id(self) -> str:
        """The next free demo id, claimed by creating ``.demo_ids/<id>`` with O_EXCL: the file
        system gives each id to one writer only, whatever else goes wrong."""
        folder = self.root / ".demo_ids"
        folder.mkdir(exist_ok=True)
        while True:
            demo_id = f"demo_{self.state.next_demo:03d}"
            self.state.next_demo += 1
            try:
                os.close(os.open(folder / demo_id, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644))
            except FileExistsError:
                continue
            return demo_id

    def delete_demo(self, demo_id: str) -> None:
        with self._registry():
            entry = self._find(demo_id)
            self.state.demos.remove(entry)
            self.state.deleted.append(entry)
            self.state.undo.append(["delete", demo_id])

    def undo(self) -> str | None:
        """Undo the last record or delete; returns what was undone."""
        with self._registry():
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
            return f"{action} {demo_id}"

    def load_demo(self, demo_id: str):
        return load_demos(self.demos_dir, episodes=[self._find(demo_id).episode_index])[0]

    def load_demos(self) -> list:
        """The session's current demos (deleted ones left out), in recording order."""
        entries = list(self.state.demos)
        if not entries:
            return []
        return load_demos(self.demos_dir, episodes=[e.episode_index for e in entries])

    def _find(self, demo_id: str) -> DemoEntry:
        for d in self.state.demos:
            if d.demo_id == demo_id:
                return d
        raise SessionError(f"no demo {demo_id!r} in this session")
