"""Keypose trajectories: frames, phases, state replay, success."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from lndf.demos._generate import oracle_grasp, oracle_placement
from lndf.objects._families import make_object
from lndf.sim._scene import Scene, SceneConfig, SimObject
from lndf.sim._trajectory import TrajectoryConfig, simulate_trajectory


@pytest.fixture(scope="module")
def shelf_episode():
    scene = Scene(SimObject.from_procedural(make_object("bottle", 3)), SceneConfig(fixture="shelf"))
    T_obj = np.eye(4)
    G, _ = oracle_grasp(scene, T_obj, "neck")
    P, _ = oracle_placement(scene, "shelf_upright")
    tr = simulate_trajectory(scene, T_obj, T_obj @ G, P @ G, T_world_obj_place=P)
    return scene, tr, P, G


def test_pick_and_place_succeeds_with_all_phases(shelf_episode):
    scene, tr, P, G = shelf_episode
    assert tr.success and tr.grasp_success and tr.place_success, tr.reason
    order = [p for i, p in enumerate(tr.phase) if i == 0 or p != tr.phase[i - 1]]
    assert order == ["pregrasp", "approach", "close", "lift", "transport", "place", "release", "retreat", "hold"]
    assert np.linalg.norm(tr.T_world_obj[-1][:3, 3] - P[:3, 3]) < 0.02
    assert np.allclose(np.diff(tr.time_s), 1.0 / tr.fps)
    assert tr.fps == pytest.approx(20.0)


def test_frames_carry_consistent_state(shelf_episode):
    scene, tr, _, _ = shelf_episode
    n = len(tr)
    assert tr.T_world_tcp.shape == (n, 4, 4) and tr.T_world_obj.shape == (n, 4, 4)
    assert tr.action.shape == (n, 8) and tr.qpos.shape == (n, scene.model.nq) and tr.qvel.shape == (n, scene.model.nv)
    assert len(tr.contacts) == n
    closed = [i for i, p in enumerate(tr.phase) if p == "transport"]
    assert all(tr.gripper_opening_m[i] < 0.05 for i in closed)
    assert all(tr.action[i, 7] == 0.0 for i in closed)
    assert any(any("pad" in c[0] or "pad" in c[1] for c in tr.contacts[i]) for i in closed)
    # qpos is enough to restore a frame (and so to re-render it).
    k = closed[len(closed) // 2]
    scene.data.qpos[:] = tr.qpos[k]
    mujoco.mj_kinematics(scene.model, scene.data)
    assert np.allclose(scene.object_pose(), tr.T_world_obj[k], atol=1e-9)
    assert np.allclose(scene.tcp_pose(), tr.T_world_tcp[k], atol=1e-9)


def test_same_inputs_same_trajectory(shelf_episode):
    scene, tr, P, G = shelf_episode
    again = simulate_trajectory(scene, np.eye(4), G, P @ G, T_world_obj_place=P)
    assert np.array_equal(again.qpos, tr.qpos) and again.phase == tr.phase


def test_grasp_only_episode_and_fps():
    scene = Scene(SimObject.from_procedural(make_object("mug", 4)))
    G, _ = oracle_grasp(scene, np.eye(4), "handle")
    tr = simulate_trajectory(scene, np.eye(4), G, config=TrajectoryConfig(fps=10))
    assert tr.success and tr.place_success is None
    assert tr.fps == pytest.approx(10.0)
    assert tr.phase[-1] == "hold" and tr.T_world_obj[-1][2, 3] > 0.08


def test_mug_hangs_on_the_rack_after_a_physical_place():
    from lndf.sim._trajectory import peg_direction_world

    scene = Scene(SimObject.from_procedural(make_object("mug", 6)), SceneConfig(fixture="rack"))
    G, _ = oracle_grasp(scene, np.eye(4), "rim")
    P, _ = oracle_placement(scene, "rack_hang")
    tr = simulate_trajectory(scene, np.eye(4), G, P @ G, T_world_obj_place=P)
    assert tr.success, tr.reason
    assert tr.place_result.fixture_contact and not tr.place_result.table_contact
    assert any("rack_peg" in (c[0], c[1]) for c in tr.contacts[-1])
    # The hand comes in along the peg: the last transport frames move parallel to it.
    transport = [i for i, p in enumerate(tr.phase) if p == "place"]
    step = tr.T_world_tcp[transport[-1]][:3, 3] - tr.T_world_tcp[transport[0]][:3, 3]
    assert abs(step @ peg_direction_world()) > 0.9 * np.linalg.norm(step)
