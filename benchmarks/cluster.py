"""What the Ray backend costs against the local process pool, and what a cluster would take for
the paper's 14,400-trial Table I. Feeds docs/cluster.md, "Measured here".

    .venv/bin/python benchmarks/cluster.py --trials 2

First the backends' own cost, which load on the machine hardly blurs: ``--dispatch`` no-op
trials (a stored record returned at once) through the pool and through Ray, milliseconds a
trial, against the mean L-NDF trial (the cheapest method). Then the same Table I trials (L-NDF
by default, 1 a column) run through the local pool of 2 processes and through Ray tasks on a
local Ray of 2 and of 1 CPUs, in turn, each into a fresh folder (fresh workers: start-up
included, as in a real run). Prints per setting the end-to-end
trials/min, the steady rate (between the first and the last record landing: start-up excluded)
and the Ray overhead against the pool at the same worker count; checks that Ray's records are
the pool's (timings aside). Then projects 14,400 trials (200 a column, L-NDF, NDF and Geom) on N
nodes from the mean seconds a trial took in a worker, read from the committed Table I records
(docs/table1/records), and the measured overhead.

The machine's load average is printed with each figure: on a shared machine the 2-worker
settings get less than 2 cores. Ray starts its workers at niceness 15 (polite to a shared
machine); here they run at 0, as the pool's processes do (``RAY_worker_niceness=0``), so that
the comparison is Ray's overhead and not the scheduler's priorities.
"""

from __future__ import annotations

import json
import os
import statistics
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import lndf  # noqa: F401  (first: pins the CPU code path before numpy and torch load)
import tyro

from lndf.tasks import MethodName, PoseKind

REPO = Path(__file__).resolve().parent.parent


@dataclass
class Args:
    """Measure the Ray backend against the local pool and project Table I's cost on a cluster."""

    methods: tuple[MethodName, ...] = ("lndf",)
    """Methods whose Table I columns run."""
    poses: tuple[PoseKind, ...] = ("upright",)
    """Pose kinds whose columns run."""
    trials: int = 1
    """Trials a column."""
    workers: int = 2
    """Local pool processes."""
    ray_cpus: tuple[int, ...] = (2, 1)
    """CPUs of the local Ray, one run each."""
    nodes: tuple[int, ...] = (1, 4, 16, 64)
    """Nodes for the projection."""
    cores: int = 16
    """CPUs a node, for the projection."""
    dispatch: int = 400
    """No-op trials for the backends' own cost (0: skip)."""
    dispatch_only: bool = False
    """Measure the backends' own cost only."""


class _Landings:
    """Times at which records land in the columns' trials.jsonl (polled every 50 ms)."""

    def __init__(self, logs: list[Path]):
        self.logs, self.times, self._stop = logs, [], threading.Event()
        self._thread = threading.Thread(target=self._poll, daemon=True)

    def _count(self) -> int:
        return sum(len(p.read_bytes().splitlines()) for p in self.logs if p.exists())

    def _poll(self) -> None:
        seen = 0
        while not self._stop.is_set():
            n = self._count()
            self.times.extend([time.perf_counter()] * (n - seen))
            seen = n
            time.sleep(0.05)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()
        n = self._count()
        self.times.extend([time.perf_counter()] * (n - len(self.times)))


def _run(label: str, cfgs: list, workers: int, ray_cpus: int | None) -> dict:
    from lndf.evaluation._ray_backend import RayBackend
    from lndf.evaluation import evaluate_many

    t_init = 0.0
    backend = None
    if ray_cpus is not None:
        t0 = time.perf_counter()
        backend = RayBackend(num_cpus=ray_cpus).__enter__()
        t_init = time.perf_counter() - t0
    try:
        with _Landings([Path(c.out) / "trials.jsonl" for c in cfgs]) as landings:
            t0 = time.perf_counter()
            evaluate_many(cfgs, workers, progress=False, backend=backend)
            wall = time.perf_counter() - t0
    finally:
        if backend is not None:
            backend.__exit__(None, None, None)
    n = len(landings.times)
    span = landings.times[-1] - landings.times[0] if n > 1 else float("nan")
    seconds = [json.loads(line)["seconds"] for c in cfgs for line in (Path(c.out) / "trials.jsonl").open()]
    return {"label": label, "trials": n, "init_s": round(t_init, 1), "wall_s": round(wall, 1),
            "per_min": round(60 * n / wall, 2), "steady_per_min": round(60 * (n - 1) / span, 2) if n > 1 else None,
            "mean_trial_s": round(statistics.mean(seconds), 2), "load": round(os.getloadavg()[0], 1)}


def _records(cfgs: list) -> dict:
    from lndf.evaluation import read_records

    def strip(r):
        return {k: strip(v) for k, v in r.items() if k != "seconds"} if isinstance(r, dict) else r

    return {(c.task, c.test_class, c.pose, c.method): {i: strip(r) for i, r in read_records(Path(c.out) / "trials.jsonl").items()}
            for c in cfgs}


def _noop_trial(spec, transferer):
    return dict(_RECORD, trial=spec.trial)


_RECORD: dict = {}


def dispatch_ms(n: int, workers: int, ray_cpus: int | None, record: dict) -> float:
    """Milliseconds a trial of the backend itself: ``n`` no-op trials, end to end, per trial per
    worker (the record written, the progress kept, as in a real run; the transferer a no-op)."""
    import lndf.evaluation._runner as runner
    from lndf.evaluation import EvalConfig

    _RECORD.clear()
    _RECORD.update(record)
    real = runner.make_transferer, runner.run_trial
    runner.make_transferer, runner.run_trial = (lambda *args: None), _noop_trial
    try:
        out = Path(tempfile.mkdtemp(prefix="bench_ray_dispatch_"))
        # A warm-up run starts the workers; the timed one reuses them where the backend can.
        cfgs = [EvalConfig(task="mug_rack", method="geom", pose="upright", trials=n, out=out / name, test_class="mug")
                for name in ("warm", "timed")]
        from lndf.evaluation._ray_backend import RayBackend
        from lndf.evaluation import evaluate_many

        backend = RayBackend(num_cpus=ray_cpus).__enter__() if ray_cpus is not None else None
        try:
            evaluate_many(cfgs[:1], workers, progress=False, backend=backend)
            t0 = time.perf_counter()
            evaluate_many(cfgs[1:], workers, progress=False, backend=backend)
            wall = time.perf_counter() - t0
        finally:
            if backend is not None:
                backend.__exit__(None, None, None)
    finally:
        runner.make_transferer, runner.run_trial = real
    return 1000 * wall * (ray_cpus or workers) / n


def committed_trial_costs(records: Path) -> dict[str, float]:
    """Mean seconds a trial took in one worker, per method, over the committed Table I records."""
    costs: dict[str, list[float]] = {}
    for log in records.glob("*/*/*/trials.jsonl"):
        method = log.parent.parent.name
        costs.setdefault(method, []).extend(json.loads(line)["seconds"] for line in log.open()
                                            if line.strip() and '"seconds"' in line)
    return {m: statistics.mean(v) for m, v in sorted(costs.items()) if v}


def main(args: Args) -> int:
    os.environ.setdefault("RAY_worker_niceness", "0")  # read by the raylet each local Ray starts

    from lndf.evaluation import EvalConfig
    from lndf.evaluation import COLUMNS

    root = Path(tempfile.mkdtemp(prefix="bench_ray_"))
    costs = committed_trial_costs(REPO / "docs" / "table1" / "records")
    overhead = None
    if args.dispatch:
        record = json.loads(next((REPO / "docs" / "table1" / "records").glob("upright/lndf/*/trials.jsonl")).open().readline())
        pool_ms = dispatch_ms(args.dispatch, args.workers, None, record)
        ray_ms = dispatch_ms(args.dispatch, args.workers, args.workers, record)
        lndf_s = costs.get("lndf", float("nan"))
        overhead = (ray_ms - pool_ms) / 1000 / lndf_s
        print(f"backend cost a trial ({args.dispatch} no-op trials, {args.workers} workers; load "
              f"{os.getloadavg()[0]:.1f}): pool {pool_ms:.1f} ms, Ray {ray_ms:.1f} ms; Ray's extra "
              f"{ray_ms - pool_ms:.1f} ms = {100 * overhead:.2f} % of a mean L-NDF trial ({lndf_s:.1f} s)")
        if args.dispatch_only:
            return 0

    def suite(name: str) -> list:
        return [EvalConfig(task=task, method=method, pose=pose, trials=args.trials,
                           out=root / name / pose / method / f"{task}__{cls}", test_class=cls)
                for pose in args.poses for method in args.methods for task, cls, _ in COLUMNS]

    runs = [_run(f"local pool, {args.workers} processes", suite("local"), args.workers, None)]
    for cpus in args.ray_cpus:
        runs.append(_run(f"Ray, {cpus} CPU(s)", suite(f"ray{cpus}"), args.workers, cpus))
    same = all(_records(suite(f"ray{cpus}")) == _records(suite("local")) for cpus in args.ray_cpus)

    print(f"{len(suite('local'))} columns x {args.trials} trial(s): {', '.join(args.methods)}; {', '.join(args.poses)}")
    print("| setting | trials | Ray start s | wall s | trials/min | steady trials/min | mean s a trial | load |")
    print("|---|---|---|---|---|---|---|---|")
    for r in runs:
        print(f"| {r['label']} | {r['trials']} | {r['init_s'] or '–'} | {r['wall_s']} | {r['per_min']} | "
              f"{r['steady_per_min']} | {r['mean_trial_s']} | {r['load']} |")
    pool = runs[0]
    for r in runs[1:]:
        if r["label"].startswith(f"Ray, {args.workers} "):
            end = 1 - r["per_min"] / pool["per_min"]
            steady = 1 - r["steady_per_min"] / pool["steady_per_min"]
            print(f"Ray against the pool at {args.workers} workers: {100 * end:.1f} % fewer trials/min end to end, "
                  f"{100 * steady:.1f} % steady (negative: more)")
            overhead = end if overhead is None else overhead
    print(f"Ray's records equal the pool's (timings aside): {same}")

    if costs:
        share = 14_400 / len(costs)
        core_h = sum(share * c for c in costs.values()) / 3600
        print("mean s a trial in one worker (committed Table I records): "
              + ", ".join(f"{m} {c:.1f}" for m, c in costs.items()))
        print(f"14,400 trials ({', '.join(costs)} alike) = {core_h:.0f} core-hours; with the measured overhead:")
        for n in args.nodes:
            hours = core_h / (n * args.cores) / (1 - max(overhead or 0.0, 0.0))
            print(f"  {n:3d} node(s) x {args.cores} CPUs: {hours:6.2f} h")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main(tyro.cli(Args)))
