"""Paired overall successes of finished Table I trials judged again with collision clearance,
without transferring again. Feeds docs/evaluation.md, "Collision clearance" (and the records of
docs/table1_clearance/).

    .venv/bin/python benchmarks/rejudge_clearance.py --records docs/table1/records \\
        --out runs/table1_clearance --methods lndf --workers 2
    lndf eval suite --methods lndf --clearance --report-only --out runs/table1_clearance

The clearance shift only moves a method's answer after the method has found it, so a column's
recorded poses are what a shift-only ``lndf eval column --clearance --optimizer
collision_weight=0`` run would have found (the default ``--clearance`` also makes the search pay
for collisions, which changes the answers and needs a fresh run): each trial's world (object,
pose, observed cloud) is rebuilt from its seed, the recorded grasp and placement are cleared
against that cloud and checked in physics again. The output folders are laid out (and their
config.json written) as ``lndf eval suite --clearance --optimizer collision_weight=0 --out OUT``
writes them, so the report, and any further trials, come from ``lndf eval`` itself. Columns on your own meshes
(``--objects``) are re-judged the same way, e.g. those of ``scripts/real_meshes.py``:

    .venv/bin/python benchmarks/rejudge_clearance.py --records runs/real --out runs/real_clearance --methods elndf
    .venv/bin/python scripts/real_meshes.py --meshes SCANS --clearance --report-only --out runs/real_clearance

Resumable (trials already in the output are skipped). Poses are recorded to 1e-6 m, so a replayed
trial equals a fresh clearance run's except where a pose sits within a micrometre of a lattice
decision.
"""

from __future__ import annotations

import dataclasses
import json
import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import lndf  # noqa: F401  (first: it pins the CPU code path before numpy and torch load)
import numpy as np
import tyro
from tqdm import tqdm

from lndf.errors import LndfError
from lndf.evaluation import _runner as runner
from lndf.evaluation import EvalConfig
from lndf.evaluation import TrialSpec, run_trial
from lndf.geometry import invert_T
from lndf.tasks import FIELD_METHODS, get_task
from lndf.transfer import ClearanceConfig
from lndf.transfer import place_query_set
from lndf.transfer import Prediction, apply_clearance


@dataclass
class Args:
    """Re-judge recorded Table I trials with collision clearance."""

    records: Path
    """An ``lndf eval suite`` output folder (pose/method/task__class/trials.jsonl)."""
    out: Path
    """Where the re-judged columns go (same layout)."""
    methods: tuple[str, ...] = ("lndf",)
    """Methods whose columns to re-judge."""
    workers: int = 2
    """Worker processes."""
    trials: int | None = None
    """Only the first N trials of each column (default: all)."""


class _Replay:
    """Answers ``run_trial``'s transfer calls with a trial's recorded poses, then clears them."""

    def __init__(self, task: str, record: dict):
        self.task, self.record = get_task(task), record
        self.config = ClearanceConfig()

    def _prediction(self, kind: str, T: list, seconds: float, steps: int, energy: float) -> Prediction:
        T = np.asarray(T, dtype=np.float64)
        return Prediction(kind, T, energy, T[None], np.array([energy]), seconds, iterations=steps)

    def grasp(self, cloud_world: np.ndarray, seed: int) -> Prediction:
        g = self.record["grasp"]
        pred = self._prediction("grasp", g["T_world_tcp"], g["seconds"], g["steps"], g["energy"])
        return apply_clearance(pred, cloud_world, self.task.fixture, np.eye(4), self.config)

    def place(self, cloud_world: np.ndarray, seed: int) -> Prediction:
        p = self.record["place"]
        frame = place_query_set(self.task.name, 10, 0).T_world_frame
        motion = np.asarray(p["T_world_obj_place"]) @ invert_T(np.asarray(self.record["T_world_obj"]))
        pred = self._prediction("place", invert_T(motion) @ frame, p["seconds"], p["steps"], p["energy"])
        pred.T_world_motion = motion
        return apply_clearance(pred, cloud_world, self.task.fixture, frame, self.config)


def _rejudge(spec: TrialSpec, record: dict) -> dict:
    if "T_world_tcp" not in record.get("grasp", {}):  # no cloud, or an error: nothing to re-judge
        return record
    import torch

    torch.set_num_threads(1)
    try:
        return run_trial(spec, _Replay(spec.task, record))
    except LndfError as exc:  # as lndf eval records a trial that raises
        return {"trial": spec.trial, "error": str(exc), "grasp": {"success": False, "reason": "error"}, "overall": False}


def main(args: Args) -> None:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    jobs, logs = [], {}
    for config_path in sorted(args.records.glob("*/*/*/config.json")):
        stored = json.loads(config_path.read_text())
        if stored["method"] not in args.methods:
            continue
        column = config_path.parent
        out = args.out / column.relative_to(args.records)
        records = runner.read_records(column / "trials.jsonl")
        optional = lambda key: None if stored.get(key) is None else Path(stored[key])  # noqa: E731
        cfg = EvalConfig(task=stored["task"], method=stored["method"], pose=stored["pose"],
                         trials=max(records, default=0) + 1, out=out, test_class=stored["test_class"],
                         objects_dir=optional("objects_dir"),
                         demos=optional("demos"), checkpoint=optional("checkpoint"), workers=1, seed=stored["seed"],
                         split=stored.get("split", "test"), clearance=True,
                         optimizer=("collision_weight=0",) if stored["method"] in FIELD_METHODS else ())
        source = dataclasses.replace(cfg, out=column, clearance=False, optimizer=())
        if not runner._same_settings(stored["method_settings"], runner._method_settings(source)):
            raise SystemExit(f"{column} was run with another checkpoint or other transfer settings than this "
                             "checkout's; re-judging it here would mix two methods")
        done, _, _ = runner._prepare(cfg)
        logs[out] = open(out / "trials.jsonl", "a")
        for trial, record in sorted(records.items()):
            if trial not in done and (args.trials is None or trial < args.trials):
                objects_dir = None if cfg.objects_dir is None else str(cfg.objects_dir)
                spec = TrialSpec(cfg.task, cfg.method, cfg.pose, trial, cfg.seed, cfg.test_class, objects_dir, cfg.split)
                jobs.append((out, spec, record))
    with ProcessPoolExecutor(max_workers=args.workers) as pool, tqdm(total=len(jobs), unit="trial") as bar:
        futures = {pool.submit(_rejudge, spec, record): out for out, spec, record in jobs}
        for fut in as_completed(futures):
            log = logs[futures[fut]]
            log.write(json.dumps(fut.result()) + "\n")
            log.flush()
            bar.update(1)
    for log in logs.values():
        log.close()


if __name__ == "__main__":
    main(tyro.cli(Args))
