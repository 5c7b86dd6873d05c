"""Batch evaluation: resumable trials with real physics, the Table I layout, bad inputs."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

import lndf.evaluation._runner as runner
from lndf.errors import LndfError, ParameterError
from lndf.evaluation._paper import COLUMNS, render_table
from lndf.evaluation import EvalConfig, SuiteConfig, evaluate, evaluate_suite, read_records


def test_eval_resumes_without_redoing_trials(tmp_path, bottle_demos, cheap_geom, monkeypatch):
    calls = []
    real = runner.run_trial
    monkeypatch.setattr(runner, "run_trial", lambda spec, t: calls.append(spec.trial) or real(spec, t))
    ev = tmp_path / "suite" / "upright" / "geom" / "bottle_shelf__bottle"  # the --suite layout
    cfg = dict(task="bottle_shelf", method="geom", pose="upright", out=ev, test_class="bottle",
               demos=bottle_demos, workers=1, seed=3)
    first = evaluate(EvalConfig(trials=2, **cfg), progress=False)
    assert first["trials"] == 2 and calls == [0, 1]
    with open(ev / "trials.jsonl", "a") as f:
        f.write('{"trial": 2, "task": "bottle_sh')  # a line cut short by an interruption
    stored = json.loads((ev / "config.json").read_text())
    del stored["method_settings"]["geom"]["ransac_confidence"]  # as if written before that setting existed
    (ev / "config.json").write_text(json.dumps(stored))
    second = evaluate(EvalConfig(trials=3, **cfg), progress=False)
    assert calls == [0, 1, 2], "only the missing trial ran"
    assert second["trials"] == 3
    for key in ("grasp", "place", "overall"):
        assert 0.0 <= second[key] <= 1.0
    records = [json.loads(line) for line in (ev / "trials.jsonl").read_text().splitlines()[-1:]]
    assert records[0]["object"]["category"] == "bottle" and "reason" in records[0]["grasp"]
    table = (ev / "table.md").read_text()
    assert "Bottle→Bottle" in table and "(0.675)" in table, "paper's Geom grasp number beside ours"
    assert (ev / "bars.png").stat().st_size > 1000
    with pytest.raises(ParameterError, match="other settings"):
        evaluate(EvalConfig(trials=3, **{**cfg, "seed": 4}), progress=False)

    # The suite's report gathers finished columns without running anything.
    calls.clear()
    evaluate_suite(SuiteConfig(out=tmp_path / "suite", report_only=True, methods=("geom",), poses=("upright",), trials=3))
    assert calls == []
    gathered = json.loads((tmp_path / "suite" / "table1.json").read_text())
    assert [(s["task"], s["test_class"], s["trials"]) for s in gathered] == [("bottle_shelf", "bottle", 3)]
    assert gathered[0]["overall"] == second["overall"]
    read = [json.loads(line) for line in (ev / "trials.jsonl").read_text().splitlines() if line.endswith("}")]
    lax = [r["grasp"]["success"] and r["place"]["success_lax"] for r in read]
    assert gathered[0]["overall_lax"] == round(sum(lax) / len(lax), 4), "the grasp and the reference's place test"
    assert (tmp_path / "suite" / "table1_upright.png").stat().st_size > 1000
    with pytest.raises(ParameterError, match="no finished trials"):
        evaluate_suite(SuiteConfig(out=tmp_path / "empty", report_only=True, methods=("geom",), poses=("upright",)))


def _without_timing(record):
    """A record less its wall-clock times, which are all that may differ between two runs."""
    if isinstance(record, dict):
        return {k: _without_timing(v) for k, v in record.items() if k != "seconds"}
    return record


def test_one_pool_for_many_columns_gives_the_same_trials(tmp_path, bottle_demos, cheap_geom):
    """A suite's columns share one pool of worker processes; a trial's record does not depend on
    the pool, the worker it landed on or what that worker ran before."""
    from lndf.evaluation._runner import evaluate_many

    cfg = dict(task="bottle_shelf", method="geom", test_class="bottle", demos=bottle_demos, seed=3)
    alone = evaluate(EvalConfig(pose="upright", trials=2, out=tmp_path / "alone", workers=1, **cfg), progress=False)
    upright, arbitrary = evaluate_many([EvalConfig(pose="upright", trials=2, out=tmp_path / "up", **cfg),
                                        EvalConfig(pose="arbitrary", trials=1, out=tmp_path / "arb", **cfg)],
                                       workers=2, progress=False)
    assert (upright["trials"], arbitrary["trials"]) == (2, 1)
    assert {k: upright[k] for k in ("grasp", "place", "overall")} == {k: alone[k] for k in ("grasp", "place", "overall")}
    read = lambda folder: sorted((json.loads(line) for line in (tmp_path / folder / "trials.jsonl").open()),  # noqa: E731
                                 key=lambda r: r["trial"])
    assert [_without_timing(r) for r in read("up")] == [_without_timing(r) for r in read("alone")]
    assert read("arb")[0]["object"] == read("up")[0]["object"], "the same object, ..."
    assert read("arb")[0]["T_world_obj"] != read("up")[0]["T_world_obj"], "... in its own pose"
    assert (tmp_path / "arb" / "table.md").is_file() and (tmp_path / "up" / "bars.png").is_file()


def test_many_columns_grow_evenly_and_resume_after_an_interruption(tmp_path, monkeypatch):
    """Trials go out round-robin over the columns; an interrupted run keeps what landed, and the
    rerun runs only the rest."""
    from lndf.evaluation._runner import evaluate_many

    ran = []

    def fake_trial(spec, transferer):
        if len(ran) == 5:
            raise KeyboardInterrupt
        ran.append((spec.test_class, spec.trial))
        return {"trial": spec.trial, "grasp": {"success": spec.trial % 2 == 0, "reason": "ok"}, "overall": False}

    monkeypatch.setattr(runner, "make_transferer", lambda *key: key)
    monkeypatch.setattr(runner, "run_trial", fake_trial)
    cfgs = [EvalConfig(task="handle_grasp", method="geom", pose="upright", trials=3, out=tmp_path / cls, test_class=cls, workers=1) for cls in ("mug", "bowl_handle")]
    with pytest.raises(KeyboardInterrupt):
        evaluate_many(cfgs, workers=1, progress=False)
    assert ran == [("mug", 0), ("bowl_handle", 0), ("mug", 1), ("bowl_handle", 1), ("mug", 2)]
    assert json.loads((tmp_path / "mug" / "summary.json").read_text())["trials"] == 3, "a finished column reports at once"
    assert not (tmp_path / "bowl_handle" / "summary.json").exists()
    ran.clear()
    monkeypatch.setattr(runner, "run_trial", lambda spec, t: ran.append((spec.test_class, spec.trial)) or
                        {"trial": spec.trial, "grasp": {"success": True, "reason": "ok"}, "overall": True})
    mug, bowl = evaluate_many(cfgs, workers=1, progress=False)
    assert ran == [("bowl_handle", 2)], "only the trial the interruption cut off"
    assert (mug["trials"], bowl["trials"]) == (3, 3)
    assert mug["grasp"] == round(2 / 3, 4) and bowl["grasp"] == round(2 / 3, 4)


def test_lax_overall_is_the_grasp_and_the_references_place_test():
    from lndf.evaluation._runner import summarise

    records = [{"grasp": {"success": g, "reason": "ok"}, "place": {"success": s, "success_lax": lax, "reason": "ok"},
                "overall": g and s} for g, s, lax in [(True, True, True), (True, False, True), (False, False, True),
                                                       (True, False, False)]]
    cfg = EvalConfig(task="mug_rack", method="elndf", pose="upright", trials=4, out=Path("unused"), test_class="mug")
    summary = summarise(cfg, records)
    assert (summary["overall"], summary["overall_lax"], summary["place_lax"]) == (0.25, 0.5, 0.75)
    assert summary["place_reasons"] == {"ok": 4}
    grasp_only = dataclasses.replace(cfg, task="handle_grasp")
    assert summarise(grasp_only, records)["overall_lax"] == summarise(grasp_only, records)["overall"]


def test_table_renders_the_papers_layout():
    summary = {"pose": "upright", "method": "lndf", "task": "mug_rack", "test_class": "mug",
               "grasp": 0.9, "place": 0.8, "overall": 0.7, "overall_lax": 0.75, "trials": 40}
    table = render_table([summary])
    lines = table.splitlines()
    header = next(line for line in lines if line.startswith("| method"))
    assert [c.strip() for c in header.split("|")[3:-1]] == [label for _, _, label in COLUMNS]
    rows = [line for line in lines if line.startswith("| L-NDF")]
    assert len(rows) == 10, "G/P/O/O lax and the trial count for two pose kinds"
    assert "0.900 (1.000)" in rows[0] and "0.700 (0.995)" in rows[2]
    assert rows[3].split("|")[2].strip() == "O lax" and "0.750 (0.995)" in rows[3], "lax against the paper's O"
    assert rows[1].split("|")[-2].strip() == "–", "handle grasp has no place step"
    counts = [c.strip() for c in rows[4].split("|")[3:-1]]
    assert counts[0] == "40" and set(counts[1:]) == {"·"}, "n counts trials where there is a run"


def test_bad_inputs(tmp_path, bottle_demos):
    with pytest.raises(ParameterError, match="checkpoint"):
        EvalConfig(task="bottle_shelf", method="lndf", pose="upright", trials=2, out=tmp_path, test_class="bottle", checkpoint=tmp_path / "missing.pt").validate()
    (tmp_path / "empty").mkdir()
    with pytest.raises(ParameterError, match="no mesh files"):
        EvalConfig(task="bottle_shelf", method="geom", pose="upright", trials=2, out=tmp_path, objects_dir=tmp_path / "empty").validate()
    with pytest.raises(ParameterError, match="exactly one"):
        EvalConfig(task="bottle_shelf", method="geom", pose="upright", trials=2, out=tmp_path).validate()
    from lndf.transfer._transfer import Transferer

    with pytest.raises(ParameterError, match="bottle_shelf"):
        Transferer("mug_rack", runner.load_task_demos("bottle_shelf", bottle_demos), "geom")
    with pytest.raises(LndfError, match="not a LeRobot dataset"):
        runner.load_task_demos("bottle_shelf", tmp_path / "empty")


def test_generate_keeps_only_successful_transferred_episodes(tmp_path, bottle_demos, cheap_geom, monkeypatch):
    import lndf.evaluation._generate as gen
    from lndf.dataset import load_demos

    report = gen.generate_dataset(gen.GenerateConfig(task="bottle_shelf", test_class="bottle", count=2, out=tmp_path / "gen", method="geom", demos=bottle_demos, workers=1, seed=5, max_attempts=6),
                                  progress=False)
    assert report.attempts <= 6 and sum(report.reasons.values()) == report.attempts
    assert report.kept >= 1, report.reasons
    demos = load_demos(tmp_path / "gen")
    assert len(demos) == report.kept
    assert all(d.trajectory.success and d.info["source"] == "transfer" for d in demos)
    assert all(d.info["method"] == "geom" and d.info["optimizer"] == {} for d in demos)  # survives the dataset
    assert all(d.object_ref["category"] == "bottle" and d.object_ref["seed"] >= 1_000_000 for d in demos)


def test_generate_applies_optimizer_settings(tmp_path, bottle_demos):
    """``dataset generate --optimizer`` reaches the workers' transfer (a 5-step search stops at
    5 steps); a method without an optimiser refuses the settings before anything runs."""
    import torch

    import lndf.evaluation._generate as gen
    from lndf.model import ELNDFConfig, ELNDFNet, save_checkpoint
    from lndf.transfer import ClearanceConfig

    torch.manual_seed(0)
    ckpt = save_checkpoint(tmp_path / "tiny.pt", ELNDFNet(ELNDFConfig(channels=8, hidden_dim=16, decoder_blocks=1)))
    fast = ("iterations=5", "coarse_candidates=50", "cache_resolution=16", "refine_iterations=1", "tolerance=0")
    cfg = gen.GenerateConfig(task="bottle_shelf", test_class="bottle", count=1, out=tmp_path / "gen", method="elndf",
                             demos=bottle_demos, checkpoint=ckpt, workers=1, seed=5, max_attempts=1, optimizer=fast)
    report = gen.generate_dataset(cfg, progress=False)
    assert report.attempts == 1
    # Generation clears its poses (the default), so the search pays for collisions too.
    assert gen._WORKER["transferer"].overrides == {"iterations": 5, "coarse_candidates": 50, "cache_resolution": 16,
                                                   "refine_iterations": 1, "tolerance": 0.0,
                                                   "collision_weight": ClearanceConfig().search_weight}
    grasp = gen._WORKER["transferer"].grasp(runner.load_task_demos("bottle_shelf", bottle_demos)[0].cloud_world)
    assert grasp.iterations == 5
    with pytest.raises(ParameterError, match="geom has no optimiser"):
        gen.GenerateConfig(task="bottle_shelf", test_class="bottle", count=1, out=tmp_path / "g2", method="geom",
                           optimizer=fast).validate()


def test_geom_grasp_and_placement_overlay_the_chosen_demo(bottle_demos):
    """One registration per demo serves both poses. Seen from the predicted gripper frame, the
    test cloud lies on the chosen demo's cloud seen from its gripper; moved by the predicted
    placement, it lies on the demo's placed cloud (the frames compose correctly). A bottle's
    partial cloud fits itself turned about its axis, so the check is the overlay, not the motion."""
    import numpy as np
    from scipy.spatial import cKDTree

    from lndf.geometry import invert_T, make_T, random_rotation, transform_points
    from lndf.transfer._clearance import ClearanceConfig
    from lndf.transfer._geom import GeomConfig
    from lndf.transfer._transfer import Transferer

    demos = runner.load_task_demos("bottle_shelf", bottle_demos)
    # The registration's own poses (clearance off): the moved cloud may put them under the table.
    transferer = Transferer("bottle_shelf", demos, "geom", geom_config=GeomConfig(ransac_max_iterations=50_000),
                            clearance=ClearanceConfig(enabled=False))
    T = make_T(random_rotation(np.random.default_rng(3)), [0.05, -0.03, 0.02])
    cloud = transform_points(T, demos[1].cloud_world)
    grasp, place = transferer.grasp(cloud, seed=0), transferer.place(cloud, seed=1)
    assert place.energy == grasp.energy, "the placement reuses the grasp's registration"
    best = transferer._geom_last[1].demo_index
    demo = demos[best]

    def median_gap_m(a, b):
        return float(np.median(cKDTree(b).query(a)[0]))

    in_tcp = transform_points(invert_T(grasp.T_world_tcp), cloud)
    assert median_gap_m(in_tcp, transform_points(invert_T(demo.T_world_tcp_grasp), demo.cloud_world)) < 0.004
    placed = transform_points(place.T_world_motion, cloud)
    assert median_gap_m(placed, transform_points(transferer.demo_motions[best], demo.cloud_world)) < 0.004
    assert np.allclose(place.T_world_query, invert_T(place.T_world_motion) @ transferer.sets["place"].T_world_frame)


def test_val_split_draws_the_held_out_train_seeds(tmp_path):
    from lndf.evaluation._trial import TEST_POOL, TEST_SEED_BASE, VAL_SEED_BASE, TrialSpec, _sample_object, _trial_rng

    for split, base in (("test", TEST_SEED_BASE), ("val", VAL_SEED_BASE)):
        spec = TrialSpec("bottle_shelf", "lndf", "upright", 4, 0, "bottle", None, split)
        _, _, ref = _sample_object(spec, _trial_rng(spec)[0])
        assert base <= ref.seed < base + TEST_POOL
    with pytest.raises(ParameterError, match="split"):
        EvalConfig(task="bottle_shelf", method="lndf", pose="upright", trials=2, out=tmp_path, test_class="bottle", split="train").validate()


def test_elndf_transfers_with_the_same_interface(bottle_demos):
    """E-L-NDF (here a tiny untrained network) goes through the descriptor transfer like L-NDF:
    valid rigid poses, ranked candidates, and the same answer twice."""
    import torch

    from lndf.model import ELNDFConfig, ELNDFNet
    from lndf.transfer._transfer import Transferer

    torch.manual_seed(0)
    net = ELNDFNet(ELNDFConfig(channels=8, hidden_dim=16, decoder_blocks=1)).eval()
    demos = runner.load_task_demos("bottle_shelf", bottle_demos)
    fast = dict(coarse_candidates=100, iterations=10, cache_resolution=16, refine_iterations=2)
    tr = Transferer("bottle_shelf", demos, "elndf", net, n_query=100, optimizer_overrides=fast)
    cloud = np.asarray(demos[0].cloud_world)
    a, b = tr.grasp(cloud), tr.grasp(cloud)
    assert np.array_equal(a.T_world_tcp, b.T_world_tcp)
    R = a.T_world_tcp[:3, :3]
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-6) and np.linalg.det(R) > 0
    assert np.all(np.diff(a.energies) >= 0)
    place = tr.place(cloud)
    assert place.T_world_motion.shape == (4, 4)
    assert a.clearance is not None and place.clearance is not None, "clearance is on by default"
    np.testing.assert_allclose(place.T_world_query, np.linalg.inv(place.T_world_motion) @ tr.sets["place"].T_world_frame,
                               atol=1e-9)
    from lndf.transfer._optimizer import target_descriptors

    sparse = Transferer("bottle_shelf", demos, "elndf", net, n_query=100, optimizer_overrides={**fast, "demo_cloud_points": 300})
    grasp_queries = [d.T_world_tcp_grasp[:3, :3] @ sparse.sets["grasp"].points.T for d in demos]
    expected = target_descriptors(net, [d.cloud_world for d in demos],
                                  [(R.T + d.T_world_tcp_grasp[:3, 3]) for R, d in zip(grasp_queries, demos)],
                                  cloud_points=300)
    np.testing.assert_allclose(sparse.targets["grasp"], expected, atol=1e-6)
    assert not np.allclose(sparse.targets["grasp"], tr.targets["grasp"], atol=1e-3), "the demos encoded from 300 points"

    from lndf.transfer._optimizer import PoseOptimizerConfig
    from lndf.transfer._transfer import SizeMatched, rms_radius_m

    assert tr.field_model(cloud, PoseOptimizerConfig()) is net, "size_match off: the network itself"
    sized = Transferer("bottle_shelf", demos, "elndf", net, n_query=100, optimizer_overrides={**fast, "size_match": 1.0})
    assert sized.demo_size_m == pytest.approx(np.median([rms_radius_m(d.cloud_world) for d in demos]))
    seen = sized.field_model(cloud, PoseOptimizerConfig(size_match=1.0))
    assert isinstance(seen, SizeMatched) and seen.factor == pytest.approx(sized.demo_size_m / rms_radius_m(cloud))
    R = sized.grasp(cloud).T_world_tcp[:3, :3]
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-6) and np.linalg.det(R) > 0


def test_clearance_is_recorded_and_never_mixed_with_runs_without_it(tmp_path, bottle_demos, cheap_geom):
    cfg = dict(task="bottle_shelf", method="geom", pose="upright", test_class="bottle", demos=bottle_demos,
               workers=1, seed=3)
    evaluate(EvalConfig(trials=1, out=tmp_path / "on", clearance=True, **cfg), progress=False)
    record = read_records(tmp_path / "on" / "trials.jsonl")[0]
    for kind in ("grasp", "place"):
        assert set(record[kind]["clearance"]) == {"shift_mm", "points_before", "points_after", "clear"}
    settings = json.loads((tmp_path / "on" / "config.json").read_text())["method_settings"]
    assert settings["clearance"]["enabled"] is True
    with pytest.raises(ParameterError, match="other settings"):
        evaluate(EvalConfig(trials=2, out=tmp_path / "on", clearance=False, **cfg), progress=False)
    evaluate(EvalConfig(trials=1, out=tmp_path / "off", **cfg), progress=False)
    assert "clearance" not in read_records(tmp_path / "off" / "trials.jsonl")[0]["grasp"]


def test_optimizer_settings_are_applied_recorded_and_never_mixed(tmp_path, bottle_demos):
    """``--optimizer FIELD=VALUE`` reaches the transfer (a 5-step search stops at 5 steps), is
    recorded in the column's settings, and a rerun with other settings is refused."""
    import torch

    from lndf.model import ELNDFConfig, ELNDFNet, save_checkpoint

    torch.manual_seed(0)
    ckpt = save_checkpoint(tmp_path / "tiny.pt", ELNDFNet(ELNDFConfig(channels=8, hidden_dim=16, decoder_blocks=1)))
    fast = ("iterations=5", "coarse_candidates=50", "cache_resolution=16", "refine_iterations=1", "tolerance=0")
    cfg = dict(task="bottle_shelf", method="elndf", pose="upright", test_class="bottle", demos=bottle_demos,
               checkpoint=ckpt, workers=1, seed=3, out=tmp_path / "col")
    evaluate(EvalConfig(trials=1, optimizer=fast, **cfg), progress=False)
    record = read_records(tmp_path / "col" / "trials.jsonl")[0]
    assert record["grasp"]["steps"] == 5 and record["place"]["steps"] == 5
    settings = json.loads((tmp_path / "col" / "config.json").read_text())["method_settings"]
    assert settings["grasp"]["iterations"] == 5 and settings["place"]["cache_resolution"] == 16
    with pytest.raises(ParameterError, match="other settings"):
        evaluate(EvalConfig(trials=2, optimizer=fast[:-1], **cfg), progress=False)
    assert evaluate(EvalConfig(trials=2, optimizer=fast, **cfg), progress=False)["trials"] == 2, "the same resume"
    with pytest.raises(ParameterError, match="iterations takes a value of type int"):
        EvalConfig(trials=1, optimizer=("iterations=many",), **cfg).validate()
    with pytest.raises(ParameterError, match="geom has no optimiser"):
        EvalConfig(trials=1, optimizer=fast, **{**cfg, "method": "geom", "checkpoint": None}).validate()
    suite = SuiteConfig(out=tmp_path / "suite", methods=("elndf", "geom"), optimizer=fast)
    assert {c.method: c.optimizer for c in suite.columns()} == {"elndf": fast, "geom": ()}
