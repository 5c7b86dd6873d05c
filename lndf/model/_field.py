"""What every descriptor network returns, and the interface the transfer layer relies on.

A network maps an observed cloud ``P`` (B, N, 3, metres, any frame) to a :class:`Latent`, then
answers queries ``x`` (B, ..., 3, same frame) with occupancy logits and unit descriptors
``f(x | P)``. The networks centre on the cloud mean internally, so ``f(x + t | P + t)`` equals
``f(x | P)`` exactly (E-L-NDF reads only offsets between points); rotation consistency is built
in (NDF, E-L-NDF) or learned (L-NDF).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from lndf.errors import ParameterError

__all__ = ["Latent", "FieldOutput", "check_cloud", "check_queries"]


@dataclass
class Latent:
    """An encoded cloud. ``centre_m`` (B, 3) is the cloud mean; ``features`` is the network's
    code (L-NDF: a (B, C, R, R, R) volume; NDF: (B, C, 3) vector features; E-L-NDF: (B, N, C, 3)
    per-point vector codes); ``half_extent_m`` (B,) is the half side of the L-NDF grid cube;
    ``points_m`` (B, N, 3) the encoded cloud, which E-L-NDF's decoder reads (None otherwise)."""

    centre_m: torch.Tensor
    features: torch.Tensor
    half_extent_m: torch.Tensor | None = None
    points_m: torch.Tensor | None = None

    @property
    def batch_size(self) -> int:
        return int(self.centre_m.shape[0])

    def detach(self) -> "Latent":
        def detached(t: torch.Tensor | None) -> torch.Tensor | None:
            return None if t is None else t.detach()

        return Latent(self.centre_m.detach(), self.features.detach(), detached(self.half_extent_m),
                      detached(self.points_m))


@dataclass
class FieldOutput:
    """``occupancy_logits`` (B, ...) and L2-normalised ``descriptors`` (B, ..., D) at the queries."""

    occupancy_logits: torch.Tensor
    descriptors: torch.Tensor


def check_cloud(cloud: torch.Tensor) -> torch.Tensor:
    if not isinstance(cloud, torch.Tensor) or cloud.dim() != 3 or cloud.shape[-1] != 3:
        shape = tuple(cloud.shape) if isinstance(cloud, torch.Tensor) else type(cloud).__name__
        raise ParameterError(f"cloud must be a (B, N, 3) tensor in metres, got {shape}; "
                             "add a batch dimension with cloud[None]")
    if cloud.shape[1] < 2:
        raise ParameterError(f"cloud needs at least 2 points, got {cloud.shape[1]}")
    return cloud


def check_queries(points: torch.Tensor, latent: Latent) -> torch.Tensor:
    if not isinstance(points, torch.Tensor) or points.dim() < 3 or points.shape[-1] != 3:
        shape = tuple(points.shape) if isinstance(points, torch.Tensor) else type(points).__name__
        raise ParameterError(f"query points must be a (B, ..., 3) tensor, got {shape}")
    if points.shape[0] != latent.batch_size:
        raise ParameterError(f"query batch {points.shape[0]} does not match the latent batch "
                             f"{latent.batch_size}; encode one cloud per query batch entry")
    return points
