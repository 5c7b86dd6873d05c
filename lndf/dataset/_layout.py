"""What an lndf demo dataset holds on disk, on top of LeRobot v3.0's own files.

Frame table (lerobot features, one row per frame):

- ``observation.state`` float32 (8): TCP position (m, world), TCP orientation quaternion
  (w, x, y, z), gripper opening (m) — what a policy observes;
- ``observation.environment_state`` float32 (7): object position (m, world) and orientation
  quaternion (w, x, y, z);
- ``action`` float32 (8): commanded TCP position, quaternion (w, x, y, z), commanded opening;
  every quaternion is sign-continuous along its episode, and the action's takes the sign of the
  state's beside it (the first state quaternion the sign nearer a top-down TCP, the first
  object quaternion the sign nearer the identity);
- with ``rotation="rot6d"`` each orientation is instead the rotation matrix's first two columns
  (6 numbers, ``r11 r21 r31 r12 r22 r32``; Zhou et al., CVPR 2019), continuous by construction:
  state 10, environment state 9, action 10 entries (the feature names say which);
- ``next.done`` bool: True on an episode's last frame; ``next.success`` bool: True on the last
  frame of an episode that succeeded in simulation;
- ``task`` (lerobot's per-frame task string): the task's instruction in words
  (``lndf.tasks.Task.description``); the task id is in the side table;
- ``observation.images.<camera>`` (optional): RGB video re-rendered from the MuJoCo state;
- ``observation.depth.<camera>`` (optional): metric depth video (lerobot's depth pipeline:
  12-bit log quantisation between 0.01 and 10 m, lossless HEVC; read back in millimetres);
- ``lndf.*`` (kept out of ``observation.`` so policies do not take them as inputs), float64
  and exact: ``lndf.T_world_tcp`` and ``lndf.T_world_obj`` (4x4 row-major, 16),
  ``lndf.gripper_opening_m``, ``lndf.action``, ``lndf.time_s`` (simulation time),
  ``lndf.qpos`` / ``lndf.qvel`` (the full MuJoCo state: any camera can be re-rendered later),
  ``lndf.phase_index`` (index into ``PHASES``), ``lndf.episode_uid`` (a stable id of the
  episode that survives lerobot's tools renumbering episodes).

Side table (``lndf/``, which lerobot's own files never touch): ``lndf/episodes.parquet``, one
row per episode keyed by ``episode_index`` (and ``episode_uid``): object id, class and mesh file
(``lndf/objects/<object_id>.obj``, canonical frame, unscaled), scale, ``T_world_obj`` at the
start, grasp and placement keyposes, fixture frame, task, success flags, the observed point
cloud (flattened (N*3,)) and the rest of the record as JSON; ``lndf/format.json`` names the
format and the phase vocabulary.

lerobot's edit tools rebuild a dataset into a new folder without ``lndf/``; the side table is
joined on ``lndf.episode_uid``, so ``attach_side_table`` carries it over from the source.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from lndf.dataset._errors import (
    DatasetError,
    DatasetVersionError,
    FeatureMismatchError,
    NotADatasetError,
)
from lndf.demos._record import OBJECTS_DIR, mesh_file

__all__ = ["FORMAT", "SIDE_DIR", "SIDE_TABLE", "FORMAT_FILE", "OBJECTS_DIR", "STATE_NAMES", "ENV_STATE_NAMES", "ACTION_NAMES",
           "ROTATIONS", "policy_names",
           "IMAGE_PREFIX", "DEPTH_PREFIX", "LNDF_FEATURES", "CODEBASE_VERSION", "check_repo_id", "mesh_file", "read_info", "check_lndf_features", "frame_features"]

FORMAT = "lndf-lerobot-1"
CODEBASE_VERSION = "v3.0"
SIDE_DIR = "lndf"
SIDE_TABLE = "lndf/episodes.parquet"
FORMAT_FILE = "lndf/format.json"
IMAGE_PREFIX = "observation.images."
DEPTH_PREFIX = "observation.depth."
ROBOT_TYPE = "lndf_parallel_gripper"

STATE_NAMES = ["tcp_x_m", "tcp_y_m", "tcp_z_m", "tcp_qw", "tcp_qx", "tcp_qy", "tcp_qz", "gripper_opening_m"]
ENV_STATE_NAMES = ["obj_x_m", "obj_y_m", "obj_z_m", "obj_qw", "obj_qx", "obj_qy", "obj_qz"]
ACTION_NAMES = ["target_tcp_x_m", "target_tcp_y_m", "target_tcp_z_m", "target_tcp_qw", "target_tcp_qx",
                "target_tcp_qy", "target_tcp_qz", "target_gripper_opening_m"]
_POSE_NAMES = [f"T{i}{j}" for i in range(4) for j in range(4)]

ROTATIONS = ("quat", "rot6d")
"""How ``observation.state``, ``observation.environment_state`` and ``action`` carry orientations."""
_ROT6D = ["r11", "r21", "r31", "r12", "r22", "r32"]


def policy_names(rotation: str = "quat") -> dict[str, list[str]]:
    """Entry names of ``observation.state``, ``observation.environment_state`` and ``action``."""
    if rotation == "quat":
        return {"observation.state": STATE_NAMES, "observation.environment_state": ENV_STATE_NAMES,
                "action": ACTION_NAMES}
    if rotation == "rot6d":
        return {"observation.state": [*STATE_NAMES[:3], *(f"tcp_{r}" for r in _ROT6D), STATE_NAMES[-1]],
                "observation.environment_state": [*ENV_STATE_NAMES[:3], *(f"obj_{r}" for r in _ROT6D)],
                "action": [*ACTION_NAMES[:3], *(f"target_tcp_{r}" for r in _ROT6D), ACTION_NAMES[-1]]}

    raise DatasetError(f"rotation {rotation!r} is not one of {', '.join(ROTATIONS)}")

LNDF_FEATURES = ("lndf.T_world_tcp", "lndf.T_world_obj", "lndf.gripper_opening_m", "lndf.action", "lndf.time_s",
                 "lndf.qpos", "lndf.qvel", "lndf.phase_index", "lndf.episode_uid")


def frame_features(nq: int, nv: int, image_shapes: dict[str, tuple[int, int]], depth: bool = False,
                   rotation: str = "quat") -> dict[str, dict]:
    """The lerobot feature schema; ``image_shapes`` maps camera name -> (height, width);
    ``depth`` adds a depth video per camera; ``rotation`` (``ROTATIONS``) is how the policy
    features carry orientations."""
    f = {key: {"dtype": "float32", "shape": (len(names),), "names": names}
         for key, names in policy_names(rotation).items()}
    f.update({
        "next.done": {"dtype": "bool", "shape": (1,), "names": None},
        "next.success": {"dtype": "bool", "shape": (1,), "names": None},
        "lndf.T_world_tcp": {"dtype": "float64", "shape": (16,), "names": _POSE_NAMES},
        "lndf.T_world_obj": {"dtype": "float64", "shape": (16,), "names": _POSE_NAMES},
        "lndf.gripper_opening_m": {"dtype": "float64", "shape": (1,), "names": ["gripper_opening_m"]},
        "lndf.action": {"dtype": "float64", "shape": (8,), "names": ACTION_NAMES},
        "lndf.time_s": {"dtype": "float64", "shape": (1,), "names": ["sim_time_s"]},
        "lndf.qpos": {"dtype": "float64", "shape": (nq,), "names": [f"qpos_{i}" for i in range(nq)]},
        "lndf.qvel": {"dtype": "float64", "shape": (nv,), "names": [f"qvel_{i}" for i in range(nv)]},
        "lndf.phase_index": {"dtype": "int64", "shape": (1,), "names": ["phase_index"]},
        "lndf.episode_uid": {"dtype": "int64", "shape": (1,), "names": ["episode_uid"]},
    })
    for cam, (h, w) in image_shapes.items():
        f[IMAGE_PREFIX + cam] = {"dtype": "video", "shape": (h, w, 3), "names": ["height", "width", "channels"]}
        if depth:
            f[DEPTH_PREFIX + cam] = {"dtype": "video", "shape": (h, w, 1), "names": ["height", "width", "channels"],
                                     "info": {"is_depth_map": True}}
    return f


_REPO_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,95}/[A-Za-z0-9][A-Za-z0-9._-]{0,95}$")


def check_repo_id(repo_id: str) -> str:
    """``repo_id`` if it is a valid Hub dataset id USER/NAME, else a ``DatasetError``."""
    if not _REPO_ID.match(repo_id or "") or ".." in repo_id or repo_id.endswith((".git", ".")):
        raise DatasetError(f"repo id {repo_id!r} must look like USER/NAME (letters, digits, '-', '_', '.')")
    return repo_id


def read_info(folder: str | Path) -> dict:
    """``meta/info.json`` of a LeRobot v3.0 dataset folder, or a clear error naming the fix."""
    folder = Path(folder)
    if not folder.exists():
        old = sorted(folder.parent.glob(f".{folder.name}.lndf-old-*")) if folder.parent.is_dir() else []
        if old:
            raise NotADatasetError(f"{folder}: no such folder, but an interrupted replace left the dataset at "
                                   f"{old[0]}; rename it back to {folder}")
        raise NotADatasetError(f"{folder}: no such folder; pass a LeRobot dataset folder")
    if not folder.is_dir():
        raise NotADatasetError(f"{folder} is a file; pass a LeRobot dataset folder (with meta/info.json)")
    info_path = folder / "meta" / "info.json"
    if not info_path.is_file():
        raise NotADatasetError(f"{folder} is not a LeRobot dataset (no meta/info.json); pass the folder that "
                               "holds meta/, data/ (and videos/)")
    try:
        info = json.loads(info_path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise NotADatasetError(f"{info_path} is not readable JSON ({exc}); the dataset is damaged") from exc
    version = str(info.get("codebase_version", "?"))
    if version != CODEBASE_VERSION:
        if version.startswith(("v1", "v2")):
            raise DatasetVersionError(
                f"{folder} is a LeRobot {version} dataset; lerobot 0.6 reads v3.0 only. Convert it in place with "
                f"'python -m lerobot.scripts.convert_dataset_v21_to_v30 --repo-id=USER/NAME --root={folder} "
                "--push-to-hub=false' (v2.0 datasets first need lerobot's v2.0 -> v2.1 converter)")
        raise DatasetVersionError(f"{folder}: codebase_version {version!r} is not supported (expected "
                                  f"{CODEBASE_VERSION}); use a lerobot release that reads it")
    if not any((folder / "data").glob("*/*.parquet")):
        raise NotADatasetError(f"{folder} has meta/info.json but no data/*/*.parquet files; the dataset is "
                               "incomplete (an interrupted write or download): export or download it again")
    return info


def check_lndf_features(folder: Path, info: dict) -> None:
    missing = [k for k in ("observation.state", "action", *LNDF_FEATURES) if k not in info.get("features", {})]
    if missing:
        raise FeatureMismatchError(
            f"{folder} is a LeRobot dataset but not an lndf demo dataset: missing features {', '.join(missing)}; "
            "lndf reads datasets written by 'lndf dataset export' (lerobot itself can still load this one)")
