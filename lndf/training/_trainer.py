"""The training loop: one run folder holds the config, the checkpoints, CSV logs and a loss plot.

Layout of ``out_dir``::

    config.json            the full TrainConfig
    checkpoints/last.pt    model + optimiser + step (written atomically every checkpoint_every)
    model.pt               the final weights with their configs (no optimiser), at the end
    train.csv / val.csv    per-step losses; validation metrics every val_every steps
    loss.png               the curves, redrawn at every checkpoint

Batches and contrastive samples are pure functions of (seed, step), so a resumed run continues
exactly as the uninterrupted one would (on the CPU; CUDA kernels may differ in the last bits).
"""

from __future__ import annotations

import csv
import json
import math
import signal
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from lndf import _cpu
from lndf.errors import LndfError, ParameterError
from lndf.model._checkpoint import build_model, read_checkpoint, save_checkpoint
from lndf.training._configs import TrainConfig, config_from_dict
from lndf.training._data import Batch, CloudFn, SensorNoise, ShardSampler, generate_shards, load_shards
from lndf.training._losses import contrastive_loss, occupancy_bce, sample_contrast_indices

__all__ = ["RunError", "TrainSummary", "resolve_device", "train", "training_step", "validate"]

TRAIN_FIELDS = ("step", "stage", "loss", "occ_loss", "contrast_loss", "lr", "elapsed_s")
VAL_FIELDS = ("step", "occ_loss", "contrast_loss", "iou", "se3_cosine")


class RunError(LndfError):
    """A run folder that cannot be started or resumed as asked."""


@dataclass
class TrainSummary:
    out_dir: Path
    steps_done: int
    elapsed_s: float
    final_val: dict[str, float]


def resolve_device(device: str) -> torch.device:
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if device.startswith("cuda") and not torch.cuda.is_available():
        raise RunError(f"device {device!r} asked for but CUDA is not available; use --device cpu or auto")
    return torch.device(device)


def _generator(seed: int, step: int, salt: int) -> torch.Generator:
    return torch.Generator().manual_seed(int(np.random.default_rng([seed, step, salt]).integers(2**62)))


def _stage(cfg: TrainConfig, step: int) -> str:
    return "contrastive" if cfg.uses_contrast and step >= cfg.occupancy_steps else "occupancy"


def training_step(model: nn.Module, batch: Batch, cfg: TrainConfig, stage: str, step: int
                  ) -> tuple[torch.Tensor, dict[str, float]]:
    """Loss of one batch. Stage "occupancy" runs the network on one copy; "contrastive" on both
    copies (in one batched call) and adds the contrastive term."""
    if stage == "occupancy":
        out = model(batch.cloud, batch.queries)
        occ = occupancy_bce(out.occupancy_logits, batch.labels)
        return occ, {"occ_loss": float(occ.detach()), "contrast_loss": float("nan")}
    B = batch.cloud.shape[0]
    out = model(torch.cat([batch.cloud, batch.cloud_rot]), torch.cat([batch.queries, batch.queries_rot]))
    occ = occupancy_bce(out.occupancy_logits, torch.cat([batch.labels, batch.labels]))
    index = sample_contrast_indices(batch.labels, cfg.contrast_others, _generator(cfg.seed, step, 1),
                                    free=cfg.contrast_free)
    lat = contrastive_loss(out.descriptors[:B], out.descriptors[B:], batch.queries, index,
                           mode=cfg.loss, offset_m=cfg.target_offset_m, temperature=cfg.contrast_temperature,
                           anchors=cfg.contrast_anchors)
    return occ + cfg.contrast_weight * lat, {"occ_loss": float(occ.detach()), "contrast_loss": float(lat.detach())}


def data_sampler(cfg: TrainConfig, data_root: Path, split: str, *, cloud_fn: CloudFn | None = None,
                 progress: bool = True) -> ShardSampler:
    """The training (``split="train"``) or validation batches of a config, generating its shards
    under ``data_root`` if they are missing; validation batches have their own seed."""
    if split not in ("train", "val"):
        raise ParameterError(f"split must be 'train' or 'val', got {split!r}")
    data = cfg.data if split == "train" else cfg.val_data
    shards = load_shards(generate_shards(data, data_root, cloud_fn=cloud_fn, progress=progress))
    return ShardSampler(shards, batch_size=cfg.batch_size, cloud_points=cfg.cloud_points,
                        queries_per_class=cfg.queries_per_class, seed=cfg.seed if split == "train" else cfg.seed + 1,
                        cross_view=cfg.cross_view, sensor_noise=cfg.sensor_noise if split == "train" else SensorNoise(),
                        stretch=cfg.stretch if split == "train" else 1.0)


@torch.no_grad()
def validate(model: nn.Module, sampler: ShardSampler, cfg: TrainConfig, device: torch.device) -> dict[str, float]:
    """Occupancy BCE and IoU on the validation batches, the contrastive loss, and the mean
    cosine between descriptors of the same points in the two rotated copies."""
    was_training = model.training
    model.eval()
    occ, lat, cos, inter, union = [], [], [], 0.0, 0.0
    for i in range(cfg.val_batches):
        batch = sampler.batch(i).to(device)
        B = batch.cloud.shape[0]
        out = model(torch.cat([batch.cloud, batch.cloud_rot]), torch.cat([batch.queries, batch.queries_rot]))
        labels = torch.cat([batch.labels, batch.labels])
        occ.append(float(occupancy_bce(out.occupancy_logits, labels)))
        pred, gt = out.occupancy_logits > 0, labels > 0.5
        inter += float((pred & gt).sum())
        union += float((pred | gt).sum())
        cos.append(float((out.descriptors[:B] * out.descriptors[B:]).sum(-1).mean()))
        index = sample_contrast_indices(batch.labels, min(cfg.contrast_others, cfg.queries_per_class - 1),
                                        _generator(cfg.seed, i, 2))
        lat.append(float(contrastive_loss(out.descriptors[:B], out.descriptors[B:], batch.queries, index,
                                          offset_m=cfg.target_offset_m)))
    model.train(was_training)
    return {"occ_loss": float(np.mean(occ)), "contrast_loss": float(np.mean(lat)),
            "iou": inter / max(union, 1.0), "se3_cosine": float(np.mean(cos))}


def _lr(cfg: TrainConfig, step: int) -> float:
    if cfg.lr_final_fraction >= 1.0:
        return cfg.lr
    frac = min(step / max(cfg.steps - 1, 1), 1.0)
    return cfg.lr * (cfg.lr_final_fraction + (1 - cfg.lr_final_fraction) * 0.5 * (1 + math.cos(math.pi * frac)))


def _read_rows(path: Path, last_step: int) -> list[dict[str, str]]:
    if not path.exists():
        return []
    with path.open() as f:
        return [r for r in csv.DictReader(f) if int(r["step"]) <= last_step]


def _write_rows(path: Path, fields: tuple[str, ...], rows: list[dict[str, Any]]) -> None:
    tmp = path.with_suffix(".csv.tmp")
    with tmp.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)
    tmp.replace(path)


def _plot(out_dir: Path, train_rows: list[dict], val_rows: list[dict]) -> None:
    matplotlib.use("Agg")

    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    steps = np.array([int(r["step"]) for r in train_rows])
    for key, ax in (("occ_loss", axes[0]), ("contrast_loss", axes[1])):
        y = np.array([float(r[key]) for r in train_rows])
        ok = np.isfinite(y)
        if ok.any():
            k = max(1, ok.sum() // 100)
            smooth = np.convolve(y[ok], np.ones(k) / k, mode="valid")
            ax.plot(steps[ok][k - 1:], smooth, label="train")
        if val_rows:
            ax.plot([int(r["step"]) for r in val_rows], [float(r[key]) for r in val_rows], "o-", label="val")
        ax.set_title(key)
        ax.set_xlabel("step")
        ax.legend()
    if val_rows:
        vs = [int(r["step"]) for r in val_rows]
        axes[2].plot(vs, [float(r["iou"]) for r in val_rows], "o-", label="val IoU")
        axes[2].plot(vs, [float(r["se3_cosine"]) for r in val_rows], "s-", label="val SE(3) cosine")
        axes[2].set_ylim(0, 1)
        axes[2].legend()
    axes[2].set_xlabel("step")
    fig.tight_layout()
    tmp = out_dir / ".loss.tmp.png"
    fig.savefig(tmp, dpi=80)
    plt.close(fig)
    tmp.replace(out_dir / "loss.png")


def train(cfg: TrainConfig, out_dir: str | Path, *, resume: bool = False, device: str = "auto",
          data_root: str | Path | None = None, cloud_fn: CloudFn | None = None,
          progress: bool = True) -> TrainSummary:
    """Train ``cfg`` into ``out_dir``; ``resume`` continues from ``checkpoints/last.pt``.
    Shards are generated (or reused) under ``data_root`` (default: ``out_dir/../data``)."""
    cfg = cfg.validate()
    out_dir = Path(out_dir)
    ckpt_path = out_dir / "checkpoints" / "last.pt"
    if ckpt_path.exists() and not resume:
        raise RunError(f"{out_dir} already holds a run; pass --resume to continue it or choose a new --out")
    if resume and not ckpt_path.exists():
        raise RunError(f"nothing to resume in {out_dir} (no checkpoints/last.pt); drop --resume to start")
    dev = resolve_device(device)
    payload = None
    if resume:
        payload = read_checkpoint(ckpt_path)
        stored = config_from_dict(payload["train_config"])
        if stored.to_dict() | {"steps": 0, "max_minutes": 0} != cfg.to_dict() | {"steps": 0, "max_minutes": 0}:
            raise RunError(f"{out_dir} was started with a different config; resume with the same "
                           "--config/--model (only --steps may change)")
    code_path = _cpu.code_path(torch.get_num_threads())
    stored_path = code_path if payload is None else payload.get("cpu_code_path")
    if dev.type == "cpu" and stored_path != code_path:
        so_far = ("predates CPU code-path records" if stored_path is None
                  else f"was trained on CPU code path [{_cpu.describe(stored_path)}]")
        print(f"lndf: note: {out_dir} {so_far}; it continues on [{_cpu.describe(code_path)}]"
              f"{', so not bit-identically' if stored_path else ''}", file=sys.stderr)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "config.json").write_text(json.dumps(cfg.to_dict(), indent=2))

    data_root = Path(data_root) if data_root is not None else out_dir.parent / "data"
    sampler = data_sampler(cfg, data_root, "train", cloud_fn=cloud_fn, progress=progress)
    val_sampler = data_sampler(cfg, data_root, "val", cloud_fn=cloud_fn, progress=progress)

    torch.manual_seed(cfg.seed)
    model = build_model(cfg.model, cfg.model_config).to(dev)
    optimizer = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    start, elapsed_before = 0, 0.0
    if payload is not None:
        model.load_state_dict(payload["state_dict"])
        optimizer.load_state_dict(payload["optimizer"])
        start, elapsed_before = int(payload["step"]) + 1, float(payload["elapsed_s"])
    train_rows = _read_rows(out_dir / "train.csv", start - 1)
    val_rows = _read_rows(out_dir / "val.csv", start - 1)

    def checkpoint(step: int, elapsed: float) -> None:
        save_checkpoint(ckpt_path, model, train_config=cfg.to_dict(), step=step, elapsed_s=elapsed,
                        optimizer=optimizer.state_dict(), cpu_code_path=code_path)
        _write_rows(out_dir / "train.csv", TRAIN_FIELDS, train_rows)
        _write_rows(out_dir / "val.csv", VAL_FIELDS, val_rows)
        _plot(out_dir, train_rows, val_rows)


    bar = tqdm(range(start, cfg.steps), initial=start, total=cfg.steps, desc=f"train {cfg.model}",
               unit="step", disable=not progress)
    t0 = time.perf_counter()
    step, elapsed = start - 1, elapsed_before
    model.train()
    with _StopOnSignal() as stop:
        for step in bar:
            stage = _stage(cfg, step)
            lr = _lr(cfg, step)
            for group in optimizer.param_groups:
                group["lr"] = lr
            loss, parts = training_step(model, sampler.batch(step).to(dev), cfg, stage, step)
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
            elapsed = elapsed_before + time.perf_counter() - t0
            train_rows.append({"step": step, "stage": stage, "loss": f"{float(loss.detach()):.6f}",
                               "occ_loss": f"{parts['occ_loss']:.6f}",
                               "contrast_loss": f"{parts['contrast_loss']:.6f}",
                               "lr": f"{lr:.3g}", "elapsed_s": f"{elapsed:.1f}"})
            bar.set_postfix(stage=stage[:3], occ=f"{parts['occ_loss']:.3f}", lat=f"{parts['contrast_loss']:.3f}")
            last = (step == cfg.steps - 1 or stop.requested
                    or (cfg.max_minutes is not None and elapsed >= 60 * cfg.max_minutes))
            if (step + 1) % cfg.val_every == 0 or last:
                val = validate(model, val_sampler, cfg, dev)
                val_rows.append({"step": step, **{k: f"{v:.5f}" for k, v in val.items()}})
                bar.write(f"step {step + 1}: val " + ", ".join(f"{k} {v:.4f}" for k, v in val.items()))
            if (step + 1) % cfg.checkpoint_every == 0 or last:
                checkpoint(step, elapsed)
            if last:
                break
    bar.close()
    save_checkpoint(out_dir / "model.pt", model, train_config=cfg.to_dict(), step=step, elapsed_s=elapsed,
                    cpu_code_path=code_path)
    final_val = {k: float(v) for k, v in val_rows[-1].items() if k != "step"} if val_rows else {}
    if stop.requested:
        bar.write(f"stopped by signal after step {step + 1}; continue with --resume")
    return TrainSummary(out_dir, step + 1, elapsed, final_val)


class _StopOnSignal:
    """While active (main thread only), SIGINT/SIGTERM ask the loop to finish the current step,
    validate, checkpoint and return instead of dying mid-step."""

    def __init__(self) -> None:
        self.requested = False
        self._previous: dict[int, Any] = {}

    def _handle(self, signum, frame) -> None:
        self.requested = True

    def __enter__(self) -> "_StopOnSignal":
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
