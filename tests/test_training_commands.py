"""CLI: `lndf model info` describes a checkpoint; bad `lndf train` input gets one clear message."""

from __future__ import annotations

import json

import torch

from lndf.cli import main
from lndf.model import LNDFConfig, LNDFNet, save_checkpoint


def test_model_info_prints_the_checkpoint(tmp_path, capsys):
    torch.manual_seed(0)
    path = save_checkpoint(tmp_path / "m.pt", LNDFNet(LNDFConfig(c_dim=8, unet_f_maps=8, grid_resolution=8,
                                                               unet_levels=2)), step=12)
    assert main(["model", "info", "--checkpoint", str(path)]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["model_kind"] == "lndf" and info["step"] == 12 and info["model_config"]["c_dim"] == 8


def test_missing_checkpoint_and_nothing_to_resume_are_clear(tmp_path, capsys):
    assert main(["model", "info", "--checkpoint", str(tmp_path / "nope.pt")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(["train", "cpu-lndf", "--out", str(tmp_path / "run"), "--resume"]) == 2
    assert "nothing to resume" in capsys.readouterr().err
