"""The solids of lndf.sim._solids are the compiled scene's geoms: same centres, axes and sizes."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from lndf.errors import ParameterError
from lndf.geometry import invert_T, make_T, rotation_about_axis
from lndf.objects._families import make_object
from lndf.sim._gripper import MAX_OPENING_M
from lndf.sim._scene import Scene, SceneConfig, SimObject
from lndf.sim._solids import (Box, Capsule, Cylinder, count_inside, fixture_solids, gripper_corners_tcp,
                             gripper_solids_tcp)


def _geom_pose(scene: Scene, name: str) -> tuple[np.ndarray, np.ndarray]:
    gid = mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_GEOM, name)
    assert gid >= 0, name
    return make_T(scene.data.geom_xmat[gid].reshape(3, 3), scene.data.geom_xpos[gid]), scene.model.geom_size[gid].copy()


@pytest.fixture(scope="module", params=["rack", "shelf"])
def scene(request):
    s = Scene(SimObject.from_procedural(make_object("mug", 3)), SceneConfig(fixture=request.param))
    yield s
    s.close()


def test_gripper_boxes_match_the_compiled_gripper(scene):
    T_world_tcp = make_T(rotation_about_axis([1, 0.3, 0], 2.5), [0.05, -0.1, 0.3])
    scene.reset(make_T(None, [0, 0, 0]), T_world_tcp, opening_m=MAX_OPENING_M)
    T_tcp_world = invert_T(scene.tcp_pose())
    for box in gripper_solids_tcp(MAX_OPENING_M):
        T_world_geom, size = _geom_pose(scene, box.name)
        T_tcp_geom = T_tcp_world @ T_world_geom
        np.testing.assert_allclose(T_tcp_geom[:3, 3], box.T_frame_box[:3, 3], atol=2e-4, err_msg=box.name)
        np.testing.assert_allclose(np.abs(T_tcp_geom[:3, :3]), np.eye(3), atol=1e-4, err_msg=box.name)
        np.testing.assert_allclose(size, box.half_m, atol=1e-9, err_msg=box.name)
    assert gripper_corners_tcp().shape == (8 * 5, 3)


def test_fixture_solids_match_the_compiled_fixture(scene):
    scene.reset(make_T(None, [0, 0, 0]))
    solids = fixture_solids(scene.config.fixture)
    assert solids
    for solid in solids:
        T_world_geom, size = _geom_pose(scene, solid.name)
        if isinstance(solid, Box):
            np.testing.assert_allclose(T_world_geom, solid.T_frame_box, atol=1e-9)
            np.testing.assert_allclose(size, solid.half_m, atol=1e-9)
        elif isinstance(solid, Cylinder):
            np.testing.assert_allclose(T_world_geom, solid.T_frame_cyl, atol=1e-9)
            np.testing.assert_allclose(size[:2], [solid.radius_m, solid.half_height_m], atol=1e-9)
        else:
            assert isinstance(solid, Capsule)
            axis = T_world_geom[:3, 2]
            ends = T_world_geom[:3, 3] + np.outer([-size[1], size[1]], axis)
            np.testing.assert_allclose(sorted(map(tuple, ends)), sorted(map(tuple, [solid.a_m, solid.b_m])), atol=1e-9)
            assert size[0] == pytest.approx(solid.radius_m)


def test_inside_tests_count_points_in_each_kind_of_solid():
    box = Box("b", make_T(rotation_about_axis([0, 0, 1], 0.7), [1, 0, 0]), (0.1, 0.2, 0.3))
    cyl = Cylinder("c", make_T(rotation_about_axis([1, 0, 0], np.pi / 2), [0, 1, 0]), 0.05, 0.2)
    cap = Capsule("k", np.array([0.0, 0, 1]), np.array([0.0, 0, 2]), 0.1)
    pts = np.array([[1, 0, 0.29], [1, 0, 0.31], [0, 1.19, 0.04], [0, 1.19, 0.06], [0, 0.09, 1.95], [0, 0.09, 2.05]])
    assert [count_inside(p[None], [s]) for p, s in zip(pts, [box, box, cyl, cyl, cap, cap])] == [1, 0, 1, 0, 1, 0]
    assert count_inside(pts, [box, cyl, cap]) == 3
    assert count_inside(pts[1:2], [box], margin_m=0.02) == 1
    with pytest.raises(ParameterError, match="fixture"):
        fixture_solids("table")
    with pytest.raises(ParameterError, match="opening_m"):
        gripper_solids_tcp(0.2)
