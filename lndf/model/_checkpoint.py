"""Checkpoints: the weights together with the model config, the training config and a format
version, so a file alone rebuilds the network. The shipped defaults live in
``lndf/assets/checkpoints`` and are what :func:`load_model` returns when no path is given."""

from __future__ import annotations

import os
import tempfile
from dataclasses import asdict, fields
from pathlib import Path
from typing import Any

import torch
from torch import nn

from lndf.errors import LndfError
from lndf.model._configs import ELNDFConfig, LNDFConfig, NDFConfig
from lndf.model._elndf_net import ELNDFNet
from lndf.model._lndf_net import LNDFNet
from lndf.model._ndf_net import NDFNet
from lndf.tasks import DEFAULT_METHOD, FIELD_METHODS

__all__ = [
    "CHECKPOINT_FORMAT",
    "CHECKPOINT_FORMAT_VERSION",
    "MODEL_KINDS",
    "CheckpointError",
    "build_model",
    "default_checkpoint_path",
    "save_checkpoint",
    "read_checkpoint",
    "load_model",
]

CHECKPOINT_FORMAT = "lndf-studio-checkpoint"
CHECKPOINT_FORMAT_VERSION = 1
MODEL_KINDS = FIELD_METHODS
_CONFIGS = {"lndf": (LNDFConfig, LNDFNet), "ndf": (NDFConfig, NDFNet), "elndf": (ELNDFConfig, ELNDFNet)}
_ASSETS = Path(__file__).resolve().parent.parent / "assets" / "checkpoints"


class CheckpointError(LndfError):
    """A checkpoint file that is missing, unreadable or of an unknown format."""


def build_model(kind: str, config: dict[str, Any] | LNDFConfig | NDFConfig | ELNDFConfig | None = None
                ) -> nn.Module:
    """A fresh network of ``kind`` (one of ``MODEL_KINDS``) from a config object or its dict."""
    if kind not in _CONFIGS:
        raise CheckpointError(f"unknown model kind {kind!r}; choose one of {', '.join(MODEL_KINDS)}")
    config_cls, net_cls = _CONFIGS[kind]
    if config is None or isinstance(config, config_cls):
        return net_cls(config)
    if not isinstance(config, dict):
        raise CheckpointError(f"a {kind} model needs a {config_cls.__name__}, got {type(config).__name__}")
    known = {f.name for f in fields(config_cls)}
    unknown = sorted(set(config) - known)
    if unknown:
        raise CheckpointError(f"{kind} model config has unknown fields {unknown}; "
                              "the checkpoint was written by a newer version of lndf-studio")
    return net_cls(config_cls(**config))


def default_checkpoint_path(kind: str = DEFAULT_METHOD) -> Path:
    """Path of the shipped default checkpoint for ``kind``."""
    if kind not in MODEL_KINDS:
        raise CheckpointError(f"unknown model kind {kind!r}; choose one of {', '.join(MODEL_KINDS)}")
    return _ASSETS / f"{kind}_default.pt"


def save_checkpoint(path: str | os.PathLike, model: nn.Module, **extra: Any) -> Path:
    """Write ``model`` (and any ``extra`` entries: step, train config, optimizer state,
    metrics) to ``path`` atomically (temp file + rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "format": CHECKPOINT_FORMAT,
        "format_version": CHECKPOINT_FORMAT_VERSION,
        "model_kind": model.kind,
        "model_config": asdict(model.config),
        "state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items()},
        **extra,
    }
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        torch.save(payload, tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def read_checkpoint(path: str | os.PathLike) -> dict[str, Any]:
    """Load and validate a checkpoint dict (tensors on the CPU)."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {path} does not exist; train one with `lndf train` "
                              "or omit the path to use the shipped default")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises several unrelated types for corrupt files
        raise CheckpointError(f"checkpoint {path} could not be read ({exc})") from exc
    if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(f"{path} is not an lndf-studio checkpoint")
    version = payload.get("format_version")
    if version != CHECKPOINT_FORMAT_VERSION:
        raise CheckpointError(f"{path} has checkpoint format version {version}; this lndf-studio "
                              f"reads version {CHECKPOINT_FORMAT_VERSION}")
    return payload


def load_model(path: str | os.PathLike | None = None, *, kind: str = DEFAULT_METHOD,
               device: str | torch.device = "cpu") -> nn.Module:
    """The network stored at ``path`` (default: the shipped checkpoint of ``kind``), in eval
    mode on ``device``."""
    if path is None:
        path = default_checkpoint_path(kind)
    payload = read_checkpoint(path)
    model = build_model(payload["model_kind"], payload["model_config"])
    model.load_state_dict(payload["state_dict"])
    return model.to(device).eval()
