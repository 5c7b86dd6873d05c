"""Seconds per transferred pose under several optimiser settings, interleaved on the same clouds.
Feeds docs/evaluation.md, "Per pose: starts, steps and query points".

    .venv/bin/python benchmarks/transfer_pose.py --clouds 3 --rounds 1 --settings reference \\
        coarse_200_m10 coarse_200_m10_q300

Interleaving makes machine load hit every setting alike (a shared machine is noisy). Medians over
the poses. The settings are ``transfer_settings.py``'s, imported from this script's own folder
(which Python puts first on the import path of a script it runs).
"""

from __future__ import annotations

import lndf  # noqa: F401, I001  first: pins the CPU code paths before numpy and torch load
import statistics
import time
from dataclasses import dataclass

import numpy as np
import tyro
from transfer_settings import SETTINGS, SettingName

from lndf.tasks import TaskName


@dataclass
class Args:
    """Time transferred poses under several optimiser settings, interleaved on the same demo clouds."""

    task: TaskName = "mug_rack"
    """Task whose demos are transferred to its own demo clouds."""
    threads: int = 2
    """Torch threads."""
    clouds: int = 3
    """Demo clouds to transfer to."""
    rounds: int = 2
    """Passes over the clouds."""
    settings: tuple[SettingName, ...] = ("reference", "coarse_200_m10", "coarse_200_m10_q300")
    """Optimiser settings (names in ``transfer_settings.SETTINGS``)."""


def main(args: Args) -> None:
    import torch

    from lndf.transfer import load_task_demos
    from lndf.model import load_model
    from lndf.transfer import Transferer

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
    main(tyro.cli(Args))
