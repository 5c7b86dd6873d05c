"""The 3D UNet that turns the scattered feature grid into the L-NDF feature volume.

Every convolution is GroupNorm -> Conv3d (3x3x3, no bias) -> ReLU; encoders max-pool by 2,
decoders upsample (nearest) and concatenate the skip connection; a 1x1x1 convolution maps back
to the input channel count.
"""

from __future__ import annotations

import math

import torch
from torch import nn
from torch.nn import functional as F

__all__ = ["UNet3D"]


def _groups(channels: int, max_groups: int = 8) -> int:
    return math.gcd(channels, max_groups)


class _SingleConv(nn.Sequential):
    def __init__(self, c_in: int, c_out: int) -> None:
        super().__init__()
        self.groupnorm = nn.GroupNorm(_groups(c_in), c_in)
        self.conv = nn.Conv3d(c_in, c_out, kernel_size=3, padding=1, bias=False)
        self.relu = nn.ReLU(inplace=True)


class _DoubleConv(nn.Sequential):
    def __init__(self, c_in: int, c_out: int, encoder: bool) -> None:
        super().__init__()
        c_mid = max(c_out // 2, c_in) if encoder else c_out
        self.SingleConv1 = _SingleConv(c_in, c_mid)
        self.SingleConv2 = _SingleConv(c_mid, c_out)


class UNet3D(nn.Module):
    """``(B, C, R, R, R) -> (B, C_out, R, R, R)``; R must be divisible by ``2**(num_levels-1)``."""

    def __init__(self, in_channels: int, out_channels: int, f_maps: int = 32, num_levels: int = 3) -> None:
        super().__init__()
        widths = [f_maps * 2 ** i for i in range(num_levels)]
        self.num_levels = num_levels
        self.encoders = nn.ModuleList()
        c_prev = in_channels
        for w in widths:
            self.encoders.append(_DoubleConv(c_prev, w, encoder=True))
            c_prev = w
        self.decoders = nn.ModuleList()
        for w_skip in reversed(widths[:-1]):
            self.decoders.append(_DoubleConv(w_skip + c_prev, w_skip, encoder=False))
            c_prev = w_skip
        self.final_conv = nn.Conv3d(widths[0], out_channels, kernel_size=1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        skips = []
        for level, encoder in enumerate(self.encoders):
            if level > 0:
                x = F.max_pool3d(x, kernel_size=2)
            x = encoder(x)
            skips.append(x)
        for decoder, skip in zip(self.decoders, reversed(skips[:-1])):
            x = F.interpolate(x, size=skip.shape[2:], mode="nearest")
            x = decoder(torch.cat([skip, x], dim=1))
        return self.final_conv(x)
