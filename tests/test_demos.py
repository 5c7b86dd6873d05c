"""Oracle grasps/placements on many objects, determinism, the CLI (which writes LeRobot datasets)."""

from __future__ import annotations

import numpy as np
import pytest

from lndf.cli import main
from lndf.demos._generate import generate_oracle_demos, oracle_demo, oracle_grasp, oracle_placement
from lndf.errors import LndfError, ParameterError
from lndf.objects._families import make_object
from lndf.sim._poses import sample_object_pose, sample_scale
from lndf.sim._scene import Scene, SceneConfig, SimObject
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


def test_oracle_demo_determinism(tmp_path):
    demo, why = oracle_demo("bottle_shelf", 5, np.random.default_rng(0), backend="ray")
    assert demo is not None, why
    again, _ = oracle_demo("bottle_shelf", 5, np.random.default_rng(0), backend="ray")
    assert np.array_equal(demo.trajectory.qpos, again.trajectory.qpos)
    assert np.array_equal(demo.cloud_world, again.cloud_world)
    assert demo.trajectory.success and len(demo.cloud_world) > 500
    assert np.allclose(demo.T_world_obj_start @ demo.T_obj_tcp_grasp, demo.T_world_tcp_grasp)


def test_cli_writes_verified_demos_as_a_lerobot_dataset(tmp_path, capsys):
    from lndf.dataset import load_demos

    out = tmp_path / "demos"
    assert main(["demos", "oracle", "--task", "handle_grasp", "--count", "2", "--seed", "3", "--out", str(out),
                 "--backend", "ray", "--image-size", "32", "24"]) == 0  # video of every camera, tiny to stay fast
    demos = load_demos(out)
    assert len(demos) == 2 and all(d.task == "handle_grasp" and d.trajectory.success for d in demos)
    again = generate_oracle_demos("handle_grasp", 2, 3, backend="ray", progress=False)
    assert [d.object_ref for d in again] == [d.object_ref for d in demos], "same seed, same demos"
    assert np.array_equal(again[0].trajectory.qpos, demos[0].trajectory.qpos)
    assert main(["demos", "list", str(out)]) == 0
    assert "handle_grasp" in capsys.readouterr().out
    assert main(["demos", "oracle", "--task", "handle_grasp", "--count", "1", "--out", str(out)]) == 2
    assert "already exists" in capsys.readouterr().err


def test_bad_demo_inputs(tmp_path):
    with pytest.raises(ParameterError, match="unknown task"):
        generate_oracle_demos("cup_stack", 1, 0)
    with pytest.raises(ParameterError, match="no 'neck' landmark"):
        obj = SimObject.from_procedural(make_object("mug", 0))
        oracle_grasp(Scene(obj), np.eye(4), "neck")
    with pytest.raises(LndfError, match="not a LeRobot dataset"):
        from lndf.dataset import load_demos

        load_demos(tmp_path)
    assert main(["demos", "oracle", "--task", "mug_rack", "--count", "0", "--out", str(tmp_path / "x")]) == 2
