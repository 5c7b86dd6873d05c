"""Small verified demos for the dataset tests (oracle demos: ~0.5 s each), built once per process."""

from __future__ import annotations

import functools

import numpy as np

from lndf.demos._record import Demo

TASKS = ("mug_rack", "handle_grasp", "bottle_shelf")


@functools.lru_cache(maxsize=1)
def oracle_demos() -> tuple[Demo, ...]:
    from lndf.demos._generate import TRAIN_SEED_LIMIT, oracle_demo

    demos = []
    for i, task in enumerate(TASKS):
        rng = np.random.default_rng([7, i])
        for _ in range(6):
            demo, _why = oracle_demo(task, int(rng.integers(0, TRAIN_SEED_LIMIT)), rng, backend="ray")
            if demo is not None:
                demos.append(demo)
                break
        else:
            raise RuntimeError(f"no oracle demo for {task}")
    return tuple(demos)


def assert_demos_equal(a: Demo, b: Demo) -> None:
    """Everything a Demo holds, exactly (float64 arrays bit for bit)."""
    assert a.task == b.task and a.pose_kind == b.pose_kind
    assert a.object_ref == b.object_ref
    for name in ("T_world_obj_start", "cloud_world", "T_world_tcp_grasp"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    for name in ("T_world_obj_place", "T_world_fixture"):
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), name
        if x is not None:
            np.testing.assert_array_equal(x, y, err_msg=name)
    assert a.grasp_check == b.grasp_check and a.place_check == b.place_check
    assert a.info == b.info
    assert [c.name for c in a.cameras] == [c.name for c in b.cameras]
    for ca, cb in zip(a.cameras, b.cameras):
        np.testing.assert_array_equal(ca.T_world_cam, cb.T_world_cam)
        assert (ca.width, ca.height, ca.fovy_deg, ca.near_m, ca.far_m) == (cb.width, cb.height, cb.fovy_deg, cb.near_m,
                                                                          cb.far_m)
    ta, tb = a.trajectory, b.trajectory
    for name in ("time_s", "T_world_tcp", "gripper_opening_m", "action", "T_world_obj", "qpos", "qvel"):
        x, y = getattr(ta, name), getattr(tb, name)
        assert x.shape == y.shape, name
        np.testing.assert_array_equal(x, y, err_msg=name)
    assert ta.fps == tb.fps and ta.phase == tb.phase and ta.contacts == tb.contacts
    assert (ta.success, ta.grasp_success, ta.place_success, ta.reason) == (tb.success, tb.grasp_success,
                                                                           tb.place_success, tb.reason)
    assert ta.place_result == tb.place_result and ta.info == tb.info
