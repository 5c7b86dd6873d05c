"""Training, data and health-metric configs: plain dataclasses (numpy at most, no torch), which
``lndf train`` and ``lndf model eval`` parse directly.

The named presets: ``cpu`` is what trains the shipped checkpoints on this project's 2-core
machines in under an hour (figures in docs/model.md); ``paper`` is the L-NDF reference code's
recipe (128 channels, f_maps 32, batch 6, Adam 1e-4, 600k occupancy-only steps then contrastive
fine-tuning) for a GPU."""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import asdict, dataclass, field
from typing import Annotated, Any, Literal

import numpy as np
import tyro

from lndf.errors import ParameterError
from lndf.model._configs import ELNDFConfig, LNDFConfig, NDFConfig
from lndf.tasks import FIELD_METHODS, TRAIN_CATEGORIES, FieldMethod

__all__ = ["TrainConfig", "DataConfig", "SensorNoise", "HealthConfig", "CONFIG_NAMES", "MODELS", "ModelName",
           "get_config", "config_from_dict", "cross_view_overrides", "TRAIN_SEED_RANGE", "VAL_SEED_RANGE",
           "TEST_SEED_START"]

TRAIN_SEED_RANGE = (0, 900_000)
"""Train-split seeds used for training; the rest of the train split, [900_000, 1_000_000), is
kept for validation."""
VAL_SEED_RANGE = (900_000, 1_000_000)
TEST_SEED_START = 1_000_000
"""Test-split object seeds start here (the train split is [0, 1000000))."""


@dataclass(frozen=True)
class DataConfig:
    """How training samples are generated."""

    objects_per_category: int = 1000
    """Distinct objects per category (mug, bowl, bottle)."""
    views_per_object: int = 1
    """Samples (pose, scale, cloud) per object."""
    split: Literal["train", "val"] = "train"
    """Seed range: "train" ([0, 900000)) or "val" ([900000, 1000000)), both in the train split."""
    first_seed: int = 0
    """Offset of the first object seed inside the split's range."""
    cloud_source: Literal["cameras", "surface"] = "cameras"
    """"cameras" (the four reference cameras, 320x240) or "surface" (uniform surface samples, a
    complete-cloud stand-in for fast tests)."""
    cloud_points: int = 1500
    """Cloud points stored per sample (training draws a subset)."""
    queries_per_class: int = 1000
    """Occupied and free query points stored per sample (each)."""
    scale_range: tuple[float, float] = (0.8, 1.2)
    """Uniform isotropic scale applied to the real-size object."""
    upright_fraction: float = 0.5
    """Fraction of samples seen upright (random yaw, small tilt) rather than in a uniform pose."""
    max_tilt_deg: float = 15.0
    """Tilt of the upright samples."""
    position_jitter_m: float = 0.03
    """Object centre offset from the camera focus, uniform per axis."""
    near_surface_fraction: float = 0.8
    """Share of candidate queries near the surface; the rest are uniform in the padded box."""
    surface_sigmas_m: tuple[float, float] = (0.003, 0.015)
    """Gaussian offsets of the near-surface candidates (half each)."""
    box_padding: float = 0.15
    """Uniform candidates fill the bounding box grown by this fraction of its size per side."""
    shard_size: int = 250
    """Samples per shard file."""
    seed: int = 0
    """Seed of poses, scales, subsets and queries."""
    second_view: bool = False
    """Also store a second camera cloud of the same object seen in another random pose, moved
    back into the first pose's frame (``cloud2``): the cross-view contrastive term's positives."""

    @property
    def num_samples(self) -> int:
        return self.objects_per_category * len(TRAIN_CATEGORIES) * self.views_per_object

    def fingerprint(self) -> str:
        """Short hash naming the shard folder, so different configs never share files."""
        fields = asdict(self)
        if not self.second_view:  # folders written before the field existed keep their names
            del fields["second_view"]
        text = json.dumps(fields, sort_keys=True)
        return hashlib.sha1(text.encode()).hexdigest()[:10]

    def validate(self) -> "DataConfig":
        if self.objects_per_category < 1 or self.views_per_object < 1 or self.shard_size < 1:
            raise ParameterError("objects_per_category, views_per_object and shard_size must be >= 1")
        if self.split not in ("train", "val"):
            raise ParameterError(f"DataConfig.split must be 'train' or 'val', got {self.split!r}")
        lo, hi = TRAIN_SEED_RANGE if self.split == "train" else VAL_SEED_RANGE
        if self.first_seed < 0 or lo + self.first_seed + self.objects_per_category > hi:
            raise ParameterError(f"{self.objects_per_category} objects from offset {self.first_seed} "
                                 f"do not fit the {self.split} seed range [{lo}, {hi})")
        if self.cloud_source not in ("cameras", "surface"):
            raise ParameterError(f"cloud_source must be 'cameras' or 'surface', got {self.cloud_source!r}")
        if not 0 < self.scale_range[0] <= self.scale_range[1]:
            raise ParameterError(f"scale_range must be 0 < low <= high, got {self.scale_range}")
        return self


@dataclass(frozen=True)
class SensorNoise:
    """Scan-like corruption of the observed clouds, drawn afresh for every batch (procedural
    objects seen by perfect ray casting are cleaner than any depth camera). Off by default."""

    sigma_m: float = 0.0
    """Gaussian noise on every point, metres (depth cameras: ~1-3 mm at a metre)."""
    holes: int = 0
    """Regions removed from each cloud, as dark, shiny or grazing patches return nothing; the
    removed points are replaced by copies of kept ones, so a cloud keeps its size."""
    hole_radius_m: float = 0.02
    """Radius of a removed region."""

    @property
    def active(self) -> bool:
        return self.sigma_m > 0 or self.holes > 0

    def validate(self) -> "SensorNoise":
        if self.sigma_m < 0 or self.holes < 0 or self.hole_radius_m <= 0:
            raise ParameterError("sensor noise needs sigma_m >= 0, holes >= 0 and hole_radius_m > 0")
        return self

    def apply(self, clouds: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """``clouds`` (B, P, 3), metres -> corrupted copies. A hole that would leave fewer than a
        quarter of a cloud's points is skipped."""
        out = np.array(clouds, dtype=np.float64)
        B, P, _ = out.shape
        for b in range(B):
            keep = np.ones(P, dtype=bool)
            for _ in range(self.holes):
                centre = out[b, rng.integers(P)]
                trial = keep & (np.linalg.norm(out[b] - centre, axis=1) > self.hole_radius_m)
                if trial.sum() >= P // 4:
                    keep = trial
            if not keep.all():
                index = np.arange(P)
                index[~keep] = rng.choice(np.flatnonzero(keep), int((~keep).sum()))
                out[b] = out[b, index]
        if self.sigma_m > 0:
            out += rng.normal(size=out.shape) * self.sigma_m
        return out


@dataclass(frozen=True)
class HealthConfig:
    """What ``lndf model eval`` measures, on which held-out objects."""

    objects_per_category: int = 6
    """Objects per category (seeds from the split's first seed + first_seed)."""
    first_seed: int = 0
    """Offset of the first object seed inside the split."""
    split: Literal["test", "val"] = "test"
    """"test" (seeds from 1000000) or "val" (train-split seeds from 900000 that training never
    sees: for choosing between models without touching the test split)."""
    cloud_source: Literal["cameras", "surface"] = "cameras"
    """"cameras" (the four reference cameras) or "surface" (complete surface samples)."""
    cloud_points: int = 1000
    """Points of each observed cloud."""
    iou_points: int = 20000
    """Occupancy points per object, uniform in its padded bounding box."""
    se3_points: int = 2000
    """Near-surface points per object for the SE(3) cosine."""
    se3_transforms: int = 2
    """Random rigid transforms per object for the SE(3) cosine."""
    corr_points: int = 300
    """Surface points matched per object for ``corr_err_mm_same``."""
    candidate_points: int = 4000
    """Candidate points a match is chosen among."""
    seed: int = 0
    """Seed of poses, clouds and samples."""

    def validate(self) -> "HealthConfig":
        for name in ("objects_per_category", "cloud_points", "iou_points", "se3_points", "se3_transforms",
                     "corr_points", "candidate_points"):
            if getattr(self, name) < 1:
                raise ParameterError(f"HealthConfig.{name} must be >= 1, got {getattr(self, name)}")
        if self.split not in ("test", "val"):
            raise ParameterError(f"HealthConfig.split must be 'test' or 'val', got {self.split!r}")
        if self.cloud_source not in ("cameras", "surface"):
            raise ParameterError(f"HealthConfig.cloud_source must be 'cameras' or 'surface', got {self.cloud_source!r}")
        if self.first_seed < 0:
            raise ParameterError(f"HealthConfig.first_seed must be >= 0, got {self.first_seed}")
        return self


LOSSES = ("distance", "hard", "occupancy")
MODELS = FIELD_METHODS
ModelName = FieldMethod
"""The networks a config trains: the descriptor methods of ``lndf.tasks``, each its own model kind."""


@dataclass(frozen=True)
class TrainConfig:
    """Everything a training run depends on; stored in every checkpoint."""

    model: Annotated[ModelName, tyro.conf.Suppress] = "lndf"
    """Which network to train (on the command line: the preset's): "lndf" (the paper's), "ndf" (the baseline) or "elndf" (local,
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
    """Points besides the anchor in each contrastive row, occupied ones unless ``contrast_free``
    (the reference: 256)."""
    contrast_free: bool = False
    """The contrastive rows draw their points from all queries, free space near and around the
    object included, instead of the occupied ones only (the reference): a transfer reads the
    descriptors mostly in free space (a gripper's box, a fixture's cylinder), where occupancy
    alone shapes them."""
    target_offset_m: float = 0.002
    sensor_noise: SensorNoise = field(default_factory=SensorNoise)
    """Scan-like noise and holes added to the training clouds at batch time (off by default)."""
    cross_view: bool = False
    """The contrastive copy is a second camera view of the same object (``DataConfig.second_view``)
    instead of a rotated copy of the same view, so positives differ in which points are missing."""
    stretch: float = 1.0
    """Largest factor by which each training object is stretched along its axis and, independently,
    across it, at batch time (log-uniform in [1/stretch, stretch]; 1.0 = off): a mug then takes
    proportions nearer a bowl's or a bottle's, so the context features must tell a handle or a rim
    apart from the body it sits on."""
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
        if self.stretch < 1.0:
            raise ParameterError(f"stretch must be >= 1 (1 = off), got {self.stretch}")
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
            raise ParameterError("cross_view needs training and validation data with a second view: add "
                                 "--data.second-view --val-data.second-view")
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
    # Its two context blocks (a wider, dilated neighbourhood) cut the validation correspondence
    # errors across instances and categories by a fifth in the same 30 minutes. Its contrastive
    # rows also draw free-space queries, where a transfer reads the descriptors (the gripper's
    # box, the fixture's disc): that won the validation Table I, 293 of 480 trials against 262.
    contrast = dict(contrast_weight=1.0, contrast_anchors=64)
    per_model = {"lndf": dict(steps=4000, **contrast), "ndf": {"steps": 1800},
                 "elndf": dict(steps=4000, cross_view=True, contrast_free=True, **contrast)}[model]
    data = DataConfig(objects_per_category=1000, views_per_object=1, second_view=model == "elndf")
    val_data = dataclasses.replace(TrainConfig().val_data, second_view=model == "elndf")
    return TrainConfig(
        model=model,  # type: ignore[arg-type]
        lndf=LNDFConfig(c_dim=32, hidden_dim=32, grid_resolution=24, unet_f_maps=16),
        ndf=NDFConfig(latent_dim=128, hidden_dim=64, decoder_hidden=128, k_neighbours=10),
        elndf=ELNDFConfig(context_blocks=2),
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
        elndf=ELNDFConfig(context_blocks=2),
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
