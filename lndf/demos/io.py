"""Interim on-disk demo format: ``<stem>.npz`` (arrays) + ``<stem>.json`` (everything else).

Both files are written to temporary names and renamed, the JSON last, so a demo whose JSON
exists is complete. ``load_demo`` reads them back into a ``Demo``.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from lndf.errors import LndfError
from lndf.sim.cameras import Camera
from lndf.sim.trajectory import Trajectory
from lndf.demos.record import Demo

__all__ = ["save_demo", "load_demo", "demo_paths", "FORMAT"]

FORMAT = "lndf-demo-interim-1"


def demo_paths(stem: str | os.PathLike) -> tuple[Path, Path]:
    stem = Path(stem)
    return stem.with_suffix(".npz"), stem.with_suffix(".json")


def _cam_json(c: Camera) -> dict:
    return {"name": c.name, "T_world_cam": c.T_world_cam.tolist(), "width": c.width, "height": c.height,
            "fovy_deg": c.fovy_deg, "near_m": c.near_m, "far_m": c.far_m, "K": c.K.tolist()}


def save_demo(demo: Demo, stem: str | os.PathLike) -> tuple[Path, Path]:
    """Write ``demo`` as ``stem.npz`` + ``stem.json`` atomically; returns both paths."""
    npz_path, json_path = demo_paths(stem)
    npz_path.parent.mkdir(parents=True, exist_ok=True)
    tr = demo.trajectory
    arrays = {
        "cloud_world": demo.cloud_world,
        "T_world_obj_start": demo.T_world_obj_start,
        "T_world_tcp_grasp": demo.T_world_tcp_grasp,
        "traj_time_s": tr.time_s,
        "traj_T_world_tcp": tr.T_world_tcp,
        "traj_gripper_opening_m": tr.gripper_opening_m,
        "traj_action": tr.action,
        "traj_T_world_obj": tr.T_world_obj,
        "traj_qpos": tr.qpos,
        "traj_qvel": tr.qvel,
    }
    if demo.T_world_obj_place is not None:
        arrays["T_world_obj_place"] = demo.T_world_obj_place
    if demo.T_world_fixture is not None:
        arrays["T_world_fixture"] = demo.T_world_fixture
    meta = {
        "format": FORMAT,
        "task": demo.task,
        "object": demo.object_ref,
        "pose_kind": demo.pose_kind,
        "cameras": [_cam_json(c) for c in demo.cameras],
        "grasp_check": demo.grasp_check,
        "place_check": demo.place_check,
        "trajectory": {
            "fps": tr.fps, "phase": tr.phase, "contacts": tr.contacts, "success": tr.success,
            "grasp_success": tr.grasp_success, "place_success": tr.place_success, "reason": tr.reason,
            "place_result": None if tr.place_result is None else tr.place_result.to_dict(), "info": tr.info,
        },
        "info": demo.info,
    }
    tmp_npz = npz_path.with_name(npz_path.name + ".tmp.npz")
    tmp_json = json_path.with_name(json_path.name + ".tmp")
    np.savez_compressed(tmp_npz, **arrays)
    tmp_json.write_text(json.dumps(meta, indent=1, default=float))
    os.replace(tmp_npz, npz_path)
    os.replace(tmp_json, json_path)
    return npz_path, json_path


def load_demo(stem: str | os.PathLike) -> Demo:
    npz_path, json_path = demo_paths(stem)
    if not json_path.exists() or not npz_path.exists():
        raise LndfError(f"demo {stem}: expected {npz_path.name} and {json_path.name}; is this a demo folder?")
    meta = json.loads(json_path.read_text())
    if meta.get("format") != FORMAT:
        raise LndfError(f"demo {json_path}: unknown format {meta.get('format')!r} (expected {FORMAT})")
    with np.load(npz_path) as z:
        a = {k: z[k] for k in z.files}
    t = meta["trajectory"]
    from lndf.sim.checks import PlaceResult

    traj = Trajectory(
        fps=t["fps"], time_s=a["traj_time_s"], T_world_tcp=a["traj_T_world_tcp"],
        gripper_opening_m=a["traj_gripper_opening_m"], action=a["traj_action"], T_world_obj=a["traj_T_world_obj"],
        qpos=a["traj_qpos"], qvel=a["traj_qvel"], phase=list(t["phase"]),
        contacts=[[tuple(c) for c in frame] for frame in t["contacts"]], success=t["success"],
        grasp_success=t["grasp_success"], place_success=t["place_success"],
        place_result=None if t["place_result"] is None else PlaceResult(**t["place_result"]),
        reason=t["reason"], info=t["info"],
    )
    cams = [Camera(c["name"], np.asarray(c["T_world_cam"]), c["width"], c["height"], c["fovy_deg"], c["near_m"],
                   c["far_m"]) for c in meta["cameras"]]
    return Demo(task=meta["task"], object_ref=meta["object"], pose_kind=meta["pose_kind"],
                T_world_obj_start=a["T_world_obj_start"], cloud_world=a["cloud_world"], cameras=cams,
                T_world_tcp_grasp=a["T_world_tcp_grasp"], T_world_obj_place=a.get("T_world_obj_place"),
                T_world_fixture=a.get("T_world_fixture"), grasp_check=meta["grasp_check"],
                place_check=meta["place_check"], trajectory=traj, info=meta["info"])
