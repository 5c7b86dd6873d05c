"""Mesh generation, handle attachment, convex decomposition and exact ``contains`` of the object
library, per class. Feeds docs/objects.md, "Benchmark".

    .venv/bin/python benchmarks/objects.py --objects 10 --coacd 2

Prints medians over the objects of each class.
"""

from __future__ import annotations

import lndf  # noqa: F401, I001  first: pins the CPU code paths before numpy and torch load
import statistics
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import tyro

from lndf.objects._decompose import CoacdParams, decompose, revolved_convex_parts
from lndf.objects import CATEGORIES, make_object
from lndf.objects import attach_handle


@dataclass
class Args:
    """Time mesh generation, handles, convex decomposition and ``contains`` per object class."""

    objects: int = 20
    """Objects per class."""
    coacd: int = 3
    """Objects per class for coacd (slow)."""


def timed(fn, *args, **kwargs):
    t0 = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - t0


def main(args: Args) -> None:
    seeds = range(1_000_000, 1_000_000 + args.objects)
    scratch = Path(tempfile.mkdtemp(prefix="bench-coacd-"))  # empty cache: coacd really runs
    rows = []
    for category in CATEGORIES:
        build = [timed(make_object, category, s)[1] for s in seeds]
        objs = [make_object(category, s) for s in seeds]
        analytic = [timed(revolved_convex_parts, o) for o in objs]
        rng = np.random.default_rng(0)
        rates = []
        for o in objs[:5]:
            pts = rng.uniform(o.mesh.bounds[0] - 0.01, o.mesh.bounds[1] + 0.01, size=(1_000_000, 3))
            rates.append(1e6 / timed(o.contains, pts)[1])
        coacd = []
        for o in objs[: args.coacd]:
            hulls, dt = timed(decompose, o.mesh, CoacdParams(), cache_dir=scratch)
            coacd.append((dt, len(hulls)))
        rows.append([
            category,
            f"{statistics.median(build) * 1000:.0f}",
            f"{statistics.median(dt for _, dt in analytic) * 1000:.0f} / {statistics.median(len(h) for h, _ in analytic):.0f}",
            f"{statistics.median(dt for dt, _ in coacd):.1f} / {statistics.median(n for _, n in coacd):.0f}" if coacd else "-",
            f"{statistics.median(rates) / 1e6:.1f}",
        ])
    attach = []
    for category in ("bowl", "bottle"):
        for s in seeds:
            body = make_object(category, s).mesh
            try:
                attach.append(timed(attach_handle, body)[1])
            except Exception:
                continue
    header = ["class", "ms/mesh", "analytic hulls: ms / count", "coacd: s / hulls", "contains M pts/s"]
    widths = [max(len(str(r[i])) for r in rows + [header]) for i in range(len(header))]
    print(" | ".join(h.ljust(w) for h, w in zip(header, widths)))
    print("-|-".join("-" * w for w in widths))
    for r in rows:
        print(" | ".join(str(c).ljust(w) for c, w in zip(r, widths)))
    print(f"\nattach_handle on a mesh (bowls and bottles, {len(attach)} attached): median {statistics.median(attach) * 1000:.0f} ms")


if __name__ == "__main__":
    main(tyro.cli(Args))
