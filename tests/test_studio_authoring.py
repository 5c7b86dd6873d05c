"""Authoring in the studio without a browser: numeric pose entry, undo/redo of moves, reset
placement, the placement ghost's collision colour, outcomes as notifications cleared by a pose
change, task guidance and each task's first object, check outcomes in words (issue 24)."""

from __future__ import annotations

import numpy as np
import pytest
import viser

import studio.app as app
from lndf.geometry import make_T
from lndf.sim._checks import GraspResult, PlaceResult, describe_outcome
from lndf.tasks import TASK_NAMES, get_task
from studio import Studio, StudioConfig
from studio._session import Session


@pytest.fixture()
def server():
    srv = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield srv
    srv.stop()


class FakeTab:
    """Stands in for a browser tab's ClientHandle: records its notifications."""

    def __init__(self):
        self.notes = []

    def add_notification(self, title, body, **kwargs):
        tab = self

        class Note:
            def __init__(self):
                self.title, self.body, self.color, self.removed = title, body, kwargs.get("color"), False

            def remove(self):
                self.removed = True

        note = Note()
        tab.notes.append(note)
        return note

    def shown(self):
        return [n for n in self.notes if not n.removed]


def test_numeric_entry_undo_redo_and_reset_placement(tmp_path, server, monkeypatch):
    studio = Studio(StudioConfig(session=tmp_path, task="bottle_shelf"), server)
    g = studio._gui
    start_tcp, start_place = studio.T_world_tcp, studio.T_world_obj_place

    g["tcp_xyz"].value = (0.01, -0.02, 0.3)  # typed into the page's fields
    g["tcp_rpy"].value = (180.0, 0.0, 30.0)
    T = studio.T_world_tcp
    assert np.allclose(T[:3, 3], [0.01, -0.02, 0.3])
    assert np.allclose(T[:3, :3], app.matrix_from_rpy_deg([180.0, 0.0, 30.0]))
    assert np.allclose(g["tcp_gizmo"].position, [0.01, -0.02, 0.3]), "the gizmo follows the numbers"
    assert np.allclose(app.rpy_deg_from_matrix(T[:3, :3]) % 360, np.array([180.0, 0.0, 30.0]) % 360)

    # The two field edits came within MOVE_MERGE_S of each other: one move, as a drag is.
    assert studio.undo_move() == "gripper" and np.allclose(studio.T_world_tcp, start_tcp)
    assert np.allclose(g["tcp_xyz"].value, np.round(start_tcp[:3, 3], 4)), "the fields follow an undo"
    assert studio.redo_move() == "gripper" and np.allclose(studio.T_world_tcp, T)
    assert studio.redo_move() is None

    monkeypatch.setattr(app, "MOVE_MERGE_S", 0.0)  # separate moves from here on
    g["place_xyz"].value = tuple(start_place[:3, 3] + [0.0, 0.03, 0.0])
    moved = studio.T_world_obj_place
    studio.set_tcp(start_tcp)
    assert studio.undo_move() == "gripper" and np.allclose(studio.T_world_tcp, T)
    assert studio.undo_move() == "placement" and np.allclose(studio.T_world_obj_place, start_place)
    assert studio.redo_move() == "placement" and np.allclose(studio.T_world_obj_place, moved)

    # The ghost turns red where the object would be inside the shelf; Reset placement puts it back.
    sunk = moved.copy()
    sunk[2, 3] -= 0.03
    assert studio.set_placement(sunk) > 0.001 and tuple(g["place_ghost"].color) == app.COLLISION_RGB
    studio._sync_pose_fields()
    assert "Placement collides" in g["place_depth"].content
    assert studio.reset_placement() <= 0.001 and tuple(g["place_ghost"].color) == app.GHOST_RGB
    assert np.allclose(studio.T_world_obj_place, studio._default_placement())
    studio.close()


def test_outcomes_are_notifications_in_the_asking_tab_cleared_when_the_pose_changes(tmp_path, server):
    studio = Studio(StudioConfig(session=tmp_path, task="handle_grasp"), server)
    asking, other = FakeTab(), FakeTab()
    studio.set_tcp(make_T(np.diag([1.0, -1.0, -1.0]), [0.0, -0.3, 0.3]))  # far from the mug
    studio._gui_test_grasp(asking)
    (note,) = asking.shown()
    assert not other.notes
    assert note.color == "red" and "no_contact" in note.title and "closed on nothing" in note.body
    assert "closed on nothing" in studio.status, "the status line says it in words too"
    studio.set_tcp(make_T(np.diag([1.0, -1.0, -1.0]), [0.0, -0.3, 0.31]))
    assert not asking.shown(), "a pose change clears the outcome"
    studio._report(studio.set_opening, 5.0, client=asking)  # an error goes to the tab too
    (error,) = asking.shown()
    assert error.color == "red" and "opening" in error.body
    studio.close()


def test_each_task_starts_with_its_demo_class_and_says_what_to_do(tmp_path):
    for task in TASK_NAMES:
        session = Session(tmp_path / task, task)
        assert session.state.object.category == get_task(task).demo_category
        session.close()
        guide = app.task_guidance(get_task(task))
        assert get_task(task).description in guide and "Record" in guide
    assert Session(tmp_path / "bowl_shelf", "bowl_shelf").state.object.category == "bowl"
    assert "handle" in app.task_guidance(get_task("handle_grasp")).lower()
    assert "ghost" in app.task_guidance(get_task("mug_rack")) and "ghost" not in app.task_guidance(get_task("handle_grasp"))


def test_check_outcomes_are_sentences_with_the_amount():
    into_table = describe_outcome(GraspResult(False, "gripper_in_table", start_penetration_m=0.0298))
    assert "29.8 mm inside the table" in into_table and "3.0 mm" in into_table
    slipped = describe_outcome(GraspResult(False, "slipped", slip_m=0.041, slip_deg=12.0))
    assert "41.0 mm" in slipped and "30.0 mm" in slipped
    one_pad = describe_outcome(GraspResult(False, "one_pad_contact", pad_force_after_shake_n={"left": 1.5, "right": 0.0}))
    assert "left 1.50 N" in one_pad and "right 0.00 N" in one_pad
    assert "not rest on the fixture" in describe_outcome(PlaceResult(False, "no_fixture_contact", displacement_m=0.12))
    assert "31 deg from upright" in describe_outcome(PlaceResult(False, "not_upright", upright_angle_deg=31.0))
    codes = {GraspResult: ("ok", "start_in_penetration", "gripper_in_table", "no_contact", "one_pad_contact", "dropped",
                           "slipped", "not_released"),
             PlaceResult: ("ok", "start_in_penetration", "no_fixture_contact", "touches_table", "moved", "not_upright")}
    for cls, reasons in codes.items():
        for reason in reasons:
            sentence = describe_outcome(cls(reason == "ok", reason))
            assert not sentence.startswith("The check failed") and "_" not in sentence and sentence.endswith("."), sentence
    with pytest.raises(Exception, match="GraspResult or a PlaceResult"):
        describe_outcome("no_contact")


def test_suggest_proposes_the_grasp_and_placement_the_demos_give(tmp_path, server, monkeypatch):
    """Suggest transfers demos (E-L-NDF) to the object in the scene, moves the gripper and the
    placement there and tests both: before the first demo the task's shipped demos propose it,
    after it the session's own. The demos are encoded once and again only when the recorded ones
    change. A learned field misses on some objects (Table I), so of the three suggested grasps two
    must hold, whichever they are."""
    import lndf.transfer._transfer as transfer_module
    from tests.test_studio_server import author_demos_on_current_object, author_valid_demos

    built = []
    real = transfer_module.Transferer
    monkeypatch.setattr(transfer_module, "Transferer", lambda task, demos, **k: built.append(len(demos)) or real(task, demos, **k))
    studio = Studio(StudioConfig(session=tmp_path, task="mug_rack"), server)
    before_tcp, before_place = studio.T_world_tcp, studio.T_world_obj_place
    tab = FakeTab()
    studio._gui_suggest(tab)
    assert built == [10] and "the 10 demos shipped with the task" in studio.status
    assert studio.last_grasp is not None and studio.last_place is not None
    assert not np.allclose(studio.T_world_tcp, before_tcp) and not np.allclose(studio.T_world_obj_place, before_place)
    grasps = [studio.last_grasp]
    assert [n.title for n in tab.shown()] == [f"Suggestion on {studio.current_object.object_id}"]
    assert "Record to keep it" in studio.status

    author_valid_demos(studio, 2)
    studio.new_object("mug", 1_000_007)
    out = studio.suggest()
    assert built == [10, 2] and out["demos"] == "the session's 2 demos"
    grasps.append(out["grasp"])
    author_demos_on_current_object(studio, 1)
    studio.new_object("mug", 1_000_008)
    grasps.append(studio.suggest()["grasp"])
    assert built == [10, 2, 3], "a new demo is part of the next suggestion"
    assert sum(g.success for g in grasps) >= 2, f"suggested grasps of mugs by the rim: {[g.reason for g in grasps]}"
    studio.suggest()
    assert built == [10, 2, 3], "the same demos are not encoded again"
    studio.close()
