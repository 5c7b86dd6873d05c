"""Convex decomposition: coacd behind a cache, and the exact analytic path."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

import lndf.objects._decompose as dec
from lndf.objects._decompose import CoacdParams, collision_hulls, decompose, revolved_convex_parts
from lndf.objects._families import make_object


def _inside_any(hulls, points):
    """Point-in-convex-hull by half-spaces: inside all face planes of some hull."""
    inside = np.zeros(len(points), dtype=bool)
    for hull in hulls:
        offsets = np.einsum("ij,ij->i", hull.face_normals, hull.triangles[:, 0])
        inside |= np.all(points @ hull.face_normals.T <= offsets + 1e-9, axis=1)
    return inside


def test_coacd_keeps_cavity_open_and_caches(tmp_path, monkeypatch):
    cup = trimesh.boolean.difference([
        trimesh.creation.cylinder(radius=0.04, height=0.08, sections=32),
        trimesh.creation.cylinder(radius=0.034, height=0.08, sections=32).apply_translation([0, 0, 0.008]),
    ], engine="manifold")
    params = CoacdParams(threshold=0.1, mcts_iterations=40, mcts_nodes=8, resolution=1000)
    calls = []
    real = dec._run_coacd
    monkeypatch.setattr(dec, "_run_coacd", lambda *a: calls.append(1) or real(*a))
    hulls = decompose(cup, params, cache_dir=tmp_path)
    assert len(hulls) >= 4 and all(h.is_convex for h in hulls)
    again = decompose(cup, params, cache_dir=tmp_path)
    assert len(calls) == 1, "second call is a cache hit"
    assert [h.vertices.tobytes() for h in hulls] == [h.vertices.tobytes() for h in again]
    assert not _inside_any(hulls, np.array([[0.0, 0.0, 0.03], [0.0, 0.0, 0.05]])).any(), "cavity open"
    other = decompose(cup, CoacdParams(threshold=0.2, mcts_iterations=40, mcts_nodes=8, resolution=1000), cache_dir=tmp_path)
    assert len(calls) == 2, "different parameters, different cache entry"
    assert other


@pytest.mark.parametrize("category", ["mug", "bowl", "bottle", "bowl_handle", "bottle_handle"])
def test_analytic_hulls_cover_the_object_and_leave_cavities_empty(category):
    obj = make_object(category, 1_000_001)
    hulls = revolved_convex_parts(obj)
    assert all(h.is_convex and h.volume > 0 for h in hulls)
    rng = np.random.default_rng(0)
    lo, hi = obj.mesh.bounds
    points = rng.uniform(lo, hi, size=(20_000, 3))
    inside_obj = obj.contains(points)
    inside_hulls = _inside_any(hulls, points)
    covered = (inside_hulls & inside_obj).sum() / inside_obj.sum()
    spill = (inside_hulls & ~inside_obj).sum() / inside_obj.sum()
    assert covered > 0.93, covered
    assert spill < 0.25, spill  # thin walls: a 1 mm skin is a large fraction of their volume
    if spill:
        _, d, _ = trimesh.proximity.closest_point(obj.mesh, points[inside_hulls & ~inside_obj][:500])
        assert d.max() < 2.5e-3, "hulls hug the surface"
    assert collision_hulls(obj)[0].vertices.tobytes() == hulls[0].vertices.tobytes()


@pytest.mark.parametrize("seed", [1_000_008, 1_000_014])
def test_bug_bowl_cavity_filled_by_a_hull(seed):
    """Bands merged one thin slice at a time, and a slice that touched the axis on its cut line,
    once made a hull fill these bowls' cavities (rim grasps then started in penetration)."""
    obj = make_object("bowl", seed)
    hulls = revolved_convex_parts(obj)
    floor_top = obj.params["foot_height_m"] + obj.params["floor_m"]
    top = obj.landmarks["height_m"]
    z = np.linspace(floor_top + 0.004, top - 0.002, 20)
    probes = [np.column_stack([np.zeros_like(z), np.zeros_like(z), z])]
    for zi in z[len(z) // 2:]:
        r_in = obj.profile.outer_radius_at(zi) - 2.5 * obj.params["wall_m"]
        probes.append(np.array([[0.5 * r_in * np.cos(a), 0.5 * r_in * np.sin(a), zi] for a in np.linspace(0, 6, 7)]))
    probes = np.vstack(probes)
    assert not obj.contains(probes).any()
    assert not _inside_any(hulls, probes).any()
