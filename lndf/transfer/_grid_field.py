"""A descriptor field sampled once on a regular grid, then read by trilinear interpolation with an
analytic gradient to the query positions.

Why not ``torch.nn.functional.grid_sample``: on the CPU its 3D backward is most of the transfer
optimiser's step (it scatters a gradient into the whole volume although the volume is constant),
and a channel-first volume makes every corner read a cache miss. Here the volume is stored
channel-last and each interpolated vector is a weighted sum of 8 volume rows, which
``embedding_bag`` computes in one kernel (faster here than the CSR sparse product it replaced);
three more weight rows per point (the derivatives of the weights along x, y, z) give the field's
spatial Jacobian in the same call, and the backward is a dot product with it. Measured in
``benchmarks/transfer.py``.
"""

from __future__ import annotations

import copy

import numpy as np
import torch
from scipy.ndimage import distance_transform_edt
from scipy.spatial import cKDTree

__all__ = ["GridField", "scalar_trilinear", "trilinear"]

_OFFSET_ZYX = ((0, 0, 0), (0, 0, 1), (0, 1, 0), (0, 1, 1), (1, 0, 0), (1, 0, 1), (1, 1, 0), (1, 1, 1))
"""The 8 cell corners as (dz, dy, dx), in the order of a (2, 2, 2) z-y-x reshape."""


class _Trilinear(torch.autograd.Function):
    """values (V, D) on an R^3 grid (z-major, x fastest); g (N, 3) grid coordinates (x, y, z) in
    [0, R - 1] (clamped: outside the grid the field is the border value, with no gradient along
    the axis that left it). With ``unit`` the interpolated vectors come back L2-normalised, the
    normalisation's backward folded into this one (a third of a step's autograd time otherwise)."""

    @staticmethod
    def forward(ctx, values: torch.Tensor, g: torch.Tensor, resolution: int, unit: bool) -> torch.Tensor:
        R, N = resolution, len(g)
        inside = ((g >= 0) & (g <= R - 1)).to(values.dtype)
        gc = g.to(values.dtype).clamp(0, R - 1)
        i0 = gc.floor().clamp(max=R - 2)
        f = gc - i0  # (N, 3) fractions along x, y, z, in [0, 1]
        i0 = i0.long()
        base = (i0[:, 2] * R + i0[:, 1]) * R + i0[:, 0]
        offsets = torch.tensor([dz * R * R + dy * R + dx for dz, dy, dx in _OFFSET_ZYX], device=g.device)
        corners = base[:, None] + offsets  # (N, 8) rows of the volume each point reads
        # Weights are built point-last ((..., N) contiguous), which broadcasts ~6x faster than
        # point-first with its trailing size-2 axes, then turned to one row of 8 per bag.
        fT = f.T.contiguous()
        w = torch.stack([1 - fT, fT], 1)  # (3, 2, N): weights of offsets 0 and 1 along x, y, z
        wx, wy, wz = w[0], w[1], w[2]
        with_grad = ctx.needs_input_grad[1]
        if with_grad:
            # Four weight rows per point: the value, then its derivatives along x, y and z (that
            # axis's weights replaced by d/df = (-1, 1)).
            d = torch.tensor([-1.0, 1.0], dtype=values.dtype, device=g.device)[:, None].expand(2, N)
            Z, Y, X = (torch.stack(rows) for rows in ((wz, wz, wz, d), (wy, wy, d, wy), (wx, d, wx, wx)))
        else:
            Z, Y, X = wz[None], wy[None], wx[None]
        rows = len(Z)
        weights = (Z[:, :, None, None] * Y[:, None, :, None] * X[:, None, None, :]).view(rows * 8, N).T.reshape(N * rows, 8)
        if rows > 1:
            corners = corners[:, None, :].expand(N, rows, 8).reshape(N * rows, 8)
        # A weighted sum of 8 volume rows per output row: embedding_bag is torch's kernel for it.
        sampled = torch.nn.functional.embedding_bag(corners, values, per_sample_weights=weights, mode="sum")
        sampled = sampled.view(N, rows, -1)
        out = sampled[:, 0]
        norm = out.norm(dim=-1, keepdim=True).clamp_min(1e-12) if unit else None
        if unit:
            out = out / norm
        ctx.unit = unit
        if with_grad:
            ctx.save_for_backward(sampled[:, 1:], inside, out, norm if unit else out.new_empty(0))
        return out

    @staticmethod
    def backward(ctx, grad_out: torch.Tensor):
        jacobian, inside, out, norm = ctx.saved_tensors  # jacobian (N, 3, D): d value / d grid coordinate
        if ctx.unit:  # through v / |v|: project out the radial part, divide by |v|
            grad_out = (grad_out - out * (out * grad_out).sum(-1, keepdim=True)) / norm
        grad_g = (jacobian * grad_out[:, None, :]).sum(-1) * inside
        return None, grad_g, None, None


def trilinear(values: torch.Tensor, g: torch.Tensor, resolution: int, unit: bool = False) -> torch.Tensor:
    """Interpolate ``values`` (R^3, D; z-major) at grid coordinates ``g`` (N, 3), differentiable
    in ``g`` only; ``unit``: L2-normalise each interpolated vector."""
    return _Trilinear.apply(values, g, resolution, unit)


def scalar_trilinear(values: torch.Tensor, g: torch.Tensor, resolution: int) -> torch.Tensor:
    """Interpolate the scalar grid ``values`` (R^3,; z-major, x fastest) at grid coordinates ``g``
    (N, 3; x, y, z), clamped to the grid as ``trilinear`` is; differentiable in ``g`` by plain
    autograd. For one channel, gathering the 8 corners is about twice as fast as ``trilinear``'s
    bags of weights (1.2 against 2.8 ms for 5000 points, forward and backward)."""
    R = resolution
    gc = g.clamp(0, R - 1)
    i = gc.detach().floor().clamp(max=R - 2)
    f = gc - i
    i = i.long()
    base = (i[:, 2] * R + i[:, 1]) * R + i[:, 0]
    offsets = torch.tensor([dz * R * R + dy * R + dx for dz, dy, dx in _OFFSET_ZYX], device=g.device)
    c = values[base[:, None] + offsets].view(-1, 2, 2, 2)  # corners by (dz, dy, dx)
    c = c[..., 0] + (c[..., 1] - c[..., 0]) * f[:, 0, None, None]
    c = c[..., 0] + (c[..., 1] - c[..., 0]) * f[:, 1, None]
    return c[:, 0] + (c[:, 1] - c[:, 0]) * f[:, 2]


class GridField:
    """Unit descriptors of one encoded cloud, sampled on ``resolution``^3 vertices spanning the box
    [lo, hi] (metres, world frame) and interpolated in between; ``field(points)`` takes (..., 3)
    world points and returns (..., D) unit descriptors.

    With ``band_m`` and ``cloud_world``, the network is evaluated only at vertices within
    ``band_m`` of the cloud, and every other vertex takes the value of the nearest evaluated one:
    for a local field (E-L-NDF) far vertices carry little, and a band of a few centimetres around
    a mug is a sixth of its grid."""

    def __init__(self, model, latent, lo: np.ndarray, hi: np.ndarray, resolution: int, chunk: int = 65536,
                 band_m: float | None = None, cloud_world: np.ndarray | None = None):
        device = latent.centre_m.device
        self.resolution = int(resolution)
        self.lo = torch.as_tensor(np.asarray(lo), dtype=torch.float32, device=device)
        self.hi = torch.as_tensor(np.asarray(hi), dtype=torch.float32, device=device)
        axes = [torch.linspace(float(lo[k]), float(hi[k]), self.resolution, device=device) for k in range(3)]
        zz, yy, xx = torch.meshgrid(axes[2], axes[1], axes[0], indexing="ij")
        grid = torch.stack([xx, yy, zz], -1).view(1, -1, 3)
        inside = None
        if band_m is not None and cloud_world is not None:
            distance, _ = cKDTree(np.asarray(cloud_world)).query(grid[0].cpu().numpy().astype(np.float64),
                                                                   distance_upper_bound=band_m)
            inside = np.isfinite(distance)
            if inside.all() or not inside.any():
                inside = None
            else:
                grid = grid[:, torch.from_numpy(np.flatnonzero(inside)).to(device)]
        with torch.no_grad():
            chunks = [model.query(latent, part).descriptors[0] for part in torch.split(grid, chunk, dim=1)]
        values = torch.cat(chunks, dim=0)
        if inside is not None:
            R = self.resolution
            _, nearest = distance_transform_edt(~inside.reshape(R, R, R), return_indices=True)
            flat = np.ravel_multi_index(tuple(nearest), (R, R, R)).reshape(-1)  # nearest evaluated vertex
            rank = np.cumsum(inside) - 1  # its row among the evaluated ones
            values = values[torch.from_numpy(rank[flat]).to(device)]
        self.values = values.contiguous()  # (R^3, D), z-major, x fastest
        self.scale = (self.resolution - 1) / (self.hi - self.lo)

    def projected(self, components: int) -> tuple["GridField", torch.Tensor]:
        """This field with its descriptors projected onto their ``components`` principal
        directions (uncentred: the subspace that keeps most of the vectors themselves, which a
        cosine against a target projected the same way compares), renormalised when read;
        and the (D, components) orthonormal basis, for projecting the target."""
        _, vectors = torch.linalg.eigh(self.values.T @ self.values)  # ascending eigenvalues
        basis = vectors[:, -components:].flip(-1).contiguous()
        out = copy.copy(self)
        out.values = (self.values @ basis).contiguous()
        return out, basis

    def __call__(self, points: torch.Tensor) -> torch.Tensor:
        lead = points.shape[:-1]
        g = (points.reshape(-1, 3) - self.lo) * self.scale
        return trilinear(self.values, g, self.resolution, unit=True).view(*lead, -1)
