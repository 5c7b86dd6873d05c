"""The grid field's hand-written trilinear interpolation against torch's grid_sample, and its
analytic gradient against finite differences."""

import numpy as np
import torch
from torch.nn import functional as F

from lndf.transfer._grid_field import GridField, trilinear


def _volume(R=7, D=5, seed=0):
    return torch.randn(R ** 3, D, generator=torch.Generator().manual_seed(seed), dtype=torch.float64)


def test_trilinear_matches_grid_sample():
    R, D = 7, 5
    values = _volume(R, D)
    g = torch.rand(300, 3, generator=torch.Generator().manual_seed(1), dtype=torch.float64) * (R - 1)
    ours = trilinear(values, g, R)
    vol = values.T.reshape(1, D, R, R, R)  # (z, y, x) memory order -> grid_sample's (D, H=z?, ...)
    u = (2 * g / (R - 1) - 1).view(1, 1, 1, -1, 3)
    ref = F.grid_sample(vol, u, mode="bilinear", align_corners=True).view(D, -1).T
    assert torch.allclose(ours, ref, atol=1e-12)


def test_trilinear_exact_at_vertices_and_clamped_outside():
    R = 5
    values = _volume(R, 3)
    ijk = torch.tensor([[0, 0, 0], [4, 4, 4], [1, 2, 3]], dtype=torch.float64)  # (x, y, z)
    idx = (ijk[:, 2] * R + ijk[:, 1]) * R + ijk[:, 0]
    assert torch.allclose(trilinear(values, ijk, R), values[idx.long()], atol=1e-12)
    outside = torch.tensor([[-3.0, 0, 0], [9.0, 4, 4]], dtype=torch.float64, requires_grad=True)
    out = trilinear(values, outside, R)
    assert torch.allclose(out, values[torch.tensor([0, R ** 3 - 1])], atol=1e-3)
    out.sum().backward()
    assert torch.all(outside.grad[:, 0] == 0)  # no pull along the axis that left the grid
    assert torch.all(outside.grad[:, 1:] != 0)  # one-sided slopes on the faces it still lies on


def test_trilinear_gradient_matches_finite_differences():
    R = 6
    values = _volume(R, 4, seed=3)
    g = (torch.rand(40, 3, generator=torch.Generator().manual_seed(4), dtype=torch.float64) * (R - 1.2) + 0.1)
    g.requires_grad_(True)
    assert torch.autograd.gradcheck(lambda x: trilinear(values, x, R), (g,), eps=1e-6, atol=1e-6)
    assert torch.autograd.gradcheck(lambda x: trilinear(values, x, R, unit=True), (g,), eps=1e-6, atol=1e-6)
    assert torch.allclose(trilinear(values, g, R, unit=True), F.normalize(trilinear(values, g, R), dim=-1))


class _LinearField:
    """A stand-in model whose descriptors are a known smooth function of position."""

    class _Out:
        def __init__(self, d):
            self.descriptors = d

    def query(self, latent, points):
        x = points
        d = torch.stack([torch.sin(7 * x[..., 0]), torch.cos(5 * x[..., 1]), x[..., 2] + 1, x[..., 0] * x[..., 1] + 1], -1)
        return self._Out(F.normalize(d, dim=-1))


def test_grid_field_approximates_the_field_it_samples():
    class Latent:
        centre_m = torch.zeros(1, 3)

    model = _LinearField()
    field = GridField(model, Latent(), np.array([-0.1, -0.1, -0.1]), np.array([0.1, 0.1, 0.1]), 48)
    pts = (torch.rand(2, 500, 3, generator=torch.Generator().manual_seed(0)) - 0.5) * 0.18
    err = (field(pts) - model.query(None, pts).descriptors).abs().max()
    assert field(pts).shape == (2, 500, 4)
    assert err < 2e-3


def test_a_banded_grid_evaluates_near_the_cloud_and_copies_the_nearest_vertex_elsewhere():
    class Latent:
        centre_m = torch.zeros(1, 3)

    class Counting(_LinearField):
        queried = 0

        def query(self, latent, points):
            Counting.queried += points.shape[1]
            return super().query(latent, points)

    R, lo, hi = 21, np.full(3, -0.1), np.full(3, 0.1)
    cloud = np.random.default_rng(0).normal(scale=0.01, size=(200, 3))
    full = GridField(_LinearField(), Latent(), lo, hi, R)
    banded = GridField(Counting(), Latent(), lo, hi, R, band_m=0.03, cloud_world=cloud)
    axis = np.linspace(-0.1, 0.1, R)
    zz, yy, xx = np.meshgrid(axis, axis, axis, indexing="ij")
    vertices = np.stack([xx, yy, zz], -1).reshape(-1, 3)
    from scipy.spatial import cKDTree

    near = cKDTree(cloud).query(vertices)[0] <= 0.03
    assert 0 < Counting.queried == near.sum() < R ** 3 / 4
    assert torch.equal(banded.values[torch.from_numpy(near)], full.values[torch.from_numpy(near)])
    inner = np.flatnonzero(near)
    for v in np.flatnonzero(~near)[::97]:
        gap = np.linalg.norm(vertices[inner] - vertices[v], axis=1)
        nearest = inner[np.isclose(gap, gap.min())]  # ties: any of them will do
        assert (full.values[torch.from_numpy(nearest)] == banded.values[v]).all(dim=1).any()


def test_a_projected_field_keeps_the_cosines_it_can_and_its_leading_subspace():
    class Latent:
        centre_m = torch.zeros(1, 3)

    field = GridField(_LinearField(), Latent(), np.full(3, -0.1), np.full(3, 0.1), 17)
    pts = (torch.rand(300, 3, generator=torch.Generator().manual_seed(2)) - 0.5) * 0.18
    target = F.normalize(torch.randn(300, 4, generator=torch.Generator().manual_seed(3)), dim=-1)
    full, basis = field.projected(4)  # all directions: a rotation, so every cosine is kept
    assert torch.allclose(basis.T @ basis, torch.eye(4), atol=1e-5)
    assert torch.allclose((full(pts) * F.normalize(target @ basis, dim=-1)).sum(-1), (field(pts) * target).sum(-1),
                          atol=1e-5)
    two, basis2 = field.projected(2)
    assert two(pts).shape == (300, 2) and torch.allclose(two(pts).norm(dim=-1), torch.ones(300), atol=1e-5)
    kept = (field.values @ basis2).norm(dim=-1) / field.values.norm(dim=-1)
    other = torch.linalg.qr(torch.randn(4, 2, generator=torch.Generator().manual_seed(4)))[0]
    assert kept.pow(2).mean() >= (field.values @ other).norm(dim=-1).div(field.values.norm(dim=-1)).pow(2).mean()


def test_the_scalar_interpolation_equals_the_one_channel_field_with_its_gradient():
    from lndf.transfer._grid_field import scalar_trilinear

    R = 17
    gen = torch.Generator().manual_seed(0)
    values = torch.rand(R ** 3, generator=gen)
    g = (torch.rand(500, 3, generator=gen) * (R + 4) - 2).requires_grad_(True)  # some outside the grid
    ours = scalar_trilinear(values, g, R)
    reference = trilinear(values[:, None].contiguous(), g, R)[:, 0]
    torch.testing.assert_close(ours, reference, atol=1e-6, rtol=0)
    (ours_grad,) = torch.autograd.grad(ours.sum(), g)
    (reference_grad,) = torch.autograd.grad(reference.sum(), g)
    torch.testing.assert_close(ours_grad, reference_grad, atol=1e-5, rtol=0)
