"""Clearance moves a colliding pose out of collision, judged by physics: a grasp pushed into the
mug and a bowl sunk into the shelf fail their checks, and pass once cleared."""

from __future__ import annotations

import numpy as np
import pytest

from lndf.demos._oracle import grasp_candidates, placement_candidates
from lndf.errors import ParameterError
from lndf.geometry import invert_T, make_T, rotation_about_axis
from lndf.objects._families import make_object
from lndf.sim._cameras import DEFAULT_FOCUS_WORLD, reference_cameras
from lndf.sim._checks import grasp_check, place_check
from lndf.sim._scene import Scene, SceneConfig, SimObject
from lndf.sim._solids import Box, Capsule, Cylinder, fixture_solids, gripper_corners_tcp
from lndf.transfer import _clearance as clearance
from lndf.transfer._clearance import ClearanceConfig, clear_grasp, clear_place


@pytest.fixture(scope="module")
def mug():
    scene = Scene(SimObject.from_procedural(make_object("mug", 7)), SceneConfig(fixture="rack"))
    T_obj = make_T(rotation_about_axis([0, 0, 1], 0.4), [0.01, -0.02, 0.0])
    scene.reset(T_obj)
    cloud = scene.object_cloud(reference_cameras(DEFAULT_FOCUS_WORLD))
    yield scene, T_obj, cloud
    scene.close()


@pytest.fixture(scope="module")
def bowl():
    scene = Scene(SimObject.from_procedural(make_object("bowl", 7)), SceneConfig(fixture="shelf"))
    T_obj = make_T(rotation_about_axis([0, 0, 1], -0.3), [0.0, 0.01, 0.0])
    scene.reset(T_obj)
    cloud = scene.object_cloud(reference_cameras(DEFAULT_FOCUS_WORLD))
    yield scene, T_obj, cloud
    scene.close()


def test_a_clear_grasp_is_left_alone(mug):
    scene, T_obj, cloud = mug
    T_tcp = T_obj @ grasp_candidates(scene.obj, "rim")[0]
    cleared, info = clear_grasp(cloud, T_tcp)
    assert info.clear and info.points_before == 0 and info.distance_m == 0
    np.testing.assert_array_equal(cleared, T_tcp)


def test_a_grasp_pushed_into_the_mug_is_cleared_and_then_holds(mug):
    scene, T_obj, cloud = mug
    good = T_obj @ grasp_candidates(scene.obj, "rim")[0]
    pushed = good @ make_T(None, [0.0, 0.0, 0.05])  # 5 cm further along the approach: palm on the rim
    assert grasp_check(scene, T_obj, pushed).reason == "start_in_penetration"
    cleared, info = clear_grasp(cloud, pushed)
    assert info.clear and info.points_before > 0 and info.points_after == 0
    assert 0.005 < info.distance_m <= 0.03
    np.testing.assert_allclose(cleared[:3, :3], pushed[:3, :3])  # only translated
    res = grasp_check(scene, T_obj, cleared)
    assert res.success, res


def test_a_grasp_into_the_table_is_lifted_above_it(mug):
    _, _, cloud = mug
    T_tcp = make_T(rotation_about_axis([1, 0, 0], np.pi), [0.25, 0.0, 0.004])  # top-down, pads 5.5 mm into the table
    corners_z = lambda T: (gripper_corners_tcp() @ T[:3, :3].T + T[:3, 3])[:, 2]  # noqa: E731
    assert corners_z(T_tcp).min() < 0
    cleared, info = clear_grasp(cloud, T_tcp)
    assert info.clear and corners_z(cleared).min() >= 0
    assert cleared[2, 3] > T_tcp[2, 3]
    _, no_table = clear_grasp(cloud, T_tcp, table_top_z_m=None)
    assert no_table.distance_m == 0


def test_a_bowl_sunk_into_the_shelf_is_raised_and_then_stands(bowl):
    scene, T_obj, cloud = bowl
    place = placement_candidates(scene.obj, "shelf_upright")[0]
    sunk = make_T(None, [0.0, 0.0, -0.03]) @ place
    assert place_check(scene, sunk).reason == "start_in_penetration"
    motion = sunk @ invert_T(T_obj)
    cleared, info = clear_place(cloud, motion, "shelf")
    assert info.clear and info.points_before > 0
    assert info.shift_m[2] > 0.01
    res = place_check(scene, cleared @ T_obj)
    assert res.success, res
    unchanged, none = clear_place(cloud, motion, "none")
    assert none.distance_m == 0 and np.array_equal(unchanged, motion)


def test_clearance_config_is_checked():
    with pytest.raises(ParameterError, match="step_m"):
        ClearanceConfig(step_m=0.0).validate()
    with pytest.raises(ParameterError, match="lattice"):
        ClearanceConfig(max_shift_m=0.1, step_m=0.001).validate()


@pytest.mark.parametrize("solid", [
    Box("b", make_T(rotation_about_axis([0, 0, 1], np.pi / 2), [0.01, 0.0, 0.0]), (0.02, 0.01, 0.005)),
    Cylinder("c", make_T(None, [0.0, 0.01, 0.0]), 0.012, 0.02),
    Capsule("tilted", np.array([-0.01, 0.0, -0.005]), np.array([0.02, 0.015, 0.01]), 0.006),
    Capsule("vertical", np.array([0.005, 0.0, -0.01]), np.array([0.005, 0.0, 0.02]), 0.008),
    Capsule("level", np.array([-0.02, 0.01, 0.0]), np.array([0.02, 0.01, 0.0]), 0.007),
    fixture_solids("rack")[2],
])
def test_rasterised_forbidden_shifts_equal_the_point_by_point_test(solid):
    """The difference-array rasters (boxes, upright cylinders, capsules in any orientation) forbid
    exactly the lattice shifts that put a point inside, as checking every shift and point does."""
    cfg = ClearanceConfig(max_shift_m=0.01, step_m=0.002)
    axis = clearance._lattice_axis(cfg)
    shifts = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), -1).reshape(-1, 3)
    centre = solid.a_m if isinstance(solid, Capsule) else 0.0
    points = centre + np.random.default_rng(0).uniform(-0.04, 0.04, size=(40, 3))
    margin = 0.002
    if isinstance(solid, Box):
        centre, half = clearance._aligned_half(solid)
        raster = clearance._blocked_by_box(points, centre, half + margin, axis, cfg.step_m)
    elif isinstance(solid, Capsule):
        raster = clearance._blocked_by_capsule(points, solid, margin, axis, cfg.step_m)
    else:
        raster = clearance._blocked_by_upright_cylinder(points, solid, margin, axis, cfg.step_m)
    moved = (points[None] + shifts[:, None]).reshape(-1, 3)
    brute = solid.inside(moved, margin).reshape(len(shifts), len(points)).any(axis=1)
    assert 0 < raster.reshape(-1).sum() < len(shifts)
    np.testing.assert_array_equal(raster.reshape(-1), brute)


def test_a_solid_with_no_raster_is_searched_point_by_point():
    """A tilted box (no fixture has one today; a user-defined fixture may) takes the point-by-point
    path: the shift found clears every point and no shorter lattice shift does."""
    tilted = Box("tilted", make_T(rotation_about_axis([1, 1, 0], 0.5), [0.0, 0.0, 0.0]), (0.01, 0.015, 0.01))
    assert clearance._aligned_half(tilted) is None and not clearance._upright(tilted)
    cfg = ClearanceConfig(max_shift_m=0.02, step_m=0.002)
    points = np.random.default_rng(1).uniform(-0.012, 0.012, size=(30, 3))
    result = clearance._search(points, [tilted], cfg, [0.001])
    assert result.clear and result.points_before > 0
    assert not tilted.inside(points + result.shift_m, 0.001).any()
    axis = clearance._lattice_axis(cfg)
    shifts = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), -1).reshape(-1, 3)
    shorter = shifts[np.linalg.norm(shifts, axis=1) < result.distance_m - 1e-9]
    moved = (points[None] + shorter[:, None]).reshape(-1, 3)
    assert tilted.inside(moved, 0.001).reshape(len(shorter), len(points)).any(axis=1).all()
