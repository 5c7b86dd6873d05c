"""The networks' architecture configs: plain dataclasses (no torch), so a training config and
the ``lndf train`` command line can be built and checked without loading the networks."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from lndf.errors import ParameterError

__all__ = ["ELNDFConfig", "LNDFConfig", "NDFConfig"]


@dataclass(frozen=True)
class LNDFConfig:
    """L-NDF architecture. The defaults are the reference sizes with the adaptive grid."""

    c_dim: int = 128
    """Feature channels of the grid (the reference's latent_dim)."""
    hidden_dim: int = 32
    """Width of the PointNet and of the decoder; also the descriptor dimension."""
    grid_resolution: int = 32
    """Voxels per side of the feature grid."""
    unet_f_maps: int = 32
    """Channels of the UNet's first level (doubling per level)."""
    unet_levels: int = 3
    """UNet levels (the grid resolution must be divisible by 2**(levels-1))."""
    n_blocks: int = 5
    """Residual blocks in the PointNet and in the decoder."""
    extent: Literal["adaptive", "fixed"] = "adaptive"
    """Grid cube size: per cloud from its radius (adaptive) or ``half_extent_m`` (fixed)."""
    half_extent_m: float = 0.055
    """Half side of the grid cube in metres, for ``extent="fixed"``."""
    extent_margin: float = 1.1
    """Adaptive half side = margin x max distance of a cloud point from the cloud mean."""
    min_half_extent_m: float = 0.02
    """Lower bound of the adaptive half side (guards degenerate clouds)."""
    coord_scale: float = 10.0
    """Centred coordinates are multiplied by this before the point and query MLPs (m -> dm)."""

    def validate(self) -> "LNDFConfig":
        for name in ("c_dim", "hidden_dim", "grid_resolution", "unet_f_maps", "unet_levels", "n_blocks"):
            if getattr(self, name) < 1:
                raise ParameterError(f"LNDFConfig.{name} must be >= 1, got {getattr(self, name)}")
        step = 2 ** (self.unet_levels - 1)
        if self.grid_resolution % step:
            raise ParameterError(f"grid_resolution {self.grid_resolution} must be divisible by "
                                 f"2**(unet_levels-1) = {step}")
        if self.extent not in ("adaptive", "fixed"):
            raise ParameterError(f"extent must be 'adaptive' or 'fixed', got {self.extent!r}")
        if self.half_extent_m <= 0 or self.extent_margin <= 0 or self.min_half_extent_m <= 0:
            raise ParameterError("half_extent_m, extent_margin and min_half_extent_m must be positive")
        return self


@dataclass(frozen=True)
class NDFConfig:
    """NDF architecture; the defaults are the reference sizes."""

    latent_dim: int = 256
    """Vector channels of the global latent z (each a 3-vector)."""
    hidden_dim: int = 128
    """Vector channels inside the encoder."""
    decoder_hidden: int = 256
    """Width of the decoder MLP."""
    k_neighbours: int = 20
    """Neighbours of the k-NN graph that builds the first-layer edge features."""
    n_blocks: int = 5
    """Residual blocks in the encoder and in the decoder."""
    negative_slope: float = 0.2
    """Slope of the vector-neuron leaky ReLU."""
    coord_scale: float = 10.0
    """Centred coordinates are multiplied by this (m -> dm)."""

    def validate(self) -> "NDFConfig":
        for name in ("latent_dim", "hidden_dim", "decoder_hidden", "k_neighbours", "n_blocks"):
            if getattr(self, name) < 1:
                raise ParameterError(f"NDFConfig.{name} must be >= 1, got {getattr(self, name)}")
        return self

    @property
    def descriptor_dim(self) -> int:
        return 2 * self.latent_dim + 1 + self.decoder_hidden * (1 + self.n_blocks)


@dataclass(frozen=True)
class ELNDFConfig:
    """E-L-NDF architecture."""

    channels: int = 32
    """Vector channels (3-vectors) of each cloud point's local code."""
    layers: int = 3
    """Encoder layers: one edge layer, then ``layers - 1`` neighbourhood-pooling blocks."""
    k_encoder: int = 16
    """Neighbours of each cloud point in the encoder."""
    k_decoder: int = 16
    """Cloud points each query reads."""
    radius_m: float = 0.01
    """Length scale of the neighbourhood weights, metres; offsets are measured in this unit."""
    hidden_dim: int = 32
    """Width of the decoder; the descriptor has ``hidden_dim * (1 + decoder_blocks)`` entries,
    and the transfer optimiser's cost grows with it."""
    decoder_blocks: int = 3
    """Residual blocks of the decoder MLP."""
    negative_slope: float = 0.2
    """Slope of the vector-neuron leaky ReLU."""
    context_blocks: int = 0
    """Encoder blocks after the local ones that pool over a wider, dilated neighbourhood (the
    context scale), so a point on a rotationally symmetric wall can tell a rim from a base;
    0 keeps the field purely local."""
    context_radius_m: float = 0.03
    """Length scale of the context blocks' neighbourhood weights, metres."""
    context_dilation: int = 4
    """A context block pools every ``context_dilation``-th of a point's
    ``k_encoder * context_dilation`` nearest cloud points."""

    def validate(self) -> "ELNDFConfig":
        for name in ("channels", "layers", "k_encoder", "k_decoder", "hidden_dim", "context_dilation"):
            if getattr(self, name) < 1:
                raise ParameterError(f"ELNDFConfig.{name} must be >= 1, got {getattr(self, name)}")
        for name in ("decoder_blocks", "context_blocks"):
            if getattr(self, name) < 0:
                raise ParameterError(f"ELNDFConfig.{name} must be >= 0, got {getattr(self, name)}")
        for name in ("radius_m", "context_radius_m"):
            if not getattr(self, name) > 0:
                raise ParameterError(f"ELNDFConfig.{name} must be > 0 metres, got {getattr(self, name)}")
        return self

    @property
    def descriptor_dim(self) -> int:
        return self.hidden_dim * (1 + self.decoder_blocks)
