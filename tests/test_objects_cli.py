"""`lndf objects ...` end to end, including what it says when used wrongly."""

from __future__ import annotations

import json
import subprocess
import sys

import trimesh

from lndf.cli import main
from lndf.objects._io import save_mesh


def run(capsys, *args) -> tuple[int, str, str]:
    try:
        code = main(list(args))
    except SystemExit as exc:  # tyro exits on argument errors
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


def test_generate_add_handle_info_decompose(tmp_path, capsys):
    code, out, _ = run(capsys, "objects", "generate", "--category", "bottle", "--count", "3", "--split", "test",
                       "--out", str(tmp_path / "bottles"))
    assert code == 0 and "wrote 3 bottle meshes" in out
    manifest = json.loads((tmp_path / "bottles" / "manifest.json").read_text())
    assert [o["seed"] for o in manifest["objects"]] == [1_000_000, 1_000_001, 1_000_002]

    src = tmp_path / "bottles" / manifest["objects"][0]["file"]
    code, out, _ = run(capsys, "objects", "add-handle", str(src), str(tmp_path / "jug.obj"), "--shape", "D")
    assert code == 0 and "watertight" in out
    jug = trimesh.load(tmp_path / "jug.obj", force="mesh")
    assert jug.is_watertight and jug.euler_number == 0

    code, out, _ = run(capsys, "objects", "info", str(tmp_path / "jug.obj"), "--json")
    info = json.loads(out)
    assert info["raw"]["watertight"] and info["imported"]["units_guess"] == "m"

    code, out, _ = run(capsys, "objects", "decompose", str(tmp_path / "bottles"), str(tmp_path / "hulls"))
    assert code == 0 and "analytic" in out
    assert (tmp_path / "hulls" / manifest["objects"][0]["id"] / "hull_000.stl").is_file()


def test_add_handle_to_a_user_bowl_in_centimetres(tmp_path, capsys):
    """A bowl that did not come from our generator: a spherical shell cut flat, with a foot."""
    outer = trimesh.creation.icosphere(subdivisions=4, radius=8.0)
    inner = trimesh.creation.icosphere(subdivisions=4, radius=7.5)
    band = trimesh.creation.box([30, 30, 7.0]).apply_translation([0, 0, -5.0])
    bowl = trimesh.boolean.difference([trimesh.boolean.intersection([outer, band], engine="manifold"), inner],
                                      engine="manifold")
    bowl = trimesh.boolean.union([bowl, trimesh.creation.cylinder(radius=3.0, height=1.0).apply_translation([0, 0, -8.0])],
                                 engine="manifold")
    src = tmp_path / "bowl_cm.obj"
    bowl.export(src)
    code, out, _ = run(capsys, "objects", "add-handle", str(src), str(tmp_path / "bowl_handle.glb"))
    assert code == 0 and "(cm, z-up)" in out and "round about z" in out
    result = trimesh.load(tmp_path / "bowl_handle.glb", force="mesh")
    assert result.is_watertight and result.body_count == 1 and result.euler_number == bowl.euler_number - 2
    assert 0.15 < result.extents[1] < 0.17, "converted to metres"


def _assert_clean_error(code, err, *needles):
    assert code == 2
    assert "Traceback" not in err
    for needle in needles:
        assert needle in err, err


def test_bad_inputs_get_one_clear_message_and_no_output(tmp_path, capsys):
    out_mesh = tmp_path / "out.obj"
    not_a_mesh = tmp_path / "notes.obj"
    not_a_mesh.write_text("hello, I am not a mesh\n")
    code, _, err = run(capsys, "objects", "add-handle", str(not_a_mesh), str(out_mesh))
    _assert_clean_error(code, err, "notes.obj")

    empty = tmp_path / "empty.stl"
    empty.write_bytes(b"")
    code, _, err = run(capsys, "objects", "info", str(empty))
    _assert_clean_error(code, err, "empty.stl")

    weird = tmp_path / "mesh.xyz"
    weird.write_text("1 2 3\n")
    code, _, err = run(capsys, "objects", "info", str(weird))
    _assert_clean_error(code, err, "mesh.xyz", "unsupported format")

    code, _, err = run(capsys, "objects", "info", str(tmp_path / "missing.ply"))
    _assert_clean_error(code, err, "missing.ply", "no such file")

    can = trimesh.creation.cylinder(radius=0.04, height=0.12, sections=32)
    can.update_faces(abs(can.face_normals[:, 2]) < 0.5)  # sides only: two 32-edge holes
    open_path = save_mesh(can, tmp_path / "open.ply")
    code, out, err = run(capsys, "objects", "add-handle", str(open_path), str(tmp_path / "closed.ply"))
    assert code == 0 and "filled holes" in out and "Traceback" not in err, "an open can is closed, not refused"

    lid = trimesh.creation.box([0.1, 0.1, 0.02])
    lid.update_faces(lid.face_normals[:, 2] > 0.99)  # only the flat top: a sheet
    sheet = save_mesh(lid, tmp_path / "lid.obj")
    code, _, err = run(capsys, "objects", "add-handle", str(sheet), str(out_mesh))
    _assert_clean_error(code, err, "lid.obj", "flat sheet", "not an object")
    assert len(err.strip().splitlines()) == 1, err

    bowl = save_mesh(trimesh.creation.cylinder(radius=0.05, height=0.1), tmp_path / "can.stl")
    code, _, err = run(capsys, "objects", "add-handle", str(bowl), str(out_mesh), "--tube-radius-m", "0.5")
    _assert_clean_error(code, err, "tube_radius_m")
    code, _, err = run(capsys, "objects", "add-handle", str(bowl), str(tmp_path / "out.fbx"))
    _assert_clean_error(code, err, "unsupported format")

    code, _, err = run(capsys, "objects", "generate", "--category", "mug", "--count", "0", "--out", str(tmp_path / "m"))
    _assert_clean_error(code, err, "count")
    assert not out_mesh.exists() and not (tmp_path / "m").exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")], "no temp files left"

    code, _, err = run(capsys, "objects", "generate", "--category", "teapot", "--out", str(tmp_path / "t"))
    assert code == 2 and "teapot" in err


def test_real_entry_point_prints_no_traceback(tmp_path):
    bad = tmp_path / "bad.stl"
    bad.write_text("solid nothing\nendsolid\n")
    proc = subprocess.run([sys.executable, "-m", "lndf.cli", "objects", "info", str(bad)], capture_output=True, text=True)
    assert proc.returncode == 2
    assert "bad.stl" in proc.stderr and "Traceback" not in proc.stderr


def test_demo_runs(tmp_path, capsys):
    code, out, _ = run(capsys, "objects", "demo", "--out", str(tmp_path / "demo"), "--count", "2")
    assert code == 0
    for category in ("mug", "bowl", "bottle", "bowl_handle", "bottle_handle"):
        assert category in out
    assert (tmp_path / "demo" / "bowl_with_attached_handle.ply").is_file()
