"""Seconds per transferred pose for two checkouts of this repository (default settings, shipped
L-NDF), interleaved pose by pose in one process so that machine load hits both alike: the
before/after figure for a change to the transfer code. Prints the medians and the energies, which
should agree when the change keeps the maths.

    git worktree add /tmp/before <commit>
    .venv/bin/python scripts/bench_transfer_ab.py /tmp/before . [--threads 2] [--clouds 3]
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

import numpy as np


def _import_checkout(root: Path):
    """This checkout's ``lndf`` modules (dropping any already imported)."""
    for name in [m for m in sys.modules if m == "lndf" or m.startswith("lndf.")]:
        del sys.modules[name]
    sys.path.insert(0, str(root))
    try:
        import lndf.evaluation.runner as runner
        import lndf.model as model
        import lndf.transfer.transfer as transfer
    finally:
        sys.path.pop(0)
    if not Path(transfer.__file__).resolve().is_relative_to(root.resolve()):
        raise SystemExit(f"{root}: imported lndf from {transfer.__file__}, not from this checkout")
    return transfer, runner, model


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("before", type=Path)
    parser.add_argument("after", type=Path)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--clouds", type=int, default=3, help="demo clouds per task to transfer to")
    parser.add_argument("--tasks", nargs="+", default=["mug_rack", "bowl_shelf"])
    args = parser.parse_args()
    import torch

    torch.set_num_threads(args.threads)
    checkouts = {"before": _import_checkout(args.before), "after": _import_checkout(args.after)}
    print(f"{'task':12s} {'checkout':8s} {'s/pose':>7s}  energies (threads={args.threads})")
    for task in args.tasks:
        transferers, demos = {}, None
        for name, (transfer, runner, model) in checkouts.items():
            demos = runner.load_task_demos(task)
            transferers[name] = transfer.Transferer(task, demos, "lndf", model.load_model())
        results = {name: [] for name in checkouts}
        for d in demos[:args.clouds]:
            for kind in ("grasp", "place"):
                for name, tr in transferers.items():
                    pred = getattr(tr, kind)(np.asarray(d.cloud_world))
                    results[name].append((pred.seconds, pred.energy))
        for name, rows in results.items():
            energies = " ".join(f"{e:.4f}" for _, e in rows)
            print(f"{task:12s} {name:8s} {statistics.median(s for s, _ in rows):7.2f}  {energies}")


if __name__ == "__main__":
    main()
