"""Studio latencies as a user sees them in a real browser, and the time to author five valid
demos a task through the page. Feeds docs/studio.md, "Performance".

    .venv/bin/python benchmarks/studio_latency.py --repeats 5
    .venv/bin/python benchmarks/studio_latency.py --authoring

Latencies (headless Debian Chromium): page ready, Test grasp round trip (click -> the outcome's
notification on the page), Record round trip (click -> "Recorded" on the page; the first Record
of the process counted), and on the server alone: gizmo move -> collision feedback, Test grasp,
Record. Medians over repeats. The valid poses come from a child process (the oracle's landmark
grasps, found by recording on a scratch session), so this process's first Record is a real
first Record.

With ``--authoring``: how long authoring five valid demos a task takes through the page alone,
a scripted user who touches nothing but the page's controls. For each task the user types the
first demo's grasp (and placement) into the *Position* and *Roll/pitch/yaw* fields, runs Test
grasp (Test place) and Record; for each further demo types a new seed, Load object, *Suggest
from demos (L-NDF)*, reads the suggestion's notification and Records it when both checks hold,
else tries the next seed. The clock runs from opening the page to the fifth "Recorded"
notification. The first pose is one the oracle found (in a child process), standing in for the
gizmo work a person does once: the figure is the page's and the machine's part of a session,
not a person's thinking time.
"""

from __future__ import annotations

import json
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import lndf  # noqa: F401  (before numpy: pins the CPU code paths)
import numpy as np
import tyro
import viser

from lndf.errors import LndfError
from lndf.tasks import TASK_NAMES, TaskName, get_task
from studio import Studio, StudioConfig
from studio.app import rpy_deg_from_matrix

CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync"]

FIRST_OBJECT_SEED = 1_000_001
"""The object the valid poses are found on."""
FIND_POSES = """
import json, runpy, sys
found = runpy.run_path(sys.argv[1], run_name="studio_latency_child")["find_valid_poses"](sys.argv[2], int(sys.argv[3]))
print(json.dumps([[g.tolist(), None if p is None else p.tolist()] for g, p in found]))
"""
"""The child process: this file run as a module of functions (its ``main`` does not run), calling
``find_valid_poses``; it imports only the installed ``lndf`` and ``studio``."""


@dataclass
class Args:
    """Time the studio in a real browser and on the server, or author five demos a task through the page."""

    repeats: int = 5
    """Repeats of each latency measurement."""
    authoring: bool = False
    """Time authoring --demos valid demos a task through the page instead."""
    tasks: tuple[TaskName, ...] = TASK_NAMES
    """With --authoring: the tasks."""
    demos: int = 5
    """With --authoring: valid demos a task."""
    first_seed: int = 1_000_020
    """With --authoring: the first object seed suggested on."""


def find_valid_poses(task: str, count: int) -> list[tuple[np.ndarray, np.ndarray | None]]:
    """``count`` recordable (grasp, placement) pairs on the task's demo-class object
    ``FIRST_OBJECT_SEED``, found as a user would with the gizmos (the oracle's landmark poses stand
    in for the user's hand): each candidate grasp is tested, then up to four oracle placements,
    and the first pair that records is kept; the next demo uses another grasp."""
    from lndf.demos import grasp_candidates, placement_candidates

    scratch = Studio(StudioConfig(session=Path(tempfile.mkdtemp()), task=task))
    try:
        scratch.new_object(scratch.task.demo_category, FIRST_OBJECT_SEED)
        spec, obj, found = scratch.task, scratch.scene.obj, []
        for T_obj_tcp in grasp_candidates(obj, spec.grasp_kind):
            scratch.set_tcp(scratch.T_world_obj @ T_obj_tcp)
            if not scratch.test_grasp().success:
                continue
            for T_place in placement_candidates(obj, spec.place_kind)[:4] if spec.has_place else [None]:
                if T_place is not None:
                    scratch.set_placement(T_place)
                    if not scratch.test_place().success:
                        continue
                try:
                    scratch.record()
                except LndfError:  # the whole simulated demo failed: not recorded
                    continue
                found.append((scratch.T_world_tcp, T_place))
                break
            if len(found) == count:
                return found
        raise SystemExit(f"{task}: found only {len(found)} of {count} recordable demos")
    finally:
        scratch.close()


def valid_poses(count: int, task: str = "mug_rack") -> list[tuple[np.ndarray, np.ndarray | None]]:
    """``count`` recordable (grasp, placement) pairs, found in a child process (``find_valid_poses``)."""
    out = subprocess.run([sys.executable, "-c", FIND_POSES, str(Path(__file__).resolve()), task, str(count)],
                         check=True, capture_output=True, text=True).stdout
    return [(np.asarray(g), None if p is None else np.asarray(p)) for g, p in json.loads(out.strip().splitlines()[-1])]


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


def _vector_inputs(page, label: str, nth: int):
    """The three inputs of the ``nth`` vector field labelled ``label`` (viser ids only the first)."""
    first_id = page.locator("label", has_text=label).nth(nth).get_attribute("for")
    return page.locator(f"[id='{first_id}']").locator("xpath=ancestor::div[count(.//input)=3][1]//input")


def _type_pose(page, nth: int, T: np.ndarray) -> None:
    """Type a pose into the ``nth`` Position / Roll-pitch-yaw pair (0: gripper, 1: placement)."""
    for label, values in (("Position (m)", T[:3, 3]), ("Roll/pitch/yaw (deg)", rpy_deg_from_matrix(T[:3, :3]))):
        fields = _vector_inputs(page, label, nth)
        for k in range(3):
            fields.nth(k).fill(f"{values[k]:.6f}")
            fields.nth(k).press("Enter")


def author(task_name: str, demos: int, seeds: range) -> dict:
    from playwright.sync_api import sync_playwright

    task = get_task(task_name)
    (grasp, place), = valid_poses(1, task_name)
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    studio = Studio(StudioConfig(session=Path(tempfile.mkdtemp()), task=task_name), server)
    times, tried, refused = [], 0, 0
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=shutil.which("chromium"), headless=True, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": 1280, "height": 900})
            page.set_default_timeout(180_000)
            notes = page.locator(".mantine-Notification-root")

            def click(name: str) -> None:
                page.get_by_role("button", name=name, exact=True).click()

            def wait_note(title: str, refusal_ok: bool = False) -> str | None:
                """The text of the notification titled ``title``; an error notification stops the
                run, or with ``refusal_ok`` gives None (a suggestion Record refused: the full
                simulated demo failed although both checks held)."""
                note = notes.filter(has_text=re.compile(f"{re.escape(title)}|Not done|Internal error")).last
                note.wait_for()
                text = note.inner_text()
                if title in text:
                    return text
                if refusal_ok and text.startswith("Not done"):
                    note.locator("button").first.click()  # closed, as a user would before going on
                    return None
                raise RuntimeError(f"{task_name}: waiting for {title!r}, the page said: {text}")

            t0 = time.perf_counter()
            page.goto(f"http://127.0.0.1:{server.get_port()}")
            page.get_by_role("button", name="Test grasp", exact=True).wait_for()
            seed_field = page.locator(f"[id='{page.locator('label', has_text='Seed').first.get_attribute('for')}']")

            def load(seed: int) -> None:
                seed_field.fill(str(seed))
                seed_field.press("Enter")
                click("Load object")
                page.get_by_text(f"In the scene: {task.demo_category}-{seed}").wait_for()

            load(FIRST_OBJECT_SEED)
            _type_pose(page, 0, grasp)
            click("Test grasp")
            wait_note("Grasp")
            if place is not None:
                _type_pose(page, 1, place)
                click("Test place")
                wait_note("Place")
            click("Record")
            wait_note("Recorded demo_000")
            times.append(time.perf_counter() - t0)
            for seed in seeds:
                if len(times) == demos:
                    break
                tried += 1
                load(seed)
                click("Suggest from demos (E-L-NDF)")
                text = wait_note(f"Suggestion on {task.demo_category}-{seed}")
                if "Grasp holds" not in text or (task.has_place and "Placement holds" not in text):
                    continue
                click("Record")
                if wait_note(f"Recorded demo_{len(times):03d}", refusal_ok=True) is not None:
                    times.append(time.perf_counter() - t0)
                else:
                    refused += 1
            browser.close()
    finally:
        studio.close()
    return {"task": task_name, "demos": len(times), "suggestions": tried, "refused": refused,
            "total_s": times[-1] if times else float("nan"), "first_s": times[0] if times else float("nan")}


def main(args: Args) -> None:
    if args.authoring:
        print("| task | valid demos | suggestions tried | of them refused by Record | first demo | all demos |")
        print("|---|---|---|---|---|---|")
        for task in args.tasks:
            r = author(task, args.demos, range(args.first_seed, args.first_seed + 4 * args.demos))
            print(f"| {r['task']} | {r['demos']} | {r['suggestions']} | {r['refused']} | {r['first_s']:.0f} s | "
                  f"{r['total_s']:.0f} s |", flush=True)
        return
    combos = valid_poses(args.repeats + 1)
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    studio = Studio(StudioConfig(session=Path(tempfile.mkdtemp()), task="mug_rack"), server)
    studio.new_object("mug", FIRST_OBJECT_SEED)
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
    main(tyro.cli(Args))
