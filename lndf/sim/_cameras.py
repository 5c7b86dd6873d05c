"""Depth cameras -> segmented, fused point clouds in the world frame.

Camera frames follow MuJoCo: a camera looks along its -z axis with +y up and +x to the right
(``T_world_cam``). ``Camera.T_world_cam_opencv`` gives the OpenCV variant (+z forward, +y down).
Pixel ``(row i, column j)`` has its centre at image coordinates ``(u, v) = (j + 0.5, i + 0.5)``;
``K`` maps OpenCV camera coordinates to ``(u, v)``. Depth images hold metric z-depth (distance
from the camera plane), ``inf`` where nothing was hit.

Two backends give the same depth: MuJoCo's OpenGL renderer (``MUJOCO_GL=egl`` or ``osmesa``)
and a GL-free ray caster (``mj_multiRay`` from each camera origin). ``backend="auto"`` picks GL
when a context can be created and rays otherwise, and says which once on stderr.

The reference scene's four cameras are ``reference_cameras()``.
"""

from __future__ import annotations

import functools
import hashlib
import os
import sys
import threading
from collections import OrderedDict
from dataclasses import dataclass, field

import mujoco
import numpy as np
import trimesh

from lndf.errors import ParameterError
from lndf.geometry import check_rigid, invert_T, make_T, quat_wxyz_from_matrix, transform_points

__all__ = [
    "Camera",
    "DepthImage",
    "DEFAULT_FOCUS_WORLD",
    "REFERENCE_DISTANCE_M",
    "REFERENCE_PITCH_DEG",
    "REFERENCE_YAWS_DEG",
    "REFERENCE_FOVY_DEG",
    "look_at",
    "reference_cameras",
    "WRIST_CAMERA",
    "T_TCP_WRIST_CAM",
    "wrist_camera",
    "resolve_backend",
    "gl_available",
    "DepthRenderer",
    "fuse_cloud",
    "object_cloud_standalone",
]

REFERENCE_DISTANCE_M = 0.9
REFERENCE_PITCH_DEG = -25.0
REFERENCE_YAWS_DEG = (20.0, 160.0, 210.0, 330.0)
REFERENCE_FOVY_DEG = 60.0
REFERENCE_NEAR_M = 0.01
REFERENCE_FAR_M = 10.0
DEFAULT_FOCUS_WORLD = np.array([0.0, 0.0, 0.1375])
"""The reference aims its cameras 0.1375 m above its table top (1.1 - 0.9625 m); our table top
is z = 0 and objects stand at the world origin."""


@dataclass(frozen=True)
class Camera:
    """A pinhole depth camera. ``T_world_cam`` uses MuJoCo's convention (looks along -z)."""

    name: str
    T_world_cam: np.ndarray
    width: int = 640
    height: int = 480
    fovy_deg: float = REFERENCE_FOVY_DEG
    near_m: float = REFERENCE_NEAR_M
    far_m: float = REFERENCE_FAR_M

    def __post_init__(self) -> None:
        object.__setattr__(self, "T_world_cam", check_rigid(self.T_world_cam, f"camera {self.name!r} T_world_cam"))
        if int(self.width) < 1 or int(self.height) < 1:
            raise ParameterError(f"camera {self.name!r}: width and height must be >= 1 pixel")
        if not 0.0 < self.fovy_deg < 180.0:
            raise ParameterError(f"camera {self.name!r}: fovy_deg must be in (0, 180), got {self.fovy_deg}")
        if not 0.0 < self.near_m < self.far_m:
            raise ParameterError(f"camera {self.name!r}: need 0 < near_m < far_m")

    @property
    def focal_px(self) -> float:
        """Focal length in pixels (square pixels): (height / 2) / tan(fovy / 2)."""
        return 0.5 * self.height / np.tan(np.radians(self.fovy_deg) / 2.0)

    @property
    def K(self) -> np.ndarray:
        """3x3 intrinsics for OpenCV camera coordinates (+z forward, +y down)."""
        f = self.focal_px
        return np.array([[f, 0.0, self.width / 2.0], [0.0, f, self.height / 2.0], [0.0, 0.0, 1.0]])

    @property
    def T_world_cam_opencv(self) -> np.ndarray:
        """Camera pose with OpenCV axes (+x right, +y down, +z forward)."""
        return self.T_world_cam @ np.diag([1.0, -1.0, -1.0, 1.0])

    def ray_directions_cam(self) -> np.ndarray:
        """(H*W, 3) unit ray directions in the camera frame, row-major from the top-left pixel
        (read-only, cached per image size and field of view)."""
        return _ray_directions(int(self.width), int(self.height), float(self.fovy_deg))

    def pixel_window(self, points_world: np.ndarray, margin_px: int = 2) -> tuple[int, int, int, int] | None:
        """Rows ``[r0, r1)`` and columns ``[c0, c1)`` covering the projection of ``points_world``
        (e.g. a bounding box's corners); the whole image if any lies behind the camera, None if
        the projection misses the image."""
        pts = np.einsum("ji,nj->ni", self.T_world_cam[:3, :3], np.asarray(points_world) - self.T_world_cam[:3, 3])
        depth = -pts[:, 2]
        if np.any(depth <= self.near_m):
            return 0, self.height, 0, self.width
        f = self.focal_px
        u = pts[:, 0] / depth * f + self.width / 2.0
        v = -pts[:, 1] / depth * f + self.height / 2.0
        c0, c1 = int(np.floor(u.min())) - margin_px, int(np.ceil(u.max())) + margin_px
        r0, r1 = int(np.floor(v.min())) - margin_px, int(np.ceil(v.max())) + margin_px
        c0, c1, r0, r1 = max(c0, 0), min(c1, self.width), max(r0, 0), min(r1, self.height)
        if c0 >= c1 or r0 >= r1:
            return None
        return r0, r1, c0, c1

    def backproject(self, depth: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
        """World-frame points of the finite depth pixels (z-depth, metres), optionally masked."""
        depth = np.asarray(depth, dtype=np.float64)
        if depth.shape != (self.height, self.width):
            raise ParameterError(f"camera {self.name!r}: depth shape {depth.shape} != {(self.height, self.width)}")
        keep = np.isfinite(depth) & (depth > 0)
        if mask is not None:
            keep &= mask
        rows, cols = np.nonzero(keep)
        z = depth[rows, cols]
        f = self.focal_px
        x = (cols + 0.5 - self.width / 2.0) / f * z
        y = -(rows + 0.5 - self.height / 2.0) / f * z
        pts_cam = np.column_stack([x, y, -z])
        return np.einsum("ij,nj->ni", self.T_world_cam[:3, :3], pts_cam) + self.T_world_cam[:3, 3]


@functools.lru_cache(maxsize=16)
def _ray_directions(width: int, height: int, fovy_deg: float) -> np.ndarray:
    f = 0.5 * height / np.tan(np.radians(fovy_deg) / 2.0)
    u = (np.arange(width) + 0.5 - width / 2.0) / f
    v = (np.arange(height) + 0.5 - height / 2.0) / f
    uu, vv = np.meshgrid(u, v)
    dirs = np.stack([uu, -vv, -np.ones_like(uu)], axis=-1).reshape(-1, 3)
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    dirs.setflags(write=False)
    return dirs


@dataclass
class DepthImage:
    """One camera's output: z-depth (H, W) in metres (``inf`` = no hit) and the geom id per
    pixel (-1 = background); ``rgb`` (H, W, 3) uint8 when requested (GL backend only)."""

    camera: Camera
    depth: np.ndarray
    geom_id: np.ndarray
    rgb: np.ndarray | None = None


def look_at(eye_world: np.ndarray, target_world: np.ndarray, up_world=(0.0, 0.0, 1.0)) -> np.ndarray:
    """``T_world_cam`` (MuJoCo convention) of a camera at ``eye_world`` looking at ``target_world``."""
    eye = np.asarray(eye_world, dtype=np.float64)
    z = eye - np.asarray(target_world, dtype=np.float64)
    if np.linalg.norm(z) < 1e-9:
        raise ParameterError("look_at: eye and target coincide")
    z /= np.linalg.norm(z)
    x = np.cross(np.asarray(up_world, dtype=np.float64), z)
    if np.linalg.norm(x) < 1e-9:
        raise ParameterError("look_at: viewing direction is parallel to the up vector")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return make_T(np.column_stack([x, y, z]), eye)


def reference_cameras(focus_world=DEFAULT_FOCUS_WORLD, width: int = 640, height: int = 480,
                      yaws_deg=REFERENCE_YAWS_DEG) -> list[Camera]:
    """The reference's cameras: 0.9 m from ``focus_world``, 25 deg above it, at the given yaws.

    PyBullet's yaw/pitch convention with z up puts yaw psi and pitch theta at
    ``focus + d * (sin psi cos theta, -cos psi cos theta, -sin theta)``.
    """
    focus = np.asarray(focus_world, dtype=np.float64)
    if focus.shape != (3,) or not np.all(np.isfinite(focus)):
        raise ParameterError("focus_world must be 3 finite numbers (metres)")
    pitch = np.radians(REFERENCE_PITCH_DEG)
    cams = []
    for yaw_deg in yaws_deg:
        yaw = np.radians(yaw_deg)
        offset = REFERENCE_DISTANCE_M * np.array([np.sin(yaw) * np.cos(pitch), -np.cos(yaw) * np.cos(pitch), -np.sin(pitch)])
        cams.append(Camera(f"cam_yaw{int(round(yaw_deg)):03d}", look_at(focus + offset, focus), width, height))
    return cams


WRIST_CAMERA = "wrist"
"""Name of the camera on the gripper (it moves with the TCP; the four reference cameras stay put)."""
WRIST_FOVY_DEG = 75.0
T_TCP_WRIST_CAM = look_at(np.array([-0.08, 0.0, -0.035]), np.array([0.0, 0.0, 0.05]), up_world=(-1.0, 0.0, 0.0))
"""Wrist camera pose in the TCP frame: 8 cm to the side of the fingers (-x, off the closing
axis y; clear of the palm, which ends 4.5 cm behind the TCP) and 3.5 cm behind the TCP,
looking 5 cm past it: the fingertips stand left and right at the bottom of the image, with
the object between them."""


def wrist_camera(T_world_tcp: np.ndarray, width: int = 320, height: int = 240) -> Camera:
    """The wrist camera for a TCP pose ``T_world_tcp``."""
    return Camera(WRIST_CAMERA, np.asarray(T_world_tcp, dtype=np.float64) @ T_TCP_WRIST_CAM, width, height,
                  WRIST_FOVY_DEG, 0.01, 2.0)


# ----------------------------------------------------------------------------------------
# Backends

_GL_STATE: dict[str, object] = {}
_ANNOUNCED: set[str] = set()


def gl_available() -> bool:
    """True if MuJoCo can create an offscreen OpenGL context in this process (tried once)."""
    if "ok" not in _GL_STATE:
        try:
            spec = mujoco.MjSpec()
            spec.worldbody.add_geom(size=[0.1, 0.1, 0.1])
            model = spec.compile()
            renderer = mujoco.Renderer(model, 4, 4)
            renderer.close()
            _GL_STATE["ok"] = True
            _GL_STATE["why"] = f"MUJOCO_GL={os.environ.get('MUJOCO_GL', '')}"
        except Exception as exc:  # any GL failure (missing library, no display) means "no GL"
            _GL_STATE["ok"] = False
            _GL_STATE["why"] = f"MUJOCO_GL={os.environ.get('MUJOCO_GL', '')}: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
    return bool(_GL_STATE["ok"])


def resolve_backend(backend: str, prefer: str = "gl") -> str:
    """Map ``"auto" | "gl" | "ray"`` to ``"gl"`` or ``"ray"``; announce an automatic choice once.

    ``auto`` takes ``prefer`` when it can: GL (needed for RGB) if a context can be made, else
    rays; with ``prefer="ray"`` (depth-only object clouds, where rays are faster per new mesh
    and not bound to a thread) always rays.
    """
    if backend not in ("auto", "gl", "ray"):
        raise ParameterError(f"unknown depth backend {backend!r}; choose 'auto', 'gl' or 'ray'")
    if backend == "ray":
        return "ray"
    if backend == "auto" and prefer == "ray":
        if "ray-preferred" not in _ANNOUNCED:
            _ANNOUNCED.add("ray-preferred")
            print("lndf.sim: object clouds: mj_multiRay ray casting (auto: fastest for segmented clouds; "
                  "backend='gl' uses the OpenGL renderer)", file=sys.stderr)
        return "ray"
    ok = gl_available()
    if backend == "gl":
        if not ok:
            raise ParameterError(
                f"the GL depth backend is unavailable ({_GL_STATE['why']}); install libegl1 or libosmesa6 "
                "and set MUJOCO_GL=egl or osmesa before importing mujoco, or use backend='ray'")
        return "gl"
    chosen = "gl" if ok else "ray"
    if chosen not in _ANNOUNCED:
        _ANNOUNCED.add(chosen)
        if ok:
            print(f"lndf.sim: depth backend: MuJoCo OpenGL renderer ({_GL_STATE['why']})", file=sys.stderr)
        else:
            print(f"lndf.sim: depth backend: mj_multiRay ray casting (no GL: {_GL_STATE['why']})", file=sys.stderr)
    return chosen


def _geomgroup_mask(groups) -> np.ndarray:
    mask = np.zeros(6, dtype=np.uint8)
    for g in groups:
        mask[int(g)] = 1
    return mask


class DepthRenderer:
    """Renders depth (and geom ids, and RGB on GL) of a compiled model from arbitrary cameras.

    ``geom_groups`` chooses what the cameras see (visual meshes, not collision hulls). The GL
    backend needs a model with a camera named ``lndf_render`` in the world body (the scene
    builder adds one); it is moved to each requested camera. GL contexts are bound to the
    creating thread (EGL): use one ``DepthRenderer`` per thread.
    """

    RENDER_CAMERA = "lndf_render"

    def __init__(self, model: mujoco.MjModel, backend: str = "auto", geom_groups=(0, 1, 2)):
        self.model = model
        self.backend = resolve_backend(backend)
        self.geom_groups = tuple(geom_groups)
        self._mask = _geomgroup_mask(self.geom_groups)
        self._renderers: dict[tuple[int, int], mujoco.Renderer] = {}
        self._cam_id = -1
        if self.backend == "gl":
            self._cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, self.RENDER_CAMERA)
            if self._cam_id < 0 or model.cam_bodyid[self._cam_id] != 0:
                raise ParameterError(f"GL depth needs a world-body camera named {self.RENDER_CAMERA!r} in the model")

    def close(self) -> None:
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass

    def render(self, data: mujoco.MjData, cameras: list[Camera], rgb: bool = False,
               focus_world: np.ndarray | None = None) -> list[DepthImage]:
        """Depth images of ``data``'s current state (kinematics must be up to date).

        ``focus_world`` (points, e.g. an object's bounding-box corners): the ray backend casts
        only the pixels their projection covers and leaves the rest at ``inf`` / -1, which is
        all a segmented object cloud needs (occluders in front still block those rays).
        """
        if rgb and self.backend != "gl":
            raise ParameterError("RGB images need the GL backend (set MUJOCO_GL=egl or osmesa)")
        if self.backend == "ray":
            out = []
            for cam in cameras:
                window = (0, cam.height, 0, cam.width) if focus_world is None else cam.pixel_window(focus_world)
                out.append(self._ray(data, cam, window))
            return out
        return [self._gl(data, cam, rgb) for cam in cameras]

    # -- rays
    def _ray(self, data: mujoco.MjData, cam: Camera, window: tuple[int, int, int, int] | None) -> DepthImage:
        depth = np.full((cam.height, cam.width), np.inf)
        ids = np.full((cam.height, cam.width), -1, dtype=np.int32)
        if window is None:
            return DepthImage(cam, depth, ids)
        r0, r1, c0, c1 = window
        dirs_cam = cam.ray_directions_cam().reshape(cam.height, cam.width, 3)[r0:r1, c0:c1].reshape(-1, 3)
        # einsum, not matmul: OpenBLAS threads on a busy 2-core machine made (N,3)@(3,3) 10x slower.
        dirs_world = np.einsum("ij,nj->ni", cam.T_world_cam[:3, :3], dirs_cam)
        n = len(dirs_world)
        geom_id = np.empty(n, dtype=np.int32)
        dist = np.empty(n, dtype=np.float64)
        origin = np.ascontiguousarray(cam.T_world_cam[:3, 3])
        mujoco.mj_multiRay(self.model, data, origin, dirs_world.ravel(), self._mask, 1, -1, geom_id, dist, None, n, cam.far_m)
        z = dist * (-dirs_cam[:, 2])
        hit = (geom_id >= 0) & (dist >= 0) & (z >= cam.near_m)
        depth[r0:r1, c0:c1] = np.where(hit, z, np.inf).reshape(r1 - r0, c1 - c0)
        ids[r0:r1, c0:c1] = np.where(hit, geom_id, -1).reshape(r1 - r0, c1 - c0)
        return DepthImage(cam, depth, ids)

    # -- OpenGL
    def _renderer(self, width: int, height: int) -> mujoco.Renderer:
        key = (width, height)
        if key not in self._renderers:
            vis = self.model.vis.global_
            if width > vis.offwidth or height > vis.offheight:
                raise ParameterError(
                    f"image {width}x{height} exceeds the model's offscreen buffer {vis.offwidth}x{vis.offheight}; "
                    "build the model with a larger offwidth/offheight")
            r = mujoco.Renderer(self.model, height, width)
            for g in range(6):
                r._scene_option.geomgroup[g] = self._mask[g]
            self._renderers[key] = r
        return self._renderers[key]

    def _gl(self, data: mujoco.MjData, cam: Camera, rgb: bool) -> DepthImage:
        m = self.model
        m.cam_pos[self._cam_id] = cam.T_world_cam[:3, 3]
        m.cam_quat[self._cam_id] = quat_wxyz_from_matrix(cam.T_world_cam[:3, :3])
        m.cam_fovy[self._cam_id] = cam.fovy_deg
        extent = m.stat.extent
        m.vis.map.znear = cam.near_m / extent
        m.vis.map.zfar = cam.far_m / extent
        mujoco.mj_camlight(m, data)
        r = self._renderer(cam.width, cam.height)
        r.update_scene(data, camera=self._cam_id, scene_option=r._scene_option)
        r.enable_depth_rendering()
        depth = r.render().astype(np.float64)
        r.disable_depth_rendering()
        r.enable_segmentation_rendering()
        seg = r.render()
        r.disable_segmentation_rendering()
        colour = r.render().copy() if rgb else None
        is_geom = seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)
        geom_id = np.where(is_geom, seg[..., 0], -1).astype(np.int32)
        depth = np.where((geom_id >= 0) & (depth < cam.far_m * 0.999), depth, np.inf)
        return DepthImage(cam, depth, geom_id, colour)


def fuse_cloud(images: list[DepthImage], keep_geoms: np.ndarray | None = None) -> np.ndarray:
    """World-frame (N, 3) cloud of all pixels whose geom id is in ``keep_geoms`` (all hits if None)."""
    parts = []
    for img in images:
        mask = img.geom_id >= 0
        if keep_geoms is not None:
            mask &= np.isin(img.geom_id, keep_geoms)
        parts.append(img.camera.backproject(img.depth, mask))
    return np.concatenate(parts, axis=0) if parts else np.zeros((0, 3))


# ----------------------------------------------------------------------------------------
# Object-only clouds (training data)


@dataclass
class _StandaloneModel:
    model: mujoco.MjModel
    data: mujoco.MjData
    renderers: dict[str, DepthRenderer] = field(default_factory=dict)


_STANDALONE_CACHE: "OrderedDict[tuple, _StandaloneModel]" = OrderedDict()
_STANDALONE_LOCK = threading.Lock()
_STANDALONE_CACHE_SIZE = 16


def _mesh_key(mesh: trimesh.Trimesh) -> tuple:
    v = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    f = np.ascontiguousarray(mesh.faces, dtype=np.int64)
    h = hashlib.blake2b(v.tobytes(), digest_size=16)
    h.update(f.tobytes())
    return (v.shape, f.shape, h.hexdigest(), threading.get_ident())


def _standalone_model(mesh: trimesh.Trimesh, max_width: int, max_height: int) -> _StandaloneModel:
    key = _mesh_key(mesh) + (max_width, max_height)
    with _STANDALONE_LOCK:
        hit = _STANDALONE_CACHE.get(key)
        if hit is not None:
            _STANDALONE_CACHE.move_to_end(key)
            return hit
    spec = mujoco.MjSpec()
    spec.visual.global_.offwidth = max(max_width, 64)
    spec.visual.global_.offheight = max(max_height, 64)
    m = spec.add_mesh()
    m.name = "object"
    m.uservert = np.asarray(mesh.vertices, dtype=np.float32).ravel()
    m.userface = np.asarray(mesh.faces, dtype=np.int32).ravel()
    m.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname="object", contype=0, conaffinity=0, group=0)
    spec.worldbody.add_camera(name=DepthRenderer.RENDER_CAMERA)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    entry = _StandaloneModel(model, data)
    with _STANDALONE_LOCK:
        _STANDALONE_CACHE[key] = entry
        while len(_STANDALONE_CACHE) > _STANDALONE_CACHE_SIZE:
            _, old = _STANDALONE_CACHE.popitem(last=False)
            for r in old.renderers.values():
                r.close()
    return entry


def object_cloud_standalone(mesh: trimesh.Trimesh, T_world_obj: np.ndarray, cameras=None, *, width: int = 320,
                            height: int = 240, backend: str = "auto", seed: int | None = None) -> np.ndarray:
    """Fused world-frame (N, 3) float64 cloud of ``mesh`` alone (no table, no fixtures).

    The object sits at ``T_world_obj``; ``cameras=None`` means the four reference cameras aimed
    at the object's position (its frame origin) at ``width`` x ``height``. Given cameras keep
    their own sizes. ``backend="auto"`` uses ray casting (see ``resolve_backend``). ``seed`` shuffles the returned points (so any prefix is a uniform random
    subset); ``None`` keeps camera-then-raster order. The MuJoCo model is built once per mesh
    (an LRU of 16 per thread), so later clouds of the same mesh cost only the ray casting.
    """
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ParameterError("object_cloud_standalone: mesh must be a non-empty trimesh.Trimesh")
    T_world_obj = check_rigid(T_world_obj, "T_world_obj")
    if cameras is None:
        cameras = reference_cameras(T_world_obj[:3, 3], width, height)
    if len(cameras) == 0:
        raise ParameterError("object_cloud_standalone: cameras is empty")
    chosen = resolve_backend(backend, prefer="ray")
    entry = _standalone_model(mesh, max(c.width for c in cameras), max(c.height for c in cameras))
    renderer = entry.renderers.get(chosen)
    if renderer is None:
        renderer = entry.renderers[chosen] = DepthRenderer(entry.model, chosen, geom_groups=(0,))
    # The object stays at the model's origin; the cameras move into the object frame.
    T_obj_world = invert_T(T_world_obj)
    cams_obj = [Camera(c.name, T_obj_world @ c.T_world_cam, c.width, c.height, c.fovy_deg, c.near_m, c.far_m)
                for c in cameras]
    corners = trimesh.bounds.corners(mesh.bounds)
    cloud_obj = fuse_cloud(renderer.render(entry.data, cams_obj, focus_world=corners))
    cloud_world = transform_points(T_world_obj, cloud_obj)
    if seed is not None:
        cloud_world = cloud_world[np.random.default_rng(seed).permutation(len(cloud_world))]
    return cloud_world
