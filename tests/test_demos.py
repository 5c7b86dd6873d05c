"""Oracle grasps/placements on many objects, the Demo record's round trip, the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lndf.cli import main
from lndf.demos.generate import generate_oracle_demos, oracle_demo, oracle_grasp, oracle_placement
from lndf.demos.io import load_demo, save_demo
from lndf.errors import LndfError, ParameterError
from lndf.objects.families import make_object
from lndf.sim.poses import sample_object_pose, sample_scale
from lndf.sim.scene import Scene, SceneConfig, SimObject
from lndf.tasks import TASKS, get_task

OBJECTS_PER_CLASS = 50


@pytest.mark.parametrize("task_name", list(TASKS))
def test_oracle_succeeds_on_95_percent_of_50_objects(task_name):
    task = get_task(task_name)
    rng = np.random.default_rng(123)
    grasp_ok = place_ok = 0
    failures = []
    for i in range(OBJECTS_PER_CLASS):
        obj = SimObject.from_procedural(make_object(task.demo_category, 1_000_000 + i), sample_scale(rng))
        scene = Scene(obj, SceneConfig(fixture=task.fixture))
        pose = sample_object_pose(obj.mesh, "upright" if i % 2 == 0 else "arbitrary", rng)
        G, g = oracle_grasp(scene, pose.T_world_obj, task.grasp_kind)
        grasp_ok += G is not None
        if G is None:
            failures.append((i, "grasp", g.reason if g else None))
        if task.has_place:
            P, p = oracle_placement(scene, task.place_kind)
            place_ok += P is not None
            if P is None:
                failures.append((i, "place", p.reason if p else None))
    assert grasp_ok >= 0.95 * OBJECTS_PER_CLASS, failures
    if task.has_place:
        assert place_ok >= 0.95 * OBJECTS_PER_CLASS, failures


def test_oracle_demo_round_trip_and_determinism(tmp_path):
    demo, why = oracle_demo("bottle_shelf", 5, np.random.default_rng(0), backend="ray")
    assert demo is not None, why
    again, _ = oracle_demo("bottle_shelf", 5, np.random.default_rng(0), backend="ray")
    assert np.array_equal(demo.trajectory.qpos, again.trajectory.qpos)
    assert np.array_equal(demo.cloud_world, again.cloud_world)
    assert demo.trajectory.success and len(demo.cloud_world) > 500
    save_demo(demo, tmp_path / "d")
    back = load_demo(tmp_path / "d")
    assert back.task == "bottle_shelf" and back.object_ref == demo.object_ref
    assert np.array_equal(back.cloud_world, demo.cloud_world)
    assert np.array_equal(back.trajectory.T_world_obj, demo.trajectory.T_world_obj)
    assert back.trajectory.phase == demo.trajectory.phase
    assert np.allclose(back.T_obj_tcp_grasp, demo.T_obj_tcp_grasp)
    assert back.place_check == demo.place_check and back.cameras[0].K.tolist() == demo.cameras[0].K.tolist()


def test_cli_writes_verified_demos_and_resumes(tmp_path, capsys):
    out = tmp_path / "demos"
    assert main(["demos", "oracle", "--task", "handle_grasp", "--count", "2", "--seed", "3", "--out", str(out),
                 "--backend", "ray"]) == 0
    manifest = json.loads((out / "manifest.json").read_text())
    assert len(manifest["demos"]) == 2
    first = (out / "demo_000.json").read_text()
    paths = generate_oracle_demos("handle_grasp", 2, 3, out, backend="ray", progress=False)
    assert len(paths) == 2 and (out / "demo_000.json").read_text() == first
    assert json.loads((out / "manifest.json").read_text())["demos"][0]["resumed"]
    assert main(["demos", "info", str(out)]) == 0
    assert "handle_grasp" in capsys.readouterr().out


def test_bad_demo_inputs(tmp_path):
    with pytest.raises(ParameterError, match="unknown task"):
        generate_oracle_demos("cup_stack", 1, 0, tmp_path)
    with pytest.raises(ParameterError, match="no 'neck' landmark"):
        obj = SimObject.from_procedural(make_object("mug", 0))
        oracle_grasp(Scene(obj), np.eye(4), "neck")
    with pytest.raises(LndfError, match="expected"):
        load_demo(tmp_path / "missing")
    assert main(["demos", "oracle", "--task", "mug_rack", "--count", "0", "--out", str(tmp_path)]) == 2
