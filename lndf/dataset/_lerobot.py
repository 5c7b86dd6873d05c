"""The one adapter over lerobot (0.6.x) and huggingface_hub: every call into them lives here.

lerobot's internals churn between releases; the rest of ``lndf.dataset`` speaks numpy arrays,
paths and plain dicts, and this module turns them into ``LeRobotDataset`` calls. lerobot is
imported inside the functions that need it (it brings torch, torchvision and datasets: seconds
to import), so what needs none of it (the episode index, the Hub token and endpoint checks)
stays cheap.

Two lerobot pitfalls are handled here: ``finalize()`` is always called (without it the parquet
footers are missing and data is silently lost), and a video codec is always named (``"auto"``
picks the NVIDIA encoder and fails on CPU machines).
"""

from __future__ import annotations

import contextlib
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from lndf.dataset._errors import DatasetError, HubError

if TYPE_CHECKING:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

__all__ = ["codebase_version", "VIDEO_CODECS", "writer", "appender", "write_episode", "open_dataset", "read_columns",
           "episode_video_frames", "episode_index", "push", "download", "delete_episodes", "hub_endpoint", "hub_token", "whoami"]

VIDEO_CODECS = ("h264", "hevc", "libsvtav1")
"""Software encoders in PyAV's bundled FFmpeg (never "auto": it picks a GPU encoder)."""
VIDEO_BACKEND = "pyav"
"""Decoder: PyAV's bundled FFmpeg works everywhere; torchcodec needs system FFmpeg libraries and,
when they are missing, prints a long traceback before falling back to PyAV anyway."""


def codebase_version() -> str:
    # lazy: lerobot and the Hub client take seconds to import (see the module docstring)
    from lerobot.datasets.dataset_metadata import CODEBASE_VERSION

    return CODEBASE_VERSION


@contextlib.contextmanager
def _quiet_datasets() -> Iterator[None]:
    """Hide the ``datasets`` library's per-call "Map" progress bars (ours show the real progress)."""
    # lazy: lerobot and the Hub client take seconds to import (see the module docstring)
    from datasets.utils import logging as ds_logging

    was = ds_logging.is_progress_bar_enabled()
    ds_logging.disable_progress_bar()
    try:
        yield
    finally:
        if was:
            ds_logging.enable_progress_bar()


@contextlib.contextmanager
def _quiet_ffmpeg() -> Iterator[None]:
    """FFmpeg's encoder statistics (libx264 prints a dozen lines per video) only at error level.

    lerobot's encoders hand logging back to FFmpeg's own callback after each video
    (``restore_default_callback``), which prints everything to the terminal; that hand-back
    is held off while we write."""
    # lazy: lerobot and the Hub client take seconds to import (see the module docstring)
    import av.logging

    previous = av.logging.get_level()
    restore = av.logging.restore_default_callback
    av.logging.set_level(av.logging.ERROR)
    av.logging.restore_default_callback = lambda: None
    try:
        yield
    finally:
        av.logging.restore_default_callback = restore
        av.logging.set_level(previous)


@contextlib.contextmanager
def _no_image_embedding(features: dict) -> Iterator[None]:
    """Skip lerobot's per-row ``embed_images`` pass when no feature is an ``image``.

    lerobot 0.6's ``DatasetWriter`` runs ``datasets.Dataset.map(embed_table_storage)`` row by row
    on every saved episode, about 5 ms per frame, whatever the features. It only changes
    ``image`` columns (videos are separate files), so without them it returns its input
    unchanged; skipping it is what makes exports reach hundreds of frames per second.
    """
    # lazy: lerobot and the Hub client take seconds to import (see the module docstring)
    from lerobot.datasets import dataset_writer

    if any(f["dtype"] == "image" for f in features.values()) or not hasattr(dataset_writer, "embed_images"):
        yield
        return
    original = dataset_writer.embed_images
    dataset_writer.embed_images = lambda dataset: dataset
    try:
        yield
    finally:
        dataset_writer.embed_images = original


def episode_index(local_dir: Path):
    """lerobot's ``load_episodes``: the episode table of ``meta/episodes`` without its stats
    columns, as a ``datasets.Dataset`` — read with pyarrow. lerobot 0.6 reads all of it through
    ``Dataset.from_parquet``, which writes an Arrow copy into the ``datasets`` cache and checks
    each of the hundreds of stats columns for decoding, to drop them after: 1-2 s on every open
    and append, most of a studio Record. The same rows, columns and features (tested)."""
    # lazy: lerobot and the Hub client take seconds to import (see the module docstring)
    import pyarrow as pa
    import pyarrow.parquet as pq

    import datasets

    paths = sorted((Path(local_dir) / "meta" / "episodes").glob("*/*.parquet"))
    if not paths:
        raise FileNotFoundError(f"Provided directory does not contain any parquet file: {Path(local_dir) / 'meta' / 'episodes'}")
    columns = [name for name in pq.read_schema(paths[0]).names if not name.startswith("stats/")]
    return datasets.Dataset(pa.concat_tables([pq.read_table(path, columns=columns) for path in paths]))


@contextlib.contextmanager
def _fast_episode_index() -> Iterator[None]:
    """lerobot's metadata reads its episode table with ``episode_index`` while the block runs."""
    # lazy: lerobot and the Hub client take seconds to import (see the module docstring)
    from lerobot.datasets import dataset_metadata

    if not hasattr(dataset_metadata, "load_episodes"):
        yield
        return
    original = dataset_metadata.load_episodes
    dataset_metadata.load_episodes = episode_index
    try:
        yield
    finally:
        dataset_metadata.load_episodes = original


def _encoders(features: dict, video_codec: str | None):
    # lazy: lerobot and the Hub client take seconds to import (see the module docstring)
    from lerobot.configs.video import DepthEncoderConfig, RGBEncoderConfig

    rgb = depth = None
    if video_codec is not None:
        if video_codec not in VIDEO_CODECS:
            raise DatasetError(f"video codec {video_codec!r} is not supported; choose one of {', '.join(VIDEO_CODECS)}")
        try:
            rgb = RGBEncoderConfig(vcodec=video_codec)
        except ValueError as exc:
            raise DatasetError(f"video codec {video_codec!r} is unavailable in this FFmpeg build ({exc}); "
                               f"choose another of {', '.join(VIDEO_CODECS)}") from exc
    if any((f.get("info") or {}).get("is_depth_map") for f in features.values()):
        # lerobot's depth default (12-bit log quantisation, lossless HEVC), x265's banner muted.
        depth = DepthEncoderConfig(extra_options={"x265-params": "lossless=1:log-level=error"})
    return rgb, depth


def _streaming(features: dict) -> dict:
    """Writer options for datasets with video: frames go straight to the encoder threads
    (lerobot's streaming encoding) instead of being staged as PNG files and encoded when the
    episode is saved — no PNG round trip, and encoding overlaps rendering."""
    if not any(f["dtype"] == "video" for f in features.values()):
        return {}
    return {"streaming_encoding": True, "encoder_queue_maxsize": 256}


@contextlib.contextmanager
def _writing(ds: LeRobotDataset, root: Path, features: dict) -> Iterator[LeRobotDataset]:
    try:
        with _quiet_datasets(), _quiet_ffmpeg(), _no_image_embedding(features), _fast_episode_index():
            try:
                yield ds
            finally:
                ds.finalize()
    finally:
        staging = Path(root) / "images"
        if staging.is_dir() and not any(p.is_file() for p in staging.rglob("*")):
            shutil.rmtree(staging)


@contextlib.contextmanager
def writer(root: Path, repo_id: str, fps: int, features: dict, *, robot_type: str, video_codec: str | None
           ) -> Iterator[LeRobotDataset]:
    """A new dataset at ``root`` (which must not exist) that is finalized however the block ends."""
    # lazy: lerobot and the Hub client take seconds to import (see the module docstring)
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    rgb, depth = _encoders(features, video_codec)
    ds = LeRobotDataset.create(repo_id, int(fps), features, root=root, robot_type=robot_type,
                               use_videos=video_codec is not None, rgb_encoder=rgb, depth_encoder=depth,
                               video_backend=VIDEO_BACKEND, **_streaming(features))
    with _writing(ds, root, features):
        yield ds


@contextlib.contextmanager
def appender(root: Path, repo_id: str, features: dict, *, video_codec: str | None) -> Iterator[LeRobotDataset]:
    """``LeRobotDataset.resume`` on the local dataset at ``root``, finalized however the block ends."""
    # lazy: lerobot and the Hub client take seconds to import (see the module docstring)
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    rgb, depth = _encoders(features, video_codec)
    with _quiet_datasets(), _fast_episode_index():
        ds = LeRobotDataset.resume(repo_id, root=root, rgb_encoder=rgb, depth_encoder=depth,
                                   video_backend=VIDEO_BACKEND, **_streaming(features))
    with _writing(ds, root, features):
        yield ds


def write_episode(ds: LeRobotDataset, columns: dict[str, np.ndarray], task: str) -> None:
    """Append one episode: ``columns`` maps feature name -> (F, ...) array (images (F, H, W, 3) uint8)."""
    n = len(next(iter(columns.values())))
    try:
        for i in range(n):
            frame = {k: v[i] for k, v in columns.items()}
            frame["task"] = task
            ds.add_frame(frame)
        # Serial encoding: lerobot's parallel path forks a process pool from this (multi-threaded)
        # process, which can deadlock, and buys nothing on a 2-core machine.
        ds.save_episode(parallel_encoding=False)
    except ValueError as exc:
        ds.clear_episode_buffer()
        raise DatasetError(f"lerobot rejected an episode: {exc}") from exc


def open_dataset(root: Path, repo_id: str, episodes: list[int] | None = None) -> LeRobotDataset:
    """Read-only ``LeRobotDataset`` of a local folder (callers check the folder first: lerobot
    falls back to downloading from the Hub when local files are missing)."""
    # lazy: lerobot and the Hub client take seconds to import (see the module docstring)
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    with _quiet_datasets(), _fast_episode_index():
        return LeRobotDataset(repo_id, root=root, episodes=episodes, video_backend=VIDEO_BACKEND)


def read_columns(ds: LeRobotDataset, keys: list[str]) -> dict[str, np.ndarray]:
    """Whole columns of the frame table as numpy arrays ((N,) or (N, D)), in row order."""
    # lazy: lerobot and the Hub client take seconds to import (see the module docstring)
    import pyarrow as pa

    table = ds.hf_dataset.data
    out = {}
    for key in keys:
        col = table.column(key).combine_chunks()
        if pa.types.is_list(col.type) or pa.types.is_fixed_size_list(col.type) or pa.types.is_large_list(col.type):
            flat = col.flatten().to_numpy(zero_copy_only=False)
            out[key] = flat.reshape(len(col), -1)
        else:
            out[key] = col.to_numpy(zero_copy_only=False)
    return out


def episode_video_frames(ds: LeRobotDataset, key: str, row_indices: np.ndarray) -> np.ndarray:
    """Decoded frames (F, H, W, 3) uint8 of a video feature at the given dataset rows."""
    frames = [ds[int(i)][key] for i in row_indices]
    return np.stack([(f.permute(1, 2, 0).numpy() * 255.0).round().astype(np.uint8) for f in frames])


# ----------------------------------------------------------------------------------------
# The Hub


def hub_endpoint() -> str:
    # lazy: lerobot and the Hub client take seconds to import (see the module docstring)
    from huggingface_hub import constants

    return constants.ENDPOINT


def hub_token() -> str | None:
    # lazy: lerobot and the Hub client take seconds to import (see the module docstring)
    from huggingface_hub import get_token

    return get_token()


@contextlib.contextmanager
def _hub_errors(action: str, repo_id: str) -> Iterator[None]:
    # lazy: lerobot and the Hub client take seconds to import (see the module docstring)
    import httpx
    from huggingface_hub.errors import (
        HfHubHTTPError,
        RepositoryNotFoundError,
        RevisionNotFoundError,
    )

    endpoint = hub_endpoint()
    try:
        yield
    except (RepositoryNotFoundError, RevisionNotFoundError) as exc:
        raise HubError(f"{action} {repo_id}: not found on {endpoint} ({_first_line(exc)}); check the repo id, "
                       "the branch and that your token can read it") from exc
    except HfHubHTTPError as exc:
        status = exc.response.status_code if exc.response is not None else None
        if status in (401, 403):
            raise HubError(f"{action} {repo_id}: the Hub at {endpoint} refused it (HTTP {status}: "
                           f"{_first_line(exc)}); check that HF_TOKEN is valid and has "
                           f"{'write' if action == 'push' else 'read'} access to {repo_id}") from exc
        raise HubError(f"{action} {repo_id}: the Hub at {endpoint} answered HTTP {status} ({_first_line(exc)})") from exc
    except (httpx.TransportError, ConnectionError) as exc:
        raise HubError(f"{action} {repo_id}: cannot reach the Hub at {endpoint} ({type(exc).__name__}: "
                       f"{_first_line(exc)}); check the network or HF_ENDPOINT") from exc


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def whoami(repo_id: str) -> str:
    """The token's user name (a cheap check that the Hub is reachable and accepts the token)."""
    # lazy: lerobot and the Hub client take seconds to import (see the module docstring)
    from huggingface_hub import HfApi

    with _hub_errors("push", repo_id):
        return str(HfApi().whoami().get("name", ""))


def push(root: Path, repo_id: str, *, branch: str | None, private: bool, tags: list[str], license: str,
         description: str) -> None:
    """``LeRobotDataset.push_to_hub``: create the repo, upload the folder, push the card built
    from lerobot's template with ``description``, tag the revision with the codebase version."""
    with _hub_errors("push", repo_id):
        ds = open_dataset(root, repo_id)
        # A local dataset's revision is the codebase-version tag, which a new repo does not have
        # yet; push_to_hub would start a new branch from it. Start it from main instead.
        ds.revision = None
        ds.push_to_hub(branch=branch, tags=tags, license=license, private=private, dataset_description=description)


def download(repo_id: str, root: Path, revision: str | None = None) -> None:
    """Download a v3.0 dataset from the Hub into ``root`` (all files, the lndf side table included)."""
    # lazy: lerobot and the Hub client take seconds to import (see the module docstring)
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    with _hub_errors("download", repo_id):
        try:
            with _quiet_datasets():
                LeRobotDataset(repo_id, root=root, revision=revision, video_backend=VIDEO_BACKEND)
        except RuntimeError as exc:  # lerobot: the repo has no codebase-version tag
            raise HubError(f"download {repo_id}: {_first_line(exc)}") from exc


def delete_episodes(root: Path, repo_id: str, episode_indices: list[int], out: Path) -> None:
    """lerobot's ``delete_episodes`` (what ``lerobot-edit-dataset`` runs) into a new folder ``out``."""
    # lazy: lerobot and the Hub client take seconds to import (see the module docstring)
    import logging

    from lerobot.datasets.dataset_tools import delete_episodes as _delete

    # The rebuilt dataset is opened with lerobot's default decoder choice, whose torchcodec probe
    # logs a long traceback when system FFmpeg libraries are missing (it then uses PyAV).
    probe_log = logging.getLogger("lerobot.utils.import_utils")
    level = probe_log.level
    probe_log.setLevel(logging.ERROR)
    try:
        with _quiet_datasets():
            _delete(open_dataset(root, repo_id), episode_indices, output_dir=out, repo_id=repo_id)
    except ValueError as exc:
        raise DatasetError(f"{root}: cannot delete episodes {episode_indices}: {exc}") from exc
    finally:
        probe_log.setLevel(level)
