"""``lndf eval``: batch transfer evaluation, one column or the whole of Table I."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

TaskName = Literal["mug_rack", "bowl_shelf", "bottle_shelf", "handle_grasp"]
MethodName = Literal["lndf", "ndf", "geom", "elndf"]
PoseName = Literal["upright", "arbitrary"]
ClassName = Literal["mug", "bowl", "bottle", "bowl_handle", "bottle_handle"]


@dataclass
class Eval:
    """Transfer a task's demos to unseen objects and check the results in physics.

    One column: --task T --method M (--test-class C | --objects DIR) --pose P.
    The paper's whole Table I: --suite table1 [--methods ...] [--poses ...]."""

    out: Path
    """Output folder (trials.jsonl, summary.json, table.md, bars.png); rerunning resumes."""
    task: TaskName | None = None
    """Task whose demos are transferred."""
    method: MethodName = "lndf"
    """Transfer method."""
    test_class: ClassName | None = None
    """Test objects from this class's test split."""
    objects: Path | None = None
    """Or: a folder of your own meshes (normalised on load like the shipped sets)."""
    pose: PoseName = "upright"
    """Initial pose of the test objects."""
    trials: int = 50
    """Trials per column."""
    workers: int = 2
    """Worker processes (the local backend)."""
    seed: int = 0
    """Seed for objects, poses, scales and the optimiser; every method sees the same trials."""
    demos: Path | None = None
    """Demos (a LeRobot dataset); default: the task's 10 oracle demos."""
    checkpoint: Path | None = None
    """Network checkpoint; default: the shipped one for the method."""
    split: Literal["test", "val"] = "test"
    """Objects from the class's test split, or "val" (seeds training never sees, to choose models on)."""
    clearance: bool = False
    """Move each predicted grasp or placement the shortest distance out of collision with the
    observed cloud, the table and the fixture before the physics check (off: the paper's
    protocol, poses executed as predicted)."""
    suite: Literal["table1"] | None = None
    """Run every column of the paper's Table I, all through one pool of --workers processes,
    trials round-robin over the columns (stopping early leaves every column grown evenly)."""
    methods: tuple[MethodName, ...] = ("lndf", "ndf", "geom")
    """With --suite: methods to run."""
    poses: tuple[PoseName, ...] = ("upright", "arbitrary")
    """With --suite: pose kinds to run."""
    report_only: bool = False
    """With --suite: run nothing; gather the finished trials under --out into the tables and plot."""
    backend: Literal["local", "ray"] = "local"
    """Where trials run: local worker processes, or Ray tasks (one a trial; the extra
    lndf-studio[cluster]; docs/cluster.md)."""
    address: str | None = None
    """With --backend ray: the cluster, auto (the one `ray start` runs on this machine),
    HOST:PORT or ray://HOST:PORT; default: start a local Ray with this machine's CPUs."""

    def run(self) -> int:
        from lndf.errors import ParameterError
        from lndf.evaluation.paper import COLUMNS, render_table
        from lndf.evaluation.runner import EvalConfig, evaluate, evaluate_many, gather, open_backend, plot_table1

        if self.suite is None:
            if self.task is None:
                raise ParameterError("give --task (or --suite table1)")
            cfg = EvalConfig(self.task, self.method, self.pose, self.trials, self.out, self.test_class, self.objects,
                             self.demos, self.checkpoint, self.workers, self.seed, split=self.split,
                             clearance=self.clearance)
            cfg.validate()  # before a cluster starts
            with open_backend(self.backend, self.address) as backend:
                summary = evaluate(cfg, backend=backend)
            print(json.dumps(summary))
            return 0
        cfgs = [EvalConfig(task, method, pose, self.trials, self.out / pose / method / f"{task}__{cls}", cls,
                           None, self.demos, self.checkpoint, self.workers, self.seed, split=self.split,
                           clearance=self.clearance)
                for pose in self.poses for method in self.methods for task, cls, _ in COLUMNS]
        if self.report_only:
            summaries = [s for s in map(gather, cfgs) if s is not None]
        else:
            for cfg in cfgs:
                cfg.validate()  # before a cluster starts
            with open_backend(self.backend, self.address) as backend:
                summaries = evaluate_many(cfgs, self.workers, backend=backend)
        if not summaries:
            raise ParameterError(f"{self.out}: no finished trials to report")
        table = render_table(summaries, poses=self.poses, methods=self.methods)
        self.out.mkdir(parents=True, exist_ok=True)
        (self.out / "table1.md").write_text(table + "\n")
        (self.out / "table1.json").write_text(json.dumps(summaries, indent=1))
        for pose in self.poses:
            plot_table1(summaries, pose, self.methods, self.out / f"table1_{pose}.png")
        print(table)
        return 0
