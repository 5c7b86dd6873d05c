"""Scene assembly: gripper geometry, capped grip force, object at rest, bad input."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from lndf.errors import GeometryError, ParameterError
from lndf.geometry import make_T
from lndf.objects._families import make_object
from lndf.sim._gripper import MAX_OPENING_M, TCP_OFFSET_M
from lndf.sim._scene import Scene, SceneConfig, SimObject


def _box_object(width_m: float) -> SimObject:
    box = trimesh.creation.box([0.04, width_m, 0.06])
    box.apply_translation([0, 0, 0.03])
    return SimObject(f"box{width_m}", box, [box.copy()])


def test_tcp_frame_and_opening():
    scene = Scene(_box_object(0.03))
    T = make_T(np.diag([1.0, -1.0, -1.0]), [0.1, 0.2, 0.5])
    scene.teleport_gripper(T, MAX_OPENING_M)
    assert np.allclose(scene.tcp_pose(), T, atol=1e-9)
    hand = scene.data.xpos[scene.hand_body]
    assert np.linalg.norm(hand - T[:3, 3]) == pytest.approx(TCP_OFFSET_M)
    assert scene.gripper_opening() == pytest.approx(MAX_OPENING_M)
    # Pads are centred on the TCP along the closing axis (+y).
    pads = [scene.data.geom_xpos[scene.pad_geoms[s]] for s in ("left", "right")]
    assert np.allclose((pads[0] + pads[1]) / 2, T[:3, 3], atol=1e-9)


@pytest.mark.parametrize("width", [0.01, 0.05])
def test_grip_force_is_capped_and_independent_of_width(width):
    scene = Scene(_box_object(width), SceneConfig())
    T_tcp = make_T(np.diag([1.0, -1.0, -1.0]), [0.0, 0.0, 0.03])
    scene.reset(np.eye(4), T_tcp)
    scene.set_object_table_contact(False)
    scene.set_object_weightless(True)
    scene.set_grip(True)
    scene.step(400)
    forces = scene.pad_object_contact()
    assert scene.gripper_opening() == pytest.approx(width, abs=0.002)
    for f in forces.values():
        assert f == pytest.approx(scene.config.gripper.grip_force_n, rel=0.1)


def test_object_rests_on_the_table():
    scene = Scene(SimObject.from_procedural(make_object("bowl", 3)), SceneConfig(fixture="shelf"))
    scene.reset(np.eye(4))
    scene.step(500)
    T = scene.object_pose()
    assert np.linalg.norm(T[:3, 3]) < 2e-3
    assert abs(T[2, 2] - 1.0) < 1e-4


def test_bad_scene_inputs():
    box = trimesh.creation.box([0.05, 0.05, 0.05])
    with pytest.raises(GeometryError, match="no collision hulls"):
        Scene(SimObject("nohulls", box, []))
    big = trimesh.creation.box([2.0, 2.0, 2.0])
    with pytest.raises(GeometryError, match="metres"):
        Scene(SimObject("huge", big, [big]))
    with pytest.raises(ParameterError, match="fixture"):
        Scene(_box_object(0.03), SceneConfig(fixture="table"))
    scene = Scene(_box_object(0.03))
    bad = np.eye(4)
    bad[0, 0] = 2.0
    with pytest.raises(ValueError, match="not a rigid transform"):
        scene.teleport_gripper(bad)


def test_scene_cloud_is_segmented_and_occluded():
    from lndf.demos._oracle import placement_candidates
    from lndf.sim._cameras import gl_available, reference_cameras

    obj = SimObject.from_procedural(make_object("mug", 5))
    open_scene = Scene(obj, SceneConfig(fixture="none"))
    rack_scene = Scene(obj, SceneConfig(fixture="rack"))
    # Hung on the peg: the rack hides part of the mug from the reference cameras.
    T = placement_candidates(obj, "rack_hang")[0]
    cams = reference_cameras(T[:3, 3], 320, 240)
    open_scene.reset(T)
    rack_scene.reset(T)
    full = open_scene.object_cloud(cams, "ray")
    occluded = rack_scene.object_cloud(cams, "ray")
    front = rack_scene.object_cloud(cams[:1], "ray")
    assert len(front) < len(occluded) < 0.98 * len(full)
    # On the table: the table itself never enters the object cloud.
    open_scene.reset(np.eye(4))
    assert open_scene.object_cloud(cams, "ray")[:, 2].min() > -1e-6
    if gl_available():
        gl = rack_scene.object_cloud(cams, "gl")
        assert abs(len(gl) - len(occluded)) <= 0.01 * len(occluded) + 5
        from scipy.spatial import cKDTree

        assert np.percentile(cKDTree(occluded).query(gl)[0], 99) < 1e-5


def test_mesh_file_is_decomposed_once_whatever_its_scale(tmp_path):
    """A user mesh's coacd hulls are computed on the file's mesh and scaled with the object, so
    trials at different sampled scales reuse one cached decomposition."""
    from lndf.objects import ObjectRef
    from lndf.objects._decompose import default_cache_dir

    path = tmp_path / "block.stl"
    block = trimesh.creation.box([0.05, 0.03, 0.08])
    block.apply_translation([0, 0, 0.04])
    block.export(path)
    cache = default_cache_dir()
    before = set(cache.glob("*.npz")) if cache.exists() else set()
    small, large = (SimObject.from_ref(ObjectRef.from_file(path, scale)) for scale in (0.9, 1.1))
    assert len(set(cache.glob("*.npz")) - before) == 1
    for sim, scale in ((small, 0.9), (large, 1.1)):
        extents = np.ptp(np.vstack([h.vertices for h in sim.hulls]), axis=0)
        # (the import may turn the block to its guessed up axis: compare sorted extents)
        assert np.allclose(np.sort(sim.mesh.extents), scale * np.array([0.03, 0.05, 0.08]), atol=1e-9)
        assert np.allclose(extents, sim.mesh.extents, atol=2e-3)
