"""Turn a training run into a shipped default checkpoint and its figures. Reproduces
``lndf/assets/checkpoints/<kind>_default.{pt,json}``, whose metrics docs/model.md, "The default
checkpoints", shows; ``scripts/train_default.sh`` runs it after training.

    .venv/bin/python scripts/ship_checkpoint.py runs/default_lndf --eval-objects 6

Evaluates the run's weights on held-out objects, then writes ``<kind>_default.pt`` (weights +
model and training configs + measured metrics + provenance, no optimiser state) and
``<kind>_default.json`` (the figures).
"""

from __future__ import annotations

import lndf  # noqa: F401, I001  first: pins the CPU code paths before numpy and torch load
import json
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import torch
import tyro

from lndf.model import default_checkpoint_path, read_checkpoint, save_checkpoint
from lndf.model import build_model
from lndf.training import HealthConfig, evaluate_model

MAX_BYTES = 20 * 1024 * 1024


@dataclass
class Args:
    """Evaluate a training run's weights and write them as the shipped default checkpoint."""

    run: tyro.conf.Positional[Path]
    """Run folder holding model.pt (or checkpoints/last.pt)."""
    eval_objects: int = 6
    """Test objects per category (0: skip the evaluation)."""
    threads: int | None = None
    """Torch threads (default: torch's own choice)."""


def main(args: Args) -> None:
    if args.threads:
        torch.set_num_threads(args.threads)
    src = args.run / "model.pt"
    if not src.exists():
        src = args.run / "checkpoints" / "last.pt"
    payload = read_checkpoint(src)
    model = build_model(payload["model_kind"], payload["model_config"])
    model.load_state_dict(payload["state_dict"])
    metrics = {}
    if args.eval_objects > 0:
        metrics = evaluate_model(model, HealthConfig(objects_per_category=args.eval_objects), progress=True)
    provenance = {"run": str(args.run), "source": src.name, "step": int(payload["step"]),
                  "train_minutes": round(float(payload["elapsed_s"]) / 60, 1),
                  "eval_objects_per_category": args.eval_objects,
                  "reproduce": f"MODELS={payload['model_kind']} {payload['model_kind'].upper()}_STEPS={int(payload['step']) + 1} "
                               "scripts/train_default.sh (docs/model.md names the thread count)"}
    dest = default_checkpoint_path(payload["model_kind"])
    save_checkpoint(dest, model, train_config=payload["train_config"], step=payload["step"],
                    elapsed_s=payload["elapsed_s"], metrics=metrics, provenance=provenance)
    if dest.stat().st_size > MAX_BYTES:
        raise SystemExit(f"{dest} is {dest.stat().st_size / 1e6:.1f} MB, over the 20 MB limit")
    report = {"checkpoint": dest.name, **provenance, "metrics": {k: round(v, 4) for k, v in metrics.items()}}
    fd, tmp = tempfile.mkstemp(dir=dest.parent, suffix=".json")
    with os.fdopen(fd, "w") as f:
        json.dump(report, f, indent=2)
    os.chmod(tmp, 0o644)
    os.replace(tmp, dest.with_suffix(".json"))
    print(json.dumps(report))


if __name__ == "__main__":
    main(tyro.cli(Args))
