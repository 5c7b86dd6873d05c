"""E-L-NDF: exact SE(3) invariance, locality (far geometry changes nothing), metric scale,
gradients to the queries, chunked decoding, checkpoints."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from lndf.errors import ParameterError
from lndf.geometry import random_rotation
from lndf.model import ELNDFConfig, ELNDFNet, build_model, load_model, save_checkpoint
from lndf.model import _elndf_net as elndf_net

TINY = ELNDFConfig(channels=8, layers=3, k_encoder=6, k_decoder=5, hidden_dim=16, decoder_blocks=2)
TINY_CONTEXT = dataclasses.replace(TINY, context_blocks=2, context_radius_m=0.03, context_dilation=3)
CONFIGS = pytest.mark.parametrize("config", [TINY, TINY_CONTEXT], ids=["local", "context"])


def _net(config: ELNDFConfig = TINY) -> ELNDFNet:
    torch.manual_seed(0)
    net = ELNDFNet(config).double().eval()
    for p in net.parameters():  # zero-initialised layers would make the checks trivial
        torch.nn.init.normal_(p, std=0.3)
    return net


def _mug_like_cloud(n: int, seed: int) -> torch.Tensor:
    """Points on a 4 cm radius cylinder wall with a bump (so the cloud has no symmetry)."""
    g = np.random.default_rng(seed)
    theta, z = g.uniform(0, 2 * np.pi, n), g.uniform(0, 0.09, n)
    r = 0.04 + 0.01 * np.exp(-((theta - 1.0) ** 2 + (z - 0.05) ** 2 * 400))
    return torch.as_tensor(np.stack([r * np.cos(theta), r * np.sin(theta), z], -1))[None]


def test_shapes_unit_descriptors_and_dim():
    net = ELNDFNet(TINY)
    out = net(torch.randn(2, 90, 3) * 0.05, torch.randn(2, 3, 7, 3) * 0.05)
    assert out.occupancy_logits.shape == (2, 3, 7)
    assert out.descriptors.shape == (2, 3, 7, TINY.descriptor_dim) == (2, 3, 7, 16 * 3)
    assert torch.allclose(out.descriptors.norm(dim=-1), torch.ones(2, 3, 7), atol=1e-5)


@CONFIGS
def test_se3_invariance_is_exact(config):
    net = _net(config)
    cloud = _mug_like_cloud(150, 0)
    q = cloud[:, :40] + torch.randn(1, 40, 3, generator=torch.Generator().manual_seed(1), dtype=torch.float64) * 0.01
    R = torch.as_tensor(random_rotation(np.random.default_rng(2)))
    t = torch.tensor([0.3, -0.2, 0.5], dtype=torch.float64)
    with torch.no_grad():
        f0 = net.encode(cloud).features
        f1 = net.encode(cloud @ R.T + t).features
        assert torch.allclose(f1, f0 @ R.T, atol=1e-9)  # codes rotate with the cloud
        a, b = net(cloud, q), net(cloud @ R.T + t, q @ R.T + t)
    assert torch.allclose(a.descriptors, b.descriptors, atol=1e-9)
    assert torch.allclose(a.occupancy_logits, b.occupancy_logits, atol=1e-8)


@CONFIGS
def test_far_geometry_changes_nothing_nearby(config):
    """A second object 1 m away (and a shift of the cloud mean with it) leaves the descriptors
    near the first object exactly as they were: the field is local, at the context scale too."""
    net = _net(config)
    cloud = _mug_like_cloud(150, 0)
    other = _mug_like_cloud(100, 3) + torch.tensor([1.0, 0.0, 0.0], dtype=torch.float64)
    q = cloud[:, :30] * 1.1
    with torch.no_grad():
        alone = net(cloud, q)
        together = net(torch.cat([cloud, other], dim=1), q)
    assert torch.allclose(alone.descriptors, together.descriptors, atol=1e-9)


def test_context_blocks_widen_the_receptive_field():
    """Cloud points beyond the local receptive field (3 hops of the k-NN graph from the query's
    neighbours), moved 1 m away, leave the local field's descriptors exactly as they were and
    change those of the field with context blocks."""
    cloud = _mug_like_cloud(400, 0)
    q = cloud[:, :1] * 1.05
    reach = set(elndf_net._knn(q, cloud, TINY.k_decoder)[0, 0].tolist())
    graph = elndf_net._knn(cloud, cloud, TINY.k_encoder)[0]
    for _ in range(TINY.layers):
        reach |= set(graph[sorted(reach)].flatten().tolist())
    beyond = torch.tensor(sorted(set(range(400)) - reach))
    assert len(beyond) > 100
    moved = cloud.clone()
    moved[:, beyond] += torch.tensor([1.0, 0.0, 0.0], dtype=torch.float64)
    with torch.no_grad():
        local = _net(TINY)
        assert torch.allclose(local(cloud, q).descriptors, local(moved, q).descriptors, atol=1e-12)
        wide = _net(TINY_CONTEXT)
        assert (wide(cloud, q).descriptors - wide(moved, q).descriptors).abs().max() > 1e-4


def test_neighbours_do_not_depend_on_the_thread_count():
    """The k-d tree queries run on torch's thread count: the same neighbours, nearest first, on
    one thread as on two, and the same as brute force (random points have no distance ties)."""
    g = torch.Generator().manual_seed(0)
    points, queries = torch.rand(2, 300, 3, generator=g), torch.rand(2, 4000, 3, generator=g)
    threads = torch.get_num_threads()
    try:
        torch.set_num_threads(1)
        one = elndf_net._knn(queries, points, 7)
        torch.set_num_threads(2)
        two = elndf_net._knn(queries, points, 7)
    finally:
        torch.set_num_threads(threads)
    assert torch.equal(one, two)
    assert torch.equal(one, torch.cdist(queries, points).topk(7, dim=-1, largest=False).indices)


def test_descriptors_are_metric_not_scale_invariant():
    net = _net()
    cloud = _mug_like_cloud(150, 0)
    q = cloud[:, :30] * 1.1
    with torch.no_grad():
        d1 = net(cloud, q).descriptors
        d2 = net(cloud * 2, q * 2).descriptors
    assert (d1 - d2).abs().max() > 1e-3


@CONFIGS
def test_queries_get_gradients_and_chunks_agree(monkeypatch, config):
    net = _net(config)
    cloud = _mug_like_cloud(120, 0)
    q = (cloud[:, :50] * 1.05).clone().requires_grad_(True)
    whole = net(cloud, q)
    whole.descriptors.sum().backward()
    assert q.grad is not None and torch.isfinite(q.grad).all() and q.grad.abs().sum() > 0
    monkeypatch.setattr(elndf_net, "_QUERY_CHUNK", 7)
    with torch.no_grad():
        chunked = net(cloud, q.detach())
    assert torch.allclose(whole.descriptors.detach(), chunked.descriptors, atol=1e-12)


def test_bad_configs_are_refused():
    with pytest.raises(ParameterError, match="radius_m"):
        ELNDFNet(ELNDFConfig(radius_m=0.0))
    with pytest.raises(ParameterError, match="k_decoder"):
        ELNDFConfig(k_decoder=0).validate()
    with pytest.raises(ParameterError, match="context_blocks"):
        ELNDFConfig(context_blocks=-1).validate()
    with pytest.raises(ParameterError, match="context_radius_m"):
        ELNDFConfig(context_radius_m=0.0).validate()


def test_checkpoint_round_trip(tmp_path):
    torch.manual_seed(0)
    net = build_model("elndf", {"channels": 8, "hidden_dim": 16, "decoder_blocks": 1}).eval()
    loaded = load_model(save_checkpoint(tmp_path / "elndf.pt", net))
    cloud, q = torch.randn(1, 80, 3) * 0.05, torch.randn(1, 20, 3) * 0.05
    with torch.no_grad():
        assert torch.equal(net(cloud, q).descriptors, loaded(cloud, q).descriptors)
    assert loaded.kind == "elndf" and loaded.config.decoder_blocks == 1
