"""``lndf train`` and ``lndf model eval``."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal, Union

import tyro

from lndf.tasks import FieldMethod


@dataclass
class TrainCommand:
    """Train a descriptor network (L-NDF, the NDF baseline or E-L-NDF); resumable, logs and plots
    under --out."""

    out: Path
    """Run folder (checkpoints, train.csv, val.csv, loss.png)."""
    config: Literal["cpu", "paper"] = "cpu"
    """Named configuration: "cpu" (under an hour on 2 cores) or "paper" (the reference recipe)."""
    model: FieldMethod = "lndf"
    """Network to train: lndf (the paper's), ndf (baseline) or elndf (SE(3)-invariant, metric)."""
    steps: int | None = None
    """Override the config's total optimiser steps."""
    loss: Literal["distance", "hard", "occupancy"] | None = None
    """Override the loss: distance contrast (the method), hard contrast, or occupancy only."""
    contrast_weight: float | None = None
    """Override the contrastive term's weight (cpu: 1.0; the reference: 0.1)."""
    contrast_anchors: int | None = None
    """Override the anchors per sample in the contrastive term (cpu: 64; the reference: 1)."""
    contrast_temperature: float | None = None
    """Override the temperature of the cosine logits (1.0 = the reference, none)."""
    cross_view: bool | None = None
    """Contrast two camera views of each object instead of two rotated copies of one view (the
    training data then stores a second view per sample)."""
    max_minutes: float | None = None
    """Stop after this much training time (resumes included); default: the config's."""
    seed: int | None = None
    """Override the seed."""
    device: str = "auto"
    """"auto" (CUDA if present), "cpu" or "cuda[:N]"."""
    resume: bool = False
    """Continue the run in --out from its last checkpoint."""
    data_root: Path | None = None
    """Where training shards are generated and cached (default: <out>/../data)."""
    threads: int | None = None
    """CPU threads for torch (default: torch's choice)."""

    def run(self) -> int:
        # lazy: the library loads when the command runs, so `lndf --help` stays light
        import json

        import torch

        from lndf.training.configs import cross_view_overrides, get_config
        from lndf.training.trainer import train

        if self.threads:
            torch.set_num_threads(self.threads)
        names = ("steps", "loss", "seed", "max_minutes", "contrast_weight", "contrast_anchors", "contrast_temperature")
        overrides = {k: getattr(self, k) for k in names if getattr(self, k) is not None}
        if self.cross_view is not None:
            overrides |= cross_view_overrides(get_config(self.config, self.model), self.cross_view)
        cfg = get_config(self.config, self.model, **overrides)
        summary = train(cfg, self.out, resume=self.resume, device=self.device, data_root=self.data_root)
        print(f"trained {summary.steps_done} steps in {summary.elapsed_s / 60:.1f} min -> {summary.out_dir / 'model.pt'}")
        print(json.dumps({"steps": summary.steps_done, **summary.final_val}))
        return 0


@dataclass
class ModelEvalCommand:
    """Descriptor health metrics of a checkpoint on held-out objects (prints a table, then one
    JSON line)."""

    checkpoint: Path | None = None
    """Checkpoint to evaluate (default: the shipped default of --kind)."""
    kind: FieldMethod = "lndf"
    """Which shipped default to use when --checkpoint is not given."""
    objects_per_category: int = 6
    """Held-out objects per category."""
    split: Literal["test", "val"] = "test"
    """Objects from the test split, or "val" (seeds training never sees, to choose models on)."""
    cloud_source: Literal["cameras", "surface"] = "cameras"
    """Observed clouds: the four reference cameras, or complete surface samples."""
    seed: int = 0
    device: str = "auto"

    def run(self) -> int:
        # lazy: the library loads when the command runs, so `lndf --help` stays light
        import json

        from lndf.model import load_model
        from lndf.training.metrics import HealthConfig, evaluate_model, format_metrics
        from lndf.training.trainer import resolve_device

        device = resolve_device(self.device)
        model = load_model(self.checkpoint, kind=self.kind, device=device)
        cfg = HealthConfig(objects_per_category=self.objects_per_category, cloud_source=self.cloud_source, seed=self.seed,
                         split=self.split)
        metrics = evaluate_model(model, cfg, device=device, progress=True)
        print(format_metrics(metrics))
        print(json.dumps({k: round(v, 5) for k, v in metrics.items()}))
        return 0


@dataclass
class ModelInfoCommand:
    """What a checkpoint holds: network kind and config, training step and time, recorded metrics."""

    checkpoint: Path | None = None
    """Checkpoint to describe (default: the shipped default of --kind)."""
    kind: FieldMethod = "lndf"
    """Which shipped default to use when --checkpoint is not given."""

    def run(self) -> int:
        # lazy: the library loads when the command runs, so `lndf --help` stays light
        import json

        from lndf.model import default_checkpoint_path, read_checkpoint

        path = self.checkpoint or default_checkpoint_path(self.kind)
        payload = read_checkpoint(path)
        n_params = sum(v.numel() for v in payload["state_dict"].values())
        info = {"path": str(path), "format_version": payload["format_version"], "model_kind": payload["model_kind"],
                "parameters": n_params, "model_config": payload["model_config"],
                **{k: payload[k] for k in ("step", "elapsed_s", "metrics") if k in payload}}
        print(json.dumps(info, indent=2))
        return 0


ModelCommand = Union[
    Annotated[ModelEvalCommand, tyro.conf.subcommand("eval", description="Descriptor health metrics of a checkpoint.")],
    Annotated[ModelInfoCommand, tyro.conf.subcommand("info", description="Describe a checkpoint.")],
]
