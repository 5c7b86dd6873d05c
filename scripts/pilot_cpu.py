"""Short pilot runs that chose the ``cpu`` training config: each variant trains for a fixed
wall-time budget from the cpu config, then ``evaluate_model`` measures it on held-out objects.
Prints one JSON line per variant (metrics, steps, CPU-minutes) and appends it to
``<out>/pilots.jsonl``; docs/model.md records the figures.

    nice -n 10 python scripts/pilot_cpu.py --variants adaptive24 adaptive32 --minutes 8 --threads 1
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import torch

from lndf.model import load_model
from lndf.training.configs import get_config
from lndf.training.metrics import EvalConfig, evaluate_model
from lndf.training.trainer import train


def variants(minutes: float) -> dict:
    base = get_config("cpu", steps=100_000, lr_final_fraction=1.0, max_minutes=minutes, val_every=100,
                      checkpoint_every=100, val_batches=4)
    lndf = base.lndf
    r = dataclasses.replace
    return {
        "adaptive24": r(base, lndf=r(lndf, grid_resolution=24), occupancy_steps=0),
        "adaptive32": r(base, lndf=r(lndf, grid_resolution=32), occupancy_steps=0),
        "fixed15_24": r(base, lndf=r(lndf, grid_resolution=24, extent="fixed", half_extent_m=0.15), occupancy_steps=0),
        "occonly24": r(base, lndf=r(lndf, grid_resolution=24), loss="occupancy"),
        "hard24": r(base, lndf=r(lndf, grid_resolution=24), loss="hard", occupancy_steps=0),
        "twostage24": r(base, lndf=r(lndf, grid_resolution=24), occupancy_steps=150),
        "wide24": r(base, lndf=r(lndf, grid_resolution=24, c_dim=64, unet_f_maps=32), occupancy_steps=0),
        "ndf": r(base, model="ndf"),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variants", nargs="+", required=True)
    ap.add_argument("--minutes", type=float, default=8.0)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--out", type=Path, default=Path("runs/pilots"))
    ap.add_argument("--eval-objects", type=int, default=3)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    table = variants(args.minutes)
    for name in args.variants:
        cfg = table[name].validate()
        t0 = time.perf_counter()
        summary = train(cfg, args.out / name, data_root=Path("runs/data"), device="cpu", progress=False)
        model = load_model(args.out / name / "model.pt")
        metrics = evaluate_model(model, EvalConfig(objects_per_category=args.eval_objects))
        line = {"variant": name, "steps": summary.steps_done, "train_min": round(summary.elapsed_s / 60, 2),
                "threads": args.threads, **{k: round(v, 4) for k, v in metrics.items()},
                "val": summary.final_val, "wall_min": round((time.perf_counter() - t0) / 60, 2)}
        print(json.dumps(line), flush=True)
        with (args.out / "pilots.jsonl").open("a") as f:
            f.write(json.dumps(line) + "\n")


if __name__ == "__main__":
    main()
