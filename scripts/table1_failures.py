"""Why the Table I trials failed, per column: the failure reasons, the lax place rate and the pose
errors. Reproduces docs/table1/failures.md (and the baselines' table of docs/evaluation.md, "The
baselines").

    .venv/bin/python scripts/table1_failures.py docs/table1/records > docs/table1/failures.md

First the overall successes per column as counts (k/n: the baselines' columns are short), then
per column the grasp and place failure reasons, the lax (reference-style) place rate beside our
strict one, and the median pose error to the nearest oracle grasp / placement of the failed
trials. Reads an ``lndf eval suite`` output folder (or the committed records).
"""

from __future__ import annotations

import statistics
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import tyro

from lndf.evaluation import COLUMNS, METHOD_LABELS, paper_value, read_records
from lndf.tasks import METHODS
from lndf.tasks import POSE_KINDS as POSES


def _columns(root: Path, pose: str, method: str):
    """(task, class, label, records in trial order) of every Table I column; no records where none ran."""
    for task, cls, label in COLUMNS:
        records = read_records(root / pose / method / f"{task}__{cls}" / "trials.jsonl")
        yield task, cls, label, [records[i] for i in sorted(records)]


def _rate(value: float | None) -> str:
    return "–" if value is None else f"{value:.3f}"


def _counts_table(root: Path) -> str:
    lines = ["### Overall successes (successes / trials; the paper's rate over 200 in parentheses)\n",
             "| | " + " | ".join(label for _, _, label in COLUMNS) + " |", "|---|" + "---|" * len(COLUMNS)]
    for pose in POSES:
        for method in METHODS:
            cells = [f"{sum(bool(r.get('overall')) for r in records)}/{len(records)} "
                     f"({_rate(paper_value(pose, method, 'O', task, cls))})" if records else "·"
                     for task, cls, _, records in _columns(root, pose, method)]
            if set(cells) != {"·"}:
                lines.append(f"| {pose}, {METHOD_LABELS[method]} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _median_error(records: list[dict], key: str) -> str:
    errs = [r[key]["error_to_oracle"] for r in records
            if key in r and not r[key].get("success") and "error_to_oracle" in r[key]]
    if not errs:
        return "–"
    return f"{statistics.median(e['mm'] for e in errs):.0f} mm / {statistics.median(e['deg'] for e in errs):.0f}°"


def _reasons(records: list[dict], key: str) -> str:
    counts = Counter(r[key]["reason"] for r in records if key in r and not r[key].get("success"))
    return ", ".join(f"{reason} {n}" for reason, n in counts.most_common()) or "–"


@dataclass
class Args:
    """Print the failure analysis of a Table I folder as markdown."""

    root: tyro.conf.Positional[Path]
    """An ``lndf eval suite`` output folder, or docs/table1/records."""


def main(args: Args) -> None:
    print(_counts_table(args.root))
    for pose in POSES:
        rows = []
        for method in METHODS:
            for _, _, label, records in _columns(args.root, pose, method):
                if not records:
                    continue
                n = len(records)
                has_place = any("place" in r for r in records)
                lax = (f"{sum(bool(r.get('place', {}).get('success_lax')) for r in records) / n:.2f}"
                       if has_place else "–")
                rows.append(f"| {METHOD_LABELS[method]} | {label} | {n} | {_reasons(records, 'grasp')} | "
                            f"{_median_error(records, 'grasp')} | {_reasons(records, 'place') if has_place else '–'} | "
                            f"{_median_error(records, 'place') if has_place else '–'} | {lax} |")
        if rows:
            print(f"### {pose.capitalize()} pose\n")
            print("| method | column | trials | grasp failures | grasp error of failures (median) | "
                  "place failures | place error of failures (median) | place, lax criterion |")
            print("|---|---|---|---|---|---|---|---|")
            print("\n".join(rows) + "\n")


if __name__ == "__main__":
    main(tyro.cli(Args))
