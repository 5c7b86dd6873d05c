"""Health and rotated-copy metrics of the short pilot runs that chose the ``cpu`` training config.
Feeds docs/model.md, "The `cpu` recipe" and the rotated-copy columns of "The default
checkpoints".

    nice -n 10 .venv/bin/python benchmarks/pilot_cpu.py --variants adaptive24 adaptive32 --minutes 8 --threads 1
    .venv/bin/python benchmarks/pilot_cpu.py --variants adaptive24 temp01_anchors64_24 anchors64_24 \\
        anchors64_w1_24 --minutes 10
    .venv/bin/python benchmarks/pilot_cpu.py --checkpoints lndf/assets/checkpoints/lndf_default.pt

Each variant trains for a fixed wall-time budget from the cpu config, then ``evaluate_model``
measures it on held-out objects. Prints one JSON line per variant (metrics, steps, CPU-minutes)
and appends it to ``<out>/pilots.jsonl``.
"""

from __future__ import annotations

import lndf  # noqa: F401, I001  first: pins the CPU code paths before numpy and torch load
import dataclasses
import json
import time
from dataclasses import dataclass
from pathlib import Path

import torch
import tyro

from lndf.model import load_model
from lndf.training import get_config
from lndf.training import HealthConfig, evaluate_model
from lndf.training._trainer import data_sampler, train


def variants(minutes: float) -> dict:
    # Every variant starts from the cpu config with the reference's contrastive term (one anchor
    # per sample, weight 0.1, no temperature), a 24^3 grid and no occupancy-only stage.
    cpu = get_config("cpu")
    base = dataclasses.replace(cpu, steps=100_000, lr_final_fraction=1.0, max_minutes=minutes, val_every=100,
                               checkpoint_every=100, val_batches=4, occupancy_steps=0, contrast_weight=0.1,
                               contrast_anchors=1, contrast_temperature=1.0,
                               lndf=dataclasses.replace(cpu.lndf, grid_resolution=24))
    net = base.lndf
    r = dataclasses.replace
    return {
        "adaptive24": base,
        "adaptive32": r(base, lndf=r(net, grid_resolution=32)),
        "fixed15_24": r(base, lndf=r(net, extent="fixed", half_extent_m=0.15)),
        "occonly24": r(base, loss="occupancy"),
        "hard24": r(base, loss="hard"),
        "twostage24": r(base, occupancy_steps=150),
        "wide24": r(base, lndf=r(net, c_dim=64, unet_f_maps=32)),
        "temp01_anchors64_24": r(base, contrast_temperature=0.1, contrast_anchors=64),
        "anchors64_24": r(base, contrast_anchors=64),
        "anchors64_w1_24": r(base, contrast_anchors=64, contrast_weight=1.0),
        "ndf": r(base, model="ndf"),
    }


@torch.no_grad()
def rotated_copy_metrics(model, batches: int = 4) -> dict:
    """On validation batches (the two independently rotated copies of one camera cloud): mean
    cosine of the same occupied point in both copies, of random pairs of occupied points, and the
    mean error (mm) of matching each occupied point to its nearest descriptor in the other copy
    (random matching gives ~70 mm on these objects)."""
    sampler = data_sampler(get_config("cpu"), Path("runs/data"), "val", progress=False)
    model.eval()
    same, pairs, errors = [], [], []
    for i in range(batches):
        b = sampler.batch(i)
        out = model(torch.cat([b.cloud, b.cloud_rot]), torch.cat([b.queries, b.queries_rot]))
        n = len(b.cloud)
        for k in range(n):
            occ = b.labels[k] > 0.5
            d, d_rot, q = out.descriptors[k][occ], out.descriptors[n + k][occ], b.queries[k][occ]
            cos = d @ d_rot.T
            same.append(cos.diagonal().mean())
            pairs.append(cos.mean())
            errors.append((q - q[cos.argmax(1)]).norm(dim=-1).mean() * 1000)
    return {"pair_same_cos": float(torch.stack(same).mean()), "pair_random_cos": float(torch.stack(pairs).mean()),
            "pair_nn_err_mm": float(torch.stack(errors).mean())}


@dataclass
class Args:
    """Train pilot variants of the cpu config for a fixed budget each and measure them."""

    variants: tuple[str, ...] = ()
    """Variants to train (names in ``variants()``: adaptive24, adaptive32, fixed15_24, ...)."""
    checkpoints: tuple[Path, ...] = ()
    """Also measure these trained checkpoints (rotated-copy metrics only)."""
    minutes: float = 8.0
    """Training wall time per variant."""
    threads: int = 1
    """Torch threads."""
    out: Path = Path("runs/pilots")
    """Folder of the variants' runs and of ``pilots.jsonl``."""
    eval_objects: int = 3
    """Held-out objects per category for ``evaluate_model``."""


def main(args: Args) -> None:
    torch.set_num_threads(args.threads)
    table = variants(args.minutes)
    unknown = sorted(set(args.variants) - set(table))
    if unknown:
        raise SystemExit(f"unknown variants {unknown}; choose from {', '.join(table)}")
    for name in args.variants:
        cfg = table[name].validate()
        t0 = time.perf_counter()
        summary = train(cfg, args.out / name, data_root=Path("runs/data"), device="cpu", progress=False)
        model = load_model(args.out / name / "model.pt")
        metrics = evaluate_model(model, HealthConfig(objects_per_category=args.eval_objects))
        metrics |= rotated_copy_metrics(model)
        line = {"variant": name, "steps": summary.steps_done, "train_min": round(summary.elapsed_s / 60, 2),
                "threads": args.threads, **{k: round(v, 4) for k, v in metrics.items()},
                "val": summary.final_val, "wall_min": round((time.perf_counter() - t0) / 60, 2)}
        print(json.dumps(line), flush=True)
        with (args.out / "pilots.jsonl").open("a") as f:
            f.write(json.dumps(line) + "\n")
    for path in args.checkpoints:
        metrics = rotated_copy_metrics(load_model(path))
        print(json.dumps({"checkpoint": str(path), **{k: round(v, 4) for k, v in metrics.items()}}), flush=True)


if __name__ == "__main__":
    main(tyro.cli(Args))
