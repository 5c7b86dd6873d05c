"""RGB (and depth) frames of a recorded episode, re-rendered from its MuJoCo state (qpos) per frame."""

from __future__ import annotations

import sys

import mujoco
import numpy as np
import trimesh

from lndf.dataset._errors import DatasetError
from lndf.demos._record import Demo
from lndf.errors import LndfError
from lndf.geometry import quat_wxyz_from_matrix
from lndf.objects._ref import ObjectRef
from lndf.sim import _cameras as cameras
from lndf.sim._cameras import WRIST_CAMERA, DepthRenderer, wrist_camera
from lndf.sim._scene import GROUP_FIXTURES, GROUP_GRIPPER, GROUP_OBJECT_VISUAL, Scene, SceneConfig, SimObject
from lndf.tasks import get_task

__all__ = ["object_mesh", "rgb_available", "render_episode", "announce_no_rgb"]


def object_mesh(object_ref: dict, dataset_dir=None) -> trimesh.Trimesh:
    """The object's mesh in its canonical frame, unscaled (the scale is applied by the scene):
    ``ObjectRef.mesh``, which rebuilds exactly the simulated object (a mesh file with its import
    options, an attached handle); ``dataset_dir``: where to find the shipped copy of a mesh whose
    source file is gone."""
    try:
        return ObjectRef.from_dict(object_ref).mesh(dataset_dir=dataset_dir)
    except LndfError as exc:
        raise DatasetError(f"object {object_ref.get('object_id')!r}: cannot rebuild its mesh: {exc}") from None


def rgb_available() -> tuple[bool, str]:
    """Whether MuJoCo can render RGB here (an offscreen GL context), and why not."""
    if cameras.gl_available():
        return True, ""
    return False, str(cameras._GL_STATE.get("why", "no GL context"))


def render_episode(demo: Demo, camera_names: list[str], width: int, height: int, depth: bool = False
                   ) -> dict[str, dict[str, np.ndarray]]:
    """Per camera, ``{"rgb": (F, height, width, 3) uint8}`` frames of ``demo``'s trajectory, plus
    ``"depth"``: (F, height, width, 1) float32 metric z-depth (metres, the camera's far plane
    where nothing is hit) when ``depth``.

    The scene is rebuilt from ``object_ref`` and the task's fixture; each frame's ``qpos`` is
    set and rendered once per camera (no physics is stepped, so the object's collision hulls
    are not needed). Cameras keep their pose, field of view and clipping planes; the image size
    is ``width`` x ``height``. ``lndf.sim._cameras.WRIST_CAMERA`` names the camera on the
    gripper (unless the demo has a camera of that name): its pose follows each frame's TCP.
    """
    by_name = {c.name: c for c in demo.cameras}
    unknown = [n for n in camera_names if n not in by_name and n != WRIST_CAMERA]
    if unknown:
        raise DatasetError(f"demo ({demo.task}, {demo.object_ref.get('object_id')}) has no camera "
                           f"{', '.join(unknown)}; its cameras are {', '.join(by_name)}")
    mesh = object_mesh(demo.object_ref, dataset_dir=demo.source_dir).copy()
    scale = float(demo.object_ref.get("scale", 1.0))
    mesh.apply_scale(scale)
    sim_obj = SimObject(str(demo.object_ref.get("object_id", "object")), mesh, [mesh.convex_hull])
    config = SceneConfig(fixture=get_task(demo.task).fixture, offscreen_width=max(width, 64),
                         offscreen_height=max(height, 64))
    scene = Scene(sim_obj, config)
    renderer = None
    try:
        m, d = scene.model, scene.data
        qpos = demo.trajectory.qpos
        if qpos.shape[1] != m.nq:
            raise DatasetError(f"demo ({demo.task}): qpos has {qpos.shape[1]} entries but the rebuilt scene has "
                               f"{m.nq}; the demo was recorded in another scene layout")
        cam_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, DepthRenderer.RENDER_CAMERA)
        # No multisampling: MuJoCo's default 4x MSAA made each software-GL (llvmpipe) frame ~4x
        # slower to render and read back at 320x240, for slightly smoother edges.
        m.vis.quality.offsamples = 0
        renderer = mujoco.Renderer(m, height, width)
        option = mujoco.MjvOption()
        option.geomgroup[:] = 0
        for g in (GROUP_OBJECT_VISUAL, GROUP_FIXTURES, GROUP_GRIPPER):
            option.geomgroup[g] = 1
        n = len(qpos)
        out = {}
        for name in camera_names:
            out[name] = {"rgb": np.empty((n, height, width, 3), dtype=np.uint8)}
            if depth:
                out[name]["depth"] = np.empty((n, height, width, 1), dtype=np.float32)
        for i, q in enumerate(qpos):
            d.qpos[:] = q
            mujoco.mj_kinematics(m, d)
            for name in camera_names:
                cam = by_name.get(name) or wrist_camera(demo.trajectory.T_world_tcp[i], width, height)
                m.cam_pos[cam_id] = cam.T_world_cam[:3, 3]
                m.cam_quat[cam_id] = quat_wxyz_from_matrix(cam.T_world_cam[:3, :3])
                m.cam_fovy[cam_id] = cam.fovy_deg
                m.vis.map.znear = cam.near_m / m.stat.extent
                m.vis.map.zfar = cam.far_m / m.stat.extent
                mujoco.mj_camlight(m, d)
                renderer.update_scene(d, camera=cam_id, scene_option=option)
                # Shadows and reflections triple the cost of software GL (llvmpipe).
                renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
                renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
                out[name]["rgb"][i] = renderer.render()
                if depth:
                    renderer.enable_depth_rendering()
                    z = renderer.render()
                    renderer.disable_depth_rendering()
                    out[name]["depth"][i, ..., 0] = np.clip(z, cam.near_m, cam.far_m)
        return out
    finally:
        if renderer is not None:
            renderer.close()
        scene.close()


def announce_no_rgb(why: str) -> None:
    print(f"lndf.dataset: no RGB images: MuJoCo cannot render here ({why}); writing the dataset without "
          "observation.images.* (install libegl1 or libosmesa6 and set MUJOCO_GL=egl or osmesa to add them)",
          file=sys.stderr)
