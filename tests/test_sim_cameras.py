"""Depth cameras: reference geometry, intrinsics, ray/GL agreement, object-only clouds."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from lndf.errors import ParameterError
from lndf.geometry import invert_T, make_T, random_rotation, transform_points
from lndf.objects._families import make_object
from lndf.sim._cameras import (
    DEFAULT_FOCUS_WORLD,
    Camera,
    gl_available,
    look_at,
    object_cloud_standalone,
    reference_cameras,
)


def test_reference_cameras_geometry():
    cams = reference_cameras()
    assert len(cams) == 4
    for cam, yaw in zip(cams, (20, 160, 210, 330)):
        eye = cam.T_world_cam[:3, 3]
        offset = eye - DEFAULT_FOCUS_WORLD
        assert np.linalg.norm(offset) == pytest.approx(0.9)
        # 25 degrees above the focus, looking down at it along the camera's -z.
        assert np.degrees(np.arcsin(offset[2] / 0.9)) == pytest.approx(25.0)
        forward = -cam.T_world_cam[:3, 2]
        assert np.allclose(forward, -offset / 0.9)
        assert cam.T_world_cam[2, 0] == pytest.approx(0.0, abs=1e-12)  # no roll: +x stays horizontal
        assert np.degrees(np.arctan2(offset[0], -offset[1])) % 360 == pytest.approx(yaw)
    assert np.allclose(cams[0].K, [[415.6922, 0, 320], [0, 415.6922, 240], [0, 0, 1]], atol=1e-4)


def test_intrinsics_project_backprojected_points():
    cam = Camera("c", look_at([0.5, -0.3, 0.4], [0, 0, 0.1]), 64, 48)
    depth = np.random.default_rng(0).uniform(0.3, 0.8, size=(48, 64))
    pts = cam.backproject(depth)
    pts_cv = transform_points(invert_T(cam.T_world_cam_opencv), pts)
    uv = pts_cv @ cam.K.T
    uv = uv[:, :2] / uv[:, 2:]
    rows, cols = np.divmod(np.arange(48 * 64), 64)
    assert np.allclose(uv, np.column_stack([cols + 0.5, rows + 0.5]), atol=1e-9)
    assert np.allclose(pts_cv[:, 2], depth.ravel())


def test_cloud_lies_on_the_object_and_is_partial_from_one_camera():
    obj = make_object("mug", 11)
    T = make_T(random_rotation(np.random.default_rng(1)), [0.05, -0.02, 0.15])
    cloud = object_cloud_standalone(obj.mesh, T)
    assert cloud.dtype == np.float64 and cloud.shape[1] == 3 and len(cloud) > 500
    _, dist, _ = trimesh.proximity.closest_point(obj.mesh, transform_points(invert_T(T), cloud[::7]))
    assert dist.max() < 1e-5
    one = object_cloud_standalone(obj.mesh, T, reference_cameras(T[:3, 3], 320, 240)[:1])
    assert 0 < len(one) < 0.6 * len(cloud)


def test_same_seed_same_cloud_and_seed_only_permutes():
    obj = make_object("bottle", 4)
    T = make_T(None, [0.0, 0.0, 0.0])
    a = object_cloud_standalone(obj.mesh, T, seed=3)
    b = object_cloud_standalone(obj.mesh, T, seed=3)
    plain = object_cloud_standalone(obj.mesh, T)
    assert np.array_equal(a, b)
    assert np.array_equal(np.sort(a, axis=0), np.sort(plain, axis=0))


@pytest.mark.skipif(not gl_available(), reason="no OpenGL context (set MUJOCO_GL=egl or osmesa)")
def test_gl_and_ray_clouds_agree():
    obj = make_object("bowl", 2)
    T = make_T(random_rotation(np.random.default_rng(5)), [0.1, 0.05, 0.1])
    ray = object_cloud_standalone(obj.mesh, T, backend="ray")
    gl = object_cloud_standalone(obj.mesh, T, backend="gl")
    # Same pixels hit, same points to well under a micrometre.
    assert abs(len(ray) - len(gl)) <= 0.002 * len(ray) + 2
    from scipy.spatial import cKDTree

    d, _ = cKDTree(ray).query(gl)
    assert np.percentile(d, 99) < 1e-6


def test_bad_inputs_are_rejected_with_clear_errors():
    mesh = trimesh.creation.box()
    with pytest.raises(ValueError, match="T_world_obj"):
        object_cloud_standalone(mesh, np.full((4, 4), np.nan))
    with pytest.raises(ParameterError, match="backend"):
        object_cloud_standalone(mesh, np.eye(4), backend="vulkan")
    with pytest.raises(ParameterError, match="eye and target"):
        look_at([0, 0, 0], [0, 0, 0])


def test_wrist_camera_follows_the_tcp_and_sees_between_the_fingers():
    """The wrist camera rides on the TCP (same pose in the TCP frame wherever the hand is), looks
    along the approach, and sees the TCP near the image's vertical centre line with the two
    fingertips (+-y of the TCP, 4 cm open) left and right of it."""
    from lndf.sim._cameras import T_TCP_WRIST_CAM, WRIST_CAMERA, wrist_camera

    rng = np.random.default_rng(5)
    T_world_tcp = make_T(random_rotation(rng), rng.normal(size=3))
    cam = wrist_camera(T_world_tcp, 64, 48)
    assert cam.name == WRIST_CAMERA and (cam.width, cam.height) == (64, 48)
    np.testing.assert_allclose(invert_T(T_world_tcp) @ cam.T_world_cam, T_TCP_WRIST_CAM, atol=1e-12)
    view_dir_tcp = -T_TCP_WRIST_CAM[:3, 2]
    assert view_dir_tcp[2] > 0.5  # looks along the approach (+z of the TCP)

    def pixel(p_tcp):
        p_cv = transform_points(invert_T(cam.T_world_cam_opencv), transform_points(T_world_tcp, p_tcp[None]))[0]
        assert p_cv[2] > 0, "in front of the camera"
        u, v, w = cam.K @ p_cv
        return u / w, v / w

    u_tcp, v_tcp = pixel(np.array([0.0, 0.0, 0.0]))
    u_left, v_left = pixel(np.array([0.0, 0.02, 0.0]))
    u_right, v_right = pixel(np.array([0.0, -0.02, 0.0]))
    assert abs(u_tcp - 32) < 3 and 0 <= v_tcp < 48
    assert min(u_left, u_right) < u_tcp - 5 and max(u_left, u_right) > u_tcp + 5
    assert 0 <= min(u_left, u_right) and max(u_left, u_right) < 64
