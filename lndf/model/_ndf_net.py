"""The NDF baseline network: a vector-neuron PointNet encoder with a global latent of
3-vectors, and an occupancy decoder that sees only rotation-invariant inner products.

Rotation equivariance is exact by construction: rotating the cloud rotates every vector feature,
and the decoder's inputs (|p|^2, <p, z_m>, <z_m, (W z)_m>) do not change when p and z rotate
together. Translation is removed by centring on the cloud mean. The descriptor is NDF's
``acts='all'``: the decoder input and every hidden activation, concatenated and L2-normalised.
"""

from __future__ import annotations


import torch
from torch import nn
from torch.nn import functional as F

from lndf.model._configs import NDFConfig
from lndf.model._field import FieldOutput, Latent, check_cloud, check_queries
from lndf.model._layers import ResnetBlockFC, VNLeakyReLU, VNLinear, VNLinearLeakyReLU, VNResnetBlockFC

__all__ = ["NDFNet"]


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
