"""Per-step cost of the transfer optimiser's field evaluation (forward + backward to the points)
for 20 initialisations x 1000 query points, and what each speed-up bought:

- network field, weights trainable (every backward also computes weight gradients) vs frozen;
- cached descriptor grid read by torch's ``grid_sample`` (its CPU backward scatters into the
  whole volume) vs ``lndf.transfer.grid_field`` (8-corner gather, analytic position gradient).

    .venv/bin/python scripts/bench_transfer.py [--repeats 5] [--threads 1 2] [--checkpoint CKPT]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch
from torch.nn import functional as F

from lndf.model import load_model
from lndf.objects.families import make_object
from lndf.transfer.grid_field import GridField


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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--resolution", type=int, default=56)
    parser.add_argument("--checkpoint", default=None)
    args = parser.parse_args()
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
    main()
