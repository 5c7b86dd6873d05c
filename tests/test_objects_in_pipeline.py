"""A folder of the user's own meshes through the batch pipeline: ``lndf eval --objects`` runs
every trial on meshes that need repair, and ``lndf dataset generate --objects`` writes a dataset
that ships each mesh and rebuilds it in ``load_demos``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.mesh_corpus import Z_TO_Y_UP, two_part_bottle


@pytest.fixture(scope="module")
def user_bottles(tmp_path_factory) -> Path:
    """A two-part bottle with an open cap (glb) and a bottle exported in centimetres, Y-up (obj)."""
    from lndf.objects._families import make_object

    folder = tmp_path_factory.mktemp("user_bottles")
    two_part_bottle(folder)
    bottle = make_object("bottle", 1_000_021).mesh.copy()
    bottle.apply_transform(Z_TO_Y_UP)
    bottle.apply_scale(100.0)
    bottle.export(folder / "bottle_cm_yup.obj")
    return folder


def test_eval_on_a_folder_of_meshes_runs_every_trial(tmp_path, bottle_demos, user_bottles, cheap_geom):
    from lndf.evaluation import EvalConfig, evaluate, read_records

    out = tmp_path / "eval"
    cfg = EvalConfig(task="bottle_shelf", method="geom", pose="upright", trials=3, out=out, objects_dir=user_bottles, demos=bottle_demos, workers=1, seed=1)
    evaluate(cfg, progress=False)
    records = list(read_records(out / "trials.jsonl").values())
    assert len(records) == 3
    assert not [r for r in records if "error" in r], [r.get("error") for r in records]
    assert {r["object"]["kind"] for r in records} == {"mesh"}
    assert all("round about" in r["object_import"] for r in records), "how each mesh was read is in its record"


def test_generate_on_a_folder_of_meshes_ships_and_rebuilds_each_mesh(tmp_path, bottle_demos, user_bottles, cheap_geom):
    import trimesh

    import lndf.evaluation._generate as gen
    from lndf.dataset import load_demos

    report = gen.generate_dataset(gen.GenerateConfig(task="bottle_shelf", test_class=None, count=1, out=tmp_path / "gen", method="geom", demos=bottle_demos, workers=1, seed=2, max_attempts=6, objects_dir=user_bottles), progress=False)
    assert report.kept == 1, report.reasons
    assert not [k for k in report.reasons if k.startswith("error")], report.reasons
    (demo,) = load_demos(tmp_path / "gen")
    ref = demo.object
    assert ref.kind == "mesh" and Path(ref.mesh_file).parent == user_bottles.resolve()
    shipped = trimesh.load(tmp_path / "gen" / ref.shipped_mesh, force="mesh", process=False)
    rebuilt = ref.mesh()
    assert np.abs(shipped.vertices - rebuilt.vertices).max() < 1e-6
    assert rebuilt.is_watertight and demo.trajectory.success

    # The user's file is gone (a downloaded dataset, a moved folder): the dataset still re-exports,
    # video included, from the mesh it ships.
    from lndf.dataset import export_demos

    source = Path(ref.mesh_file)
    hidden = source.with_name(source.name + ".away")
    source.rename(hidden)
    try:
        (demo,) = load_demos(tmp_path / "gen")
        again = export_demos([demo], tmp_path / "again", repo_id="tester/again", cameras=["wrist"],
                             image_size=(32, 24), progress=False)
        (back,) = load_demos(again)
        copy = trimesh.load(again / back.object.shipped_mesh, force="mesh", process=False)
        np.testing.assert_array_equal(copy.vertices, shipped.vertices)
        np.testing.assert_array_equal(back.trajectory.qpos, demo.trajectory.qpos)
    finally:
        hidden.rename(source)
