"""Building blocks shared by the networks: residual MLP blocks, vector-neuron layers (3-vector
features, rotation-equivariant by construction) and voxel scatter operations.

Scatter uses torch's own ``scatter_reduce`` / ``index_add_`` (no torch-scatter), so the same code
runs on CPU and CUDA.
"""

from __future__ import annotations

import torch
from torch import nn

__all__ = [
    "ResnetBlockFC",
    "VNLinear",
    "VNLeakyReLU",
    "VNLinearLeakyReLU",
    "VNResnetBlockFC",
    "voxel_index",
    "scatter_mean_to_grid",
    "local_max_pool",
]

_EPS = 1e-6


class ResnetBlockFC(nn.Module):
    """``x_s + fc_1(relu(fc_0(relu(x))))``; ``fc_1`` starts at zero so the block starts as the
    identity (or its shortcut); the shortcut is a bias-free linear map when widths differ."""

    def __init__(self, size_in: int, size_out: int | None = None, size_h: int | None = None) -> None:
        super().__init__()
        size_out = size_in if size_out is None else size_out
        size_h = min(size_in, size_out) if size_h is None else size_h
        self.fc_0 = nn.Linear(size_in, size_h)
        self.fc_1 = nn.Linear(size_h, size_out)
        self.shortcut = None if size_in == size_out else nn.Linear(size_in, size_out, bias=False)
        nn.init.zeros_(self.fc_1.weight)
        nn.init.zeros_(self.fc_1.bias)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        dx = self.fc_1(torch.relu(self.fc_0(torch.relu(x))))
        x_s = x if self.shortcut is None else self.shortcut(x)
        return x_s + dx


class VNLinear(nn.Module):
    """Linear map over the channel axis of vector features (..., C_in, 3) -> (..., C_out, 3).

    Weights start N(0, 1/C_in), which keeps vector norms roughly constant from layer to layer.
    PyTorch's default Linear init shrinks them about 3x in variance per layer, so after the
    encoder's ~13 vector layers the latent is ~1e-5 and the decoder's <p, z> inputs carry no
    signal at the start of training (measured: NDF's occupancy loss stalled near 0.65)."""

    def __init__(self, c_in: int, c_out: int) -> None:
        super().__init__()
        self.map = nn.Linear(c_in, c_out, bias=False)
        nn.init.normal_(self.map.weight, std=c_in ** -0.5)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        # On a strided (transposed) input torch's Linear broadcasts the weight into one small
        # matrix product per vector (a batched matmul over every point); a contiguous copy makes
        # it a single matrix product (E-L-NDF encodes a transfer's 2000-point cloud in 0.055 s
        # instead of 0.09 s on two threads; docs/model.md, "Its cost").
        return self.map(x.transpose(-1, -2).contiguous()).transpose(-1, -2)


class VNLeakyReLU(nn.Module):
    """Vector-neuron leaky ReLU: the component of each vector against a learned direction is
    removed where it points backwards (blended by ``negative_slope``)."""

    def __init__(self, channels: int, negative_slope: float, dir_channels_in: int | None = None) -> None:
        super().__init__()
        self.map_to_dir = VNLinear(channels if dir_channels_in is None else dir_channels_in, channels)
        self.negative_slope = negative_slope

    def forward(self, x: torch.Tensor, d_source: torch.Tensor | None = None) -> torch.Tensor:
        d = self.map_to_dir(x if d_source is None else d_source)
        dot = (x * d).sum(-1, keepdim=True)
        projected = x - dot / ((d * d).sum(-1, keepdim=True) + _EPS) * d
        rectified = torch.where(dot >= 0, x, projected)
        return self.negative_slope * x + (1 - self.negative_slope) * rectified


class VNLinearLeakyReLU(nn.Module):
    def __init__(self, c_in: int, c_out: int, negative_slope: float) -> None:
        super().__init__()
        self.map_to_feat = VNLinear(c_in, c_out)
        self.act = VNLeakyReLU(c_out, negative_slope, dir_channels_in=c_in)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.act(self.map_to_feat(x), d_source=x)


class VNResnetBlockFC(nn.Module):
    def __init__(self, size_in: int, size_out: int, negative_slope: float) -> None:
        super().__init__()
        size_h = min(size_in, size_out)
        self.actvn_0 = VNLeakyReLU(size_in, negative_slope)
        self.fc_0 = VNLinear(size_in, size_h)
        self.actvn_1 = VNLeakyReLU(size_h, negative_slope)
        self.fc_1 = VNLinear(size_h, size_out)
        nn.init.zeros_(self.fc_1.map.weight)
        self.shortcut = None if size_in == size_out else VNLinear(size_in, size_out)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        dx = self.fc_1(self.actvn_1(self.fc_0(self.actvn_0(x))))
        return (x if self.shortcut is None else self.shortcut(x)) + dx


def voxel_index(u: torch.Tensor, resolution: int) -> torch.Tensor:
    """Flat voxel index ``x + R * (y + R * z)`` of normalised coordinates ``u`` in [0, 1)
    (``(..., 3)``, (x, y, z) order); coordinates outside are clamped into the border voxels."""
    ijk = (u * resolution).floor().long().clamp_(0, resolution - 1)
    return ijk[..., 0] + resolution * (ijk[..., 1] + resolution * ijk[..., 2])


def scatter_mean_to_grid(features: torch.Tensor, index: torch.Tensor, resolution: int) -> torch.Tensor:
    """Average per-point ``features`` (B, N, C) into a dense grid (B, C, R, R, R) laid out as
    (z, y, x); ``index`` (B, N) is the flat voxel index. Empty voxels are zero."""
    B, N, C = features.shape
    n_vox = resolution ** 3
    flat = (index + n_vox * torch.arange(B, device=index.device).unsqueeze(1)).reshape(-1)
    sums = features.new_zeros(B * n_vox, C).index_add_(0, flat, features.reshape(-1, C))
    counts = features.new_zeros(B * n_vox).index_add_(0, flat, features.new_ones(B * N))
    grid = sums / counts.clamp_min(1.0).unsqueeze(1)
    return grid.view(B, resolution, resolution, resolution, C).permute(0, 4, 1, 2, 3).contiguous()


def local_max_pool(features: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """For each point, the max of ``features`` (B, N, C) over the points of the same object that
    share its voxel (``index`` (B, N)). Only occupied voxels are materialised."""
    B, N, C = features.shape
    key = index + (index.max() + 1) * torch.arange(B, device=index.device).unsqueeze(1)
    _, inverse = torch.unique(key.reshape(-1), return_inverse=True)
    n_occupied = int(inverse.max()) + 1
    pooled = features.new_zeros(n_occupied, C).scatter_reduce(
        0, inverse.unsqueeze(1).expand(-1, C), features.reshape(-1, C), reduce="amax", include_self=False
    )
    return pooled[inverse].view(B, N, C)
