"""Batch transfer evaluation: trials in worker processes (a local pool, or Ray tasks with
``backend=RayBackend(...)``), resumable JSONL, summary, Table I.

    out/trials.jsonl   one record per trial (appended as trials finish; a rerun skips them)
    out/summary.json   trials and grasp / place / overall success fractions, failure reasons
    out/table.md       the paper's Table I layout with its numbers beside ours
    out/bars.png       grasp / place / overall bars, ours against the paper's
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import statistics
import sys
from collections import Counter
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib
import matplotlib.pyplot as plt
from tqdm import tqdm

from lndf import _cpu
from lndf.errors import LndfError, ParameterError
from lndf.evaluation._ray_backend import RayBackend, TaskSetupError
from lndf.evaluation._config import BackendConfig, EvalConfig, SuiteConfig
from lndf.evaluation._paper import COLUMNS, METHOD_LABELS, paper_value, render_table
from lndf.evaluation._trial import TrialSpec, run_trial
from lndf.model import default_checkpoint_path, read_checkpoint
from lndf.tasks import FIELD_METHODS, get_task
from lndf.transfer._clearance import ClearanceConfig
from lndf.transfer._factory import WORKER_TORCH_THREADS, load_task_demos, make_transferer
from lndf.transfer._geom import GeomConfig
from lndf.transfer._optimizer import PoseOptimizerConfig
from lndf.transfer._transfer import optimizer_config_for

if TYPE_CHECKING:

    from lndf.evaluation._ray_backend import RayBackend

__all__ = ["evaluate", "evaluate_many", "evaluate_suite", "gather", "plot_table1", "open_backend", "read_records",
           "remote_transferer", "shared_context", "summarise", "write_report"]


def shared_context(task: str, method: str, demos: Path | None, checkpoint: Path | None, seed: int,
                   clearance: bool, optimizer: tuple[str, ...] = ()) -> dict:
    """What a remote worker needs to build a transferer without the driver's files: the loaded
    demos, the checkpoint's bytes (checked here), and the functions that build the transferer
    and run a trial (looked up now, so a replaced ``make_transferer`` travels too)."""
    data = None
    if method in FIELD_METHODS:
        path = Path(checkpoint) if checkpoint is not None else default_checkpoint_path(method)
        read_checkpoint(path)
        data = path.read_bytes()
    return {"build": make_transferer, "run": run_trial,
            "args": (task, method, load_task_demos(task, demos), data, seed, clearance, tuple(optimizer))}


def remote_transferer(ctx: dict):
    """The transferer of a shared context, built on a worker's first task and kept with it; a
    transferer that cannot be built stops the run (``TaskSetupError``)."""
    if "transferer" not in ctx:
        try:
            ctx["transferer"] = ctx["build"](*ctx["args"])
        except LndfError as exc:
            raise TaskSetupError(str(exc)) from None
    return ctx["transferer"]


TransfererKey = tuple  # make_transferer's arguments: (task, method, demos, checkpoint, seed, clearance, optimizer)
_WORKER_TRANSFERERS: dict[TransfererKey, Any] = {}
"""A worker process's transferers, built on first use: one pool serves every column of a suite."""


def _error_record(spec: TrialSpec, reason: str) -> dict:
    return {"trial": spec.trial, "error": reason, "grasp": {"success": False, "reason": "error"}, "overall": False}


def _guarded_trial(run, spec: TrialSpec, transferer) -> dict:
    """``run(spec, transferer)``; a trial that raises is recorded as an error with its reason
    (an input error's message; otherwise the exception's type and message), not the end of a run."""
    try:
        return run(spec, transferer)
    except LndfError as exc:
        return _error_record(spec, str(exc))
    except Exception as exc:
        return _error_record(spec, f"{type(exc).__name__}: {exc}")


def _run_spec(transferers: dict, key: TransfererKey, spec: TrialSpec) -> dict:
    if key not in transferers:
        transferers[key] = make_transferer(*key)
    return _guarded_trial(run_trial, spec, transferers[key])


def _worker_trial(key: TransfererKey, spec: TrialSpec) -> dict:
    return _run_spec(_WORKER_TRANSFERERS, key, spec)


def _remote_trial(ctx: dict, spec: TrialSpec) -> dict:
    """A trial as a Ray task (``lndf.evaluation._ray_backend``): ``ctx`` is ``shared_context``'s."""
    return _guarded_trial(ctx["run"], spec, remote_transferer(ctx))


def read_records(path: Path) -> dict[int, dict]:
    """A column's ``trials.jsonl`` by trial number (a line cut short by an interruption is skipped)."""
    records = {}
    if path.exists():
        for line in path.read_text().splitlines():
            if line.strip():
                try:
                    r = json.loads(line)
                except json.JSONDecodeError:
                    continue  # a line cut short by an interruption is redone
                records[int(r["trial"])] = r
    return records


def summarise(cfg: EvalConfig, records: list[dict]) -> dict:
    task = get_task(cfg.task)
    n = len(records)
    frac = lambda xs: round(sum(xs) / len(xs), 4) if xs else None  # noqa: E731
    grasp = [bool(r["grasp"]["success"]) for r in records]
    summary: dict[str, Any] = {
        "task": cfg.task, "method": cfg.method, "pose": cfg.pose, "seed": cfg.seed, "clearance": cfg.clearance,
        "test_class": cfg.test_class, "objects_dir": None if cfg.objects_dir is None else str(cfg.objects_dir),
        "trials": n, "grasp": frac(grasp), "overall": frac([bool(r.get("overall")) for r in records]),
        "grasp_reasons": dict(Counter(r["grasp"]["reason"] for r in records)),
    }
    if task.has_place:
        place = [bool(r.get("place", {}).get("success")) for r in records]
        summary["place"] = frac(place)
        summary["place_lax"] = frac([bool(r.get("place", {}).get("success_lax")) for r in records])
        summary["place_reasons"] = dict(Counter(r.get("place", {}).get("reason", "none") for r in records))
        summary["overall_lax"] = frac([g and bool(r.get("place", {}).get("success_lax")) for g, r in zip(grasp, records)])
    else:
        summary["overall_lax"] = summary["overall"]
    times = [r["seconds"] for r in records if "seconds" in r]
    summary["median_trial_s"] = round(statistics.median(times), 3) if times else None
    if cfg.test_class is not None:
        summary["paper"] = {m: paper_value(cfg.pose, cfg.method, k, cfg.task, cfg.test_class)
                            for m, k in (("grasp", "G"), ("place", "P"), ("overall", "O"))}
    return summary


def _bar_chart(summary: dict, path: Path) -> None:
    matplotlib.use("Agg")

    metrics = [m for m in ("grasp", "place", "overall") if summary.get(m) is not None]
    ours = [summary[m] for m in metrics]
    paper = [(summary.get("paper") or {}).get(m) for m in metrics]
    fig, ax = plt.subplots(figsize=(5, 3.2))
    x = range(len(metrics))
    ax.bar([i - 0.2 for i in x], ours, width=0.4, label="ours")
    ax.bar([i + 0.2 for i in x], [p if p is not None else 0 for p in paper], width=0.4, label="paper", alpha=0.6)
    ax.set_xticks(list(x), metrics)
    ax.set_ylim(0, 1)
    ax.set_ylabel("success rate")
    ax.set_title(f"{summary['task']} / {summary['method']} / {summary.get('test_class') or 'objects'} / "
                 f"{summary['pose']} (n={summary['trials']})", fontsize=8)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_table1(summaries: list[dict], pose: str, methods, path: Path) -> None:
    """Overall success per Table I column, one bar per method, the paper's values as ticks."""
    matplotlib.use("Agg")


    index = {(s["method"], s["task"], s["test_class"]): s for s in summaries if s["pose"] == pose}
    fig, ax = plt.subplots(figsize=(12, 3.8))
    width = 0.8 / max(len(methods), 1)
    for m, method in enumerate(methods):
        xs = [i + (m - (len(methods) - 1) / 2) * width for i in range(len(COLUMNS))]
        ours = [index.get((method, t, c), {}).get("overall") for t, c, _ in COLUMNS]
        paper = [paper_value(pose, method, "O", t, c) for t, c, _ in COLUMNS]
        bars = ax.bar(xs, [o or 0 for o in ours], width=width, label=f"{METHOD_LABELS[method]} (ours)")
        colour = bars.patches[0].get_facecolor()
        ax.scatter(xs, paper, marker="_", s=160, color=colour, linewidths=2,
                   label=f"{METHOD_LABELS[method]} (paper)")
        for x, o, (t, c, _) in zip(xs, ours, COLUMNS):
            n = index.get((method, t, c), {}).get("trials")
            if o is None:
                ax.text(x, 0.01, "·", ha="center", fontsize=8)
            elif n:
                ax.text(x, (o or 0) + 0.01, str(n), ha="center", fontsize=5, rotation=90)
    ax.set_xticks(range(len(COLUMNS)), [label for _, _, label in COLUMNS], rotation=30, ha="right", fontsize=8)
    ax.set_ylim(0, 1.08)
    ax.set_ylabel("overall success")
    ax.set_title(f"Table I, {pose} pose: bars ours (trial counts on top), ticks the paper", fontsize=9)
    ax.legend(fontsize=7, ncol=2 * len(methods), loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def gather(cfg: EvalConfig) -> dict | None:
    """The summary of the trials already in ``cfg.out`` (None if there are none); runs nothing."""
    records = read_records(Path(cfg.out) / "trials.jsonl")
    if not records:
        return None
    return summarise(cfg, _finished(cfg, records))


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def write_report(cfg: EvalConfig, records: list[dict]) -> dict:
    summary = summarise(cfg, records)
    out = Path(cfg.out)
    _atomic_write(out / "summary.json", json.dumps(summary, indent=1))
    if cfg.test_class is not None:
        _atomic_write(out / "table.md", render_table([summary], poses=(cfg.pose,), methods=(cfg.method,)))
    _bar_chart(summary, out / "bars.png")
    return summary


def _method_settings(cfg: EvalConfig) -> dict:
    """What a trial's outcome depends on besides the config: the network's weights (a content
    hash) and the transfer settings, so a resumed run never mixes two models or two settings."""
    # Only when on: folders written before clearance existed hold runs without it.
    clearance = {"clearance": asdict(ClearanceConfig())} if cfg.clearance else {}
    if cfg.method == "geom":
        return {"geom": asdict(GeomConfig()), **clearance,
                "registration": "once per demo, shared by grasp and place; ICP fitness picks"}

    ckpt = Path(cfg.checkpoint) if cfg.checkpoint is not None else default_checkpoint_path(cfg.method)
    kinds = ("grasp", "place") if get_task(cfg.task).has_place else ("grasp",)
    overrides = PoseOptimizerConfig.parse_overrides(cfg.optimizer)
    return {"checkpoint_sha256": hashlib.sha256(ckpt.read_bytes()).hexdigest()[:16],
            **{kind: asdict(optimizer_config_for(cfg.method, cfg.task, kind, **overrides)) for kind in kinds},
            **clearance}


def _same_settings(stored: dict, current: dict) -> bool:
    """Equal, except that a transfer setting added after ``stored`` was written counts as equal
    while it has its default value (new settings default to the old behaviour)."""
    defaults = {f.name: f.default for cls in (PoseOptimizerConfig, GeomConfig) for f in fields(cls)}

    def filled(old, new):
        if not (isinstance(old, dict) and isinstance(new, dict)):
            return old
        out = {k: filled(v, new.get(k)) for k, v in old.items()}
        out.update({k: v for k, v in new.items() if k not in old and k in defaults and defaults[k] == v})
        return out

    return filled(stored, current) == current


def _prepare(cfg: EvalConfig) -> tuple[dict[int, dict], list[TrialSpec], bool]:
    """Check ``cfg`` against the settings and the CPU code path its folder was started with; the
    finished records, the trials still to run, and whether the folder's code path is unknown
    (written before code paths were recorded: resumed as it is, and left unrecorded)."""
    cfg.validate()
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    config_path = out / "config.json"
    # Older folders lack these; at their old behaviour they are left out.
    skip = ("out", "workers", "trials") + (("split",) if cfg.split == "test" else ())
    skip += () if cfg.clearance else ("clearance",)
    skip += () if cfg.optimizer else ("optimizer",)
    cfg_json = {k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(cfg).items() if k not in skip}
    cfg_json["method_settings"] = _method_settings(cfg)
    cfg_json = json.loads(json.dumps(cfg_json))  # JSON's types (tuples as lists), as a stored one reads back
    path = _cpu.code_path(WORKER_TORCH_THREADS)
    log_path = out / "trials.jsonl"
    done = read_records(log_path)
    unknown_path = False
    if config_path.exists():
        stored = json.loads(config_path.read_text())
        stored_path = stored.pop("cpu_code_path", None)
        if not _same_settings(stored, cfg_json):
            raise ParameterError(f"{out} holds an evaluation with other settings ({config_path}); use another --out")
        unknown_path = stored_path is None and bool(done)
        if stored_path not in (None, path):
            raise ParameterError(f"{out} was run on CPU code path [{_cpu.describe(stored_path)}], this run is on "
                                 f"[{_cpu.describe(path)}]; resume it where {_cpu.PIN_ENV} gives that path "
                                 "(docs/evaluation.md) or use another --out")
    if not unknown_path:
        cfg_json["cpu_code_path"] = path
    _atomic_write(config_path, json.dumps(cfg_json, indent=1))
    if log_path.exists() and log_path.stat().st_size and not log_path.read_bytes().endswith(b"\n"):
        with open(log_path, "a") as log:
            log.write("\n")  # end a line cut short by an interruption, so the next record starts clean
    todo = [TrialSpec(cfg.task, cfg.method, cfg.pose, i, cfg.seed, cfg.test_class,
                      None if cfg.objects_dir is None else str(cfg.objects_dir), cfg.split)
            for i in range(cfg.trials) if i not in done]
    return done, todo, unknown_path


def _transferer_key(cfg: EvalConfig) -> TransfererKey:
    return (cfg.task, cfg.method, None if cfg.demos is None else str(cfg.demos),
            None if cfg.checkpoint is None else str(cfg.checkpoint), cfg.seed, cfg.clearance, tuple(cfg.optimizer))


def evaluate_many(cfgs: list[EvalConfig], workers: int, progress: bool = True,
                  backend: RayBackend | None = None) -> list[dict]:
    """Run (or resume) several evaluations through one pool of ``workers`` processes, or as Ray
    tasks on ``backend`` (an entered ``RayBackend``; ``workers`` is then unused); returns their
    summaries in order. Trials go out round-robin (trial 0 of every column, then trial 1, ...),
    so an interrupted run leaves the columns evenly grown, and no worker idles at the end of a
    column while another finishes it. Records land here only, as they finish, whichever the
    backend. A column's report is written when its last trial lands."""
    if workers < 1 and backend is None:
        raise ParameterError("workers must be >= 1")
    checked = [_prepare(cfg) for cfg in cfgs]  # every config is checked before any trial runs
    prepared = [(done, todo) for done, todo, _ in checked]
    left = [len(todo) for _, todo in prepared]
    summaries: dict[int, dict] = {}
    jobs = [(c, todo[i]) for i in range(max(left, default=0)) for c, (_, todo) in enumerate(prepared) if i < len(todo)]
    unknown = [cfg.out for cfg, (_, todo, unknown_path) in zip(cfgs, checked) if todo and unknown_path]
    if unknown:
        which = f"{unknown[0]} predates" if len(unknown) == 1 else f"{len(unknown)} columns (e.g. {unknown[0]}) predate"
        print(f"lndf: note: {which} CPU code-path records (the code path of the trials there is unknown); new "
              f"trials run on [{_cpu.describe(_cpu.code_path(WORKER_TORCH_THREADS))}]", file=sys.stderr)
    if jobs:
        for task, demos in dict.fromkeys((cfg.task, cfg.demos) for cfg in cfgs):
            load_task_demos(task, demos)  # default demos are generated here once, not raced for by workers
        label = lambda cfg: f"{cfg.task}/{cfg.method}/{cfg.test_class or 'objects'}/{cfg.pose}"  # noqa: E731
        finished = sum(i < cfg.trials for cfg, (done, _) in zip(cfgs, prepared) for i in done)
        bar = tqdm(total=finished + len(jobs), initial=finished, unit="trial", disable=not progress,
                   desc=label(cfgs[0]) if len(cfgs) == 1 else f"{len(cfgs)} columns")
        logs = [open(Path(cfg.out) / "trials.jsonl", "a") for cfg in cfgs]
        errors = Counter()
        try:
            def land(c: int, record: dict) -> None:
                if "error" in record:
                    errors[record["error"]] += 1
                logs[c].write(json.dumps(record) + "\n")
                logs[c].flush()
                prepared[c][0][record["trial"]] = record
                left[c] -= 1
                if left[c] == 0:
                    summaries[c] = write_report(cfgs[c], _finished(cfgs[c], prepared[c][0]))
                bar.set_postfix_str(label(cfgs[c]), refresh=False)
                bar.update(1)

            if backend is not None:
                contexts: dict[TransfererKey, Any] = {}  # one per transferer, put into the object store once
                calls = []
                for c, spec in jobs:
                    key = _transferer_key(cfgs[c])
                    if key not in contexts:
                        cfg = cfgs[c]
                        contexts[key] = backend.share(shared_context(cfg.task, cfg.method, cfg.demos, cfg.checkpoint,
                                                                     cfg.seed, cfg.clearance, cfg.optimizer))
                    calls.append((contexts[key], spec))
                for i, result in backend.map(_remote_trial, calls):
                    c, spec = jobs[i]
                    land(c, result if isinstance(result, dict) else _error_record(spec, result.reason))
            elif workers == 1:
                transferers: dict = {}
                for c, spec in jobs:
                    land(c, _run_spec(transferers, _transferer_key(cfgs[c]), spec))
            else:
                with ProcessPoolExecutor(max_workers=workers) as pool:
                    futures = {pool.submit(_worker_trial, _transferer_key(cfgs[c]), spec): c for c, spec in jobs}
                    try:
                        for fut in as_completed(futures):
                            land(futures[fut], fut.result())
                    except BaseException:
                        pool.shutdown(wait=False, cancel_futures=True)  # an interrupted run stops, not drains
                        raise
        finally:
            for log in logs:
                log.close()
            bar.close()
            if errors:
                reason, n = errors.most_common(1)[0]
                print(f"lndf: note: {sum(errors.values())} trial(s) raised and are recorded as errors (the records' "
                      f"'error'); most often ({n}x): {reason[:200]}", file=sys.stderr)
    return [summaries[c] if c in summaries else write_report(cfg, _finished(cfg, prepared[c][0]))
            for c, cfg in enumerate(cfgs)]


def _finished(cfg: EvalConfig, done: dict[int, dict]) -> list[dict]:
    return [done[i] for i in sorted(done) if i < cfg.trials]


def open_backend(kind: str, address: str | None = None):
    """``with open_backend(kind, address) as backend:`` gives None for "local" (the process pool)
    or an entered ``RayBackend`` for "ray" (the cluster at ``address``, or a local Ray)."""
    BackendConfig(backend=kind, address=address).validate()  # type: ignore[arg-type]
    if kind == "local":
        return contextlib.nullcontext(None)
    return RayBackend(address)


def evaluate(cfg: EvalConfig, progress: bool = True, backend: RayBackend | None = None) -> dict:
    """Run (or resume) the evaluation described by ``cfg`` (on ``backend``'s Ray cluster if
    given); returns the summary."""
    return evaluate_many([cfg], cfg.workers, progress, backend)[0]


def evaluate_suite(cfg: SuiteConfig, progress: bool = True, backend: RayBackend | None = None) -> tuple[str, list[dict]]:
    """Run (or with ``report_only`` only gather) every column of ``cfg``; writes table1.md,
    table1.json and one table1_<pose>.png under ``cfg.out``. Returns the Markdown table and the
    column summaries."""
    cfg.validate()
    columns = cfg.columns()
    if cfg.report_only:
        summaries = [s for s in map(gather, columns) if s is not None]
    else:
        summaries = evaluate_many(columns, cfg.workers, progress=progress, backend=backend)
    if not summaries:
        raise ParameterError(f"{cfg.out}: no finished trials to report")
    table = render_table(summaries, poses=cfg.poses, methods=cfg.methods)
    cfg.out.mkdir(parents=True, exist_ok=True)
    _atomic_write(cfg.out / "table1.md", table + "\n")
    _atomic_write(cfg.out / "table1.json", json.dumps(summaries, indent=1))
    for pose in cfg.poses:
        plot_table1(summaries, pose, cfg.methods, cfg.out / f"table1_{pose}.png")
    return table, summaries
