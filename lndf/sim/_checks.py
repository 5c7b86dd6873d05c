"""Grasp and place success checks (definitions in docs/sim.md; stricter than the reference code's).

``grasp_check``: the open gripper appears at ``T_world_tcp`` around the object (held still); a
start in penetration beyond ``penetration_tol_m`` fails. The fingers close with the capped
force, the object is let go (object-table contact off, gravity on), held, lifted and shaken;
success needs both pads on the object and the object still in the hand. Then the release
check: the fingers re-open and the object must leave them (a trapped, interpenetrating object
stays and fails).

``place_check``: the object appears at ``T_world_obj`` with the gripper out of the way and is
released with physics for ``duration_s``; success = touching the rack/shelf, not touching
table or floor, near the target, and for the shelf upright within ``upright_tol_deg``. The
reference's lax variant (fixture contact with at most 20 N, nothing else) is reported too.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from lndf.errors import ParameterError
from lndf.geometry import check_rigid, invert_T, rotation_about_axis, rotation_angle_deg
from lndf.sim._gripper import MAX_OPENING_M
from lndf.sim._scene import Scene

__all__ = ["GraspCheckConfig", "GraspResult", "PlaceCheckConfig", "PlaceResult", "grasp_check", "place_check", "judge_place",
           "start_penetration", "describe_outcome"]


@dataclass(frozen=True)
class GraspCheckConfig:
    """Timing and thresholds of the grasp check (seconds, metres, degrees)."""

    penetration_tol_m: float = 0.003
    """Allowed start overlap of gripper and object hulls (hulls are within ~1.5 mm of the mesh)."""
    close_s: float = 0.5
    hold_s: float = 0.4
    lift_m: float = 0.05
    lift_s: float = 0.3
    shake_s: float = 0.5
    shake_amplitude_m: float = 0.015
    shake_amplitude_rad: float = 0.15
    shake_cycles: float = 2.0
    release_s: float = 0.4
    min_pad_force_n: float = 0.2
    max_slip_m: float = 0.03
    max_slip_deg: float = 30.0


@dataclass
class GraspResult:
    success: bool
    reason: str
    """'ok', 'start_in_penetration', 'gripper_in_table', 'no_contact', 'one_pad_contact',
    'dropped', 'slipped', 'not_released'."""
    held: bool = False
    released: bool = False
    start_penetration_m: float = 0.0
    pad_force_n: dict[str, float] = field(default_factory=dict)
    pad_force_after_shake_n: dict[str, float] = field(default_factory=dict)
    opening_after_close_m: float = 0.0
    slip_m: float = 0.0
    slip_deg: float = 0.0
    pad_force_after_release_n: dict[str, float] = field(default_factory=dict)
    sim_time_s: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class PlaceCheckConfig:
    duration_s: float = 2.0
    penetration_tol_m: float = 0.003
    max_displacement_m: float | None = None
    """How far the object may end from the target; None: 0.2 m on the rack (a hung mug slides
    down the tilted peg to the pole, up to the peg's length) and 0.05 m on the shelf."""
    upright_tol_deg: float = 15.0
    lax_max_force_n: float = 20.0
    """The reference's force bound for its (lax) place success."""


@dataclass
class PlaceResult:
    success: bool
    reason: str
    """'ok', 'start_in_penetration', 'no_fixture_contact' (rack: not on the peg), 'touches_table',
    'moved', 'not_upright'."""
    success_lax: bool = False
    """The reference's criterion: touching the fixture with <= 20 N, nothing else checked."""
    fixture_contact: bool = False
    table_contact: bool = False
    fixture_force_n: float = 0.0
    max_fixture_force_n: float = 0.0
    start_penetration_m: float = 0.0
    displacement_m: float = 0.0
    rotation_deg: float = 0.0
    upright_angle_deg: float = 0.0
    sim_time_s: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def start_penetration(scene: Scene, kinds_a: tuple[str, ...], kinds_b: tuple[str, ...]) -> float:
    """Deepest current overlap (m, >= 0) between geoms of ``kinds_a`` and ``kinds_b``."""
    deepest = 0.0
    for c in scene.contacts():
        if (c.kind1 in kinds_a and c.kind2 in kinds_b) or (c.kind2 in kinds_a and c.kind1 in kinds_b):
            deepest = max(deepest, c.penetration_m)
    return deepest


def _object_in_tcp(scene: Scene) -> np.ndarray:
    return invert_T(scene.tcp_pose()) @ scene.object_pose()


def grasp_check(scene: Scene, T_world_obj: np.ndarray, T_world_tcp: np.ndarray,
                config: GraspCheckConfig | None = None) -> GraspResult:
    """Simulate a grasp of the scene's object at ``T_world_obj`` with the TCP at ``T_world_tcp``."""
    cfg = config or GraspCheckConfig()
    T_world_obj = check_rigid(T_world_obj, "T_world_obj")
    T_world_tcp = check_rigid(T_world_tcp, "T_world_tcp")
    dt = scene.model.opt.timestep
    steps = lambda s: max(1, int(round(s / dt)))  # noqa: E731
    scene.reset(T_world_obj, T_world_tcp, opening_m=MAX_OPENING_M)
    scene.set_object_table_contact(False)
    pen = start_penetration(scene, ("pad", "gripper"), ("object",))
    res = GraspResult(False, "ok", start_penetration_m=pen)
    if pen > cfg.penetration_tol_m:
        res.reason = "start_in_penetration"
        return res
    pen_table = start_penetration(scene, ("pad", "gripper"), ("table",))
    if pen_table > cfg.penetration_tol_m:
        res.reason = "gripper_in_table"
        res.start_penetration_m = pen_table
        return res

    # Weightless while the fingers close, so they can centre it; then gravity acts on it.
    scene.set_object_weightless(True)
    scene.set_grip(True)
    scene.step(steps(cfg.close_s))
    res.opening_after_close_m = scene.gripper_opening()
    scene.set_object_weightless(False)
    scene.step(steps(cfg.hold_s))
    res.pad_force_n = scene.pad_object_contact()
    T_tcp_obj_held = _object_in_tcp(scene)

    # Lift, then shake: translate along world x, y, z and rock about the approach axis.
    T0 = scene.tcp_pose()
    n_lift = steps(cfg.lift_s)
    frac = np.arange(1, n_lift + 1) / n_lift
    positions = np.repeat(T0[None, :3, 3], n_lift, axis=0)
    positions[:, 2] += cfg.lift_m * frac
    scene.follow_tcp_path(positions, np.repeat(T0[None, :3, :3], n_lift, axis=0))
    T_lift = T0.copy()
    T_lift[2, 3] += cfg.lift_m
    n_shake = steps(cfg.shake_s)
    phase = 2 * np.pi * cfg.shake_cycles * np.arange(1, n_shake + 1) / n_shake
    positions = T_lift[:3, 3] + cfg.shake_amplitude_m * np.column_stack(
        [np.sin(phase), np.sin(phase + 2.1), np.sin(phase + 4.2)])
    rotations = np.stack([T_lift[:3, :3] @ rotation_about_axis([0, 0, 1], cfg.shake_amplitude_rad * np.sin(p))
                          for p in phase])
    scene.follow_tcp_path(positions, rotations)
    scene.command_gripper(T_lift)
    scene.step(steps(0.1))
    res.pad_force_after_shake_n = scene.pad_object_contact()
    T_tcp_obj = _object_in_tcp(scene)
    res.slip_m = float(np.linalg.norm(T_tcp_obj[:3, 3] - T_tcp_obj_held[:3, 3]))
    res.slip_deg = rotation_angle_deg(T_tcp_obj[:3, :3], T_tcp_obj_held[:3, :3])

    forces = res.pad_force_after_shake_n
    touching = [forces[s] >= cfg.min_pad_force_n for s in ("left", "right")]
    if not any(touching):
        held_before = min(res.pad_force_n.values()) >= cfg.min_pad_force_n
        res.reason = "dropped" if held_before else "no_contact"
    elif not all(touching):
        res.reason = "one_pad_contact"
    elif res.slip_m > cfg.max_slip_m or res.slip_deg > cfg.max_slip_deg:
        res.reason = "slipped"
    else:
        res.held = True
    if res.held:
        scene.set_grip(False)
        scene.step(steps(cfg.release_s))
        res.pad_force_after_release_n = scene.pad_object_contact()
        still = [res.pad_force_after_release_n[s] >= cfg.min_pad_force_n for s in ("left", "right")]
        res.released = not all(still)
        if not res.released:
            res.reason = "not_released"
    res.success = res.held and res.released
    res.sim_time_s = float(scene.data.time)
    return res


def place_check(scene: Scene, T_world_obj: np.ndarray, config: PlaceCheckConfig | None = None) -> PlaceResult:
    """Release the object at the placement pose ``T_world_obj`` (gripper parked) and judge."""
    cfg = config or PlaceCheckConfig()
    T_target = check_rigid(T_world_obj, "T_world_obj")
    if scene.config.fixture == "none":
        raise ParameterError("place_check needs a scene with a fixture ('rack' or 'shelf')")
    scene.reset(T_target)
    pen = start_penetration(scene, ("object",), ("fixture",))
    res = PlaceResult(False, "ok", start_penetration_m=pen)
    if pen > cfg.penetration_tol_m:
        res.reason = "start_in_penetration"
        return res
    dt = scene.model.opt.timestep
    n = max(1, int(round(cfg.duration_s / dt)))
    chunk = max(1, n // 20)
    max_force = 0.0
    done = 0
    while done < n:
        k = min(chunk, n - done)
        scene.step(k)
        done += k
        max_force = max(max_force, _fixture_force(scene))
    judge_place(scene, T_target, res, cfg)
    res.max_fixture_force_n = max(max_force, res.fixture_force_n)
    res.sim_time_s = float(scene.data.time)
    return res


def judge_place(scene: Scene, T_target: np.ndarray, res: PlaceResult, cfg: PlaceCheckConfig | None = None) -> PlaceResult:
    """Fill ``res`` from the scene's current state: contacts, displacement, uprightness, verdict."""
    cfg = cfg or PlaceCheckConfig()
    contacts = scene.contacts()
    # On the rack the object must hang on the peg (resting against the pole alone is not hanging).
    support = ("rack_peg",) if scene.config.fixture == "rack" else ("shelf_plate", "shelf_wall")
    res.fixture_contact = any({c.kind1, c.kind2} == {"object", "fixture"} and (c.geom1 in support or c.geom2 in support)
                              for c in contacts)
    res.table_contact = any({c.kind1, c.kind2} in ({"object", "table"}, {"object", "floor"}) for c in contacts)
    res.fixture_force_n = _fixture_force(scene)
    T_end = scene.object_pose()
    res.displacement_m = float(np.linalg.norm(T_end[:3, 3] - T_target[:3, 3]))
    res.rotation_deg = rotation_angle_deg(T_end[:3, :3], T_target[:3, :3])
    res.upright_angle_deg = float(np.degrees(np.arccos(np.clip(T_end[2, 2], -1.0, 1.0))))
    max_disp = cfg.max_displacement_m
    if max_disp is None:
        max_disp = 0.2 if scene.config.fixture == "rack" else 0.05
    res.success_lax = res.fixture_contact and res.fixture_force_n <= cfg.lax_max_force_n
    if not res.fixture_contact:
        res.reason = "no_fixture_contact"
    elif res.table_contact:
        res.reason = "touches_table"
    elif res.displacement_m > max_disp:
        res.reason = "moved"
    elif scene.config.fixture == "shelf" and res.upright_angle_deg > cfg.upright_tol_deg:
        res.reason = "not_upright"
    else:
        res.success = True
    return res


def _fixture_force(scene: Scene) -> float:
    return float(sum(c.normal_force_n for c in scene.contacts() if {c.kind1, c.kind2} == {"object", "fixture"}))



def describe_outcome(result: GraspResult | PlaceResult, config: GraspCheckConfig | PlaceCheckConfig | None = None) -> str:
    """One sentence for a person: what the grasp or place check found and by how much (the
    reason codes are for programs; this is what the studio shows)."""
    mm = lambda m: f"{m * 1000:.1f} mm"  # noqa: E731
    if isinstance(result, GraspResult):
        cfg = config if isinstance(config, GraspCheckConfig) else GraspCheckConfig()
        forces = result.pad_force_after_shake_n or result.pad_force_n
        force_text = ", ".join(f"{side} {forces[side]:.2f} N" for side in ("left", "right") if side in forces)
        sentences = {
            "ok": "Grasp holds: both pads kept the object through the lift and shake, and it came free on release.",
            "start_in_penetration": f"The open gripper starts {mm(result.start_penetration_m)} inside the object "
                                    f"(at most {mm(cfg.penetration_tol_m)}): move it out or open it wider.",
            "gripper_in_table": f"The gripper starts {mm(result.start_penetration_m)} inside the table "
                                f"(at most {mm(cfg.penetration_tol_m)}): raise it or approach from another side.",
            "no_contact": f"The fingers closed on nothing: no pad touched the object ({force_text}; "
                          f"{cfg.min_pad_force_n:.1f} N needed). Put the object between the fingers.",
            "dropped": f"The object was held, then dropped in the lift or shake ({force_text} after it): "
                       "grasp nearer its centre or across a thicker part.",
            "one_pad_contact": f"Only one pad touches the object after the shake ({force_text}; "
                               f"{cfg.min_pad_force_n:.1f} N needed on each): centre the object between the fingers.",
            "slipped": f"The object slipped {mm(result.slip_m)} and {result.slip_deg:.0f} deg in the hand "
                       f"(at most {mm(cfg.max_slip_m)} and {cfg.max_slip_deg:.0f} deg): grasp deeper or across the wall.",
            "not_released": "The object stays stuck between the fingers after they open "
                            "(trapped, or interpenetrating the pads): grasp where the fingers can let go.",
        }
    elif isinstance(result, PlaceResult):
        cfg = config if isinstance(config, PlaceCheckConfig) else PlaceCheckConfig()
        sentences = {
            "ok": f"Placement holds: the object rests on the fixture, {mm(result.displacement_m)} from where it was put.",
            "start_in_penetration": f"The object starts {mm(result.start_penetration_m)} inside the fixture "
                                    f"(at most {mm(cfg.penetration_tol_m)}): move the placement out of it.",
            "no_fixture_contact": "After release the object does not rest on the fixture"
                                  f" (it moved {mm(result.displacement_m)}): put it on the peg or the plate.",
            "touches_table": f"After release the object touches the table or the floor (it moved "
                             f"{mm(result.displacement_m)}): it fell off the fixture.",
            "moved": f"The object moved {mm(result.displacement_m)} after release (at most "
                     + (mm(cfg.max_displacement_m) if cfg.max_displacement_m is not None else "50 mm on a shelf, 200 mm on the rack")
                     + "): put it where it can rest.",
            "not_upright": f"The object ends {result.upright_angle_deg:.0f} deg from upright "
                           f"(at most {cfg.upright_tol_deg:.0f} deg): place it standing.",
        }
    else:
        raise ParameterError(f"describe_outcome takes a GraspResult or a PlaceResult, got {type(result).__name__}")
    return sentences.get(result.reason, f"The check failed: {result.reason}.")
