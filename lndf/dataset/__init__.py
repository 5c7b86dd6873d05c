"""LeRobot v3.0 datasets of lndf demos: export, load, inspect, publish.

Public API::

    export_demos(demos, out_dir, *, repo_id, fps=None, cameras=(), image_size=(320, 240),
                 video_codec="h264", depth=False, rotation="quat", license="apache-2.0",
                 overwrite=False, progress=True) -> Path
    append_demos(dataset_dir, demos, *, progress=True) -> Path
    load_demos(dataset_dir, episodes=None) -> list[Demo]
    dataset_info(dataset_dir) -> dict
    attach_side_table(dataset_dir, sources) -> int
    object_mesh_path(dataset_dir, episode_index) -> Path
    delete_episodes(dataset_dir, episode_indices, out_dir) -> Path
    push_dataset(dataset_dir, repo_id, *, private=False, branch=None, license="apache-2.0") -> str
    download_dataset(repo_id, out_dir, *, revision=None) -> Path

Every call into lerobot / huggingface_hub lives in ``lndf.dataset._lerobot``; what goes where
on disk is described in ``lndf.dataset.layout``.
"""

from lndf.dataset.edit import delete_episodes
from lndf.dataset.errors import (
    DatasetError,
    DatasetVersionError,
    FeatureMismatchError,
    HubError,
    NotADatasetError,
    SideTableError,
)
from lndf.dataset.export import append_demos, export_demos
from lndf.dataset.hub import download_dataset, push_dataset
from lndf.dataset.load import (
    attach_side_table,
    dataset_info,
    load_demos,
    object_mesh_path,
)

__all__ = [
    "export_demos",
    "append_demos",
    "load_demos",
    "dataset_info",
    "attach_side_table",
    "object_mesh_path",
    "delete_episodes",
    "push_dataset",
    "download_dataset",
    "DatasetError",
    "NotADatasetError",
    "DatasetVersionError",
    "FeatureMismatchError",
    "SideTableError",
    "HubError",
]
