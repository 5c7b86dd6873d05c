"""L-NDF network: shapes, scatter correctness, exact translation invariance, batching, checkpoints."""

from __future__ import annotations

import pytest
import torch

from lndf.errors import ParameterError
from lndf.model import LNDFConfig, LNDFNet, build_model, load_model, save_checkpoint
from lndf.model._layers import local_max_pool, scatter_mean_to_grid, voxel_index

TINY = LNDFConfig(c_dim=8, hidden_dim=16, grid_resolution=8, unet_f_maps=8, unet_levels=2)


def _cloud(b: int, n: int, seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return torch.randn(b, n, 3, generator=g) * 0.04


def test_shapes_and_dtypes():
    torch.manual_seed(0)
    net = LNDFNet(TINY)
    cloud, q = _cloud(3, 200), _cloud(3, 50, seed=1)
    latent = net.encode(cloud)
    assert latent.features.shape == (3, 8, 8, 8, 8)
    out = net.query(latent, q)
    assert out.occupancy_logits.shape == (3, 50) and out.occupancy_logits.dtype == torch.float32
    assert out.descriptors.shape == (3, 50, 16)
    assert torch.allclose(out.descriptors.norm(dim=-1), torch.ones(3, 50), atol=1e-5)


def test_reference_size_parameter_count():
    # the reference network has about 1.588 M parameters
    n = sum(p.numel() for p in LNDFNet(LNDFConfig()).parameters())
    assert abs(n - 1_588_000) < 2_000


def test_scatter_mean_matches_loop():
    g = torch.Generator().manual_seed(0)
    feats = torch.randn(2, 40, 5, generator=g)
    idx = voxel_index(torch.rand(2, 40, 3, generator=g), 4)
    grid = scatter_mean_to_grid(feats, idx, 4)
    expected = torch.zeros(2, 5, 4, 4, 4)
    for b in range(2):
        for v in range(64):
            members = feats[b][idx[b] == v]
            if len(members):
                x, y, z = v % 4, (v // 4) % 4, v // 16
                expected[b, :, z, y, x] = members.mean(0)
    assert torch.allclose(grid, expected, atol=1e-6)


def test_local_max_pool_matches_loop():
    g = torch.Generator().manual_seed(1)
    feats = torch.randn(2, 30, 4, generator=g)
    idx = torch.randint(0, 5, (2, 30), generator=g)
    pooled = local_max_pool(feats, idx)
    for b in range(2):
        for n in range(30):
            assert torch.allclose(pooled[b, n], feats[b][idx[b] == idx[b, n]].max(0).values)


def test_translation_invariance_is_exact():
    torch.manual_seed(0)
    net = LNDFNet(TINY).eval()
    cloud, q = _cloud(2, 200), _cloud(2, 60, seed=2)
    t = torch.tensor([0.3, -0.2, 0.5])
    with torch.no_grad():
        a, b = net(cloud, q), net(cloud + t, q + t)
    assert torch.allclose(a.descriptors, b.descriptors, atol=1e-5)
    assert torch.allclose(a.occupancy_logits, b.occupancy_logits, atol=1e-5)


def test_adaptive_extent_is_rotation_invariant_and_fixed_is_fixed():
    cloud = _cloud(1, 300)
    R = torch.linalg.qr(torch.randn(3, 3, generator=torch.Generator().manual_seed(3)))[0]
    net = LNDFNet(TINY)
    h0 = net.encode(cloud).half_extent_m
    h1 = net.encode(cloud @ R.T).half_extent_m
    assert torch.allclose(h0, h1, atol=1e-6)
    fixed = LNDFNet(LNDFConfig(**{**TINY.__dict__, "extent": "fixed", "half_extent_m": 0.07}))
    assert float(fixed.encode(cloud).half_extent_m) == pytest.approx(0.07)


def test_query_sets_batch_like_flat_queries():
    torch.manual_seed(0)
    net = LNDFNet(TINY).eval()
    cloud = _cloud(1, 200)
    q = _cloud(1, 4 * 25, seed=4).view(1, 4, 25, 3)
    with torch.no_grad():
        latent = net.encode(cloud)
        nested = net.query(latent, q)
        flat = net.query(latent, q.view(1, 100, 3))
    assert nested.descriptors.shape == (1, 4, 25, 16)
    assert torch.allclose(nested.descriptors.view(1, 100, 16), flat.descriptors)


def test_objects_in_a_batch_are_independent():
    torch.manual_seed(0)
    net = LNDFNet(TINY).eval()
    cloud, q = _cloud(3, 200), _cloud(3, 40, seed=5)
    with torch.no_grad():
        batched = net(cloud, q).descriptors
        single = net(cloud[1:2], q[1:2]).descriptors
    assert torch.allclose(batched[1:2], single, atol=1e-5)


def test_bad_input_is_reported():
    net = LNDFNet(TINY)
    with pytest.raises(ParameterError, match="cloud must be"):
        net.encode(torch.zeros(10, 3))
    with pytest.raises(ParameterError, match="divisible"):
        LNDFNet(LNDFConfig(grid_resolution=30))


def test_checkpoint_round_trip_gives_identical_outputs(tmp_path):
    torch.manual_seed(0)
    net = LNDFNet(TINY).eval()
    path = save_checkpoint(tmp_path / "m.pt", net, step=3)
    loaded = load_model(path)
    cloud, q = _cloud(1, 100), _cloud(1, 30, seed=6)
    with torch.no_grad():
        assert torch.equal(net(cloud, q).descriptors, loaded(cloud, q).descriptors)
    assert loaded.config == TINY


def test_same_seed_same_weights():
    torch.manual_seed(7)
    a = build_model("lndf", TINY)
    torch.manual_seed(7)
    b = build_model("lndf", TINY)
    assert all(torch.equal(x, y) for x, y in zip(a.state_dict().values(), b.state_dict().values()))


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_cuda_matches_cpu():
    torch.manual_seed(0)
    net = LNDFNet(TINY).eval()
    cloud, q = _cloud(2, 200), _cloud(2, 40, seed=8)
    with torch.no_grad():
        cpu = net(cloud, q).descriptors
        gpu = net.cuda()(cloud.cuda(), q.cuda()).descriptors.cpu()
    assert torch.allclose(cpu, gpu, atol=1e-4)
