"""Per-step cost of the transfer optimiser's field evaluation (forward + backward) for
20 initialisations x 1000 query points, network vs cached descriptor grid, 1 and 2 threads.

    .venv/bin/python scripts/bench_transfer.py [--repeats 5] [--checkpoint CKPT]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch

from lndf.model import load_model
from lndf.objects.families import make_object
from lndf.transfer.optimizer import _CachedField


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--checkpoint", default=None)
    args = parser.parse_args()
    model = load_model(args.checkpoint).eval()
    cloud = np.asarray(make_object("mug", 1_000_001).mesh.sample(3000, seed=0))
    with torch.no_grad():
        latent = model.encode(torch.as_tensor(cloud[:1500], dtype=torch.float32)[None])
    points = (torch.randn(20, 1000, 3, generator=torch.Generator().manual_seed(0)) * 0.05).requires_grad_(True)
    for threads in (1, 2):
        torch.set_num_threads(threads)
        t0 = time.perf_counter()
        cached = _CachedField(model, latent, cloud.min(0) - 0.1, cloud.max(0) + 0.1, 56)
        build_s = time.perf_counter() - t0
        fields = {"network": lambda: model.query(latent, points.reshape(1, -1, 3)).descriptors,
                  "cached": lambda: cached(points)}
        for name, field in fields.items():
            field().sum().backward()  # warm-up
            times = []
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                field().sum().backward()
                times.append(time.perf_counter() - t0)
            extra = f"  (grid built in {build_s:.2f} s)" if name == "cached" else ""
            print(f"{threads} thread(s)  {name:8s} {statistics.median(times) * 1000:7.1f} ms/step{extra}")


if __name__ == "__main__":
    main()
