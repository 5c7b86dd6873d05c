"""Training data: exact labels, balance, augmentation consistency, determinism, resumable shards."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from lndf.errors import ParameterError
from lndf.objects._families import make_object
from lndf.training._configs import DataConfig, SensorNoise
from lndf.training._data import ShardSampler, generate_shards, load_shards, make_sample, surface_cloud

CFG = DataConfig(objects_per_category=2, cloud_source="surface", cloud_points=300, queries_per_class=200,
                 shard_size=4)


def test_sample_labels_are_exact_and_balanced():
    s = make_sample("mug", 5, np.random.default_rng(0), CFG, surface_cloud)
    assert s["cloud"].shape == (300, 3) and s["queries"].shape == (400, 3)
    assert np.allclose(s["cloud"].mean(0), 0, atol=1e-6)
    # map the stored queries back into the object frame and ask the object itself
    T = s["T_world_obj"]
    q_world = s["queries"].astype(np.float64) + s["centre_world"]
    q_obj = (q_world - T[:3, 3]) @ T[:3, :3]
    inside = make_object("mug", 5).contains(q_obj / s["scale"])
    assert inside[:200].all() and not inside[200:].any()


def test_same_seed_same_bytes():
    a = make_sample("bowl", 3, np.random.default_rng(1), CFG, surface_cloud)
    b = make_sample("bowl", 3, np.random.default_rng(1), CFG, surface_cloud)
    for k in a:
        assert np.array_equal(a[k], b[k])


def test_shards_resume_and_reproduce(tmp_path):
    folder = generate_shards(CFG, tmp_path, progress=False)
    first = load_shards(folder)
    assert len(first) == 6
    (folder / "shard_00001.npz").unlink()
    generate_shards(CFG, tmp_path, progress=False)
    again = load_shards(folder)
    assert np.array_equal(first.queries, again.queries) and np.array_equal(first.cloud, again.cloud)
    assert sorted(set(first.category.tolist())) == [0, 1, 2]


@pytest.fixture(scope="module")
def shards(tmp_path_factory):
    return load_shards(generate_shards(CFG, tmp_path_factory.mktemp("d"), progress=False))


def test_augmented_pairs_are_the_same_object_points(shards):
    sampler = ShardSampler(shards, batch_size=3, cloud_points=200, queries_per_class=150, seed=0)
    b = sampler.batch(4)
    assert b.cloud.shape == (3, 200, 3) and b.queries.shape == (3, 300, 3) and b.labels.shape == (3, 300)
    assert torch.allclose(b.cloud.mean(1), torch.zeros(3, 3), atol=1e-6)
    # the second copy is the first under R2, point for point (so query i is the same object point)
    assert torch.allclose(b.queries_rot, b.queries @ b.R2.transpose(1, 2), atol=1e-5)
    assert torch.allclose(b.cloud_rot, b.cloud @ b.R2.transpose(1, 2), atol=1e-5)
    assert torch.allclose(torch.det(b.R2), torch.ones(3), atol=1e-5)
    # rotation preserves the distances the contrastive targets are computed from
    d0 = torch.cdist(b.queries, b.queries, compute_mode="donot_use_mm_for_euclid_dist")
    d1 = torch.cdist(b.queries_rot, b.queries_rot, compute_mode="donot_use_mm_for_euclid_dist")
    assert torch.allclose(d0, d1, atol=1e-5)
    assert b.labels[:, :150].eq(1).all() and b.labels[:, 150:].eq(0).all()


def test_batches_depend_only_on_seed_and_step(shards):
    a = ShardSampler(shards, batch_size=2, cloud_points=100, queries_per_class=50, seed=3)
    b = ShardSampler(shards, batch_size=2, cloud_points=100, queries_per_class=50, seed=3)
    b.batch(0)
    assert torch.equal(a.batch(7).queries, b.batch(7).queries)
    assert not torch.equal(a.batch(7).queries, a.batch(8).queries)


def _upper_half_cloud(mesh, T_world_obj, seed):
    """A pose-dependent partial cloud: the half of the surface above the object's centre in the
    world, as a camera above would see more of the top."""
    world = surface_cloud(mesh, T_world_obj, seed)
    return world[world[:, 2] > np.median(world[:, 2])]


def test_second_view_is_another_partial_cloud_in_the_first_frame():
    cfg = DataConfig(objects_per_category=1, cloud_source="surface", cloud_points=300, queries_per_class=100,
                     second_view=True, upright_fraction=0.0)
    s = make_sample("mug", 5, np.random.default_rng(0), cfg, _upper_half_cloud)
    T, obj = s["T_world_obj"], make_object("mug", 5)
    for cloud in (s["cloud"], s["cloud2"]):  # both on the object's surface, in the queries' frame
        pts_obj = ((cloud.astype(np.float64) + s["centre_world"]) - T[:3, 3]) @ T[:3, :3] / s["scale"]
        _, dist, _ = obj.mesh.nearest.on_surface(pts_obj)
        assert dist.max() < 1e-5
    # a different pose saw a different part: many second-view points are far from the first view
    gap = np.linalg.norm(s["cloud2"][:, None] - s["cloud"][None], axis=-1).min(axis=1)
    assert (gap > 0.01).mean() > 0.2
    # the plain config keeps its folder name (shards written before the field existed stay valid)
    assert "second_view" not in str(CFG.fingerprint()) and CFG.fingerprint() != cfg.fingerprint()
    assert "cloud2" not in make_sample("mug", 5, np.random.default_rng(0), CFG, surface_cloud)


def test_cross_view_batches_swap_only_the_second_cloud(shards):
    with_views = dataclasses.replace(shards, cloud2=shards.cloud[:, ::-1].copy())  # same points, other order
    plain = ShardSampler(shards, batch_size=3, cloud_points=200, queries_per_class=150, seed=0)
    cross = ShardSampler(with_views, batch_size=3, cloud_points=200, queries_per_class=150, seed=0, cross_view=True)
    a, b = plain.batch(4), cross.batch(4)
    for name in ("cloud", "queries", "labels", "queries_rot", "R2"):
        assert torch.equal(getattr(a, name), getattr(b, name))
    # the second view is in the first copy's frame: where the two subsets share a stored point
    # (about 2/3 of them here), the points coincide once R2 is undone
    other = b.cloud_rot @ b.R2
    shared = torch.cdist(other, a.cloud).min(dim=-1).values < 1e-5
    assert shared.float().mean() > 0.4 and not torch.equal(a.cloud_rot, b.cloud_rot)
    with pytest.raises(ParameterError, match="second views"):
        ShardSampler(shards, batch_size=3, cloud_points=200, queries_per_class=150, seed=0, cross_view=True)


def _affine_fit(src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares ``dst ~ src @ A.T + t``: (A, largest residual)."""
    X = np.hstack([src, np.ones((len(src), 1))])
    sol = np.linalg.lstsq(X, dst, rcond=None)[0]
    return sol[:3].T, float(np.abs(X @ sol - dst).max())


def test_stretch_maps_each_object_linearly_along_and_across_its_axis(shards, monkeypatch):
    # no rotations, so the batch shows the stretch itself (plus the re-centring)
    monkeypatch.setattr("lndf.training._data.random_rotations", lambda rng, n: np.repeat(np.eye(3)[None], n, axis=0))
    with_views = dataclasses.replace(shards, cloud2=shards.cloud[:, ::-1].copy())
    kw = dict(batch_size=3, cloud_points=200, queries_per_class=150, seed=0, cross_view=True)
    plain, stretched = ShardSampler(with_views, **kw), ShardSampler(with_views, stretch=1.5, **kw)
    p, s = plain.batch(4), stretched.batch(4)
    assert torch.equal(p.labels, s.labels) and torch.equal(p.R2, s.R2)
    idx = np.random.default_rng([0, 4]).choice(len(shards), 3, replace=False)  # the sampler's first draw
    factors = []
    for b in range(3):
        # the same query points under one linear map: labelled occupancy still holds
        A, residual = _affine_fit(p.queries[b].double().numpy(), s.queries[b].double().numpy())
        assert residual < 1e-5
        # the second view (the contrastive copy) and the cloud get the same map
        for name in ("cloud", "cloud_rot"):
            A_other, residual = _affine_fit(getattr(p, name)[b].double().numpy(), getattr(s, name)[b].double().numpy())
            assert residual < 1e-5 and np.allclose(A_other, A, atol=1e-5)
        # one factor along the object's axis, another across it, both in [1/1.5, 1.5]
        assert np.allclose(A, A.T, atol=1e-5)
        values, vectors = np.linalg.eigh(A)
        assert 1 / 1.5 - 1e-5 < values.min() and values.max() < 1.5 + 1e-5
        lone = int(np.argmax(np.abs(values - np.median(values))))
        assert abs(abs(vectors[:, lone] @ shards.axis[idx[b]]) - 1) < 1e-4
        factors.append(values)
    assert np.ptp(np.concatenate(factors)) > 0.1  # not the identity
    with pytest.raises(ParameterError, match="stretch"):
        ShardSampler(with_views, stretch=0.5, **kw)
    with pytest.raises(ParameterError, match="T_world_obj"):
        ShardSampler(dataclasses.replace(with_views, axis=None), stretch=1.5, **kw)


def test_sensor_noise_makes_holes_and_jitter_and_keeps_the_rest_of_the_batch(shards):

    noise = SensorNoise(sigma_m=0.002, holes=2, hole_radius_m=0.03)
    clouds = shards.cloud[:2].astype(np.float64)
    a = noise.apply(clouds, np.random.default_rng(0))
    assert a.shape == clouds.shape and np.array_equal(a, noise.apply(clouds, np.random.default_rng(0)))
    # every corrupted point is a stored point moved by ~sigma, and some stored points are gone
    d = np.linalg.norm(a[:, :, None] - clouds[:, None], axis=-1).min(axis=2)
    assert d.max() < 0.002 * 6 and 0.001 < np.median(d) < 0.004
    missing = np.linalg.norm(clouds[:, :, None] - a[:, None], axis=-1).min(axis=2) > 0.01
    assert missing.sum(axis=1).min() > 5
    plain = ShardSampler(shards, batch_size=3, cloud_points=200, queries_per_class=150, seed=0)
    noisy = ShardSampler(shards, batch_size=3, cloud_points=200, queries_per_class=150, seed=0, sensor_noise=noise)
    p, n = plain.batch(2), noisy.batch(2)
    assert torch.equal(p.R2, n.R2) and torch.equal(p.labels, n.labels) and not torch.equal(p.cloud, n.cloud)
    shift = p.queries - n.queries  # the same query points, re-centred on the corrupted cloud's mean
    assert torch.allclose(shift, shift[:, :1].expand_as(shift), atol=1e-6)
    with pytest.raises(ParameterError, match="sensor noise"):
        SensorNoise(sigma_m=-1.0).validate()
