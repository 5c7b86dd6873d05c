"""Handle attachment on our bodies and on meshes that did not come from our generator."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from lndf.errors import MeshError, ParameterError
from lndf.objects._families import make_object
from lndf.objects._handles import MIN_CLEARANCE_M, HandleSpec, attach_handle
from lndf.objects._io import import_mesh, save_mesh


def _check_handle_result(body, result, handle):
    assert result.is_watertight and result.is_winding_consistent
    assert result.body_count == 1
    assert result.euler_number == body.euler_number - 2, "genus + 1"
    assert result.volume > body.volume
    assert handle.clearance_m >= MIN_CLEARANCE_M - 1e-6
    assert handle.opening_m >= MIN_CLEARANCE_M - 1e-6
    # Both ends are embedded: the exposed loop starts and ends on the wall.
    line = handle.centre_line
    _, d_ends, _ = trimesh.proximity.closest_point(body, line[[0, -1]])
    assert d_ends.max() < 1e-3


def _cup_cm_y_up() -> trimesh.Trimesh:
    """A straight-walled cup from trimesh primitives, in centimetres, Y-up (like many
    downloaded models)."""
    outer = trimesh.creation.cylinder(radius=4.0, height=10.0, sections=64)
    inner = trimesh.creation.cylinder(radius=3.6, height=10.0, sections=64)
    inner.apply_translation([0, 0, 0.6])
    cup = trimesh.boolean.difference([outer, inner], engine="manifold")
    cup.apply_transform(trimesh.transformations.rotation_matrix(-math.pi / 2, [1, 0, 0]))  # z-up -> y-up
    return cup


def test_attach_to_user_cup_in_cm_y_up(tmp_path):
    path = save_mesh(_cup_cm_y_up(), tmp_path / "cup.stl")
    body, report = import_mesh(path)
    assert report.units_used == "cm" and report.up_used == "y"
    assert body.extents == pytest.approx([0.08, 0.08, 0.10], abs=1e-3)
    result, handle = attach_handle(body, HandleSpec(shape="D"))
    _check_handle_result(body, result, handle)
    # The cavity is not pierced: points just inside the inner wall stay empty.
    z = np.linspace(0.02, 0.09, 30)
    probe = np.column_stack([np.full_like(z, 0.0355), np.zeros_like(z), z])
    assert not result.contains(probe).any()
    assert result.contains(np.column_stack([np.full_like(z, 0.038), np.zeros_like(z), z])).all()


def test_attach_to_user_bottle_in_mm():
    body = trimesh.boolean.union([
        trimesh.creation.cylinder(radius=35.0, height=150.0, sections=64),
        trimesh.creation.cone(radius=35.0, height=60.0, sections=64).apply_translation([0, 0, 75.0]),
        trimesh.creation.cylinder(radius=13.0, height=60.0, sections=48).apply_translation([0, 0, 125.0]),
    ], engine="manifold")
    body.apply_scale(0.001)
    body.apply_translation([0, 0, -body.bounds[0, 2]])
    for shape in ("round", "D", "angled"):
        result, handle = attach_handle(body, HandleSpec(shape=shape, height_frac=0.3, azimuth_deg=60.0))
        _check_handle_result(body, result, handle)
        direction = handle.centre_line.mean(axis=0)[:2]
        assert math.degrees(math.atan2(direction[1], direction[0])) == pytest.approx(60.0, abs=1.0)


@pytest.mark.parametrize("category", ["bowl", "bottle"])
def test_attach_to_procedural_bodies_through_the_mesh_path(category):
    attached = 0
    for seed in range(1_000_000, 1_000_012):
        body = make_object(category, seed).mesh
        try:
            result, handle = attach_handle(body)
        except ParameterError as exc:
            # Only a shallow bowl may refuse, and it must say why.
            assert category == "bowl" and body.extents[2] < 0.05, (seed, str(exc))
            assert "finger hole" in str(exc)
            continue
        _check_handle_result(body, result, handle)
        attached += 1
    assert attached >= 6


def test_rejects_unusable_requests():
    body = make_object("bottle", 1_000_001).mesh
    with pytest.raises(ParameterError, match="tube_radius_m"):
        attach_handle(body, HandleSpec(tube_radius_m=0.5))
    with pytest.raises(ParameterError, match="finger"):
        attach_handle(body, HandleSpec(reach_m=0.01, height_frac=0.3))
    with pytest.raises(ParameterError, match="height_frac"):
        attach_handle(body, HandleSpec(height_frac=1.5))
    open_box = trimesh.creation.box([0.1, 0.1, 0.1])
    open_box.update_faces(np.arange(len(open_box.faces) - 2))
    with pytest.raises(MeshError, match="watertight"):
        attach_handle(open_box)
