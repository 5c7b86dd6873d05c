"""Scene assembly with ``mujoco.MjSpec``: table, floor, rack or shelf, gripper, object.

World: z up, table top at z = 0, the object's workspace around the origin. The fixtures stand
behind it (+y): the rack's peg points back toward the origin, the shelf's open side faces it.

Geom groups: 0 = the object's visual mesh (what cameras see), 1 = table and fixtures,
2 = gripper, 3 = the object's collision hulls (never rendered). Collision bits: table 1,
fixtures 2, gripper 4, object 8; the gripper never collides with itself.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from lndf.errors import GeometryError, ParameterError
from lndf.geometry import (
    check_rigid,
    make_T,
    matrix_from_quat_wxyz,
    quat_wxyz_from_matrix,
    rotation_about_axis,
    transform_points,
)
from lndf.objects._decompose import collision_hulls, handle_hulls, revolved_convex_parts
from lndf.objects._families import make_object
from lndf.objects._ref import ObjectRef
from lndf.sim._cameras import Camera, DepthImage, DepthRenderer, fuse_cloud, resolve_backend
from lndf.sim._gripper import (
    CLOSE_COMMAND,
    FINGER_SPEED_M_S,
    MAX_OPENING_M,
    OPEN_COMMAND,
    TCP_OFFSET_M,
    GripperConfig,
    add_gripper,
)

__all__ = [
    "FIXTURES",
    "SceneConfig",
    "SimObject",
    "Scene",
    "build_scene",
    "T_WORLD_RACK",
    "T_WORLD_SHELF",
    "RACK_PEG_BASE_RACK",
    "RACK_PEG_TIP_RACK",
    "RACK_PEG_RADIUS_M",
    "SHELF_PLATE_TOP_Z_M",
    "SHELF_PLATE_CENTRE_SHELF",
    "Contact",
    "scale_landmarks",
    "PARK_T_WORLD_TCP",
]

FIXTURES = ("none", "rack", "shelf")
GROUP_OBJECT_VISUAL, GROUP_FIXTURES, GROUP_GRIPPER, GROUP_OBJECT_HULLS = 0, 1, 2, 3
BIT_TABLE, BIT_FIXTURE, BIT_GRIPPER, BIT_OBJECT = 1, 2, 4, 8
TABLE_HALF_M = (0.6, 0.6, 0.02)
FLOOR_Z_M = -0.75

# Rack (frame: origin on the table at the pole's axis, +z up, the peg leans toward +x).
# Like the reference's simple_rack at its 0.9 scale: pole r 2.3 cm, 34 cm tall; one peg of
# radius ~0.9 cm, 39.6 deg from vertical.
RACK_POLE_RADIUS_M = 0.0229
RACK_POLE_HEIGHT_M = 0.343
RACK_BASE_HALF_M = (0.0514, 0.0514, 0.0029)
RACK_PEG_RADIUS_M = 0.0086
RACK_PEG_BASE_RACK = np.array([0.0212, 0.0, 0.1283])
RACK_PEG_TIP_RACK = np.array([0.1242, 0.0, 0.2601])
T_WORLD_RACK = make_T(rotation_about_axis([0, 0, 1], -np.pi / 2), [0.0, 0.30, 0.0])
"""Rack at y = 0.3 m, its peg pointing toward the origin (world -y) and up."""

# Shelf (frame: origin on the table at the foot of the back wall, +y toward the open side).
SHELF_PLATE_HALF_M = (0.15, 0.08, 0.0025)
SHELF_PLATE_TOP_Z_M = 0.10
SHELF_WALL_HALF_M = (0.15, 0.005, 0.10)
SHELF_PLATE_CENTRE_SHELF = np.array([0.0, SHELF_PLATE_HALF_M[1], SHELF_PLATE_TOP_Z_M])
T_WORLD_SHELF = make_T(rotation_about_axis([0, 0, 1], np.pi), [0.0, 0.40, 0.0])
SHELF_PLATE_CENTRE_WORLD = T_WORLD_SHELF[:3, :3] @ SHELF_PLATE_CENTRE_SHELF + T_WORLD_SHELF[:3, 3]
"""Centre of the shelf plate's top surface, world frame."""


def fixture_frame(fixture: str) -> np.ndarray | None:
    """World pose of a scene fixture's frame (``"rack"`` / ``"shelf"``); None for ``"none"``."""
    return {"rack": T_WORLD_RACK, "shelf": T_WORLD_SHELF}.get(fixture)
"""Shelf wall at y = 0.4 m, the plate (10 cm above the table) reaching toward the origin."""


@dataclass(frozen=True)
class SceneConfig:
    """Physics of a scene: settings under which a parallel-jaw grasp holds (docs/sim.md)."""

    fixture: str = "none"
    """'none', 'rack' or 'shelf'."""
    object_mass_kg: float = 0.15
    object_friction: float = 0.8
    fixture_friction: float = 0.5
    timestep_s: float = 0.002
    noslip_iterations: int = 0
    """3-5 cut slip to ~0.003 mm at ~25 % speed cost (for strict slip checks)."""
    gripper: GripperConfig = field(default_factory=GripperConfig)
    offscreen_width: int = 640
    offscreen_height: int = 480

    def validate(self) -> None:
        if self.fixture not in FIXTURES:
            raise ParameterError(f"unknown fixture {self.fixture!r}; choose one of {', '.join(FIXTURES)}")
        if not 0.001 <= self.object_mass_kg <= 5.0:
            raise ParameterError(f"object_mass_kg must be in [0.001, 5] kg, got {self.object_mass_kg}")
        if not 0.05 <= self.object_friction <= 5.0:
            raise ParameterError(f"object_friction must be in [0.05, 5], got {self.object_friction}")
        if not 0.0005 <= self.timestep_s <= 0.004:
            raise ParameterError(f"timestep_s must be in [0.5, 4] ms (5 ms lets fingers overshoot), got {self.timestep_s}")
        self.gripper.validate()


@dataclass
class SimObject:
    """An object ready for simulation: visual mesh and collision hulls in its own frame (metres),
    plus the landmarks of a procedural object (scaled), if any."""

    name: str
    mesh: trimesh.Trimesh
    hulls: list[trimesh.Trimesh]
    landmarks: dict[str, Any] | None = None
    category: str | None = None
    scale: float = 1.0
    source: dict[str, Any] = field(default_factory=dict)

    def validate(self) -> None:
        if not isinstance(self.mesh, trimesh.Trimesh) or len(self.mesh.faces) == 0:
            raise GeometryError(f"object {self.name!r}: visual mesh is empty")
        if not self.hulls:
            raise GeometryError(
                f"object {self.name!r} has no collision hulls; decompose it first "
                "(lndf.objects._decompose.collision_hulls)")
        if float(np.max(self.mesh.extents)) > 0.6:
            raise GeometryError(f"object {self.name!r} is {np.max(self.mesh.extents):.2f} m across; "
                                "meshes must be in metres and under 0.6 m")

    @staticmethod
    def from_procedural(obj, scale: float = 1.0, hulls: list[trimesh.Trimesh] | None = None) -> "SimObject":
        """A ``ProceduralObject`` scaled isotropically about its canonical origin."""
        if not 0.2 <= scale <= 5.0:
            raise ParameterError(f"scale must be in [0.2, 5], got {scale}")
        base_hulls = hulls if hulls is not None else collision_hulls(obj)
        mesh = obj.mesh.copy()
        mesh.apply_scale(scale)
        scaled_hulls = []
        for h in base_hulls:
            h = h.copy()
            h.apply_scale(scale)
            scaled_hulls.append(h)
        return SimObject(obj.object_id, mesh, scaled_hulls, scale_landmarks(obj.landmarks, scale), obj.category,
                         float(scale), {"kind": "procedural", "category": obj.category, "seed": obj.seed})

    @staticmethod
    def from_mesh(mesh: trimesh.Trimesh, name: str, hulls: list[trimesh.Trimesh] | None = None) -> "SimObject":
        """Any mesh (metres, its own frame); hulls from coacd (cached) unless given."""
        return SimObject(name, mesh, hulls if hulls is not None else collision_hulls(mesh), None, None, 1.0,
                         {"kind": "mesh"})

    @staticmethod
    def from_ref(ref: ObjectRef, base_dir: str | os.PathLike | None = None,
                 dataset_dir: str | os.PathLike | None = None) -> "SimObject":
        """The scaled object an ``ObjectRef`` names: exact collision hulls and landmarks for a
        procedural object (with an attached handle: the body's exact hulls plus the tube's), coacd
        for a mesh file. ``base_dir`` resolves a relative mesh path; ``dataset_dir`` finds a mesh
        that a dataset ships."""
        if ref.kind == "procedural" and ref.handle is None:
            return SimObject.from_procedural(make_object(str(ref.category), int(ref.seed)), float(ref.scale))
        mesh, _, handle, procedural = ref.build_parts(base_dir, dataset_dir)
        landmarks = None
        if procedural is not None:
            hulls = revolved_convex_parts(procedural) + handle_hulls(handle)
            # The body's landmarks hold; the handle is the attached one (what the oracle grasps).
            landmarks = dict(procedural.landmarks, handle=handle.to_json(),
                             max_radius_m=float(np.max(np.linalg.norm(mesh.vertices[:, :2], axis=1))))
        else:
            # coacd's cache is keyed on the mesh it is given: decomposing the unscaled mesh and
            # scaling its hulls pays for coacd once per file, not once per sampled scale.
            hulls = collision_hulls(mesh)
        for h in hulls:
            h.apply_scale(float(ref.scale))
        mesh.apply_scale(float(ref.scale))
        sim = SimObject.from_mesh(mesh, ref.object_id, hulls)
        sim.category, sim.scale = ref.category, float(ref.scale)
        sim.landmarks = scale_landmarks(landmarks, float(ref.scale))
        return sim


_LENGTH_KEYS = {"radius", "wall_thickness", "length", "tube_radius_m", "clearance_m", "opening_m",
                "height_m", "max_radius_m"}
_POINT_KEYS = {"centre", "origin", "centre_line", "embedded_line"}


def scale_landmarks(landmarks: dict[str, Any] | None, scale: float) -> dict[str, Any] | None:
    """Landmarks of an object scaled by ``scale`` about its origin (directions unchanged)."""
    if landmarks is None:
        return None

    def walk(d):
        out = {}
        for k, v in d.items():
            if isinstance(v, dict) and k != "spec":
                out[k] = walk(v)
            elif k in _POINT_KEYS:
                out[k] = (np.asarray(v, dtype=np.float64) * scale).tolist()
            elif k in _LENGTH_KEYS and isinstance(v, (int, float)):
                out[k] = float(v) * scale
            else:
                out[k] = v
        return out

    return walk(landmarks)


@dataclass(frozen=True)
class Contact:
    """One contact: geom names/kinds, penetration (m, > 0 = overlap), normal force (N)."""

    geom1: str
    geom2: str
    kind1: str
    kind2: str
    penetration_m: float
    normal_force_n: float


def _mass_properties(mesh: trimesh.Trimesh, mass_kg: float):
    """COM, principal inertia (kg m^2) and its frame quaternion for a uniform solid."""
    if mesh.is_volume and mesh.volume > 1e-9:
        com = mesh.center_mass
        inertia = mesh.moment_inertia * (mass_kg / mesh.mass)
    else:  # not a closed volume: a box of the mesh's extents about its bounds centre
        com = mesh.bounds.mean(axis=0)
        e = mesh.extents
        inertia = np.diag([e[1] ** 2 + e[2] ** 2, e[0] ** 2 + e[2] ** 2, e[0] ** 2 + e[1] ** 2]) * mass_kg / 12
    vals, vecs = np.linalg.eigh(inertia)
    if np.linalg.det(vecs) < 0:
        vecs[:, 0] *= -1
    vals = np.maximum(vals, 1e-9)
    return com, vals, quat_wxyz_from_matrix(vecs)


def _add_object(spec: mujoco.MjSpec, obj: SimObject, config: SceneConfig) -> None:
    body = spec.worldbody.add_body(name="object", pos=[0, 0, 0])
    body.add_freejoint(name="object_free")
    com, inertia, iquat = _mass_properties(obj.mesh, config.object_mass_kg)
    body.explicitinertial = True
    body.mass = config.object_mass_kg
    body.ipos = com.tolist()
    body.iquat = iquat.tolist()
    body.inertia = inertia.tolist()
    vis = spec.add_mesh(name="object_visual")
    vis.uservert = np.asarray(obj.mesh.vertices, dtype=np.float32).ravel()
    vis.userface = np.asarray(obj.mesh.faces, dtype=np.int32).ravel()
    vis.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
    body.add_geom(name="object_visual", type=mujoco.mjtGeom.mjGEOM_MESH, meshname="object_visual",
                  contype=0, conaffinity=0, group=GROUP_OBJECT_VISUAL, mass=0, rgba=[0.75, 0.45, 0.3, 1])
    for i, hull in enumerate(obj.hulls):
        m = spec.add_mesh(name=f"object_hull_{i}")
        m.uservert = np.asarray(hull.vertices, dtype=np.float32).ravel()
        m.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
        body.add_geom(name=f"object_hull_{i}", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"object_hull_{i}",
                      contype=BIT_OBJECT, conaffinity=BIT_TABLE | BIT_FIXTURE | BIT_GRIPPER, condim=4,
                      friction=[config.object_friction, 0.02, 0.0001], group=GROUP_OBJECT_HULLS, mass=0,
                      rgba=[0.2, 0.6, 0.9, 0.5])
    anchor = spec.worldbody.add_body(name="object_anchor", mocap=True)
    anchor.add_site(name="object_anchor_site", size=[0.005, 0.005, 0.005], group=5)
    spec.add_equality(name="object_hold", type=mujoco.mjtEq.mjEQ_WELD, name1="object_anchor", name2="object",
                      objtype=mujoco.mjtObj.mjOBJ_BODY, solref=[0.01, 1.0], active=False,
                      data=[0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 1, 0])


def _static_geom(body, name, **kw):
    kw.setdefault("contype", BIT_FIXTURE)
    kw.setdefault("conaffinity", BIT_GRIPPER | BIT_OBJECT)
    kw.setdefault("group", GROUP_FIXTURES)
    body.add_geom(name=name, **kw)


def _add_rack(spec: mujoco.MjSpec, friction: float) -> None:
    R = T_WORLD_RACK[:3, :3]
    rack = spec.worldbody.add_body(name="rack", pos=T_WORLD_RACK[:3, 3].tolist(), quat=quat_wxyz_from_matrix(R).tolist())
    grey = [0.55, 0.4, 0.25, 1]
    f = [friction, 0.005, 0.0001]
    _static_geom(rack, "rack_base", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(RACK_BASE_HALF_M),
                 pos=[0, 0, RACK_BASE_HALF_M[2]], rgba=grey, friction=f)
    _static_geom(rack, "rack_pole", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                 size=[RACK_POLE_RADIUS_M, RACK_POLE_HEIGHT_M / 2], pos=[0, 0, RACK_POLE_HEIGHT_M / 2], rgba=grey,
                 friction=f)
    _static_geom(rack, "rack_peg", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[RACK_PEG_RADIUS_M, 0],
                 fromto=np.concatenate([RACK_PEG_BASE_RACK, RACK_PEG_TIP_RACK]).tolist(), rgba=grey, friction=f)


def _add_shelf(spec: mujoco.MjSpec, friction: float) -> None:
    R = T_WORLD_SHELF[:3, :3]
    shelf = spec.worldbody.add_body(name="shelf", pos=T_WORLD_SHELF[:3, 3].tolist(),
                                    quat=quat_wxyz_from_matrix(R).tolist())
    white = [0.9, 0.9, 0.85, 1]
    f = [friction, 0.005, 0.0001]
    _static_geom(shelf, "shelf_plate", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(SHELF_PLATE_HALF_M),
                 pos=[0, SHELF_PLATE_HALF_M[1], SHELF_PLATE_TOP_Z_M - SHELF_PLATE_HALF_M[2]], rgba=white, friction=f)
    _static_geom(shelf, "shelf_wall", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(SHELF_WALL_HALF_M),
                 pos=[0, -SHELF_WALL_HALF_M[1], SHELF_WALL_HALF_M[2]], rgba=white, friction=f)


def _spec(obj: SimObject, config: SceneConfig) -> mujoco.MjSpec:
    spec = mujoco.MjSpec()
    spec.modelname = "lndf_scene"
    opt = spec.option
    opt.timestep = config.timestep_s
    opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    opt.impratio = 10.0
    opt.noslip_iterations = int(config.noslip_iterations)
    spec.visual.global_.offwidth = int(config.offscreen_width)
    spec.visual.global_.offheight = int(config.offscreen_height)
    spec.stat.extent = 1.0
    spec.stat.center = [0, 0, 0.1]
    world = spec.worldbody
    world.add_light(name="top", pos=[0, 0, 2.0], dir=[0, 0, -1], type=int(mujoco.mjtLightType.mjLIGHT_DIRECTIONAL))
    world.add_camera(name=DepthRenderer.RENDER_CAMERA)
    world.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[2, 2, 0.1], pos=[0, 0, FLOOR_Z_M],
                   contype=BIT_TABLE, conaffinity=BIT_GRIPPER | BIT_OBJECT, group=GROUP_FIXTURES,
                   rgba=[0.4, 0.4, 0.4, 1])
    world.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(TABLE_HALF_M), pos=[0, 0, -TABLE_HALF_M[2]],
                   contype=BIT_TABLE, conaffinity=BIT_GRIPPER | BIT_OBJECT, group=GROUP_FIXTURES,
                   friction=[0.6, 0.005, 0.0001], rgba=[0.7, 0.6, 0.5, 1])
    if config.fixture == "rack":
        _add_rack(spec, config.fixture_friction)
    elif config.fixture == "shelf":
        _add_shelf(spec, config.fixture_friction)
    _add_object(spec, obj, config)
    add_gripper(spec, config.gripper, contype=BIT_GRIPPER, conaffinity=BIT_TABLE | BIT_FIXTURE | BIT_OBJECT,
                group=GROUP_GRIPPER)
    return spec


PARK_T_WORLD_TCP = make_T(np.diag([1.0, -1.0, -1.0]), [0.0, 0.0, 2.0])
"""Where the gripper waits when it is not in use: 2 m up, above every camera's view."""


class Scene:
    """A compiled scene and its state, with named handles for what the checks need.

    Not thread-safe (``MjData`` is not): guard it with a lock when shared.
    """

    def __init__(self, obj: SimObject, config: SceneConfig | None = None):
        config = config or SceneConfig()
        config.validate()
        obj.validate()
        self.obj = obj
        self.config = config
        self.spec = _spec(obj, config)
        try:
            self.model = self.spec.compile()
        except Exception as exc:
            raise GeometryError(f"object {obj.name!r}: MuJoCo could not compile the scene: {exc}") from exc
        self.data = mujoco.MjData(self.model)
        m = self.model
        name = lambda t, n: mujoco.mj_name2id(m, t, n)  # noqa: E731
        self.object_body = name(mujoco.mjtObj.mjOBJ_BODY, "object")
        self.hand_body = name(mujoco.mjtObj.mjOBJ_BODY, "hand")
        self.gripper_mocap = m.body_mocapid[name(mujoco.mjtObj.mjOBJ_BODY, "gripper_mocap")]
        self.object_anchor = m.body_mocapid[name(mujoco.mjtObj.mjOBJ_BODY, "object_anchor")]
        self.object_qpos = m.jnt_qposadr[name(mujoco.mjtObj.mjOBJ_JOINT, "object_free")]
        self.object_dof = m.jnt_dofadr[name(mujoco.mjtObj.mjOBJ_JOINT, "object_free")]
        self.hand_qpos = m.jnt_qposadr[name(mujoco.mjtObj.mjOBJ_JOINT, "hand_free")]
        self.hand_dof = m.jnt_dofadr[name(mujoco.mjtObj.mjOBJ_JOINT, "hand_free")]
        self.finger_qpos = [m.jnt_qposadr[name(mujoco.mjtObj.mjOBJ_JOINT, f"finger_{s}_joint")] for s in ("left", "right")]
        self.grip_actuator = name(mujoco.mjtObj.mjOBJ_ACTUATOR, "grip")
        self.opening_tendon = name(mujoco.mjtObj.mjOBJ_TENDON, "finger_opening")
        self.object_hold_eq = name(mujoco.mjtObj.mjOBJ_EQUALITY, "object_hold")
        self.tcp_site = name(mujoco.mjtObj.mjOBJ_SITE, "tcp")
        self.object_visual_geom = name(mujoco.mjtObj.mjOBJ_GEOM, "object_visual")
        self.pad_geoms = {s: name(mujoco.mjtObj.mjOBJ_GEOM, f"pad_{s}") for s in ("left", "right")}
        kinds = []
        for g in range(m.ngeom):
            gname = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
            body = m.geom_bodyid[g]
            if gname.startswith("object_hull"):
                kinds.append("object")
            elif gname.startswith("pad_"):
                kinds.append("pad")
            elif gname in ("table",):
                kinds.append("table")
            elif gname == "floor":
                kinds.append("floor")
            elif gname.startswith(("rack", "shelf")):
                kinds.append("fixture")
            elif body == self.hand_body or m.body_parentid[body] == self.hand_body:
                kinds.append("gripper")
            else:
                kinds.append("other")
        self.geom_kind = np.array(kinds)
        self.table_geoms = np.nonzero(np.isin(self.geom_kind, ["table"]))[0]
        self.object_hull_geoms = np.nonzero(self.geom_kind == "object")[0]
        self._object_conaffinity = m.geom_conaffinity[self.object_hull_geoms].copy()
        self._renderers: dict[str, DepthRenderer] = {}
        self.reset()

    # -- state -------------------------------------------------------------------------
    def reset(self, T_world_obj: np.ndarray | None = None, T_world_tcp: np.ndarray | None = None,
              opening_m: float = MAX_OPENING_M) -> None:
        """Fresh state: object at ``T_world_obj`` (default: at the origin), gripper at
        ``T_world_tcp`` (default: parked) with the given opening, zero velocities, table contact on."""
        mujoco.mj_resetData(self.model, self.data)
        self.set_object_table_contact(True)
        self.set_object_weightless(False)
        self.set_object_pose(np.eye(4) if T_world_obj is None else T_world_obj)
        self.teleport_gripper(PARK_T_WORLD_TCP if T_world_tcp is None else T_world_tcp, opening_m)
        self.data.eq_active[self.object_hold_eq] = 0
        mujoco.mj_forward(self.model, self.data)

    def set_object_pose(self, T_world_obj: np.ndarray) -> None:
        T = check_rigid(T_world_obj, "T_world_obj")
        q = self.data.qpos
        q[self.object_qpos:self.object_qpos + 3] = T[:3, 3]
        q[self.object_qpos + 3:self.object_qpos + 7] = quat_wxyz_from_matrix(T[:3, :3])
        self.data.qvel[self.object_dof:self.object_dof + 6] = 0
        self.data.mocap_pos[self.object_anchor] = T[:3, 3]
        self.data.mocap_quat[self.object_anchor] = quat_wxyz_from_matrix(T[:3, :3])

    def object_pose(self) -> np.ndarray:
        q = self.data.qpos
        return make_T(matrix_from_quat_wxyz(q[self.object_qpos + 3:self.object_qpos + 7]), q[self.object_qpos:self.object_qpos + 3])

    def hold_object(self, on: bool) -> None:
        """Weld the object to the world at its current pose (on) or let it go (off)."""
        if on:
            T = self.object_pose()
            self.data.mocap_pos[self.object_anchor] = T[:3, 3]
            self.data.mocap_quat[self.object_anchor] = quat_wxyz_from_matrix(T[:3, :3])
        self.data.eq_active[self.object_hold_eq] = 1 if on else 0

    def set_object_weightless(self, on: bool) -> None:
        """Gravity compensation of the object body: weightless but free to be pushed."""
        self.model.body_gravcomp[self.object_body] = 1.0 if on else 0.0

    def set_object_table_contact(self, enabled: bool) -> None:
        aff = self._object_conaffinity if enabled else (self._object_conaffinity & ~BIT_TABLE)
        self.model.geom_conaffinity[self.object_hull_geoms] = aff
        tg = np.nonzero(np.isin(self.geom_kind, ["table", "floor"]))[0]
        base = BIT_GRIPPER | BIT_OBJECT
        self.model.geom_conaffinity[tg] = base if enabled else BIT_GRIPPER

    def _hand_pose_from_tcp(self, T_world_tcp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        T = check_rigid(T_world_tcp, "T_world_tcp")
        pos = T[:3, 3] - TCP_OFFSET_M * T[:3, 2]
        return pos, quat_wxyz_from_matrix(T[:3, :3])

    def command_gripper(self, T_world_tcp: np.ndarray) -> None:
        """Move the mocap target; the hand follows through the weld while stepping."""
        pos, quat = self._hand_pose_from_tcp(T_world_tcp)
        self.data.mocap_pos[self.gripper_mocap] = pos
        self.data.mocap_quat[self.gripper_mocap] = quat

    def follow_tcp_path(self, positions: np.ndarray, rotations: np.ndarray, on_step=None) -> None:
        """Step once per row of ``positions`` (n, 3) / ``rotations`` (n, 3, 3), moving the mocap
        target there first (vectorised: no per-step pose validation)."""
        positions = np.asarray(positions, dtype=np.float64)
        rotations = np.asarray(rotations, dtype=np.float64)
        if not (np.all(np.isfinite(positions)) and np.all(np.isfinite(rotations))):
            raise ParameterError("TCP path contains NaN or infinite values")
        xyzw = Rotation.from_matrix(rotations).as_quat()
        quats = np.column_stack([xyzw[:, 3], xyzw[:, :3]])
        hand = positions - TCP_OFFSET_M * rotations[:, :, 2]
        m, d, k = self.model, self.data, self.gripper_mocap
        for i in range(len(positions)):
            d.mocap_pos[k] = hand[i]
            d.mocap_quat[k] = quats[i]
            self._advance_grip()
            mujoco.mj_step(m, d)
            if on_step is not None:
                on_step(i)

    def teleport_gripper(self, T_world_tcp: np.ndarray, opening_m: float | None = None) -> None:
        """Put the hand (and its mocap target) exactly at ``T_world_tcp``, at rest."""
        pos, quat = self._hand_pose_from_tcp(T_world_tcp)
        self.data.mocap_pos[self.gripper_mocap] = pos
        self.data.mocap_quat[self.gripper_mocap] = quat
        q = self.data.qpos
        q[self.hand_qpos:self.hand_qpos + 3] = pos
        q[self.hand_qpos + 3:self.hand_qpos + 7] = quat
        self.data.qvel[self.hand_dof:self.hand_dof + 6] = 0
        if opening_m is not None:
            if not 0.0 <= opening_m <= MAX_OPENING_M + 1e-9:
                raise ParameterError(f"opening_m must be in [0, {MAX_OPENING_M}] m, got {opening_m}")
            for a in self.finger_qpos:
                q[a] = opening_m / 2
            self.data.ctrl[self.grip_actuator] = opening_m / 2
            self._grip_goal = opening_m / 2
        mujoco.mj_forward(self.model, self.data)

    def tcp_pose(self) -> np.ndarray:
        """``T_world_tcp`` from the hand's joint state (current even right after ``mj_step``,
        when MuJoCo's derived site poses still describe the previous step)."""
        q = self.data.qpos
        R = matrix_from_quat_wxyz(q[self.hand_qpos + 3:self.hand_qpos + 7])
        return make_T(R, q[self.hand_qpos:self.hand_qpos + 3] + TCP_OFFSET_M * R[:, 2])

    def set_grip(self, close: bool) -> None:
        """Close (with the capped force, at any width) or open fully; takes effect while stepping."""
        self._grip_goal = CLOSE_COMMAND if close else OPEN_COMMAND

    def set_grip_width(self, opening_m: float) -> None:
        """Command a finger opening (m, between the pads); the force stays capped."""
        self._grip_goal = float(np.clip(opening_m / 2, CLOSE_COMMAND, OPEN_COMMAND))

    def _advance_grip(self) -> bool:
        """Move the actuator target one step toward the goal; False once it is there."""
        ctrl = self.data.ctrl[self.grip_actuator]
        if ctrl == self._grip_goal:
            return False
        step = FINGER_SPEED_M_S * self.model.opt.timestep
        self.data.ctrl[self.grip_actuator] = ctrl + float(np.clip(self._grip_goal - ctrl, -step, step))
        return True

    def gripper_opening(self) -> float:
        """Distance between the pad faces (m)."""
        return float(2.0 * self.data.ten_length[self.opening_tendon])

    def step(self, n: int = 1) -> None:
        m, d = self.model, self.data
        for i in range(int(n)):
            if not self._advance_grip():
                mujoco.mj_step(m, d, nstep=int(n) - i)
                return
            mujoco.mj_step(m, d)

    # -- contacts ----------------------------------------------------------------------
    def contacts(self) -> list[Contact]:
        m, d = self.model, self.data
        out = []
        f6 = np.zeros(6)
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            if g1 < 0 or g2 < 0:
                continue
            mujoco.mj_contactForce(m, d, i, f6)
            out.append(Contact(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g1) or str(g1),
                               mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g2) or str(g2),
                               str(self.geom_kind[g1]), str(self.geom_kind[g2]), float(-c.dist), float(f6[0])))
        return out

    def pad_object_contact(self) -> dict[str, float]:
        """Total normal force (N) between each pad and the object (0 when not touching)."""
        m, d = self.model, self.data
        forces = {"left": 0.0, "right": 0.0}
        f6 = np.zeros(6)
        obj = set(self.object_hull_geoms.tolist())
        pads = {v: k for k, v in self.pad_geoms.items()}
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            side = pads.get(g1) if g2 in obj else pads.get(g2) if g1 in obj else None
            if side is None:
                continue
            mujoco.mj_contactForce(m, d, i, f6)
            forces[side] += float(f6[0])
        return forces

    # -- cameras -----------------------------------------------------------------------
    def renderer(self, backend: str = "auto", prefer: str = "gl") -> DepthRenderer:
        chosen = resolve_backend(backend, prefer)
        if chosen not in self._renderers:
            self._renderers[chosen] = DepthRenderer(self.model, chosen,
                                                    geom_groups=(GROUP_OBJECT_VISUAL, GROUP_FIXTURES, GROUP_GRIPPER))
        return self._renderers[chosen]

    def render(self, cameras: list[Camera], backend: str = "auto", rgb: bool = False,
               focus_world: np.ndarray | None = None) -> list[DepthImage]:
        """Depth (and geom ids) of the whole scene in its current state (see
        ``DepthRenderer.render`` for ``focus_world``)."""
        mujoco.mj_kinematics(self.model, self.data)
        return self.renderer(backend).render(self.data, cameras, rgb, focus_world)

    def object_cloud(self, cameras: list[Camera], backend: str = "auto") -> np.ndarray:
        """World-frame cloud of the object's visible surface, occluded by table, fixture and
        gripper. ``auto`` casts rays only where the object can appear (faster than GL here)."""
        corners = transform_points(self.object_pose(), trimesh.bounds.corners(self.obj.mesh.bounds))
        mujoco.mj_kinematics(self.model, self.data)
        images = self.renderer(backend, prefer="ray").render(self.data, cameras, focus_world=corners)
        return fuse_cloud(images, keep_geoms=np.array([self.object_visual_geom]))

    def close(self) -> None:
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()


def build_scene(obj: SimObject, fixture: str = "none", **config_fields) -> Scene:
    """Shorthand: ``Scene(obj, SceneConfig(fixture=fixture, **config_fields))``."""
    return Scene(obj, SceneConfig(fixture=fixture, **config_fields))
