"""Losses: target normalisation, sampling, soft vs hard contrast, any batch size."""

from __future__ import annotations

import pytest
import torch
from torch.nn import functional as F

from lndf.errors import ParameterError
from lndf.training._losses import contrastive_loss, distance_targets, occupancy_bce, sample_contrast_indices


def test_distance_targets_normalise_and_decay():
    d = torch.tensor([[0.0, 0.001, 0.01, 0.1]])
    p = distance_targets(d, 0.002)
    assert torch.allclose(p.sum(-1), torch.ones(1))
    t = 1 / (d + 0.002)
    assert torch.allclose(p, t / t.sum())
    assert (p[0, :-1] > p[0, 1:]).all()


def test_indices_are_distinct_occupied_points():
    labels = torch.cat([torch.ones(5, 300), torch.zeros(5, 300)], dim=1)[:, torch.randperm(600)]
    idx = sample_contrast_indices(labels, 256, torch.Generator().manual_seed(0))
    assert idx.shape == (5, 257)
    assert torch.gather(labels, 1, idx).eq(1).all()
    assert all(len(set(row.tolist())) == 257 for row in idx)
    with pytest.raises(ParameterError):
        sample_contrast_indices(labels[:, :100], 256)
    free = sample_contrast_indices(labels, 400, torch.Generator().manual_seed(0), free=True)
    assert free.shape == (5, 401) and all(len(set(row.tolist())) == 401 for row in free)
    picked = torch.gather(labels, 1, free)
    assert picked.eq(0).sum(1).min() > 100, "with free, free-space queries are drawn too (at least 101 of 401 here)"
    with pytest.raises(ParameterError, match="queries per sample"):
        sample_contrast_indices(labels, 600, free=True)


@pytest.mark.parametrize("batch", [1, 4, 7])
def test_contrastive_loss_any_batch_and_matches_formula(batch):
    g = torch.Generator().manual_seed(batch)
    desc = F.normalize(torch.randn(batch, 50, 8, generator=g), dim=-1)
    desc_rot = F.normalize(torch.randn(batch, 50, 8, generator=g), dim=-1)
    pts = torch.randn(batch, 50, 3, generator=g) * 0.05
    idx = sample_contrast_indices(torch.ones(batch, 50), 20, g)
    loss = contrastive_loss(desc, desc_rot, pts, idx)
    expected = 0.0
    for b in range(batch):
        logits = desc_rot[b, idx[b]] @ desc[b, idx[b, 0]]
        p = distance_targets((pts[b, idx[b]] - pts[b, idx[b, 0]]).norm(dim=-1))
        expected += -(p * torch.log_softmax(logits, 0)).sum() / batch
    assert torch.allclose(loss, expected, atol=1e-5)
    hard = contrastive_loss(desc, desc_rot, pts, idx, mode="hard")
    expected_hard = sum(-torch.log_softmax(desc_rot[b, idx[b]] @ desc[b, idx[b, 0]], 0)[0] for b in range(batch)) / batch
    assert torch.allclose(hard, expected_hard, atol=1e-5)


@pytest.mark.parametrize("mode", ["distance", "hard"])
def test_several_anchors_average_single_anchor_rows_with_temperature(mode):
    g = torch.Generator().manual_seed(3)
    desc = F.normalize(torch.randn(3, 60, 8, generator=g), dim=-1)
    desc_rot = F.normalize(torch.randn(3, 60, 8, generator=g), dim=-1)
    pts = torch.randn(3, 60, 3, generator=g) * 0.05
    idx = sample_contrast_indices(torch.ones(3, 60), 30, g)
    loss = contrastive_loss(desc, desc_rot, pts, idx, mode=mode, temperature=0.1, anchors=5)
    # anchor a alone = the single-anchor loss with column a moved to the front
    rows = []
    for a in range(5):
        order = torch.cat([idx[:, a:a + 1], idx[:, :a], idx[:, a + 1:]], 1)
        rows.append(contrastive_loss(desc, desc_rot, pts, order, mode=mode, temperature=0.1))
    assert torch.allclose(loss, torch.stack(rows).mean(), atol=1e-5)
    cold = contrastive_loss(desc, desc_rot, pts, idx, mode=mode, temperature=0.1)
    expected = 0.0
    for b in range(3):
        log_p = torch.log_softmax(desc_rot[b, idx[b]] @ desc[b, idx[b, 0]] / 0.1, 0)
        target = distance_targets((pts[b, idx[b]] - pts[b, idx[b, 0]]).norm(dim=-1)) if mode == "distance" \
            else F.one_hot(torch.tensor(0), idx.shape[1]).float()
        expected += -(target * log_p).sum() / 3
    assert torch.allclose(cold, expected, atol=1e-5)
    with pytest.raises(ParameterError, match="anchors"):
        contrastive_loss(desc, desc_rot, pts, idx, anchors=32)
    with pytest.raises(ParameterError, match="temperature"):
        contrastive_loss(desc, desc_rot, pts, idx, temperature=0.0)


def test_consistent_descriptors_score_better_than_random():
    g = torch.Generator().manual_seed(0)
    pts = torch.randn(2, 300, 3, generator=g) * 0.05
    # a descriptor that is a smooth function of the point: nearby points have similar descriptors
    good = F.normalize(torch.cat([torch.sin(40 * pts), torch.cos(40 * pts)], -1), dim=-1)
    rand = F.normalize(torch.randn(2, 300, 6, generator=g), dim=-1)
    idx = sample_contrast_indices(torch.ones(2, 300), 256, g)
    assert contrastive_loss(good, good, pts, idx) < contrastive_loss(rand, rand.roll(1, 1), pts, idx)


def test_occupancy_bce():
    logits = torch.tensor([10.0, -10.0])
    assert occupancy_bce(logits, torch.tensor([1.0, 0.0])) < 1e-3
    assert occupancy_bce(logits, torch.tensor([0.0, 1.0])) > 5
