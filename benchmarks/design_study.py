"""Health metrics of descriptor design candidates, each trained for the same wall-time budget and
scored on validation objects. Feeds docs/model.md, "The descriptor design study" (and, with
``--tables``, its quick Table I and the clearance rows of docs/evaluation.md, "Collision
clearance").

    .venv/bin/python benchmarks/design_study.py --candidates elndf elndf_xview --minutes 30 --threads 1
    .venv/bin/python benchmarks/design_study.py --checkpoints lndf/assets/checkpoints/lndf_default.pt   # score only

Each candidate trains from the ``cpu`` recipe for the same wall-time budget, then is scored on
validation objects (train-split seeds that training never sees), never on the test split.
Appends one JSON line per candidate to ``<out>/study.jsonl`` and prints it.

Then the quick Table I of a candidate, on validation objects too, and its summary:

    lndf eval suite --methods elndf --checkpoint runs/study/elndf_xview/model.pt --split val \\
        --trials 5 --workers 1 --out runs/study/elndf_xview/table1
    .venv/bin/python benchmarks/design_study.py --tables runs/study/control/table1 runs/study/elndf_xview/table1
"""

from __future__ import annotations

import lndf  # noqa: F401, I001  first: pins the CPU code paths before numpy and torch load
import dataclasses
import json
import time
from dataclasses import dataclass
from pathlib import Path

import torch
import tyro

from lndf.model import load_model
from lndf.training import TrainConfig, cross_view_overrides, get_config
from lndf.training import HealthConfig, SensorNoise, evaluate_model
from lndf.training import train


def candidates() -> dict[str, TrainConfig]:
    """Every candidate is the ``cpu`` recipe of its network with one change. E-L-NDF's recipe is
    the study's winners: ``elndf_xview`` (two camera views contrasted; ``elndf`` is it with a
    rotated copy), then ``elndf_context`` (it with two context blocks) and then ``elndf_free``
    (it with free-space queries in the contrast, the recipe now). A candidate whose learning rate
    decays (``lr_final_fraction`` < 1) keeps its own ``steps``, the length of the schedule, and
    ``--minutes`` only caps it."""
    lndf_cpu, elndf_free = get_config("cpu", "lndf"), get_config("cpu", "elndf")
    r = dataclasses.replace
    elndf_context = r(elndf_free, contrast_free=False)
    elndf = r(elndf_context, elndf=r(elndf_context.elndf, context_blocks=0))
    return {
        "control": lndf_cpu,
        "lndf_metric": r(lndf_cpu, lndf=r(lndf_cpu.lndf, extent="fixed", half_extent_m=0.12)),
        "lndf_xview": r(lndf_cpu, **cross_view_overrides(lndf_cpu)),
        "elndf": r(elndf, **cross_view_overrides(elndf, False)),
        "elndf_xview": elndf,
        "elndf_xview_noisy": r(elndf, sensor_noise=SensorNoise(sigma_m=0.002, holes=2, hole_radius_m=0.02)),
        "elndf_wide": r(elndf, elndf=r(elndf.elndf, channels=64)),
        "elndf_context": elndf_context,
        "elndf_stretch": r(elndf_context, stretch=1.5),
        "elndf_stretch2": r(elndf_context, stretch=2.0),
        "elndf_free": elndf_free,
        "elndf_free_t05": r(elndf_free, contrast_temperature=0.5),
        "elndf_wide_context": r(elndf_free, elndf=r(elndf_free.elndf, context_dilation=8, context_radius_m=0.05)),
        "elndf_far": r(elndf_free, data=r(elndf_free.data, box_padding=0.4)),
        "elndf_free_cos": r(elndf_free, steps=2400, lr_final_fraction=0.1),
        "elndf_free_lr2": r(elndf_free, lr=2e-3),
        "elndf_free_b12": r(elndf_free, batch_size=12),
    }


@dataclass
class Study:
    """Train design candidates for a fixed budget each and score them on validation objects."""

    candidates: tuple[str, ...] = ()
    """Candidates to train, by their names in ``candidates()`` (an unknown name lists them all)."""
    checkpoints: tuple[Path, ...] = ()
    """Trained checkpoints to score as they are (no training)."""
    tables: tuple[Path, ...] = ()
    """Quick Table I folders (``lndf eval suite --out DIR``) to compare: overall
    successes per pose, within the demo class and across categories, on their common trials,
    and each after the first against it trial by trial (gained, lost, sign-test p)."""
    minutes: float = 30.0
    """Training wall time per candidate."""
    threads: int = 1
    """Torch threads (two candidates side by side on two cores: 1 each)."""
    objects_per_category: int = 6
    """Validation objects per category for the health metrics."""
    out: Path = Path("runs/study")
    """Folder of the candidates' runs and of ``study.jsonl``."""
    data_root: Path = Path("runs/data")
    """Training data shards (generated on first use)."""


def _record(study: Study, line: dict) -> None:
    print(json.dumps(line), flush=True)
    study.out.mkdir(parents=True, exist_ok=True)
    with (study.out / "study.jsonl").open("a") as f:
        f.write(json.dumps(line) + "\n")


def _score(path: Path, study: Study) -> dict:
    t0 = time.perf_counter()
    metrics = evaluate_model(load_model(path), HealthConfig(objects_per_category=study.objects_per_category, split="val"))
    return {**{k: round(v, 4) for k, v in metrics.items()}, "score_min": round((time.perf_counter() - t0) / 60, 2)}


WITHIN_CLASS = {("mug_rack", "mug"), ("bowl_shelf", "bowl"), ("bottle_shelf", "bottle"), ("handle_grasp", "mug")}
"""Table I columns whose test class is the demo class; the other eight transfer across categories."""


def _suite_records(folder: Path) -> dict[tuple[str, str, str], dict[int, dict]]:
    from lndf.evaluation import read_records

    return {(log.parts[-4], *log.parent.name.split("__")): read_records(log)
            for log in sorted(folder.glob("*/*/*__*/trials.jsonl"))}


def summarise_suites(folders: tuple[Path, ...]) -> list[dict]:
    """Overall successes / trials per pose (all columns, within the demo class, across
    categories) of each suite folder, counted on the trials that every folder has finished, so
    the candidates are compared on the same objects in the same poses. Every folder after the
    first is also compared with it trial by trial: the trials it gained and lost, and the exact
    two-sided sign-test p-value of that split (McNemar's test; trials both won or both lost
    carry no information), which a difference of totals within noise needs."""
    from scipy.stats import binomtest

    suites = [_suite_records(f) for f in folders]
    columns = set.intersection(*(set(s) for s in suites)) if suites else set()
    common = {c: sorted(set.intersection(*(set(s[c]) for s in suites))) for c in columns}
    outcomes = [{(c, t): bool(suite[c][t].get("overall")) for c, trials in common.items() for t in trials}
                for suite in suites]
    rows = []
    for folder, won in zip(folders, outcomes):
        counts: dict[str, tuple[int, int]] = {}
        for ((pose, task, cls), _), ok in won.items():
            for group in ("all", "within" if (task, cls) in WITHIN_CLASS else "across"):
                wins, n = counts.get(f"{pose}_{group}", (0, 0))
                counts[f"{pose}_{group}"] = (wins + ok, n + 1)
        row = {"table1": str(folder), **{k: f"{w}/{n} = {w / max(n, 1):.2f}" for k, (w, n) in sorted(counts.items())}}
        if rows:
            gained = sum(ok and not outcomes[0][key] for key, ok in won.items())
            lost = sum(outcomes[0][key] and not ok for key, ok in won.items())
            p = binomtest(gained, gained + lost).pvalue if gained + lost else 1.0
            row["vs_first"] = f"+{gained} -{lost} (sign test p = {p:.2f})"
        rows.append(row)
    return rows


def main(study: Study) -> None:
    for row in summarise_suites(study.tables):
        print(json.dumps(row), flush=True)
    torch.set_num_threads(study.threads)
    table = candidates()
    unknown = sorted(set(study.candidates) - set(table))
    if unknown:
        raise SystemExit(f"unknown candidates {unknown}; choose from {', '.join(table)}")
    for name in study.candidates:
        schedule_steps = table[name].steps if table[name].lr_final_fraction < 1 else 100_000
        cfg = dataclasses.replace(table[name], steps=schedule_steps, max_minutes=study.minutes)
        run = study.out / name
        summary = train(cfg, run, resume=(run / "checkpoints" / "last.pt").exists(), data_root=study.data_root,
                        device="cpu", progress=False)
        _record(study, {"candidate": name, "steps": summary.steps_done, "train_min": round(summary.elapsed_s / 60, 2),
                        "threads": study.threads, "val": summary.final_val, **_score(run / "model.pt", study)})
    for path in study.checkpoints:
        _record(study, {"checkpoint": str(path), **_score(path, study)})


if __name__ == "__main__":
    main(tyro.cli(Study))
