"""The studio without a browser: actions, handles, session save/restore, path confinement,
upload limits."""

from __future__ import annotations

import threading

import numpy as np
import pytest
import trimesh
import viser

from lndf.errors import LndfError
from lndf.geometry import make_T
from studio import Studio, StudioConfig
from studio._session import MAX_UPLOAD_BYTES, SessionError
from studio.app import TOOLS_LABEL
from tests.mesh_corpus import use_coarse_coacd


@pytest.fixture()
def server():
    srv = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield srv
    srv.stop()


def author_valid_demos(studio: Studio, count: int = 1) -> list[tuple[np.ndarray, np.ndarray]]:
    """Set grasps and placements as a user would with the gizmos (the oracle's landmark poses
    stand in for the user's hand), testing and adjusting until ``count`` different demos are
    recorded. Returns their (T_world_tcp, T_world_obj_place)."""
    studio.new_object(studio.task.demo_category, 1_000_001)
    return author_demos_on_current_object(studio, count)


def author_demos_on_current_object(studio: Studio, count: int = 1, landmarks: dict | None = None
                                   ) -> list[tuple[np.ndarray, np.ndarray]]:
    """As ``author_valid_demos``, on the object in the scene; ``landmarks`` (rim height, neck)
    stand in for where the user's eye puts the gripper on an object without any."""
    import dataclasses

    from lndf.demos._oracle import grasp_candidates, placement_candidates

    task = studio.task
    obj = studio.scene.obj if landmarks is None else dataclasses.replace(studio.scene.obj, landmarks=landmarks)
    found = []
    for T_obj_tcp in grasp_candidates(obj, task.grasp_kind):
        studio.set_tcp(studio.T_world_obj @ T_obj_tcp)
        if not studio.test_grasp().success:
            continue
        places = placement_candidates(obj, task.place_kind)[:4] if task.has_place else [None]
        for T_place in places:
            if T_place is not None:
                studio.set_placement(T_place)
                if not studio.test_place().success:
                    continue
            try:
                studio.record()
            except LndfError as exc:
                assert "not recorded" in str(exc)
                continue
            found.append((studio.T_world_tcp, T_place))
            if len(found) == count:
                return found
            break  # the next demo uses another grasp
    raise AssertionError(f"found only {len(found)} recordable demos")


def test_grasp_feedback_record_delete_undo_and_restore(tmp_path, server):
    studio = Studio(StudioConfig(session=tmp_path, task="mug_rack"), server)
    assert studio.view is not None and studio.scene.obj.name.startswith("mug-")

    # Live collision feedback: a gripper pushed into the mug turns red.
    inside = make_T(np.diag([1.0, -1.0, -1.0]), studio.T_world_obj[:3, 3] + [0, 0, 0.03])
    assert studio.set_tcp(inside) > 0.001
    node_colors = {tuple(studio.view.geom_nodes[g].color) for g in studio.view.geom_nodes
                   if studio.scene.model.geom_bodyid[g] == studio.scene.hand_body}
    assert node_colors == {(230, 40, 40)}

    far = make_T(np.diag([1.0, -1.0, -1.0]), [0.0, -0.3, 0.3])
    studio.set_tcp(far)
    assert studio.test_grasp().success is False

    _, (grasp, _) = author_valid_demos(studio, 2)  # the gripper stays at the last one
    first, second = studio.session.state.demos
    with pytest.raises(SessionError, match=f"identical to {second.demo_id}"):
        studio.record()
    studio.delete_demo(first.demo_id)
    assert [d.demo_id for d in studio.session.state.demos] == [second.demo_id]
    assert studio.undo() == f"delete {first.demo_id}"
    assert len(studio.session.state.demos) == 2
    demo = studio.session.load_demo(second.demo_id)
    assert demo.task == "mug_rack" and demo.trajectory.success and len(demo.cloud_world) > 500
    studio.close()

    restored = Studio(StudioConfig(session=tmp_path, task="mug_rack"))
    assert len(restored.session.state.demos) == 2
    assert np.allclose(restored.T_world_tcp, grasp)
    restored.close()


def test_slide_snap_and_align_helpers(tmp_path):
    studio = Studio(StudioConfig(session=tmp_path, task="handle_grasp"))
    start = make_T(np.diag([1.0, -1.0, -1.0]), studio.T_world_obj[:3, 3] + [0.0, 0.0, 0.2])
    studio.set_tcp(start)
    moved = studio.slide_to_contact()
    assert 0.0 < moved < 0.15
    assert studio.penetration_m <= 0.001
    studio.snap_roll()
    assert abs(np.dot(studio.T_world_tcp[:3, 2], studio.T_world_tcp[:3, 1])) < 1e-9
    top = float(studio.scene.obj.mesh.bounds[1, 2])
    hit = studio.align_to_surface([0.0, -0.5, top / 2], [0.0, 1.0, 0.0])
    assert hit and studio.T_world_tcp[:3, 2] == pytest.approx([0, 1, 0], abs=0.1)
    assert not studio.align_to_surface([0.0, -0.5, 2.0], [0.0, 1.0, 0.0])
    studio.close()


def test_paths_are_confined_and_uploads_checked(tmp_path):
    studio = Studio(StudioConfig(session=tmp_path / "s", task="bottle_shelf"))
    with pytest.raises(SessionError, match="outside the session"):
        studio.load_mesh(str(tmp_path / "elsewhere.stl"))
    with pytest.raises(SessionError, match="outside the session"):
        studio.load_mesh("../../etc/passwd")
    with pytest.raises(SessionError, match="upload limit"):
        studio.upload_mesh("huge.stl", b"0" * (MAX_UPLOAD_BYTES + 1))
    with pytest.raises(SessionError, match="not a mesh file"):
        studio.upload_mesh("notes.exe", b"MZ...")
    with pytest.raises(SessionError, match="evil.obj"):
        studio.upload_mesh("evil.obj", b"this is not an obj")
    can = trimesh.creation.cylinder(radius=0.03, height=0.12, sections=24)
    message = studio.upload_mesh("../../my can.stl", can.export(file_type="stl"))
    assert "loaded" in message
    assert (tmp_path / "s" / "uploads" / "my_can.stl").is_file()
    assert not list((tmp_path / "s" / "uploads").glob(".upload*")), "no temp files left"
    long_name = "scan_" + "x" * 295 + ".stl"  # over the file system's 255-byte limit
    assert "loaded" in studio.upload_mesh(long_name, can.export(file_type="stl"))
    (stored,) = [p for p in (tmp_path / "s" / "uploads").iterdir() if p.name.startswith("scan_")]
    assert stored.name == long_name[:100] + ".stl"
    assert not list((tmp_path / "s" / "uploads").glob(".upload*")), "no temp files left"
    with pytest.raises(LndfError):
        studio.new_object("teapot", 3)
    studio.close()


@pytest.mark.parametrize("task", ["bowl_shelf", "bottle_shelf", "handle_grasp"])
def test_demos_can_be_authored_and_exported_for_every_task(tmp_path, task):
    from lndf.dataset import load_demos

    studio = Studio(StudioConfig(session=tmp_path, task=task))
    author_valid_demos(studio, 2)
    out = studio.export("ds")
    demos = load_demos(out)
    assert len(demos) == 2 and all(d.task == task and d.trajectory.success for d in demos)
    studio.close()


def test_transfer_preview_moves_gripper_and_placement_to_the_prediction(tmp_path, quick_studio_geom, server):
    """Transfer the session's demos to a new object and test the prediction in physics (with the
    Geom baseline and fewer RANSAC iterations, to keep it quick). It reports its stages, and the
    Object panel shows the new object (it once kept showing the old one, and a Record went into
    the session on an object other than the one on screen)."""
    studio = Studio(StudioConfig(session=tmp_path, task="bottle_shelf"), server)
    author_valid_demos(studio, 2)
    before = studio.T_world_tcp
    stages = []
    out = studio.transfer_preview("bottle_handle", 1_000_123, method="geom", progress=lambda f, what: stages.append(f))
    assert studio.scene.obj.name == "bottle_handle-1000123"
    assert stages == sorted(stages) and len(stages) >= 5 and stages[-1] == 1.0
    g = studio._gui
    assert (g["category"].value, g["seed"].value) == ("bottle_handle", 1_000_123)
    assert "bottle_handle-1000123" in g["object_name"].content
    assert not np.allclose(studio.T_world_tcp, before), "the gripper moved to the predicted grasp"
    assert out["grasp"].reason and out["place"].reason
    assert np.isfinite(out["grasp_energy"]) and out["seconds"] > 0
    studio._gui_load_object()  # what the panel shows is what Load object (and so Record) uses
    assert studio.current_object.object_id == "bottle_handle-1000123"
    studio.close()


def _assert_same_object_back(studio: Studio, dataset) -> list:
    """The exported dataset rebuilds the simulated object: bit-identical from its recipe, and
    (to the OBJ's precision) from the mesh the dataset ships."""
    from lndf.dataset import load_demos

    demos = load_demos(dataset)
    simulated = studio.scene.obj.mesh
    for demo in demos:
        ref = demo.object
        assert ref.shipped_mesh is not None and ref == studio.current_object.with_shipped_mesh(ref.shipped_mesh)
        rebuilt = ref.mesh()
        rebuilt.apply_scale(ref.scale)
        assert np.array_equal(rebuilt.vertices, simulated.vertices) and np.array_equal(rebuilt.faces, simulated.faces)
        shipped = trimesh.load(dataset / ref.shipped_mesh, force="mesh", process=False)
        assert np.abs(shipped.vertices * ref.scale - simulated.vertices).max() < 1e-6
    return demos


def test_a_demo_on_an_uploaded_open_textured_cup_records_exports_and_loads_back(tmp_path, quick_studio_geom):
    """The corpus's open-bottomed cup, split along UV seams (an upload that used to be refused):
    closed on import, Test grasp, Test place, Record, Export; ``load_demos`` gives back the same
    object, and after the upload is gone the dataset's shipped mesh stands in for it; the demo
    transfers to a new bowl (Geom, fewer RANSAC iterations)."""
    from lndf.dataset import load_demos
    from tests.mesh_corpus import open_bottom_cup

    cup, _ = open_bottom_cup(tmp_path)
    studio = Studio(StudioConfig(session=tmp_path / "session", task="bowl_shelf"))
    message = studio.upload_mesh(cup.name, cup.read_bytes())
    assert "up z: round about z" in message and "MeshFix" in message, message
    top = float(studio.scene.obj.mesh.bounds[1, 2])
    author_demos_on_current_object(studio, 1, {"rim": {"centre": [0.0, 0.0, top]}})
    out = studio.export("ds")
    demos = _assert_same_object_back(studio, out)
    assert demos[0].object_ref["kind"] == "mesh" and demos[0].trajectory.success
    (tmp_path / "session" / "uploads" / cup.name).unlink()
    ref = load_demos(out)[0].object
    with pytest.raises(LndfError, match="not there any more"):
        ref.mesh()
    assert np.abs(ref.mesh(dataset_dir=out).vertices - studio.scene.obj.mesh.vertices).max() < 1e-6
    preview = studio.transfer_preview("bowl", 1_000_050, method="geom")
    assert studio.scene.obj.name == "bowl-1000050" and np.isfinite(preview["grasp_energy"])
    assert preview["grasp"].reason and preview["place"].reason
    studio.close()


@pytest.mark.parametrize("fixture, task", [("cm_y_up_mug", "bowl_shelf"), ("two_part_bottle", "bottle_shelf"),
                                           ("duplicate_and_degenerate_faces", "bowl_shelf"),
                                           ("scan_with_holes", "bowl_shelf")])
def test_the_meshes_users_bring_go_from_upload_to_a_transferred_suggestion(tmp_path, monkeypatch, quick_studio_geom,
                                                                           fixture, task):
    """The rest of the corpus as uploads (a cm, Y-up scanned mug; a bottle and its cap as two
    glTF parts; a mm PLY with duplicate and degenerate faces; a scan with holes and stray
    triangles): imported standing, Test grasp, Test place, Record, Export, ``load_demos`` gives
    back the simulated mesh, and the demo transfers back onto the object (Suggest; Geom with
    fewer RANSAC iterations, coacd coarser: the physics still runs on real hulls)."""
    from lndf.objects._families import make_object
    from tests.mesh_corpus import CORPUS

    # Fine enough for the bottle's neck under its cap (at threshold 0.2 its hull traps the fingers).
    use_coarse_coacd(monkeypatch, threshold=0.08, mcts_iterations=40, mcts_nodes=10, resolution=1000)

    path, facts = CORPUS[fixture](tmp_path)
    studio = Studio(StudioConfig(session=tmp_path / "session", task=task))
    message = studio.upload_mesh(path.name, path.read_bytes())
    assert f"up {facts['up']}" in message, message
    mesh = studio.scene.obj.mesh
    assert abs(float(mesh.extents[2]) - facts["height_m"]) < 0.01, "imported standing, in metres"
    bottom, top = float(mesh.bounds[0, 2]), float(mesh.bounds[1, 2])
    if "neck" in facts:  # the neck's height above the bottom, as the bottle was made
        made = make_object("bottle", 1_000_007).mesh
        z = bottom + facts["neck"]["centre"][2] - float(made.bounds[0, 2])
        landmarks = {"neck": {"centre": [0.0, 0.0, z], "radius": facts["neck"]["radius"]}}
    else:
        landmarks = {"rim": {"centre": [0.0, 0.0, top]}}
    author_demos_on_current_object(studio, 1, landmarks)
    (demo,) = _assert_same_object_back(studio, studio.export("ds"))
    assert demo.object_ref["kind"] == "mesh" and demo.trajectory.success
    out = studio.suggest(method="geom")
    assert out["demos"] == "the session's 1 demo" and np.isfinite(out["grasp_energy"])
    assert out["grasp"].reason and out["place"].reason
    studio.close()


def test_a_demo_on_an_object_with_a_handle_attached_in_the_page_records_exports_and_loads_back(tmp_path):
    studio = Studio(StudioConfig(session=tmp_path, task="bowl_shelf"))
    studio.new_object("bowl", 1_000_002)
    studio.attach_handle(shape="round", height_frac=0.5, azimuth_deg=0.0)
    assert studio.current_object.kind == "procedural" and studio.scene.obj.name == "bowl-1000002-h"
    top = float(studio.scene.obj.mesh.bounds[1, 2])
    author_demos_on_current_object(studio, 1, {"rim": {"centre": [0.0, 0.0, top]}})
    (demo,) = _assert_same_object_back(studio, studio.export("ds"))
    assert demo.object_ref["handle"]["shape"] == "round"
    studio.close()


def test_bad_geometry_and_poses_are_messages_not_internal_errors(tmp_path):
    studio = Studio(StudioConfig(session=tmp_path, task="bowl_shelf"))
    sheet = trimesh.creation.box([0.1, 0.1, 0.02])
    sheet.update_faces(sheet.face_normals[:, 2] > 0.99)
    studio._report(studio.upload_mesh, "sheet.stl", sheet.export(file_type="stl"))
    assert studio.status.startswith("**Error:**") and "flat sheet" in studio.status
    studio._report(studio.set_tcp, np.full((4, 4), np.nan))
    assert studio.status.startswith("**Error:**") and "T_world_tcp" in studio.status
    studio._report(studio.set_placement, np.eye(3))
    assert studio.status.startswith("**Error:**") and "4x4" in studio.status
    studio.close()


def test_export_refuses_folder_names_that_would_overwrite_the_session(tmp_path):
    """'..' once replaced the whole session with the dataset; '' or '.' overwrote all exports;
    '../demos' corrupted the demo store. Every such name is refused before anything is written."""
    studio = Studio(StudioConfig(session=tmp_path / "s", task="bottle_shelf", export_video=False))
    author_valid_demos(studio, 1)
    before = sorted(p.relative_to(tmp_path) for p in (tmp_path / "s").rglob("*"))
    for name in ("..", "", ".", "../demos", "a/b", "/tmp/x", "x" * 300, "-rf", "name with spaces"):
        with pytest.raises(SessionError, match="dataset folder"):
            studio.export(name)
        with pytest.raises(SessionError, match="dataset folder"):
            studio.push("me/demos", name)
    assert sorted(p.relative_to(tmp_path) for p in (tmp_path / "s").rglob("*")) == before
    assert (studio.export("mug_demos.v2") / "meta" / "info.json").is_file()
    studio.close()


def test_record_refuses_poses_whose_checks_fail_even_untested(tmp_path):
    """Record once stored a grasp whose check said gripper_in_table, a placement in penetration,
    and demos with no Test run at all. It now runs the checks itself and refuses failures."""
    studio = Studio(StudioConfig(session=tmp_path / "s", task="bottle_shelf", export_video=False))
    (T_tcp, T_place), = author_valid_demos(studio, 1)
    into_table = make_T(np.diag([1.0, -1.0, -1.0]), [0.25, 0.0, 0.004])  # top-down, pads in the table, untested
    studio.set_tcp(into_table)
    with pytest.raises(LndfError, match="not recorded: the grasp check"):
        studio.record()
    studio.set_tcp(T_tcp)
    sunk = T_place.copy()
    sunk[2, 3] -= 0.03  # 3 cm into the shelf plate, untested
    studio.set_placement(sunk)
    with pytest.raises(LndfError, match="place check: start_in_penetration"):
        studio.record()
    assert len(studio.session.state.demos) == 1
    beside = T_place.copy()
    beside[0, 3] += 0.002  # 2 mm along the plate, untested: Record runs the checks, and they pass
    studio.set_placement(beside)
    studio.record()
    assert len(studio.session.state.demos) == 2
    studio.close()


def test_a_port_in_use_is_refused_not_silently_moved(tmp_path):
    import socket

    from studio.app import serve

    with socket.socket() as holder:
        holder.bind(("127.0.0.1", 0))
        holder.listen()
        port = holder.getsockname()[1]
        with pytest.raises(LndfError, match=f"port {port} .* in use"):
            serve(StudioConfig(port=port, session=tmp_path / "s", task="mug_rack"))
    with pytest.raises(LndfError, match="unknown task"):
        serve(StudioConfig(port=port, session=tmp_path / "s", task="teapot"))
    assert not (tmp_path / "s").exists(), "nothing is written for a refused start"


def test_bug_a_second_studio_on_a_locked_session_refuses_in_one_line(tmp_path, server):
    """Two studios on one session both named a demo demo_002 and one episode was orphaned
    (issue 24, defect 3): the second studio is refused before it serves a page."""
    import socket

    from studio.app import serve
    from studio._session import SessionLocked

    first = Studio(StudioConfig(session=tmp_path, task="bottle_shelf"), server)
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    with pytest.raises(SessionLocked) as refused:
        serve(StudioConfig(port=port, session=tmp_path, task="bottle_shelf"))
    assert "\n" not in str(refused.value) and str(tmp_path) in str(refused.value) and "another studio" in str(refused.value)
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", port))  # the refused studio's server was stopped: the port is free again
    first.close()
    second = Studio(StudioConfig(session=tmp_path, task="bottle_shelf"))
    second.close()


def test_bug_an_oversize_upload_is_refused_when_it_starts_not_after_the_transfer(tmp_path, server):
    """A 63 MB upload was refused only after the whole 94 s transfer. The size comes first (in
    viser's start message): the transfer is dropped then, its parts are thrown away as they
    arrive, and nothing is written."""
    import asyncio

    from viser import _messages

    studio = Studio(StudioConfig(session=tmp_path, task="bottle_shelf"), server)
    studio.show_tools()
    (upload,) = [h for h in server.gui._gui_input_handle_from_uuid.values() if getattr(h, "label", "") == "Upload mesh"]
    websock = server._websock_server
    size = MAX_UPLOAD_BYTES + 13 * 2**20
    start = _messages.FileTransferStartUpload(source_component_uuid=upload._impl.uuid, transfer_uuid="t1",
                                              filename="scan.stl", mime_type="", part_count=size // 2**19 + 1,
                                              size_bytes=size)
    part = _messages.FileTransferPart(source_component_uuid=upload._impl.uuid, transfer_uuid="t1", part_index=0,
                                      content=b"0" * 2**19)
    for message in (start, part):
        asyncio.run_coroutine_threadsafe(websock._handle_incoming_message(-1, message), server._event_loop).result(5)
    assert "upload limit" in studio.status and "scan.stl" in studio.status and "before the transfer" in studio.status
    assert server.gui._current_file_upload_states == {}, "nothing of the transfer is kept"
    assert not (tmp_path / "uploads").exists()
    small = _messages.FileTransferStartUpload(source_component_uuid=upload._impl.uuid, transfer_uuid="t2",
                                              filename="can.stl", mime_type="", part_count=1, size_bytes=1000)
    asyncio.run_coroutine_threadsafe(websock._handle_incoming_message(-1, small), server._event_loop).result(5)
    assert "t2" in server.gui._current_file_upload_states, "a file within the limit goes through as before"
    studio.close()


def test_bug_a_reloaded_object_is_drawn_with_fresh_scene_nodes(tmp_path, server):
    """After Load object (mug -> bottle) the bottle was drawn tilted about 10 deg until a page
    reload: the new view reused the old one's node names, so a playback frame of the old scene
    still in flight landed on the new nodes, which never re-sent their own pose (viser sends no
    pose equal to a handle's default). Each view now has a root of its own (the page-level
    check is in test_studio_browser.py)."""
    studio = Studio(StudioConfig(session=tmp_path, task="mug_rack"), server)
    old = {h._impl.name for h in studio.view.geom_nodes.values()} | {h._impl.name for h in studio.view.body_frames.values()}
    studio.new_object("bottle", 1_000_003)
    new = {h._impl.name for h in studio.view.geom_nodes.values()} | {h._impl.name for h in studio.view.body_frames.values()}
    assert new and not (old & new)
    assert not any(name in server.scene._handle_from_node_name for name in old), "the old view is gone"
    studio.close()


def test_bug_snap_roll_on_a_sideways_approach_keeps_the_closing_axis_level(tmp_path):
    """Snap roll on a sideways approach turned the closing axis vertical (palm 49 mm into the
    table): from the side the radial direction is nearly the approach, and what is left of it
    points up. From the side the fingers now close level, across the approach."""
    studio = Studio(StudioConfig(session=tmp_path, task="bottle_shelf"))
    centre = studio.T_world_obj[:3, 3] + [0.0, 0.0, 0.6 * float(studio.scene.obj.mesh.bounds[1, 2])]
    for tilt_deg, offset in ((0.0, 0.0), (5.0, 0.01), (-20.0, -0.02), (40.0, 0.0)):
        t = np.radians(tilt_deg)
        z = np.array([0.0, np.cos(t), -np.sin(t)])  # towards +y, tilted down by tilt_deg
        y0 = np.array([0.3, 0.2, 0.9])  # a closing axis that starts nearly vertical
        y0 -= np.dot(y0, z) * z
        y0 /= np.linalg.norm(y0)
        T = make_T(np.column_stack([np.cross(y0, z), y0, z]), centre - 0.12 * z + [offset, 0.0, 0.0])
        studio.set_tcp(T)
        studio.snap_roll()
        R = studio.T_world_tcp[:3, :3]
        assert np.allclose(R[:, 2], z) and np.allclose(R.T @ R, np.eye(3), atol=1e-9)
        assert abs(R[2, 1]) < 1e-9, f"closing axis {R[:, 1]} at {tilt_deg} deg is not level"
    top_down = make_T(np.diag([1.0, -1.0, -1.0]), centre + [0.02, 0.0, 0.1])
    studio.set_tcp(top_down)
    studio.snap_roll()
    assert abs(abs(studio.T_world_tcp[0, 1]) - 1.0) < 1e-9, "from above it still closes radially, across the wall"
    studio.close()


def test_the_less_frequent_tools_are_added_once_on_demand(tmp_path, server):
    """The first screen holds what every demo needs (the page is ready sooner); mesh files,
    handles, export and the preview are one click away, built once even when two tabs ask."""
    studio = Studio(StudioConfig(session=tmp_path, task="mug_rack"), server)

    def labels() -> list[str]:
        return [getattr(h, "label", "") for h in server.gui._gui_input_handle_from_uuid.values()]

    assert TOOLS_LABEL in labels() and "Upload mesh" not in labels() and "Export LeRobot dataset" not in labels()
    tabs = [threading.Thread(target=studio.show_tools) for _ in range(2)]
    for t in tabs:
        t.start()
    for t in tabs:
        t.join()
    assert TOOLS_LABEL not in labels()
    assert [labels().count(x) for x in ("Upload mesh", "Attach handle", "Export LeRobot dataset",
                                        "Transfer demos (E-L-NDF)")] == [1, 1, 1, 1]
    studio.show_tools()
    assert labels().count("Upload mesh") == 1
    studio.close()

