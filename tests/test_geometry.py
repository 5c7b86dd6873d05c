"""The SE(3) / SO(3) helpers every layer relies on: group laws, round trips, and refusals."""

from __future__ import annotations

import numpy as np
import pytest

from lndf.errors import LndfError, ParameterError
from lndf.geometry import (
    check_rigid,
    invert_T,
    is_rigid,
    make_T,
    matrix_from_quat_wxyz,
    matrix_from_rot6d,
    quat_wxyz_from_matrix,
    random_rotation,
    rot6d_from_matrix,
    rotation_about_axis,
    rotation_angle_deg,
    transform_points,
)


def _random_T(rng: np.random.Generator) -> np.ndarray:
    return make_T(random_rotation(rng), rng.uniform(-1.0, 1.0, 3))


@pytest.mark.parametrize("seed", range(5))
def test_inverse_composition_and_points_agree(seed):
    rng = np.random.default_rng(seed)
    T_a_b, T_b_c = _random_T(rng), _random_T(rng)
    np.testing.assert_allclose(T_a_b @ invert_T(T_a_b), np.eye(4), atol=1e-12)
    np.testing.assert_allclose(invert_T(T_a_b @ T_b_c), invert_T(T_b_c) @ invert_T(T_a_b), atol=1e-12)
    points_c = rng.normal(size=(50, 3))
    # Composing the poses and applying them one after the other give the same points.
    np.testing.assert_allclose(transform_points(T_a_b @ T_b_c, points_c),
                               transform_points(T_a_b, transform_points(T_b_c, points_c)), atol=1e-12)
    np.testing.assert_allclose(transform_points(invert_T(T_a_b), transform_points(T_a_b, points_c)), points_c,
                               atol=1e-12)
    # Rigid: pairwise distances are kept.
    moved = transform_points(T_a_b, points_c)
    np.testing.assert_allclose(np.linalg.norm(moved[1:] - moved[:-1], axis=1),
                               np.linalg.norm(points_c[1:] - points_c[:-1], axis=1), atol=1e-12)


def test_random_rotation_is_proper_and_uniform():
    rng = np.random.default_rng(0)
    Rs = np.stack([random_rotation(rng) for _ in range(4000)])
    assert all(is_rigid(make_T(R)) for R in Rs[:100])
    # Haar measure: each rotated axis is uniform on the sphere (mean ~ 0, second moment I/3),
    # and the rotation angle has density (1 - cos a) / pi, whose mean is pi/2 + 2/pi.
    z = Rs[:, :, 2]
    np.testing.assert_allclose(z.mean(axis=0), 0.0, atol=0.05)
    np.testing.assert_allclose(z.T @ z / len(z), np.eye(3) / 3, atol=0.03)
    angles = np.radians([rotation_angle_deg(np.eye(3), R) for R in Rs])
    assert abs(angles.mean() - (np.pi / 2 + 2 / np.pi)) < 0.05


@pytest.mark.parametrize("seed", range(5))
def test_quaternion_round_trip_and_convention(seed):
    R = random_rotation(np.random.default_rng(seed))
    q = quat_wxyz_from_matrix(R)
    assert q[0] >= 0 and abs(np.linalg.norm(q) - 1) < 1e-12
    np.testing.assert_allclose(matrix_from_quat_wxyz(q), R, atol=1e-12)
    np.testing.assert_allclose(matrix_from_quat_wxyz(-q), R, atol=1e-12)
    # MuJoCo's (w, x, y, z): a quarter turn about z is (cos 45, 0, 0, sin 45).
    np.testing.assert_allclose(quat_wxyz_from_matrix(rotation_about_axis([0, 0, 2.0], np.pi / 2)),
                               [np.sqrt(0.5), 0, 0, np.sqrt(0.5)], atol=1e-12)


def test_rotation_about_axis_and_geodesic_angle():
    R = rotation_about_axis([1.0, 1.0, 0.0], np.radians(30))
    np.testing.assert_allclose(R @ np.array([1.0, 1.0, 0.0]), [1.0, 1.0, 0.0], atol=1e-12)
    assert rotation_angle_deg(np.eye(3), R) == pytest.approx(30.0, abs=1e-9)
    assert rotation_angle_deg(R, R) == pytest.approx(0.0, abs=1e-6)
    assert rotation_angle_deg(np.eye(3), rotation_about_axis([0, 0, 1], np.pi)) == pytest.approx(180.0, abs=1e-9)
    # The angle is invariant under a common change of frame.
    rng = np.random.default_rng(1)
    A, B, C = (random_rotation(rng) for _ in range(3))
    assert rotation_angle_deg(C @ A, C @ B) == pytest.approx(rotation_angle_deg(A, B), abs=1e-6)


@pytest.mark.parametrize("seed", range(5))
def test_rot6d_round_trip_and_continuity(seed):
    rng = np.random.default_rng(seed)
    Rs = np.stack([random_rotation(rng) for _ in range(20)])
    six = rot6d_from_matrix(Rs)
    assert six.shape == (20, 6)
    np.testing.assert_allclose(matrix_from_rot6d(six), Rs, atol=1e-12)
    # Gram-Schmidt recovers a rotation from a perturbed, unnormalised 6-D vector.
    noisy = matrix_from_rot6d(2.0 * six + rng.normal(scale=1e-3, size=six.shape))
    assert all(is_rigid(make_T(R)) for R in noisy)
    assert max(rotation_angle_deg(a, b) for a, b in zip(noisy, Rs)) < 1.0
    # No antipodal jump: a slow rotation through w = 0 moves the 6-D vector by small steps.
    path = np.stack([rotation_about_axis([1.0, 0.0, 0.0], a) for a in np.linspace(0, 2 * np.pi, 200)])
    steps = np.linalg.norm(np.diff(rot6d_from_matrix(path), axis=0), axis=1)
    assert steps.max() < 0.05


def test_rot6d_refuses_degenerate_input():
    with pytest.raises(ParameterError, match="parallel"):
        matrix_from_rot6d(np.array([1.0, 0, 0, 2.0, 0, 0]))
    with pytest.raises(ParameterError, match="6"):
        matrix_from_rot6d(np.zeros(5))


def test_is_rigid_and_check_rigid_refuse_what_is_not_a_pose():
    T = _random_T(np.random.default_rng(3))
    assert is_rigid(T)
    np.testing.assert_array_equal(check_rigid(T.tolist()), T)
    mirrored = T.copy()
    mirrored[:3, 0] *= -1
    scaled = T.copy()
    scaled[:3, :3] *= 1.01
    bottom = T.copy()
    bottom[3, 0] = 0.5
    nan = T.copy()
    nan[0, 3] = np.nan
    for bad, why in ((mirrored, "rigid"), (scaled, "rigid"), (bottom, "rigid"), (nan, "NaN"),
                     (np.eye(3), "shape"), ("pose", "matrix of numbers")):
        if not isinstance(bad, str):
            assert not is_rigid(bad)
        with pytest.raises(ParameterError, match=why) as info:
            check_rigid(bad, name="T_world_tcp")
        assert "T_world_tcp" in str(info.value)
        assert isinstance(info.value, LndfError) and isinstance(info.value, ValueError)
