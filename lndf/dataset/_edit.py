"""Edits through lerobot's own tools that keep the lndf side table."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from lndf.dataset import _lerobot, _layout as layout
from lndf.dataset._export import move_into_place, new_output_folder
from lndf.dataset._load import attach_side_table
from lndf.dataset._side_table import repo_id_of

__all__ = ["delete_episodes"]


def delete_episodes(dataset_dir: str | os.PathLike, episode_indices: list[int], out_dir: str | os.PathLike) -> Path:
    """A copy of the dataset without ``episode_indices`` at ``out_dir`` (which must not exist):
    lerobot's ``delete_episodes`` (what ``lerobot-edit-dataset`` runs), then the side table
    carried over; written through a temporary folder."""
    src, out = Path(dataset_dir), Path(out_dir)
    layout.check_lndf_features(src, layout.read_info(src))
    tmp = new_output_folder(out)
    try:
        _lerobot.delete_episodes(src, repo_id_of(src), sorted({int(i) for i in episode_indices}), tmp)
        attach_side_table(tmp, [src])
        move_into_place(tmp, out, overwrite=False)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out
