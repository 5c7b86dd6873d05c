"""Publish a dataset folder to the Hugging Face Hub and download one back.

The Hub address comes from ``HF_ENDPOINT`` and the token from ``HF_TOKEN`` (or ``hf auth
login``); both are read by huggingface_hub when it is first imported. A push only reads the
folder: a missing token, a refused push or an unreachable Hub raise ``HubError`` and leave it
as it was.
"""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

from lndf.dataset import _lerobot, _layout as layout
from lndf.dataset._card import card_description
from lndf.dataset._errors import DatasetError, HubError
from lndf.dataset._export import move_into_place, new_output_folder
from lndf.dataset._layout import check_repo_id
from lndf.dataset._load import dataset_info
from lndf.dataset._side_table import side_rows_for

__all__ = ["push_dataset", "download_dataset"]


def push_dataset(dataset_dir: str | os.PathLike, repo_id: str, *, private: bool = False, branch: str | None = None,
                 license: str = "apache-2.0") -> str:
    """Upload ``dataset_dir`` to the dataset repo ``repo_id`` (created if needed) on ``branch``
    (default: main) and tag it ``v3.0``; returns the repo's URL."""
    folder = Path(dataset_dir)
    check_repo_id(repo_id)
    if branch is not None and not re.match(r"^[A-Za-z0-9][A-Za-z0-9._/-]{0,99}$", branch):
        raise DatasetError(f"branch {branch!r} is not a valid branch name")
    layout.read_info(folder)
    summary = dataset_info(folder)
    if _lerobot.hub_token() is None:
        raise HubError(f"push {repo_id}: no Hugging Face token; set HF_TOKEN (a token with write access) or run "
                       "'hf auth login'")
    _lerobot.whoami(repo_id)
    tags = ["lndf", "simulation", "mujoco"]
    description = ""
    if summary["lndf"]:
        tags += sorted(summary["task_names"])

        rows = side_rows_for(folder)
        description = card_description({
            "episodes": len(rows), "frames": summary["frames"], "fps": summary["fps"],
            "tasks": [r["task"] for r in rows], "object_classes": [r["object_class"] for r in rows],
            "success": [r["success"] for r in rows], "cameras": summary["cameras"],
            "depth": any(k.startswith(layout.DEPTH_PREFIX) for k in summary["features"])})
    _lerobot.push(folder, repo_id, branch=branch, private=private, tags=tags, license=license,
                  description=description)
    return f"{_lerobot.hub_endpoint()}/datasets/{repo_id}"


def download_dataset(repo_id: str, out_dir: str | os.PathLike, *, revision: str | None = None) -> Path:
    """Download the dataset repo into ``out_dir`` (which must not exist), through a temporary
    folder, so a failed download leaves nothing behind."""
    check_repo_id(repo_id)
    out = Path(out_dir)
    tmp = new_output_folder(out)
    try:
        _lerobot.download(repo_id, tmp, revision)
        shutil.rmtree(tmp / ".cache", ignore_errors=True)
        layout.read_info(tmp)
        move_into_place(tmp, out, overwrite=False)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out
