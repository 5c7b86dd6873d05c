"""The NDF baseline network (spec §4): a vector-neuron PointNet encoder with a global latent of
3-vectors, and an occupancy decoder that sees only rotation-invariant inner products.

Rotation equivariance is exact by construction: rotating the cloud rotates every vector feature,
and the decoder's inputs (|p|^2, <p, z_m>, <z_m, (W z)_m>) do not change when p and z rotate
together. Translation is removed by centring on the cloud mean. The descriptor is NDF's
``acts='all'``: the decoder input and every hidden activation, concatenated and L2-normalised.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn
from torch.nn import functional as F

from lndf.errors import ParameterError
from lndf.model.field import FieldOutput, Latent, check_cloud, check_queries
from lndf.model.layers import ResnetBlockFC

__all__ = ["NDFConfig", "NDFNet"]

_EPS = 1e-6


@dataclass(frozen=True)
class NDFConfig:
    """NDF architecture; the defaults are the reference sizes (spec §4.1)."""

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
        return self.map(x.transpose(-1, -2)).transpose(-1, -2)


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


def knn_edge_features(points: torch.Tensor, k: int) -> torch.Tensor:
    """Edge features (B, N, k, 3, 3) of the k-NN graph (self included): for each neighbour q of
    p the three vectors [q - p, p, q x p]."""
    k = min(k, points.shape[1])
    idx = torch.cdist(points, points).topk(k, dim=-1, largest=False).indices
    B, N, _ = points.shape
    neighbours = torch.gather(points.unsqueeze(1).expand(B, N, N, 3), 2, idx.unsqueeze(-1).expand(B, N, k, 3))
    centre = points.unsqueeze(2).expand_as(neighbours)
    return torch.stack([neighbours - centre, centre, torch.cross(neighbours, centre, dim=-1)], dim=-2)


class _VNPointNetEncoder(nn.Module):
    def __init__(self, cfg: NDFConfig) -> None:
        super().__init__()
        h, s = cfg.hidden_dim, cfg.negative_slope
        self.k = cfg.k_neighbours
        self.conv_pos = VNLinearLeakyReLU(3, h, s)
        self.fc_pos = VNLinear(h, 2 * h)
        self.blocks = nn.ModuleList([VNResnetBlockFC(2 * h, h, s) for _ in range(cfg.n_blocks)])
        self.actvn_c = VNLeakyReLU(h, s)
        self.fc_c = VNLinear(h, cfg.latent_dim)

    def forward(self, p_scaled: torch.Tensor) -> torch.Tensor:
        net = self.conv_pos(knn_edge_features(p_scaled, self.k)).mean(dim=2)
        net = self.blocks[0](self.fc_pos(net))
        for block in self.blocks[1:]:
            pooled = net.mean(dim=1, keepdim=True).expand_as(net)
            net = block(torch.cat([net, pooled], dim=2))
        return self.fc_c(self.actvn_c(net.mean(dim=1)))


class _InvariantDecoder(nn.Module):
    def __init__(self, cfg: NDFConfig) -> None:
        super().__init__()
        self.z_in = VNLinear(cfg.latent_dim, cfg.latent_dim)
        self.fc_in = nn.Linear(2 * cfg.latent_dim + 1, cfg.decoder_hidden)
        self.blocks = nn.ModuleList([ResnetBlockFC(cfg.decoder_hidden) for _ in range(cfg.n_blocks)])
        self.fc_out = nn.Linear(cfg.decoder_hidden, 1)
        self.negative_slope = cfg.negative_slope

    def forward(self, p_scaled: torch.Tensor, z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        M = p_scaled.shape[1]
        norm_sq = (p_scaled * p_scaled).sum(-1, keepdim=True)
        p_dot_z = torch.einsum("bmd,bcd->bmc", p_scaled, z)
        z_inv = (z * self.z_in(z)).sum(-1).unsqueeze(1).expand(-1, M, -1)
        net = torch.cat([norm_sq, p_dot_z, z_inv], dim=-1)
        acts = [net]
        net = self.fc_in(net)
        acts.append(net)
        for block in self.blocks:
            net = block(net)
            acts.append(net)
        logits = self.fc_out(F.leaky_relu(net, self.negative_slope)).squeeze(-1)
        return logits, torch.cat(acts, dim=-1)


class NDFNet(nn.Module):
    """NDF descriptor field with the same ``encode`` / ``query`` interface as :class:`LNDFNet`."""

    kind = "ndf"

    def __init__(self, config: NDFConfig | None = None) -> None:
        super().__init__()
        self.config = (config or NDFConfig()).validate()
        self.encoder = _VNPointNetEncoder(self.config)
        self.decoder = _InvariantDecoder(self.config)

    @property
    def descriptor_dim(self) -> int:
        return self.config.descriptor_dim

    def encode(self, cloud: torch.Tensor) -> Latent:
        """Encode clouds (B, N, 3), metres, into vector latents (B, latent_dim, 3)."""
        cloud = check_cloud(cloud)
        centre = cloud.mean(dim=1)
        z = self.encoder((cloud - centre.unsqueeze(1)) * self.config.coord_scale)
        return Latent(centre, z)

    def query(self, latent: Latent, points: torch.Tensor) -> FieldOutput:
        points = check_queries(points, latent)
        lead = points.shape[:-1]
        B = points.shape[0]
        centred = points.reshape(B, -1, 3) - latent.centre_m.unsqueeze(1)
        logits, acts = self.decoder(centred * self.config.coord_scale, latent.features)
        return FieldOutput(logits.view(lead), F.normalize(acts, dim=-1).view(*lead, -1))

    def forward(self, cloud: torch.Tensor, points: torch.Tensor) -> FieldOutput:
        return self.query(self.encode(cloud), points)
