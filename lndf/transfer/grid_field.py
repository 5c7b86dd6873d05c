"""A descriptor field sampled once on a regular grid, then read by trilinear interpolation with an
analytic gradient to the query positions.

Why not ``torch.nn.functional.grid_sample``: on the CPU its 3D backward is most of the transfer
optimiser's step (it scatters a gradient into the whole volume although the volume is constant),
and a channel-first volume makes every corner read a cache miss. Here the volume is stored
channel-last and interpolation is a sparse matrix (8 weights per point) times the volume, which
torch runs as one CSR matrix product; three more weight rows per point (the derivatives of the
weights along x, y, z) give the field's spatial Jacobian in the same product, and the backward
is a dot product with it. Measured in ``scripts/bench_transfer.py``.
"""

from __future__ import annotations

import warnings

import numpy as np
import torch

__all__ = ["GridField", "trilinear"]

_OFFSET_ZYX = ((0, 0, 0), (0, 0, 1), (0, 1, 0), (0, 1, 1), (1, 0, 0), (1, 0, 1), (1, 1, 0), (1, 1, 1))
"""The 8 cell corners as (dz, dy, dx), in the order of a (2, 2, 2) z-y-x reshape."""


class _Trilinear(torch.autograd.Function):
    """values (V, D) on an R^3 grid (z-major, x fastest); g (N, 3) grid coordinates (x, y, z) in
    [0, R - 1] (clamped: outside the grid the field is the border value, with no gradient along
    the axis that left it)."""

    @staticmethod
    def forward(ctx, values: torch.Tensor, g: torch.Tensor, resolution: int) -> torch.Tensor:
        R, N = resolution, len(g)
        inside = ((g >= 0) & (g <= R - 1)).to(values.dtype)
        gc = g.to(values.dtype).clamp(0, R - 1)
        i0 = gc.floor().clamp(max=R - 2)
        f = gc - i0  # (N, 3) fractions along x, y, z, in [0, 1]
        i0 = i0.long()
        base = (i0[:, 2] * R + i0[:, 1]) * R + i0[:, 0]
        offsets = torch.tensor([dz * R * R + dy * R + dx for dz, dy, dx in _OFFSET_ZYX], device=g.device)
        cols = (base[:, None] + offsets).reshape(-1)
        wx = torch.stack([1 - f[:, 0], f[:, 0]], -1)  # weights of offset 0 and 1 per axis, (N, 2)
        wy = torch.stack([1 - f[:, 1], f[:, 1]], -1)
        wz = torch.stack([1 - f[:, 2], f[:, 2]], -1)
        rows = [wz[:, :, None, None] * wy[:, None, :, None] * wx[:, None, None, :]]
        with_grad = ctx.needs_input_grad[1]
        if with_grad:
            d = torch.tensor([-1.0, 1.0], dtype=values.dtype, device=g.device).expand(N, 2)
            rows += [wz[:, :, None, None] * wy[:, None, :, None] * d[:, None, None, :],
                     wz[:, :, None, None] * d[:, None, :, None] * wx[:, None, None, :],
                     d[:, :, None, None] * wy[:, None, :, None] * wx[:, None, None, :]]
        n_rows = N * len(rows)
        with warnings.catch_warnings():  # the CSR layout is built correct by construction
            warnings.filterwarnings("ignore", message=".*[Ss]parse.*")
            weights = torch.sparse_csr_tensor(
                torch.arange(0, 8 * n_rows + 1, 8, device=g.device), cols.repeat(len(rows)),
                torch.cat([r.reshape(-1) for r in rows]), size=(n_rows, values.shape[0]), check_invariants=False)
            sampled = weights @ values  # (n_rows, D): value rows, then d/dx, d/dy, d/dz rows
        if with_grad:
            ctx.save_for_backward(sampled[N:].view(3, N, -1), inside)
        return sampled[:N]

    @staticmethod
    def backward(ctx, grad_out: torch.Tensor):
        jacobian, inside = ctx.saved_tensors  # (3, N, D): d value / d grid coordinate
        grad_g = (jacobian * grad_out[None]).sum(-1).T * inside
        return None, grad_g, None


def trilinear(values: torch.Tensor, g: torch.Tensor, resolution: int) -> torch.Tensor:
    """Interpolate ``values`` (R^3, D; z-major) at grid coordinates ``g`` (N, 3), differentiable
    in ``g`` only."""
    return _Trilinear.apply(values, g, resolution)


class GridField:
    """Unit descriptors of one encoded cloud, sampled on ``resolution``^3 vertices spanning the box
    [lo, hi] (metres, world frame) and interpolated in between; ``field(points)`` takes (..., 3)
    world points and returns (..., D) unit descriptors."""

    def __init__(self, model, latent, lo: np.ndarray, hi: np.ndarray, resolution: int, chunk: int = 65536):
        device = latent.centre_m.device
        self.resolution = int(resolution)
        self.lo = torch.as_tensor(np.asarray(lo), dtype=torch.float32, device=device)
        self.hi = torch.as_tensor(np.asarray(hi), dtype=torch.float32, device=device)
        axes = [torch.linspace(float(lo[k]), float(hi[k]), self.resolution, device=device) for k in range(3)]
        zz, yy, xx = torch.meshgrid(axes[2], axes[1], axes[0], indexing="ij")
        grid = torch.stack([xx, yy, zz], -1).view(1, -1, 3)
        with torch.no_grad():
            chunks = [model.query(latent, part).descriptors[0] for part in torch.split(grid, chunk, dim=1)]
        self.values = torch.cat(chunks, dim=0).contiguous()  # (R^3, D), z-major, x fastest
        self.scale = (self.resolution - 1) / (self.hi - self.lo)

    def __call__(self, points: torch.Tensor) -> torch.Tensor:
        lead = points.shape[:-1]
        g = (points.reshape(-1, 3) - self.lo) * self.scale
        return torch.nn.functional.normalize(trilinear(self.values, g, self.resolution), dim=-1).view(*lead, -1)
