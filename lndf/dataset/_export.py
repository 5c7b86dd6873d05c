"""Demos -> a LeRobot v3.0 dataset folder (see ``lndf.dataset._layout`` for what goes where).

Everything is written into a temporary sibling folder and renamed into place at the end, so an
interrupted export never leaves half a dataset at ``out_dir`` (a stale temporary folder of a
killed export is removed by the next export to the same place).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from tqdm import tqdm

from lndf.dataset import _lerobot, _layout as layout, _render as render
from lndf.dataset._card import readme
from lndf.dataset._errors import DatasetError, FeatureMismatchError, SideTableError
from lndf.dataset._load import dataset_info
from lndf.dataset._shipped import SHIPPED_COUNT, SHIPPED_IMAGE_SIZE, SHIPPED_SEED, ShipConfig, shipped_repo_id
from lndf.dataset._side_table import side_table, write_side_table
from lndf.demos._generate import generate_oracle_demos
from lndf.demos._record import Demo
from lndf.geometry import matrix_from_quat_wxyz, quat_wxyz_from_matrix, quats_wxyz_sign_continuous, rot6d_from_matrix
from lndf.sim._cameras import WRIST_CAMERA
from lndf.sim._trajectory import PHASES
from lndf.tasks import TASKS, get_task

__all__ = ["export_demos", "append_demos", "episode_uid", "jsonable",
           "camera_names", "ALL_CAMERAS", "write_shipped"]

ALL_CAMERAS = "all"
"""Camera spec for the demos' scene cameras (the four reference cameras) plus the wrist camera."""


def jsonable(x):
    """Plain JSON types from numpy scalars/arrays, tuples and nested containers."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, np.generic):
        return x.item()
    return x


def episode_uid(demo: Demo) -> int:
    """A stable 63-bit id from the episode's content (same demo, same id)."""
    h = hashlib.blake2b(digest_size=8)
    h.update(json.dumps(jsonable(demo.object_ref), sort_keys=True).encode())
    for a in (demo.T_world_obj_start, demo.T_world_tcp_grasp, demo.trajectory.qpos):
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    return int.from_bytes(h.digest(), "little") & ((1 << 63) - 1)


def _flat_T(T: np.ndarray | None) -> list[float] | None:
    return None if T is None else np.asarray(T, dtype=np.float64).reshape(16).tolist()


def _camera_json(c) -> dict:
    return {"name": c.name, "T_world_cam": np.asarray(c.T_world_cam).tolist(), "width": int(c.width),
            "height": int(c.height), "fovy_deg": float(c.fovy_deg), "near_m": float(c.near_m), "far_m": float(c.far_m)}


def _check_demos(demos: Sequence[Demo], fps: int | None) -> int:
    if len(demos) == 0:
        raise DatasetError("no demos to export")
    for i, d in enumerate(demos):
        if not isinstance(d, Demo):
            raise DatasetError(f"demo {i} is a {type(d).__name__}, not an lndf.demos.Demo")
        t = d.trajectory
        n = len(t)
        if n == 0:
            raise DatasetError(f"demo {i} ({d.task}) has an empty trajectory")
        shapes = {"T_world_tcp": (n, 4, 4), "T_world_obj": (n, 4, 4), "gripper_opening_m": (n,), "action": (n, 8),
                  "qvel": (n, demos[0].trajectory.qvel.shape[1]), "qpos": (n, demos[0].trajectory.qpos.shape[1])}
        for name, shape in shapes.items():
            got = np.shape(getattr(t, name))
            if got != shape:
                raise FeatureMismatchError(
                    f"demo {i} ({d.task}): trajectory.{name} has shape {got}, expected {shape}; all episodes of "
                    "one dataset need the same MuJoCo model layout (qpos/qvel sizes) and one row per frame")
        if len(t.phase) != n or len(t.contacts) != n:
            raise FeatureMismatchError(f"demo {i} ({d.task}): phase/contacts do not have one entry per frame ({n})")
        unknown = sorted(set(t.phase) - set(PHASES))
        if unknown:
            raise FeatureMismatchError(f"demo {i} ({d.task}): unknown phase labels {unknown}; known: {PHASES}")
        c = np.asarray(d.cloud_world)
        if c.ndim != 2 or c.shape[1] != 3:
            raise FeatureMismatchError(f"demo {i} ({d.task}): cloud_world has shape {c.shape}, expected (N, 3)")
    rates = {round(float(d.trajectory.fps), 6) for d in demos}
    if len(rates) != 1:
        raise FeatureMismatchError(f"demos are recorded at different frame rates {sorted(rates)} fps; one dataset "
                                   "has one fps: export them separately")
    rate = rates.pop()
    if abs(rate - round(rate)) > 1e-6:
        raise FeatureMismatchError(f"demos are recorded at {rate} fps; LeRobot needs a whole number of fps")
    if fps is not None and int(fps) != round(rate):
        raise FeatureMismatchError(f"fps={fps} but the demos are recorded at {round(rate)} fps (lndf does not "
                                   "resample): pass fps=None or the recorded rate")
    return round(rate)


TOP_DOWN_TCP_QUAT_WXYZ = np.array([0.0, 1.0, 0.0, 0.0])
"""The TCP pointing straight down (approach -z): each episode's first state quaternion takes the
sign nearer this one, so episodes that start alike carry alike quaternions."""
IDENTITY_QUAT_WXYZ = np.array([1.0, 0.0, 0.0, 0.0])


def camera_names(demos: Sequence[Demo], cameras: Sequence[str] | str) -> list[str]:
    """Camera names to render: ``"all"`` (or ``["all"]``) is the first demo's scene cameras plus
    the wrist camera on the gripper (``lndf.sim._cameras.WRIST_CAMERA``); other names must be
    among those."""
    names = [cameras] if isinstance(cameras, str) else list(cameras)
    if ALL_CAMERAS in names:
        if len(names) > 1:
            raise DatasetError(f"cameras: {ALL_CAMERAS!r} names every camera; give it alone, not with {names}")
        names = [c.name for c in demos[0].cameras] if demos else []
        names += [] if WRIST_CAMERA in names else [WRIST_CAMERA]
    if len(set(names)) != len(names):
        raise DatasetError(f"cameras {names} name a camera twice")
    known = [c.name for c in demos[0].cameras] + [WRIST_CAMERA] if demos else []
    unknown = [n for n in names if n not in known]
    if unknown and demos:
        raise DatasetError(f"no camera {', '.join(unknown)}: the demos have {', '.join(known)} (or 'all')")
    return names


def _frame_columns(demo: Demo, uid: int, rotation: str = "quat") -> dict[str, np.ndarray]:
    """The frame table of one episode. Quaternions in ``observation.state``, ``action`` and
    ``observation.environment_state`` are sign-continuous (q and -q are one rotation; a
    policy regressing them must never see the target jump to the antipode): along the
    episode, and the action's beside the state's of the same frame. With ``rotation="rot6d"``
    those features carry each rotation matrix's first two columns instead."""
    t = demo.trajectory
    n = len(t)
    T_tcp = np.asarray(t.T_world_tcp, dtype=np.float64)
    T_obj = np.asarray(t.T_world_obj, dtype=np.float64)
    opening = np.asarray(t.gripper_opening_m, dtype=np.float64)
    action = np.asarray(t.action, dtype=np.float64)
    if rotation == "rot6d":
        target_R = np.stack([matrix_from_quat_wxyz(q / np.linalg.norm(q)) for q in action[:, 3:7]])
        state = np.column_stack([T_tcp[:, :3, 3], rot6d_from_matrix(T_tcp[:, :3, :3]), opening])
        policy_action = np.column_stack([action[:, :3], rot6d_from_matrix(target_R), action[:, 7]])
        env_state = np.column_stack([T_obj[:, :3, 3], rot6d_from_matrix(T_obj[:, :3, :3])])
    else:
        quats = quats_wxyz_sign_continuous(np.stack([quat_wxyz_from_matrix(T[:3, :3]) for T in T_tcp]),
                                           first_near=TOP_DOWN_TCP_QUAT_WXYZ)
        state = np.column_stack([T_tcp[:, :3, 3], quats, opening])
        policy_action = action.copy()
        policy_action[:, 3:7] = quats_wxyz_sign_continuous(action[:, 3:7], align_to=quats)
        obj_quats = quats_wxyz_sign_continuous(np.stack([quat_wxyz_from_matrix(T[:3, :3]) for T in T_obj]),
                                               first_near=IDENTITY_QUAT_WXYZ)
        env_state = np.column_stack([T_obj[:, :3, 3], obj_quats])
    state, env_state = state.astype(np.float32), env_state.astype(np.float32)
    phase_index = np.array([PHASES.index(p) for p in t.phase], dtype=np.int64)
    done = np.zeros((n, 1), dtype=bool)
    done[-1] = True
    return {
        "observation.state": state,
        "observation.environment_state": env_state,
        "action": policy_action.astype(np.float32),
        "next.done": done,
        "next.success": done & bool(t.success),
        "lndf.T_world_tcp": T_tcp.reshape(n, 16),
        "lndf.T_world_obj": T_obj.reshape(n, 16),
        "lndf.gripper_opening_m": opening.reshape(n, 1),
        "lndf.action": action,
        "lndf.time_s": np.asarray(t.time_s, dtype=np.float64).reshape(n, 1),
        "lndf.qpos": np.asarray(t.qpos, dtype=np.float64),
        "lndf.qvel": np.asarray(t.qvel, dtype=np.float64),
        "lndf.phase_index": phase_index.reshape(n, 1),
        "lndf.episode_uid": np.full((n, 1), uid, dtype=np.int64),
    }


def task_instruction(task: str) -> str:
    """The natural-language task string stored per frame (what language-conditioned policies
    read), e.g. "grasp a mug by its rim and hang it by the handle on the rack peg"; the task id
    stays in the side table."""
    return TASKS[task].description if task in TASKS else task


def _side_row(demo: Demo, episode_index: int, uid: int, mesh_file: str) -> dict:
    t = demo.trajectory
    ref = demo.object_ref
    record = {
        "object_ref": ref, "pose_kind": demo.pose_kind, "cameras": [_camera_json(c) for c in demo.cameras],
        "grasp_check": demo.grasp_check, "place_check": demo.place_check, "info": demo.info,
        "trajectory": {"fps": float(t.fps), "contacts": t.contacts, "success": bool(t.success),
                       "grasp_success": bool(t.grasp_success), "place_success": t.place_success,
                       "place_result": None if t.place_result is None else t.place_result.to_dict(),
                       "reason": t.reason, "info": t.info},
    }
    return {
        "episode_index": int(episode_index), "episode_uid": int(uid), "task": demo.task,
        "object_id": str(ref.get("object_id", "")), "object_class": str(ref.get("category") or ""),
        "object_mesh": mesh_file, "scale": float(ref.get("scale", 1.0)), "pose_kind": demo.pose_kind,
        "T_world_obj_start": _flat_T(demo.T_world_obj_start), "T_world_tcp_grasp": _flat_T(demo.T_world_tcp_grasp),
        "T_world_obj_place": _flat_T(demo.T_world_obj_place), "T_world_fixture": _flat_T(demo.T_world_fixture),
        "success": bool(t.success), "grasp_success": bool(t.grasp_success),
        "place_success": None if t.place_success is None else bool(t.place_success),
        "num_frames": len(t), "cloud_world": np.asarray(demo.cloud_world, dtype=np.float64).reshape(-1),
        "record_json": json.dumps(jsonable(record), allow_nan=True),
    }


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _temp_sibling(out: Path, kind: str) -> Path:
    return out.parent / f".{out.name}.lndf-{kind}-{os.getpid()}"


def new_output_folder(out: Path) -> Path:
    """Check that ``out`` does not exist yet (clearing stale temp folders beside it) and return a
    temp sibling to build into; ``move_into_place`` then renames it to ``out``."""
    if out.parent.is_dir():
        remove_stale_temps(out)
    if out.exists():
        raise DatasetError(f"{out} already exists; choose another output folder")
    out.parent.mkdir(parents=True, exist_ok=True)
    return _temp_sibling(out, "partial")


def remove_stale_temps(out: Path) -> None:
    """Clean up after killed writes at ``out``'s place: remove their partial folders (never a
    finished dataset); an old copy left mid-swap is put back if ``out`` is missing, else removed."""
    for p in sorted(out.parent.glob(f".{out.name}.lndf-*-*")):
        kind, _, pid = p.name[len(out.name) + 7:].rpartition("-")
        if not pid.isdigit() or int(pid) == os.getpid() or _pid_alive(int(pid)) or not p.is_dir():
            continue
        if kind == "old" and not out.exists():
            print(f"lndf.dataset: restoring {out} from {p} (a replace was interrupted)", file=sys.stderr)
            os.replace(p, out)
        elif kind in ("old", "partial"):
            print(f"lndf.dataset: removing {p} left by an interrupted write", file=sys.stderr)
            shutil.rmtree(p, ignore_errors=True)


def move_into_place(tmp: Path, out: Path, overwrite: bool) -> None:
    """Rename ``tmp`` to ``out``; an existing ``out`` (with ``overwrite``) is removed only after."""
    old = None
    if out.exists():
        if not overwrite:
            raise DatasetError(f"{out} already exists; choose another output folder or pass overwrite")
        old = _temp_sibling(out, "old")
        os.replace(out, old)
    os.replace(tmp, out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _write_episodes(ds, demos: Sequence[Demo], root: Path, *, first_index: int, known_uids: set[int],
                    cameras: list[str], width: int, height: int, depth: bool, progress: bool,
                    rotation: str = "quat") -> list[dict]:
    """Frames of ``demos`` into the open lerobot writer ``ds``, meshes into ``root``; the side rows."""
    rows, uids = [], set(known_uids)
    bar = tqdm(total=sum(len(d.trajectory) for d in demos), desc="export", unit="frame", disable=not progress)
    for i, demo in enumerate(demos):
        uid = episode_uid(demo)
        if uid in uids:
            raise DatasetError(f"demo {i} duplicates an episode already in the dataset (same object, poses and states)")
        uids.add(uid)
        columns = _frame_columns(demo, uid, rotation)
        # A dataset written before a feature existed keeps its schema when appended to.
        columns = {k: v for k, v in columns.items() if k in ds.meta.features}
        if cameras:
            for cam, frames in render.render_episode(demo, cameras, width, height, depth).items():
                columns[layout.IMAGE_PREFIX + cam] = frames["rgb"]
                if depth:
                    columns[layout.DEPTH_PREFIX + cam] = frames["depth"]
        _lerobot.write_episode(ds, columns, task_instruction(demo.task))
        index = first_index + i
        rel = layout.mesh_file(str(demo.object_ref.get("object_id") or f"object_{index:06d}"))
        if not (root / rel).exists():
            (root / rel).parent.mkdir(parents=True, exist_ok=True)
            render.object_mesh(demo.object_ref, dataset_dir=demo.source_dir).export(root / rel)
        rows.append(_side_row(demo, index, uid, rel))
        bar.update(len(demo.trajectory))
    bar.close()
    return rows


def _summary(rows: list[dict], fps: int, cameras: list[str], depth: bool, license: str,
             rotation: str = "quat") -> dict:
    return {"episodes": len(rows), "frames": sum(r["num_frames"] for r in rows), "fps": fps,
            "tasks": [r["task"] for r in rows], "object_classes": [r["object_class"] for r in rows],
            "success": [r["success"] for r in rows], "cameras": cameras, "depth": depth, "license": license,
            "rotation": rotation}


def export_demos(demos: Sequence[Demo], out_dir: str | os.PathLike, *, repo_id: str = "local/lndf_demos",
                 fps: int | None = None, cameras: Sequence[str] | str = (), image_size: tuple[int, int] = (320, 240),
                 video_codec: str = "h264", depth: bool = False, rotation: str = "quat",
                 license: str = "apache-2.0", overwrite: bool = False, progress: bool = True) -> Path:
    """Write ``demos`` as one LeRobot v3.0 dataset at ``out_dir``; returns the folder.

    ``cameras``: names (from each demo's ``cameras``, or the wrist camera ``"wrist"``), or
    ``"all"`` for all of them, to re-render as RGB video
    ``observation.images.<name>`` at ``image_size`` (width, height), encoded with
    ``video_codec`` (``h264``, ``hevc`` or ``libsvtav1``); skipped, with a message on stderr,
    when MuJoCo cannot render here; ``depth`` adds ``observation.depth.<name>`` (metric depth
    video). ``rotation``: ``"quat"`` (sign-continuous quaternions) or ``"rot6d"`` (the continuous
    6-D representation) in the policy features (``lndf.dataset._layout``). ``fps`` defaults to the
    demos' recorded rate (it must match).
    """
    out = Path(out_dir)
    layout.check_repo_id(repo_id)
    layout.policy_names(rotation)
    if out.parent.is_dir():
        remove_stale_temps(out)
    if out.exists() and not overwrite:
        raise DatasetError(f"{out} already exists; choose another output folder or pass overwrite")
    rate = _check_demos(demos, fps)
    width, height = (int(image_size[0]), int(image_size[1]))
    cameras = camera_names(demos, cameras)
    if cameras:
        if not (16 <= width <= 1920 and 16 <= height <= 1080):
            raise DatasetError(f"image_size {image_size} must be within 16x16 .. 1920x1080 pixels")
        ok, why = render.rgb_available()
        if not ok:
            render.announce_no_rgb(why)
            cameras = []
    nq, nv = demos[0].trajectory.qpos.shape[1], demos[0].trajectory.qvel.shape[1]
    depth = bool(depth and cameras)
    features = layout.frame_features(nq, nv, {c: (height, width) for c in cameras}, depth, rotation)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = _temp_sibling(out, "partial")
    try:
        with _lerobot.writer(tmp, repo_id, rate, features, robot_type=layout.ROBOT_TYPE,
                             video_codec=video_codec if cameras else None) as ds:
            rows = _write_episodes(ds, demos, tmp, first_index=0, known_uids=set(), cameras=cameras, width=width,
                                   height=height, depth=depth, progress=progress, rotation=rotation)
        meta = {"format": layout.FORMAT, "phases": list(PHASES), "repo_id": repo_id, "cameras": cameras,
                "image_size": [width, height] if cameras else None, "video_codec": video_codec if cameras else None,
                "depth": depth, "rotation": rotation, "license": license}
        write_side_table(tmp, rows, meta)
        (tmp / "README.md").write_text(readme(_summary(rows, rate, cameras, depth, license, rotation), repo_id))
        move_into_place(tmp, out, overwrite)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


def append_demos(dataset_dir: str | os.PathLike, demos: Sequence[Demo], *, progress: bool = True) -> Path:
    """Add ``demos`` as new episodes to a dataset written by ``export_demos`` (same cameras,
    image size, codec and depth as it was written with).

    The dataset is copied to a temporary sibling, appended to with ``LeRobotDataset.resume``
    and swapped into place, so an interrupted append leaves the original as it was.
    """
    folder = Path(dataset_dir)
    if folder.parent.is_dir():
        remove_stale_temps(folder)
    info = layout.read_info(folder)
    layout.check_lndf_features(folder, info)
    old_rows, meta = side_table(folder)
    if len(old_rows) != int(info["total_episodes"]):
        raise SideTableError(f"{folder}: the side table has {len(old_rows)} episodes, the dataset "
                             f"{info['total_episodes']}; attach the right side table before appending")
    rate = _check_demos(demos, int(info["fps"]))
    feats = info["features"]
    for i, d in enumerate(demos):
        for key, arr in (("lndf.qpos", d.trajectory.qpos), ("lndf.qvel", d.trajectory.qvel)):
            if arr.shape[1] != feats[key]["shape"][0]:
                raise FeatureMismatchError(f"demo {i}: {key} has {arr.shape[1]} entries, {folder} stores "
                                           f"{feats[key]['shape'][0]}; append demos recorded in the same scene layout")
    cameras = list(meta.get("cameras") or [])
    width, height = meta.get("image_size") or (0, 0)
    rotation = meta.get("rotation", "quat")
    if cameras:
        ok, why = render.rgb_available()
        if not ok:
            raise DatasetError(f"{folder} stores RGB video of {', '.join(cameras)} but MuJoCo cannot render here "
                               f"({why}); append on a machine with GL (MUJOCO_GL=egl or osmesa)")
    tmp = _temp_sibling(folder, "partial")
    try:
        shutil.copytree(folder, tmp)
        with _lerobot.appender(tmp, meta.get("repo_id", f"local/{folder.name}"), feats,
                               video_codec=meta.get("video_codec")) as ds:
            rows = _write_episodes(ds, demos, tmp, first_index=int(info["total_episodes"]),
                                   known_uids={r["episode_uid"] for r in old_rows}, cameras=cameras, width=width,
                                   height=height, depth=bool(meta.get("depth")), progress=progress,
                                   rotation=rotation)
        all_rows = old_rows + rows
        write_side_table(tmp, all_rows, meta)
        summary = _summary(all_rows, rate, cameras, bool(meta.get("depth")), meta.get("license", "apache-2.0"),
                           rotation)
        (tmp / "README.md").write_text(readme(summary, meta.get("repo_id", f"local/{folder.name}")))
        move_into_place(tmp, folder, overwrite=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return folder


def write_shipped(cfg: ShipConfig) -> dict[str, dict]:
    """Generate and write the datasets; per task: path, episodes, frames, MB and seconds."""
    for task in cfg.tasks:
        get_task(task)  # an unknown task fails before anything is generated
    report = {}
    for task in cfg.tasks:
        t0 = time.perf_counter()
        demos = generate_oracle_demos(task, SHIPPED_COUNT, SHIPPED_SEED)
        out = export_demos(demos, Path(cfg.out) / task, repo_id=shipped_repo_id(task),
                           cameras="all" if cfg.video else (), image_size=SHIPPED_IMAGE_SIZE, overwrite=True)
        info = dataset_info(out)
        report[task] = {"path": str(out), "episodes": info["episodes"], "frames": info["frames"],
                        "size_mb": info["size_mb"], "seconds": round(time.perf_counter() - t0, 1)}
    return report
