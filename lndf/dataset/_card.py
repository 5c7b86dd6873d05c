"""The dataset card: what the dataset is, how it was made and how to load it."""

from __future__ import annotations

import json
from collections import Counter

from lndf.dataset._layout import policy_names

__all__ = ["card_description", "readme"]


def card_description(summary: dict) -> str:
    """Markdown body (also pushed as lerobot's ``dataset_description``)."""
    classes = ", ".join(f"{c} ({n})" for c, n in sorted(Counter(summary["object_classes"]).items()))
    tasks = ", ".join(sorted(set(summary["tasks"])))
    cams = ", ".join(summary["cameras"]) or "none (the MuJoCo state is stored; re-render any camera)"
    ok = sum(bool(s) for s in summary["success"])
    names = policy_names(summary.get("rotation", "quat"))
    if summary.get("rotation", "quat") == "rot6d":
        rotations = ("Orientations are the rotation matrix's first two columns (the continuous 6-D "
                     "representation of Zhou et al., CVPR 2019).")
        unit = "metres, world frame"
    else:
        rotations = "Every quaternion is sign-continuous along its episode, and the action's on the state's sign."
        unit = "metres, world frame, quaternion w x y z"
    lines = [
        f"Teleoperation-free pick-and-place demonstrations made with lndf-studio in "
        f"MuJoCo: {summary['episodes']} episodes, {summary['frames']} frames at {summary['fps']} fps, task(s) "
        f"{tasks}; objects {classes}.",
        "",
        "Each episode is a grasp (and placement) chosen from the object's geometry or transferred with Local "
        "Neural Descriptor Fields, turned into a trajectory (pre-grasp, approach, close, lift, transport, "
        "place, release, retreat) and simulated with physics; the recorded frames are what happened in "
        f"simulation. {ok} of {summary['episodes']} episodes succeeded in simulation (see `lndf/episodes.parquet`).",
        "",
        f"- `observation.state` (float32): {', '.join(names['observation.state'])} ({unit}).",
        f"- `observation.environment_state` (float32): {', '.join(names['observation.environment_state'])} "
        "(the object's pose).",
        f"- `action` (float32): {', '.join(names['action'])}. {rotations}",
        "- `next.done` (bool): the episode's last frame; `next.success` (bool): the last frame of an episode "
        "that succeeded in simulation.",
        "- `task`: the instruction in words (e.g. \"grasp a mug by its rim and hang it by the handle on the rack "
        "peg\"); the task id is in `lndf/episodes.parquet`.",
        f"- `observation.images.*`: {cams}.",
        *(["- `observation.depth.*`: metric depth of the same cameras (lerobot's depth video, read back in mm)."]
          if summary.get("depth") else []),
        "- `lndf.*` (not policy inputs): exact float64 TCP and object poses (4x4 row-major), opening, "
        "commanded action, simulation time, full MuJoCo `qpos`/`qvel` per frame, phase index, episode uid.",
        "- `lndf/episodes.parquet`: per episode (keyed by `episode_index`): object id, class, mesh file "
        "(`lndf/objects/*.obj`, canonical frame, unscaled), scale, start pose, grasp and placement keyposes, "
        "fixture frame, success flags and the observed segmented point cloud (world frame).",
        "",
        "Load for training with `LeRobotDataset(repo_id, root=...)`; load the full demo records with "
        "`lndf.dataset.load_demos(folder)`.",
    ]
    return "\n".join(lines)


def readme(summary: dict, repo_id: str) -> str:
    """README.md for the dataset folder (front matter like lerobot's card)."""
    front = {"license": summary.get("license", "apache-2.0"), "task_categories": ["robotics"],
             "tags": ["LeRobot", "lndf", "simulation", "mujoco", *sorted(set(summary["tasks"]))],
             "configs": [{"config_name": "default", "data_files": "data/*/*.parquet"}]}
    yaml = "\n".join(f"{k}: {json.dumps(v)}" for k, v in front.items())
    return f"---\n{yaml}\n---\n\n# {repo_id}\n\n{card_description(summary)}\n"
