"""The shipped default checkpoints load by default, fit the size limit and run."""

from __future__ import annotations

import pytest
import torch

from lndf.model import CHECKPOINT_FORMAT_VERSION, CheckpointError, default_checkpoint_path, load_model, read_checkpoint


@pytest.mark.parametrize("kind", ["lndf", "ndf", "elndf"])
def test_default_checkpoint_loads_and_runs(kind):
    path = default_checkpoint_path(kind)
    assert path.stat().st_size <= 20 * 1024 * 1024
    payload = read_checkpoint(path)
    assert payload["format_version"] == CHECKPOINT_FORMAT_VERSION and payload["model_kind"] == kind
    model = load_model(kind=kind)
    assert model.kind == kind and not model.training
    g = torch.Generator().manual_seed(0)
    with torch.no_grad():
        out = model(torch.randn(1, 500, 3, generator=g) * 0.05, torch.randn(1, 2, 10, 3, generator=g) * 0.05)
    assert out.descriptors.shape[:3] == (1, 2, 10) and torch.isfinite(out.descriptors).all()


def test_unknown_files_are_refused(tmp_path):
    bad = tmp_path / "x.pt"
    torch.save({"weights": 1}, bad)
    with pytest.raises(CheckpointError, match="not an lndf-studio checkpoint"):
        read_checkpoint(bad)
    with pytest.raises(CheckpointError, match="unknown model kind"):
        default_checkpoint_path("pointnet")
