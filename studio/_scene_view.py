"""A thin adapter that draws a MuJoCo model in a viser scene.

Each body becomes a frame node; each visible geom a mesh child of its body's frame, so a
frame update only moves body frames (a dozen messages), never re-sends geometry. Colours are
per geom and can be overridden per body (collision feedback).

Every view lives under a root node of its own (``/sim/0``, ``/sim/1``, ...), so a rebuilt scene
never reuses a node name of the one it replaces. With reused names, a playback frame of the old
scene still in flight (the grasp check's lift and shake) reached the new scene's node of the
same name, and the new node never sent its own pose, because viser sends no pose equal to the
handle's default (identity, origin): after Load object a bottle stayed drawn tilted and lifted
until the page was reloaded.
"""

from __future__ import annotations

import itertools

import mujoco
import numpy as np
import trimesh
import viser

_PRIMITIVES = {
    mujoco.mjtGeom.mjGEOM_BOX: "box",
    mujoco.mjtGeom.mjGEOM_SPHERE: "sphere",
    mujoco.mjtGeom.mjGEOM_CYLINDER: "cylinder",
    mujoco.mjtGeom.mjGEOM_CAPSULE: "capsule",
    mujoco.mjtGeom.mjGEOM_ELLIPSOID: "ellipsoid",
    mujoco.mjtGeom.mjGEOM_MESH: "mesh",
}


def geom_trimesh(model: mujoco.MjModel, g: int) -> trimesh.Trimesh | None:
    """The geom's surface in its own frame (None for planes and other unsupported types)."""
    kind = _PRIMITIVES.get(int(model.geom_type[g]))
    size = model.geom_size[g]
    if kind == "box":
        return trimesh.creation.box(2 * size)
    if kind == "sphere":
        return trimesh.creation.icosphere(2, radius=size[0])
    if kind == "cylinder":
        return trimesh.creation.cylinder(radius=size[0], height=2 * size[1], sections=32)
    if kind == "capsule":
        return trimesh.creation.capsule(height=2 * size[1], radius=size[0], count=[16, 16])
    if kind == "ellipsoid":
        m = trimesh.creation.icosphere(2, radius=1.0)
        m.apply_scale(size)
        return m
    if kind == "mesh":
        mid = model.geom_dataid[g]
        v0, nv = model.mesh_vertadr[mid], model.mesh_vertnum[mid]
        f0, nf = model.mesh_faceadr[mid], model.mesh_facenum[mid]
        return trimesh.Trimesh(model.mesh_vert[v0:v0 + nv].copy(), model.mesh_face[f0:f0 + nf].copy(), process=False)
    return None


_generation = itertools.count()


class MujocoSceneView:
    """Viser nodes for the geoms of ``groups`` in ``model``; call ``update(data)`` to move them."""

    def __init__(self, server: viser.ViserServer, model: mujoco.MjModel, root: str = "/sim", groups=(0, 1, 2)):
        root = f"{root}/{next(_generation)}"
        self.server, self.model, self.root = server, model, root
        self.root_frame = server.scene.add_frame(root, show_axes=False)
        self.body_frames: dict[int, viser.FrameHandle] = {}
        self.geom_nodes: dict[int, viser.MeshHandle] = {}
        self.geom_color: dict[int, tuple[int, int, int]] = {}
        for g in range(model.ngeom):
            if int(model.geom_group[g]) not in groups or model.geom_rgba[g, 3] == 0:
                continue
            mesh = geom_trimesh(model, g)
            if mesh is None:
                continue
            b = int(model.geom_bodyid[g])
            if b not in self.body_frames:
                self.body_frames[b] = server.scene.add_frame(f"{root}/body_{b}", show_axes=False)
            color = tuple(int(c) for c in np.clip(model.geom_rgba[g, :3] * 255, 0, 255))
            self.geom_color[g] = color
            self.geom_nodes[g] = server.scene.add_mesh_simple(
                f"{root}/body_{b}/geom_{g}", vertices=mesh.vertices.astype(np.float32), faces=mesh.faces.astype(np.uint32),
                color=color, position=model.geom_pos[g].astype(float), wxyz=model.geom_quat[g].astype(float),
                flat_shading=False, opacity=float(model.geom_rgba[g, 3]) if model.geom_rgba[g, 3] < 1 else None,
                cast_shadow=False, receive_shadow=False)

    def update(self, data: mujoco.MjData) -> None:
        with self.server.atomic():
            for b, frame in self.body_frames.items():
                frame.position = data.xpos[b].astype(float)
                frame.wxyz = data.xquat[b].astype(float)

    def tint_bodies(self, bodies, color: tuple[int, int, int] | None) -> None:
        """Colour all geoms of ``bodies`` (None restores their own colours)."""
        bodies = set(int(b) for b in bodies)
        for g, node in self.geom_nodes.items():
            if int(self.model.geom_bodyid[g]) in bodies:
                node.color = self.geom_color[g] if color is None else color

    def remove(self) -> None:
        for frame in self.body_frames.values():
            frame.remove()
        self.root_frame.remove()
        self.body_frames.clear()
        self.geom_nodes.clear()
