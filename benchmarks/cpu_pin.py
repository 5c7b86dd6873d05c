"""What pinning the CPU code path costs, in trials/min and CPU seconds a trial. Feeds
docs/evaluation.md, "Same records on other CPUs" (the **Cost** table).

    .venv/bin/python benchmarks/cpu_pin.py --trials 6 --settings pinned unpinned compatible

The same trials of one column run on the pinned path and on the unpinned one
(``LNDF_PIN_CPU=0``; optionally ``compatible`` too), side by side. One worker process per setting,
each with its transferer built once, runs the trials in turn (trial 0 pinned, trial 0 unpinned,
trial 1 pinned, ...), so load on the machine hits all alike. Prints trials/min (from the trials'
own wall times, start-up excluded), seconds per transferred pose, the CPU seconds per trial
(steadier than wall time on a busy machine) and how many trials kept the first setting's outcome.

This script imports nothing from lndf itself: the parent's environment reaches both workers
unpinned, and each worker pins (or not) as it imports lndf.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
from dataclasses import dataclass
from typing import Literal

import tyro

_MARK = "@@ "
_SETTINGS = {"pinned": None, "unpinned": "0", "compatible": "compatible"}
"""``LNDF_PIN_CPU`` per setting (None: unset, the default pin)."""
_WORKER = r"""
import json, sys, time
from lndf import _cpu
from lndf.transfer import WORKER_TORCH_THREADS, make_transferer
from lndf.evaluation import TrialSpec, run_trial

task, method, pose, test_class, seed = sys.argv[1:6]
transferer = make_transferer(task, method, seed=int(seed))
print("@@ " + json.dumps(_cpu.describe(_cpu.code_path(WORKER_TORCH_THREADS))), flush=True)
for line in sys.stdin:
    cpu_s = time.process_time()
    record = run_trial(TrialSpec(task, method, pose, int(line), int(seed), test_class), transferer)
    print("@@ " + json.dumps(record | {"cpu_seconds": time.process_time() - cpu_s}), flush=True)
"""


@dataclass
class Args:
    """Time one column's trials on the pinned and the unpinned CPU code path, side by side."""

    task: str = "mug_rack"
    """Task of the column."""
    method: str = "lndf"
    """Transfer method."""
    test_class: str = "mug"
    """Test class of the column."""
    pose: str = "upright"
    """Pose kind (upright or arbitrary)."""
    trials: int = 6
    """Trials per setting (trials 0 to N-1)."""
    seed: int = 0
    """Evaluation seed."""
    settings: tuple[Literal["pinned", "unpinned", "compatible"], ...] = ("pinned", "unpinned")
    """Settings to compare: pinned (the default pin), unpinned (LNDF_PIN_CPU=0), compatible
    (LNDF_PIN_CPU=compatible)."""


def _reply(proc: subprocess.Popen):
    for line in proc.stdout:
        if line.startswith(_MARK):
            return json.loads(line[len(_MARK):])
    raise SystemExit(f"a worker stopped (exit code {proc.wait()})")


def main(args: Args) -> None:
    if "lndf" in sys.modules:
        raise SystemExit("run this as a script: an imported lndf would pin both workers")
    base = {k: v for k, v in os.environ.items() if k != "LNDF_PIN_CPU"}
    settings = {name: base | ({"LNDF_PIN_CPU": _SETTINGS[name]} if _SETTINGS[name] else {}) for name in args.settings}
    argv = [sys.executable, "-c", _WORKER, args.task, args.method, args.pose, args.test_class, str(args.seed)]
    workers = {name: subprocess.Popen(argv, env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
               for name, env in settings.items()}
    paths = {name: _reply(proc) for name, proc in workers.items()}  # transferers built (demos made once)
    records: dict[str, list[dict]] = {name: [] for name in workers}
    for trial in range(args.trials):
        for name, proc in workers.items():
            proc.stdin.write(f"{trial}\n")
            proc.stdin.flush()
            records[name].append(_reply(proc))
        print(f"trial {trial}: " + ", ".join(f"{n} {r[-1]['seconds']:.1f} s" for n, r in records.items()),
              file=sys.stderr)
    for proc in workers.values():
        proc.stdin.close()
        proc.wait()

    print(f"{args.task} / {args.method} / {args.test_class} / {args.pose}, trials 0-{args.trials - 1}, "
          f"seed {args.seed}, one worker per setting, in turn trial by trial")
    print(f"{'':10s} {'trials/min':>10s} {'s/trial':>8s} {'s/pose median':>14s} {'s/pose mean':>12s} "
          f"{'CPU s/trial':>12s}  code path")
    for name, rows in records.items():
        trial_s = [r["seconds"] for r in rows]
        pose_s = [r[k]["seconds"] for r in rows for k in ("grasp", "place") if "seconds" in r.get(k, {})]
        print(f"{name:10s} {60 * len(trial_s) / sum(trial_s):10.2f} {statistics.mean(trial_s):8.2f} "
              f"{statistics.median(pose_s):14.2f} {statistics.mean(pose_s):12.2f} "
              f"{statistics.mean(r['cpu_seconds'] for r in rows):12.2f}  {paths[name]}")
    first, *others = records
    for name in others:
        same = sum(a["overall"] == b["overall"] for a, b in zip(records[first], records[name]))
        print(f"overall outcome of {name} the same as {first} in {same} of {args.trials} trials")


if __name__ == "__main__":
    main(tyro.cli(Args))
