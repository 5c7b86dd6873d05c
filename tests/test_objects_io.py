"""Importing user meshes: units, up axis, merging parts, repair, atomic writes."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from lndf.errors import MeshError, ParameterError
from lndf.objects._io import ImportOptions, guess_units, import_mesh, read_mesh_file, save_mesh


def _bottle(scale: float) -> trimesh.Trimesh:
    body = trimesh.creation.cylinder(radius=0.035, height=0.2, sections=48)
    body.apply_translation([0.3, -0.2, 0.1])
    body.apply_scale(scale)
    return body


@pytest.mark.parametrize("unit,scale", [("m", 1.0), ("cm", 100.0), ("mm", 1000.0)])
def test_units_are_detected_and_converted(tmp_path, unit, scale):
    path = save_mesh(_bottle(scale), tmp_path / "b.obj")
    mesh, report = import_mesh(path)
    assert report.units_guess == unit
    assert mesh.extents == pytest.approx([0.07, 0.07, 0.2], rel=1e-3)
    assert mesh.bounds[0, 2] == pytest.approx(0.0, abs=1e-9)
    assert (mesh.bounds[0, :2] + mesh.bounds[1, :2]) == pytest.approx([0, 0], abs=1e-9)


def test_units_override_and_normalisation(tmp_path):
    path = save_mesh(_bottle(100.0), tmp_path / "b.ply")
    mesh, report = import_mesh(path, ImportOptions(units="mm", normalize_extent_sum_m=0.5))
    assert report.units_used == "mm"
    assert float(np.sum(mesh.extents)) == pytest.approx(0.5)
    with pytest.raises(ParameterError):
        import_mesh(path, ImportOptions(normalize_extent_sum_m=-1))


def test_y_up_is_detected(tmp_path):
    cup = trimesh.boolean.difference([
        trimesh.creation.cylinder(radius=0.04, height=0.1, sections=48),
        trimesh.creation.cylinder(radius=0.036, height=0.1, sections=48).apply_translation([0, 0, 0.006]),
    ], engine="manifold")
    y_up = cup.copy().apply_transform(trimesh.transformations.rotation_matrix(-math.pi / 2, [1, 0, 0]))
    path = save_mesh(y_up, tmp_path / "cup.glb")
    mesh, report = import_mesh(path)
    assert report.up_guess == "y"
    assert mesh.extents == pytest.approx([0.08, 0.08, 0.1], abs=1e-4)
    # Base at z = 0 and the opening up: the floor is low, the cavity high.
    assert mesh.contains([[0, 0, 0.003]]).all() and not mesh.contains([[0, 0, 0.08]]).any()
    z_up_path = save_mesh(cup, tmp_path / "cup_z.stl")
    assert import_mesh(z_up_path)[1].up_guess == "z"


def test_parts_are_merged_and_repairs_reported(tmp_path):
    a = trimesh.creation.box([0.06, 0.06, 0.1])
    b = trimesh.creation.box([0.02, 0.02, 0.05]).apply_translation([0, 0, 0.07])
    scene = trimesh.Scene([a, b])
    path = tmp_path / "two_parts.glb"
    scene.export(path)
    mesh, report = import_mesh(path, ImportOptions(up="z"))
    assert report.parts == 2
    assert mesh.is_watertight and mesh.body_count == 1
    assert any("merged 2 overlapping parts" in r for r in report.repairs)

    broken = trimesh.creation.icosphere(subdivisions=2, radius=0.05)
    faces = broken.faces.copy()
    faces[:10] = faces[:10, ::-1]  # inconsistent winding
    verts = np.vstack([broken.vertices, broken.vertices[:5]])  # duplicated, unreferenced
    bad = trimesh.Trimesh(verts, faces, process=False)
    path = save_mesh(bad, tmp_path / "bad.ply")
    mesh, report = import_mesh(path)
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    assert any("winding" in r for r in report.repairs)


def test_unreadable_inputs_raise_clear_errors(tmp_path):
    with pytest.raises(MeshError, match="no such file"):
        read_mesh_file(tmp_path / "missing.obj")
    with pytest.raises(MeshError, match="unsupported format"):
        read_mesh_file(tmp_path / "notes.txt")
    garbage = tmp_path / "garbage.stl"
    garbage.write_bytes(b"\x00\x01 this is not an stl file at all" * 3)
    with pytest.raises(MeshError, match="garbage.stl"):
        read_mesh_file(garbage)
    empty = tmp_path / "empty.obj"
    empty.write_text("# nothing here\n")
    with pytest.raises(MeshError, match="empty"):
        read_mesh_file(empty)
    flat = tmp_path / "flat.obj"
    flat.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n")
    with pytest.raises(MeshError, match="flat sheet.*not an object"):
        read_mesh_file(flat)


def test_save_is_atomic(tmp_path, monkeypatch):
    target = save_mesh(_bottle(1.0), tmp_path / "keep.ply")
    before = target.read_bytes()

    def explode(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(trimesh.Trimesh, "export", explode)
    with pytest.raises(RuntimeError):
        save_mesh(_bottle(2.0), target)
    assert target.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["keep.ply"]


def test_guess_units_on_typical_sizes():
    assert guess_units(trimesh.creation.box([0.1, 0.1, 0.3])) == "m"
    assert guess_units(trimesh.creation.box([8, 8, 12])) == "cm"
    assert guess_units(trimesh.creation.box([80, 80, 120])) == "mm"
