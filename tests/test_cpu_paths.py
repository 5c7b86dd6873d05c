"""CPU code-path pinning (``lndf._cpu``): it takes effect before numpy and torch load, it can be
turned off, a column resumes only on the path it was started on, and records made on another
CPU are reproduced as far as the libraries allow (docs/evaluation.md, "Same records on other
CPUs")."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

import lndf.evaluation._runner as runner
from lndf import _cpu
from lndf.errors import ParameterError
from lndf.evaluation import EvalConfig, evaluate, read_records

DATA = Path(__file__).parent / "data" / "records_avx2"
REPO = Path(__file__).resolve().parent.parent

pinned = pytest.mark.skipif(_cpu.state().mode != "avx2",
                            reason=f"CPU pinning is {_cpu.state().mode} here ({_cpu.state().why_off})")


@pinned
def test_pinning_took_effect_before_numpy_and_torch_loaded():
    assert _cpu.state().loaded_before == (), "conftest imports lndf before anything imports numpy or torch"
    assert torch.backends.cpu.get_cpu_capability() == "AVX2"
    path = _cpu.code_path(1)
    assert (path["torch"], path["onednn"], path["numpy"], path["openblas"].lower()) == ("AVX2", "AVX2", "AVX2", "haswell")
    assert path["mkl"] in ("AVX2", "AUTO"), "AUTO: a non-Intel CPU, where oneMKL ignores its AVX2 branch"
    assert (path["cpu"] is None) == (path["mkl"] == "AVX2"), "the CPU model is recorded where a library picks by itself"


def _code_path_in_a_fresh_process(**env: str) -> subprocess.CompletedProcess:
    clean = {k: v for k, v in os.environ.items() if k not in _cpu.state().set_here and k != _cpu.PIN_ENV}
    script = "import json, lndf; from lndf import _cpu; print(json.dumps(_cpu.code_path(1)))"
    return subprocess.run([sys.executable, "-c", script], env=clean | env, capture_output=True, text=True,
                          timeout=300)


@pinned
def test_pinning_can_be_turned_off_or_moved_to_onemkls_compatible_branch():
    off = json.loads(_code_path_in_a_fresh_process(LNDF_PIN_CPU="0").stdout)
    assert off["pin"] == "off" and off["mkl"].startswith("off") and off["cpu"], off
    compatible = json.loads(_code_path_in_a_fresh_process(LNDF_PIN_CPU="compatible").stdout)
    assert (compatible["pin"], compatible["mkl"], compatible["torch"], compatible["cpu"]) == ("compatible", "COMPATIBLE",
                                                                                              "AVX2", None)
    kept = json.loads(_code_path_in_a_fresh_process(ATEN_CPU_CAPABILITY="default").stdout)
    assert kept["torch"] == "DEFAULT" and kept["cpu"], "a variable the user set is kept (and the path says so)"
    clean = {k: v for k, v in os.environ.items() if k not in _cpu.state().set_here}
    bad = subprocess.run([sys.executable, "-m", "lndf.cli", "eval", "column", "--task", "mug_rack", "--out", "unused"],
                         env=clean | {"LNDF_PIN_CPU": "maybe"}, capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and bad.stderr.strip().count("\n") == 0 and "LNDF_PIN_CPU" in bad.stderr, bad.stderr


def _fake_trials(monkeypatch) -> list[int]:
    ran: list[int] = []
    monkeypatch.setattr(runner, "make_transferer", lambda *key: key)
    monkeypatch.setattr(runner, "load_task_demos", lambda task, demos=None: [])
    monkeypatch.setattr(runner, "run_trial", lambda spec, t: ran.append(spec.trial) or
                        {"trial": spec.trial, "grasp": {"success": True, "reason": "ok"}, "overall": True})
    return ran


def test_a_column_resumes_only_on_the_code_path_it_was_started_on(tmp_path, monkeypatch, capsys):
    ran = _fake_trials(monkeypatch)
    column = dict(task="handle_grasp", method="geom", pose="upright", out=tmp_path / "col", test_class="mug", workers=1)
    evaluate(EvalConfig(trials=2, **column), progress=False)
    config_path = tmp_path / "col" / "config.json"
    stored = json.loads(config_path.read_text())
    assert stored["cpu_code_path"] == _cpu.code_path(1)

    other = stored | {"cpu_code_path": stored["cpu_code_path"] | {"torch": "AVX512", "cpu": "another CPU"}}
    config_path.write_text(json.dumps(other))
    with pytest.raises(ParameterError, match="CPU code path") as refused:
        evaluate(EvalConfig(trials=3, **column), progress=False)
    assert "\n" not in str(refused.value) and "another CPU" in str(refused.value)
    assert ran == [0, 1]

    # A folder written before code paths were recorded: resumed, flagged in one line, left unrecorded.
    del stored["cpu_code_path"]
    config_path.write_text(json.dumps(stored))
    capsys.readouterr()
    evaluate(EvalConfig(trials=3, **column), progress=False)
    assert ran == [0, 1, 2]
    notes = [line for line in capsys.readouterr().err.splitlines() if "code-path" in line]
    assert len(notes) == 1 and "predates" in notes[0], notes
    assert "cpu_code_path" not in json.loads(config_path.read_text())


def test_the_committed_table1_columns_still_resume(tmp_path):
    """The committed records predate code paths: checked like any folder, nothing to run."""
    committed = REPO / "docs" / "table1" / "records" / "upright" / "lndf" / "mug_rack__mug"
    column = shutil.copytree(committed, tmp_path / "mug_rack__mug")
    done, todo, unknown_path = runner._prepare(EvalConfig(task="mug_rack", method="lndf", pose="upright", trials=50, out=column, test_class="mug"))
    assert (len(done), todo, unknown_path) == (50, [], True)
    assert "cpu_code_path" not in json.loads((column / "config.json").read_text()), "unknown stays unknown"


# ------------------------------------------------------------------------------------------
# Records made on other CPUs

@pytest.fixture(scope="module")
def pinned_column(tmp_path_factory) -> dict[int, dict]:
    """The 6 trials of the reference records, run here on the pinned path (default demos are
    generated fresh into the test cache, so they are part of what is compared)."""
    out = tmp_path_factory.mktemp("records") / "mug_rack__mug"
    evaluate(EvalConfig(task="mug_rack", method="lndf", pose="upright", trials=6, out=out, test_class="mug", workers=1, seed=0), progress=False)
    return read_records(out / "trials.jsonl")


def _without_timing(record):
    if isinstance(record, dict):
        return {k: _without_timing(v) for k, v in record.items() if k != "seconds"}
    return record


@pinned
def test_pinned_records_are_the_same_on_every_intel_cpu(pinned_column):
    if _cpu.code_path(1)["mkl"] != "AVX2":
        pytest.skip("oneMKL runs its own branch on a non-Intel CPU, so Intel's records cannot be met bit for bit")
    reference = read_records(DATA / "intel_xeon_avx512_pinned.jsonl")
    assert {t: _without_timing(r) for t, r in pinned_column.items()} == {t: _without_timing(r) for t, r in reference.items()}


def _energy_at(transferer, world, kind: str, T_world_query: np.ndarray, seed: int) -> float:
    """The optimiser's energy of one query-frame pose: the same latent (the first draw of its
    rng subsamples the cloud), the network field, all query points."""
    from lndf.geometry import transform_points
    from lndf.transfer._optimizer import _encode, _energies, _target_tensor
    from lndf.transfer._transfer import optimizer_config_for

    cfg = optimizer_config_for("lndf", transferer.task, kind, seed=seed)
    f32 = dict(dtype=torch.float32)
    latent = _encode(transferer.model, world.cloud_world, cfg, np.random.default_rng(cfg.seed), f32)
    qs = transferer.sets[kind]
    with torch.no_grad():
        desc = transferer.model.query(latent, torch.as_tensor(transform_points(T_world_query, qs.points), **f32)[None])
        return float(_energies(desc.descriptors[0], _target_tensor(transferer.targets[kind], qs.points, cfg, f32),
                               cfg.energy))


@pinned
def test_records_of_an_avx2_only_amd_machine_agree_up_to_onemkls_last_bits(pinned_column):
    """Everything before the optimiser is the same as on the AMD machine: objects, poses, clouds,
    the freshly generated demos and the network (at the AMD run's predicted poses the field gives
    its energies to within 1e-6, measured 6e-7: a few float32 steps). The poses themselves are
    not: oneMKL ran its own branch there, and 200 optimiser steps carry its last-bit differences
    to 6 mm / 7 degrees. The outcomes agree in all 6 trials (unpinned, one placement differs)."""
    from lndf.evaluation._trial import TrialSpec, sample_world
    from lndf.geometry import invert_T

    reference = read_records(DATA / "amd_epyc_avx2.jsonl")
    assert sorted(reference) == sorted(pinned_column) == list(range(6))
    for t, ref in reference.items():
        mine = pinned_column[t]
        for key in ("object", "T_world_obj", "cloud_points"):
            assert mine[key] == ref[key], (t, key)
        assert [mine["grasp"]["success"], mine["place"]["success"], mine["overall"]] == \
            [ref["grasp"]["success"], ref["place"]["success"], ref["overall"]], t

    transferer = runner.make_transferer("mug_rack", "lndf")
    worst = 0.0
    for t, ref in reference.items():
        world = sample_world(TrialSpec("mug_rack", "lndf", "upright", t, 0, "mug"))
        try:
            T_motion = np.array(ref["place"]["T_world_obj_place"]) @ invert_T(world.pose.T_world_obj)
            poses = {"grasp": (np.array(ref["grasp"]["T_world_tcp"]), world.method_seed),
                     "place": (invert_T(T_motion) @ transferer.sets["place"].T_world_frame, world.method_seed + 1)}
            for kind, (T_world_query, seed) in poses.items():
                worst = max(worst, abs(_energy_at(transferer, world, kind, T_world_query, seed) - ref[kind]["energy"]))
        finally:
            world.scene.close()
    assert worst <= 1e-6, worst
