"""Per-step cost of the transfer optimiser's field evaluation (forward + backward to the points)
for 20 initialisations x 1000 query points. Feeds docs/evaluation.md, "Per optimiser step".

    .venv/bin/python benchmarks/transfer.py --threads 1 2 --repeats 7

What each speed-up bought:

- network field, weights trainable (every backward also computes weight gradients) vs frozen;
- cached descriptor grid read by torch's ``grid_sample`` (its CPU backward scatters into the
  whole volume) vs ``lndf.transfer._grid_field`` (8-corner gather, analytic position gradient).
"""

from __future__ import annotations

import lndf  # noqa: F401, I001  first: pins the CPU code paths before numpy and torch load
import statistics
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import tyro
from torch.nn import functional as F

from lndf.model import load_model
from lndf.objects import make_object
from lndf.transfer import GridField


@dataclass
class Args:
    """Time one optimiser step's field evaluation: the network, and cached grids read two ways."""

    repeats: int = 5
    """Timed steps per field (the median is printed)."""
    threads: tuple[int, ...] = (1, 2)
    """Torch thread counts, one table block each."""
    resolution: int = 56
    """Vertices a side of the cached grid."""
    checkpoint: Path | None = None
    """L-NDF checkpoint (default: the shipped one)."""


def _grid_sample_field(field: GridField):
    R = field.resolution
    volume = field.values.T.reshape(1, -1, R, R, R).contiguous()

    def sample(points: torch.Tensor) -> torch.Tensor:
        u = 2 * (points - field.lo) / (field.hi - field.lo) - 1
        out = F.grid_sample(volume, u.view(1, 1, 1, -1, 3), mode="bilinear", padding_mode="border", align_corners=True)
        return F.normalize(out.view(volume.shape[1], -1).T, dim=-1)

    return sample


def _median_ms(fn, points, repeats: int) -> float:
    fn(points).sum().backward()  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(points).sum().backward()
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1000


def main(args: Args) -> None:
    model = load_model(args.checkpoint).eval()
    cloud = np.asarray(make_object("mug", 1_000_001).mesh.sample(3000, seed=0))
    with torch.no_grad():
        latent = model.encode(torch.as_tensor(cloud[:1500], dtype=torch.float32)[None])
    points = (torch.randn(20, 1000, 3, generator=torch.Generator().manual_seed(0)) * 0.05).requires_grad_(True)
    print(f"{'threads':>7}  {'field':34s} {'ms/step':>8}")
    for threads in args.threads:
        torch.set_num_threads(threads)
        t0 = time.perf_counter()
        grid = GridField(model, latent, cloud.min(0) - 0.1, cloud.max(0) + 0.1, args.resolution)
        build_ms = (time.perf_counter() - t0) * 1000
        network = lambda x: model.query(latent, x.reshape(1, -1, 3)).descriptors  # noqa: E731
        model.requires_grad_(True)
        rows = [("network, weights trainable", _median_ms(network, points, args.repeats))]
        model.requires_grad_(False)
        rows.append(("network, weights frozen", _median_ms(network, points, args.repeats)))
        rows.append((f"grid {args.resolution}^3, torch grid_sample", _median_ms(_grid_sample_field(grid), points, args.repeats)))
        rows.append((f"grid {args.resolution}^3, grid_field gather", _median_ms(grid, points, args.repeats)))
        for name, ms in rows:
            print(f"{threads:>7}  {name:34s} {ms:8.1f}")
        print(f"{threads:>7}  {'(building the grid, once per cloud)':34s} {build_ms:8.1f}")


if __name__ == "__main__":
    main(tyro.cli(Args))
