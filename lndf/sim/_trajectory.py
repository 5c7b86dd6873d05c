"""Teleoperation-free trajectories: keyposes -> a physically simulated pick-and-place.

Keyposes: pre-grasp (``pregrasp_m`` back along the approach axis), grasp, close, lift (world
+z), transport to pre-place, place, release, retreat (back along the approach axis). The
mocap target moves between keyposes in straight lines (position) and slerps (orientation) at
bounded speed; physics runs at the scene's 2 ms step and a frame is recorded every
``1 / fps`` s: TCP pose, gripper opening, commanded action, object pose, full ``qpos``/``qvel``
(enough to re-render any camera later), object contacts and the phase label.

Pre-place offsets: on the rack, ``preplace_m`` out along the peg (the handle slides on from the
tip; the hand first turns to the final orientation a further ``rack_staging_m`` out); on the
shelf, ``preplace_m`` above the plate. By default the place keyposes are
re-derived after the lift from the object's measured pose in the hand, so the object (not the
hand) reaches ``T_world_obj_place``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from lndf.errors import ParameterError
from lndf.geometry import check_rigid, invert_T, quat_wxyz_from_matrix
from lndf.sim._checks import GraspCheckConfig, PlaceCheckConfig, PlaceResult, judge_place
from lndf.sim._gripper import MAX_OPENING_M
from lndf.sim._scene import RACK_PEG_BASE_RACK, RACK_PEG_TIP_RACK, T_WORLD_RACK, Scene

__all__ = ["TrajectoryConfig", "Trajectory", "Waypoint", "plan_waypoints", "simulate_trajectory", "PHASES"]

PHASES = ("pregrasp", "approach", "close", "lift", "transport", "place", "release", "retreat", "hold")


@dataclass(frozen=True)
class TrajectoryConfig:
    fps: float = 20.0
    pregrasp_m: float = 0.10
    lift_m: float = 0.10
    preplace_m: float = 0.15
    retreat_m: float = 0.10
    rack_staging_m: float = 0.10
    """Rack only: the orientation is reached this much further out along the peg than pre-place."""
    max_speed_m_s: float = 0.3
    max_angular_speed_rad_s: float = 2.0
    min_segment_s: float = 0.3
    close_s: float = 0.6
    release_s: float = 0.5
    release_gap_m: float = 0.03
    """On release the fingers open to the grasped width plus this, not fully."""
    settle_s: float = 0.5
    """After the retreat (place) or the lift (grasp-only), before judging."""
    replan_place: bool = True
    """After the lift, re-derive the place keyposes from the object's measured pose in the hand
    (closing and lifting shift it by millimetres, and a handle on a 17 mm peg in a 20 mm hole
    has little play); False follows ``T_world_tcp_place`` as given."""

    def validate(self) -> None:
        if not 1.0 <= self.fps <= 100.0:
            raise ParameterError(f"fps must be in [1, 100], got {self.fps}")


@dataclass(frozen=True)
class Waypoint:
    """Reach ``T_world_tcp`` by the end of the segment with the gripper ``closed`` or open."""

    phase: str
    T_world_tcp: np.ndarray
    closed: bool
    duration_s: float | None = None
    """None: from the distance and the speed limits."""


@dataclass
class Trajectory:
    """A recorded episode; arrays are per frame (F frames at ``fps``)."""

    fps: float
    time_s: np.ndarray
    T_world_tcp: np.ndarray
    gripper_opening_m: np.ndarray
    action: np.ndarray
    """(F, 8): commanded TCP position (3), quaternion wxyz (4), commanded opening (m)."""
    T_world_obj: np.ndarray
    qpos: np.ndarray
    qvel: np.ndarray
    phase: list[str]
    contacts: list[list[tuple[str, str, float]]]
    """Per frame: (geom1, geom2, normal force N) for every contact touching the object."""
    success: bool
    grasp_success: bool
    place_success: bool | None
    place_result: PlaceResult | None = None
    reason: str = "ok"
    info: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.time_s)


def _offset(T: np.ndarray, d_world: np.ndarray) -> np.ndarray:
    out = T.copy()
    out[:3, 3] += d_world
    return out


def peg_direction_world() -> np.ndarray:
    a = T_WORLD_RACK[:3, :3] @ (RACK_PEG_TIP_RACK - RACK_PEG_BASE_RACK)
    return a / np.linalg.norm(a)


def plan_waypoints(T_world_tcp_grasp: np.ndarray, T_world_tcp_place: np.ndarray | None, fixture: str,
                   config: TrajectoryConfig | None = None) -> tuple[np.ndarray, list[Waypoint]]:
    """Start pose (pre-grasp) and the waypoints of a pick (and place) episode."""
    cfg = config or TrajectoryConfig()
    G = check_rigid(T_world_tcp_grasp, "T_world_tcp_grasp")
    pre = _offset(G, -cfg.pregrasp_m * G[:3, 2])
    lift = _offset(G, [0.0, 0.0, cfg.lift_m])
    wps = [Waypoint("approach", G, False), Waypoint("close", G, True, cfg.close_s), Waypoint("lift", lift, True)]
    if T_world_tcp_place is None:
        wps.append(Waypoint("hold", lift, True, cfg.settle_s))
        return pre, wps
    P = check_rigid(T_world_tcp_place, "T_world_tcp_place")
    if fixture == "rack":
        d = cfg.preplace_m * peg_direction_world()
    elif fixture == "shelf":
        d = np.array([0.0, 0.0, cfg.preplace_m])
    else:
        raise ParameterError("a placement needs a scene fixture ('rack' or 'shelf')")
    pre_place = _offset(P, d)
    retreat = _offset(P, -cfg.retreat_m * P[:3, 2])
    if fixture == "rack":
        # Turn to the final orientation well out along the peg first, then come in along it,
        # so the swinging handle cannot strike the peg's tip.
        wps.append(Waypoint("transport", _offset(pre_place, cfg.rack_staging_m * peg_direction_world()), True))
    wps += [Waypoint("transport", pre_place, True), Waypoint("place", P, True),
            Waypoint("release", P, False, cfg.release_s), Waypoint("retreat", retreat, False),
            Waypoint("hold", retreat, False, cfg.settle_s)]
    return pre, wps


def _segment_duration(A: np.ndarray, B: np.ndarray, cfg: TrajectoryConfig) -> float:
    dist = float(np.linalg.norm(B[:3, 3] - A[:3, 3]))
    ang = float(Rotation.from_matrix(A[:3, :3].T @ B[:3, :3]).magnitude())
    return max(cfg.min_segment_s, dist / cfg.max_speed_m_s, ang / cfg.max_angular_speed_rad_s)


def simulate_trajectory(scene: Scene, T_world_obj_start: np.ndarray, T_world_tcp_grasp: np.ndarray,
                        T_world_tcp_place: np.ndarray | None = None, *, object_held: bool = False,
                        T_world_obj_place: np.ndarray | None = None, config: TrajectoryConfig | None = None,
                        place_config: PlaceCheckConfig | None = None) -> Trajectory:
    """Run the episode in ``scene``. ``object_held``: the object floats (arbitrary pose) and is
    held in place until the fingers have closed. ``T_world_obj_place`` is the intended object
    placement used to judge the place (defaults to where the grasp would carry it)."""
    cfg = config or TrajectoryConfig()
    cfg.validate()
    T_obj0 = check_rigid(T_world_obj_start, "T_world_obj_start")
    start, wps = plan_waypoints(T_world_tcp_grasp, T_world_tcp_place, scene.config.fixture, cfg)
    if T_world_tcp_place is not None and T_world_obj_place is None:
        T_world_obj_place = T_world_tcp_place @ invert_T(T_world_tcp_grasp) @ T_obj0
    scene.reset(T_obj0, start, opening_m=MAX_OPENING_M)
    if object_held:
        scene.hold_object(True)
    dt = scene.model.opt.timestep
    steps_per_frame = max(1, int(round(1.0 / (cfg.fps * dt))))
    frame_dt = steps_per_frame * dt
    rec = {k: [] for k in ("t", "tcp", "open", "act", "obj", "qpos", "qvel", "phase", "contacts")}
    grip_cmd = MAX_OPENING_M

    def record(phase: str, target: np.ndarray) -> None:
        d = scene.data
        rec["t"].append(float(d.time))
        rec["tcp"].append(scene.tcp_pose())
        rec["open"].append(scene.gripper_opening())
        rec["act"].append(np.concatenate([target[:3, 3], quat_wxyz_from_matrix(target[:3, :3]), [grip_cmd]]))
        rec["obj"].append(scene.object_pose())
        rec["qpos"].append(d.qpos.copy())
        rec["qvel"].append(d.qvel.copy())
        rec["phase"].append(phase)
        rec["contacts"].append([(c.geom1, c.geom2, round(c.normal_force_n, 4)) for c in scene.contacts()
                                if "object" in (c.kind1, c.kind2)])

    record("pregrasp", start)
    current = start
    grasp_ok = None
    grasp_opening = None
    reason = "ok"
    k = 0
    while k < len(wps):
        wp = wps[k]
        k += 1
        duration = wp.duration_s if wp.duration_s is not None else _segment_duration(current, wp.T_world_tcp, cfg)
        n_frames = max(1, int(np.ceil(duration / frame_dt)))
        slerp = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([current[:3, :3], wp.T_world_tcp[:3, :3]])))
        if wp.closed:
            grip_cmd = 0.0
            scene.set_grip(True)
        else:
            # Release only a little wider than the grasp, so fingers do not sweep the object.
            grip_cmd = MAX_OPENING_M if grasp_opening is None else min(MAX_OPENING_M, grasp_opening + cfg.release_gap_m)
            scene.set_grip_width(grip_cmd)
        if wp.phase == "lift" and object_held:
            scene.hold_object(False)
        n_steps = n_frames * steps_per_frame
        u = (np.arange(1, n_steps + 1)) / n_steps
        u = 0.5 - 0.5 * np.cos(np.pi * u)  # smooth start and stop
        rotations = slerp(u).as_matrix()
        positions = (1 - u)[:, None] * current[:3, 3] + u[:, None] * wp.T_world_tcp[:3, 3]

        def on_step(i: int, phase=wp.phase, rotations=rotations, positions=positions) -> None:
            if (i + 1) % steps_per_frame == 0:
                T = np.eye(4)
                T[:3, :3] = rotations[i]
                T[:3, 3] = positions[i]
                record(phase, T)

        scene.follow_tcp_path(positions, rotations, on_step)
        current = wp.T_world_tcp
        if wp.phase == "close":
            grasp_opening = scene.gripper_opening()
        if wp.phase == "lift":
            forces = scene.pad_object_contact()
            grasp_ok = all(v >= GraspCheckConfig().min_pad_force_n for v in forces.values())
            if not grasp_ok:
                reason = "grasp_failed"
            elif T_world_tcp_place is not None and cfg.replan_place:
                # Re-derive the place keyposes from where the object actually sits in the hand.
                T_tcp_obj = invert_T(scene.tcp_pose()) @ scene.object_pose()
                _, replanned = plan_waypoints(T_world_tcp_grasp, T_world_obj_place @ invert_T(T_tcp_obj),
                                              scene.config.fixture, cfg)
                wps = wps[:k] + [w for w in replanned if w.phase not in ("approach", "close", "lift")]
    place_ok = None
    place_res = None
    if T_world_tcp_place is not None:
        place_res = judge_place(scene, T_world_obj_place, PlaceResult(False, "ok"), place_config)
        place_ok = place_res.success
        if reason == "ok" and not place_ok:
            reason = f"place_{place_res.reason}"
    success = bool(grasp_ok) and (place_ok is None or place_ok)
    return Trajectory(
        fps=1.0 / frame_dt, time_s=np.array(rec["t"]), T_world_tcp=np.stack(rec["tcp"]),
        gripper_opening_m=np.array(rec["open"]), action=np.stack(rec["act"]), T_world_obj=np.stack(rec["obj"]),
        qpos=np.stack(rec["qpos"]), qvel=np.stack(rec["qvel"]), phase=rec["phase"], contacts=rec["contacts"],
        success=success, grasp_success=bool(grasp_ok), place_success=place_ok, place_result=place_res, reason=reason,
        info={"steps_per_frame": steps_per_frame, "timestep_s": dt, "object_held": bool(object_held)},
    )
