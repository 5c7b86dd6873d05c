"""``lndf transfer`` on a user's mesh: imported like any user mesh, with the import said in the
output, the up axis overridable, the result tested in physics, and bad input refused in one line."""

from __future__ import annotations

import json

import pytest

from lndf.cli import main
from tests.mesh_corpus import cm_y_up_mug, use_coarse_coacd


@pytest.fixture(scope="module")
def scan(tmp_path_factory):
    return cm_y_up_mug(tmp_path_factory.mktemp("scan"))[0]


@pytest.fixture(autouse=True)
def quick_coacd(monkeypatch):
    """A coarser convex decomposition of the scan (the default settings take minutes of coacd
    on a loaded 2-core machine); the physics still runs on real hulls of the mesh."""
    use_coarse_coacd(monkeypatch, threshold=0.2, mcts_iterations=20, mcts_nodes=5, resolution=500)


def _result(capsys) -> dict:
    out = capsys.readouterr().out
    return json.loads(out[: out.rindex("}") + 1])


def test_a_cm_y_up_scan_is_imported_standing_and_transferred(scan, tmp_path, capsys):
    picture = tmp_path / "t.png"
    assert main(["transfer", "--task", "handle_grasp", "--mesh", str(scan), "--out", str(picture)]) == 0
    result = _result(capsys)
    report = result["import"]
    assert report["units_used"] == "cm" and report["up_used"] == "y" and report["up_reason"]
    assert report["watertight"] and 0.05 < max(report["extents_m"]) < 0.2
    assert result["cloud_points"] > 500
    grasp = result["grasp"]
    assert set(grasp) >= {"T_world_tcp", "success", "reason", "seconds", "clearance"}
    assert picture.stat().st_size > 10_000


def test_the_up_axis_and_units_can_be_given(scan, tmp_path, capsys):
    code = main(["transfer", "--task", "handle_grasp", "--mesh", str(scan), "--up", "y", "--units", "cm",
                 "--out", str(tmp_path / "t.png")])
    assert code == 0
    report = _result(capsys)["import"]
    assert report["up_used"] == "y" and report["units_used"] == "cm" and "given (--up y)" in report["up_reason"]


def test_a_file_that_is_not_an_object_is_refused_in_one_line(tmp_path, capsys):
    sheet = tmp_path / "sheet.obj"
    sheet.write_text("v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0.1 0.1 0\nf 1 2 3\nf 2 4 3\n")
    assert main(["transfer", "--task", "mug_rack", "--mesh", str(sheet), "--out", str(tmp_path / "t.png")]) != 0
    err = capsys.readouterr().err.strip()
    assert "sheet.obj" in err and len(err.splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "t.png").exists()
