"""What each transfer speed-up costs in success: the same trials (objects, poses, seeds) run
with several optimiser settings, reporting grasp / place success, energy, steps and seconds
per pose. Medians over trials; one process, ``--threads`` torch threads (default 1, as an eval worker).

    .venv/bin/python scripts/bench_transfer_settings.py --task mug_rack --test-class mug \\
        --pose upright --trials 10 [--method lndf] [--settings reference early_stop coarse]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

SETTINGS = {
    "reference": dict(n_init=20, iterations=500, tolerance=0.0, coarse_candidates=0, loop_points=0),
    "early_stop": dict(n_init=20, iterations=500, tolerance=1e-4, coarse_candidates=0),
    "coarse": dict(n_init=20, iterations=500, tolerance=1e-4, coarse_candidates=2000),
    "coarse_200": dict(n_init=20, iterations=200, tolerance=1e-4, coarse_candidates=2000),
    "coarse_100": dict(n_init=20, iterations=100, tolerance=1e-4, coarse_candidates=2000),
    "coarse_50": dict(n_init=20, iterations=50, tolerance=1e-4, coarse_candidates=2000),
    "coarse_200_m10": dict(n_init=10, iterations=200, tolerance=1e-4, coarse_candidates=2000),
    "coarse_200_m10_q500": dict(n_init=10, iterations=200, tolerance=1e-4, coarse_candidates=2000, loop_points=500),
    "coarse_200_m10_q300": dict(n_init=10, iterations=200, tolerance=1e-4, coarse_candidates=2000, loop_points=300),
    "coarse8000_200_m10": dict(n_init=10, iterations=200, tolerance=1e-4, coarse_candidates=8000),
    "coarse_200_m10_l1": dict(n_init=10, iterations=200, tolerance=1e-4, coarse_candidates=2000, energy="l1"),
    "coarse_200_m10_cos": dict(n_init=10, iterations=200, tolerance=1e-4, coarse_candidates=2000, energy="cos"),
    "method_default": dict(),
    "band_2cm": dict(cache_band_m=0.02),
    "band_4cm": dict(cache_band_m=0.04),
}
"""Each names every field it changes, so it means the same whatever the library's defaults;
``method_default`` and the ``band_*`` ones change the method's own settings
(``optimizer_config_for``), the bands evaluating the cached field only within that distance of
the cloud."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--task", default="mug_rack")
    parser.add_argument("--test-class", default="mug")
    parser.add_argument("--pose", default="upright")
    parser.add_argument("--method", default="lndf")
    parser.add_argument("--trials", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--settings", nargs="+", default=list(SETTINGS), choices=list(SETTINGS))
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--out", default=None, help="also write the rows as JSON lines here")
    args = parser.parse_args()

    from lndf.evaluation.runner import load_task_demos
    from lndf.evaluation.trial import TrialSpec, run_trial
    from lndf.model import load_model
    from lndf.transfer.transfer import Transferer
    import torch

    torch.set_num_threads(args.threads)
    demos = load_task_demos(args.task)
    model = load_model(kind=args.method)
    rows = []
    print(f"{'setting':12s} {'grasp':>6s} {'place':>6s} {'overall':>7s} {'s/pose':>7s} {'steps':>6s}")
    for name in args.settings:
        tr = Transferer(args.task, demos, args.method, model, optimizer_overrides=SETTINGS[name])
        recs = []
        t0 = time.perf_counter()
        for i in range(args.trials):
            spec = TrialSpec(args.task, args.method, args.pose, i, args.seed, test_class=args.test_class)
            recs.append(run_trial(spec, tr))
        poses = [r[k] for r in recs for k in ("grasp", "place") if k in r and "seconds" in r[k]]
        row = {"setting": name, **SETTINGS[name], "task": args.task, "test_class": args.test_class, "pose": args.pose,
               "threads": args.threads, "trials": len(recs),
               "grasp": sum(r["grasp"]["success"] for r in recs) / len(recs),
               "place": sum(r.get("place", {}).get("success", False) for r in recs) / len(recs),
               "overall": sum(r["overall"] for r in recs) / len(recs),
               "median_s_per_pose": statistics.median(p["seconds"] for p in poses),
               "median_steps": statistics.median(p["steps"] for p in poses),
               "wall_s": round(time.perf_counter() - t0, 1)}
        rows.append(row)
        print(f"{name:12s} {row['grasp']:6.2f} {row['place']:6.2f} {row['overall']:7.2f} {row['median_s_per_pose']:7.2f} {row['median_steps']:6.0f}")
        if args.out:
            with open(args.out, "a") as fh:
                fh.write(json.dumps(row) + "\n")


if __name__ == "__main__":
    main()
