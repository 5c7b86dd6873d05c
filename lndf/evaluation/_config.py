"""What an evaluation or a data-multiplication run is asked to do. These dataclasses are what
``lndf eval column``, ``lndf eval suite`` and ``lndf dataset generate`` parse (their field
docstrings are the ``--help``), and ``validate()`` checks them before a worker or a cluster
starts. Light to import: nothing here loads the simulator or the networks."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

import tyro

from lndf.errors import ParameterError
from lndf.evaluation._paper import COLUMNS
from lndf.objects._formats import mesh_files
from lndf.tasks import CATEGORIES, DEFAULT_METHOD, FIELD_METHODS, METHODS, POSE_KINDS, Category, MethodName, PoseKind, TaskName, get_task

__all__ = ["BackendConfig", "EvalConfig", "GenerateConfig", "SuiteConfig"]

Split = Literal["test", "val"]


def _check_common(task: str, method: str, pose: str, test_class: str | None, objects_dir: Path | None,
                  checkpoint: Path | None, workers: int, split: str = "test") -> None:
    get_task(task)
    if method not in METHODS:
        raise ParameterError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")
    if pose not in POSE_KINDS:
        raise ParameterError(f"unknown pose {pose!r}; choose one of {', '.join(POSE_KINDS)}")
    if (test_class is None) == (objects_dir is None):
        raise ParameterError("give exactly one of --test-class or --objects")
    if test_class is not None and test_class not in CATEGORIES:
        raise ParameterError(f"unknown test class {test_class!r}; choose one of {', '.join(CATEGORIES)}")
    if objects_dir is not None and (not Path(objects_dir).is_dir() or not mesh_files(objects_dir)):
        raise ParameterError(f"{objects_dir}: no mesh files (obj/stl/ply/glb/off) in this folder")
    if split not in ("test", "val"):
        raise ParameterError(f"unknown split {split!r}; choose test or val")
    if workers < 1:
        raise ParameterError(f"workers must be >= 1, got {workers}")
    if checkpoint is not None and not Path(checkpoint).is_file():
        raise ParameterError(f"{checkpoint}: no such checkpoint file")


def _check_optimizer(method: str, optimizer: tuple[str, ...]) -> None:
    """``--optimizer`` items name fields of the transfer optimiser, for a method that has one."""
    if not optimizer:
        return
    if method not in FIELD_METHODS:
        raise ParameterError(f"--optimizer is for the descriptor methods ({', '.join(FIELD_METHODS)}); "
                             f"{method} has no optimiser")
    # lazy: the optimiser's module loads torch; only a run with --optimizer pays for it here
    from lndf.transfer._optimizer import PoseOptimizerConfig

    PoseOptimizerConfig.parse_overrides(optimizer)


@dataclass(frozen=True, kw_only=True)
class EvalConfig:
    """One column of Table I: transfer a task's demos to unseen objects and check each result in
    physics (trials.jsonl, summary.json, table.md and bars.png under --out; rerunning resumes)."""

    task: TaskName
    """Task whose demos are transferred."""
    out: Path
    """Output folder; a rerun skips the trials it holds."""
    method: MethodName = DEFAULT_METHOD
    """Transfer method."""
    pose: PoseKind = "upright"
    """Initial pose of the test objects."""
    trials: int = 50
    """Trials in the column."""
    test_class: Category | None = None
    """Test objects from this class (its test split, or --split val)."""
    objects_dir: Annotated[Path | None, tyro.conf.arg(name="objects")] = None
    """Or: a folder of your own meshes (obj/stl/ply/glb/off), imported like the shipped sets."""
    demos: Path | None = None
    """Demos (a LeRobot dataset); default: the task's 10 oracle demos."""
    checkpoint: Path | None = None
    """Network checkpoint; default: the shipped one for the method."""
    workers: int = 2
    """Worker processes (the local backend)."""
    seed: int = 0
    """Seed for objects, poses, scales and the optimiser; every method sees the same trials."""
    split: Split = "test"
    """Objects of --test-class from its "test" split, or "val": held-out train-split seeds that
    training never sees, for choosing between models."""
    clearance: bool = False
    """Collision-aware transfer: the field methods' search pays for putting the gripper into
    the observed cloud or the table, or the object into the fixture, and each predicted grasp
    or placement still in collision is moved the shortest distance out of it before the physics
    check (off: the paper's protocol, poses executed as predicted, as in the shipped Table I
    records)."""
    optimizer: tuple[str, ...] = ()
    """Transfer optimiser settings to change from the method's own, as FIELD=VALUE (the fields of
    lndf.transfer.PoseOptimizerConfig), e.g. --optimizer iterations=100 refine_points=300; field
    methods only. They are recorded with the column, which then resumes only with the same."""

    def validate(self) -> None:
        _check_common(self.task, self.method, self.pose, self.test_class, self.objects_dir, self.checkpoint,
                      self.workers, self.split)
        if self.trials < 1:
            raise ParameterError(f"trials must be >= 1, got {self.trials}")
        _check_optimizer(self.method, self.optimizer)


@dataclass(frozen=True, kw_only=True)
class SuiteConfig:
    """The paper's whole Table I: every column for each method and pose kind, all through one pool
    of --workers processes, trials round-robin over the columns (stopping early leaves every
    column grown evenly). Writes table1.md, table1.json and table1_<pose>.png under --out."""

    out: Path
    """Output folder: one column folder per pose/method/task__class; a rerun resumes."""
    methods: tuple[MethodName, ...] = ("elndf", "lndf", "ndf", "geom")
    """Methods to run."""
    poses: tuple[PoseKind, ...] = ("upright", "arbitrary")
    """Pose kinds to run."""
    trials: int = 50
    """Trials a column."""
    workers: int = 2
    """Worker processes (the local backend)."""
    seed: int = 0
    """Seed for objects, poses, scales and the optimiser; every method sees the same trials."""
    demos: Path | None = None
    """Demos for every task (a LeRobot dataset); default: each task's 10 oracle demos."""
    checkpoint: Path | None = None
    """Network checkpoint for the field methods; default: each method's shipped one."""
    split: Split = "test"
    """Test objects from each class's "test" split, or "val" (seeds training never sees)."""
    clearance: bool = False
    """Collision-aware search and clearance of the predicted poses (see ``eval column``)."""
    optimizer: tuple[str, ...] = ()
    """Transfer optimiser settings, FIELD=VALUE, for the field methods' columns (see ``eval
    column``; Geom's columns run as they are)."""
    report_only: bool = False
    """Run nothing: gather the finished trials under --out into the tables and plots."""

    def columns(self) -> list[EvalConfig]:
        """One ``EvalConfig`` a column, in the order poses, methods, Table I's columns."""
        return [EvalConfig(task=task, method=method, pose=pose, trials=self.trials,
                           out=self.out / pose / method / f"{task}__{cls}", test_class=cls, demos=self.demos,
                           checkpoint=self.checkpoint, workers=self.workers, seed=self.seed, split=self.split,
                           clearance=self.clearance, optimizer=self.optimizer if method in FIELD_METHODS else ())
                for pose in self.poses for method in self.methods for task, cls, _ in COLUMNS]

    def validate(self) -> None:
        if not self.methods or not self.poses:
            raise ParameterError("give at least one method (--methods) and one pose kind (--poses)")
        for column in self.columns():
            column.validate()


@dataclass(frozen=True, kw_only=True)
class GenerateConfig:
    """Multiply a task's demos: transfer them to new objects, keep the episodes whose synthesised
    trajectory succeeds in physics, write them as one LeRobot dataset and report the yield."""

    task: TaskName
    """Task whose demos are transferred."""
    count: int
    """Successful episodes wanted."""
    out: Path
    """Output dataset folder."""
    test_class: Category | None = None
    """Class of the new objects (from its test split); give this or --objects."""
    objects_dir: Annotated[Path | None, tyro.conf.arg(name="objects")] = None
    """A folder of your own meshes (obj/stl/ply/glb/off) to put the demos on instead of a class:
    each is imported (units, up axis, repair) as ``lndf eval column --objects`` does, and the
    dataset ships each mesh it used."""
    demos: Path | None = None
    """Demos (a LeRobot dataset); default: the task's oracle demos."""
    method: MethodName = DEFAULT_METHOD
    """Transfer method."""
    pose: PoseKind = "upright"
    """Initial pose of the new objects."""
    workers: int = 2
    """Worker processes (the local backend)."""
    seed: int = 0
    """Seed for objects, poses and the optimiser."""
    max_attempts: int | None = None
    """Stop after this many transfers (default 4 x count)."""
    checkpoint: Path | None = None
    """Network checkpoint (default: the shipped one)."""
    repo_id: str = "local/lndf_generated"
    """Dataset id recorded in the dataset."""
    overwrite: bool = False
    """Replace an existing output folder."""
    clearance: bool = True
    """Collision-aware transfer (the search avoids the observed cloud, the table and the
    fixture, and each pose still in collision is moved out of it) before it is tried in physics
    (False: as the method predicts it): more attempts succeed."""
    optimizer: tuple[str, ...] = ()
    """Transfer optimiser settings to change, FIELD=VALUE as for eval column; field methods only."""

    def validate(self) -> None:
        if self.count < 1:
            raise ParameterError(f"count must be >= 1, got {self.count}")
        if self.max_attempts is not None and self.max_attempts < 1:
            raise ParameterError(f"max_attempts must be >= 1, got {self.max_attempts}")
        _check_common(self.task, self.method, self.pose, self.test_class, self.objects_dir, self.checkpoint,
                      self.workers)
        _check_optimizer(self.method, self.optimizer)
        if Path(self.out).exists() and not self.overwrite:
            raise ParameterError(f"{self.out} exists; choose another --out or pass --overwrite")


@dataclass(frozen=True, kw_only=True)
class BackendConfig:
    """Where trials or attempts run."""

    backend: Literal["local", "ray"] = "local"
    """Local worker processes, or Ray tasks (one a trial; the extra lndf-studio[cluster]; see
    docs/cluster.md). Results are written on this machine either way."""
    address: str | None = None
    """With --backend ray: the cluster, auto (the one `ray start` runs on this machine),
    HOST:PORT or ray://HOST:PORT; default: start a local Ray with this machine's CPUs."""

    def validate(self) -> None:
        if self.backend == "local" and self.address is not None:
            raise ParameterError(f"--address {self.address} is for --backend ray: add --backend ray or leave "
                                 "--address out")
        if self.backend not in ("local", "ray"):
            raise ParameterError(f"unknown backend {self.backend!r}; choose local or ray")
