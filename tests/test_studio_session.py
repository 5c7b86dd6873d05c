"""The session folder shared by studios: one live studio per session (``session.lock``), a
stale lock taken over, and demo ids that two writers can never share (issue 24, defect 3: two
studios on one session both named a demo ``demo_002``; one episode was orphaned)."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import threading

import pytest

from lndf.dataset import load_demos
from studio._session import LOCK_NAME, Session, SessionLocked


def test_a_second_session_on_a_locked_folder_is_refused_in_one_line(tmp_path):
    first = Session(tmp_path / "s", "bottle_shelf")
    lock = json.loads((tmp_path / "s" / LOCK_NAME).read_text())
    assert lock["pid"] == os.getpid() and lock["host"] == socket.gethostname()
    with pytest.raises(SessionLocked) as refused:
        Session(tmp_path / "s", "bottle_shelf")
    message = str(refused.value)
    assert "\n" not in message and str(tmp_path / "s") in message and f"pid {os.getpid()}" in message
    assert "stop that studio" in message and "--session" in message
    first.close()
    assert not (tmp_path / "s" / LOCK_NAME).exists()
    Session(tmp_path / "s", "bottle_shelf").close()


def test_a_stale_lock_from_a_dead_process_is_taken_over_with_a_notice(tmp_path):
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    (tmp_path / LOCK_NAME).write_text(json.dumps({"pid": gone.pid, "host": socket.gethostname(), "start": "1"}))
    session = Session(tmp_path, "bottle_shelf")
    assert f"pid {gone.pid}" in session.notice and "took over" in session.notice
    assert json.loads((tmp_path / LOCK_NAME).read_text())["pid"] == os.getpid()
    session.close()
    # A live pid whose start time differs is a reused pid: the holder is gone too.
    (tmp_path / LOCK_NAME).write_text(json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "start": "0"}))
    session = Session(tmp_path, "bottle_shelf")
    assert "took over" in session.notice
    session.close()
    # A lock from another host cannot be checked from here: refused, naming the host.
    (tmp_path / LOCK_NAME).write_text(json.dumps({"pid": 1, "host": "elsewhere"}))
    with pytest.raises(SessionLocked, match="pid 1 on elsewhere"):
        Session(tmp_path, "bottle_shelf")


def test_two_writers_on_one_session_never_share_a_demo_id_or_drop_a_demo(tmp_path, bottle_demos):
    """Even without the lock (two hosts on a shared folder, a hand-deleted lock), writers that
    each hold a stale copy of the session never reuse an id or an episode, and neither's demo
    is lost from ``session.json``."""
    demos = load_demos(bottle_demos)
    a = Session(tmp_path, "bottle_shelf", lock=False)
    b = Session(tmp_path, "bottle_shelf", lock=False)  # opened before a records: its copy is stale
    first = a.add_demo(demos[0])
    second = b.add_demo(demos[1])
    assert (first.demo_id, second.demo_id) == ("demo_000", "demo_001")
    assert (first.episode_index, second.episode_index) == (0, 1)
    a.save()  # a's next save (any pose change) keeps b's demo
    c = Session(tmp_path, "bottle_shelf", lock=False)
    assert [d.demo_id for d in c.state.demos] == ["demo_000", "demo_001"]
    assert [d.episode_index for d in c.state.demos] == [0, 1] and len(c.load_demos()) == 2

    # The same demo from two writers at once (threads: flock serialises them as it does two
    # processes): one records it, the other sees it on disk and is told it is identical.
    errors = []

    def record(session):
        try:
            session.add_demo(demos[2])
        except Exception as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=record, args=(s,)) for s in (a, b)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    final = Session(tmp_path, "bottle_shelf", lock=False)
    assert [d.demo_id for d in final.state.demos] == ["demo_000", "demo_001", "demo_002"], errors
    assert len(errors) == 1 and "identical to demo_002" in str(errors[0])
    assert len(final.load_demos()) == 3
    assert sorted(p.name for p in (tmp_path / ".demo_ids").iterdir()) == ["demo_000", "demo_001", "demo_002"]


def test_a_claimed_demo_id_is_never_handed_out_again(tmp_path, bottle_demos):
    """The id is claimed with O_EXCL: one left by a writer whose session.json was lost is skipped."""
    (tmp_path / ".demo_ids").mkdir()
    (tmp_path / ".demo_ids" / "demo_000").touch()
    session = Session(tmp_path, "bottle_shelf")
    assert session.add_demo(load_demos(bottle_demos, episodes=[0])[0]).demo_id == "demo_001"
    session.close()
