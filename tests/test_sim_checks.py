"""Grasp and place checks separate good poses from bad ones."""

from __future__ import annotations

import numpy as np
import pytest

from lndf.errors import ParameterError
from lndf.geometry import make_T, rotation_about_axis
from lndf.demos._oracle import grasp_candidates, placement_candidates
from lndf.objects._families import make_object
from lndf.sim._checks import grasp_check, place_check
from lndf.sim._scene import T_WORLD_RACK, Scene, SceneConfig, SimObject


@pytest.fixture(scope="module")
def mug_rack_scene():
    return Scene(SimObject.from_procedural(make_object("mug", 7)), SceneConfig(fixture="rack"))


@pytest.fixture(scope="module")
def bowl_shelf_scene():
    return Scene(SimObject.from_procedural(make_object("bowl", 7)), SceneConfig(fixture="shelf"))


def _upright(scene, yaw=0.4):
    return make_T(rotation_about_axis([0, 0, 1], yaw), [0.01, -0.02, 0.0])


def test_oracle_grasp_holds_and_releases(mug_rack_scene):
    T_obj = _upright(mug_rack_scene)
    G = grasp_candidates(mug_rack_scene.obj, "rim")[0]
    res = grasp_check(mug_rack_scene, T_obj, T_obj @ G)
    assert res.success, res
    assert res.reason == "ok" and res.held and res.released
    cap = mug_rack_scene.config.gripper.grip_force_n
    assert all(0.5 * cap < f < 2 * cap for f in res.pad_force_after_shake_n.values())
    assert res.slip_m < 0.01
    assert not any(f > 0.2 for f in res.pad_force_after_release_n.values())


def test_gripper_10cm_away_fails(mug_rack_scene):
    T_obj = _upright(mug_rack_scene)
    G = grasp_candidates(mug_rack_scene.obj, "rim")[0]
    away = T_obj @ G
    away[:3, 3] -= 0.10 * away[:3, 2]  # 10 cm back along the approach axis
    res = grasp_check(mug_rack_scene, T_obj, away)
    assert not res.success and res.reason == "no_contact"


def test_start_in_penetration_fails(mug_rack_scene):
    T_obj = _upright(mug_rack_scene)
    rim = mug_rack_scene.obj.landmarks["rim"]
    # TCP on the axis, 3 cm into the mug, approaching sideways: a finger sits inside the wall.
    T = T_obj @ make_T(rotation_about_axis([0, 1, 0], np.pi / 2), [0, 0, rim["centre"][2] - 0.03])
    res = grasp_check(mug_rack_scene, T_obj, T)
    assert not res.success and res.reason == "start_in_penetration"
    assert res.start_penetration_m > 0.003


def test_grasp_check_is_deterministic(mug_rack_scene):
    T_obj = _upright(mug_rack_scene, yaw=1.1)
    G = grasp_candidates(mug_rack_scene.obj, "rim")[1]
    a = grasp_check(mug_rack_scene, T_obj, T_obj @ G).to_dict()
    b = grasp_check(mug_rack_scene, T_obj, T_obj @ G).to_dict()
    assert a == b


def test_rack_placement_succeeds_and_10cm_beside_fails(mug_rack_scene):
    P = placement_candidates(mug_rack_scene.obj, "rack_hang")[0]
    good = place_check(mug_rack_scene, P)
    assert good.success, good
    assert good.fixture_contact and not good.table_contact
    beside = P.copy()
    beside[:3, 3] += 0.10 * T_WORLD_RACK[:3, 1]  # 10 cm sideways, off the peg
    bad = place_check(mug_rack_scene, beside)
    assert not bad.success and bad.reason in ("no_fixture_contact", "touches_table")


def test_upside_down_shelf_placement_fails_strict_passes_lax(bowl_shelf_scene):
    P = placement_candidates(bowl_shelf_scene.obj, "shelf_upright")[0]
    good = place_check(bowl_shelf_scene, P)
    assert good.success and good.success_lax
    flip = P @ make_T(rotation_about_axis([1, 0, 0], np.pi), [0, 0, bowl_shelf_scene.obj.landmarks["height_m"]])
    flip[2, 3] += 0.002
    bad = place_check(bowl_shelf_scene, flip)
    assert not bad.success and bad.reason == "not_upright"
    assert bad.upright_angle_deg > 150
    assert bad.success_lax  # the reference's criterion does not look at orientation


def test_bad_poses_are_rejected(mug_rack_scene):
    with pytest.raises(ValueError, match="T_world_tcp contains NaN"):
        grasp_check(mug_rack_scene, np.eye(4), np.full((4, 4), np.nan))
    sheared = np.eye(4)
    sheared[0, 1] = 0.3
    with pytest.raises(ValueError, match="T_world_obj is not a rigid"):
        place_check(mug_rack_scene, sheared)
    no_fixture = Scene(SimObject.from_procedural(make_object("bowl", 1)))
    with pytest.raises(ParameterError, match="fixture"):
        place_check(no_fixture, np.eye(4))
