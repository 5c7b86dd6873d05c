"""The L-NDF network: local-pool PointNet -> scatter-mean into a 3D grid -> 3D UNet ->
trilinear sampling at the queries -> residual MLP decoder with an occupancy head. The descriptor
is the L2-normalised output of the decoder's last residual block.

Differences from the reference, on purpose:

- The grid cube is centred on the cloud mean with a configurable half side. ``extent="adaptive"``
  (the default) sizes it per cloud to ``extent_margin`` x the cloud's bounding-sphere radius, so
  a 30 cm bottle and an 8 cm mug both fill the grid; the radius is rotation- and
  translation-invariant, so the grid does not break SE(3) consistency. ``extent="fixed"`` uses
  ``half_extent_m`` for every cloud (the reference is fixed at 0.055 m, which clamps the handles
  and rims of real-size objects into the border voxels).
- Scattering and sampling share one convention (voxel i has its centre at (i + 0.5) / R), which
  removes the reference's half-voxel offset.
"""

from __future__ import annotations


import torch
from torch import nn
from torch.nn import functional as F

from lndf.model._configs import LNDFConfig
from lndf.model._field import FieldOutput, Latent, check_cloud, check_queries
from lndf.model._layers import ResnetBlockFC, local_max_pool, scatter_mean_to_grid, voxel_index
from lndf.model._unet3d import UNet3D

__all__ = ["LNDFNet"]


class _LocalPoolPointNet(nn.Module):
    def __init__(self, cfg: LNDFConfig) -> None:
        super().__init__()
        h = cfg.hidden_dim
        self.fc_pos = nn.Linear(3, 2 * h)
        self.blocks = nn.ModuleList([ResnetBlockFC(2 * h, h) for _ in range(cfg.n_blocks)])
        self.fc_c = nn.Linear(h, cfg.c_dim)

    def forward(self, p_scaled: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
        net = self.blocks[0](self.fc_pos(p_scaled))
        for block in self.blocks[1:]:
            pooled = local_max_pool(net, index)
            net = block(torch.cat([net, pooled], dim=2))
        return self.fc_c(net)


class _LocalDecoder(nn.Module):
    def __init__(self, cfg: LNDFConfig) -> None:
        super().__init__()
        h = cfg.hidden_dim
        self.fc_p = nn.Linear(3, h)
        self.fc_c = nn.ModuleList([nn.Linear(cfg.c_dim, h) for _ in range(cfg.n_blocks)])
        self.blocks = nn.ModuleList([ResnetBlockFC(h) for _ in range(cfg.n_blocks)])
        self.fc_out = nn.Linear(h, 1)

    def forward(self, p_scaled: torch.Tensor, c: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        net = self.fc_p(p_scaled)
        for fc_c, block in zip(self.fc_c, self.blocks):
            net = block(net + fc_c(c))
        return self.fc_out(torch.relu(net)).squeeze(-1), net


class LNDFNet(nn.Module):
    """L-NDF descriptor field. ``encode(cloud)`` then ``query(latent, points)``; ``forward``
    does both."""

    kind = "lndf"

    def __init__(self, config: LNDFConfig | None = None) -> None:
        super().__init__()
        self.config = (config or LNDFConfig()).validate()
        cfg = self.config
        self.encoder = nn.Module()
        self.encoder.pointnet = _LocalPoolPointNet(cfg)
        self.encoder.unet3d = UNet3D(cfg.c_dim, cfg.c_dim, cfg.unet_f_maps, cfg.unet_levels)
        self.decoder = _LocalDecoder(cfg)

    @property
    def descriptor_dim(self) -> int:
        return self.config.hidden_dim

    def _half_extent(self, centred: torch.Tensor) -> torch.Tensor:
        cfg = self.config
        if cfg.extent == "fixed":
            return centred.new_full((centred.shape[0],), cfg.half_extent_m)
        radius = centred.detach().norm(dim=-1).amax(dim=1)
        return (cfg.extent_margin * radius).clamp_min(cfg.min_half_extent_m)

    def encode(self, cloud: torch.Tensor) -> Latent:
        """Encode clouds (B, N, 3), metres; all clouds in a batch have N points."""
        cloud = check_cloud(cloud)
        cfg = self.config
        centre = cloud.mean(dim=1)
        centred = cloud - centre.unsqueeze(1)
        half = self._half_extent(centred)
        u = centred / (2 * half.view(-1, 1, 1)) + 0.5
        index = voxel_index(u, cfg.grid_resolution)
        point_features = self.encoder.pointnet(centred * cfg.coord_scale, index)
        grid = scatter_mean_to_grid(point_features, index, cfg.grid_resolution)
        return Latent(centre, self.encoder.unet3d(grid), half)

    def query(self, latent: Latent, points: torch.Tensor) -> FieldOutput:
        """Occupancy logits and unit descriptors at ``points`` (B, ..., 3) for each cloud."""
        points = check_queries(points, latent)
        lead = points.shape[:-1]
        B = points.shape[0]
        centred = points.reshape(B, -1, 3) - latent.centre_m.unsqueeze(1)
        u = centred / (2 * latent.half_extent_m.view(-1, 1, 1)) + 0.5
        sample_at = (2 * u - 1).view(B, 1, 1, -1, 3)
        c = F.grid_sample(latent.features, sample_at, mode="bilinear", padding_mode="border",
                          align_corners=False)
        c = c.view(B, latent.features.shape[1], -1).transpose(1, 2)
        logits, net = self.decoder(centred * self.config.coord_scale, c)
        descriptors = F.normalize(net, dim=-1)
        return FieldOutput(logits.view(lead), descriptors.view(*lead, -1))

    def forward(self, cloud: torch.Tensor, points: torch.Tensor) -> FieldOutput:
        return self.query(self.encode(cloud), points)
