"""The studio: author pick-and-place demos in the browser by placing a gripper, not by
teleoperating one.

Layout of the page: the MuJoCo scene (table, the task's fixture, the object, the gripper) and a
side panel with Object, Gripper, Grasp, Placement, Demos, Export and Transfer sections. Every
action is a method of :class:`Studio` (the GUI callbacks only call them), so tests drive the
same code without a browser. One lock guards the simulation state: viser runs callbacks in a
thread pool and MuJoCo's ``MjData`` is not thread-safe.
"""

from __future__ import annotations

import logging
import re
import socket
import threading
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import viser
from scipy.spatial.transform import Rotation

from lndf.dataset import export_demos, push_dataset
from lndf.demos import build_demo
from lndf.errors import LndfError, ParameterError
from lndf.geometry import check_rigid, invert_T, make_T, matrix_from_quat_wxyz, quat_wxyz_from_matrix
from lndf.evaluation import METHOD_LABELS
from lndf.objects import HandleSpec, ObjectRef
from lndf.sim import (
    DEFAULT_FOCUS_WORLD,
    MAX_OPENING_M,
    SHELF_PLATE_CENTRE_WORLD,
    T_WORLD_RACK,
    Scene,
    SceneConfig,
    SimObject,
    describe_outcome,
    grasp_check,
    place_check,
    reference_cameras,
    simulate_trajectory,
    start_penetration,
)
from lndf.tasks import CATEGORIES, DEFAULT_METHOD, get_task
from studio._scene_view import MujocoSceneView
from studio._session import MAX_UPLOAD_BYTES, ObjectChoice, Session, SessionError
from studio._upload_limit import refuse_oversize_uploads
from studio.config import StudioConfig

log = logging.getLogger("lndf.studio")

DEMO_TARGET = (5, 10)
COLLISION_RGB = (230, 40, 40)
GHOST_RGB = (90, 160, 230)
TOOLS_LABEL = "Show mesh, export and preview tools"
SUGGEST_LABEL = f"Suggest from demos ({METHOD_LABELS[DEFAULT_METHOD]})"
PREVIEW_LABEL = f"Transfer demos ({METHOD_LABELS[DEFAULT_METHOD]})"
MOVE_MERGE_S = 0.6
"""Pose updates of one kind closer together than this are one move for Undo move (a gizmo drag
sends a dozen)."""
COLLISION_TOL_M = 0.001
CAMERA_PRESETS = {
    "front": ((0.0, -0.75, 0.45), (0.0, 0.0, 0.08)),
    "side": ((0.75, 0.0, 0.2), (0.0, 0.0, 0.08)),
    "top": ((0.0, -0.05, 1.0), (0.0, 0.0, 0.0)),
}


_GRASP_HINT = {
    "rim": "put the gripper over the rim, fingers across the wall (*Snap roll*), then *Slide to contact*",
    "neck": "put the gripper around the neck, fingers across it (*Snap roll*), then *Slide to contact*",
    "handle": "approach the handle from the side (*Camera: side*), fingers across the handle (*Snap roll*)",
}
_PLACE_HINT = {
    "rack_hang": "move the blue ghost so the handle hangs on the rack peg (red: it collides), then *Test place*",
    "shelf_upright": "move the blue ghost onto the shelf, standing (red: it collides), then *Test place*",
}


def task_guidance(task) -> str:
    """What the page tells the user to do for ``task`` (markdown)."""
    steps = [f"1. {_GRASP_HINT[task.grasp_kind]}; *Test grasp*."]
    if task.has_place:
        steps.append(f"2. {_PLACE_HINT[task.place_kind]}.")
    lo, hi = DEMO_TARGET
    steps.append(f"{len(steps) + 1}. *Record*; then another grasp on another object: {lo}-{hi} demos.")
    return f"**Task {task.name}:** {task.description}.\n\n" + "\n".join(steps)


_DATASET_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}")
"""A dataset folder name under the session's ``export/``."""


def rpy_deg_from_matrix(R: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (deg) of ``R`` = Rz(yaw) @ Ry(pitch) @ Rx(roll), about the world axes."""
    return Rotation.from_matrix(R).as_euler("xyz", degrees=True)


def matrix_from_rpy_deg(rpy_deg) -> np.ndarray:
    return Rotation.from_euler("xyz", np.asarray(rpy_deg, dtype=np.float64), degrees=True).as_matrix()


def _T_from_gizmo(position, wxyz) -> np.ndarray:
    q = np.asarray(wxyz, dtype=np.float64)
    return make_T(matrix_from_quat_wxyz(q / np.linalg.norm(q)), np.asarray(position, dtype=np.float64))


class Studio:
    """A running studio: session, simulation scene, and (optionally) a viser server with GUI."""

    def __init__(self, config: StudioConfig, server: viser.ViserServer | None = None):
        config.validate()
        self.config = config
        self.session = Session(config.session, config.task)
        self.task = get_task(self.session.state.task)
        self.lock = threading.RLock()
        self.server = server
        self.scene = None
        self.view: MujocoSceneView | None = None
        self.T_world_obj = np.eye(4)
        self.last_grasp = None
        self.last_place = None
        self.status = "ready"
        self._playback_token = 0
        self._gui: dict[str, Any] = {}
        self._tools_lock = threading.Lock()  # two tabs may ask for the tools at once
        self._syncing = False  # True while the server writes pose fields (their callbacks then do nothing)
        self._moves: list[tuple[str, np.ndarray]] = []
        """Undo move: (``"gripper"`` | ``"placement"``, pose before the move)."""
        self._redo: list[tuple[str, np.ndarray]] = []
        self._last_move = ("", 0.0)
        self._notes: list = []
        """Outcome notifications on the pages (each in the tab that asked); cleared when a pose changes."""
        self.placement_penetration_m = 0.0
        self._transfer_cache: tuple | None = None
        """((method, content hashes of the recorded demos), Transferer, the demos in words) of the
        last suggestion."""
        try:
            if server is not None:
                self._build_gui()
            self.load_object(self.session.state.object, keep_gripper=True)
        except BaseException:
            self.session.close()
            raise
        if self.session.notice:
            self._set_status(f"Note: {self.session.notice}")
        if server is not None:  # the first Record of a process paid these imports (lerobot: seconds)
            threading.Thread(target=_warm_up, name="studio-warm-up", daemon=True).start()

    # ------------------------------------------------------------------------------------
    # Object

    def object_ref(self, choice: ObjectChoice):
        """The ``ObjectRef`` of ``choice``: what a recorded demo names, and what rebuilds it."""
        if not 0.5 <= choice.scale <= 2.0:
            raise ParameterError(f"scale must be 0.5-2, got {choice.scale}")
        if choice.kind == "procedural":
            return ObjectRef.procedural(choice.category, int(choice.seed), float(choice.scale), handle=choice.handle)
        if not choice.mesh_file:
            raise SessionError("no mesh file chosen: upload one, or give a path inside the session folder")
        return ObjectRef.from_file(self.session.resolve(choice.mesh_file), float(choice.scale), handle=choice.handle)

    def load_object(self, choice: ObjectChoice, keep_gripper: bool = False) -> str:
        """Build the scene around ``choice`` (procedural or a mesh file in the session). For a
        mesh file, the returned message says what the import did (units, up axis and why,
        repairs)."""
        ref = self.object_ref(choice)
        sim_obj = SimObject.from_ref(ref, self.session.root)
        name = ref.object_id
        note = ""
        if ref.kind == "mesh":
            _, report = ref.mesh_and_repair(self.session.root)
            note = f" ({report.summary()})" if report is not None else ""
        scene = Scene(sim_obj, SceneConfig(fixture=self.task.fixture))
        with self.lock:
            if self.scene is not None:
                self.scene.close()
            self.scene = scene
            self._gripper_bodies = self._gripper_bodies_of(scene)  # hand and fingers: tinted on collision
            self.T_world_obj = make_T(np.eye(3), [0.0, 0.0, -float(sim_obj.mesh.bounds[0, 2])])
            self.session.state.object = choice
            self.current_object = ref
            state = self.session.state
            if not keep_gripper or state.T_world_tcp is None:
                state.T_world_tcp = self._default_tcp().tolist()
            if not keep_gripper or state.T_world_obj_place is None:
                state.T_world_obj_place = self._default_placement().tolist()
            self.last_grasp = self.last_place = None
            self._moves.clear()
            self._redo.clear()
            self.session.save()
            self._apply_gripper()
            self._check_placement()
            if self.server is not None:
                self._rebuild_view()
                self._sync_object_panel()
                self._clear_notes()
        return f"loaded {name}{note}"

    def new_object(self, category: str, seed: int, scale: float = 1.0) -> str:
        return self.load_object(ObjectChoice("procedural", category, int(seed), float(scale)))

    def load_mesh(self, path: str, scale: float = 1.0) -> str:
        """Load a mesh file that lies inside the session folder."""
        rel = self.session.relative(self.session.resolve(path))
        return self.load_object(ObjectChoice("mesh", "", 0, float(scale), mesh_file=rel))

    def upload_mesh(self, name: str, content: bytes, scale: float = 1.0) -> str:
        stored = self.session.store_upload(name, content)
        return self.load_mesh(str(stored), scale)

    def attach_handle(self, **handle_fields) -> str:
        HandleSpec(**handle_fields).validate()
        choice = ObjectChoice(**asdict(self.session.state.object))
        choice.handle = handle_fields
        return self.load_object(choice)

    # ------------------------------------------------------------------------------------
    # Gripper

    def _default_tcp(self) -> np.ndarray:
        top = float(self.scene.obj.mesh.bounds[1, 2]) + float(self.T_world_obj[2, 3])
        return make_T(np.diag([1.0, -1.0, -1.0]), [0.0, 0.0, top + 0.08])

    def _default_placement(self) -> np.ndarray:
        if self.task.fixture == "shelf":
            return make_T(np.eye(3), SHELF_PLATE_CENTRE_WORLD + [0, 0, 0.005])
        if self.task.fixture == "rack":
            return make_T(np.eye(3), T_WORLD_RACK[:3, 3] + [0.0, -0.15, 0.12])
        return self.T_world_obj.copy()

    @property
    def T_world_tcp(self) -> np.ndarray:
        return np.asarray(self.session.state.T_world_tcp, dtype=np.float64)

    def set_tcp(self, T_world_tcp: np.ndarray) -> float:
        """Move the gripper; returns the penetration depth (m) with object, fixture or table."""
        T = check_rigid(T_world_tcp, "T_world_tcp")
        with self.lock:
            self._remember("gripper", self.T_world_tcp)
            self.session.state.T_world_tcp = T.tolist()
            self.last_grasp = None
            depth = self._apply_gripper()
            self.session.save()
        self._clear_notes()
        return depth

    def _remember(self, what: str, T_before: np.ndarray) -> None:
        """Keep the pose before a move for Undo move; the updates of one drag are one move."""
        now = time.monotonic()
        kind, when = self._last_move
        if not (self._moves and kind == what and now - when < MOVE_MERGE_S):
            self._moves.append((what, np.array(T_before)))
            del self._moves[:-200]
        self._last_move = (what, now)
        self._redo.clear()

    def _restore(self, what: str, T: np.ndarray) -> None:
        with self.lock:
            if what == "gripper":
                self.session.state.T_world_tcp = T.tolist()
                self.last_grasp = None
                self._apply_gripper()
            else:
                self.session.state.T_world_obj_place = T.tolist()
                self.last_place = None
                self._check_placement()
            self.session.save()
            self._last_move = ("", 0.0)
        self._clear_notes()
        self._sync_gizmos()

    def undo_move(self) -> str | None:
        """Put the gripper or the placement back where it was before the last move; returns
        which one moved (None: nothing to undo)."""
        return self._step_move(self._moves, self._redo)

    def redo_move(self) -> str | None:
        return self._step_move(self._redo, self._moves)

    def _step_move(self, source: list, target: list) -> str | None:
        with self.lock:
            if not source:
                return None
            what, T = source.pop()
            target.append((what, self.T_world_tcp if what == "gripper" else self.T_world_obj_place))
            self._restore(what, T)
        return what

    def set_opening(self, opening_m: float) -> float:
        if not 0.0 <= opening_m <= MAX_OPENING_M:
            raise ParameterError(f"opening must be 0-{MAX_OPENING_M} m, got {opening_m}")
        with self.lock:
            self.session.state.opening_m = float(opening_m)
            depth = self._apply_gripper()
            self.session.save()
        return depth

    def _apply_gripper(self) -> float:
        s = self.scene
        self._playback_token += 1
        s.reset(self.T_world_obj, self.T_world_tcp, opening_m=self.session.state.opening_m)
        mujoco.mj_forward(s.model, s.data)
        depth = start_penetration(s, ("pad", "gripper"), ("object", "fixture", "table"))
        if self.view is not None:
            self.view.update(s.data)
            self.view.tint_bodies(self._gripper_bodies, COLLISION_RGB if depth > COLLISION_TOL_M else None)
        self.penetration_m = depth
        return depth

    @staticmethod
    def _gripper_bodies_of(scene) -> list[int]:
        m, hand = scene.model, scene.hand_body
        return [b for b in range(m.nbody) if b == hand or m.body_parentid[b] == hand]

    def slide_to_contact(self, max_travel_m: float = 0.15, step_m: float = 0.001) -> float:
        """Slide along the approach axis (+z of the TCP) until just before contact; from a
        penetrating start, back out instead. Returns the distance moved (m, signed)."""
        with self.lock:
            T = self.T_world_tcp.copy()
            z = T[:3, 2]
            direction = -1.0 if self._apply_gripper() > COLLISION_TOL_M else 1.0
            moved = 0.0
            while abs(moved) < max_travel_m:
                trial = T.copy()
                trial[:3, 3] += (moved + direction * step_m) * z
                self.session.state.T_world_tcp = trial.tolist()
                hit = self._apply_gripper() > COLLISION_TOL_M
                if direction > 0 and hit:
                    break
                moved += direction * step_m
                if direction < 0 and not hit:
                    break
            final = T.copy()
            final[:3, 3] += moved * z
            self.set_tcp(final)
            return moved

    def align_to_surface(self, ray_origin, ray_direction) -> bool:
        """Point the approach axis into the object's surface where the ray hits it, with the
        TCP on the surface, keeping the closing axis as close as possible to its current
        direction. Returns False if the ray misses the object."""
        with self.lock:
            mesh = self.scene.obj.mesh.copy()
            mesh.apply_transform(self.T_world_obj)
            locations, _, faces = mesh.ray.intersects_location([ray_origin], [ray_direction], multiple_hits=False)
            if len(locations) == 0:
                return False
            normal = mesh.face_normals[faces[0]]
            z = -normal / np.linalg.norm(normal)
            y = self.T_world_tcp[:3, 1] - np.dot(self.T_world_tcp[:3, 1], z) * z
            if np.linalg.norm(y) < 1e-6:
                y = np.cross(z, [1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.cross(z, [0.0, 1.0, 0.0])
            y /= np.linalg.norm(y)
            self.set_tcp(make_T(np.column_stack([np.cross(y, z), y, z]), locations[0]))
            return True

    def snap_roll(self) -> None:
        """Rotate about the approach axis so the fingers close across the object: from above
        (approach within 45 deg of the object's axis) the closing axis points radially from the
        object's axis, across the wall (or across the axis if the gripper is on it); from the
        side it is level and across the approach, so the fingers straddle the body, the neck or
        the handle. (Taking the radial direction from the side, too, made it nearly parallel to
        the approach; what was left of it pointed up and down, and the lower finger went into
        the table.)"""
        with self.lock:
            T = self.T_world_tcp.copy()
            z = T[:3, 2]
            axis_point, axis_dir = self.T_world_obj[:3, 3], self.T_world_obj[:3, 2]
            if abs(np.dot(z, axis_dir)) >= np.cos(np.radians(45.0)):
                rel = T[:3, 3] - axis_point
                radial = rel - np.dot(rel, axis_dir) * axis_dir
                y = radial - np.dot(radial, z) * z
                if np.linalg.norm(y) < 1e-4:
                    y = np.cross(axis_dir, z)
            else:
                y = np.cross(axis_dir, z)
            if np.linalg.norm(y) < 1e-6:
                return
            y /= np.linalg.norm(y)
            if np.dot(y, T[:3, 1]) < 0:
                y = -y
            T[:3, :3] = np.column_stack([np.cross(y, z), y, z])
            self.set_tcp(T)

    # ------------------------------------------------------------------------------------
    # Checks and recording

    def test_grasp(self):
        """Run the physics grasp check at the current gripper pose."""
        with self.lock:
            result = grasp_check(self.scene, self.T_world_obj, self.T_world_tcp)
            self.last_grasp = result
            self._apply_gripper()
        if self.view is not None:  # the outcome is shown now; the playback follows when simulated
            threading.Thread(target=self._play_grasp_motion, args=(self._playback_token,), name="studio-motion",
                             daemon=True).start()
        return result

    def _play_grasp_motion(self, token: int) -> None:
        with self.lock:
            if token != self._playback_token:
                return  # the gripper moved meanwhile
            frames = self._grasp_motion()
            self._apply_gripper()
            self._play(frames)

    def _grasp_motion(self) -> np.ndarray:
        """States of the simulated approach, close and lift, for the playback."""
        return simulate_trajectory(self.scene, self.T_world_obj, self.T_world_tcp).qpos

    def _play(self, qpos_frames: np.ndarray, fps: float = 20.0, duration_s: float = 4.0) -> None:
        """Animate recorded states in the browser from a background thread, on a private copy
        of the model's data (the live scene stays free); a newer playback or any gripper move
        stops it."""
        if self.view is None or len(qpos_frames) == 0:
            return
        self._playback_token += 1
        token = self._playback_token
        model, view = self.scene.model, self.view
        data = mujoco.MjData(model)
        frames = np.asarray(qpos_frames)[:: max(1, int(np.ceil(len(qpos_frames) / (fps * duration_s))))]

        def run() -> None:
            for q in frames:
                if token != self._playback_token or view is not self.view:
                    return
                data.qpos[:] = q
                mujoco.mj_kinematics(model, data)
                view.update(data)
                time.sleep(1.0 / fps)
            if token == self._playback_token and view is self.view:
                with self.lock:
                    view.update(self.scene.data)

        threading.Thread(target=run, name="studio-playback", daemon=True).start()

    def set_placement(self, T_world_obj_place: np.ndarray) -> float:
        """Move the placement (the object's pose on the fixture); returns how deep the object
        would be in the fixture or the table there (m): the ghost turns red beyond 1 mm."""
        T = check_rigid(T_world_obj_place, "T_world_obj_place")
        with self.lock:
            self._remember("placement", self.T_world_obj_place)
            self.session.state.T_world_obj_place = T.tolist()
            self.last_place = None
            depth = self._check_placement()
            self.session.save()
        self._clear_notes()
        return depth

    def reset_placement(self) -> float:
        """Back to the task's starting placement (above the peg, or on the shelf)."""
        depth = self.set_placement(self._default_placement())
        self._sync_gizmos()
        return depth

    def _check_placement(self) -> float:
        """Penetration of the object at the placement with the fixture or the table; tints the ghost."""
        if not self.task.has_place or self.session.state.T_world_obj_place is None:
            return 0.0
        with self.lock:
            s = self.scene
            s.reset(self.T_world_obj_place)
            mujoco.mj_forward(s.model, s.data)
            depth = start_penetration(s, ("object",), ("fixture", "table"))
            self._apply_gripper()
        self.placement_penetration_m = depth
        ghost = self._gui.get("place_ghost")
        if ghost is not None:
            ghost.color = COLLISION_RGB if depth > COLLISION_TOL_M else GHOST_RGB
        return depth

    @property
    def T_world_obj_place(self) -> np.ndarray:
        return np.asarray(self.session.state.T_world_obj_place, dtype=np.float64)

    def test_place(self):
        if not self.task.has_place:
            raise ParameterError(f"task {self.task.name} has no placement")
        with self.lock:
            result = place_check(self.scene, self.T_world_obj_place)
            self.last_place = result
            self._apply_gripper()
        return result

    def record(self):
        """Check the current grasp (and placement) in physics, as Test grasp / Test place do
        (a check already run at these poses is reused), synthesise the full trajectory, observe
        the object with the four cameras, and store the demo in the session. A failed check or
        trajectory records nothing: a dataset of invalid demos poisons transfer and every policy
        trained on it."""
        with self.lock:
            G = self.T_world_tcp
            P = self.T_world_obj_place if self.task.has_place else None
            self.last_grasp = self.last_grasp or grasp_check(self.scene, self.T_world_obj, G)
            if P is not None:
                self.last_place = self.last_place or place_check(self.scene, P)
            checks = (("grasp", self.last_grasp),) + ((("place", self.last_place),) if P is not None else ())
            failed = [f"{what} check: {res.reason} ({describe_outcome(res)})" for what, res in checks if not res.success]
            if failed:
                self._apply_gripper()
                raise ParameterError(f"not recorded: the {'; the '.join(failed)}; adjust the pose until Test passes")
            tcp_place = None if P is None else P @ invert_T(self.T_world_obj) @ G
            traj = simulate_trajectory(self.scene, self.T_world_obj, G, tcp_place, T_world_obj_place=P)
            if not traj.success:
                self._apply_gripper()
                words = f": {describe_outcome(traj.place_result)}" if traj.place_result is not None and \
                    not traj.place_result.success else ""
                raise ParameterError(f"not recorded: the simulated demo failed ({traj.reason}){words}; "
                                     "adjust the grasp or the placement and Test them first")
            cameras = reference_cameras(DEFAULT_FOCUS_WORLD)
            self.scene.reset(self.T_world_obj)
            cloud = self.scene.object_cloud(cameras)
            demo = build_demo(self.task.name, self.current_object, pose_kind="upright", T_world_obj_start=self.T_world_obj,
                              cloud_world=cloud, cameras=cameras, T_world_tcp_grasp=G, T_world_obj_place=P,
                              trajectory=traj, grasp_check=self.last_grasp.to_dict() if self.last_grasp else {},
                              place_check=self.last_place.to_dict() if self.last_place else None,
                              info={"source": "studio"})
            entry = self.session.add_demo(demo)
            self._apply_gripper()
        self._refresh_demo_list()
        return entry

    def delete_demo(self, demo_id: str) -> None:
        self.session.delete_demo(demo_id)
        self._refresh_demo_list()

    def undo(self) -> str | None:
        what = self.session.undo()
        self._refresh_demo_list()
        return what

    def replay(self, demo_id: str) -> None:
        demo = self.session.load_demo(demo_id)
        with self.lock:
            self._play(demo.trajectory.qpos, duration_s=8.0)

    def _export_folder(self, name: str) -> Path:
        """``export/<name>`` for a plain folder name: anything else (empty, ``.``, ``..``, a path,
        odd characters) could make Export overwrite the session, its demos or all exports."""
        name = str(name).strip()
        if not _DATASET_NAME.fullmatch(name):
            raise SessionError(f"dataset folder {name[:40]!r}: use a plain name of letters, digits, '-', '_' or '.' "
                               "(at most 64 characters, no '/'), e.g. 'mug_demos'")
        return self.session.resolve(Path("export") / name)

    def export(self, name: str = "dataset", repo_id: str = "local/lndf-demos") -> Path:
        """Write the session's demos as a LeRobot dataset into ``export/<name>``."""
        out = self._export_folder(name)
        demos = self.session.load_demos()
        if not demos:
            raise SessionError("no demos to export yet: record some first")
        out.parent.mkdir(exist_ok=True)
        cameras = "all" if self.config.export_video else ()
        return Path(export_demos(demos, out, repo_id=repo_id, cameras=cameras, overwrite=True))

    def suggest(self, method: str = DEFAULT_METHOD, progress=None) -> dict:
        """Propose the grasp (and the placement) on the object in the scene from the demos already
        recorded in the session (before the first, the task's shipped demos), with the transfer
        the evaluation uses, and test both in simulation: the user accepts (Record) or adjusts
        them. The encoded demos are kept between calls until the session's demos change, so a
        suggestion after the first costs the transfer only. ``progress(fraction, what)`` is
        told each stage."""
        report = progress or (lambda fraction, what: None)
        with self.lock:
            report(0.1, "observing the object with the four cameras")
            self.scene.reset(self.T_world_obj)
            cloud = self.scene.object_cloud(reference_cameras(DEFAULT_FOCUS_WORLD))
            report(0.2, f"loading {method} and the demos")
            transferer, source = self._transferer(method)
            report(0.3, f"transferring the grasp of {source}")
            grasp = transferer.grasp(cloud)
            out = {"grasp_energy": grasp.energy, "seconds": grasp.seconds, "demos": source}
            self.set_tcp(grasp.T_world_tcp)
            report(0.6, "testing the grasp")
            out["grasp"] = self.test_grasp()
            if self.task.has_place:
                report(0.65, "transferring the placement")
                place = transferer.place(cloud)
                self.set_placement(place.T_world_motion @ self.T_world_obj)
                report(0.95, "testing the placement")
                out["place"] = self.test_place()
                out["place_energy"], out["seconds"] = place.energy, out["seconds"] + place.seconds
            self._sync_gizmos()
        report(1.0, "done")
        return out

    def _transferer(self, method: str):
        """The session's demos encoded for ``method`` (with none recorded yet, the task's 10
        shipped demos, as ``lndf eval`` uses), rebuilt only when the recorded demos change.
        Returns (transferer, what the demos are, in words)."""
        uids = tuple(entry.uid for entry in self.session.state.demos)
        key = (method, uids)
        if self._transfer_cache is None or self._transfer_cache[0] != key:
            # lazy: the transfer stack (torch, open3d: 3-5 s) loads in the warm-up thread, not
            # before the studio serves its page
            from lndf.transfer import load_task_demos
            from lndf.transfer import Transferer

            demos = self.session.load_demos() if uids else load_task_demos(self.task.name)
            n = f"{len(demos)} demo{'s' * (len(demos) != 1)}"
            source = f"the session's {n}" if uids else f"the {n} shipped with the task"
            self._transfer_cache = (key, Transferer(self.task.name, demos, method=method), source)
        return self._transfer_cache[1], self._transfer_cache[2]

    def transfer_preview(self, category: str, seed: int, scale: float = 1.0, method: str = DEFAULT_METHOD,
                         progress=None) -> dict:
        """Load a new object and ``suggest`` the grasp and placement on it (from the session's
        demos, or the task's shipped ones before the first is recorded). ``progress(fraction,
        what)`` is told each stage (L-NDF takes a minute or more on a CPU the first time). The
        Object panel shows the new object from the moment it is loaded: a Record goes to the
        object on screen."""
        report = progress or (lambda fraction, what: None)
        report(0.05, f"loading {category} {seed}")
        self.new_object(category, seed, scale)
        return self.suggest(method, progress=lambda fraction, what: report(0.1 + 0.9 * fraction, what))

    def push(self, repo_id: str, name: str = "dataset", private: bool = False) -> str:
        """Publish the exported dataset ``export/<name>`` to the Hugging Face Hub. The token
        comes from the environment (``HF_TOKEN``) or a saved ``huggingface-cli login``; it is
        never shown or logged."""
        folder = self._export_folder(name)
        if not (folder / "meta" / "info.json").is_file():
            raise SessionError(f"no exported dataset {name!r} yet: press Export first")
        return push_dataset(folder, repo_id, private=private)

    # ------------------------------------------------------------------------------------
    # GUI (thin: every callback calls one of the methods above)

    def _report(self, fn, *args, client=None, **kwargs):
        """Run an action from a GUI callback; show its outcome or its error in the status line
        (and an error as a notification in the tab that asked)."""
        try:
            out = fn(*args, **kwargs)
        except LndfError as exc:
            self._set_status(f"**Error:** {exc}")
            self._notify(client, "Not done", str(exc), ok=False)
            return None
        except Exception as exc:  # keep the server alive; the traceback goes to the log
            log.exception("studio action failed")
            self._set_status(f"**Internal error:** {type(exc).__name__}: {exc}")
            self._notify(client, "Internal error", f"{type(exc).__name__}: {exc}", ok=False)
            return None
        return out

    def _set_status(self, text: str) -> None:
        self.status = text
        if "status" in self._gui:
            self._gui["status"].content = text

    def _notify(self, client, title: str, body: str, ok: bool | None = None) -> None:
        """An outcome where the eye is: a notification in the tab that asked (none without one)."""
        if client is None:
            return
        color = None if ok is None else ("green" if ok else "red")
        self._notes.append(client.add_notification(title, body, color=color, with_close_button=True))

    def _clear_notes(self) -> None:
        """Outcomes are of a pose: when a pose changes they go."""
        notes, self._notes = self._notes, []
        for note in notes:
            try:
                note.remove()
            except Exception:  # noqa: BLE001 - the tab may be gone
                pass

    def _rebuild_view(self) -> None:
        self._playback_token += 1  # stop a playback of the old scene before its nodes go
        if self.view is not None:
            self.view.remove()
        self.view = MujocoSceneView(self.server, self.scene.model, groups=(0, 1, 2))
        if "place_gizmo" in self._gui:
            # A translucent copy of the object rides on the placement gizmo: where it will be put.
            mesh = self.scene.obj.mesh
            self._gui["place_ghost"] = self.server.scene.add_mesh_simple(
                "/gizmo/place/ghost", vertices=mesh.vertices.astype(np.float32), faces=mesh.faces.astype(np.uint32),
                color=COLLISION_RGB if self.placement_penetration_m > COLLISION_TOL_M else GHOST_RGB, opacity=0.45)
        self._apply_gripper()
        self._sync_gizmos()

    def _sync_gizmos(self) -> None:
        g = self._gui
        if "tcp_gizmo" in g:
            T = self.T_world_tcp
            g["tcp_gizmo"].position, g["tcp_gizmo"].wxyz = T[:3, 3], quat_wxyz_from_matrix(T[:3, :3])
        if "place_gizmo" in g:
            T = self.T_world_obj_place
            g["place_gizmo"].position, g["place_gizmo"].wxyz = T[:3, 3], quat_wxyz_from_matrix(T[:3, :3])
        if "width" in g and abs(g["width"].value - self.session.state.opening_m) > 1e-9:
            g["width"].value = self.session.state.opening_m
        self._sync_pose_fields()

    def _sync_pose_fields(self) -> None:
        """Write the poses into the numeric fields (their callbacks ignore these writes)."""
        g = self._gui
        self._syncing = True
        try:
            for prefix, T in (("tcp", self.T_world_tcp), ("place", self.T_world_obj_place)):
                if f"{prefix}_xyz" in g:
                    g[f"{prefix}_xyz"].value = tuple(float(v) for v in np.round(T[:3, 3], 4))
                    g[f"{prefix}_rpy"].value = tuple(float(v) for v in np.round(rpy_deg_from_matrix(T[:3, :3]), 2))
        finally:
            self._syncing = False
        if "place_depth" in g:
            d = self.placement_penetration_m
            g["place_depth"].content = (f"**Placement collides: {d * 1000:.1f} mm deep**" if d > COLLISION_TOL_M
                                        else "placement: no collision")

    def _sync_object_panel(self) -> None:
        """Show the object in the scene in the Object panel (also after a transfer preview)."""
        g, choice = self._gui, self.session.state.object
        if "category" not in g:
            return
        if choice.kind == "procedural":
            g["category"].value = choice.category
            g["seed"].value = int(choice.seed)
        elif "mesh_path" in g:
            g["mesh_path"].value = choice.mesh_file or ""
        g["scale"].value = float(choice.scale)
        g["object_name"].content = f"In the scene: **{self.current_object.object_id}**"

    def _refresh_demo_list(self) -> None:
        g = self._gui
        if "demo_list" not in g:
            return
        ids = [d.demo_id for d in self.session.state.demos]
        g["demo_list"].options = ids or ["(none)"]
        g["demo_list"].value = ids[-1] if ids else "(none)"
        n = len(ids)
        lo, hi = DEMO_TARGET
        g["progress"].content = f"**{n}** demos recorded (target {lo}-{hi})" + (" - enough to export" if n >= lo else "")

    def _button(self, label: str, action, **kwargs):
        """A button whose click runs ``action(client)`` through ``_report``."""
        button = self.server.gui.add_button(label, **kwargs)
        button.on_click(lambda event: self._report(action, event.client, client=event.client))
        return button

    def _pose_fields(self, prefix: str, on_change) -> None:
        g, gui = self._gui, self.server.gui
        # The step sets what the fields show and accept (viser rounds typed numbers to it): 0.1 mm
        # and 0.1 deg, as 1 mm and 1 deg put a typed placement millimetres into the rack.
        g[f"{prefix}_xyz"] = gui.add_vector3("Position (m)", (0.0, 0.0, 0.0), step=0.0001)
        g[f"{prefix}_rpy"] = gui.add_vector3("Roll/pitch/yaw (deg)", (0.0, 0.0, 0.0), step=0.1)

        def changed(event) -> None:
            if self._syncing:
                return
            T = make_T(matrix_from_rpy_deg(g[f"{prefix}_rpy"].value), np.asarray(g[f"{prefix}_xyz"].value))
            self._report(on_change, T, client=event.client)

        g[f"{prefix}_xyz"].on_update(changed)
        g[f"{prefix}_rpy"].on_update(changed)

    def _build_gui(self) -> None:
        srv, gui, g = self.server, self.server.gui, self._gui
        srv.scene.set_up_direction("+z")
        # No image-based lighting and no shadow maps: in a CPU-only browser (software WebGL) the
        # environment map made every frame so dear that the idle page (viser renders a frame a
        # second, and a settle window after each update) kept a core busy and each click waited
        # seconds for it; without, the idle page takes about a sixth of a core.
        srv.scene.configure_environment_map(None)
        srv.scene.configure_default_lights(enabled=True, cast_shadow=False)
        srv.scene.add_grid("/grid", width=1.2, height=1.2, cell_size=0.05, plane="xy", position=(0, 0, 0.0005))
        g["guide"] = gui.add_markdown(task_guidance(self.task))
        g["status"] = gui.add_markdown("ready")
        g["preview_progress"] = gui.add_progress_bar(0.0, visible=False, animated=True)  # suggestions and previews
        with gui.add_folder("View"):
            for preset in ("front", "side", "top", "gripper"):
                self._button(f"Camera: {preset}", lambda client, p=preset: self._camera_preset(client, p))
        with gui.add_folder("Object"):
            g["object_name"] = gui.add_markdown("")
            g["category"] = gui.add_dropdown("Class", CATEGORIES, initial_value=self.session.state.object.category or "mug")
            g["seed"] = gui.add_number("Seed", initial_value=int(self.session.state.object.seed), min=0, step=1)
            g["scale"] = gui.add_slider("Scale", min=0.5, max=2.0, step=0.01, initial_value=float(self.session.state.object.scale))
            self._button("Load object", lambda client: self._gui_load_object())
            self._button("New random instance", lambda client: self._gui_random_object())
        with gui.add_folder("Gripper"):
            g["width"] = gui.add_slider("Opening (m)", min=0.0, max=0.08, step=0.001, initial_value=float(self.session.state.opening_m))
            g["width"].on_update(lambda event: self._report(self._gui_opening, client=event.client))
            self._pose_fields("tcp", self._gui_tcp_typed)
            self._button("Slide to contact", lambda client: (self.slide_to_contact(), self._sync_gizmos()))
            self._button("Snap roll to object axis", lambda client: (self.snap_roll(), self._sync_gizmos()))
            g["align"] = gui.add_checkbox("Align approach on click", initial_value=False)
            g["contact"] = gui.add_markdown("")
        with gui.add_folder("Moves"):
            self._button("Undo move", lambda client: self._set_status(f"undid the {self.undo_move() or 'nothing'} move"))
            self._button("Redo move", lambda client: self._set_status(f"redid the {self.redo_move() or 'nothing'} move"))
        with gui.add_folder("Grasp"):
            self._button("Test grasp", self._gui_test_grasp)
            self._button(SUGGEST_LABEL, self._gui_suggest,
                         hint="the grasp and placement the demos give on this object (the session's, "
                              "else the task's shipped ones), to accept or adjust")
        if self.task.has_place:
            with gui.add_folder("Placement"):
                self._pose_fields("place", lambda T: self.set_placement(T))
                g["place_depth"] = gui.add_markdown("")
                self._button("Reset placement", lambda client: self.reset_placement())
                self._button("Test place", self._gui_test_place)
        with gui.add_folder("Demos"):
            g["progress"] = gui.add_markdown("")
            self._button("Record", self._gui_record)
            g["demo_list"] = gui.add_dropdown("Demo", ["(none)"])
            self._button("Replay", lambda client: self.replay(g["demo_list"].value))
            self._button("Delete", lambda client: (self.delete_demo(g["demo_list"].value), self._set_status("deleted")))
            self._button("Undo", lambda client: self._set_status(f"undid {self.undo() or 'nothing'}"))
        with gui.add_folder("More tools") as g["tools_folder"]:
            # Built on demand: the first screen holds what every demo needs, so the page is ready
            # sooner (each control costs the browser time to mount, and viser mounts collapsed
            # folders' controls too).
            g["tools_button"] = self._button(TOOLS_LABEL, lambda client: self.show_tools(),
                                             hint="mesh files and uploads, handles, export and the Hub, transfer preview")

        tcp = srv.scene.add_transform_controls("/gizmo/tcp", scale=0.12, depth_test=False)
        tcp.on_update(lambda event: self._report(self._gui_tcp_moved, client=event.client))
        g["tcp_gizmo"] = tcp
        if self.task.has_place:
            place = srv.scene.add_transform_controls("/gizmo/place", scale=0.1, depth_test=False)
            place.on_update(lambda event: self._report(self._gui_place_moved, client=event.client))
            g["place_gizmo"] = place

        @srv.scene.on_click()
        def _(event) -> None:
            if g["align"].value:
                self._report(lambda: self.align_to_surface(event.ray_origin, event.ray_direction) and self._sync_gizmos(),
                             client=event.client)

        @srv.on_client_connect
        def _(client) -> None:  # a first view that frames the object
            self._camera_preset(client, "front")

        self._refresh_demo_list()

    def show_tools(self) -> None:
        """Add the panel's less frequent tools (once): your own mesh files and uploads, handles,
        export and the Hub, and the transfer preview."""
        with self._tools_lock:
            self._build_tools()

    def _build_tools(self) -> None:
        g, gui, srv = self._gui, self.server.gui, self.server
        if "mesh_path" in g or "tools_folder" not in g:
            return
        g["tools_button"].remove()
        with g["tools_folder"]:
            with gui.add_folder("Mesh files and handles"):
                g["mesh_path"] = gui.add_text("Mesh file (in session)", initial_value="")
                self._button("Load mesh file", lambda client: self._set_status(self.load_mesh(g["mesh_path"].value, g["scale"].value)))
                upload = gui.add_upload_button("Upload mesh", mime_type="*/*")
                upload.on_upload(lambda event: self._report(lambda: self._set_status(
                    self.upload_mesh(upload.value.name, upload.value.content, g["scale"].value)), client=event.client))
                refuse_oversize_uploads(srv, upload, MAX_UPLOAD_BYTES, self._upload_refused)
                g["handle_shape"] = gui.add_dropdown("Handle shape", ("round", "D", "angled"), initial_value="round")
                g["handle_height"] = gui.add_slider("Handle height", min=0.2, max=0.8, step=0.01, initial_value=0.5)
                g["handle_azimuth"] = gui.add_slider("Handle azimuth (deg)", min=-180, max=180, step=5, initial_value=0)
                self._button("Attach handle", lambda client: self._set_status(self.attach_handle(
                    shape=g["handle_shape"].value, height_frac=float(g["handle_height"].value),
                    azimuth_deg=float(g["handle_azimuth"].value))))
            with gui.add_folder("Export"):
                g["dataset_name"] = gui.add_text("Dataset folder", initial_value="dataset")
                self._button("Export LeRobot dataset",
                             lambda client: self._set_status(f"exported to {self.export(g['dataset_name'].value)}"))
                g["repo_id"] = gui.add_text("Hub repo id", initial_value="", hint="USER/NAME; token from HF_TOKEN")
                g["private"] = gui.add_checkbox("Private", initial_value=True)
                self._button("Push to the Hub", lambda client: self._set_status(
                    f"pushed: {self.push(g['repo_id'].value, g['dataset_name'].value, g['private'].value)}"))

            with gui.add_folder("Transfer preview"):
                g["preview_category"] = gui.add_dropdown("New object class", CATEGORIES, initial_value="bowl_handle")
                g["preview_seed"] = gui.add_number("New object seed", initial_value=1_000_100, min=0, step=1)
                self._button(PREVIEW_LABEL, self._gui_preview)
        self._sync_object_panel()

    def _upload_refused(self, client, filename: str, size_bytes: int) -> None:
        text = (f"{filename[:60]}: {size_bytes / 1e6:.1f} MB is over the {MAX_UPLOAD_BYTES // 2**20} MB upload limit; "
                "refused before the transfer (nothing was stored)")
        self._set_status(f"**Error:** {text}")
        self._notify(client, "Upload refused", text, ok=False)

    def _camera_preset(self, client, preset: str) -> None:
        if client is None:
            return
        if preset == "gripper":
            T = self.T_world_tcp
            position, look_at = T[:3, 3] - 0.25 * T[:3, 2] + np.array([0, -0.15, 0.05]), T[:3, 3]
        else:
            position, look_at = CAMERA_PRESETS[preset]
        client.camera.position = tuple(position)
        client.camera.look_at = tuple(look_at)

    def _gui_load_object(self) -> None:
        g = self._gui
        self._set_status(self.new_object(g["category"].value, int(g["seed"].value), float(g["scale"].value)))

    def _gui_random_object(self) -> None:
        g = self._gui
        g["seed"].value = int(np.random.default_rng().integers(1_000_000, 2_000_000))
        self._gui_load_object()

    def _gui_opening(self) -> None:
        self._show_contact(self.set_opening(float(self._gui["width"].value)))

    def _gui_tcp_moved(self) -> None:
        giz = self._gui["tcp_gizmo"]
        self._show_contact(self.set_tcp(_T_from_gizmo(giz.position, giz.wxyz)))
        self._sync_pose_fields()

    def _gui_tcp_typed(self, T: np.ndarray) -> None:
        self._show_contact(self.set_tcp(T))
        self._sync_gizmos()

    def _gui_place_moved(self) -> None:
        giz = self._gui["place_gizmo"]
        self.set_placement(_T_from_gizmo(giz.position, giz.wxyz))
        self._sync_pose_fields()

    def _show_contact(self, depth: float) -> None:
        self._gui["contact"].content = (f"**Penetrating by {depth * 1000:.1f} mm**" if depth > COLLISION_TOL_M
                                        else "no collision")

    def _gui_test_grasp(self, client=None) -> None:
        r = self.test_grasp()
        words = describe_outcome(r)
        self._set_status("**Grasp: success.** " + words if r.success else f"**Grasp failed:** {words}")
        self._notify(client, "Grasp: success" if r.success else f"Grasp failed ({r.reason})", words, ok=r.success)

    def _gui_test_place(self, client=None) -> None:
        r = self.test_place()
        words = describe_outcome(r)
        self._set_status("**Place: success.** " + words if r.success else f"**Place failed:** {words}")
        self._notify(client, "Place: success" if r.success else f"Place failed ({r.reason})", words, ok=r.success)

    def _gui_record(self, client=None) -> None:
        entry = self.record()
        self._set_status(f"recorded {entry.demo_id}")
        self._notify(client, f"Recorded {entry.demo_id}", f"{len(self.session.state.demos)} demos in the session", ok=True)

    def _gui_preview(self, client=None) -> None:
        g = self._gui
        self._gui_transfer(client, "Transfer preview", lambda progress: self.transfer_preview(
            g["preview_category"].value, int(g["preview_seed"].value), progress=progress))

    def _gui_suggest(self, client=None) -> None:
        self._gui_transfer(client, "Suggestion", lambda progress: self.suggest(progress=progress))

    def _gui_transfer(self, client, title: str, run) -> None:
        """Run a transfer (``run(progress)``: ``suggest`` or ``transfer_preview``) with its stages
        on the progress bar and in a notification, then its outcome in words."""
        bar = self._gui["preview_progress"]
        note = client.add_notification(title, "starting", loading=True, with_close_button=False) \
            if client is not None else None

        def progress(fraction: float, what: str) -> None:
            bar.visible, bar.value = True, 100.0 * fraction
            self._set_status(f"{title}: {what} ({fraction * 100:.0f} %)")
            if note is not None:
                note.body = what

        try:
            out = run(progress)
        finally:
            bar.visible = False
            if note is not None:
                note.remove()
        grasp_word = "ok" if out["grasp"].success else out["grasp"].reason
        lines = [f"**{title}** from {out['demos']} ({out['seconds']:.1f} s): grasp {grasp_word}"]
        words = [f"Grasp: {describe_outcome(out['grasp'])}"]
        if "place" in out:
            lines.append(f"place {'ok' if out['place'].success else out['place'].reason}")
            words.append(f"Place: {describe_outcome(out['place'])}")
        self._set_status(", ".join(lines) + " - Record to keep it, or adjust it first")
        ok = out["grasp"].success and out.get("place", out["grasp"]).success
        self._notify(client, f"{title} on {self.current_object.object_id}", " ".join(words), ok=ok)

    def close(self) -> None:
        with self.lock:
            if self.scene is not None:
                self.scene.close()
        if self.server is not None:
            self.server.stop()
        self.session.close()


def _warm_up() -> None:
    """Import what Record, Export and Suggest load on first use (lerobot brings torch and datasets,
    the transfer stack torch and open3d: 5-10 s on a loaded 2-core machine, which the first Record
    of a process used to pay), off the critical path, while the user is still posing the gripper."""
    try:
        # lazy: this is the warm-up, in its own thread
        from lerobot.datasets import dataset_writer, lerobot_dataset  # noqa: F401

        from lndf.transfer import make_transferer  # noqa: F401
    except Exception:  # noqa: BLE001 - the action itself will report it
        log.debug("warm-up import failed", exc_info=True)


def _require_free_port(host: str, port: int) -> None:
    """A studio on a port another studio holds would be silently moved to the next one, while
    the old tab kept showing the other studio: refuse instead."""
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET, socket.SOCK_STREAM) as probe:
        try:
            probe.bind((host, port))
        except OSError:
            raise ParameterError(f"port {port} on {host} is in use (another studio?); stop it or pass --port N") from None


def serve(config: StudioConfig) -> Studio:
    """Start the studio server and return it (the server runs in background threads)."""
    if config.host not in ("127.0.0.1", "localhost", "::1"):
        log.warning("binding to %s: anyone who can reach this machine can use the studio", config.host)
        print(f"warning: the studio is reachable from the network on {config.host}:{config.port}")
    config.validate()  # before a server starts and prints its banner
    _require_free_port(config.host, config.port)
    server = viser.ViserServer(host=config.host, port=config.port, verbose=False)
    if config.port and server.get_port() != config.port:  # viser moves to the next free port by itself
        server.stop()
        _require_free_port(config.host, config.port)
    try:
        studio = Studio(config, server)
    except BaseException:
        server.stop()
        raise
    if studio.session.notice:
        print(f"note: {studio.session.notice}")
    print(f"studio for task {studio.task.name} at http://{config.host}:{server.get_port()}  (session: {studio.session.root})")
    return studio


def serve_forever(config: StudioConfig) -> int:
    """``lndf studio``: serve until Ctrl-C."""
    studio = serve(config)
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        print("stopping the studio")
    finally:
        studio.close()
    return 0
