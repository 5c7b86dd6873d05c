"""Transfer a task's demos to a new object: the grasp (a ``T_world_tcp``) and the placement (the
motion that carries the object from where it is observed to the fixture).

Methods: ``lndf``, ``elndf`` and ``ndf`` (descriptor-energy optimisation with their networks and
their optimiser settings, as the reference code has them) and ``geom`` (registration).
"""

from __future__ import annotations

import hashlib
import time
from dataclasses import dataclass, field, replace
from typing import Sequence

import numpy as np
import torch

from lndf.errors import ParameterError
from lndf.geometry import invert_T, transform_points
from lndf.model import load_model
from lndf.tasks import DEFAULT_METHOD, FIELD_METHODS, METHODS, MethodName, get_task
from lndf.transfer._clearance import Clearance, ClearanceConfig, clear_grasp, clear_place
from lndf.transfer._collision import CollisionEnergy, grasp_collision, place_collision
from lndf.transfer._geom import GeomConfig, GeomResult, prepare, register_to_demos
from lndf.transfer._optimizer import PoseOptimizerConfig, optimise_query_pose, target_descriptors
from lndf.transfer._query_points import QuerySet, grasp_query_set, place_query_set

__all__ = ["TASK_ENERGY", "Prediction", "Transferer", "apply_clearance",
           "optimizer_config_for"]


TASK_ENERGY = {
    "mug_rack": {"grasp": "cos", "place": "cos"},
    "bottle_shelf": {"grasp": "cos", "place": "cos"},
    "bowl_shelf": {"grasp": "l1", "place": "l1"},
    "handle_grasp": {"grasp": "l1"},
}
"""Energy per task and pose kind, as the reference configs set it."""

QUERY_POINTS = {"lndf": 1000, "elndf": 1000, "ndf": 500}
"""Query points per set: L-NDF's 1000; NDF's reference query sets have 500."""


def optimizer_config_for(method: str, task: str, kind: str, **overrides) -> PoseOptimizerConfig:
    """L-NDF: random translation and the task's energy (``TASK_ENERGY``, the reference's); E-L-NDF:
    random translation and the cosine; NDF: starts at the cloud mean, L1, the network at every
    step. All get our coarse start (10 starts) and 200 steps (``PoseOptimizerConfig.reference()``
    for the reference's loop); NDF scores 500 coarse candidates rather than 2000, as its network
    costs ~15x more per point."""
    if method == "lndf":
        cfg = PoseOptimizerConfig(energy=TASK_ENERGY[task][kind])
    elif method == "elndf":
        # Its descriptors have 4x L-NDF's entries, which the cached field's cost follows, and a
        # network step costs more (k-NN per query): the main loop reads 300 of the query points
        # (all of them rank the result), the field is cached on a 32^3 grid, not 56^3, and the
        # search runs on its 32 principal components by cosine (each a third to a half less time a
        # pose, as many successes on validation objects: docs/model.md). That holds on every task:
        # the reference's L1 on bowl_shelf and handle_grasp (not invariant to the projection) scored
        # 263 of 480 validation trials against the cosine's 262, at about 1.5x the time a pose. The
        # observed cloud is encoded from 2000 points, as the demos are: 375 of 720 validation
        # trials against 349 from 1500 (docs/evaluation.md). The network refines for 20 steps (the
        # config's default is 40): 511 of 960 validation trials against 488 with 10, for about a
        # third more time a pose.
        cfg = PoseOptimizerConfig(energy="cos", loop_points=300, refine_iterations=20, cache_resolution=32,
                                  cache_components=32, cloud_points=2000)
    elif method == "ndf":
        cfg = PoseOptimizerConfig(n_init=10, energy="l1", random_translation=False, field="network",
                                  coarse_candidates=500)
    else:
        raise ParameterError(f"no descriptor optimiser for method {method!r}")
    return replace(cfg, **overrides)


def rms_radius_m(cloud_world: np.ndarray) -> float:
    """Root-mean-square distance of a cloud's points from their centroid: its size, whatever its pose."""
    cloud = np.asarray(cloud_world, dtype=np.float64)
    return float(np.sqrt(((cloud - cloud.mean(axis=0)) ** 2).sum(axis=1).mean()))


class SizeMatched(torch.nn.Module):
    """A descriptor network that sees every cloud, and the points it is read at, scaled by
    ``factor`` about ``centre_m``: the field of a resized copy, in the original's coordinates."""

    def __init__(self, model: torch.nn.Module, centre_m: np.ndarray, factor: float):
        super().__init__()
        self.model, self.factor = model, float(factor)
        self.register_buffer("centre_m", torch.as_tensor(np.asarray(centre_m), dtype=torch.float32))

    def _scaled(self, points: torch.Tensor) -> torch.Tensor:
        centre = self.centre_m.to(points.device, points.dtype)
        return centre + self.factor * (points - centre)

    def encode(self, cloud: torch.Tensor):
        return self.model.encode(self._scaled(cloud))

    def query(self, latent, points: torch.Tensor):
        return self.model.query(latent, self._scaled(points))


@dataclass
class Prediction:
    """A transferred pose. ``T_world_query`` is the query frame's pose on the observed object;
    for a grasp it is ``T_world_tcp``; for a placement ``T_world_motion`` moves the object (and
    anything rigidly holding it) from where it was observed to the fixture."""

    kind: str
    T_world_query: np.ndarray
    energy: float
    candidates: np.ndarray
    energies: np.ndarray
    seconds: float
    T_world_motion: np.ndarray | None = None
    iterations: int = 0
    """Optimiser steps taken (0 for Geom)."""
    stage_seconds: dict[str, float] = field(default_factory=dict)
    """Where ``seconds`` went (``PoseResult.stage_seconds``; Geom: ``registration``)."""
    clearance: Clearance | None = None
    """What collision clearance moved (None: clearance off); ``T_world_query`` and
    ``T_world_motion`` are after it, ``candidates`` as the method found them."""

    @property
    def T_world_tcp(self) -> np.ndarray:
        if self.kind != "grasp":
            raise AttributeError("only grasp predictions have T_world_tcp")
        return self.T_world_query


def apply_clearance(pred: Prediction, cloud_world: np.ndarray, fixture: str, T_world_fixture_frame: np.ndarray,
                    config: ClearanceConfig) -> Prediction:
    """``pred`` with its pose moved out of collision (``lndf.transfer._clearance``) when
    ``config`` is enabled; a placement's query frame follows its motion onto the fixture frame
    ``T_world_fixture_frame``."""
    if not config.enabled:
        return pred
    if pred.kind == "grasp":
        pred.T_world_query, pred.clearance = clear_grasp(cloud_world, pred.T_world_query, config)
    else:
        pred.T_world_motion, pred.clearance = clear_place(cloud_world, pred.T_world_motion, fixture, config)
        pred.T_world_query = invert_T(pred.T_world_motion) @ T_world_fixture_frame
    return pred


class Transferer:
    """Encodes a task's demos once; then ``grasp(cloud)`` and ``place(cloud)`` on new objects.

    Each demo provides ``cloud_world`` (observed at the start, object at ``T_world_obj_start``),
    ``T_world_tcp_grasp`` and, for placing tasks, ``T_world_obj_place``. With ``clearance``
    enabled (the default) the pose search of the field methods pays for putting the gripper
    into the observed cloud or the table, or the object into the fixture
    (``lndf.transfer._collision``), and a predicted pose still in collision is moved the
    shortest distance out of it (``lndf.transfer._clearance``)."""

    def __init__(self, task: str, demos: Sequence, method: MethodName = DEFAULT_METHOD, model=None, *,
                 n_query: int | None = None, seed: int = 0, optimizer_overrides: dict | None = None,
                 geom_config: GeomConfig | None = None, clearance: ClearanceConfig | None = None):
        spec = get_task(task)
        if method not in METHODS:
            raise ParameterError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")
        if len(demos) == 0:
            raise ParameterError(f"no demos for task {task!r}")
        wrong = sorted({d.task for d in demos if d.task != task})
        if wrong:
            raise ParameterError(f"the demos are for task(s) {', '.join(wrong)}, not {task!r}; pass demos of {task}")
        self.task, self.method, self.seed = task, method, seed
        self.fixture = spec.fixture
        self.clearance = (clearance or ClearanceConfig()).validate()
        self.overrides = dict(optimizer_overrides or {})
        if method in FIELD_METHODS and self.clearance.enabled and "collision_weight" not in self.overrides:
            self.overrides["collision_weight"] = self.clearance.search_weight
        self.geom_config = geom_config or GeomConfig(seed=seed)
        n_query = n_query or QUERY_POINTS.get(method, 1000)
        self.sets: dict[str, QuerySet] = {"grasp": grasp_query_set(task, n_query, seed)}
        if spec.has_place:
            missing = [i for i, d in enumerate(demos) if d.T_world_obj_place is None]
            if missing:
                raise ParameterError(f"demos {missing} of task {task!r} have no placement")
            self.sets["place"] = place_query_set(task, n_query, seed)
        self.demo_tcp_poses = [np.asarray(d.T_world_tcp_grasp, dtype=np.float64) for d in demos]
        self.demo_size_m = float(np.median([rms_radius_m(d.cloud_world) for d in demos]))
        """The demo clouds' median RMS radius: the size ``size_match`` scales an observed object to."""
        self.demo_motions = ([d.T_world_obj_place @ invert_T(d.T_world_obj_start) for d in demos] if spec.has_place else [])
        """Per demo, the motion that carried the object from where it was observed to the fixture."""
        self.model = None
        self.demo_descriptors: dict[str, np.ndarray] = {}
        """Per pose kind, each demo's descriptors (K, Q, D); their mean is ``targets``."""
        self._geom_demos = [prepare(d.cloud_world, self.geom_config) for d in demos] if method == "geom" else []
        self._geom_last: tuple[str, GeomResult] | None = None
        if method in FIELD_METHODS:
            if model is None:
                model = load_model(kind=method)
            self.model = model.eval()
            # Grasp: each demo's cloud as observed, with the query box at its grasp. Place: the
            # cloud moved to where the demo placed it, with the fixture's query points.
            posed = {"grasp": ([np.asarray(d.cloud_world) for d in demos],
                               [transform_points(d.T_world_tcp_grasp, self.sets["grasp"].points) for d in demos])}
            if spec.has_place:
                posed["place"] = ([transform_points(M, d.cloud_world) for M, d in zip(self.demo_motions, demos)],
                                  [self.sets["place"].points_world] * len(demos))
            for kind, (clouds, queries) in posed.items():
                points = optimizer_config_for(method, task, kind, **self.overrides).validate().demo_cloud_points
                self.demo_descriptors[kind] = target_descriptors(self.model, clouds, queries, cloud_points=points,
                                                                 seed=seed, mean=False)

    @property
    def targets(self) -> dict[str, np.ndarray]:
        """Per pose kind, the mean of the demos' descriptors at their query points (Q, D)."""
        return {kind: np.mean(stack, axis=0) for kind, stack in self.demo_descriptors.items()}

    def _predict(self, kind: str, cloud_world: np.ndarray, seed: int) -> Prediction:
        qs = self.sets[kind]
        if self.method == "geom":
            t0 = time.perf_counter()
            res = self._geom_registration(cloud_world, seed)
            T_test_demo = invert_T(res.T_demo_test)
            if kind == "grasp":
                T_world_query = T_test_demo @ self.demo_tcp_poses[res.demo_index]
            else:  # the fixture frame, carried back from the demo's placement onto the test object
                T_world_query = T_test_demo @ invert_T(self.demo_motions[res.demo_index]) @ qs.T_world_frame
            seconds = time.perf_counter() - t0
            pred = Prediction(kind, T_world_query, -res.fitness, T_world_query[None], np.array([-res.fitness]),
                              seconds, stage_seconds={"registration": seconds})
        else:
            cfg = optimizer_config_for(self.method, self.task, kind, seed=seed, **self.overrides)
            # The optimiser makes the target from the stack as cfg.demo_target says (the mean: ``targets``).
            collision = self._collision(kind).with_cloud(cloud_world, seed=seed) if cfg.collision_weight > 0 else None
            res = optimise_query_pose(self.field_model(cloud_world, cfg), cloud_world, qs.points,
                                      self.demo_descriptors[kind], cfg, collision)
            pred = Prediction(kind, res.T_world_query, res.energy, res.candidates, res.energies, res.seconds,
                              iterations=res.iterations, stage_seconds=res.stage_seconds)
        if kind == "place":
            # The found query frame must coincide with the real fixture frame.
            pred.T_world_motion = qs.T_world_frame @ invert_T(pred.T_world_query)
        return apply_clearance(pred, cloud_world, self.fixture, qs.T_world_frame, self.clearance)

    def _collision(self, kind: str) -> CollisionEnergy:
        """The collision energy of ``kind``'s query frame (the builders cache it: it depends on the solids only)."""
        if kind == "grasp":
            return grasp_collision(self.clearance)
        return place_collision(self.fixture, self.sets[kind].T_world_frame, self.clearance)

    def field_model(self, cloud_world: np.ndarray, cfg: PoseOptimizerConfig):
        """The network whose field of ``cloud_world`` the optimiser reads: the model itself, or
        with ``cfg.size_match`` the model seeing the cloud resized toward the demos' size."""
        if cfg.size_match <= 0:
            return self.model
        cloud = np.asarray(cloud_world, dtype=np.float64)
        factor = (self.demo_size_m / rms_radius_m(cloud)) ** cfg.size_match
        return SizeMatched(self.model, cloud.mean(axis=0), factor)

    def _geom_registration(self, cloud_world: np.ndarray, seed: int) -> GeomResult:
        """One registration per demo serves both the grasp and the placement of a cloud: the
        last result is kept, keyed by the cloud's bytes (the placement reuses the grasp's seed)."""
        cloud = np.ascontiguousarray(cloud_world, dtype=np.float64)
        key = hashlib.sha1(cloud.tobytes()).hexdigest()
        if self._geom_last is None or self._geom_last[0] != key:
            self._geom_last = (key, register_to_demos(cloud, self._geom_demos, replace(self.geom_config, seed=seed)))
        return self._geom_last[1]

    def grasp(self, cloud_world: np.ndarray, seed: int | None = None) -> Prediction:
        return self._predict("grasp", cloud_world, self.seed if seed is None else seed)

    def place(self, cloud_world: np.ndarray, seed: int | None = None) -> Prediction:
        if "place" not in self.sets:
            raise ParameterError(f"task {self.task!r} has no placement")
        return self._predict("place", cloud_world, self.seed if seed is None else seed)
