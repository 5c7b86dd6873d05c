"""Training configurations. ``cpu`` is what trains the shipped checkpoints on this project's 2-core
machines in under an hour (figures in docs/model.md); ``paper`` is the L-NDF reference code's
recipe (128 channels, f_maps 32, batch 6, Adam 1e-4, 600k occupancy-only steps then contrastive
fine-tuning) for a GPU."""

from __future__ import annotations

import dataclasses
from dataclasses import asdict, dataclass, field
from typing import Any, Literal

from lndf.errors import ParameterError
from lndf.model.elndf_net import ELNDFConfig
from lndf.model.lndf_net import LNDFConfig
from lndf.model.ndf_net import NDFConfig
from lndf.training.data import DataConfig, SensorNoise

__all__ = ["TrainConfig", "CONFIG_NAMES", "MODELS", "ModelName", "get_config", "config_from_dict",
           "cross_view_overrides"]

LOSSES = ("distance", "hard", "occupancy")
MODELS = ("lndf", "ndf", "elndf")
ModelName = Literal["lndf", "ndf", "elndf"]


@dataclass(frozen=True)
class TrainConfig:
    """Everything a training run depends on; stored in every checkpoint."""

    model: ModelName = "lndf"
    """Which network to train: "lndf" (the paper's), "ndf" (the baseline) or "elndf" (local,
    metric, SE(3)-invariant by construction)."""
    lndf: LNDFConfig = field(default_factory=LNDFConfig)
    ndf: NDFConfig = field(default_factory=NDFConfig)
    elndf: ELNDFConfig = field(default_factory=ELNDFConfig)
    data: DataConfig = field(default_factory=DataConfig)
    val_data: DataConfig = field(default_factory=lambda: DataConfig(objects_per_category=20, split="val", seed=1))
    loss: Literal["distance", "hard", "occupancy"] = "distance"
    """"distance" (the method), "hard" (one-hot contrast ablation) or "occupancy" (BCE only).
    The NDF network always trains on occupancy only, as in the reference."""
    steps: int = 6000
    """Optimiser steps in all."""
    occupancy_steps: int = 1000
    """Steps of stage 1 (occupancy only) before the contrastive term is switched on."""
    batch_size: int = 6
    lr: float = 1e-3
    lr_final_fraction: float = 1.0
    """Cosine decay of the learning rate to this fraction at the last step (1.0 = constant)."""
    contrast_weight: float = 0.1
    contrast_temperature: float = 1.0
    """Cosine logits are divided by this; 1.0 is the reference (logits in [-1, 1])."""
    contrast_anchors: int = 1
    """Anchors per sample in the contrastive term, each scored against the same 1 + contrast_others
    points; 1 is the reference."""
    contrast_others: int = 256
    """Occupied points besides the anchor in each contrastive row (the reference: 256)."""
    target_offset_m: float = 0.002
    sensor_noise: SensorNoise = field(default_factory=SensorNoise)
    """Scan-like noise and holes added to the training clouds at batch time (off by default)."""
    cross_view: bool = False
    """The contrastive copy is a second camera view of the same object (``DataConfig.second_view``)
    instead of a rotated copy of the same view, so positives differ in which points are missing."""
    cloud_points: int = 1000
    """Cloud points per training sample."""
    queries_per_class: int = 750
    """Occupied and free queries per training sample (each)."""
    val_every: int = 250
    val_batches: int = 10
    checkpoint_every: int = 250
    seed: int = 0
    max_minutes: float | None = None
    """Stop (with a checkpoint) once training has used this much wall time, resumes included."""

    def validate(self) -> "TrainConfig":
        if self.model not in MODELS:
            raise ParameterError(f"model must be one of {', '.join(MODELS)}, got {self.model!r}")
        if self.loss not in LOSSES:
            raise ParameterError(f"loss must be one of {LOSSES}, got {self.loss!r}")
        for name in ("steps", "batch_size", "cloud_points", "queries_per_class", "val_every",
                     "val_batches", "checkpoint_every"):
            if getattr(self, name) < 1:
                raise ParameterError(f"TrainConfig.{name} must be >= 1, got {getattr(self, name)}")
        if self.occupancy_steps < 0:
            raise ParameterError("occupancy_steps must be >= 0")
        if self.contrast_temperature <= 0:
            raise ParameterError(f"contrast_temperature must be > 0, got {self.contrast_temperature}")
        if not 1 <= self.contrast_anchors <= self.contrast_others + 1:
            raise ParameterError(f"contrast_anchors must be in [1, contrast_others + 1], got {self.contrast_anchors}")
        if self.lr <= 0 or not 0 < self.lr_final_fraction <= 1:
            raise ParameterError("lr must be > 0 and lr_final_fraction in (0, 1]")
        if self.uses_contrast and self.contrast_others + 1 > self.queries_per_class:
            raise ParameterError(f"contrast_others + 1 = {self.contrast_others + 1} exceeds "
                                 f"queries_per_class = {self.queries_per_class}")
        if self.cross_view and not (self.data.second_view and self.val_data.second_view):
            raise ParameterError("cross_view needs data and val_data with second_view=True")
        self.lndf.validate()
        self.ndf.validate()
        self.elndf.validate()
        self.sensor_noise.validate()
        self.data.validate()
        self.val_data.validate()
        return self

    @property
    def uses_contrast(self) -> bool:
        return self.model != "ndf" and self.loss != "occupancy"

    @property
    def model_config(self) -> LNDFConfig | NDFConfig | ELNDFConfig:
        return getattr(self, self.model)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def config_from_dict(d: dict[str, Any]) -> TrainConfig:
    """Inverse of ``TrainConfig.to_dict`` (tuples restored)."""
    d = dict(d)
    nested = {"lndf": LNDFConfig, "ndf": NDFConfig, "elndf": ELNDFConfig, "data": DataConfig,
              "val_data": DataConfig, "sensor_noise": SensorNoise}
    for key, cls in nested.items():
        if key in d:
            sub = dict(d[key])
            for f in dataclasses.fields(cls):
                if isinstance(sub.get(f.name), list):
                    sub[f.name] = tuple(sub[f.name])
            d[key] = cls(**sub)
    return TrainConfig(**d)


def _cpu(model: str) -> TrainConfig:
    # Chosen by the pilots in docs/model.md: a 24^3 grid trains ~3x faster per step than 32^3 on
    # the CPU for a similar voxel size (the adaptive extent), and the occupancy and contrastive
    # terms train jointly from the first step (the contrastive pass already trains occupancy on
    # both copies, so a separate occupancy stage buys no extra samples per CPU-second). A constant
    # learning rate makes every checkpoint of the run a reproducible end point (--steps k).
    # The contrastive term scores 64 anchors per sample instead of the reference's one, at weight
    # 1.0 instead of 0.1: in 10-minute pilots that reached the contrastive loss the one-anchor
    # run had after 132 minutes (docs/model.md). NDF trains on occupancy only, so it keeps the
    # reference's fields. 4000 L-NDF steps took 48 minutes with 2 threads on a quiet 2-core
    # machine (1.2-1.8 steps/s); the validation losses were flat from ~3000 steps on.
    # E-L-NDF takes L-NDF's contrastive term. Its descriptors are rotation-invariant by
    # construction, so a rotated copy would only make them distinct; its copy is a second camera
    # view, which also asks the same point to look the same when other points are missing: in the
    # design study (docs/model.md) that beat the rotated copy on every correspondence metric.
    contrast = dict(contrast_weight=1.0, contrast_anchors=64)
    per_model = {"lndf": dict(steps=4000, **contrast), "ndf": {"steps": 1800},
                 "elndf": dict(steps=4000, cross_view=True, **contrast)}[model]
    data = DataConfig(objects_per_category=1000, views_per_object=1, second_view=model == "elndf")
    val_data = dataclasses.replace(TrainConfig().val_data, second_view=model == "elndf")
    return TrainConfig(
        model=model,  # type: ignore[arg-type]
        lndf=LNDFConfig(c_dim=32, hidden_dim=32, grid_resolution=24, unet_f_maps=16),
        ndf=NDFConfig(latent_dim=128, hidden_dim=64, decoder_hidden=128, k_neighbours=10),
        elndf=ELNDFConfig(),
        data=data,
        val_data=val_data,
        occupancy_steps=0,
        batch_size=8 if model == "ndf" else 6,
        lr=1e-3,
        lr_final_fraction=1.0,
        val_every=100,
        val_batches=4,
        checkpoint_every=100,
        **per_model,
    )


def _paper(model: str) -> TrainConfig:
    return TrainConfig(
        model=model,  # type: ignore[arg-type]
        lndf=LNDFConfig(),
        ndf=NDFConfig(),
        data=DataConfig(objects_per_category=3000, views_per_object=4),
        steps=660_000,
        occupancy_steps=600_000,
        batch_size=16 if model == "ndf" else 6,
        lr=1e-4,
        lr_final_fraction=1.0,
        val_every=1000,
        checkpoint_every=1000,
    )


_FACTORIES = {"cpu": _cpu, "paper": _paper}
CONFIG_NAMES = tuple(_FACTORIES)


def cross_view_overrides(cfg: TrainConfig, on: bool = True) -> dict[str, Any]:
    """The fields that switch ``cfg``'s contrastive copy to a second camera view (or back)."""
    return {"cross_view": on, "data": dataclasses.replace(cfg.data, second_view=on),
            "val_data": dataclasses.replace(cfg.val_data, second_view=on)}


def get_config(name: str, model: str = "lndf", **overrides: Any) -> TrainConfig:
    """Named config ``name`` ("cpu" or "paper") for ``model``, with top-level field overrides."""
    if name not in _FACTORIES:
        raise ParameterError(f"unknown config {name!r}; choose one of {', '.join(CONFIG_NAMES)}")
    if model not in MODELS:
        raise ParameterError(f"model must be one of {', '.join(MODELS)}, got {model!r}")
    cfg = _FACTORIES[name](model)
    return dataclasses.replace(cfg, **overrides).validate()
