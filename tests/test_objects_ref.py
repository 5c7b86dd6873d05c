"""``ObjectRef``: the stored form round-trips, old keys still read, and ``mesh()`` rebuilds the
same vertices every time (mesh file with its import options, attached handle)."""

from __future__ import annotations

import numpy as np
import pytest

from lndf.errors import LndfError, ParameterError
from lndf.objects._families import make_object
from lndf.objects._io import ImportOptions
from lndf.objects._ref import ObjectRef
from tests.mesh_corpus import cm_y_up_mug, scan_with_holes


def test_dict_form_round_trips_and_keeps_unknown_keys():
    ref = ObjectRef.procedural("bowl", 1_000_002, 1.1, handle={"shape": "D", "height_frac": 0.5})
    d = dict(ref.to_dict(), note="from a later version")
    back = ObjectRef.from_dict(d)
    assert back.to_dict() == d and back.handle == {"shape": "D", "height_frac": 0.5}
    assert back.object_id == "bowl-1000002-h"


@pytest.mark.parametrize("old", [
    {"kind": "mesh", "file": "/data/cup.obj", "scale": 0.9},  # eval trial records
    {"kind": "mesh", "mesh_path": "/data/cup.obj", "scale": 0.9, "object_id": "cup"},  # the renderer's key
    {"kind": "mesh", "object_id": "cup", "scale": 0.9, "mesh_file": "/data/cup.obj", "handle": None,
     "category": None, "seed": 0},  # the studio's upload
])
def test_old_mesh_keys_are_read(old):
    ref = ObjectRef.from_dict(old)
    assert ref.kind == "mesh" and ref.mesh_file == "/data/cup.obj" and ref.scale == 0.9 and ref.seed is None


def test_the_studios_old_procedural_with_handle_is_procedural():
    old = {"kind": "mesh", "object_id": "bowl-1000002-h", "scale": 1.0, "mesh_file": None,
           "handle": {"shape": "round"}, "category": "bowl", "seed": 1_000_002}
    ref = ObjectRef.from_dict(old)
    assert ref.kind == "procedural" and ref.seed == 1_000_002 and ref.handle == {"shape": "round"}


def test_mesh_rebuilds_bit_identically_with_import_options_and_handle(tmp_path):
    path, facts = cm_y_up_mug(tmp_path)
    ref = ObjectRef.from_file(path, 1.2, ImportOptions(units="cm", up="y"), handle={"azimuth_deg": 180.0})
    first, second = ref.mesh(), ObjectRef.from_dict(ref.to_dict()).mesh()
    assert np.array_equal(first.vertices, second.vertices) and np.array_equal(first.faces, second.faces)
    assert first.euler_number == make_object("mug", 1_000_003).mesh.euler_number - 2, "a second handle"


def test_a_repaired_scan_rebuilds_the_same_and_a_missing_file_says_so(tmp_path):
    path, _ = scan_with_holes(tmp_path)
    ref = ObjectRef.from_file(path)
    mesh, report = ref.mesh_and_repair()
    assert mesh.is_watertight and report.repairs
    from lndf.objects._io import import_mesh

    fresh, _ = import_mesh(path)  # not the memoised copy
    assert np.array_equal(fresh.vertices, mesh.vertices)
    with pytest.raises(LndfError, match="not there any more"):
        ObjectRef.from_file(tmp_path / "gone.stl").mesh()


def test_bad_references_are_refused():
    with pytest.raises(ParameterError, match="category and seed"):
        ObjectRef("procedural", category="mug")
    with pytest.raises(ParameterError, match="mesh_file"):
        ObjectRef("mesh")
    with pytest.raises(ParameterError, match="kind"):
        ObjectRef.from_dict({"scale": 1.0})
