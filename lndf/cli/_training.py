"""``lndf train`` and ``lndf model eval``."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Union

import tyro

from lndf.tasks import DEFAULT_METHOD, FIELD_METHODS, FieldMethod
from lndf.training import CONFIG_NAMES, HealthConfig, TrainConfig, get_config

PRESET_DESCRIPTIONS = {"cpu": "our CPU recipe (under an hour on 2 cores)", "paper": "the reference recipe (for a GPU)"}
MODEL_DESCRIPTIONS = {"lndf": "L-NDF (the paper's network)", "ndf": "NDF (the baseline)",
                      "elndf": "E-L-NDF (local, metric, SE(3)-invariant)"}


@dataclass
class TrainCommand:
    """Train a descriptor network (L-NDF, the NDF baseline or E-L-NDF); resumable, logs and plots
    under --out. Every field of the preset's config is a flag, e.g. ``lndf train cpu-elndf --out
    runs/e --steps 700 --elndf.channels 64``."""

    config: Annotated[TrainConfig, tyro.conf.arg(name="")]
    out: Path
    """Run folder (checkpoints, train.csv, val.csv, loss.png)."""
    device: str = "auto"
    """"auto" (CUDA if present), "cpu" or "cuda[:N]"."""
    resume: bool = False
    """Continue the run in --out from its last checkpoint (only --steps / --max-minutes may differ)."""
    data_root: Path | None = None
    """Where training shards are generated and cached (default: <out>/../data)."""
    threads: int | None = None
    """CPU threads for torch (default: torch's choice; on a busy machine 1 is often faster)."""

    def run(self) -> int:
        # lazy: the library loads when the command runs, so `lndf --help` stays light
        import json

        import torch

        from lndf.training import train

        cfg = self.config.validate()
        if self.threads:
            torch.set_num_threads(self.threads)
        summary = train(cfg, self.out, resume=self.resume, device=self.device, data_root=self.data_root)
        print(f"trained {summary.steps_done} steps in {summary.elapsed_s / 60:.1f} min -> {summary.out_dir / 'model.pt'}")
        print(json.dumps({"steps": summary.steps_done, **summary.final_val}))
        return 0


TrainPreset = tyro.extras.subcommand_type_from_defaults(
    {f"{name}-{model}": TrainCommand(get_config(name, model), tyro.MISSING)
     for name in CONFIG_NAMES for model in FIELD_METHODS},
    descriptions={f"{name}-{model}": f"{MODEL_DESCRIPTIONS[model]}, {PRESET_DESCRIPTIONS[name]}."
                  for name in CONFIG_NAMES for model in FIELD_METHODS},
    prefix_names=False,
)
"""``lndf train PRESET``: a named config (``cpu`` or ``paper``) for one network, every field a flag."""


@dataclass
class ModelEvalCommand:
    """Descriptor health metrics of a checkpoint on held-out objects (prints a table, then one
    JSON line)."""

    checkpoint: Path | None = None
    """Checkpoint to evaluate (default: the shipped default of --kind)."""
    kind: FieldMethod = DEFAULT_METHOD
    """Which shipped default to use when --checkpoint is not given."""
    health: Annotated[HealthConfig, tyro.conf.arg(name="")] = field(default_factory=HealthConfig)
    device: str = "auto"

    def run(self) -> int:
        # lazy: the library loads when the command runs, so `lndf --help` stays light
        import json

        from lndf.model import load_model
        from lndf.training import evaluate_model, format_metrics, resolve_device

        cfg = self.health.validate()
        device = resolve_device(self.device)
        model = load_model(self.checkpoint, kind=self.kind, device=device)
        metrics = evaluate_model(model, cfg, device=device, progress=True)
        print(format_metrics(metrics))
        print(json.dumps({k: round(v, 5) for k, v in metrics.items()}))
        return 0


@dataclass
class ModelInfoCommand:
    """What a checkpoint holds: network kind and config, training step and time, recorded metrics."""

    checkpoint: Path | None = None
    """Checkpoint to describe (default: the shipped default of --kind)."""
    kind: FieldMethod = DEFAULT_METHOD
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
