"""A Table I column

Runs one column of the paper's Table I: a task's ten demos transferred to unseen test objects
of one class, each trial (object, scale, pose, 4-camera cloud, predicted grasp and placement)
checked in physics, and the grasp / place / overall success rates set beside the paper's.
Trials run in worker processes and are appended to trials.jsonl as they finish, so rerunning
with the same --out resumes; more --trials extends the column.

The flags are the library's own ``lndf.evaluation.EvalConfig`` (the same as ``lndf eval
column``), with defaults for a short run: ten trials of L-NDF on Mug -> Mug.

    .venv/bin/python examples/05_a_table1_column.py
    .venv/bin/python examples/05_a_table1_column.py --method geom --task bowl_shelf --test-class mug
    .venv/bin/python examples/05_a_table1_column.py --trials 50 --pose arbitrary --out runs/examples/05-arbitrary
"""

from __future__ import annotations

import time
from pathlib import Path

import lndf  # noqa: F401  (first: pins the CPU code paths before numpy and torch load)
import tyro

from lndf.evaluation import EvalConfig, evaluate, read_records

DEFAULT = EvalConfig(task="mug_rack", method="lndf", test_class="mug", trials=10, out=Path("runs/examples/05"))


def main(cfg: EvalConfig) -> None:
    cfg.validate()  # a wrong combination fails here, before any worker starts
    print(f"column {cfg.task} -> {cfg.test_class or cfg.objects_dir}, method {cfg.method}, pose {cfg.pose}, "
          f"{cfg.trials} trials on {cfg.workers} workers")
    done_before = sum(t < cfg.trials for t in read_records(cfg.out / "trials.jsonl"))  # a rerun resumes
    t0 = time.perf_counter()
    summary = evaluate(cfg)
    print(f"{summary['trials']} trials ({summary['trials'] - done_before} run now) in {time.perf_counter() - t0:.0f} s, "
          f"median {summary['median_trial_s']} s a trial")
    paper = summary.get("paper") or {}
    for metric in ("grasp", "place", "overall"):
        if summary.get(metric) is not None:
            theirs = paper.get(metric)
            print(f"  {metric:<8} {summary[metric]:6.1%}   paper {'-' if theirs is None else f'{theirs:.1%}'}")
    print(f"grasp outcomes: {summary['grasp_reasons']}")
    if "place_reasons" in summary:
        print(f"place outcomes: {summary['place_reasons']}")
    for name in ("trials.jsonl", "summary.json", "table.md", "bars.png"):
        if (cfg.out / name).exists():
            print(f"wrote {cfg.out / name}")


if __name__ == "__main__":
    main(tyro.cli(EvalConfig, default=DEFAULT, description=__doc__.split("\n\n")[0]))
