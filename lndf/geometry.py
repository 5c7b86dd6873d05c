"""SE(3) / SO(3) helpers shared by every layer.

Poses are 4x4 float64 homogeneous matrices named ``T_<to>_<from>``; rotations are 3x3.
Quaternions follow MuJoCo's ``(w, x, y, z)`` order.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from lndf.errors import ParameterError

__all__ = [
    "make_T",
    "invert_T",
    "transform_points",
    "is_rigid",
    "check_rigid",
    "random_rotation",
    "random_rotations",
    "quat_wxyz_from_matrix",
    "matrix_from_quat_wxyz",
    "quats_wxyz_sign_continuous",
    "rot6d_from_matrix",
    "matrix_from_rot6d",
    "rotation_about_axis",
    "rotation_angle_deg",
]


def make_T(R: np.ndarray | None = None, t: np.ndarray | None = None) -> np.ndarray:
    """Homogeneous transform from a rotation ``R`` (3x3) and translation ``t`` (3,)."""
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if t is not None:
        T[:3, 3] = t
    return T


def invert_T(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid transform (uses the transpose, not a general inverse)."""
    R = T[:3, :3]
    out = np.eye(4)
    out[:3, :3] = R.T
    out[:3, 3] = -R.T @ T[:3, 3]
    return out


def transform_points(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply ``T`` (4x4) to ``points`` (N, 3)."""
    points = np.asarray(points, dtype=np.float64)
    return points @ T[:3, :3].T + T[:3, 3]


def is_rigid(T: np.ndarray, atol: float = 1e-6) -> bool:
    """True if ``T`` is a finite 4x4 proper rigid transform."""
    T = np.asarray(T)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        return False
    R = T[:3, :3]
    return (
        np.allclose(R.T @ R, np.eye(3), atol=atol)
        and abs(np.linalg.det(R) - 1.0) < atol
        and np.allclose(T[3], [0, 0, 0, 1], atol=atol)
    )


def check_rigid(T: np.ndarray, name: str = "pose") -> np.ndarray:
    """Return ``T`` as float64 or raise ``ParameterError`` (an ``LndfError`` and a ``ValueError``,
    so the CLI and the studio show it as a message) naming the pose and the problem."""
    try:
        T = np.asarray(T, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{name} must be a 4x4 homogeneous matrix of numbers ({exc})") from None
    if T.shape != (4, 4):
        raise ParameterError(f"{name} must be a 4x4 homogeneous matrix, got shape {T.shape}")
    if not np.all(np.isfinite(T)):
        raise ParameterError(f"{name} contains NaN or infinite values")
    if not is_rigid(T, atol=1e-5):
        raise ParameterError(
            f"{name} is not a rigid transform (rotation must be orthonormal with det +1 "
            "and the last row [0, 0, 0, 1])"
        )
    return T


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """Uniformly random rotation matrix (Haar measure on SO(3))."""
    return random_rotations(rng, 1)[0]


def random_rotations(rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, 3, 3) uniformly random rotations: the matrices, and the generator's state after, of n
    calls of ``random_rotation``, at one call's cost (a normalised Gaussian quaternion each)."""
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return Rotation.from_quat(q).as_matrix().reshape(n, 3, 3)


def quat_wxyz_from_matrix(R: np.ndarray) -> np.ndarray:
    """Rotation matrix -> unit quaternion (w, x, y, z) with w >= 0."""
    x, y, z, w = Rotation.from_matrix(R).as_quat()
    q = np.array([w, x, y, z])
    return q if w >= 0 else -q


def quats_wxyz_sign_continuous(quats_wxyz: np.ndarray, first_near: np.ndarray | None = None,
                               align_to: np.ndarray | None = None) -> np.ndarray:
    """Signs of a (N, 4) quaternion sequence (w, x, y, z) chosen so that it never jumps to the
    antipode (q and -q are the same rotation): a copy where consecutive rows have a dot product
    >= 0.

    ``first_near`` (4,): the first row takes the sign nearer this quaternion (so sequences that
    start alike get alike signs); default: the first row as given. ``align_to`` (N, 4): instead,
    each row takes the sign of the row of ``align_to`` beside it (a commanded orientation beside
    the observed one); the result is then continuous wherever ``align_to`` is and the two
    differ by less than 180 degrees of rotation.
    """
    q = np.array(quats_wxyz, dtype=np.float64, copy=True).reshape(-1, 4)
    if len(q) == 0:
        return q
    if align_to is not None:
        ref = np.asarray(align_to, dtype=np.float64).reshape(q.shape)
        q[np.einsum("ij,ij->i", q, ref) < 0] *= -1.0
        return q
    if first_near is not None and float(np.dot(q[0], np.asarray(first_near, dtype=np.float64))) < 0:
        q[0] *= -1.0
    # Flip each row against the previous (already fixed) one: the cumulative product of the
    # pairwise signs.
    pair = np.einsum("ij,ij->i", q[1:], q[:-1])
    signs = np.concatenate([[1.0], np.cumprod(np.where(pair < 0, -1.0, 1.0))])
    return q * signs[:, None]


def matrix_from_quat_wxyz(q: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) -> rotation matrix."""
    w, x, y, z = q
    return Rotation.from_quat([x, y, z, w]).as_matrix()


def rot6d_from_matrix(R: np.ndarray) -> np.ndarray:
    """Rotations (..., 3, 3) -> their first two columns, (..., 6) ordered r11 r21 r31 r12 r22 r32:
    the continuous 6-D representation of Zhou et al. (CVPR 2019), which has no antipodal
    ambiguity for a policy to regress."""
    R = np.asarray(R, dtype=np.float64)
    return np.concatenate([R[..., :, 0], R[..., :, 1]], axis=-1)


def matrix_from_rot6d(six: np.ndarray) -> np.ndarray:
    """(..., 6) -> rotations (..., 3, 3) by Gram-Schmidt on the two 3-vectors (any scale; the
    first gives the direction of the first column)."""
    six = np.asarray(six, dtype=np.float64)
    if six.shape[-1:] != (6,):
        raise ParameterError(f"a 6-D rotation needs 6 numbers in its last axis, got shape {six.shape}")
    a, b = six[..., :3], six[..., 3:]
    a_norm = np.linalg.norm(a, axis=-1, keepdims=True)
    b_perp = b - np.sum(a * b, axis=-1, keepdims=True) * a / np.maximum(a_norm, 1e-300) ** 2
    b_norm = np.linalg.norm(b_perp, axis=-1, keepdims=True)
    if np.any(a_norm < 1e-9) or np.any(b_norm < 1e-9 * np.maximum(1.0, np.linalg.norm(b, axis=-1, keepdims=True))):
        raise ParameterError("a 6-D rotation's two vectors must be non-zero and not parallel")
    x, y = a / a_norm, b_perp / b_norm
    return np.stack([x, y, np.cross(x, y)], axis=-1)


def rotation_about_axis(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """Rotation of ``angle_rad`` about the (not necessarily unit) ``axis``."""
    axis = np.asarray(axis, dtype=np.float64)
    return Rotation.from_rotvec(axis / np.linalg.norm(axis) * angle_rad).as_matrix()


def rotation_angle_deg(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """Geodesic angle between two rotations, degrees."""
    cos = (np.trace(R_a.T @ R_b) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))
