"""Procedural families: valid solids, determinism, landmarks, exact containment."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from lndf.objects._families import CATEGORIES, make_object
from lndf.objects._handles import MIN_CLEARANCE_M
from lndf.errors import ParameterError

SEEDS = list(range(1_000_000, 1_000_020)) + list(range(0, 5))


@pytest.mark.parametrize("category", CATEGORIES)
def test_meshes_are_valid_solids(category):
    has_handle = category in ("mug", "bowl_handle", "bottle_handle")
    for seed in SEEDS:
        obj = make_object(category, seed)
        mesh = obj.mesh
        assert mesh.is_watertight and mesh.is_winding_consistent, obj.object_id
        assert mesh.body_count == 1, obj.object_id
        # A handle adds one hole through the solid: genus 1 (Euler number 0) instead of 0 (2).
        assert mesh.euler_number == (0 if has_handle else 2), obj.object_id
        assert mesh.volume > 0
        lo, hi = mesh.bounds
        assert abs(lo[2]) < 1e-9, "base at z = 0"
        assert np.allclose(obj.profile.polygon.bounds[0], 0.0), "axis of revolution on +z"
        if has_handle:
            apex = np.array(obj.landmarks["handle"]["centre_line"]).max(axis=0)
            assert apex[0] > obj.profile.outer_radius_at(apex[2] if apex[2] < hi[2] else hi[2] - 1e-3), "handle toward +x"
            assert hi[0] > -lo[0] + 0.005


def test_real_world_sizes():
    ranges = {"mug": (2, 0.08, 0.12), "bottle": (2, 0.15, 0.30)}
    for seed in SEEDS:
        for category, (axis, lo, hi) in ranges.items():
            e = make_object(category, seed).mesh.extents
            assert lo - 1e-6 <= e[axis] <= hi + 1e-6
        bowl = make_object("bowl", seed).mesh.extents
        assert 0.12 - 1e-3 <= bowl[0] <= 0.20 + 5e-3


def test_variety_across_seeds():
    for category in CATEGORIES:
        extents = np.array([make_object(category, s).mesh.extents for s in SEEDS[:12]])
        assert np.all(extents.std(axis=0) > 0.002), category


def test_same_seed_same_bytes_different_seed_different_mesh():
    for category in CATEGORIES:
        a, b = make_object(category, 1_000_003), make_object(category, 1_000_003)
        assert a.mesh.vertices.tobytes() == b.mesh.vertices.tobytes()
        assert a.mesh.faces.tobytes() == b.mesh.faces.tobytes()
        assert a.mesh.export(file_type="ply") == b.mesh.export(file_type="ply")
        c = make_object(category, 1_000_004)
        assert c.mesh.vertices.shape != a.mesh.vertices.shape or not np.allclose(c.mesh.vertices, a.mesh.vertices)


def test_landmarks():
    for seed in SEEDS[:8]:
        for category in ("mug", "bowl", "bowl_handle"):
            obj = make_object(category, seed)
            rim = obj.landmarks["rim"]
            top = obj.mesh.bounds[1, 2]
            assert rim["centre"][2] == pytest.approx(top, abs=1e-6)
            # The rim circle runs through the wall: its points just below the top are inside.
            angles = np.linspace(0, 2 * np.pi, 16, endpoint=False)
            r = rim["radius"]
            ring = np.column_stack([r * np.cos(angles), r * np.sin(angles), np.full(16, top - 0.0015)])
            if "handle" in obj.landmarks:
                ring = ring[np.abs(angles - 0) > 0.4]
            assert obj.contains(ring).all(), obj.object_id
        for category in ("bottle", "bottle_handle"):
            obj = make_object(category, seed)
            neck = obj.landmarks["neck"]
            c = np.array(neck["centre"])
            assert obj.profile.outer_radius_at(c[2]) == pytest.approx(neck["radius"], abs=3e-4)
        for category in ("mug", "bowl_handle", "bottle_handle"):
            handle = make_object(category, seed).landmarks["handle"]
            assert handle["clearance_m"] >= MIN_CLEARANCE_M - 1e-6
            assert handle["opening_m"] >= MIN_CLEARANCE_M - 1e-6
            line = np.array(handle["centre_line"])
            assert np.all(line[:, 0] > 0) and np.allclose(line[:, 1], 0.0, atol=1e-9)


@pytest.mark.parametrize("category", CATEGORIES)
def test_contains_matches_mesh_inside_test(category):
    rng = np.random.default_rng(7)
    for seed in (1_000_001, 1_000_002):
        obj = make_object(category, seed)
        lo, hi = obj.mesh.bounds
        points = rng.uniform(lo - 0.01, hi + 0.01, size=(5_000, 3))
        exact = obj.contains(points)
        by_mesh = obj.mesh.contains(points)
        disagree = exact != by_mesh
        assert disagree.mean() < 0.003, (obj.object_id, disagree.mean())
        if disagree.any():
            # Disagreement only in the thin shell where the tessellated surface departs from
            # the exact solid.
            _, dist, _ = trimesh.proximity.closest_point(obj.mesh, points[disagree])
            assert dist.max() < 2e-4, (obj.object_id, dist.max())
        assert 0.005 < exact.mean() < 0.9


def test_cavity_is_empty_and_handle_is_solid():
    mug = make_object("mug", 1_000_000)
    height = mug.landmarks["height_m"]
    inner = mug.landmarks["rim"]["radius"] - mug.landmarks["rim"]["wall_thickness"]
    cavity = np.array([[0.0, 0.0, height * 0.6], [inner * 0.5, 0.0, height * 0.8]])
    assert not mug.contains(cavity).any()
    line = np.array(mug.landmarks["handle"]["centre_line"])
    assert mug.contains(line).all()


def test_bad_arguments():
    with pytest.raises(ParameterError, match="unknown category"):
        make_object("teapot", 1)
    with pytest.raises(ParameterError, match="seed"):
        make_object("mug", -3)


def test_bug_mug_322_union_not_watertight():
    """manifold3d's union once came out open for this mug's handle; the object is redrawn."""
    mesh = make_object("mug", 322).mesh
    assert mesh.is_watertight and mesh.body_count == 1 and mesh.euler_number == 0
