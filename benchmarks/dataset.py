"""The LeRobot dataset toolkit's export frames/s (without and with video), load time and sizes.
Feeds docs/dataset.md, "Performance".

    .venv/bin/python benchmarks/dataset.py --episodes 20 --video-episodes 10 --repeats 1

Video exports: one scene camera, then the default (the four scene cameras and the wrist
camera). Demos are verified oracle demos of the four tasks (``--distinct`` of them, ~0.5 s each),
cycled to ``--episodes`` episodes (each copy gets its own episode id). Prints medians of
``--repeats`` runs.
"""

from __future__ import annotations

import dataclasses
import shutil
import statistics
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import lndf  # noqa: F401  (first: pins the CPU code path before numpy loads)
import numpy as np
import tyro


@dataclass
class Args:
    """Time exporting oracle demos as a LeRobot dataset (without and with video) and loading it."""

    episodes: int = 100
    """Episodes in the exported dataset (the distinct demos cycled)."""
    distinct: int = 8
    """Distinct oracle demos to make (over the four tasks)."""
    video_episodes: int = 10
    """Episodes in the video exports."""
    repeats: int = 3
    """Runs of each measurement (the median is printed)."""
    image_size: tuple[int, int] = (320, 240)
    """Video frame width and height (pixels)."""


def make_demos(distinct: int, episodes: int):
    from lndf.demos._generate import TRAIN_SEED_LIMIT, oracle_demo
    from lndf.tasks import TASK_NAMES

    base = []
    i = 0
    while len(base) < distinct:
        task = TASK_NAMES[i % len(TASK_NAMES)]
        rng = np.random.default_rng([11, i])
        demo, _ = oracle_demo(task, int(rng.integers(0, TRAIN_SEED_LIMIT)), rng, backend="ray")
        if demo is not None:
            base.append(demo)
        i += 1
    return [dataclasses.replace(base[k % distinct], object_ref=dict(base[k % distinct].object_ref, bench_copy=k))
            for k in range(episodes)]


def timed(fn, repeats: int) -> list[float]:
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def main(args: Args) -> None:

    from lndf.dataset import _lerobot, export_demos, load_demos
    from lndf.dataset._render import rgb_available

    t0 = time.perf_counter()
    demos = make_demos(args.distinct, args.episodes)
    frames = sum(len(d.trajectory) for d in demos)
    print(f"{len(demos)} episodes, {frames} frames ({args.distinct} distinct oracle demos) in "
          f"{time.perf_counter() - t0:.1f} s")
    work = Path(tempfile.mkdtemp(prefix="lndf-bench-dataset-"))
    try:
        export_demos(demos[:2], work / "warmup", repo_id="bench/warmup", progress=False)  # imports, caches

        def export_plain():
            shutil.rmtree(work / "plain", ignore_errors=True)
            export_demos(demos, work / "plain", repo_id="bench/plain", progress=False)

        t = timed(export_plain, args.repeats)
        med = statistics.median(t)
        print(f"export without video: median {med:.2f} s over {args.repeats} runs -> {frames / med:.0f} frames/s "
              f"({len(demos) / med:.1f} episodes/s); runs {[round(x, 2) for x in t]}")

        t = timed(lambda: load_demos(work / "plain"), args.repeats)
        print(f"load_demos of {len(demos)} episodes: median {statistics.median(t):.2f} s; runs "
              f"{[round(x, 2) for x in t]}")
        t = timed(lambda: _lerobot.open_dataset(work / "plain", "bench/plain"), args.repeats)
        print(f"LeRobotDataset(root=...) open of {len(demos)} episodes: median {statistics.median(t):.2f} s")
        size = sum(p.stat().st_size for p in (work / "plain").rglob("*") if p.is_file()) / 1e6
        print(f"dataset size without video: {size:.1f} MB")

        ok, why = rgb_available()
        if not ok:
            print(f"export with video: skipped (no GL: {why})")
            return
        vdemos = demos[:args.video_episodes]
        vframes = sum(len(d.trajectory) for d in vdemos)
        cam = vdemos[0].cameras[0].name

        def export_video():
            shutil.rmtree(work / "video", ignore_errors=True)
            export_demos(vdemos, work / "video", repo_id="bench/video", cameras=[cam],
                         image_size=tuple(args.image_size), video_codec="h264", progress=False)

        t = timed(export_video, args.repeats)
        med = statistics.median(t)
        w, h = args.image_size
        print(f"export with video (1 camera {w}x{h}, h264, rendered from qpos): median {med:.2f} s for "
              f"{vframes} frames -> {vframes / med:.0f} frames/s; runs {[round(x, 2) for x in t]}")
        size = sum(p.stat().st_size for p in (work / "video").rglob("*.mp4")) / 1e6
        print(f"video size: {size:.2f} MB for {vframes} frames")

        def export_all_cameras():
            shutil.rmtree(work / "video_all", ignore_errors=True)
            export_demos(vdemos, work / "video_all", repo_id="bench/video_all", cameras="all",
                         image_size=tuple(args.image_size), video_codec="h264", progress=False)

        t = timed(export_all_cameras, args.repeats)
        med = statistics.median(t)
        print(f"export with video (the default: 4 scene cameras + wrist, {w}x{h}, h264): median {med:.2f} s for "
              f"{vframes} frames -> {vframes / med:.1f} frames/s; runs {[round(x, 2) for x in t]}")
        size = sum(p.stat().st_size for p in (work / "video_all").rglob("*.mp4")) / 1e6
        print(f"video size (5 cameras): {size:.2f} MB for {vframes} frames")
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main(tyro.cli(Args))
