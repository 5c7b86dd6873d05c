"""Studio latencies as a user sees them in a real browser (headless Debian Chromium): page ready,
Test grasp round trip (click -> the outcome's notification on the page), Record round trip
(click -> "Recorded" on the page; the first Record of the process counted), and on the server
alone: gizmo move -> collision feedback, Test grasp, Record. Medians over repeats; the results
go in docs/studio.md.

    .venv/bin/python scripts/bench_studio.py [--repeats 5]

The valid poses come from a child process (the oracle's landmark grasps, found by recording on a
scratch session), so this process's first Record is a real first Record.
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import lndf  # noqa: E402, F401  (before numpy: pins the CPU code paths)
import numpy as np  # noqa: E402
import viser  # noqa: E402

from studio import Studio, StudioConfig  # noqa: E402

CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync"]

FIND_POSES = """
import json, sys, tempfile
from pathlib import Path
sys.path.insert(0, {root!r})
import lndf
from studio import Studio, StudioConfig
from tests.test_studio_server import author_valid_demos
scratch = Studio(StudioConfig(session=Path(tempfile.mkdtemp()), task="mug_rack"))
combos = author_valid_demos(scratch, {count})
scratch.close()
print(json.dumps([[g.tolist(), p.tolist()] for g, p in combos]))
"""


def valid_poses(count: int) -> list[tuple[np.ndarray, np.ndarray]]:
    out = subprocess.run([sys.executable, "-c", FIND_POSES.format(root=str(ROOT), count=count)], check=True,
                         capture_output=True, text=True).stdout
    return [(np.asarray(g), np.asarray(p)) for g, p in json.loads(out.strip().splitlines()[-1])]


def wait_for(locator, timeout_s: float = 120.0) -> None:
    locator.first.wait_for(timeout=timeout_s * 1000)


def browser_round_trips(studio: Studio, combos, repeats: int) -> dict[str, list[float]]:
    from playwright.sync_api import sync_playwright

    port = studio.server.get_port()
    out: dict[str, list[float]] = {"ready": [], "test": [], "record": [], "record_first": []}
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=shutil.which("chromium"), headless=True, args=CHROMIUM_ARGS)
        for k in range(repeats):
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            t0 = time.perf_counter()
            page.goto(f"http://127.0.0.1:{port}")
            page.get_by_text("Connected").wait_for(timeout=60_000)
            page.get_by_role("button", name="Test grasp", exact=True).wait_for(timeout=60_000)
            out["ready"].append(time.perf_counter() - t0)
            if k < repeats - 1:
                page.close()
        page.wait_for_timeout(3000)  # let the first scene frames settle, as a user would look before clicking
        notes = page.locator(".mantine-Notification-title")
        for i, (grasp, place) in enumerate(combos):
            studio.set_tcp(grasp)  # where a user's gizmo work would put it
            studio.set_placement(place)
            studio._sync_gizmos()
            page.wait_for_timeout(1500)
            t0 = time.perf_counter()
            page.get_by_role("button", name="Test grasp", exact=True).click()
            wait_for(notes.filter(has_text="Grasp"))
            out["test"].append(time.perf_counter() - t0)
            page.wait_for_timeout(4500)  # the playback
            t0 = time.perf_counter()
            page.get_by_role("button", name="Record", exact=True).click()
            wait_for(notes.filter(has_text=f"Recorded demo_{i:03d}"))
            out["record_first" if i == 0 else "record"].append(time.perf_counter() - t0)
        browser.close()
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    combos = valid_poses(args.repeats + 1)
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    studio = Studio(StudioConfig(session=Path(tempfile.mkdtemp()), task="mug_rack"), server)
    studio.new_object("mug", 1_000_001)
    browser = browser_round_trips(studio, combos[: args.repeats], args.repeats) if shutil.which("chromium") else {}

    grasp, place = combos[-1]
    studio.set_placement(place)
    feedback, tests, records = [], [], []
    rng = np.random.default_rng(0)
    for _ in range(args.repeats * 10):
        T = grasp.copy()
        T[:3, 3] += rng.normal(0, 0.01, 3)
        t0 = time.perf_counter()
        studio.set_tcp(T)
        feedback.append(time.perf_counter() - t0)
    studio.set_tcp(grasp)
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        studio.test_grasp()
        tests.append(time.perf_counter() - t0)
    for k in range(args.repeats):
        beside = place.copy()
        beside[0, 3] += 0.001 * k  # a different demo each time (the same one would only be brought back)
        studio.set_placement(beside)
        t0 = time.perf_counter()
        studio.record()
        records.append(time.perf_counter() - t0)
    rows = [("page ready (browser)", browser.get("ready")),
            ("Test grasp round trip (browser)", browser.get("test")),
            ("first Record of the process, round trip (browser)", browser.get("record_first")),
            ("Record round trip (browser)", browser.get("record")),
            ("gizmo move -> collision feedback (server)", feedback),
            ("Test grasp (server)", tests), ("Record (server, checks included)", records)]
    for name, values in rows:
        if values:
            print(f"{name:52s} median {statistics.median(values) * 1000:8.1f} ms  max {max(values) * 1000:8.1f} ms  "
                  f"(n={len(values)})")
    studio.close()


if __name__ == "__main__":
    main()
