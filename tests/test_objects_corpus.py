"""Real-world-like meshes (``tests/mesh_corpus.py``): import closes them, keeps them near the
file's surface, finds their units and up axis (and says why), and a handle goes on each;
only what is not an object is refused, in one line."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from lndf.cli import main
from lndf.errors import MeshError
from lndf.objects._families import make_object
from lndf.objects._handles import HandleSpec, attach_handle
from lndf.objects._io import ImportOptions, explain_up, import_mesh, save_mesh
from tests.mesh_corpus import CORPUS, Z_TO_Y_UP, _scan_like, write_corpus


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    return write_corpus(tmp_path_factory.mktemp("corpus"))


@pytest.mark.parametrize("name", list(CORPUS))
def test_import_closes_each_mesh_near_the_files_surface(corpus, name):
    path, facts = corpus[name]
    raw = trimesh.load(path, force="mesh", process=False)
    mesh, report = import_mesh(path)
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    assert report.units_used == facts["units"] and report.up_used == facts["up"], report.lines()
    assert "round about" in report.up_reason
    assert mesh.extents[2] == pytest.approx(facts["height_m"], abs=0.002), "upright, in metres"
    if facts["max_hausdorff_m"] is None:
        assert report.hausdorff_m is None, "no surface was moved or added"
    else:
        assert report.hausdorff_m is not None and report.hausdorff_m <= facts["max_hausdorff_m"]
    if not raw.is_watertight:
        assert report.repairs, "what was done is reported"
    elif name == "cm_y_up_mug":
        assert report.repairs == [], "a clean file is left as it is"


def test_the_reports_say_what_was_done(corpus):
    _, cup = import_mesh(corpus["open_bottom_cup"][0])
    assert any("merged" in r and "duplicate vertices" in r for r in cup.repairs), "UV-seam copies merged"
    assert any("MeshFix" in r for r in cup.repairs)
    _, bottle = import_mesh(corpus["two_part_bottle"][0])
    assert bottle.parts == 2 and any("merged 2 overlapping parts" in r for r in bottle.repairs)
    _, scan = import_mesh(corpus["scan_with_holes"][0])
    assert any("dropped 2 loose open piece" in r for r in scan.repairs), scan.repairs
    _, faces = import_mesh(corpus["duplicate_and_degenerate_faces"][0])
    assert any("degenerate or duplicate faces" in r for r in faces.repairs)


@pytest.mark.parametrize("name", ["open_bottom_cup", "two_part_bottle", "scan_with_holes"])
def test_add_handle_succeeds_on_open_multi_part_and_holed_meshes(corpus, name, tmp_path, capsys):
    path, _ = corpus[name]
    out = tmp_path / f"{name}_handle.ply"
    code = main(["objects", "add-handle", str(path), str(out)])
    printed = capsys.readouterr()
    assert code == 0, printed.err
    assert "import:" in printed.out and "up z: round about z" in printed.out
    result = trimesh.load(out, force="mesh")
    assert result.is_watertight and result.body_count == 1


def test_the_handle_is_attached_to_the_repaired_scan_in_its_metric_frame(corpus):
    mesh, _ = import_mesh(corpus["scan_with_holes"][0])
    with_handle, handle = attach_handle(mesh, HandleSpec(shape="D"))
    assert with_handle.euler_number == mesh.euler_number - 2
    assert handle.clearance_m >= 0.02 and with_handle.extents[0] > mesh.extents[0] + 0.01


@pytest.mark.parametrize("category,seed", [("mug", 1_000_000), ("mug", 1_000_004), ("mug", 1_000_005),
                                           ("bottle_handle", 1_000_002), ("bowl", 1_000_001)])
@pytest.mark.parametrize("up", ["z", "y"])
def test_up_axis_on_scan_like_exports(category, seed, up):
    """Noisy vertices, a domed (non-planar) bottom, a handle making the extents misleading:
    the axis the object is round about is still found, and the reason says so."""
    mesh = _scan_like(make_object(category, seed).mesh, seed, dome_m=0.004)
    if up == "y":
        mesh.apply_transform(Z_TO_Y_UP)
    axis, why = explain_up(mesh)
    assert axis == up, why
    assert why.startswith(f"round about {up}")


def test_up_override_is_kept_and_reported(corpus):
    path, _ = corpus["cm_y_up_mug"]
    mesh, report = import_mesh(path, ImportOptions(up="z"))
    assert report.up_used == "z" and report.up_guess == "y" and report.up_reason.startswith("given (--up z)")
    assert mesh.extents[1] == pytest.approx(make_object("mug", 1_000_003).mesh.extents[2], abs=0.002), "lying down"


def test_only_non_objects_are_refused_in_one_line(tmp_path, capsys):
    cloud = tmp_path / "points.ply"
    trimesh.PointCloud(np.random.default_rng(0).random((50, 3))).export(cloud)
    code = main(["objects", "add-handle", str(cloud), str(tmp_path / "x.ply")])
    err = capsys.readouterr().err
    assert code == 2 and "points.ply" in err and "no triangle mesh" in err and len(err.strip().splitlines()) == 1
    sheet = trimesh.creation.box([0.1, 0.1, 0.05])
    sheet.update_faces(sheet.face_normals[:, 2] > 0.99)
    sheet.apply_transform(trimesh.transformations.rotation_matrix(0.3, [1, 1, 0]))  # tilted: still flat
    with pytest.raises(MeshError, match="flat sheet"):
        import_mesh(save_mesh(sheet, tmp_path / "sheet.stl"))


def test_separate_closed_parts_stay_one_rigid_object_and_still_take_a_handle(tmp_path):
    """A bottle whose closed cap floats 1 mm above the neck: nothing to union, nothing to drop."""
    obj = make_object("bottle", 1_000_007)
    top = float(obj.mesh.bounds[1, 2])
    cap = trimesh.creation.cylinder(radius=float(obj.landmarks["neck"]["radius"]) + 0.003, height=0.012, sections=32)
    cap.apply_translation([0, 0, top + 0.001 + 0.006])
    path = tmp_path / "bottle_loose_cap.glb"
    trimesh.Scene({"body": obj.mesh, "cap": cap}).export(path)
    mesh, report = import_mesh(path)
    assert mesh.body_count == 2 and any("kept 2 separate closed parts" in r for r in report.repairs), report.repairs
    with_handle, _ = attach_handle(mesh, HandleSpec(height_frac=0.4))
    assert with_handle.is_watertight and with_handle.body_count == 2
    assert with_handle.euler_number == mesh.euler_number - 2
