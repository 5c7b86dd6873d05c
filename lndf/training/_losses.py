"""Losses: occupancy BCE and the distance-weighted contrastive term.

The contrastive term takes, per sample, one anchor x0 and ``n_others`` further occupied query
points, all distinct. Its logits are the cosine similarities between the anchor's descriptor in
the first copy and the descriptors of all 1 + n points in the independently rotated second
copy, divided by ``temperature`` (1.0, the reference, leaves them in [-1, 1]). ``mode="distance"`` (the method) matches them with soft-label
cross-entropy to p_i ∝ 1 / (d_i + offset), d_i = |x_i - x0| in metres (d_0 = 0);
``mode="hard"`` (the paper's hard-contrast ablation) uses a one-hot target on the anchor.
Works for any batch size.
"""

from __future__ import annotations

import torch
from torch.nn import functional as F

from lndf.errors import ParameterError

__all__ = [
    "CONTRAST_MODES",
    "occupancy_bce",
    "distance_targets",
    "sample_contrast_indices",
    "contrastive_loss",
]

CONTRAST_MODES = ("distance", "hard")


def occupancy_bce(logits: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    """Mean binary cross-entropy of occupancy logits against {0, 1} labels."""
    return F.binary_cross_entropy_with_logits(logits, labels)


def distance_targets(distances_m: torch.Tensor, offset_m: float = 0.002) -> torch.Tensor:
    """p_i = t_i / sum_j t_j with t_i = 1 / (d_i + offset), over the last axis."""
    t = 1.0 / (distances_m + offset_m)
    return t / t.sum(dim=-1, keepdim=True)


def sample_contrast_indices(labels: torch.Tensor, n_others: int, generator: torch.Generator | None = None,
                            free: bool = False) -> torch.Tensor:
    """(B, 1 + n_others) distinct indices of occupied queries per sample (with ``free``: of any
    queries, free space included); column 0 is the anchor."""
    eligible = torch.ones_like(labels, dtype=torch.bool) if free else labels > 0.5
    n_eligible = eligible.sum(dim=1)
    if int(n_eligible.min()) < n_others + 1:
        kind = "" if free else "occupied "
        raise ParameterError(f"the contrastive loss needs {n_others + 1} {kind}queries per sample, "
                             f"a sample has {int(n_eligible.min())}")
    keys = torch.rand(labels.shape, generator=generator, device="cpu").to(labels.device)
    keys = torch.where(eligible, keys, torch.full_like(keys, 2.0))
    return keys.argsort(dim=1)[:, : n_others + 1]


def contrastive_loss(desc: torch.Tensor, desc_rot: torch.Tensor, points: torch.Tensor, index: torch.Tensor,
                     *, mode: str = "distance", offset_m: float = 0.002, temperature: float = 1.0,
                     anchors: int = 1) -> torch.Tensor:
    """Contrastive loss over ``index`` (B, K): ``desc``/``desc_rot`` (B, Q, D) are the unit
    descriptors of the two copies at the same object points; ``points`` (B, Q, 3) are the
    first copy's coordinates in metres (distances are rotation-invariant).

    ``anchors`` > 1 makes each of the first ``anchors`` columns of ``index`` an anchor in turn,
    scored against all K points (its own positive at its own column); the rows are averaged.
    The descriptors are computed anyway, so this multiplies the contrastive signal per step at
    almost no cost. ``anchors=1`` is the reference's loss exactly."""
    if mode not in CONTRAST_MODES:
        raise ParameterError(f"contrast mode must be one of {CONTRAST_MODES}, got {mode!r}")
    if temperature <= 0:
        raise ParameterError(f"contrastive temperature must be > 0, got {temperature}")
    K = index.shape[1]
    if not 1 <= anchors <= K:
        raise ParameterError(f"contrastive anchors must be in [1, {K}], got {anchors}")
    D = desc.shape[-1]
    anchor = F.normalize(torch.gather(desc, 1, index[:, :anchors, None].expand(-1, -1, D)), dim=-1)
    others = F.normalize(torch.gather(desc_rot, 1, index[:, :, None].expand(-1, -1, D)), dim=-1)
    logits = (anchor @ others.transpose(1, 2) / temperature).flatten(0, 1)  # (B * anchors, K)
    if mode == "hard":
        positives = torch.arange(anchors, device=logits.device).repeat(index.shape[0])
        return F.cross_entropy(logits, positives)
    p = torch.gather(points, 1, index[:, :, None].expand(-1, -1, 3))
    targets = distance_targets((p[:, :anchors, None] - p[:, None]).norm(dim=-1), offset_m).flatten(0, 1)
    return F.cross_entropy(logits, targets)
