"""The ``lndf`` command line as a user meets it: the help texts (snapshots: a change to an option
shows up here as a diff) and wrong invocations, each refused with one message before anything
heavy loads or any server starts.

Regenerate the snapshots after an intended change with ``LNDF_UPDATE_SNAPSHOTS=1 pytest
tests/test_cli.py``."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

SNAPSHOTS = Path(__file__).parent / "snapshots" / "cli"
ENV = {**os.environ, "COLUMNS": "100", "NO_COLOR": "1", "TERM": "dumb"}
"""A fixed width and no colour, so the help renders the same on any terminal."""


def _lndf(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "lndf.cli", *args], capture_output=True, text=True, env=ENV,
                          cwd=cwd, timeout=120)


def _matches_snapshot(name: str, text: str) -> None:
    path = SNAPSHOTS / f"{name}.txt"
    if os.environ.get("LNDF_UPDATE_SNAPSHOTS") == "1":
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    assert path.is_file(), f"no snapshot {path}; run with LNDF_UPDATE_SNAPSHOTS=1 to write it"
    assert text == path.read_text(), f"{' '.join(name.split('__'))} --help changed; check it, then update {path}"


HELP = [(), ("studio",), ("eval",), ("eval", "column"), ("eval", "suite"), ("dataset", "generate"), ("train",),
        ("train", "cpu-elndf"), ("model", "eval"), ("transfer",), ("objects", "add-handle")]


@pytest.mark.parametrize("command", HELP, ids=lambda c: " ".join(c) or "lndf")
def test_help_matches_its_snapshot(command):
    result = _lndf(*command, "--help")
    assert result.returncode == 0, result.stderr
    _matches_snapshot("__".join(command) or "lndf", result.stdout)


WRONG = [
    # (arguments, what stderr must say)
    (("studio", "--task", "foo"), "invalid choice 'foo' for argument '--task'"),
    (("studio", "--port", "70000"), "lndf: error: port must be in 0..65535, got 70000"),
    (("eval", "--task", "mug_rack", "--out", "out"), "column"),  # the old one-command form names the new ones
    (("eval", "column", "--task", "mug_rack", "--out", "out"), "lndf: error: give exactly one of --test-class or --objects"),
    (("eval", "column", "--task", "mug_rack", "--test-class", "teapot", "--out", "out"), "invalid choice 'teapot'"),
    (("eval", "column", "--task", "mug_rack", "--test-class", "mug", "--out", "out", "--address", "auto"),
     "lndf: error: --address auto is for --backend ray"),
    (("eval", "column", "--task", "mug_rack", "--test-class", "mug", "--out", "out", "--checkpoint", "nope.pt"),
     "lndf: error: nope.pt: no such checkpoint file"),
    (("eval", "suite", "--methods", "magic", "--out", "out"), "invalid choice 'magic'"),
    (("eval", "suite", "--out", "out", "--trials", "0"), "lndf: error: trials must be >= 1, got 0"),
    (("dataset", "generate", "--task", "mug_rack", "--count", "0", "--test-class", "mug", "--out", "gen"),
     "lndf: error: count must be >= 1, got 0"),
    (("train", "--out", "out"), "Unrecognized or misplaced options"),  # no preset named
    (("train", "cpu-lndf", "--out", "out", "--steps", "0"), "lndf: error: TrainConfig.steps must be >= 1, got 0"),
    (("train", "cpu-lndf", "--out", "out", "--cross-view"),
     "lndf: error: cross_view needs training and validation data with a second view: add --data.second-view"),
    (("model", "eval", "--split", "val", "--objects-per-category", "0"),
     "lndf: error: HealthConfig.objects_per_category must be >= 1, got 0"),
]


@pytest.mark.parametrize(("args", "says"), WRONG, ids=lambda a: " ".join(a) if isinstance(a, tuple) else "")
def test_a_wrong_invocation_is_refused_with_one_message_and_nothing_written(tmp_path, args, says):
    result = _lndf(*args, cwd=tmp_path)
    assert result.returncode == 2, (result.stdout, result.stderr)
    assert says in " ".join(result.stderr.split()), result.stderr
    assert "Traceback" not in result.stderr
    assert result.stdout == "", "nothing (no server banner) is printed before the refusal"
    assert list(tmp_path.iterdir()) == [], "nothing is written"
    if result.stderr.startswith("lndf: error:"):
        assert result.stderr.count("\n") == 1, "one line"


def test_help_piped_into_a_reader_that_stops_early_ends_quietly():
    """``lndf eval suite --help | head -1``: the reader is gone before the help is written (the
    read end closed at once, so every write meets a broken pipe)."""
    read_end, write_end = os.pipe()
    os.close(read_end)
    proc = subprocess.Popen([sys.executable, "-m", "lndf.cli", "eval", "suite", "--help"], stdout=write_end,
                            stderr=subprocess.PIPE, env=ENV)
    os.close(write_end)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0 and b"Traceback" not in err and b"BrokenPipe" not in err, err.decode()
