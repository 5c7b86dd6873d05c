"""Oracle grasps and placements computed from a procedural object's landmarks, verified in sim.

Grasps are ``T_obj_tcp`` (TCP frame: +z approach, +y closing); placements are ``T_world_obj``.

- rim: top-down (approach = -z_obj) onto the wall, pads either side of it, a little below the
  rim, at azimuths away from the handle; the TCP sits on the wall's mid-line at that height
  (measured from a cross-section of the mesh, so flared bowls are gripped centred).
- neck: horizontal approach toward the axis at mid-neck, closing across the neck.
- handle: from outside toward the body at the handle's outermost point, closing across the tube.
- rack_hang: the handle's hole threaded on the peg (hole axis along the peg), handle up.
- shelf_upright: upright on the plate, centred, clear of the back wall.
"""

from __future__ import annotations

import numpy as np
import trimesh

from lndf.errors import GeometryError, ParameterError
from lndf.geometry import make_T, rotation_about_axis
from lndf.sim._gripper import MAX_OPENING_M, PAD_HALF_Z_M
from lndf.sim._scene import (
    RACK_PEG_BASE_RACK,
    RACK_PEG_TIP_RACK,
    SHELF_PLATE_CENTRE_SHELF,
    SHELF_PLATE_HALF_M,
    T_WORLD_RACK,
    T_WORLD_SHELF,
    SimObject,
)

__all__ = ["grasp_candidates", "placement_candidates", "rim_grasps", "neck_grasps", "handle_grasps",
           "rack_placements", "shelf_placements", "tcp_frame"]

_RIM_DEPTH_M = PAD_HALF_Z_M + 0.003
"""TCP below the rim top: the pads' upper edge ends 3 mm under the rim."""


def tcp_frame(approach: np.ndarray, closing: np.ndarray, position: np.ndarray) -> np.ndarray:
    """``T`` with +z = ``approach`` and +y = ``closing`` (orthogonalised), at ``position``."""
    z = np.asarray(approach, dtype=np.float64)
    z = z / np.linalg.norm(z)
    y = np.asarray(closing, dtype=np.float64)
    y = y - (y @ z) * z
    if np.linalg.norm(y) < 1e-9:
        raise GeometryError("closing axis is parallel to the approach axis")
    y /= np.linalg.norm(y)
    x = np.cross(y, z)
    return make_T(np.column_stack([x, y, z]), position)


def _landmark(obj: SimObject, key: str) -> dict:
    if obj.landmarks is None or key not in obj.landmarks:
        raise ParameterError(f"object {obj.name!r} has no {key!r} landmark; oracle {key} grasps need a "
                             f"procedural object with one")
    return obj.landmarks[key]


def _wall_radii(mesh: trimesh.Trimesh, z: float, phi: float, window_rad: float = 0.12) -> tuple[float, float] | None:
    """Inner and outer wall radius at height ``z`` near azimuth ``phi`` (from a cross-section)."""
    lines = trimesh.intersections.mesh_plane(mesh, [0, 0, 1], [0, 0, z])
    if len(lines) == 0:
        return None
    pts = lines.reshape(-1, 3)
    ang = np.arctan2(pts[:, 1], pts[:, 0])
    near = np.abs(np.angle(np.exp(1j * (ang - phi)))) < window_rad
    if near.sum() < 2:
        return None
    r = np.linalg.norm(pts[near, :2], axis=1)
    return float(r.min()), float(r.max())


def rim_grasps(obj: SimObject, count: int = 8) -> list[np.ndarray]:
    rim = _landmark(obj, "rim")
    top = float(rim["centre"][2])
    z = top - _RIM_DEPTH_M
    # Azimuths away from the handle (+x): start opposite it and fan out.
    offsets = np.array([0.0, 0.5, -0.5, 1.0, -1.0, 1.5, -1.5, 2.0, -2.0])[:count]
    out = []
    for off in offsets:
        phi = np.pi + off
        radii = _wall_radii(obj.mesh, z, phi)
        if radii is None:
            continue
        r_in, r_out = radii
        if r_out - r_in > MAX_OPENING_M - 0.01:
            raise GeometryError(f"object {obj.name!r}: rim wall {r_out - r_in:.3f} m thick is too thick for "
                                f"the gripper ({MAX_OPENING_M} m opening)")
        r_mid = 0.5 * (r_in + r_out)
        u = np.array([np.cos(phi), np.sin(phi), 0.0])
        T = tcp_frame([0, 0, -1], u, np.array([r_mid * u[0], r_mid * u[1], z]))
        out.append(T)
        # Tilted about the wall's tangent: reaches a tipped-over object from the side.
        for tilt in (np.pi / 4, -np.pi / 4):
            out.append(T @ make_T(rotation_about_axis([1, 0, 0], tilt)))
    return out


def neck_grasps(obj: SimObject, count: int = 8) -> list[np.ndarray]:
    neck = _landmark(obj, "neck")
    if 2 * float(neck["radius"]) > MAX_OPENING_M - 0.01:
        raise GeometryError(f"object {obj.name!r}: neck {2 * neck['radius']:.3f} m across is too wide for the "
                            f"gripper ({MAX_OPENING_M} m opening)")
    c = np.asarray(neck["centre"], dtype=np.float64)
    out = []
    for phi in np.linspace(0, 2 * np.pi, count, endpoint=False) + np.pi:
        u = np.array([np.cos(phi), np.sin(phi), 0.0])
        out.append(tcp_frame(-u, [-u[1], u[0], 0.0], c))
    return out


def _handle_geometry(obj: SimObject):
    h = _landmark(obj, "handle")
    line = np.asarray(h["centre_line"], dtype=np.float64)
    return h, line


def handle_grasps(obj: SimObject, count: int = 5) -> list[np.ndarray]:
    h, line = _handle_geometry(obj)
    if 2 * float(h["tube_radius_m"]) > MAX_OPENING_M - 0.01:
        raise GeometryError(f"object {obj.name!r}: handle tube too thick for the gripper")
    i_out = int(np.argmax(line[:, 0]))
    order = [0, 1, -1, 2, -2][:count]
    out = []
    for k in order:
        i = int(np.clip(i_out + k, 1, len(line) - 2))
        t = line[i + 1] - line[i - 1]
        t /= np.linalg.norm(t)
        y = np.array([0.0, 1.0, 0.0])
        z = np.cross(t, y)
        if z[0] > 0:
            z = -z
        T = tcp_frame(z, y, line[i])
        if not any(np.allclose(T, o) for o in out):
            out.append(T)
    return out


def grasp_candidates(obj: SimObject, kind: str) -> list[np.ndarray]:
    """Candidate ``T_obj_tcp`` of the given grasp kind, best first."""
    if kind == "rim":
        return rim_grasps(obj)
    if kind == "neck":
        return neck_grasps(obj)
    if kind == "handle":
        return handle_grasps(obj)
    raise ParameterError(f"unknown grasp kind {kind!r}; choose 'rim', 'neck' or 'handle'")


def handle_hole_centre(obj: SimObject) -> np.ndarray:
    """Centre of the handle's finger hole, object frame (in the x-z plane)."""
    h, line = _handle_geometry(obj)
    x_wall = float(min(line[0, 0], line[-1, 0]))
    i_out = int(np.argmax(line[:, 0]))
    x_in = float(line[i_out, 0]) - float(h["tube_radius_m"])
    z_mid = 0.5 * (float(line[0, 2]) + float(line[-1, 2]))
    return np.array([0.5 * (x_wall + x_in), 0.0, z_mid])


def rack_placements(obj: SimObject) -> list[np.ndarray]:
    """``T_world_obj`` with the handle hole threaded on the peg (hole axis along the peg) and
    the object turned about the peg so that its centre of mass hangs straight below the hole
    (the equilibrium, so it does not swing into the fingers on release)."""
    hole = handle_hole_centre(obj)
    com = obj.mesh.center_mass if obj.mesh.is_volume else obj.mesh.bounds.mean(axis=0)
    d = np.array([com[0] - hole[0], 0.0, com[2] - hole[2]])
    if np.linalg.norm(d) < 1e-6:
        raise GeometryError(f"object {obj.name!r}: centre of mass lies in the handle hole")
    e1 = -d / np.linalg.norm(d)
    e2 = np.array([0.0, 1.0, 0.0])
    base = (T_WORLD_RACK @ np.append(RACK_PEG_BASE_RACK, 1.0))[:3]
    tip = (T_WORLD_RACK @ np.append(RACK_PEG_TIP_RACK, 1.0))[:3]
    a = (tip - base) / np.linalg.norm(tip - base)
    up = np.array([0.0, 0.0, 1.0])
    x_up = up - (up @ a) * a
    x_up /= np.linalg.norm(x_up)
    out = []
    for frac in (0.45, 0.6, 0.75, 0.3):
        p = base + frac * (tip - base)
        for sign in (1.0, -1.0):
            E2 = sign * a
            R_obj = np.column_stack([e1, e2, np.cross(e1, e2)])
            R_world = np.column_stack([x_up, E2, np.cross(x_up, E2)])
            R = R_world @ R_obj.T
            out.append(make_T(R, p - R @ hole))
    return out


def shelf_placements(obj: SimObject, gap_m: float = 0.002) -> list[np.ndarray]:
    """Upright on the plate (base at z = 0 in the object frame), clear of the back wall."""
    r = float(obj.landmarks["max_radius_m"]) if obj.landmarks and "max_radius_m" in obj.landmarks else \
        float(np.max(np.linalg.norm(obj.mesh.vertices[:, :2], axis=1)))
    y_c = max(SHELF_PLATE_CENTRE_SHELF[1], r + 0.008)
    if y_c > 2 * SHELF_PLATE_HALF_M[1] - 0.01:
        raise GeometryError(f"object {obj.name!r} ({2 * r:.2f} m across) is too wide for the shelf")
    z_base = -float(obj.mesh.vertices[:, 2].min())
    out = []
    for yaw in (0.0, np.pi / 2, np.pi, -np.pi / 2):
        T_shelf_obj = make_T(rotation_about_axis([0, 0, 1], yaw), [0.0, y_c, SHELF_PLATE_CENTRE_SHELF[2] + gap_m + z_base])
        out.append(T_WORLD_SHELF @ T_shelf_obj)
    return out


def placement_candidates(obj: SimObject, kind: str) -> list[np.ndarray]:
    if kind == "rack_hang":
        return rack_placements(obj)
    if kind == "shelf_upright":
        return shelf_placements(obj)
    raise ParameterError(f"unknown place kind {kind!r}; choose 'rack_hang' or 'shelf_upright'")
