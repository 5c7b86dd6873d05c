"""scripts/real_meshes.py: which tasks each mesh folder is tried on, the table, bad folders."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest
import trimesh

_PATH = Path(__file__).resolve().parents[1] / "scripts" / "real_meshes.py"


@pytest.fixture(scope="module")
def script():
    spec = importlib.util.spec_from_file_location("real_meshes", _PATH)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def _meshes(root: Path, folders: dict[str, int]) -> Path:
    for name, count in folders.items():
        (root / name).mkdir(parents=True)
        for i in range(count):
            trimesh.creation.cylinder(radius=0.04, height=0.1).export(root / name / f"object{i}.stl")
    return root


def test_columns_follow_the_subfolders(script, tmp_path):
    meshes = _meshes(tmp_path / "scans", {"mug": 2, "bottle": 1, "bowl": 0, "notes": 1})
    cfgs = script.columns(script.RealMeshes(meshes=meshes, methods=("elndf", "lndf"), poses=("upright",),
                                            out=tmp_path / "out"))
    got = {(c.task, c.objects_dir.name, c.method) for c in cfgs}
    # mugs go on the rack and are grasped by the handle; the empty bowl folder and an unknown one are skipped
    assert got == {(t, f, m) for t, f in (("mug_rack", "mug"), ("handle_grasp", "mug"), ("bottle_shelf", "bottle"))
                   for m in ("elndf", "lndf")}
    assert all(c.out == tmp_path / "out" / f"{c.task}__{c.objects_dir.name}" / c.pose / c.method for c in cfgs)
    for c in cfgs:
        c.validate()


def test_table_marks_columns_not_run(script, tmp_path):
    meshes = _meshes(tmp_path / "scans", {"bottle": 1})
    cfgs = script.columns(script.RealMeshes(meshes=meshes, poses=("upright", "arbitrary"), out=tmp_path / "out"))
    summary = {"overall": 0.5, "grasp": 0.75, "place": 0.625, "trials": 8}
    table = script.render(cfgs, [summary, None])
    assert "| elndf | upright | 0.50 (0.75 / 0.62, n=8) |" in table
    assert "| elndf | arbitrary | · |" in table
    script.plot(cfgs, [summary, None], tmp_path / "bars.png")
    assert (tmp_path / "bars.png").stat().st_size > 0


def test_a_folder_without_known_subfolders_is_refused(script, tmp_path):
    meshes = _meshes(tmp_path / "scans", {"cups": 1})
    with pytest.raises(SystemExit, match="mug, handled, bowl, bottle"):
        script.columns(script.RealMeshes(meshes=meshes))


def test_a_checkpoint_needs_one_method(script, tmp_path):
    meshes = _meshes(tmp_path / "scans", {"mug": 1})
    with pytest.raises(SystemExit, match="give one method"):
        script.columns(script.RealMeshes(meshes=meshes, methods=("elndf", "lndf"), checkpoint=tmp_path / "model.pt"))
    from lndf.model import default_checkpoint_path

    shipped = default_checkpoint_path("elndf")
    cfgs = script.columns(script.RealMeshes(meshes=meshes, methods=("elndf",), checkpoint=shipped))
    assert {c.checkpoint for c in cfgs} == {shipped}
    for c in cfgs:
        c.validate()
