"""Seconds per transferred pose for two checkouts of this repository, interleaved pose by pose:
the before/after figure for a change to the transfer code. Feeds docs/evaluation.md, "Per pose:
starts, steps and query points" (the before/after check of a change; no figure of its own).

    git worktree add /tmp/before <commit>
    .venv/bin/python benchmarks/transfer_ab.py /tmp/before . --threads 2 --clouds 3

Each checkout runs in its own worker process whose ``lndf`` is imported from that checkout (the
worker starts in the checkout's folder with it on ``PYTHONPATH``, ahead of the installed one);
both use the default settings and the shipped L-NDF, and they take turns pose by pose so that
machine load hits both alike. Prints the medians and the energies, which should agree when the
change keeps the maths.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import tyro

_MARK = "@@ "
_WORKER = r"""
import json, sys
from pathlib import Path
import lndf  # first: it pins the CPU code path before numpy and torch load
import numpy as np
import torch
import lndf.model as model
import lndf.transfer._transfer as transfer
try:
    from lndf.transfer import load_task_demos
except ImportError:  # a checkout from before the demo loading moved to lndf.transfer
    from lndf.transfer import load_task_demos

torch.set_num_threads(int(sys.argv[1]))
print("@@ " + json.dumps(str(Path(lndf.__file__).resolve().parent)), flush=True)
transferers, demos = {}, {}
for line in sys.stdin:
    task, index, kind = line.split()
    if task not in transferers:
        demos[task] = load_task_demos(task)
        transferers[task] = transfer.Transferer(task, demos[task], "lndf", model.load_model())
    pred = getattr(transferers[task], kind)(np.asarray(demos[task][int(index)].cloud_world))
    print("@@ " + json.dumps([pred.seconds, float(pred.energy)]), flush=True)
"""
"""One checkout's worker: replies with its ``lndf`` folder, then one (seconds, energy) per
``task demo_index kind`` line."""


@dataclass
class Args:
    """Time the transfer code of two checkouts, interleaved pose by pose."""

    before: tyro.conf.Positional[Path]
    """The checkout before the change (e.g. a ``git worktree``)."""
    after: tyro.conf.Positional[Path]
    """The checkout after it (e.g. ``.``)."""
    threads: int = 2
    """Torch threads in each worker."""
    clouds: int = 3
    """Demo clouds per task to transfer to."""
    tasks: tuple[str, ...] = ("mug_rack", "bowl_shelf")
    """Tasks whose demos are transferred to their own demo clouds."""


def _reply(proc: subprocess.Popen):
    for line in proc.stdout:
        if line.startswith(_MARK):
            return json.loads(line[len(_MARK):])
    raise SystemExit(f"a worker stopped (exit code {proc.wait()})")


def _start(root: Path, threads: int) -> subprocess.Popen:
    """A worker whose ``lndf`` is ``root``'s (refused if it imported another one)."""
    root = root.resolve()
    env = os.environ | {"PYTHONPATH": os.pathsep.join(filter(None, [str(root), os.environ.get("PYTHONPATH")]))}
    proc = subprocess.Popen([sys.executable, "-c", _WORKER, str(threads)], cwd=root, env=env,
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    found = Path(_reply(proc))
    if not found.is_relative_to(root):
        proc.kill()
        raise SystemExit(f"{root}: the worker imported lndf from {found}, not from this checkout")
    return proc


def main(args: Args) -> None:
    workers = {"before": _start(args.before, args.threads), "after": _start(args.after, args.threads)}
    try:
        print(f"{'task':12s} {'checkout':8s} {'s/pose':>7s}  energies (threads={args.threads})")
        for task in args.tasks:
            results: dict[str, list[tuple[float, float]]] = {name: [] for name in workers}
            for index in range(args.clouds):
                for kind in ("grasp", "place"):
                    for name, proc in workers.items():
                        proc.stdin.write(f"{task} {index} {kind}\n")
                        proc.stdin.flush()
                        seconds, energy = _reply(proc)
                        results[name].append((seconds, energy))
            for name, rows in results.items():
                energies = " ".join(f"{e:.4f}" for _, e in rows)
                print(f"{task:12s} {name:8s} {statistics.median(s for s, _ in rows):7.2f}  {energies}")
    finally:
        for proc in workers.values():
            proc.stdin.close()
            proc.wait()


if __name__ == "__main__":
    main(tyro.cli(Args))
