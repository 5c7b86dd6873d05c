"""Train a small model

Trains a small L-NDF (the ``cpu`` recipe, on fewer objects and steps) for a few minutes on the
CPU: training samples are partial clouds of procedural mugs, bowls and bottles as the four
reference cameras see them, with exact occupancy labels. Then loads the trained network,
measures its descriptor health on held-out test objects (occupancy IoU, SE(3) consistency,
correspondence errors) and queries descriptors directly.

The shipped checkpoint trained the same recipe on 1000 objects per category for 4000 steps
(about 50 minutes on 2 cores); a few hundred steps give a field that has only begun to learn.

    .venv/bin/python examples/03_train_a_small_model.py
    .venv/bin/python examples/03_train_a_small_model.py --steps 2000 --objects-per-category 300
    .venv/bin/python examples/03_train_a_small_model.py --model elndf
"""

from __future__ import annotations

import dataclasses
import shutil
import time
from pathlib import Path
from typing import Literal

import lndf  # noqa: F401  (first: pins the CPU code paths before numpy and torch load)
import numpy as np
import torch
import tyro

from lndf.geometry import make_T, rotation_about_axis, transform_points
from lndf.model import load_model
from lndf.objects import make_object, split_seeds
from lndf.training import DataConfig, camera_cloud, evaluate_model, format_metrics, get_config, landmark_points, train
from lndf.training import HealthConfig


@dataclasses.dataclass
class Config:
    """Train a small descriptor field, then evaluate it and query its descriptors."""

    out: Path = Path("runs/examples/03")
    """Folder of the run (<out>/run: checkpoints, losses, plot) and its data (<out>/data)."""
    model: Literal["lndf", "ndf", "elndf"] = "lndf"
    """Network to train."""
    steps: int = 400
    """Optimiser steps."""
    max_minutes: float | None = 6.0
    """Stop (with a checkpoint) after this much training time, whatever --steps says."""
    objects_per_category: int = 100
    """Training objects per category (the shipped model used 1000)."""
    val_objects_per_category: int = 10
    """Validation objects per category."""
    cloud_source: Literal["cameras", "surface"] = "cameras"
    """Training clouds from the four reference cameras, or uniform surface samples (faster, complete)."""
    batch_size: int | None = None
    """Samples per step; default: the recipe's (6, NDF 8)."""
    val_batches: int = 4
    """Validation batches at each validation."""
    val_every: int = 100
    """Validate (and checkpoint) every this many steps."""
    eval_objects_per_category: int = 3
    """Held-out test objects per category for the health metrics (0: skip them)."""
    device: str = "auto"
    """cpu, cuda or auto."""
    threads: int | None = 1
    """CPU threads for torch; None: torch's choice (one a core), faster on an idle machine, but on a busy one
    (another job on a core) 2 threads on 2 cores measured 10-20x slower than 1."""
    compare_shipped: bool = True
    """Also query the shipped checkpoint of the same model, for comparison."""
    resume: bool = False
    """Continue the run in <out>/run instead of starting it over."""


def probe(model) -> tuple[int, int, float, float]:
    """Encode the cloud of each of two unseen mugs and query the field at 16 points in the wall
    just below its rim and 16 in its floor. Returns how many of the 64 points the model predicts
    inside and how many are (all), the cosine of the mean rim descriptor of mug A to the
    mean rim and to the mean floor descriptor of mug B: parts that correspond should match."""
    descriptors, inside, truly = [], 0, 0
    for k, seed in enumerate(split_seeds("test", 0, 2)):  # test-split seeds: never trained on
        mug = make_object("mug", seed)
        T_world_obj = make_T(rotation_about_axis([0, 0, 1], 2.0 * k), [0.5, 0.1 * k, 0.0])
        cloud = camera_cloud(mug.mesh, T_world_obj, seed=0)  # (N, 3) metres, world frame
        rim = landmark_points(mug, "rim", 16) - [0.0, 0.0, 0.005]
        theta = np.linspace(0.0, 2 * np.pi, 16, endpoint=False)
        floor = np.stack([0.012 * np.cos(theta), 0.012 * np.sin(theta), np.full(16, mug.params["base_m"] / 2)], 1)
        points_obj = np.concatenate([rim, floor])
        truly += int(mug.contains(points_obj).sum())  # the exact inside test of the construction
        points = transform_points(T_world_obj, points_obj)
        latent = model.encode(torch.as_tensor(cloud, dtype=torch.float32)[None])  # batch of one
        out = model.query(latent, torch.as_tensor(points, dtype=torch.float32)[None])
        descriptors.append(out.descriptors[0].numpy())  # (32, D), unit length
        inside += int((out.occupancy_logits[0] > 0).sum())
    a, b = descriptors
    return inside, truly, _cosine(a[:16].mean(0), b[:16].mean(0)), _cosine(a[:16].mean(0), b[16:].mean(0))


def _cosine(u: np.ndarray, v: np.ndarray) -> float:
    return float(u @ v / np.linalg.norm(u) / np.linalg.norm(v))


def main(cfg: Config) -> None:
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    sizes = {} if cfg.batch_size is None else {"batch_size": cfg.batch_size}
    recipe = get_config(
        "cpu", cfg.model, steps=cfg.steps, max_minutes=cfg.max_minutes, **sizes,
        val_batches=cfg.val_batches, val_every=cfg.val_every, checkpoint_every=cfg.val_every,
        data=DataConfig(objects_per_category=cfg.objects_per_category, cloud_source=cfg.cloud_source,
                        second_view=cfg.model == "elndf"),
        val_data=DataConfig(objects_per_category=cfg.val_objects_per_category, split="val", seed=1,
                            cloud_source=cfg.cloud_source, second_view=cfg.model == "elndf"),
    )
    run = cfg.out / "run"
    if run.exists() and not cfg.resume:
        shutil.rmtree(run)  # the example starts over; pass --resume to continue instead
    print(f"training {cfg.model} on {recipe.data.num_samples} samples ({cfg.objects_per_category} objects per "
          f"category, {cfg.cloud_source} clouds) for {cfg.steps} steps into {run}")
    summary = train(recipe, run, resume=cfg.resume, device=cfg.device, data_root=cfg.out / "data")
    rate = summary.steps_done / max(summary.elapsed_s, 1e-9)
    capped = f" (stopped by --max-minutes {cfg.max_minutes:g})" if summary.steps_done < cfg.steps else ""
    print(f"trained {summary.steps_done} steps in {summary.elapsed_s:.0f} s ({rate:.2f} steps/s){capped}")
    print("final validation: " + ", ".join(f"{k} {v:.4f}" for k, v in summary.final_val.items()))
    print(f"checkpoint: {run / 'model.pt'}; losses: {run / 'train.csv'}, {run / 'val.csv'}")

    model = load_model(run / "model.pt", kind=cfg.model)
    if cfg.eval_objects_per_category > 0:
        t0 = time.perf_counter()
        metrics = evaluate_model(model, HealthConfig(objects_per_category=cfg.eval_objects_per_category,
                                                     cloud_source=cfg.cloud_source))
        print(f"\nhealth on {3 * cfg.eval_objects_per_category} test objects ({time.perf_counter() - t0:.0f} s):")
        print(format_metrics(metrics))

    torch.set_grad_enabled(False)
    models = {"trained": model}
    if cfg.compare_shipped:
        models["shipped"] = load_model(kind=cfg.model)  # no path: the shipped checkpoint
    print("\nfield queries on two unseen mugs (points in the wall below the rim and in the floor):")
    for name, net in models.items():
        inside, truly, rim_rim, rim_floor = probe(net)
        print(f"{name:>8} model: {inside} of 64 points predicted inside ({truly} are); cosine of mean descriptors, "
              f"rim A to rim B {rim_rim:+.3f}, rim A to floor B {rim_floor:+.3f}")


if __name__ == "__main__":
    main(tyro.cli(Config))
