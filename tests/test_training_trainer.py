"""Trainer: a tiny run lowers both losses; resume continues exactly; runs are seed-deterministic."""

from __future__ import annotations

import csv
import dataclasses

import numpy as np
import pytest
import torch

from lndf.model import ELNDFConfig, LNDFConfig, NDFConfig, load_model, read_checkpoint
from lndf.training._configs import TrainConfig, cross_view_overrides, get_config
from lndf.training._configs import DataConfig
from lndf.training._trainer import RunError, train

DATA = DataConfig(objects_per_category=3, cloud_source="surface", cloud_points=256, queries_per_class=256, shard_size=9)
VAL = dataclasses.replace(DATA, objects_per_category=1, split="val")
TINY = TrainConfig(
    lndf=LNDFConfig(c_dim=8, hidden_dim=16, grid_resolution=8, unet_f_maps=8, unet_levels=2),
    ndf=NDFConfig(latent_dim=16, hidden_dim=8, decoder_hidden=16, k_neighbours=5, n_blocks=2),
    data=DATA, val_data=VAL, steps=100, occupancy_steps=30, batch_size=2, lr=3e-3,
    contrast_others=64, contrast_anchors=16, contrast_weight=1.0, cloud_points=200, queries_per_class=128, val_every=50, val_batches=2,
    checkpoint_every=50,
)


def _rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    torch.set_num_threads(1)
    root = tmp_path_factory.mktemp("runs")
    summary = train(TINY, root / "a", data_root=root / "data", device="cpu", progress=False)
    return root, summary


def test_tiny_run_lowers_both_losses(tiny_run):
    root, summary = tiny_run
    rows = _rows(root / "a" / "train.csv")
    assert summary.steps_done == 100 and len(rows) == 100
    occ = np.array([float(r["occ_loss"]) for r in rows])
    lat = np.array([float(r["contrast_loss"]) for r in rows[30:]])
    assert occ[-15:].mean() < occ[:15].mean() - 0.1
    assert lat[-15:].mean() < lat[:15].mean()
    assert {r["stage"] for r in rows[:30]} == {"occupancy"} and {r["stage"] for r in rows[30:]} == {"contrastive"}
    assert (root / "a" / "loss.png").stat().st_size > 0
    payload = read_checkpoint(root / "a" / "model.pt")
    assert payload["train_config"]["steps"] == 100 and payload["format_version"] == 1
    assert load_model(root / "a" / "model.pt").config == TINY.lndf


def test_resume_continues_exactly(tiny_run):
    root, _ = tiny_run
    short = dataclasses.replace(TINY, steps=50)
    train(short, root / "b", data_root=root / "data", device="cpu", progress=False)
    with pytest.raises(RunError, match="--resume"):
        train(TINY, root / "b", data_root=root / "data", device="cpu", progress=False)
    train(TINY, root / "b", resume=True, data_root=root / "data", device="cpu", progress=False)
    a = read_checkpoint(root / "a" / "model.pt")["state_dict"]
    b = read_checkpoint(root / "b" / "model.pt")["state_dict"]
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert len(_rows(root / "b" / "train.csv")) == 100


def test_ndf_trains_on_occupancy(tiny_run):
    root, _ = tiny_run
    cfg = dataclasses.replace(TINY, model="ndf", steps=40, val_every=40, checkpoint_every=40)
    summary = train(cfg, root / "ndf", data_root=root / "data", device="cpu", progress=False)
    rows = _rows(root / "ndf" / "train.csv")
    assert {r["stage"] for r in rows} == {"occupancy"}
    assert float(rows[-1]["occ_loss"]) < float(rows[0]["occ_loss"])
    assert load_model(root / "ndf" / "model.pt").kind == "ndf" and summary.steps_done == 40


def test_elndf_trains_on_two_camera_views_and_resumes_exactly(tiny_run):
    root, _ = tiny_run
    cfg = dataclasses.replace(TINY, model="elndf", elndf=ELNDFConfig(channels=8, hidden_dim=16, decoder_blocks=1),
                              occupancy_steps=0, steps=30, val_every=15, checkpoint_every=15, **cross_view_overrides(TINY))
    full = train(cfg, root / "elndf", data_root=root / "data", device="cpu", progress=False)
    rows = _rows(root / "elndf" / "train.csv")
    assert {r["stage"] for r in rows} == {"contrastive"} and np.isfinite(float(rows[-1]["contrast_loss"]))
    assert float(rows[-1]["occ_loss"]) < float(rows[0]["occ_loss"])
    # stop after 15 steps, resume to 30: the same weights as the uninterrupted run
    train(dataclasses.replace(cfg, steps=15), root / "elndf_b", data_root=root / "data", device="cpu", progress=False)
    train(cfg, root / "elndf_b", resume=True, data_root=root / "data", device="cpu", progress=False)
    a, b = (read_checkpoint(root / d / "model.pt")["state_dict"] for d in ("elndf", "elndf_b"))
    assert all(torch.equal(a[k], b[k]) for k in a) and full.steps_done == 30
    assert load_model(root / "elndf" / "model.pt").kind == "elndf"


def test_named_configs_validate():
    elndf = get_config("cpu", "elndf")
    assert elndf.cross_view and elndf.data.second_view and elndf.val_data.second_view
    assert not get_config("cpu").data.second_view, "L-NDF's data folder (and shipped recipe) unchanged"
    cpu, paper = get_config("cpu"), get_config("paper")
    assert cpu.model == "lndf" and (cpu.contrast_anchors, cpu.contrast_weight) == (64, 1.0)
    # the paper recipe keeps the reference's contrastive term: one anchor, weight 0.1, no temperature
    assert (paper.contrast_anchors, paper.contrast_weight, paper.contrast_temperature) == (1, 0.1, 1.0)
    assert get_config("paper", "ndf").batch_size == 16
    with pytest.raises(Exception, match="contrast_anchors"):
        get_config("cpu", contrast_anchors=300)
    with pytest.raises(Exception, match="unknown config"):
        get_config("gpu")


def test_sigterm_asks_the_loop_to_stop():
    import os
    import signal

    from lndf.training._trainer import _StopOnSignal

    before = signal.getsignal(signal.SIGTERM)
    with _StopOnSignal() as stop:
        os.kill(os.getpid(), signal.SIGTERM)
        assert stop.requested
    assert signal.getsignal(signal.SIGTERM) == before
