"""Building a ``Transferer`` the way every job does (``lndf eval``, ``lndf transfer``,
``lndf dataset generate``, the studio): a task's demos (the shipped ones by default), the
method's network (the shipped checkpoint by default) and single-threaded torch."""

from __future__ import annotations

import io
import os
from collections.abc import Sequence
from pathlib import Path

import torch

from lndf import _cpu
from lndf.dataset import export_demos, load_demos
from lndf.dataset._shipped import shipped_demo_dir
from lndf.demos._generate import generate_oracle_demos
from lndf.model import build_model, load_model
from lndf.tasks import FIELD_METHODS
from lndf.transfer._clearance import ClearanceConfig
from lndf.transfer._optimizer import PoseOptimizerConfig
from lndf.transfer._transfer import Transferer

__all__ = ["WORKER_TORCH_THREADS", "load_task_demos", "make_transferer", "model_from_bytes"]


def _default_demo_dir(task: str) -> Path:
    """The cached default demos. Pinned runs keep their own copy: demos generated with numpy's
    AVX-512 loops differ (one mug demo of ten is placed differently on an AVX-512 Xeon), so an
    unpinned cache would give a pinned run other records than another machine's."""
    root = os.environ.get("LNDF_CACHE_DIR") or os.path.join(os.path.expanduser("~"), ".cache", "lndf")
    suffix = "" if _cpu.state().mode == "off" else "-avx2"
    return Path(root) / "demos" / f"{task}-oracle-seed0-n10{suffix}"


def load_task_demos(task: str, demos: Path | None = None) -> list:
    """Demos from a LeRobot dataset; by default the task's 10 oracle demos (seed 0): the dataset
    shipped in the repository's ``datasets/`` (``lndf demos ship`` regenerates it), or, where
    there is none (an installed package), generated once into the cache as a dataset."""
    if demos is not None:
        return load_demos(demos)
    shipped = shipped_demo_dir(task)
    if shipped is not None:
        return load_demos(shipped)
    folder = _default_demo_dir(task)
    if not (folder / "meta" / "info.json").is_file():
        print(f"generating the default oracle demos for {task} into {folder} (once)")
        export_demos(generate_oracle_demos(task, 10, 0), folder, repo_id=f"local/{task}_oracle", overwrite=True)
    return load_demos(folder)


WORKER_TORCH_THREADS = 1
"""torch threads per worker process; part of a column's CPU code path."""


def make_transferer(task: str, method: str, demos: str | Path | Sequence | None = None,
                    checkpoint: str | Path | bytes | None = None, seed: int = 0, clearance: bool = False,
                    optimizer: Sequence[str] = ()):
    """A ``Transferer`` for ``task`` with its demos encoded (default demos and checkpoint
    unless given; ``demos`` may be the loaded demos and ``checkpoint`` the file's bytes, as a
    Ray worker gets them from the object store), collision clearance on or off, ``optimizer``
    settings of the field methods' optimiser as FIELD=VALUE (``PoseOptimizerConfig.parse_overrides``),
    single-threaded torch (one per worker process; Geom's Open3D threads are
    ``GeomConfig.threads``, also one)."""
    torch.set_num_threads(WORKER_TORCH_THREADS)
    model = None
    if method in FIELD_METHODS:
        model = model_from_bytes(checkpoint) if isinstance(checkpoint, bytes) else load_model(checkpoint, kind=method)
    if not isinstance(demos, (list, tuple)):
        demos = load_task_demos(task, None if demos is None else Path(demos))
    return Transferer(task, demos, method, model, seed=seed, clearance=ClearanceConfig(enabled=clearance),
                      optimizer_overrides=PoseOptimizerConfig.parse_overrides(optimizer))


def model_from_bytes(data: bytes):
    """The network of a checkpoint file's bytes (checked by ``read_checkpoint`` on the driver)."""
    payload = torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
    model = build_model(payload["model_kind"], payload["model_config"])
    model.load_state_dict(payload["state_dict"])
    return model.eval()
