"""The equivariant local descriptor field (E-L-NDF): L-NDF's idea, local descriptors that transfer
across categories, built so that neither the object's pose nor its size relative to a grid can
change them.

- **Local and metric.** Every feature is computed from a point's metric neighbourhood (k nearest
  cloud points, weighted by ``exp(-|d|^2 / 2 r^2)`` with ``r = radius_m``), so the same 2 cm
  handle gives the same features on a 10 cm mug and on a 20 cm bowl. Nothing depends on the
  cloud's mean, its extent or a grid, so a different partial view of the object changes a
  descriptor only where the missing points were near it.
- **SE(3)-invariant by construction.** Only offsets between points enter (translation), and they
  are processed by vector-neuron layers (Deng et al., ICCV 2021), which commute with rotations.
  The decoder reads only inner products, so ``f(R x + t | R P + t) == f(x | P)`` exactly (up to
  float rounding): arbitrary poses cost nothing, no rotation needs to be learned.

Encoder: per cloud point ``p``, the edges ``d = q - p`` to its neighbours ``q`` and ``d x m_p``
(``m_p`` the weighted mean offset of the neighbourhood) are summed with weights that an MLP
computes from the edge's invariants (``|d|^2``, ``<d, m_p>``, ...), giving ``channels`` vectors; then
``layers - 1`` residual VN blocks that each pool the neighbours' features (the receptive field
grows by one neighbourhood a block); optionally ``context_blocks`` more that pool over a wider,
dilated neighbourhood with weights of length ``context_radius_m`` (where on the object a point
sits, still metric and SE(3)-invariant); the per-point code is a VN map of all layers' outputs.

Decoder: a query ``x`` reads its ``k_decoder`` nearest cloud points with the same metric
weights: their learned frames ``G(F_p)`` and shape invariants ``<F_c, H_c>`` are averaged, and so
is the offset ``x - p`` (where the query sits relative to the local surface). A VN layer mixes
the offset with the frames; the invariants of the result (``<u_c, (W u)_c>``, ``<offset, G_c>``,
the averaged shape invariants, ``|offset|^2``) go through a residual MLP. Averaging before the
MLP keeps the cost per query, not per neighbour (a 56^3 grid of queries decodes in well under a
second). The descriptor is all decoder activations concatenated and L2-normalised (NDF's
choice); an occupancy head reads the last one.
"""

from __future__ import annotations


import numpy as np
import torch
from scipy.spatial import cKDTree
from torch import nn
from torch.nn import functional as F

from lndf.errors import ParameterError
from lndf.model._configs import ELNDFConfig
from lndf.model._field import FieldOutput, Latent, check_cloud, check_queries
from lndf.model._layers import ResnetBlockFC, VNLinear, VNLinearLeakyReLU, VNResnetBlockFC

__all__ = ["ELNDFNet"]

_QUERY_CHUNK = 16384
"""Queries decoded per chunk: bounds the decoder's activations in memory."""


def _gather(values: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """``values`` (B, N, ...) at ``index`` (B, M, k): (B, M, k, ...)."""
    batch = torch.arange(values.shape[0], device=values.device).view(-1, 1, 1)
    return values[batch, index]


def _weighted_sum(values: torch.Tensor, index: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    """``sum_j weights[b, m, j] * values[b, index[b, m, j]]``: (B, M, ...) for ``values``
    (B, N, ...), ``index`` and ``weights`` (B, M, k). One ``embedding_bag`` call (differentiable in
    both values and weights), which never materialises the (B, M, k, ...) neighbour features."""
    B, N = values.shape[:2]
    M, k = index.shape[1:]
    flat = (index + N * torch.arange(B, device=index.device).view(-1, 1, 1)).reshape(B * M, k)
    out = F.embedding_bag(flat, values.reshape(B * N, -1), per_sample_weights=weights.reshape(B * M, k), mode="sum")
    return out.view(B, M, *values.shape[2:])


@torch.no_grad()
def _knn(queries: torch.Tensor, points: torch.Tensor, k: int) -> torch.Tensor:
    """Indices (B, M, k) of the k nearest ``points`` (B, N, 3) of each query (B, M, 3), nearest
    first. On the CPU a k-d tree per cloud (scipy, queried on torch's thread count); elsewhere
    brute force."""
    k = min(k, points.shape[1])
    if points.device.type != "cpu":
        return torch.cdist(queries, points).topk(k, dim=-1, largest=False).indices
    out = []
    for q, p in zip(queries.detach().numpy(), points.detach().numpy()):
        _, idx = cKDTree(p).query(q, k=k, workers=torch.get_num_threads())
        out.append(idx.reshape(len(q), k))
    return torch.from_numpy(np.stack(out)).long()


def _weights(offsets: torch.Tensor) -> torch.Tensor:
    """Neighbourhood weights (B, M, k) from offsets (B, M, k, 3) in units of the radius."""
    return torch.softmax(-0.5 * (offsets * offsets).sum(-1), dim=2)


class _LocalEncoder(nn.Module):
    def __init__(self, cfg: ELNDFConfig) -> None:
        super().__init__()
        c, s = cfg.channels, cfg.negative_slope
        self.k = cfg.k_encoder
        self.dilation = cfg.context_dilation
        self.context_scale = cfg.radius_m / cfg.context_radius_m
        self.gates = nn.Sequential(nn.Linear(4, c), nn.ReLU(), nn.Linear(c, 2 * c))
        self.blocks = nn.ModuleList([VNResnetBlockFC(2 * c, c, s) for _ in range(cfg.layers - 1)])
        self.context = nn.ModuleList([VNResnetBlockFC(2 * c, c, s) for _ in range(cfg.context_blocks)])
        self.out = VNLinear((cfg.layers + cfg.context_blocks) * c, c)

    def forward(self, p: torch.Tensor) -> torch.Tensor:
        """``p`` (B, N, 3) in radius units -> per-point codes (B, N, C, 3)."""
        # The context blocks' dilated neighbourhood is read from one wider query, whose first k
        # (nearest first) are the local neighbourhood.
        wide = _knn(p, p, self.k * self.dilation) if self.context else None
        index = _knn(p, p, self.k) if wide is None else wide[..., : self.k]
        d = _gather(p, index) - p.unsqueeze(2)  # (B, N, k, 3)
        w = _weights(d)
        m = (w.unsqueeze(-1) * d).sum(2, keepdim=True).expand_as(d)
        cross = torch.cross(d, m, dim=-1)
        # Edge layer: each output vector is a weighted sum of the edge vectors d and d x m, gated
        # by an MLP of the edge's invariants (equivariant, and far cheaper than a VN layer per edge).
        inv = torch.stack([(d * d).sum(-1), (d * m).sum(-1), (m * m).sum(-1), (cross * cross).sum(-1)], dim=-1)
        gate_d, gate_x = (self.gates(inv) * w.unsqueeze(-1)).chunk(2, dim=-1)  # (B, N, k, C) each
        feat = torch.einsum("bnkc,bnkd->bncd", gate_d, d) + torch.einsum("bnkc,bnkd->bncd", gate_x, cross)
        outs = [feat]
        for block in self.blocks:
            feat = block(torch.cat([feat, _weighted_sum(feat, index, w)], dim=-2))
            outs.append(feat)
        if self.context:
            wide = wide[..., :: self.dilation]
            w_wide = _weights((_gather(p, wide) - p.unsqueeze(2)) * self.context_scale)
            for block in self.context:
                feat = block(torch.cat([feat, _weighted_sum(feat, wide, w_wide)], dim=-2))
                outs.append(feat)
        return self.out(torch.cat(outs, dim=-2))


class _LocalDecoder(nn.Module):
    def __init__(self, cfg: ELNDFConfig) -> None:
        super().__init__()
        c, h, s = cfg.channels, cfg.hidden_dim, cfg.negative_slope
        self.k = cfg.k_decoder
        self.frame = VNLinear(c, c)
        self.shape_dir = VNLinear(c, c)
        self.mix = VNLinearLeakyReLU(c + 1, c, s)
        self.mix_dir = VNLinear(c, c)
        self.fc_in = nn.Linear(3 * c + 1, h)
        self.blocks = nn.ModuleList([ResnetBlockFC(h) for _ in range(cfg.decoder_blocks)])
        self.fc_out = nn.Linear(h, 1)

    def forward(self, x: torch.Tensor, p: torch.Tensor, feat: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``x`` (B, M, 3) queries and ``p`` (B, N, 3) points in radius units, ``feat`` (B, N, C, 3)
        -> occupancy logits (B, M) and unnormalised descriptors (B, M, D)."""
        B, N, C, _ = feat.shape
        shape = (feat * self.shape_dir(feat)).sum(-1)  # (B, N, C) per-point invariants
        table = torch.cat([self.frame(feat).reshape(B, N, 3 * C), shape, p], dim=-1)
        logits, descs = [], []
        for xc in torch.split(x, _QUERY_CHUNK, dim=1):
            index = _knn(xc, p, self.k)
            w = _weights(xc.unsqueeze(2) - _gather(p, index))
            mean = _weighted_sum(table, index, w)  # (B, m, 3C + C + 3)
            local = mean[..., : 3 * C].reshape(*xc.shape[:2], C, 3)
            offset = xc - mean[..., 4 * C:]  # the query from its neighbourhood's weighted centre
            u = self.mix(torch.cat([offset.unsqueeze(2), local], dim=2))
            inv = torch.cat([(u * self.mix_dir(u)).sum(-1), torch.einsum("bmd,bmcd->bmc", offset, local),
                             mean[..., 3 * C: 4 * C], (offset * offset).sum(-1, keepdim=True)], dim=-1)
            net = self.fc_in(inv)
            acts = [net]
            for block in self.blocks:
                net = block(net)
                acts.append(net)
            logits.append(self.fc_out(F.relu(net)).squeeze(-1))
            descs.append(torch.cat(acts, dim=-1))
        return torch.cat(logits, dim=1), torch.cat(descs, dim=1)


class ELNDFNet(nn.Module):
    """E-L-NDF descriptor field with the ``encode`` / ``query`` interface of the other networks.
    The latent keeps the cloud (``points_m``) beside the per-point codes (``features``)."""

    kind = "elndf"

    def __init__(self, config: ELNDFConfig | None = None) -> None:
        super().__init__()
        self.config = (config or ELNDFConfig()).validate()
        self.encoder = _LocalEncoder(self.config)
        self.decoder = _LocalDecoder(self.config)

    @property
    def descriptor_dim(self) -> int:
        return self.config.descriptor_dim

    def encode(self, cloud: torch.Tensor) -> Latent:
        """Encode clouds (B, N, 3), metres, into per-point vector codes (B, N, channels, 3)."""
        cloud = check_cloud(cloud)
        centre = cloud.mean(dim=1)
        # Offsets are what matter; centring only keeps float32 coordinates small.
        p = (cloud - centre.unsqueeze(1)) / self.config.radius_m
        return Latent(centre, self.encoder(p), points_m=cloud)

    def query(self, latent: Latent, points: torch.Tensor) -> FieldOutput:
        points = check_queries(points, latent)
        if latent.points_m is None:
            raise ParameterError("this latent has no cloud points; encode the cloud with an ELNDFNet")
        lead = points.shape[:-1]
        B = points.shape[0]
        centre = latent.centre_m.unsqueeze(1)
        x = (points.reshape(B, -1, 3) - centre) / self.config.radius_m
        p = (latent.points_m - centre) / self.config.radius_m
        logits, acts = self.decoder(x, p, latent.features)
        return FieldOutput(logits.view(lead), F.normalize(acts, dim=-1).view(*lead, -1))

    def forward(self, cloud: torch.Tensor, points: torch.Tensor) -> FieldOutput:
        return self.query(self.encode(cloud), points)
