"""NDF (vector-neuron) network: exact rotation equivariance, shapes, shared interface."""

from __future__ import annotations

import torch

from lndf.model import NDFConfig, NDFNet, load_model, save_checkpoint

TINY = NDFConfig(latent_dim=16, hidden_dim=8, decoder_hidden=16, k_neighbours=5, n_blocks=2)


def _rotation(seed: int) -> torch.Tensor:
    q, r = torch.linalg.qr(torch.randn(3, 3, generator=torch.Generator().manual_seed(seed), dtype=torch.float64))
    q = q * torch.sign(torch.diagonal(r))
    if torch.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def _net() -> NDFNet:
    torch.manual_seed(0)
    net = NDFNet(TINY).double().eval()
    for p in net.parameters():  # zero-initialised layers would make the check trivial
        torch.nn.init.normal_(p, std=0.3)
    return net


def test_shapes_and_descriptor_dim():
    net = NDFNet(TINY)
    cloud = torch.randn(2, 100, 3) * 0.05
    out = net(cloud, torch.randn(2, 3, 7, 3) * 0.05)
    assert out.occupancy_logits.shape == (2, 3, 7)
    assert out.descriptors.shape == (2, 3, 7, TINY.descriptor_dim) == (2, 3, 7, 2 * 16 + 1 + 16 * 3)


def test_rotation_equivariance_holds_numerically():
    net = _net()
    g = torch.Generator().manual_seed(1)
    cloud = torch.randn(2, 120, 3, generator=g, dtype=torch.float64) * 0.05
    q = torch.randn(2, 40, 3, generator=g, dtype=torch.float64) * 0.05
    R, t = _rotation(2), torch.tensor([0.1, -0.3, 0.2], dtype=torch.float64)
    with torch.no_grad():
        z0 = net.encode(cloud).features
        z1 = net.encode(cloud @ R.T + t).features
        assert torch.allclose(z1, z0 @ R.T, atol=1e-9)
        a, b = net(cloud, q), net(cloud @ R.T + t, q @ R.T + t)
    assert torch.allclose(a.descriptors, b.descriptors, atol=1e-9)
    assert torch.allclose(a.occupancy_logits, b.occupancy_logits, atol=1e-8)


def test_checkpoint_round_trip(tmp_path):
    torch.manual_seed(0)
    net = NDFNet(TINY).eval()
    loaded = load_model(save_checkpoint(tmp_path / "ndf.pt", net))
    cloud, q = torch.randn(1, 80, 3) * 0.05, torch.randn(1, 20, 3) * 0.05
    with torch.no_grad():
        assert torch.equal(net(cloud, q).descriptors, loaded(cloud, q).descriptors)
    assert loaded.kind == "ndf"
