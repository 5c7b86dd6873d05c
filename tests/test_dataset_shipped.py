"""The demo datasets shipped in datasets/: present for every task, the demos `lndf demos ship`
generates (checked on each task's first demo), small, and what `lndf eval` loads by default."""

from __future__ import annotations

import json

import pytest

from lndf.dataset._shipped import SHIPPED_DIR, SHIPPED_IMAGE_SIZE, shipped_demo_dir, shipped_repo_id
from lndf.tasks import TASK_NAMES

MAX_MB_PER_TASK = 8.0


@pytest.mark.parametrize("task", TASK_NAMES)
def test_every_task_ships_its_ten_verified_demos_with_video(task):
    from lndf.dataset import dataset_info

    folder = shipped_demo_dir(task)
    assert folder == SHIPPED_DIR / task, f"no shipped dataset for {task}: run 'lndf demos ship'"
    info = dataset_info(folder)
    assert info["lndf"] and info["episodes"] == 10 and info["successful_episodes"] == 10
    assert info["task_names"] == {task: 10} and info["repo_id"] == shipped_repo_id(task)
    assert info["cameras"] == ["cam_yaw020", "cam_yaw160", "cam_yaw210", "cam_yaw330", "wrist"]
    w, h = SHIPPED_IMAGE_SIZE
    feats = json.loads((folder / "meta" / "info.json").read_text())["features"]
    assert feats["observation.images.wrist"]["shape"] == [h, w, 3]
    assert info["size_mb"] < MAX_MB_PER_TASK
    assert (folder / "README.md").read_text().startswith("---\n")
    assert not (SHIPPED_DIR / "__init__.py").exists(), "datasets/ is data, never a Python package"


@pytest.mark.parametrize("task", TASK_NAMES)
def test_shipped_demos_are_what_the_generator_makes(task):
    """Demo i depends only on (seed, i): regenerating demo 0 gives the shipped episode 0."""
    import numpy as np

    from lndf.demos._generate import generate_oracle_demos
    from lndf.dataset._shipped import SHIPPED_SEED

    first = generate_oracle_demos(task, 1, SHIPPED_SEED, progress=False)[0]
    from lndf.dataset import load_demos

    shipped = load_demos(shipped_demo_dir(task), episodes=[0])[0]
    np.testing.assert_array_equal(first.trajectory.qpos, shipped.trajectory.qpos)
    np.testing.assert_array_equal(first.T_world_tcp_grasp, shipped.T_world_tcp_grasp)
    np.testing.assert_array_equal(first.cloud_world, shipped.cloud_world)


def test_eval_loads_the_shipped_demos_without_generating(tmp_path, monkeypatch):
    from lndf.dataset import load_demos
    from lndf.transfer import load_task_demos

    monkeypatch.setenv("LNDF_CACHE_DIR", str(tmp_path / "cache"))
    demos = load_task_demos("bottle_shelf")
    assert not (tmp_path / "cache").exists(), "nothing generated: the shipped dataset was read"
    shipped = load_demos(SHIPPED_DIR / "bottle_shelf")
    assert [d.trajectory.qpos.tobytes() for d in demos] == [d.trajectory.qpos.tobytes() for d in shipped]


@pytest.mark.parametrize("task", TASK_NAMES)
def test_shipped_quaternions_never_jump_sign(task):
    """In the frame table as committed: no TCP, commanded or object quaternion flips to its
    antipode between consecutive frames of an episode, and state and action share a sign."""
    import numpy as np
    import pyarrow.parquet as pq

    table = pq.read_table(sorted((SHIPPED_DIR / task / "data").rglob("*.parquet")),
                          columns=["episode_index", "frame_index", "observation.state", "action",
                                   "observation.environment_state"])
    ep = table.column("episode_index").to_numpy()
    frame = table.column("frame_index").to_numpy()
    cols = {k: np.stack(table.column(k).to_numpy(zero_copy_only=False))[:, 3:7]
            for k in ("observation.state", "action", "observation.environment_state")}
    for e in np.unique(ep):
        rows = np.flatnonzero(ep == e)
        rows = rows[np.argsort(frame[rows])]
        for name, q in cols.items():
            steps = np.einsum("ij,ij->i", q[rows][1:], q[rows][:-1])
            assert steps.min() > 0.5, f"{task} episode {e}: {name} quaternion jumps sign"
        assert np.einsum("ij,ij->i", cols["observation.state"][rows], cols["action"][rows]).min() > 0.5
