"""Descriptor-energy pose optimisation and the Geom baseline recover known rigid transforms."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from lndf.errors import ParameterError
from lndf.geometry import invert_T, make_T, random_rotation, rotation_angle_deg, transform_points
from lndf.model import NDFConfig, NDFNet
from lndf.objects._families import make_object
from lndf.transfer._geom import GeomConfig, prepare, register_to_demos
from lndf.transfer._optimizer import PoseOptimizerConfig, _run, _so3_exp, optimise_query_pose, query_pose_energies
from lndf.transfer._query_points import grasp_query_set, place_query_set


@pytest.fixture(scope="module")
def mug_cloud():
    obj = make_object("mug", 1_000_001)
    return obj, np.asarray(obj.mesh.sample(1500, seed=3))


def test_so3_exp_matches_scipy():
    from scipy.spatial.transform import Rotation

    w = torch.tensor([[0.0, 0.0, 0.0], [1e-5, 0, 0], [0.3, -1.2, 2.0]], dtype=torch.float64)
    R = _so3_exp(w).numpy()
    for i in range(3):
        assert np.allclose(R[i], Rotation.from_rotvec(w[i].numpy()).as_matrix(), atol=1e-7)


class KeypointField(torch.nn.Module):
    """A test double with the descriptor-network interface and an exactly SE(3)-equivariant,
    sharply discriminative field: descriptor k of x is exp(-|x - p_k|^2 / s^2) for 24 keypoints
    p_k picked from the cloud by farthest-point sampling, started at the point farthest from the
    centroid (so a rigidly moved, reordered copy of the cloud yields the same keypoints). It
    isolates the optimiser from the quality of a trained network."""

    def __init__(self, keypoints: int = 24, sigma_m: float = 0.04):
        super().__init__()
        self.k, self.sigma = keypoints, sigma_m
        self.dummy = torch.nn.Parameter(torch.zeros(1))

    def encode(self, cloud):
        from lndf.model import Latent

        P = cloud[0]
        chosen = [int((P - P.mean(0)).norm(dim=-1).argmax())]
        d = (P - P[chosen[0]]).norm(dim=-1)
        for _ in range(self.k - 1):
            chosen.append(int(d.argmax()))
            d = torch.minimum(d, (P - P[chosen[-1]]).norm(dim=-1))
        return Latent(cloud.mean(1), P[chosen][None])

    def query(self, latent, points):
        from lndf.model import FieldOutput

        d2 = ((points.reshape(points.shape[0], -1, 1, 3) - latent.features[:, None]) ** 2).sum(-1)
        desc = torch.nn.functional.normalize(torch.exp(-d2 / self.sigma**2) + 1e-6, dim=-1)
        return FieldOutput(torch.zeros(points.shape[:-1]), desc.view(*points.shape[:-1], self.k))


@pytest.mark.parametrize("field,coarse,iterations,loop_points,components,refine_points",
                         [("cached", 0, 200, 0, 0, 0), ("network", 0, 200, 0, 0, 0), ("cached", 1000, 80, 0, 0, 0),
                          ("cached", 1000, 80, 100, 0, 0), ("cached", 1000, 80, 100, 8, 0),
                          ("cached", 1000, 80, 100, 8, 100)])
@pytest.mark.parametrize("early_stop", ["all", "each"])
def test_optimiser_recovers_a_known_rigid_transform(mug_cloud, field, coarse, iterations, loop_points, components,
                                                     refine_points, early_stop):
    obj, cloud = mug_cloud
    model = KeypointField()
    queries = grasp_query_set("mug_rack", 300, seed=0).points
    top = obj.landmarks["height_m"]
    T_demo_tcp = make_T(np.diag([1.0, -1.0, -1.0]), [0.0, obj.landmarks["rim"]["radius"], top])
    from lndf.transfer._optimizer import target_descriptors

    target = target_descriptors(model, [cloud], [transform_points(T_demo_tcp, queries)], cloud_points=len(cloud))
    T_move = make_T(random_rotation(np.random.default_rng(1)), [0.2, -0.1, 0.3])
    cfg = PoseOptimizerConfig(n_init=12, iterations=iterations, lr=0.02, field=field, energy="cos", cloud_points=len(cloud),
                              seed=0, refine_iterations=60, coarse_candidates=coarse, loop_points=loop_points,
                              cache_components=components, refine_points=refine_points, early_stop=early_stop)
    result = optimise_query_pose(model, transform_points(T_move, cloud), queries, target, cfg)
    assert model.dummy.requires_grad and model.dummy.grad is None, "weights frozen inside, restored after"
    expected = T_move @ T_demo_tcp
    # Measured translation errors: 5.74 mm for (cached, no coarse start, 200 steps) on an AVX2-only
    # AMD EPYC and on an AVX-512 Xeon (ATen on either code path), under 5 mm for the other
    # settings; the 4 cm keypoint field is smooth, so the last millimetres converge slowly.
    assert np.linalg.norm(result.T_world_query[:3, 3] - expected[:3, 3]) < 0.008
    assert rotation_angle_deg(result.T_world_query[:3, :3], expected[:3, :3]) < 5.0
    assert np.all(np.diff(result.energies) >= 0), "candidates ranked by energy"
    assert result.candidates.shape == (12, 4, 4)
    stages = result.stage_seconds
    assert list(stages) == ["encode", "field", "coarse", "search", "refine"]
    assert min(stages.values()) >= 0 and sum(stages.values()) <= result.seconds
    assert stages["search"] > 0 and (stages["refine"] > 0) == (field == "cached"), "0 exactly without a refinement"


@pytest.mark.parametrize("field,refine_points", [("network", 0), ("cached", 50)])
def test_pose_energies_score_the_optimisers_answer_and_a_known_pose(mug_cloud, field, refine_points):
    obj, cloud = mug_cloud
    model = KeypointField()
    queries = grasp_query_set("mug_rack", 200, seed=0).points
    T_demo_tcp = make_T(np.diag([1.0, -1.0, -1.0]), [0.0, obj.landmarks["rim"]["radius"], obj.landmarks["height_m"]])
    from lndf.transfer._optimizer import target_descriptors

    target = target_descriptors(model, [cloud], [transform_points(T_demo_tcp, queries)], cloud_points=len(cloud))
    cfg = PoseOptimizerConfig(n_init=8, iterations=150, lr=0.02, field=field, energy="cos", cloud_points=len(cloud),
                              seed=0, coarse_candidates=500, refine_points=refine_points)
    result = optimise_query_pose(model, cloud, queries, target, cfg)
    far = T_demo_tcp @ make_T(np.eye(3), [0.0, 0.0, 0.08])
    e = query_pose_energies(model, cloud, queries, target, np.stack([result.T_world_query, T_demo_tcp, far]), cfg)
    assert e.shape == (3,)
    assert e[0] == pytest.approx(result.energy, abs=1e-4), "the reported energy is the network's on every query point"
    assert e[1] == pytest.approx(-1.0, abs=1e-3) and e[2] > e[1] + 0.1, "the demo pose is the optimum"
    with pytest.raises(ParameterError, match="descriptors"):
        query_pose_energies(model, cloud, queries, target[:10], T_demo_tcp, cfg)


@pytest.mark.parametrize("energy", ["cos", "l1"])
def test_nearest_demo_target_matches_the_demo_that_fits(mug_cloud, energy):
    """Two demos: a grasp on this mug's rim and one on a bowl's rim (geometry the mug does not
    have). Their mean matches neither; the nearest-demo energy finds the mug demo's grasp, and a
    stack with ``demo_target="mean"`` is exactly the mean."""
    obj, cloud = mug_cloud
    bowl = make_object("bowl", 1_000_001)
    bowl_cloud = np.asarray(bowl.mesh.sample(1500, seed=3))
    model = KeypointField()
    queries = grasp_query_set("mug_rack", 200, seed=0).points
    T_demo_tcp = make_T(np.diag([1.0, -1.0, -1.0]), [0.0, obj.landmarks["rim"]["radius"], obj.landmarks["height_m"]])
    T_bowl_tcp = make_T(np.diag([1.0, -1.0, -1.0]), [0.0, bowl.landmarks["rim"]["radius"], bowl.landmarks["height_m"]])
    from lndf.transfer._optimizer import target_descriptors

    stack = target_descriptors(model, [cloud, bowl_cloud],
                               [transform_points(T, queries) for T in (T_demo_tcp, T_bowl_tcp)],
                               cloud_points=len(cloud), mean=False)
    assert stack.shape == (2, 200, model.k)
    base = dict(n_init=8, iterations=150, lr=0.02, field="cached", energy=energy, cloud_points=len(cloud), seed=0,
                coarse_candidates=500)
    nearest_cfg, mean_cfg = PoseOptimizerConfig(**base, demo_target="nearest"), PoseOptimizerConfig(**base)
    nearest = optimise_query_pose(model, cloud, queries, stack, nearest_cfg)
    assert np.linalg.norm(nearest.T_world_query[:3, 3] - T_demo_tcp[:3, 3]) < 0.008
    assert rotation_angle_deg(nearest.T_world_query[:3, :3], T_demo_tcp[:3, :3]) < 5.0
    exact = -1.0 if energy == "cos" else 0.0
    e_nearest = query_pose_energies(model, cloud, queries, stack, T_demo_tcp, nearest_cfg)
    e_mean = query_pose_energies(model, cloud, queries, stack, T_demo_tcp, mean_cfg)
    assert e_nearest[0] == pytest.approx(exact, abs=1e-3), "the mug demo's pose matches it exactly"
    assert e_mean[0] > exact + 0.05, "the mean of a mug and a bowl demo matches the mug less well"
    from_stack = optimise_query_pose(model, cloud, queries, stack, mean_cfg)
    from_mean = optimise_query_pose(model, cloud, queries, stack.mean(axis=0), mean_cfg)
    assert np.array_equal(from_stack.candidates, from_mean.candidates), "a stack under 'mean' is its mean"


def test_consistency_weights_discount_where_the_demos_disagree(mug_cloud):
    """Two demos of one grasp whose descriptors differ at 40 % of the query points (the second
    demo's are random there): uniform weights blur the target at those points, consistency
    weights leave them out, so the true grasp scores an exact match and is found again; spread
    weights count only those points."""
    from lndf.transfer._optimizer import _point_weights, target_descriptors

    obj, cloud = mug_cloud
    model = KeypointField()
    queries = grasp_query_set("mug_rack", 200, seed=0).points
    T_demo_tcp = make_T(np.diag([1.0, -1.0, -1.0]), [0.0, obj.landmarks["rim"]["radius"], obj.landmarks["height_m"]])
    demo = target_descriptors(model, [cloud], [transform_points(T_demo_tcp, queries)], cloud_points=len(cloud))
    rng = np.random.default_rng(0)
    other = demo.copy()
    differ = rng.choice(200, size=80, replace=False)
    noise = rng.normal(size=(80, model.k))
    other[differ] = noise / np.linalg.norm(noise, axis=-1, keepdims=True)
    stack = np.stack([demo, other])
    base = dict(n_init=8, iterations=150, lr=0.02, field="cached", energy="cos", cloud_points=len(cloud), seed=0,
                coarse_candidates=500)
    weighted, uniform = PoseOptimizerConfig(**base, point_weights="consistency"), PoseOptimizerConfig(**base)
    w = _point_weights(stack, weighted, dict(dtype=torch.float64)).numpy()
    assert _point_weights(stack, uniform, dict(dtype=torch.float64)) is None
    assert w.mean() == pytest.approx(1.0)
    agree = np.setdiff1d(np.arange(200), differ)
    assert w[differ].max() < 1e-6 < w[agree].min(), "the median spread is 0, so any disagreement weighs nothing"
    w_spread = _point_weights(stack, PoseOptimizerConfig(**base, point_weights="spread"), dict(dtype=torch.float64)).numpy()
    assert w_spread.mean() == pytest.approx(1.0) and w_spread[agree].max() < 1e-5 < w_spread[differ].min()
    e_weighted = query_pose_energies(model, cloud, queries, stack, T_demo_tcp, weighted)[0]
    e_uniform = query_pose_energies(model, cloud, queries, stack, T_demo_tcp, uniform)[0]
    assert e_weighted == pytest.approx(-1.0, abs=1e-4) and e_uniform > -0.9
    T_move = make_T(random_rotation(np.random.default_rng(2)), [0.1, 0.05, -0.2])
    found = optimise_query_pose(model, transform_points(T_move, cloud), queries, stack, weighted)
    expected = T_move @ T_demo_tcp
    assert np.linalg.norm(found.T_world_query[:3, 3] - expected[:3, 3]) < 0.008
    assert rotation_angle_deg(found.T_world_query[:3, :3], expected[:3, :3]) < 5.0
    assert found.energy == pytest.approx(-1.0, abs=0.02)


def test_early_stop_ends_once_no_start_improves(mug_cloud):
    obj, cloud = mug_cloud
    model = KeypointField()
    queries = grasp_query_set("mug_rack", 100, seed=0).points
    target = np.full((100, model.k), 1 / np.sqrt(model.k))
    base = dict(n_init=4, iterations=300, field="cached", cloud_points=len(cloud), refine_top_k=0, seed=0)
    loose = optimise_query_pose(model, cloud, queries, target, PoseOptimizerConfig(**base, tolerance=1.0))
    exact = optimise_query_pose(model, cloud, queries, target, PoseOptimizerConfig(**base, tolerance=0.0))
    assert loose.iterations == 26, "a tolerance no step can beat stops after the first window"
    assert exact.iterations == 300


def test_every_start_refined(mug_cloud):
    _, cloud = mug_cloud
    queries = grasp_query_set("mug_rack", 100, seed=0).points
    model = KeypointField()
    target = np.full((100, model.k), 1 / np.sqrt(model.k))
    cfg = PoseOptimizerConfig(n_init=3, refine_top_k=5, iterations=20, refine_iterations=5, cloud_points=len(cloud),
                              coarse_candidates=100)
    result = optimise_query_pose(model, cloud, queries, target, cfg)
    assert result.candidates.shape == (3, 4, 4) and np.all(np.diff(result.energies) >= 0)


def _wavy_field(X: torch.Tensor) -> torch.Tensor:
    """A smooth field with many local minima, for the main loop on its own (float64)."""
    A = torch.tensor([[0.3, -1.1, 0.7], [0.9, 0.4, -0.6], [-0.5, 0.8, 1.2]], dtype=X.dtype)
    return torch.nn.functional.normalize(torch.sin(20 * X @ A) + torch.cos(30 * X @ A.T), dim=-1)


def _counting(calls: list[int]):
    """``_wavy_field`` that records how many poses each call evaluates."""
    def field(X):
        calls.append(X.shape[0])
        return _wavy_field(X)
    return field


def _loop_problem():
    g = torch.Generator().manual_seed(0)
    q = 0.05 * torch.randn(50, 3, generator=g, dtype=torch.float64)
    target = torch.nn.functional.normalize(torch.randn(50, 3, generator=g, dtype=torch.float64), dim=-1)
    R0 = torch.linalg.qr(torch.randn(6, 3, 3, generator=g, dtype=torch.float64))[0]
    return q, target, R0, torch.zeros(6, 3, dtype=torch.float64), 0.02 * torch.randn(6, 3, generator=g, dtype=torch.float64)


def test_each_start_stopping_on_its_own_is_torchs_adam_until_it_stops():
    q, target, R0, w0, p0 = _loop_problem()
    together = _run(_wavy_field, q, R0, w0, p0, target, "cos", 40, 0.01, 0.0)
    each = _run(_wavy_field, q, R0, w0, p0, target, "cos", 40, 0.01, 0.0, stop_each=True)
    assert each[4] == together[4] == 40, "no tolerance: every start runs every step"
    for a, b in zip(together[:4], each[:4]):  # measured: 3e-14 apart (the same arithmetic, another order)
        assert torch.allclose(a, b, rtol=0, atol=1e-10)


def test_each_start_stops_when_it_has_converged_and_keeps_its_pose():
    q, target, R0, w0, p0 = _loop_problem()
    calls: list[int] = []
    counted = _counting(calls)
    w, p, R, energy, steps = _run(counted, q, R0, w0, p0, target, "cos", 400, 0.01, 1e-4, stop_each=True)
    rows = calls[:-1]  # the last call ranks every start
    assert rows[0] == 6 and calls[-1] == 6 and len(rows) == steps < 400
    assert all(a >= b for a, b in zip(rows, rows[1:])), "a stopped start never runs again"
    assert sum(rows) < 0.9 * 6 * steps, "stopped starts are no longer computed"
    # Each start's result is its own run to its stop: rerun alone for as many steps, it lands there.
    for m in range(6):
        alone = _run(_wavy_field, q, R0[m:m + 1], w0[m:m + 1], p0[m:m + 1], target, "cos", 400, 0.01, 1e-4,
                     stop_each=True)
        assert torch.allclose(alone[1], p[m:m + 1], rtol=0, atol=1e-10)
        assert torch.allclose(alone[3], energy[m:m + 1], rtol=0, atol=1e-10)


def test_keep_after_continues_only_the_best_candidates():
    q, target, R0, w0, p0 = _loop_problem()
    calls: list[int] = []
    counted = _counting(calls)
    w, p, R, energy, steps = _run(counted, q, R0, w0, p0, target, "cos", 20, 0.01, 1e-4, keep_after=(10, 2))
    assert calls == [6] * 10 + [2] * 10 + [6], "all six for ten steps, the best two for ten, then all ranked"
    # Step 10 ranks the poses nine updates made; the two best go on as if alone, the others stop
    # with the tenth update.
    nine, ten, twenty = (_run(_wavy_field, q, R0, w0, p0, target, "cos", n, 0.01, 1e-4) for n in (9, 10, 20))
    kept = torch.zeros(6, dtype=torch.bool)
    kept[torch.argsort(nine[3])[:2]] = True
    assert torch.allclose(p[kept], twenty[1][kept], rtol=0, atol=1e-10)
    assert torch.allclose(p[~kept], ten[1][~kept], rtol=0, atol=1e-10)
    assert not torch.allclose(ten[1][~kept], twenty[1][~kept], rtol=0, atol=1e-6)


def test_geom_recovers_a_known_transform(mug_cloud):
    _, cloud = mug_cloud
    T = make_T(random_rotation(np.random.default_rng(4)), [0.1, -0.2, 0.3])
    decoy = np.asarray(make_object("bowl", 1_000_002).mesh.sample(1500, seed=5))
    res = register_to_demos(transform_points(T, cloud), [prepare(decoy), prepare(cloud)])
    assert res.demo_index == 1, "best-fitting demo wins"
    assert res.transforms.shape == (2, 4, 4) and res.fitnesses.shape == (2,)
    np.testing.assert_array_equal(res.transforms[1], res.T_demo_test)
    T_test_demo = invert_T(res.T_demo_test)
    assert np.linalg.norm(T_test_demo[:3, 3] - T[:3, 3]) < 0.005
    assert rotation_angle_deg(T_test_demo[:3, :3], T[:3, :3]) < 5.0


_GEOM_IN_A_FRESH_PROCESS = """
import json, sys
import numpy as np
from lndf.objects._families import make_object
from lndf.transfer._geom import GeomConfig, prepare, register_to_demos

def half(category, seed):  # a partial view: the half facing +x
    pts = np.asarray(make_object(category, seed).mesh.sample(8000, seed=seed))
    return pts[pts[:, 0] > np.median(pts[:, 0])]

demos = [prepare(half("bottle", 1_000_000 + i)) for i in range(2)]
res = register_to_demos(half("bottle", 1_000_036), demos, GeomConfig(ransac_max_iterations=20_000, seed=1))
print(json.dumps(res.transforms.tolist()))
"""


def test_geom_is_repeatable_across_processes():
    """Same seed, same registration, in every process: RANSAC runs on one thread. (On two, this
    case gives one of two answers by thread timing — measured 2 of 5 runs differing — so a
    baseline trial could not be rerun, nor an eval resumed, to the same records.)"""
    import subprocess
    import sys

    runs = [subprocess.Popen([sys.executable, "-c", _GEOM_IN_A_FRESH_PROCESS], stdout=subprocess.PIPE, text=True)
            for _ in range(4)]
    outputs = [run.communicate(timeout=300)[0] for run in runs]
    assert all(run.returncode == 0 for run in runs)
    assert len(set(outputs)) == 1, "every process registered the same way"
    with pytest.raises(ParameterError, match="threads"):
        GeomConfig(threads=0)


def test_query_sets():
    grasp = grasp_query_set("bottle_shelf", 1000, seed=2)
    assert grasp.points.shape == (1000, 3)
    assert grasp.points[:, 2].min() >= -0.04 and grasp.points[:, 2].max() <= 0.01
    assert np.allclose(grasp_query_set("bottle_shelf", 1000, seed=2).points, grasp.points)
    rack = place_query_set("mug_rack", 500)
    local = transform_points(invert_T(rack.T_world_frame), rack.points_world)
    assert np.hypot(local[:, 0], local[:, 1]).max() <= 0.05 + 1e-9
    shelf = place_query_set("bowl_shelf", 500)
    assert shelf.points_world[:, 2].min() >= 0.1 - 1e-9, "shelf cylinder stands on the plate"
    with pytest.raises(ParameterError):
        place_query_set("handle_grasp")
    with pytest.raises(ParameterError):
        grasp_query_set("mug_rack", 3)


def test_bad_inputs(mug_cloud):
    _, cloud = mug_cloud
    model = NDFNet(NDFConfig(latent_dim=8, hidden_dim=8, decoder_hidden=8, n_blocks=1)).eval()
    q = grasp_query_set("mug_rack", 50).points
    with pytest.raises(ParameterError, match="cloud"):
        optimise_query_pose(model, cloud[:5], q, np.zeros((50, 8)))
    with pytest.raises(ParameterError, match="descriptors"):
        optimise_query_pose(model, cloud, q, np.zeros((49, 8)))
    with pytest.raises(ParameterError, match="energy"):
        PoseOptimizerConfig(energy="l2").validate()
    with pytest.raises(ParameterError, match="refine_points"):
        PoseOptimizerConfig(refine_points=-1).validate()
    with pytest.raises(ParameterError, match="point_weights"):
        PoseOptimizerConfig(point_weights="variance").validate()
    with pytest.raises(ParameterError, match="demo_target"):
        PoseOptimizerConfig(demo_target="max").validate()
    with pytest.raises(ParameterError, match="early_stop"):
        PoseOptimizerConfig(early_stop="never").validate()
    with pytest.raises(ParameterError, match=r"\(K, Q, D\)"):
        optimise_query_pose(model, cloud, q, np.zeros((2, 3, 50, 8)))


def test_size_matched_field_finds_the_grasp_on_a_resized_copy(mug_cloud):
    """A copy of the demo mug 1.4x larger, then moved. Read through ``SizeMatched`` (cloud and
    points scaled back about the copy's centroid) its field is the demo's, moved; the optimiser
    then finds the demo's rim grasp carried over by the similarity (the same rotation; the query
    set's centroid scaled about the object's), about twice as close as on the metric field."""
    from lndf.transfer._optimizer import target_descriptors
    from lndf.transfer._transfer import SizeMatched, rms_radius_m

    obj, cloud = mug_cloud
    model = KeypointField()
    queries = grasp_query_set("mug_rack", 300, seed=0).points
    T_demo_tcp = make_T(np.diag([1.0, -1.0, -1.0]), [0.0, obj.landmarks["rim"]["radius"], obj.landmarks["height_m"]])
    target = target_descriptors(model, [cloud], [transform_points(T_demo_tcp, queries)], cloud_points=len(cloud))
    centre = cloud.mean(axis=0)
    T_move = make_T(random_rotation(np.random.default_rng(1)), [0.2, -0.1, 0.3])
    big = transform_points(T_move, centre + 1.4 * (cloud - centre))
    factor = rms_radius_m(cloud) / rms_radius_m(big)
    assert factor == pytest.approx(1 / 1.4)
    sized_model = SizeMatched(model, big.mean(axis=0), factor)

    points = np.random.default_rng(4).normal(big.mean(axis=0), 0.05, size=(50, 3))
    f32 = dict(dtype=torch.float32)
    seen = sized_model.query(sized_model.encode(torch.as_tensor(big, **f32)[None]), torch.as_tensor(points, **f32)[None])
    back = transform_points(invert_T(T_move), big.mean(axis=0) + factor * (points - big.mean(axis=0)))
    demo = model.query(model.encode(torch.as_tensor(cloud, **f32)[None]), torch.as_tensor(back, **f32)[None])
    np.testing.assert_allclose(seen.descriptors.numpy(), demo.descriptors.numpy(), atol=1e-4)

    cfg = PoseOptimizerConfig(n_init=12, iterations=150, lr=0.02, energy="cos", cloud_points=len(cloud), seed=0,
                              coarse_candidates=1000, refine_iterations=60)
    expected_R = T_move[:3, :3] @ T_demo_tcp[:3, :3]
    # The query set stays rigid while the object grew: what the similarity carries over is the
    # set's centroid, not the TCP beside it.
    c_q = queries.mean(axis=0)
    centroid_demo = transform_points(T_demo_tcp, c_q[None])[0]
    expected_p = transform_points(T_move, (centre + 1.4 * (centroid_demo - centre))[None])[0] - expected_R @ c_q

    def error(result):
        return (np.linalg.norm(result.T_world_query[:3, 3] - expected_p),
                rotation_angle_deg(result.T_world_query[:3, :3], expected_R))

    sized = error(optimise_query_pose(sized_model, big, queries, target, cfg))
    metric = error(optimise_query_pose(model, big, queries, target, cfg))
    # Measured: 16 mm / 0.9 deg through SizeMatched, 30 mm / 0.8 deg on the metric field (a
    # rigid query set cannot match a resized object exactly either way).
    assert sized[0] < 0.022 and sized[1] < 5.0
    assert metric[0] > 1.4 * sized[0]
