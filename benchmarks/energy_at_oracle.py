"""Search failure or descriptor failure: the network's energy at the transferred pose against the
best valid oracle pose of the same test cloud, per trial of one Table I column. Feeds
docs/evaluation.md, "Search failure or descriptor failure?".

    .venv/bin/python benchmarks/energy_at_oracle.py --task mug_rack --test-class mug --pose arbitrary \\
        --step place --trials 20 --records docs/table1/records/arbitrary/lndf/mug_rack__mug/trials.jsonl

Procedural objects only. If the oracle pose scores lower, the optimiser missed a better minimum;
if not, the descriptors themselves prefer the wrong pose. Success labels come from the eval's own
trial records when ``--records`` names them (same seed, same trials).
"""

from __future__ import annotations

import lndf  # noqa: F401, I001  first: pins the CPU code paths before numpy and torch load
import json
import statistics
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import tyro

from lndf.tasks import Category, FieldMethod, PoseKind, TaskName


@dataclass
class Args:
    """Score the transferred pose and the best oracle pose of each trial with the true network."""

    task: TaskName = "mug_rack"
    """Task of the column."""
    test_class: Category = "mug"
    """Test class of the column."""
    pose: PoseKind = "arbitrary"
    """Pose kind."""
    step: Literal["grasp", "place"] = "place"
    """Which transferred pose to score."""
    trials: int = 20
    """Trials 0 to N-1 of the column."""
    seed: int = 0
    """Evaluation seed (the column's)."""
    threads: int = 1
    """Torch threads (1, as an eval worker: other counts change the float sums, and on flat
    energies that can change the answer)."""
    records: Path | None = None
    """The column's trials.jsonl, for success labels."""
    method: FieldMethod = "lndf"
    """The descriptor method whose transfers are scored (its default optimiser settings)."""
    checkpoint: Path | None = None
    """Network checkpoint (default: the method's shipped one)."""
    split: Literal["test", "val"] = "test"
    """Test objects from the test split or the validation seeds (as ``lndf eval column --split``)."""
    sink_m: tuple[float, ...] = ()
    """Placements only: also score the first oracle placement lowered by each of these distances
    (metres), to see whether the energy prefers the object sunk into the fixture."""


def main(args: Args) -> None:

    import torch

    from lndf.demos import grasp_candidates, placement_candidates
    from lndf.evaluation import TrialSpec, sample_world
    from lndf.geometry import invert_T, make_T
    from lndf.tasks import get_task
    from lndf.transfer import query_pose_energies
    from lndf.transfer import make_transferer, optimizer_config_for

    torch.set_num_threads(args.threads)
    task = get_task(args.task)
    if args.step == "place" and not task.has_place:
        raise SystemExit(f"task {args.task!r} has no place step; use --step grasp")
    records = {}
    if args.records:
        records = {r["trial"]: r for r in map(json.loads, args.records.read_text().splitlines())}
    # As an eval worker builds it (clearance off: the method's own answer is scored).
    transferer = make_transferer(args.task, args.method, checkpoint=args.checkpoint)
    qs = transferer.sets[args.step]
    flip = np.diag([-1.0, -1.0, 1.0, 1.0])
    rows = []
    print(f"{'trial':>5s} {'success':>7s} {'E record':>8s} {'E found':>8s} {'E oracle':>8s} {'verdict':>10s}")
    for i in range(args.trials):
        world = sample_world(TrialSpec(args.task, args.method, args.pose, i, args.seed, test_class=args.test_class,
                                       split=args.split))
        try:
            T_obj = world.pose.T_world_obj
            sunk = []
            if args.step == "grasp":
                seed = world.method_seed
                pred = transferer.grasp(world.cloud_world, seed=seed)
                cands = [T_obj @ C @ F for C in grasp_candidates(world.sim_obj, task.grasp_kind) for F in (np.eye(4), flip)]
            else:
                seed = world.method_seed + 1
                pred = transferer.place(world.cloud_world, seed=seed)
                # A valid placement C of the object is reached by the motion C @ T_obj^-1; the query
                # frame that motion lands on the fixture frame sits here on the observed object.
                placements = placement_candidates(world.sim_obj, task.place_kind)
                cands = [invert_T(C @ invert_T(T_obj)) @ qs.T_world_frame for C in placements]
                lowered = [make_T(np.eye(3), [0.0, 0.0, -dz]) @ placements[0] for dz in args.sink_m] if placements else []
                sunk = [invert_T(C @ invert_T(T_obj)) @ qs.T_world_frame for C in lowered]
            if not cands:
                print(f"{i:5d} skipped: the oracle has no valid {args.step} for this object")
                continue
            cfg = optimizer_config_for(args.method, args.task, args.step, seed=seed, **transferer.overrides)
            e = query_pose_energies(transferer.field_model(world.cloud_world, cfg), world.cloud_world, qs.points,
                                    transferer.targets[args.step], np.stack([pred.T_world_query, *cands, *sunk]), cfg)
            e_sunk, e = e[len(e) - len(sunk):], e[:len(e) - len(sunk)]
        finally:
            world.scene.close()
        record = records.get(i, {}).get(args.step, {})
        # The label belongs to this prediction only if the eval found the same pose (same energy).
        e_record = record.get("energy", float("nan"))
        success = record.get("success") if abs(e_record - pred.energy) < 1e-3 else None
        verdict = "–" if success else ("search" if e[1:].min() < e[0] else "descriptor")
        rows.append({"trial": i, "success": success, "energy_found": float(e[0]), "energy_oracle": float(e[1:].min()),
                     "verdict": verdict, "energy_first_oracle": float(e[1]), "energy_sunk": [float(x) for x in e_sunk]})
        sunk_text = "".join(f"  {dz * 100:g} cm lower {x:.4f}" for dz, x in zip(args.sink_m, e_sunk))
        print(f"{i:5d} {str(success):>7s} {e_record:8.4f} {e[0]:8.4f} {e[1:].min():8.4f} {verdict:>10s}{sunk_text}",
              flush=True)
    failed = [r for r in rows if r["success"] is False]
    if rows:
        gap_all = statistics.median(r["energy_oracle"] - r["energy_found"] for r in rows)
        print(f"all {len(rows)} trials: median E_oracle - E_found {gap_all:+.4f}")
        if args.sink_m:
            first_median = statistics.median(r["energy_first_oracle"] for r in rows)
            for k, dz in enumerate(args.sink_m):
                sunk_median = statistics.median(r["energy_sunk"][k] for r in rows)
                print(f"  the first oracle placement {dz * 100:g} cm lower: median energy {sunk_median:.4f} "
                      f"(as it is: {first_median:.4f})")
    for label, group in (("trials without a success label", [r for r in rows if r["success"] is None]),
                         ("failed trials", failed)):
        if group:
            search = sum(r["verdict"] == "search" for r in group)
            gap = statistics.median(r["energy_oracle"] - r["energy_found"] for r in group)
            print(f"{label}: {len(group)}; oracle pose scores lower (search failure) in {search}, "
                  f"not lower (descriptor failure) in {len(group) - search}; median E_oracle - E_found {gap:+.4f}")


if __name__ == "__main__":
    main(tyro.cli(Args))
