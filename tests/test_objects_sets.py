"""Object sets: disjoint splits, manifests, byte-identical regeneration."""

from __future__ import annotations

import json

import pytest

from lndf.errors import ParameterError
from lndf.objects._sets import ObjectSet, ObjectSetError, generate_set, split_of_seed, split_seeds


def test_splits_are_disjoint_for_any_seed_and_count():
    train = set(split_seeds("train", 0, 1000)) | set(split_seeds("train", 999_000, 1000))
    test = set(split_seeds("test", 0, 1000)) | set(split_seeds("test", 999_000, 1000))
    assert not train & test
    assert all(split_of_seed(s) == "train" for s in train)
    assert all(split_of_seed(s) == "test" for s in test)
    with pytest.raises(ParameterError):
        split_seeds("train", 999_999, 2)  # would spill into the test range
    with pytest.raises(ParameterError):
        split_seeds("test", 0, 0)
    with pytest.raises(ParameterError):
        split_seeds("val", 0, 3)


def test_generate_writes_manifest_and_identical_bytes(tmp_path):
    a = generate_set("mug", 3, 5, "test", tmp_path / "a", progress=False)
    b = generate_set("mug", 3, 5, "test", tmp_path / "b", progress=False)
    assert len(a) == 3
    for ea, eb in zip(a, b):
        assert ea.seed == eb.seed == 1_000_005 + a.entries.index(ea)
        assert (a.root / ea.file).read_bytes() == (b.root / eb.file).read_bytes()
        assert ea.metadata["landmarks"]["rim"]["radius"] > 0
    manifest = json.loads((a.root / "manifest.json").read_text())
    assert manifest["seed_range"] == [1_000_005, 1_000_008]
    obj = a.procedural(a.entries[0])
    assert obj.mesh.vertices.shape == a.mesh(a.entries[0]).vertices.shape


def test_generate_refuses_to_clobber_and_cleans_up(tmp_path):
    out = tmp_path / "set"
    generate_set("bowl", 2, 0, "train", out, progress=False)
    with pytest.raises(ObjectSetError, match="--overwrite"):
        generate_set("bowl", 2, 0, "train", out, progress=False)
    generate_set("bottle", 2, 0, "train", out, overwrite=True, progress=False)
    assert ObjectSet.load(out).manifest["category"] == "bottle"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["set"], "no temp folders left behind"


def test_load_rejects_non_sets_and_tampered_splits(tmp_path):
    with pytest.raises(ObjectSetError, match="not an object set"):
        ObjectSet.load(tmp_path)
    out = generate_set("mug", 1, 0, "train", tmp_path / "s", progress=False)
    manifest = json.loads((out.root / "manifest.json").read_text())
    manifest["objects"][0]["split"] = "test"
    (out.root / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(ObjectSetError, match="outside its test split"):
        ObjectSet.load(out.root)
