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
    quats_wxyz_sign_continuous,
    random_rotation,
    random_rotations,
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


# ----------------------------------------------------------------------------------------
# Group axioms and round trips, over seeded random samples (in the spirit of mink's
# test_lie_axioms.py). Float64 errors measured on 200 seeds: compositions and inverses
# <= 2.5e-15, quaternion round trips <= 7e-16 (also at 180 degrees), axis-angle <= 9e-16;
# the tolerances below leave a margin of ~100x for other CPUs' last bits.

SEEDS = range(20)
ATOL = 1e-12


def _random_quat_wxyz(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def _hamilton_wxyz(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Quaternion product a * b, (w, x, y, z), written out independently of scipy."""
    aw, av, bw, bv = a[0], a[1:], b[0], b[1:]
    return np.concatenate([[aw * bw - av @ bv], aw * bv + bw * av + np.cross(av, bv)])


def _rodrigues(axis: np.ndarray, angle: float) -> np.ndarray:
    k = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * K @ K


def _assert_rotation(R: np.ndarray, atol: float = ATOL) -> None:
    assert R.shape == (3, 3)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=atol)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=atol)
    assert abs(np.linalg.det(R) - 1.0) < atol


def _same_up_to_sign(q: np.ndarray, r: np.ndarray, atol: float = ATOL) -> bool:
    return min(np.abs(q - r).max(), np.abs(q + r).max()) < atol


@pytest.mark.parametrize("seed", SEEDS)
def test_identity_is_neutral(seed):
    rng = np.random.default_rng(seed)
    T = _random_T(rng)
    I = make_T()
    np.testing.assert_array_equal(I, np.eye(4))
    np.testing.assert_array_equal(invert_T(I), np.eye(4))
    np.testing.assert_allclose(T @ I, T, atol=0)
    np.testing.assert_allclose(I @ T, T, atol=0)
    points = rng.normal(size=(30, 3))
    np.testing.assert_allclose(transform_points(I, points), points, atol=0)
    np.testing.assert_array_equal(quat_wxyz_from_matrix(np.eye(3)), [1.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(matrix_from_quat_wxyz(np.array([1.0, 0.0, 0.0, 0.0])), np.eye(3), atol=0)
    np.testing.assert_allclose(rotation_about_axis(rng.normal(size=3), 0.0), np.eye(3), atol=ATOL)
    assert rotation_angle_deg(T[:3, :3], T[:3, :3]) == pytest.approx(0.0, abs=1e-5)


@pytest.mark.parametrize("seed", SEEDS)
def test_inverse_on_both_sides(seed):
    T = _random_T(np.random.default_rng(seed))
    T_inv = invert_T(T)
    np.testing.assert_allclose(T @ T_inv, np.eye(4), atol=ATOL)
    np.testing.assert_allclose(T_inv @ T, np.eye(4), atol=ATOL)
    np.testing.assert_allclose(invert_T(T_inv), T, atol=ATOL)
    # The transpose shortcut agrees with a general matrix inverse on rigid transforms.
    np.testing.assert_allclose(T_inv, np.linalg.inv(T), atol=ATOL)
    np.testing.assert_array_equal(T_inv[3], [0.0, 0.0, 0.0, 1.0])


@pytest.mark.parametrize("seed", SEEDS)
def test_composition_is_associative(seed):
    rng = np.random.default_rng(seed)
    A, B, C = (_random_T(rng) for _ in range(3))
    np.testing.assert_allclose((A @ B) @ C, A @ (B @ C), atol=ATOL)
    # and the inverse of a product reverses the order (non-commutative: B @ A is another pose).
    np.testing.assert_allclose(invert_T(A @ B @ C), invert_T(C) @ invert_T(B) @ invert_T(A), atol=ATOL)
    assert not np.allclose(A @ B, B @ A, atol=1e-6)


@pytest.mark.parametrize("seed", SEEDS)
def test_products_of_rigid_transforms_stay_rigid(seed):
    rng = np.random.default_rng(seed)
    P = np.eye(4)
    for _ in range(50):
        P = P @ _random_T(rng)
        _assert_rotation(P[:3, :3], atol=1e-11)
        np.testing.assert_array_equal(P[3], [0.0, 0.0, 0.0, 1.0])
    assert is_rigid(P) and is_rigid(invert_T(P))
    np.testing.assert_array_equal(check_rigid(P), P)
    np.testing.assert_array_equal(check_rigid(invert_T(P)), invert_T(P))


@pytest.mark.parametrize("seed", SEEDS)
def test_check_rigid_tolerates_float32_noise_but_not_real_errors(seed):
    rng = np.random.default_rng(seed)
    T = _random_T(rng)
    # A pose stored as float32 (a parquet column) is still a pose ...
    rounded = T.astype(np.float32)
    np.testing.assert_array_equal(check_rigid(rounded), rounded.astype(np.float64))
    # ... but a shear, a scale, a drifted rotation of 1e-3 or a mirror (orthonormal, det -1) is
    # not, whatever the seed.
    shear = T.copy()
    shear[:3, :3] = T[:3, :3] @ np.array([[1.0, 1e-3, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    drift = T.copy()
    drift[:3, :3] += 1e-3 * rng.normal(size=(3, 3))
    scaled = T.copy()
    scaled[:3, :3] *= 0.999
    mirror = T @ np.diag([1.0, 1.0, -1.0, 1.0])
    for bad in (shear, drift, scaled, mirror):
        assert not is_rigid(bad)
        with pytest.raises(ParameterError, match=r"T_a_b is not a rigid transform \(rotation must be orthonormal"):
            check_rigid(bad, name="T_a_b")


@pytest.mark.parametrize("seed", SEEDS)
def test_make_T_builds_and_decomposes(seed):
    rng = np.random.default_rng(seed)
    R, t = random_rotation(rng), rng.uniform(-2.0, 2.0, 3)
    T = make_T(R, t)
    assert T.shape == (4, 4) and T.dtype == np.float64
    np.testing.assert_array_equal(T[:3, :3], R)
    np.testing.assert_array_equal(T[:3, 3], t)
    np.testing.assert_array_equal(T[3], [0.0, 0.0, 0.0, 1.0])
    np.testing.assert_array_equal(make_T(R)[:3, 3], np.zeros(3))
    np.testing.assert_array_equal(make_T(t=t)[:3, :3], np.eye(3))
    # Rotate first, then translate: T = Trans(t) @ Rot(R), never the other way round.
    np.testing.assert_allclose(make_T(t=t) @ make_T(R), T, atol=ATOL)
    assert not np.allclose(make_T(R) @ make_T(t=t), T, atol=1e-6)
    # Round trip through the pieces (and through the inverse's pieces).
    np.testing.assert_array_equal(make_T(T[:3, :3], T[:3, 3]), T)
    T_inv = invert_T(T)
    np.testing.assert_allclose(T_inv[:3, :3], R.T, atol=ATOL)
    np.testing.assert_allclose(T_inv[:3, 3], -R.T @ t, atol=ATOL)


@pytest.mark.parametrize("seed", SEEDS)
def test_transform_points_is_homogeneous_multiplication_and_composes(seed):
    rng = np.random.default_rng(seed)
    T_a_b, T_b_c = _random_T(rng), _random_T(rng)
    points_c = rng.normal(size=(40, 3))
    homogeneous = np.hstack([points_c, np.ones((40, 1))])
    expected = (T_b_c @ homogeneous.T).T
    np.testing.assert_allclose(expected[:, 3], 1.0, atol=0)
    np.testing.assert_allclose(transform_points(T_b_c, points_c), expected[:, :3], atol=ATOL)
    # T_a_c = T_a_b @ T_b_c: c-frame points to a by way of b.
    T_a_c = T_a_b @ T_b_c
    np.testing.assert_allclose(transform_points(T_a_c, points_c),
                               transform_points(T_a_b, transform_points(T_b_c, points_c)), atol=ATOL)
    np.testing.assert_allclose(transform_points(invert_T(T_a_c), transform_points(T_a_c, points_c)), points_c,
                               atol=ATOL)
    # A single point as a list works as one row; the input is not modified.
    before = points_c.copy()
    transform_points(T_a_c, points_c)
    np.testing.assert_array_equal(points_c, before)
    np.testing.assert_allclose(transform_points(T_a_c, points_c[:1].tolist()), transform_points(T_a_c, points_c)[:1],
                               atol=0)


@pytest.mark.parametrize("seed", SEEDS)
def test_random_rotation_is_proper_orthonormal_and_seeded(seed):
    R = random_rotation(np.random.default_rng(seed))
    _assert_rotation(R)
    # The same seed gives the same bits; the next draw and another seed give other rotations.
    np.testing.assert_array_equal(random_rotation(np.random.default_rng(seed)), R)
    rng = np.random.default_rng(seed)
    first, second = random_rotation(rng), random_rotation(rng)
    np.testing.assert_array_equal(first, R)
    assert rotation_angle_deg(first, second) > 1e-3
    assert rotation_angle_deg(R, random_rotation(np.random.default_rng(seed + 1000))) > 1e-3


@pytest.mark.parametrize("seed", SEEDS)
def test_quaternion_round_trips_both_ways_with_sign_ambiguity(seed):
    rng = np.random.default_rng(seed)
    q = _random_quat_wxyz(rng)
    R = matrix_from_quat_wxyz(q)
    _assert_rotation(R)
    # q and -q are the same rotation; quat_wxyz_from_matrix returns the one with w >= 0.
    np.testing.assert_allclose(matrix_from_quat_wxyz(-q), R, atol=ATOL)
    back = quat_wxyz_from_matrix(R)
    assert back[0] >= 0
    np.testing.assert_allclose(back, q if q[0] >= 0 else -q, atol=ATOL)
    # Matrix -> quaternion -> matrix.
    R2 = random_rotation(rng)
    np.testing.assert_allclose(matrix_from_quat_wxyz(quat_wxyz_from_matrix(R2)), R2, atol=ATOL)


@pytest.mark.parametrize("seed", SEEDS)
def test_quaternion_product_is_matrix_product(seed):
    rng = np.random.default_rng(seed)
    a, b = _random_quat_wxyz(rng), _random_quat_wxyz(rng)
    # The wxyz convention is the Hamilton one MuJoCo uses: R(a * b) = R(a) @ R(b).
    np.testing.assert_allclose(matrix_from_quat_wxyz(_hamilton_wxyz(a, b)),
                               matrix_from_quat_wxyz(a) @ matrix_from_quat_wxyz(b), atol=ATOL)
    conj = a * np.array([1.0, -1.0, -1.0, -1.0])
    np.testing.assert_allclose(matrix_from_quat_wxyz(conj), matrix_from_quat_wxyz(a).T, atol=ATOL)


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("below_pi", [0.0, 1e-12, 1e-8, 1e-4])
def test_quaternion_round_trip_near_half_turn(seed, below_pi):
    axis = np.random.default_rng(seed).normal(size=3)
    unit = axis / np.linalg.norm(axis)
    angle = np.pi - below_pi
    R = rotation_about_axis(axis, angle)
    q = quat_wxyz_from_matrix(R)
    assert q[0] >= 0 and abs(np.linalg.norm(q) - 1.0) < ATOL
    # (cos a/2, sin a/2 * axis): w is ~0 here, so the sign of the vector part is free at exactly pi.
    expected = np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * unit])
    assert _same_up_to_sign(q, expected)
    if below_pi >= 1e-8:  # w clearly positive: the sign is fixed
        np.testing.assert_allclose(q, expected, atol=ATOL)
    np.testing.assert_allclose(matrix_from_quat_wxyz(q), R, atol=ATOL)
    np.testing.assert_allclose(matrix_from_quat_wxyz(-q), R, atol=ATOL)
    # arccos of the trace resolves ~1e-6 degrees next to 0 and 180 (measured 1.2e-6).
    assert rotation_angle_deg(np.eye(3), R) == pytest.approx(np.degrees(angle), abs=1e-5)


@pytest.mark.parametrize("seed", SEEDS)
def test_axis_angle_agrees_with_rodrigues_and_composes(seed):
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=3) * rng.uniform(0.1, 10.0)  # any length
    a, b = rng.uniform(-np.pi, np.pi, 2)
    R = rotation_about_axis(axis, a)
    _assert_rotation(R)
    np.testing.assert_allclose(R, _rodrigues(axis, a), atol=ATOL)
    np.testing.assert_allclose(R @ axis, axis, atol=ATOL * np.linalg.norm(axis))
    # One-parameter subgroup: angles add, the inverse is the negative angle, the axis scale is free.
    np.testing.assert_allclose(R @ rotation_about_axis(axis, b), rotation_about_axis(axis, a + b), atol=ATOL)
    np.testing.assert_allclose(rotation_about_axis(axis, -a), R.T, atol=ATOL)
    np.testing.assert_allclose(rotation_about_axis(-axis, a), R.T, atol=ATOL)
    np.testing.assert_allclose(rotation_about_axis(axis / np.linalg.norm(axis), a), R, atol=ATOL)
    # Its quaternion is (cos a/2, sin a/2 * axis) up to sign, and its angle is |a|.
    unit = axis / np.linalg.norm(axis)
    assert _same_up_to_sign(quat_wxyz_from_matrix(R), np.concatenate([[np.cos(a / 2)], np.sin(a / 2) * unit]))
    assert rotation_angle_deg(np.eye(3), R) == pytest.approx(abs(np.degrees(a)), abs=1e-6)


@pytest.mark.parametrize("seed", SEEDS)
def test_geodesic_angle_is_a_bi_invariant_metric(seed):
    rng = np.random.default_rng(seed)
    A, B, C, G = (random_rotation(rng) for _ in range(4))
    d = rotation_angle_deg
    assert 0.0 <= d(A, B) <= 180.0
    assert d(A, B) == pytest.approx(d(B, A), abs=1e-9)
    assert d(A, C) <= d(A, B) + d(B, C) + 1e-9
    assert d(G @ A, G @ B) == pytest.approx(d(A, B), abs=1e-6)
    assert d(A @ G, B @ G) == pytest.approx(d(A, B), abs=1e-6)
    assert d(A, B) == pytest.approx(d(np.eye(3), A.T @ B), abs=1e-6)


@pytest.mark.parametrize("seed", SEEDS)
def test_sign_continuous_quaternions_keep_rotations_and_never_jump(seed):
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=3)
    # A full turn from a random start: its quaternions go from q0 to -q0, so the canonical
    # w >= 0 ones must jump to the antipode somewhere on the way.
    angles = np.linspace(0.0, 2 * np.pi, 73)
    start = random_rotation(rng)
    quats = np.stack([quat_wxyz_from_matrix(start @ rotation_about_axis(axis, t)) for t in angles])
    assert np.min(np.einsum("ij,ij->i", quats[1:], quats[:-1])) < 0
    fixed = quats_wxyz_sign_continuous(quats)
    assert np.min(np.einsum("ij,ij->i", fixed[1:], fixed[:-1])) > 0.9
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", fixed, quats)), 1.0, atol=ATOL)  # each row is +-q
    for q, q0 in zip(fixed, quats):
        np.testing.assert_allclose(matrix_from_quat_wxyz(q), matrix_from_quat_wxyz(q0), atol=ATOL)
    np.testing.assert_array_equal(fixed[0], quats[0])
    # first_near picks the first row's sign; align_to takes each row's sign from its partner.
    flipped = quats_wxyz_sign_continuous(quats, first_near=-quats[0])
    np.testing.assert_allclose(flipped, -fixed, atol=0)
    signs = np.where(rng.uniform(size=len(quats)) < 0.5, -1.0, 1.0)
    np.testing.assert_allclose(quats_wxyz_sign_continuous(quats, align_to=fixed * signs[:, None]),
                               fixed * signs[:, None], atol=0)
    np.testing.assert_allclose(quats, np.stack([quat_wxyz_from_matrix(start @ rotation_about_axis(axis, t))
                                                for t in angles]), atol=0)  # the input is not changed


@pytest.mark.parametrize("n", [1, 5, 2000])
def test_random_rotations_are_n_draws_of_random_rotation(n):
    # The optimiser's starts draw their rotations in one call; seeded trials must not change.
    one_by_one, batched = np.random.default_rng(7), np.random.default_rng(7)
    expected = np.stack([random_rotation(one_by_one) for _ in range(n)])
    Rs = random_rotations(batched, n)
    assert Rs.shape == (n, 3, 3) and np.array_equal(Rs, expected)
    assert one_by_one.random() == batched.random()
