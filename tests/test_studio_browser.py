"""The studio in a real browser (Debian Chromium, driven by Playwright): load the page and see
the scene, pick an object, drag the gizmo, Test grasp, Record two demos, delete one, Export —
then check on the server that the dataset exists and lerobot loads it."""

from __future__ import annotations

import os
import shutil
import time
from pathlib import Path

import numpy as np
import pytest
import viser

from lndf.geometry import matrix_from_quat_wxyz
from studio import Studio, StudioConfig
from studio.app import TOOLS_LABEL

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
ARTIFACTS = Path(__file__).resolve().parent.parent / "test-artifacts"

if CHROMIUM is None and not os.environ.get("CI"):
    pytest.skip("Debian chromium is not installed (apt-get install chromium); CI installs it", allow_module_level=True)


def _wait(predicate, timeout_s: float = 30.0, what: str = "condition", studio=None):
    end = time.time() + timeout_s
    while time.time() < end:
        value = predicate()
        if value:
            return value
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}" + (f" (studio status: {studio.status})" if studio else ""))


def _project(client, point_world, box) -> tuple[float, float]:
    """Screen position (page pixels) of a world point for the client's camera."""
    cam = client.camera
    R = matrix_from_quat_wxyz(np.asarray(cam.wxyz))  # OpenCV convention: +z forward, +y down
    p = R.T @ (np.asarray(point_world) - np.asarray(cam.position))
    f = (box["height"] / 2) / np.tan(cam.fov / 2)
    return box["x"] + box["width"] / 2 + f * p[0] / p[2], box["y"] + box["height"] / 2 + f * p[1] / p[2]


@pytest.fixture()
def studio(tmp_path):
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    app = Studio(StudioConfig(session=tmp_path / "session", task="mug_rack"), server)
    yield app
    app.close()


@pytest.fixture()
def page(studio):
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:  # Playwright gives every launch a fresh, empty profile
        browser = pw.chromium.launch(
            executable_path=CHROMIUM, headless=True,
            args=["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync"])
        pg = browser.new_page(viewport={"width": 1280, "height": 800})
        pg.goto(f"http://127.0.0.1:{studio.server.get_port()}")
        yield pg
        browser.close()


def _click(page, label: str) -> None:
    page.get_by_role("button", name=label, exact=True).click()


def _show_tools(page) -> None:
    """Open the panel's on-demand tools (mesh files, handles, export, preview), as a user would."""
    _click(page, TOOLS_LABEL)
    page.get_by_role("button", name="Export LeRobot dataset", exact=True).wait_for(timeout=60_000)


def test_author_and_export_in_the_browser(studio, page):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    t0 = time.time()
    page.get_by_role("button", name="Test grasp", exact=True).wait_for(timeout=60_000)
    client = _wait(lambda: next(iter(studio.server.get_clients().values()), None), what="a connected client")
    ready_s = time.time() - t0
    page.wait_for_timeout(1500)  # let the streamed scene arrive before looking at it

    # Pick an object: a new random instance.
    before = studio.scene.obj.name
    _click(page, "New random instance")
    _wait(lambda: studio.scene.obj.name != before, what="a new object")

    # Drag the gizmo's x arrow: the server must see the TCP move.
    _click(page, "Camera: front")
    page.wait_for_timeout(800)
    box = page.locator("canvas").first.bounding_box()
    T = studio.T_world_tcp
    start = _project(client, T[:3, 3] + 0.09 * T[:3, 0], box)
    end = _project(client, T[:3, 3] + 0.16 * T[:3, 0], box)
    x_before = T[0, 3]
    page.mouse.move(*start)
    page.wait_for_timeout(600)  # software WebGL: let the hover register on the arrow
    page.mouse.down()
    page.wait_for_timeout(200)
    for k in range(1, 13):
        page.mouse.move(start[0] + (end[0] - start[0]) * k / 12, start[1] + (end[1] - start[1]) * k / 12)
        page.wait_for_timeout(80)
    page.mouse.up()
    _wait(lambda: abs(studio.T_world_tcp[0, 3] - x_before) > 0.005, what="the gizmo drag to move the TCP")

    # Test grasp from the page.
    studio.last_grasp = None
    _click(page, "Test grasp")
    _wait(lambda: studio.last_grasp is not None, what="the grasp check")
    page.get_by_text("Grasp", exact=False).first.wait_for()

    # Record two demos: the poses come from the oracle (standing in for a user's gizmo work);
    # the clicks come from the browser.
    from tests.test_studio_server import author_valid_demos

    combos = author_valid_demos(studio, 2)  # two different valid demos, recorded server-side...
    studio.undo()
    studio.undo()  # ...then taken back: the browser records them
    for k, (T_tcp, T_place) in enumerate(combos, start=1):
        studio.set_tcp(T_tcp)
        studio.set_placement(T_place)
        studio._sync_gizmos()
        _click(page, "Record")
        _wait(lambda: len(studio.session.state.demos) == k, what="Record", studio=studio)
    _click(page, "Delete")
    _wait(lambda: len(studio.session.state.demos) == 1, what="Delete", studio=studio)

    _show_tools(page)
    _click(page, "Export LeRobot dataset")
    root = studio.session.root / "export" / "dataset"
    _wait(lambda: (root / "meta" / "info.json").is_file(), timeout_s=120, what="the exported dataset", studio=studio)
    dataset = LeRobotDataset("local/lndf-demos", root=root)
    assert dataset.num_episodes == len(studio.session.state.demos)

    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "studio.png"))
    print(f"page ready in {ready_s:.1f} s; screenshot in {ARTIFACTS / 'studio.png'}")


def test_author_on_an_uploaded_mesh_and_on_a_handle_attached_in_the_page(tmp_path):
    """Upload the corpus's open-bottomed textured cup through the page's file chooser, Record and
    Export from the page; then attach a handle to a bowl from the page and do the same. The
    exported dataset gives back both simulated meshes, vertex for vertex."""
    from playwright.sync_api import sync_playwright

    from lndf.dataset import load_demos
    from tests.mesh_corpus import open_bottom_cup
    from tests.test_studio_server import author_demos_on_current_object

    cup, _ = open_bottom_cup(tmp_path)
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    app = Studio(StudioConfig(session=tmp_path / "session", task="bowl_shelf"), server)
    simulated = {}
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, headless=True,
                                         args=["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run"])
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            page.set_default_timeout(120_000)  # software WebGL on a loaded 2-core machine is slow to settle
            page.goto(f"http://127.0.0.1:{server.get_port()}")
            page.get_by_role("button", name=TOOLS_LABEL, exact=True).wait_for(timeout=60_000)
            _wait(lambda: next(iter(server.get_clients().values()), None), what="a connected client")
            _show_tools(page)
            with page.expect_file_chooser() as chooser:
                _click(page, "Upload mesh")
            chooser.value.set_files(str(cup))
            _wait(lambda: "loaded open_bottom_cup" in app.status, timeout_s=180, what="the upload", studio=app)
            assert "MeshFix" in app.status and "round about z" in app.status, app.status

            for expected_name, attach in (("open_bottom_cup", False), ("bowl-1000002-h", True)):
                if attach:
                    app.new_object("bowl", 1_000_002)
                    _click(page, "Attach handle")
                    _wait(lambda: f"loaded {expected_name}" in app.status, timeout_s=120, what="the handle", studio=app)
                top = float(app.scene.obj.mesh.bounds[1, 2])
                (combo,) = author_demos_on_current_object(app, 1, {"rim": {"centre": [0.0, 0.0, top]}})
                app.undo()  # recorded server-side to find a valid pose; the browser records it
                n = len(app.session.state.demos)
                app.set_tcp(combo[0])
                app.set_placement(combo[1])
                app._sync_gizmos()
                _click(page, "Record")
                _wait(lambda: len(app.session.state.demos) == n + 1, what="Record", studio=app)
                simulated[app.current_object.object_id] = app.scene.obj.mesh.copy()

            _click(page, "Export LeRobot dataset")
            root = app.session.root / "export" / "dataset"
            _wait(lambda: "exported" in app.status, timeout_s=120, what="the export", studio=app)
            browser.close()
    finally:
        app.close()
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    assert LeRobotDataset("local/lndf-demos", root=root).num_episodes == 2
    demos = load_demos(root)
    assert sorted(d.object.object_id for d in demos) == sorted(simulated)
    for demo in demos:
        rebuilt = demo.object.mesh()
        rebuilt.apply_scale(demo.object.scale)
        assert np.array_equal(rebuilt.vertices, simulated[demo.object.object_id].vertices)


def test_guidance_typed_pose_notifications_panel_and_an_oversize_upload_in_the_page(tmp_path, monkeypatch):
    """The page says what the task asks; a typed TCP position moves the gripper on the server;
    Test grasp's outcome is a notification that a pose change clears; the Object panel shows
    the object a transfer (or any load) put in the scene; an upload over the limit is refused
    when it starts (the limit is lowered to 1 MB here so the file stays small)."""
    from playwright.sync_api import sync_playwright

    import studio.app as app_module

    monkeypatch.setattr(app_module, "MAX_UPLOAD_BYTES", 2**20)
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    app = Studio(StudioConfig(session=tmp_path / "session", task="mug_rack"), server)
    big = tmp_path / "big_scan.stl"
    with open(big, "wb") as f:
        f.truncate(3 * 2**20)
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, headless=True,
                                         args=["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                                               "--disable-background-networking", "--disable-component-update",
                                               "--disable-sync"])
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            page.set_default_timeout(120_000)  # software WebGL on a loaded 2-core machine is slow to settle
            page.goto(f"http://127.0.0.1:{server.get_port()}")
            page.get_by_role("button", name="Test grasp", exact=True).wait_for()
            page.get_by_text("Task mug_rack:").wait_for()
            page.get_by_text("hangs on the rack peg").wait_for()

            x_field = page.locator(f"[id='{page.locator('label', has_text='Position (m)').first.get_attribute('for')}']")
            x_field.fill("0.031")
            x_field.press("Enter")
            _wait(lambda: abs(app.T_world_tcp[0, 3] - 0.031) < 1e-9, timeout_s=60, what="the typed x", studio=app)

            notes = page.locator(".mantine-Notification-title")
            _click(page, "Test grasp")
            notes.filter(has_text="Grasp").first.wait_for()
            x_field.fill("0.032")
            x_field.press("Enter")
            notes.filter(has_text="Grasp").first.wait_for(state="detached")
            assert abs(app.T_world_tcp[0, 3] - 0.032) < 1e-9

            app.new_object("bottle", 1_000_003)  # what a transfer preview does to the scene
            page.get_by_text("In the scene: bottle-1000003").wait_for()
            assert page.locator(f"[id='{page.locator('label', has_text='Seed').first.get_attribute('for')}']"
                                ).input_value() == "1000003"

            _show_tools(page)
            with page.expect_file_chooser() as chooser:
                _click(page, "Upload mesh")
            t0 = time.time()
            chooser.value.set_files(str(big))
            notes.filter(has_text="Upload refused").first.wait_for()
            refused_s = time.time() - t0
            assert "upload limit" in app.status and "big_scan.stl" in app.status
            assert not (app.session.root / "uploads").exists() or not any((app.session.root / "uploads").iterdir())
            print(f"oversize upload refused {refused_s:.1f} s after the file was chosen")
            browser.close()
    finally:
        app.close()


def _client_poses(page, names: list[str]) -> list:
    """Local pose (w, x, y, z, px, py, pz) of each named scene node as the page's three.js holds it."""
    return page.evaluate("""(names) => names.map((n) => {
        const o = window.__viserMutable && window.__viserMutable.nodeRefFromName[n];
        return o ? [o.quaternion.w, o.quaternion.x, o.quaternion.y, o.quaternion.z,
                    o.position.x, o.position.y, o.position.z] : null; })""", names)


def test_bug_an_object_loaded_during_a_playback_is_drawn_where_the_model_says(studio, page):
    """After Load object (mug -> bottle) the bottle was drawn tilted about 10 deg (and lifted)
    until a page reload: a playback frame of the old scene (the grasp check's lift and shake)
    still in flight reached the new scene's node of the same name, and the new node never
    re-sent its pose, which equals viser's default. Here that late frame (the object tilted by
    10 deg and lifted by 5 cm) is sent right after each load, as the race sent it in about 1 load
    in 5 during a playback; the page's own scene must show the new object's body and meshes where
    the model puts them."""
    page.get_by_role("button", name="Test grasp", exact=True).wait_for(timeout=60_000)
    page.wait_for_timeout(1500)

    def page_matches_model() -> bool:
        m, d, view = studio.scene.model, studio.scene.data, studio.view
        body = studio.scene.object_body
        geoms = [g for g in view.geom_nodes if m.geom_bodyid[g] == body]
        expected = [np.r_[d.xquat[body], d.xpos[body]]] + [np.r_[m.geom_quat[g], m.geom_pos[g]] for g in geoms]
        poses = _client_poses(page, [view.body_frames[body]._impl.name] + [view.geom_nodes[g]._impl.name for g in geoms])
        return all(p is not None and (np.abs(np.asarray(p) - e).max() < 1e-4 or np.abs(np.r_[-np.asarray(p[:4]), p[4:]] - e).max() < 1e-4)
                   for p, e in zip(poses, expected))

    import mujoco

    for category, seed in (("bottle", 1_000_003), ("mug", 1_000_001)):
        old_view, old_scene = studio.view, studio.scene
        late = mujoco.MjData(old_scene.model)  # the playback's frame: the object lifted 5 cm and tilted 10 deg
        late.qpos[:] = old_scene.data.qpos
        adr = old_scene.model.jnt_qposadr[old_scene.model.body_jntadr[old_scene.object_body]]
        late.qpos[adr + 2] += 0.05
        late.qpos[adr + 3:adr + 7] = [np.cos(np.radians(5.0)), np.sin(np.radians(5.0)), 0.0, 0.0]
        mujoco.mj_kinematics(old_scene.model, late)
        studio.new_object(category, seed)  # what Load object does
        old_view.update(late)  # the frame that was in flight when the scene was swapped
        _wait(page_matches_model, timeout_s=60, what=f"the {category} drawn where the model says", studio=studio)
        page.wait_for_timeout(1500)  # the late frame has landed by now
        assert page_matches_model(), f"the {category} is drawn with the old scene's pose"
