"""Seconds per transferred pose for optimiser settings, interleaved on the same clouds so that
machine load hits every setting alike (this machine is noisy). Medians over the poses.

    .venv/bin/python scripts/bench_transfer_pose.py [--task mug_rack] [--threads 2] [--clouds 3] [--rounds 2]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from bench_transfer_settings import SETTINGS  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--task", default="mug_rack")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--clouds", type=int, default=3, help="demo clouds to transfer to")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--settings", nargs="+", default=["reference", "coarse_200_m10", "coarse_200_m10_q300"],
                        choices=list(SETTINGS))
    args = parser.parse_args()
    import torch

    from lndf.evaluation.runner import load_task_demos
    from lndf.model import load_model
    from lndf.transfer.transfer import Transferer

    torch.set_num_threads(args.threads)
    demos = load_task_demos(args.task)
    model = load_model()
    transferers = {name: Transferer(args.task, demos, "lndf", model, optimizer_overrides=SETTINGS[name])
                   for name in args.settings}
    times: dict[str, list[float]] = {name: [] for name in args.settings}
    for _ in range(args.rounds):
        for d in demos[:args.clouds]:
            for name, tr in transferers.items():
                for kind in tr.sets:
                    t0 = time.perf_counter()
                    getattr(tr, kind)(np.asarray(d.cloud_world))
                    times[name].append(time.perf_counter() - t0)
    print(f"{'setting':22s} {'s/pose (median)':>16s} {'poses':>6s}   threads={args.threads}")
    for name, ts in times.items():
        print(f"{name:22s} {statistics.median(ts):16.2f} {len(ts):6d}")


if __name__ == "__main__":
    main()
