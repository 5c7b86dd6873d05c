"""Training steps/s, encoder latency and descriptor throughput of each network. Feeds
docs/model.md, "Benchmarks".

    nice -n 10 .venv/bin/python benchmarks/model.py --threads 2 --repeats 3   # "quiet" column
    nice -n 10 .venv/bin/python benchmarks/model.py --threads 1 --repeats 3   # "loaded" column

Medians of repeats, on whatever device is given:

- training iterations/s per named config (occupancy stage and contrastive stage);
- encoder latency per cloud (1000 and 2000 points);
- descriptor throughput for the transfer optimiser's access pattern: one encoded cloud,
  20 query sets x 1000 points, forward only and forward + backward to the points.
"""

from __future__ import annotations

import lndf  # noqa: F401, I001  first: pins the CPU code paths before numpy and torch load
import statistics
import time
from dataclasses import dataclass

import torch
import tyro

from lndf.model import build_model
from lndf.training import get_config
from lndf.training import Batch
from lndf.training import training_step


@dataclass
class Args:
    """Time training steps, encoding and descriptor queries of the named network configs."""

    device: str = "cpu"
    """Torch device (cpu, cuda)."""
    threads: int | None = None
    """Torch threads (default: torch's own choice)."""
    repeats: int = 5
    """Timed repeats of each measurement (the median is printed)."""
    configs: tuple[str, ...] = ("cpu:lndf", "cpu:ndf", "paper:lndf")
    """Configs to benchmark, each ``config:kind``."""


def _median_s(fn, repeats: int, device: torch.device) -> float:
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        if device.type == "cuda":
            torch.cuda.synchronize()
        t = time.perf_counter()
        fn()
        if device.type == "cuda":
            torch.cuda.synchronize()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def _batch(cfg, device) -> Batch:
    g = torch.Generator().manual_seed(0)
    B, N, Q = cfg.batch_size, cfg.cloud_points, cfg.queries_per_class
    cloud = torch.randn(B, N, 3, generator=g) * 0.05
    queries = torch.randn(B, 2 * Q, 3, generator=g) * 0.05
    labels = torch.cat([torch.ones(B, Q), torch.zeros(B, Q)], dim=1)
    R = torch.eye(3).expand(B, 3, 3).contiguous()
    return Batch(cloud, queries, labels, cloud, queries, R).to(device)


def main(args: Args) -> None:
    if args.threads:
        torch.set_num_threads(args.threads)
    device = torch.device(args.device)
    print(f"device {device}, torch threads {torch.get_num_threads()}, repeats {args.repeats}")
    for spec in args.configs:
        bench_config(spec, args.repeats, device)


def bench_config(spec: str, repeats: int, device: torch.device) -> None:
    """Benchmark one ``config:kind`` (e.g. ``cpu:lndf``)."""
    name, kind = spec.split(":")
    cfg = get_config(name, kind)
    torch.manual_seed(0)
    model = build_model(kind, cfg.model_config).to(device)
    opt = torch.optim.Adam(model.parameters(), lr=1e-4)
    batch = _batch(cfg, device)
    stages = ["occupancy", "contrastive"] if cfg.uses_contrast else ["occupancy"]
    for stage in stages:
        def step(stage=stage):
            loss, _ = training_step(model, batch, cfg, stage, 0)
            opt.zero_grad()
            loss.backward()
            opt.step()
        s = _median_s(step, repeats, device)
        print(f"train  {spec:<11} {stage:<11} batch {cfg.batch_size:>2}: {s:6.3f} s/step  {1 / s:6.2f} it/s")
    model.eval()
    for n in (1000, 2000):
        cloud = torch.randn(1, n, 3, device=device) * 0.05
        with torch.no_grad():
            s = _median_s(lambda cloud=cloud: model.encode(cloud), repeats, device)
        print(f"encode {spec:<11} {n} points: {1000 * s:7.1f} ms/cloud")
    cloud = torch.randn(1, 1500, 3, device=device) * 0.05
    with torch.no_grad():
        latent = model.encode(cloud)
    q = torch.randn(1, 20, 1000, 3, device=device) * 0.05
    with torch.no_grad():
        s = _median_s(lambda: model.query(latent, q), repeats, device)
    print(f"query  {spec:<11} 20x1000 forward:          {20000 / s / 1e6:6.2f} M points/s ({1000 * s:.1f} ms)")
    qg = q.clone().requires_grad_(True)

    def fwd_bwd():
        out = model.query(latent, qg)
        out.descriptors.sum().backward()
    s = _median_s(fwd_bwd, repeats, device)
    print(f"query  {spec:<11} 20x1000 forward+backward: {20000 / s / 1e6:6.2f} M points/s ({1000 * s:.1f} ms)")


if __name__ == "__main__":
    main(tyro.cli(Args))
