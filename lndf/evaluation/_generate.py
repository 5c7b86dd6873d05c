"""Data multiplication from a handful of authored demos (MimicGen-style): transfer a task's
demos to new objects, synthesise each episode's full trajectory in physics, keep only those that
succeed, and write them as one LeRobot dataset.

Each attempt is a pure function of (task, test class, pose kind, seed, attempt index) and the
encoded demos, so attempts run in worker processes (a local pool, or Ray tasks with
``backend=RayBackend(...)``) and the same seed gives the same dataset: the first ``count``
successful attempts in attempt order, whichever finished first.
"""

from __future__ import annotations

from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tqdm import tqdm

from lndf.dataset import export_demos
from lndf.demos._record import build_demo
from lndf.errors import LndfError
from lndf.evaluation import _runner as runner
from lndf.evaluation._ray_backend import Failure
from lndf.evaluation._config import GenerateConfig
from lndf.evaluation._trial import TrialSpec, sample_world
from lndf.sim._trajectory import simulate_trajectory
from lndf.tasks import get_task

if TYPE_CHECKING:
    from lndf.evaluation._ray_backend import RayBackend

__all__ = ["GenerateConfig", "GenerateReport", "generate_dataset", "attempt_episode"]


@dataclass
class GenerateReport:
    path: Path | None
    kept: int
    attempts: int
    reasons: dict[str, int]

    @property
    def yield_fraction(self) -> float:
        return self.kept / self.attempts if self.attempts else 0.0


def attempt_episode(task_name: str, test_class: str | None, pose: str, seed: int, index: int, transferer,
                    objects_dir: str | None = None):
    """One transfer attempt: (Demo, "ok") if the synthesised episode succeeds, else (None, why).
    The object is drawn from ``test_class``'s test split, or from the meshes in ``objects_dir``."""
    task = get_task(task_name)
    world = sample_world(TrialSpec(task_name, transferer.method, pose, index, seed, test_class, objects_dir))
    try:
        if len(world.cloud_world) < 50:
            return None, "no_cloud"
        grasp = transferer.grasp(world.cloud_world, seed=world.method_seed)
        T_grasp, T_place_obj, T_place_tcp = grasp.T_world_tcp, None, None
        if task.has_place:
            place = transferer.place(world.cloud_world, seed=world.method_seed + 1)
            T_place_obj = place.T_world_motion @ world.pose.T_world_obj
            T_place_tcp = place.T_world_motion @ T_grasp
        traj = simulate_trajectory(world.scene, world.pose.T_world_obj, T_grasp, T_place_tcp,
                                   object_held=world.pose.held, T_world_obj_place=T_place_obj)
        if not traj.success:
            return None, traj.reason
        demo = build_demo(task_name, world.object_ref, pose_kind=pose, T_world_obj_start=world.pose.T_world_obj,
                          cloud_world=world.cloud_world, cameras=world.cameras, T_world_tcp_grasp=T_grasp,
                          T_world_obj_place=T_place_obj, trajectory=traj,
                          info={"source": "transfer", "method": transferer.method, "grasp_energy": grasp.energy,
                                "attempt": index, "seed": seed, "optimizer": dict(transferer.overrides)})
        return demo, "ok"
    finally:
        world.scene.close()


_WORKER: dict[str, Any] = {}


def _init(task: str, method: str, demos: str | None, checkpoint: str | None, seed: int, clearance: bool,
          optimizer: tuple[str, ...]) -> None:
    _WORKER["transferer"] = runner.make_transferer(task, method, demos, checkpoint, seed, clearance, optimizer)


def _guarded_attempt(transferer, args):
    """An attempt; one that raises is an outcome ("error: ..."), not the end of the run."""
    task, test_class, pose, seed, index, objects_dir = args
    try:
        return index, *attempt_episode(task, test_class, pose, seed, index, transferer, objects_dir)
    except LndfError as exc:
        return index, None, f"error: {exc}"
    except Exception as exc:
        return index, None, f"error: {type(exc).__name__}: {exc}"


def _attempt(args):
    return _guarded_attempt(_WORKER["transferer"], args)


def _remote_attempt(ctx: dict, args):
    """An attempt as a Ray task: ``ctx`` is ``shared_context``'s, fetched once per worker."""
    return _guarded_attempt(runner.remote_transferer(ctx), args)


def _in_attempt_order(results):
    """``(index, result)`` pairs in any order -> the same pairs in index order (the local pool's)."""
    waiting: dict[int, Any] = {}
    following = 0
    for index, result in results:
        waiting[index] = result
        while following in waiting:
            yield following, waiting.pop(following)
            following += 1


def generate_dataset(cfg: GenerateConfig, progress: bool = True, backend: RayBackend | None = None) -> GenerateReport:
    """Transfer until ``cfg.count`` successful episodes (or ``max_attempts``), then write them.
    With ``backend`` (an entered ``RayBackend``) each attempt is a Ray task; the episodes
    come back to this process, which alone writes the dataset."""
    cfg.validate()
    max_attempts = cfg.max_attempts or 4 * cfg.count
    runner.load_task_demos(cfg.task, cfg.demos)  # generate default demos once, before the workers start
    init = (cfg.task, cfg.method, None if cfg.demos is None else str(cfg.demos),
            None if cfg.checkpoint is None else str(cfg.checkpoint), cfg.seed, cfg.clearance, tuple(cfg.optimizer))
    kept: dict[int, Any] = {}
    reasons: Counter = Counter()
    attempts = 0
    source = cfg.test_class if cfg.objects_dir is None else Path(cfg.objects_dir).name
    bar = tqdm(total=cfg.count, desc=f"generate {cfg.task}/{source}", unit="episode", disable=not progress)
    objects_dir = None if cfg.objects_dir is None else str(Path(cfg.objects_dir).resolve())
    jobs = ((cfg.task, cfg.test_class, cfg.pose, cfg.seed, i, objects_dir) for i in range(max_attempts))

    def consume(results) -> None:
        nonlocal attempts
        for index, demo, why in results:
            attempts += 1
            reasons[why] += 1
            if demo is not None and len(kept) < cfg.count:
                kept[index] = demo
                bar.update(1)
            bar.set_postfix(yield_=f"{len(kept)}/{attempts}")
            if len(kept) >= cfg.count:
                return

    if backend is not None:
        shared = backend.share(runner.shared_context(cfg.task, cfg.method, cfg.demos, cfg.checkpoint, cfg.seed,
                                                     cfg.clearance, cfg.optimizer))
        results = backend.map(_remote_attempt, ((shared, job) for job in jobs))
        try:
            consume((i, None, f"error: {r.reason}") if isinstance(r, Failure) else r
                    for i, r in _in_attempt_order(results))
        finally:
            results.close()  # enough kept: the attempts still out are cancelled
    elif cfg.workers <= 1:
        _init(*init)
        consume(_attempt(j) for j in jobs)
    else:
        with ProcessPoolExecutor(max_workers=cfg.workers, initializer=_init, initargs=init) as pool:
            # Bounded batches so that work stops soon after enough episodes are kept.
            batch = max(cfg.workers * 2, 4)
            pending = list(jobs)
            while pending and len(kept) < cfg.count:
                chunk, pending = pending[:batch], pending[batch:]
                consume(pool.map(_attempt, chunk))
    bar.close()
    demos = [kept[i] for i in sorted(kept)]
    path = None
    if demos:
        path = export_demos(demos, cfg.out, repo_id=cfg.repo_id, overwrite=cfg.overwrite, progress=progress)
    return GenerateReport(path, len(demos), attempts, dict(reasons))
