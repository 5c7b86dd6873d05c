"""The collision energy of the pose search: its grid reads the solids' true depths and gradients,
a placement sunk into the shelf costs energy while one standing on it costs none, and with a
weight the search itself leaves the gripper out of the object and the object out of the shelf,
judged by physics."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from lndf.demos._oracle import placement_candidates
from lndf.errors import ParameterError
from lndf.evaluation import TrialSpec, sample_world
from lndf.geometry import invert_T, make_T, random_rotations, rotation_about_axis, transform_points
from lndf.objects._families import make_object
from lndf.sim._cameras import DEFAULT_FOCUS_WORLD, reference_cameras
from lndf.sim._checks import grasp_check
from lndf.sim._scene import Scene, SceneConfig, SimObject
from lndf.sim._solids import fixture_solids, gripper_corners_tcp, gripper_solids_tcp
from lndf.transfer import ClearanceConfig, PoseOptimizerConfig, make_transferer, place_query_set
from lndf.transfer._collision import CollisionEnergy, _below_plate, grasp_collision, place_collision


def _tensors(T: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
    return (torch.as_tensor(T[None, :3, :3], dtype=torch.float32),
            torch.as_tensor(T[None, :3, 3], dtype=torch.float32))


def _true_depth(points_query: np.ndarray, solids, margins) -> float:
    depth = np.zeros(len(points_query))
    for solid, margin in zip(solids, margins):
        depth = np.maximum(depth, np.clip(margin - solid.signed_distance(points_query), 0, None))
    return float(depth.mean())


@pytest.mark.parametrize("fixture,task", [("shelf", "bowl_shelf"), ("rack", "mug_rack")])
def test_the_placement_grid_reads_the_fixtures_depths(fixture, task):
    T_world_frame = place_query_set(task, 100, 0).T_world_frame
    rng = np.random.default_rng(3)
    cloud = rng.normal(size=(800, 3)) * 0.05 + T_world_frame[:3, 3]
    energy = place_collision(fixture, T_world_frame).with_cloud(cloud)
    solids = [_below_plate(s) for s in fixture_solids(fixture)]
    margins = [0.002 if s.name == "rack_peg" else 0.005 for s in solids]
    depths = []
    for R, t in zip(random_rotations(rng, 6), rng.normal(size=(6, 3)) * 0.03):
        T_world_query = make_T(R, cloud.mean(axis=0) + t)
        moved = transform_points(T_world_frame @ invert_T(T_world_query), energy.cloud.numpy().astype(np.float64))
        expected = _true_depth(moved, solids, margins)
        depths.append(expected)
        # Measured: within 1e-6 m of the true mean depth (float32 grid, 2.5 mm cells).
        assert float(energy(*_tensors(T_world_query))[0]) == pytest.approx(expected, rel=0.02, abs=2e-5)
    assert max(depths) > 1e-3  # the poses do put points inside


def test_the_grasp_grid_reads_the_gripper_and_the_table():
    rng = np.random.default_rng(4)
    cloud = rng.normal(size=(800, 3)) * 0.03 + [0.0, 0.0, 0.03]
    energy = grasp_collision().with_cloud(cloud)
    solids = gripper_solids_tcp()
    for R in random_rotations(rng, 6):
        T_world_tcp = make_T(R, [0.0, 0.0, 0.05])
        local = transform_points(invert_T(T_world_tcp), energy.cloud.numpy().astype(np.float64))
        below = np.clip(-transform_points(T_world_tcp, gripper_corners_tcp())[:, 2], 0, None).mean()
        expected = _true_depth(local, solids, [0.002] * len(solids)) + below
        assert float(energy(*_tensors(T_world_tcp))[0]) == pytest.approx(expected, rel=0.02, abs=2e-5)
    no_table = CollisionEnergy(solids, [0.002] * len(solids), np.eye(4)).with_cloud(cloud)
    top_down_in_table = make_T(rotation_about_axis([1, 0, 0], np.pi), [0.3, 0.0, 0.004])
    assert float(energy(*_tensors(top_down_in_table))[0]) > 1e-3
    assert float(no_table(*_tensors(top_down_in_table))[0]) == 0.0


def test_the_gradient_matches_finite_differences():
    T_world_frame = place_query_set("bowl_shelf", 100, 0).T_world_frame
    rng = np.random.default_rng(5)
    cloud = rng.normal(size=(400, 3)) * 0.04 + T_world_frame[:3, 3]
    energy = place_collision("shelf", T_world_frame).with_cloud(cloud)
    T = make_T(rotation_about_axis([1, 1, 0], 0.3), cloud.mean(axis=0) + [0.0, 0.0, 0.02])
    R, t = _tensors(T)
    t.requires_grad_(True)
    (grad,) = torch.autograd.grad(energy(R, t).sum(), t)
    h = 1e-4
    for k in range(3):
        dt = torch.zeros(1, 3)
        dt[0, k] = h
        numeric = float(energy(R, t.detach() + dt)[0] - energy(R, t.detach() - dt)[0]) / (2 * h)
        assert float(grad[0, k]) == pytest.approx(numeric, rel=0.05, abs=1e-3)
    assert abs(float(grad[0, 2])) > 0.05  # raising the cloud frees points from the plate


def test_a_sunk_placement_costs_energy_and_a_standing_one_next_to_none():
    scene = Scene(SimObject.from_procedural(make_object("bowl", 7)), SceneConfig(fixture="shelf"))
    try:
        T_obj = make_T(rotation_about_axis([0, 0, 1], -0.3), [0.0, 0.01, 0.0])
        scene.reset(T_obj)
        cloud = scene.object_cloud(reference_cameras(DEFAULT_FOCUS_WORLD))
        place = placement_candidates(scene.obj, "shelf_upright")[0]
    finally:
        scene.close()
    T_world_frame = place_query_set("bowl_shelf", 100, 0).T_world_frame
    energy = place_collision("shelf", T_world_frame).with_cloud(cloud)

    def at(T_world_obj_place):  # the query frame found on the observed object for this placement
        return float(energy(*_tensors(invert_T(T_world_obj_place @ invert_T(T_obj)) @ T_world_frame))[0])

    standing, sunk = at(place), at(make_T(None, [0.0, 0.0, -0.03]) @ place)
    assert standing < 5e-4  # only the place margin, under the bowl's foot
    assert sunk > 5e-3 and sunk > 20 * standing


def test_clearance_turns_the_collision_search_on_unless_an_override_says_otherwise():
    on = make_transferer("mug_rack", "elndf", clearance=True)
    assert on.overrides["collision_weight"] == ClearanceConfig().search_weight > 0
    assert make_transferer("mug_rack", "elndf", clearance=True,
                           optimizer=("collision_weight=0",)).overrides["collision_weight"] == 0
    assert "collision_weight" not in make_transferer("mug_rack", "elndf", clearance=False).overrides


def test_collision_needs_a_cloud_and_a_fixture_and_a_weight_of_zero_or_more():
    with pytest.raises(ParameterError, match="with_cloud"):
        grasp_collision()(torch.eye(3)[None], torch.zeros(1, 3))
    with pytest.raises(ParameterError, match="no solids"):
        place_collision("none", np.eye(4))
    with pytest.raises(ParameterError, match="collision_weight"):
        PoseOptimizerConfig(collision_weight=-1.0).validate()
    with pytest.raises(ParameterError, match="search_weight"):
        ClearanceConfig(search_weight=-1.0).validate()


@pytest.fixture(scope="module")
def bowl_demos_on_a_mug():
    """Bowl demos transferred to a validation mug: without the collision energy the grasp starts
    inside the mug and the placement sinks it through the shelf plate (measured, val trial 2)."""
    world = sample_world(TrialSpec("bowl_shelf", "elndf", "upright", 2, 0, test_class="mug", split="val"))
    transferer = {w: make_transferer("bowl_shelf", "elndf", optimizer=(f"collision_weight={w}",), clearance=False)
                  for w in (0.0, 100.0)}
    yield world, transferer
    world.scene.close()


def test_the_weighted_search_keeps_the_gripper_out_of_the_object(bowl_demos_on_a_mug):
    world, transferer = bowl_demos_on_a_mug
    energy = grasp_collision().with_cloud(world.cloud_world, points=2000)
    depth, outcome = {}, {}
    for w, t in transferer.items():
        grasp = t.grasp(world.cloud_world, seed=world.method_seed)
        depth[w] = float(energy(*_tensors(grasp.T_world_tcp))[0])
        outcome[w] = grasp_check(world.scene, world.pose.T_world_obj, grasp.T_world_tcp).reason
    assert outcome[100.0] == "ok"
    assert depth[100.0] <= depth[0.0]  # measured here: 0 (the search without it put a finger in the wall)


def test_the_weighted_search_keeps_the_object_out_of_the_shelf(bowl_demos_on_a_mug):
    world, transferer = bowl_demos_on_a_mug
    T_world_frame = place_query_set("bowl_shelf", 100, 0).T_world_frame
    energy = place_collision("shelf", T_world_frame).with_cloud(world.cloud_world, points=2000)
    depth = {}
    for w, t in transferer.items():
        place = t.place(world.cloud_world, seed=world.method_seed + 1)
        depth[w] = float(energy(*_tensors(place.T_world_query))[0])
    assert depth[0.0] > 5e-3  # sunk centimetres through the plate
    assert depth[100.0] < 0.1 * depth[0.0]
