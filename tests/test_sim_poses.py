"""Object pose and scale sampling."""

from __future__ import annotations

import numpy as np
import pytest

from lndf.errors import ParameterError
from lndf.geometry import is_rigid, transform_points
from lndf.objects._families import make_object
from lndf.sim._poses import SCALE_RANGE, sample_object_pose, sample_scale


def test_upright_rests_on_the_table_with_random_yaw():
    mesh = make_object("mug", 2).mesh
    rng = np.random.default_rng(0)
    yaws = []
    for _ in range(20):
        s = sample_object_pose(mesh, "upright", rng)
        assert is_rigid(s.T_world_obj) and not s.held
        assert transform_points(s.T_world_obj, mesh.vertices)[:, 2].min() == pytest.approx(0.0, abs=1e-9)
        assert s.T_world_obj[2, 2] == pytest.approx(1.0)
        yaws.append(np.arctan2(s.T_world_obj[1, 0], s.T_world_obj[0, 0]))
    assert np.ptp(yaws) > 3.0


def test_arbitrary_is_uniform_and_floats_clear_of_the_table():
    mesh = make_object("bottle", 2).mesh
    rng = np.random.default_rng(1)
    z_axes = []
    for _ in range(400):
        s = sample_object_pose(mesh, "arbitrary", rng)
        assert s.held
        assert transform_points(s.T_world_obj, mesh.vertices)[:, 2].min() >= 0.15 - 1e-9
        z_axes.append(s.T_world_obj[:3, 2])
    # Uniform on SO(3): each axis is uniform on the sphere, so its z component is uniform in [-1, 1].
    assert abs(np.mean(np.array(z_axes)[:, 2])) < 0.1
    assert np.mean(np.abs(np.array(z_axes)[:, 2]) < 0.5) == pytest.approx(0.5, abs=0.08)


def test_scale_uses_the_intended_range_and_seeds_repeat():
    rng = np.random.default_rng(2)
    scales = [sample_scale(rng) for _ in range(500)]
    assert SCALE_RANGE == (0.95, 1.05)
    assert min(scales) >= 0.95 and max(scales) <= 1.05 and np.ptp(scales) > 0.09
    mesh = make_object("bowl", 0).mesh
    a = sample_object_pose(mesh, "arbitrary", np.random.default_rng(9)).T_world_obj
    b = sample_object_pose(mesh, "arbitrary", np.random.default_rng(9)).T_world_obj
    assert np.array_equal(a, b)
    with pytest.raises(ParameterError, match="pose kind"):
        sample_object_pose(mesh, "sideways", rng)
