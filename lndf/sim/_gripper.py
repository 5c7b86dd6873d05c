"""A free-floating Franka-Panda-like parallel-jaw hand built from primitive geoms.

Frames (docs/sim.md): the hand frame's origin is the flange; +z points from the palm toward the
fingertips (approach), +y is the finger-closing axis. The TCP sits ``TCP_OFFSET_M`` along +z,
midway between the finger pads, with the same axes.

Driving: a mocap body (``gripper_mocap``) is welded to the hand's free joint, so setting the
mocap pose moves the hand with bounded, compliant force (the weld is a soft constraint) and
contacts push back on it. The hand and fingers have gravity compensation, so the weld only
carries contact and inertial loads.

Fingers: two slide joints (0-0.04 m each, pad faces at +/- q from the TCP) coupled by a joint
equality, driven by one stiff position actuator on their mean (a fixed tendon). The target
for "closed" lies below the joint range and the force is capped by ``forcerange``, so the
squeeze is the cap at every object width (with a target inside the range the force would depend
on the width); the target is ramped at ``FINGER_SPEED_M_S`` so fingers close at a realistic
speed.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco

from lndf.errors import ParameterError

__all__ = [
    "TCP_OFFSET_M",
    "MAX_OPENING_M",
    "GripperConfig",
    "add_gripper",
]

TCP_OFFSET_M = 0.1034
"""Flange -> TCP along +z (Franka's grasp target)."""
MAX_OPENING_M = 0.08
FINGER_TRAVEL_M = MAX_OPENING_M / 2
FINGER_BASE_Z_M = 0.0584
"""Flange -> finger base along +z (Franka hand)."""
FINGER_LENGTH_M = 0.054
FINGER_HALF_X_M = 0.0095
FINGER_THICKNESS_M = 0.015
PAD_THICKNESS_M = 0.003
PAD_HALF_Z_M = 0.0095
PALM_HALF_M = (0.031, 0.102, 0.027)
"""Palm box half sizes (x, y, z): the Franka hand is about 6.3 x 20.4 x 5.8 cm."""
_CLOSE_TARGET_M = -0.01
FINGER_DAMPING = 10.0
FINGER_SPEED_M_S = 0.1
"""The actuator's target moves at most this fast per finger (``Scene`` ramps it each step): a
finger driven straight at its capped force reached 1.5 m/s and passed through a 4 mm mug
wall in two steps, and heavy joint damping instead left the squeeze above the cap."""


@dataclass(frozen=True)
class GripperConfig:
    """Gripper physics."""

    grip_force_n: float = 40.0
    """Squeeze of each pad on the object (N), the same at every width."""
    hand_mass_kg: float = 0.73
    finger_mass_kg: float = 0.015
    pad_friction: float = 1.0
    weld_solref: tuple[float, float] = (0.01, 1.0)
    """Mocap weld stiffness (time constant s, damping ratio)."""

    def validate(self) -> None:
        if not 1.0 <= self.grip_force_n <= 200.0:
            raise ParameterError(f"grip_force_n must be in [1, 200] N, got {self.grip_force_n}")
        if self.pad_friction <= 0:
            raise ParameterError("pad_friction must be positive")


def add_gripper(spec: mujoco.MjSpec, config: GripperConfig, contype: int, conaffinity: int, group: int = 2) -> None:
    """Add the hand (body ``hand`` with a free joint), its fingers, pads, coupling, actuator
    (``grip``) and the mocap weld (``gripper_mocap``) to ``spec``."""
    config.validate()
    world = spec.worldbody
    mocap = world.add_body(name="gripper_mocap", mocap=True, pos=[0, 0, 1.0])
    mocap.add_site(name="gripper_mocap_site", size=[0.005, 0.005, 0.005], group=5)

    hand = world.add_body(name="hand", pos=[0, 0, 1.0], gravcomp=1.0)
    hand.add_freejoint(name="hand_free")
    hand.explicitinertial = True
    hand.mass = config.hand_mass_kg
    hand.ipos = [0, 0, 0.03]
    hand.inertia = [2.5e-3, 1.0e-3, 2.5e-3]
    common = dict(contype=contype, conaffinity=conaffinity, group=group, condim=3,
                  friction=[0.8, 0.005, 0.0001], rgba=[0.85, 0.85, 0.88, 1.0])
    hand.add_geom(name="palm", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(PALM_HALF_M),
                  pos=[0, 0, FINGER_BASE_Z_M - PALM_HALF_M[2]], **common)
    hand.add_geom(name="flange", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.035, 0.002],
                  pos=[0, 0, 0.002], contype=0, conaffinity=0, group=group, rgba=[0.3, 0.3, 0.3, 1])
    hand.add_site(name="tcp", pos=[0, 0, TCP_OFFSET_M], size=[0.004, 0.004, 0.004], group=5)

    finger_len_half = FINGER_LENGTH_M / 2
    for side, sign in (("left", 1.0), ("right", -1.0)):
        finger = hand.add_body(name=f"finger_{side}", pos=[0, 0, FINGER_BASE_Z_M], gravcomp=1.0)
        finger.add_joint(name=f"finger_{side}_joint", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, sign, 0],
                         range=[0.0, FINGER_TRAVEL_M], limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                         solref_limit=[0.004, 1.0], damping=FINGER_DAMPING, armature=0.05)
        finger.explicitinertial = True
        finger.mass = config.finger_mass_kg
        finger.inertia = [2e-6, 2e-6, 1e-6]
        finger.ipos = [0, sign * (PAD_THICKNESS_M + FINGER_THICKNESS_M / 2), finger_len_half]
        finger.add_geom(name=f"finger_{side}", type=mujoco.mjtGeom.mjGEOM_BOX,
                        size=[FINGER_HALF_X_M, FINGER_THICKNESS_M / 2, finger_len_half],
                        pos=[0, sign * (PAD_THICKNESS_M + FINGER_THICKNESS_M / 2), finger_len_half], **common)
        finger.add_geom(name=f"pad_{side}", type=mujoco.mjtGeom.mjGEOM_BOX,
                        size=[FINGER_HALF_X_M, PAD_THICKNESS_M / 2, PAD_HALF_Z_M],
                        pos=[0, sign * PAD_THICKNESS_M / 2, TCP_OFFSET_M - FINGER_BASE_Z_M],
                        contype=contype, conaffinity=conaffinity, group=group, condim=4, priority=1,
                        friction=[config.pad_friction, 0.02, 0.0001], solref=[0.01, 1.0],
                        solimp=[0.95, 0.99, 0.001, 0.5, 2.0], rgba=[0.15, 0.15, 0.15, 1.0])

    spec.add_equality(name="finger_coupling", type=mujoco.mjtEq.mjEQ_JOINT,
                      name1="finger_left_joint", name2="finger_right_joint", data=[0, 1, 0, 0, 0] + [0] * 7,
                      solref=[0.005, 1.0])
    tendon = spec.add_tendon(name="finger_opening")
    tendon.wrap_joint("finger_left_joint", 0.5)
    tendon.wrap_joint("finger_right_joint", 0.5)
    # Tendon length = opening per side. Force on the tendon splits 1:1 over the two fingers
    # (coefficients 0.5), so a tendon force of 2F squeezes each pad with F.
    grip = spec.add_actuator(name="grip", trntype=mujoco.mjtTrn.mjTRN_TENDON, target="finger_opening")
    grip.set_to_position(kp=20000.0)
    grip.ctrlrange = [_CLOSE_TARGET_M, FINGER_TRAVEL_M]
    grip.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    grip.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    grip.forcerange = [-2.0 * config.grip_force_n, 2.0 * config.grip_force_n]

    spec.add_equality(name="gripper_weld", type=mujoco.mjtEq.mjEQ_WELD, name1="gripper_mocap", name2="hand",
                      objtype=mujoco.mjtObj.mjOBJ_BODY, solref=list(config.weld_solref),
                      data=[0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 1, 0])


CLOSE_COMMAND = _CLOSE_TARGET_M
"""``grip`` control that closes with the capped force at any width."""
OPEN_COMMAND = FINGER_TRAVEL_M
"""``grip`` control that opens fully."""
