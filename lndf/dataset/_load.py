"""A LeRobot dataset written by ``export_demos`` -> ``Demo`` records; summaries; the side table."""

from __future__ import annotations

import json
import os
import shutil
from collections import Counter
from pathlib import Path

import numpy as np

from lndf.dataset import _lerobot, _layout as layout
from lndf.dataset._errors import SideTableError
from lndf.dataset._side_table import repo_id_of, side_table, write_side_table
from lndf.demos._record import Demo
from lndf.sim._cameras import Camera
from lndf.sim._checks import PlaceResult
from lndf.sim._trajectory import Trajectory

__all__ = ["load_demos", "dataset_info", "attach_side_table", "object_mesh_path"]


def _T(flat) -> np.ndarray | None:
    return None if flat is None else np.asarray(flat, dtype=np.float64).reshape(4, 4)


def _episode_rows(cols: dict[str, np.ndarray]) -> dict[int, np.ndarray]:
    ep = cols["episode_index"]
    order = np.lexsort((cols["frame_index"], ep))
    out = {}
    sorted_ep = ep[order]
    bounds = np.flatnonzero(np.diff(sorted_ep)) + 1
    for chunk in np.split(order, bounds):
        if len(chunk):
            out[int(ep[chunk[0]])] = chunk
    return out


def load_demos(dataset_dir: str | os.PathLike, episodes: list[int] | None = None) -> list[Demo]:
    """The ``Demo`` records of a dataset written by ``export_demos``, in episode order.

    Episodes are matched to the side table by ``lndf.episode_uid``, so a dataset renumbered by
    lerobot's tools (with the side table carried over by ``attach_side_table``) still loads.
    """
    folder = Path(dataset_dir)
    info = layout.read_info(folder)
    layout.check_lndf_features(folder, info)
    rows, meta = side_table(folder)
    by_uid = {r["episode_uid"]: r for r in rows}
    ds = _lerobot.open_dataset(folder, repo_id_of(folder), episodes)
    keys = ["episode_index", "frame_index", *layout.LNDF_FEATURES]
    cols = _lerobot.read_columns(ds, keys)
    phases = meta["phases"]
    demos = []
    for ep, idx in sorted(_episode_rows(cols).items()):
        uids = np.unique(cols["lndf.episode_uid"][idx].reshape(-1))
        if len(uids) != 1 or int(uids[0]) not in by_uid:
            raise SideTableError(f"{folder}: episode {ep} (uid {uids.tolist()}) has no row in {layout.SIDE_TABLE}; "
                                 "the side table belongs to another dataset: attach the right one")
        row = by_uid[int(uids[0])]
        if row["num_frames"] != len(idx):
            raise SideTableError(f"{folder}: episode {ep} has {len(idx)} frames, the side table says "
                                 f"{row['num_frames']}; the frame data was changed after export")
        rec = json.loads(row["record_json"])
        t = rec["trajectory"]
        n = len(idx)
        traj = Trajectory(
            fps=t["fps"], time_s=cols["lndf.time_s"][idx].reshape(n),
            T_world_tcp=cols["lndf.T_world_tcp"][idx].reshape(n, 4, 4),
            gripper_opening_m=cols["lndf.gripper_opening_m"][idx].reshape(n), action=cols["lndf.action"][idx].copy(),
            T_world_obj=cols["lndf.T_world_obj"][idx].reshape(n, 4, 4), qpos=cols["lndf.qpos"][idx].copy(),
            qvel=cols["lndf.qvel"][idx].copy(), phase=[phases[int(p)] for p in cols["lndf.phase_index"][idx].reshape(n)],
            contacts=[[tuple(c) for c in frame] for frame in t["contacts"]], success=t["success"],
            grasp_success=t["grasp_success"], place_success=t["place_success"],
            place_result=None if t["place_result"] is None else PlaceResult(**t["place_result"]),
            reason=t["reason"], info=t["info"],
        )
        cams = [Camera(c["name"], np.asarray(c["T_world_cam"]), c["width"], c["height"], c["fovy_deg"], c["near_m"],
                       c["far_m"]) for c in rec["cameras"]]
        demos.append(Demo(
            task=row["task"], object_ref=rec["object_ref"], pose_kind=rec["pose_kind"],
            T_world_obj_start=_T(row["T_world_obj_start"]),
            cloud_world=np.asarray(row["cloud_world"], dtype=np.float64).reshape(-1, 3), cameras=cams,
            T_world_tcp_grasp=_T(row["T_world_tcp_grasp"]), T_world_obj_place=_T(row["T_world_obj_place"]),
            T_world_fixture=_T(row["T_world_fixture"]), grasp_check=rec["grasp_check"],
            place_check=rec["place_check"], trajectory=traj, info=rec["info"], source_dir=folder,
        ))
    return demos


def object_mesh_path(dataset_dir: str | os.PathLike, episode_index: int) -> Path:
    """The shipped mesh file (canonical frame, unscaled) of an episode's object."""
    folder = Path(dataset_dir)
    rows, _ = side_table(folder)
    for r in rows:
        if r["episode_index"] == episode_index:
            return folder / r["object_mesh"]
    raise SideTableError(f"{folder}: no episode {episode_index} in {layout.SIDE_TABLE}")


def dataset_info(dataset_dir: str | os.PathLike) -> dict:
    """A summary: version, fps, episodes, frames, features, cameras, tasks, objects, success, size."""
    folder = Path(dataset_dir)
    info = layout.read_info(folder)
    feats = info.get("features", {})
    out = {
        "path": str(folder), "codebase_version": info.get("codebase_version"), "fps": info.get("fps"),
        "robot_type": info.get("robot_type"), "episodes": info.get("total_episodes"), "frames": info.get("total_frames"),
        "tasks": info.get("total_tasks"),
        "features": {k: f"{v['dtype']}{list(v['shape'])}" for k, v in feats.items()},
        "cameras": sorted(k[len(layout.IMAGE_PREFIX):] for k in feats if k.startswith(layout.IMAGE_PREFIX)),
        "size_mb": round(sum(p.stat().st_size for p in folder.rglob("*") if p.is_file()) / 1e6, 3),
        "lndf": False,
    }
    if all(k in feats for k in layout.LNDF_FEATURES) and (folder / layout.SIDE_TABLE).is_file():
        rows, meta = side_table(folder)
        out.update({
            "lndf": True, "format": meta.get("format"), "repo_id": meta.get("repo_id"),
            "video_codec": meta.get("video_codec"),
            "task_names": dict(Counter(r["task"] for r in rows)),
            "object_classes": dict(Counter(r["object_class"] for r in rows)),
            "objects": len({r["object_id"] for r in rows}),
            "successful_episodes": sum(bool(r["success"]) for r in rows),
            "side_table_episodes": len(rows),
        })
    return out


def attach_side_table(dataset_dir: str | os.PathLike, sources: list[str | os.PathLike]) -> int:
    """Give a dataset rebuilt by lerobot's tools (delete, split, merge) its side table back.

    Rows come from the ``sources`` (the datasets it was made from), matched by
    ``lndf.episode_uid`` and re-keyed by the new ``episode_index``; the object meshes are copied.
    Returns the number of episodes attached.
    """
    folder = Path(dataset_dir)
    info = layout.read_info(folder)
    layout.check_lndf_features(folder, info)
    by_uid, meta, src_of = {}, None, {}
    for src in sources:
        src = Path(src)
        rows, m = side_table(src)
        meta = meta or m
        for r in rows:
            by_uid[r["episode_uid"]] = r
            src_of[r["episode_uid"]] = src
    if meta is None:
        raise SideTableError("attach_side_table: give at least one source dataset")
    ds = _lerobot.open_dataset(folder, repo_id_of(sources[0] if sources else folder))
    cols = _lerobot.read_columns(ds, ["episode_index", "frame_index", "lndf.episode_uid"])
    new_rows = []
    for ep, idx in sorted(_episode_rows(cols).items()):
        uid = int(cols["lndf.episode_uid"][idx].reshape(-1)[0])
        if uid not in by_uid:
            raise SideTableError(f"{folder}: episode {ep} (uid {uid}) is in none of the sources "
                                 f"{', '.join(map(str, sources))}")
        row = dict(by_uid[uid], episode_index=ep)
        dst_mesh = folder / row["object_mesh"]
        if not dst_mesh.exists():
            dst_mesh.parent.mkdir(parents=True, exist_ok=True)
            tmp = dst_mesh.with_name(dst_mesh.name + ".tmp")
            shutil.copyfile(src_of[uid] / row["object_mesh"], tmp)
            os.replace(tmp, dst_mesh)
        new_rows.append(row)
    write_side_table(folder, new_rows, dict(meta, repo_id=repo_id_of(Path(sources[0]))))
    return len(new_rows)
