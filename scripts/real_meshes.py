"""Table I's tasks on your own meshes: real scans that no network here was trained on.

Give a folder whose subfolders are named for what they hold; each mesh file in them is one test
object, imported as ``lndf eval column --objects`` imports it (units, up axis, closing holes):

    MESHES/mug/       mugs: hung on the rack (mug_rack) and grasped by the handle (handle_grasp)
    MESHES/handled/   other objects with a handle (pitchers, teapots, jugs): handle_grasp
    MESHES/bowl/      bowls: put on the shelf (bowl_shelf)
    MESHES/bottle/    bottles: put on the shelf (bottle_shelf)

Every (task, folder, pose, method) is one column of ``lndf eval column``, all run through one
pool of workers, resumable (a rerun only runs the missing trials). Writes ``table.md`` (overall
success with grasp / place, and the trials; then each mesh's successes) and ``bars.png`` under
``--out``.

    .venv/bin/python scripts/real_meshes.py --meshes /path/to/scans --trials 50
"""

from __future__ import annotations

import lndf  # noqa: F401, I001  first: pins the CPU code paths before numpy and torch load
from dataclasses import dataclass
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import tyro

from lndf.evaluation import EvalConfig, evaluate_many, gather, read_records
from lndf.evaluation._runner import _atomic_write
from lndf.objects._formats import mesh_files
from lndf.tasks import MethodName, PoseKind

FOLDER_TASKS = {"mug": ("mug_rack", "handle_grasp"), "handled": ("handle_grasp",), "bowl": ("bowl_shelf",),
                "bottle": ("bottle_shelf",)}
"""The tasks each named subfolder's objects are tried on."""


@dataclass
class RealMeshes:
    """Run Table I's tasks on the meshes of a folder and tabulate the successes."""

    meshes: Path
    """Folder with the subfolders mug/, handled/, bowl/ and bottle/ (any of them)."""
    methods: tuple[MethodName, ...] = ("elndf",)
    """Transfer methods."""
    poses: tuple[PoseKind, ...] = ("upright", "arbitrary")
    """Initial poses of the objects."""
    trials: int = 50
    """Trials a column (each draws one of the folder's meshes, a scale and a pose)."""
    workers: int = 2
    """Worker processes."""
    checkpoint: Path | None = None
    """Network checkpoint for the one method of --methods (default: the method's shipped one)."""
    clearance: bool = False
    """Collision-aware search and clearance of each predicted pose (as ``lndf eval --clearance``)."""
    out: Path = Path("runs/real")
    """Output folder: one column folder per task, mesh folder, pose and method."""
    report_only: bool = False
    """Only tabulate the trials already in --out; run nothing."""


def columns(cfg: RealMeshes) -> list[EvalConfig]:
    folders = [name for name in FOLDER_TASKS if (cfg.meshes / name).is_dir() and mesh_files(cfg.meshes / name)]
    if not folders:
        raise SystemExit(f"{cfg.meshes}: no subfolder {', '.join(FOLDER_TASKS)} with mesh files in it; "
                         "put each object's mesh file in the subfolder named for its kind")
    if cfg.checkpoint is not None and len(cfg.methods) != 1:
        raise SystemExit(f"--checkpoint {cfg.checkpoint} is one network: give one method with it "
                         f"(--methods {' '.join(cfg.methods)} names {len(cfg.methods)})")
    return [EvalConfig(task=task, method=method, pose=pose, trials=cfg.trials, objects_dir=cfg.meshes / folder,
                       workers=cfg.workers, clearance=cfg.clearance, checkpoint=cfg.checkpoint,
                       out=cfg.out / f"{task}__{folder}" / pose / method)
            for folder in folders for task in FOLDER_TASKS[folder] for pose in cfg.poses for method in cfg.methods]


def _cell(summary: dict) -> str:
    place = "" if summary.get("place") is None else f" / {summary['place']:.2f}"
    return f"{summary['overall']:.2f} ({summary['grasp']:.2f}{place}, n={summary['trials']})"


def _grid(cfgs: list[EvalConfig], summaries: list[dict | None], sep: str):
    """Column heads (task, mesh folder), rows (method, pose) and each cell's summary."""
    head = {id(c): f"{c.task}{sep}{c.objects_dir.name}" for c in cfgs}
    heads = list(dict.fromkeys(head.values()))
    rows = list(dict.fromkeys((c.method, c.pose) for c in cfgs))
    cell = {(c.method, c.pose, head[id(c)]): s for c, s in zip(cfgs, summaries)}
    return heads, rows, cell


def render(cfgs: list[EvalConfig], summaries: list[dict | None]) -> str:
    heads, rows, cell = _grid(cfgs, summaries, " / ")
    lines = ["| method | pose | " + " | ".join(heads) + " |", "|---|---|" + "---|" * len(heads)]
    for method, pose in rows:
        values = [cell.get((method, pose, h)) for h in heads]
        lines.append(f"| {method} | {pose} | " + " | ".join("·" if s is None else _cell(s) for s in values) + " |")
    lines.append("")
    lines.append("Cells: overall success (grasp / place success, trials). · = not run yet.")
    return "\n".join(lines)


def by_object(cfgs: list[EvalConfig]) -> str:
    """Successes / trials of each mesh in each column: which scans a method fails on."""
    lines = ["| method | pose | task / folder | successes by mesh |", "|---|---|---|---|"]
    for c in cfgs:
        records = [r for r in read_records(Path(c.out) / "trials.jsonl").values() if r["trial"] < c.trials]
        if not records:
            continue
        paths = sorted({Path(r["object"]["mesh_file"]) for r in records})
        # Files resolved from links can share a name (model.obj): then their folder names them.
        unique = len({p.stem for p in paths}) == len(paths)
        label = {p: p.stem if unique else f"{p.parent.name}/{p.name}" for p in paths}
        won = {p: [int(r["overall"]) for r in records if Path(r["object"]["mesh_file"]) == p] for p in paths}
        cells = ", ".join(f"{label[p]} {sum(won[p])}/{len(won[p])}" for p in paths)
        lines.append(f"| {c.method} | {c.pose} | {c.task} / {c.objects_dir.name} | {cells} |")
    return "\n".join(lines)


def plot(cfgs: list[EvalConfig], summaries: list[dict | None], path: Path) -> None:
    matplotlib.use("Agg")
    heads, rows, cell = _grid(cfgs, summaries, "\n")
    fig, ax = plt.subplots(figsize=(2 + 1.6 * len(heads), 4))
    width = 0.8 / len(rows)
    for i, (method, pose) in enumerate(rows):
        ax.bar(np.arange(len(heads)) + i * width, [(cell.get((method, pose, h)) or {}).get("overall", np.nan)
                                                   for h in heads], width, label=f"{method}, {pose}")
    ax.set_xticks(np.arange(len(heads)) + 0.4 - width / 2, heads)
    ax.set_ylim(0, 1)
    ax.set_ylabel("overall success")
    ax.legend(fontsize=8)
    fig.tight_layout()
    tmp = path.with_name(path.stem + ".tmp.png")
    fig.savefig(tmp, dpi=120)
    plt.close(fig)
    tmp.replace(path)


def main(cfg: RealMeshes) -> None:
    cfgs = columns(cfg)
    summaries = [gather(c) for c in cfgs] if cfg.report_only else evaluate_many(cfgs, cfg.workers)
    cfg.out.mkdir(parents=True, exist_ok=True)
    table = render(cfgs, summaries) + "\n\n" + by_object(cfgs)
    _atomic_write(cfg.out / "table.md", table + "\n")
    plot(cfgs, summaries, cfg.out / "bars.png")
    print(table)


if __name__ == "__main__":
    main(tyro.cli(RealMeshes))
