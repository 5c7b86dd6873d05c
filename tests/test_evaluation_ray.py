"""The Ray backend of batch evaluation and dataset generation, on a 2-CPU local Ray cluster the
tests start: the same records as the local pool, a killed worker retried, a killed driver
resumed, a raising trial recorded, bad input refused in one line.

Functions the workers run are defined inside the tests, so that Ray pickles them by value."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace

import pytest

import lndf.evaluation._runner as runner
from lndf.errors import ParameterError
from lndf.evaluation import EvalConfig, evaluate, evaluate_many, read_records

ray = pytest.importorskip("ray", reason="the cluster extra (scripts/setup.sh installs it)")

from lndf.evaluation._ray_backend import RayBackend, Shared, TaskSetupError  # noqa: E402


@pytest.fixture(scope="module")
def ray_cluster():
    """A local Ray cluster of 2 CPUs for this module; its GCS address."""
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, logging_level="WARNING")
    yield ray.get_runtime_context().gcs_address
    ray.shutdown()


FAST = {"n_init": 2, "iterations": 5, "coarse_candidates": 20, "coarse_points": 50, "loop_points": 100,
        "refine_iterations": 2, "refine_top_k": 1, "cache_resolution": 20}
"""Optimiser settings that make an L-NDF or NDF trial take a second or two (NDF's network
field at every step costs ~10x L-NDF's cached one)."""


def _cheap_factory():
    """``make_transferer`` with cheap transfer settings; nested, so Ray ships it by value."""
    real = runner.make_transferer

    def build(task, method, demos, checkpoint, seed, clearance=False, optimizer=()):
        transferer = real(task, method, demos, checkpoint, seed, clearance, optimizer)
        if method == "geom":
            transferer.geom_config = replace(transferer.geom_config, ransac_max_iterations=20_000)
        else:
            transferer.overrides = dict(FAST)
        return transferer

    return build


def _without_timing(record):
    if isinstance(record, dict):
        return {k: _without_timing(v) for k, v in record.items() if k not in ("seconds", "median_trial_s")}
    return record


def _fake_record(spec, **extra):
    return {"trial": spec.trial, "grasp": {"success": True, "reason": "ok"}, "overall": True, **extra}


def test_ray_gives_the_local_pools_records(tmp_path, bottle_demos, monkeypatch, request):
    """An L-NDF and an NDF trial through Ray tasks: record for record what the local pool of 2
    processes wrote (the pool runs first, before this process holds a Ray; Geom is compared in
    the generation test)."""
    monkeypatch.setattr(runner, "make_transferer", _cheap_factory())

    def columns(root):
        return [EvalConfig(task="bottle_shelf", method=method, pose="upright", trials=1, out=root / method, test_class="bottle", demos=bottle_demos, seed=3)
                for method in ("lndf", "ndf")]

    local = evaluate_many(columns(tmp_path / "local"), workers=2, progress=False)
    request.getfixturevalue("ray_cluster")
    with RayBackend() as backend:
        remote = evaluate_many(columns(tmp_path / "ray"), workers=2, progress=False, backend=backend)
    assert [_without_timing(s) for s in remote] == [_without_timing(s) for s in local]
    for method in ("lndf", "ndf"):
        ours, theirs = (read_records(tmp_path / side / method / "trials.jsonl") for side in ("ray", "local"))
        assert sorted(ours) == [0] and _without_timing(ours[0]) == _without_timing(theirs[0])
        assert "error" not in ours[0] and "T_world_tcp" in ours[0]["grasp"]


def test_a_killed_worker_is_retried_and_a_raising_trial_recorded(tmp_path, ray_cluster, bottle_demos, monkeypatch):
    marker = tmp_path / "killed-once"

    def trial(spec, transferer):
        if spec.trial == 1 and not marker.exists():
            marker.touch()
            os._exit(1)  # the worker process dies mid-trial, once
        if spec.trial == 2:
            raise ValueError("no luck")
        if spec.trial == 3:
            os._exit(1)  # dies on every try
        return _fake_record(spec, pid=os.getpid())

    monkeypatch.setattr(runner, "make_transferer", lambda *args: None)
    monkeypatch.setattr(runner, "run_trial", trial)
    cfg = EvalConfig(task="bottle_shelf", method="geom", pose="upright", trials=4, out=tmp_path / "ev", test_class="bottle", demos=bottle_demos)
    with RayBackend(max_retries=1) as backend:
        summary = evaluate(cfg, progress=False, backend=backend)
    records = read_records(tmp_path / "ev" / "trials.jsonl")
    assert sorted(records) == [0, 1, 2, 3] and summary["trials"] == 4
    assert marker.exists() and records[1]["overall"] is True, "retried after its worker died"
    assert records[2]["error"] == "ValueError: no luck" and records[2]["grasp"]["reason"] == "error"
    assert "WorkerCrashedError after 2 tries" in records[3]["error"], "bounded: max_retries=1"


def test_a_transferer_that_cannot_be_built_stops_the_run(tmp_path, ray_cluster, bottle_demos, monkeypatch):
    def build(*args):
        raise ParameterError("demos of the wrong task")

    monkeypatch.setattr(runner, "make_transferer", build)
    cfg = EvalConfig(task="bottle_shelf", method="geom", pose="upright", trials=2, out=tmp_path / "ev", test_class="bottle", demos=bottle_demos)
    with RayBackend() as backend, pytest.raises(TaskSetupError, match="wrong task"):
        evaluate(cfg, progress=False, backend=backend)
    assert read_records(tmp_path / "ev" / "trials.jsonl") == {}


def test_a_worker_on_another_cpu_code_path_stops_the_run(ray_cluster):
    with RayBackend() as backend:
        ref, code_path = backend.share("value").box
        elsewhere = Shared((ref, dict(code_path, torch="AVX512")))  # as a node with AVX-512 kernels would report
        with pytest.raises(TaskSetupError, match="runs CPU code path .*torch AVX512"):
            list(backend.map(lambda value, arg: arg, [(elsewhere, 0)]))
        assert list(backend.map(lambda value, arg: (value, arg), [(Shared((ref, code_path)), 1)])) == [(0, ("value", 1))]


DRIVER = """
import sys, time
from pathlib import Path

import lndf
import lndf.evaluation._runner as runner
from lndf.evaluation._ray_backend import RayBackend

def slow_trial(spec, transferer):
    time.sleep(0.3)
    return {"trial": spec.trial, "grasp": {"success": True, "reason": "ok"}, "overall": True, "run": "first"}

runner.make_transferer = lambda *args: None
runner.run_trial = slow_trial
out, demos, address = sys.argv[1:]
with RayBackend(address) as backend:
    runner.evaluate(runner.EvalConfig(task="bottle_shelf", method="geom", pose="upright", trials=16, out=Path(out), test_class="bottle", demos=Path(demos)),
                    progress=False, backend=backend)
"""


def test_a_killed_driver_resumes_without_redoing_trials(tmp_path, ray_cluster, bottle_demos, monkeypatch):
    out = tmp_path / "ev"
    log = out / "trials.jsonl"
    driver = subprocess.Popen([sys.executable, "-c", DRIVER, str(out), str(bottle_demos), ray_cluster],
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    # A guard against a hung driver, not a speed check: 4 records take ~50 s on two idle cores
    # and over 120 s when both are busy; a crashed driver is caught at once by poll().
    deadline = time.monotonic() + 600
    while not (log.exists() and len(log.read_text().splitlines()) >= 4):
        assert driver.poll() is None, driver.stderr.read().decode()[-2000:]
        assert time.monotonic() < deadline, "the driver wrote no records"
        time.sleep(0.1)
    driver.send_signal(signal.SIGKILL)
    driver.wait()
    first = read_records(log)
    assert 4 <= len(first) < 16, "killed mid-run"

    monkeypatch.setattr(runner, "make_transferer", lambda *args: None)
    monkeypatch.setattr(runner, "run_trial", lambda spec, t: _fake_record(spec, run="second"))
    cfg = EvalConfig(task="bottle_shelf", method="geom", pose="upright", trials=16, out=out, test_class="bottle", demos=bottle_demos)
    with RayBackend() as backend:
        assert evaluate(cfg, progress=False, backend=backend)["trials"] == 16
    lines = [json.loads(line) for line in log.read_text().splitlines() if line.strip().endswith("}")]
    trials = [r["trial"] for r in lines]
    assert sorted(trials) == list(range(16)), "every trial once: none redone, none lost"
    assert {r["trial"] for r in lines if r["run"] == "first"} == set(first)


def test_generate_through_ray_writes_the_local_pools_dataset(tmp_path, ray_cluster, bottle_demos, monkeypatch):
    """Attempts as Ray tasks, kept in attempt order: the same episodes as one local process."""
    import lndf.evaluation._generate as gen
    from lndf.dataset import load_demos

    monkeypatch.setattr(runner, "make_transferer", _cheap_factory())
    cfg = gen.GenerateConfig(task="bottle_shelf", test_class="bottle", count=1, out=tmp_path / "local", method="geom", demos=bottle_demos, workers=1, seed=5, max_attempts=3)
    local = gen.generate_dataset(cfg, progress=False)
    with RayBackend() as backend:
        remote = gen.generate_dataset(replace(cfg, out=tmp_path / "ray"), progress=False, backend=backend)
    assert (remote.kept, remote.attempts, remote.reasons) == (local.kept, local.attempts, local.reasons)
    if local.kept:
        ours, theirs = load_demos(tmp_path / "ray"), load_demos(tmp_path / "local")
        assert [d.info["attempt"] for d in ours] == [d.info["attempt"] for d in theirs]
        assert [d.object_ref for d in ours] == [d.object_ref for d in theirs]


def test_bad_backend_input_is_one_line(tmp_path, monkeypatch, capsys):
    from lndf.cli import main

    base = ["eval", "column", "--task", "bottle_shelf", "--test-class", "bottle", "--trials", "1", "--out", str(tmp_path / "e")]
    assert main(base + ["--backend", "ray", "--address", "not an address"]) == 2
    assert main(base + ["--address", "auto"]) == 2
    assert main(base + ["--backend", "ray", "--address", "127.0.0.1:1"]) == 2, "no cluster there"
    monkeypatch.setitem(sys.modules, "ray", None)  # as if the cluster extra were not installed
    assert main(base + ["--backend", "ray"]) == 2
    errors = capsys.readouterr().err.strip().splitlines()
    assert len(errors) == 4 and all(e.startswith("lndf: error: ") for e in errors), errors
    assert "--address 'not an address'" in errors[0] and "ray://HOST:PORT" in errors[0]
    assert "--backend ray" in errors[1]
    assert "--address 127.0.0.1:1: nothing answers there" in errors[2] and "ray start --head" in errors[2]
    assert "lndf-studio[cluster]" in errors[3]
    assert not (tmp_path / "e").exists(), "refused before anything was written"
