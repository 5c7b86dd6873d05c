"""Studio latencies: page ready in a real browser, gizmo move -> collision feedback, Test grasp,
Record. Medians over repeats; results go in docs/studio.md.

    .venv/bin/python scripts/bench_studio.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import viser

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from lndf.geometry import make_T  # noqa: E402
from studio import Studio, StudioConfig  # noqa: E402
from tests.test_studio_server import author_valid_demos  # noqa: E402


def page_ready_s(port: int) -> float:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=shutil.which("chromium"), headless=True, args=[
            "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
            "--disable-component-update", "--disable-sync"])
        page = browser.new_page(viewport={"width": 1280, "height": 800})
        t0 = time.perf_counter()
        page.goto(f"http://127.0.0.1:{port}")
        page.get_by_text("Connected").wait_for(timeout=60_000)
        page.get_by_role("button", name="Test grasp", exact=True).wait_for(timeout=60_000)
        dt = time.perf_counter() - t0
        browser.close()
    return dt


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    studio = Studio(StudioConfig(session=Path(tempfile.mkdtemp()), task="mug_rack"), server)
    ready = [page_ready_s(server.get_port()) for _ in range(args.repeats)] if shutil.which("chromium") else []
    # Valid, distinct demos found on a scratch session, then recorded afresh on this one.
    scratch = Studio(StudioConfig(session=Path(tempfile.mkdtemp()), task="mug_rack"))
    combos = author_valid_demos(scratch, args.repeats)
    scratch.close()
    studio.new_object("mug", 1_000_001)
    grasp, place = combos[0]
    studio.set_placement(place)
    feedback, tests, records = [], [], []
    rng = np.random.default_rng(0)
    for _ in range(args.repeats * 10):
        T = grasp.copy()
        T[:3, 3] += rng.normal(0, 0.01, 3)
        t0 = time.perf_counter()
        studio.set_tcp(T)
        feedback.append(time.perf_counter() - t0)
    for grasp, place in combos:
        studio.set_tcp(grasp)
        studio.set_placement(place)
        t0 = time.perf_counter()
        studio.test_grasp()
        tests.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        studio.record()
        records.append(time.perf_counter() - t0)
    rows = [("page ready (browser)", ready), ("gizmo move -> collision feedback (server)", feedback),
            ("Test grasp (incl. playback sim)", tests), ("Record", records)]
    for name, values in rows:
        if values:
            print(f"{name:45s} median {statistics.median(values) * 1000:8.1f} ms  (n={len(values)})")
    studio.close()


if __name__ == "__main__":
    main()
