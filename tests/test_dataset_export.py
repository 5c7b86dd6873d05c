"""lndf.dataset: demos -> LeRobot v3.0 dataset -> demos, checked with lerobot's own reader and edit tools."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from lndf.cli import main
from lndf.dataset import (
    DatasetError,
    DatasetVersionError,
    FeatureMismatchError,
    NotADatasetError,
    SideTableError,
    attach_side_table,
    dataset_info,
    export_demos,
    load_demos,
    object_mesh_path,
)
from lndf.dataset import _layout as layout
from lndf.dataset import delete_episodes as lndf_delete_episodes
from lndf.geometry import quat_wxyz_from_matrix
from lndf.tasks import get_task
from tests.dataset_demos import assert_demos_equal, oracle_demos

REPO = "tester/lndf_demos"


@pytest.fixture(scope="module")
def demos():
    return oracle_demos()


@pytest.fixture(scope="module")
def dataset(demos, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ds") / "demos"
    export_demos(demos, out, repo_id=REPO, progress=False)
    return out


def _tree(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_round_trip_is_exact(demos, dataset):
    back = load_demos(dataset)
    assert len(back) == len(demos)
    for a, b in zip(demos, back):
        assert_demos_equal(a, b)
    assert [d.task for d in load_demos(dataset, episodes=[1])] == [demos[1].task]


def test_layout_side_table_and_mesh(demos, dataset):
    import trimesh

    from lndf.dataset import _lerobot
    from lndf.objects._families import make_object

    assert _lerobot.codebase_version() == layout.CODEBASE_VERSION
    info = json.loads((dataset / "meta" / "info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["total_episodes"] == len(demos)
    assert info["features"]["observation.state"]["names"] == layout.STATE_NAMES
    assert not any(k.startswith("observation.") for k in layout.LNDF_FEATURES)
    assert (dataset / "README.md").read_text().startswith("---\n")
    for i, d in enumerate(demos):
        mesh = trimesh.load(object_mesh_path(dataset, i), force="mesh")
        ref = make_object(d.object_ref["category"], d.object_ref["seed"]).mesh
        np.testing.assert_allclose(mesh.bounds, ref.bounds, atol=1e-6)
    summary = dataset_info(dataset)
    assert summary["lndf"] and summary["episodes"] == len(demos)
    assert summary["successful_episodes"] == sum(d.trajectory.success for d in demos)
    assert summary["task_names"] == {d.task: 1 for d in demos}


def test_lerobot_loads_it_and_a_dataloader_iterates(demos, dataset):
    import torch
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset(REPO, root=dataset, video_backend="pyav")
    total = sum(len(d.trajectory) for d in demos)
    assert len(ds) == total and ds.num_episodes == len(demos) and ds.fps == 20
    loader = torch.utils.data.DataLoader(ds, batch_size=32, shuffle=False)
    n = 0
    for batch in loader:
        n += len(batch["index"])
        assert batch["observation.state"].dtype == torch.float32 and batch["observation.state"].shape[1] == 8
        assert batch["action"].shape[1] == 8
    assert n == total
    first = ds[0]
    T = demos[0].trajectory.T_world_tcp[0]
    state = first["observation.state"].numpy()
    np.testing.assert_allclose(state[[0, 1, 2, 7]], [*T[:3, 3], demos[0].trajectory.gripper_opening_m[0]], atol=1e-6)
    assert abs(np.dot(state[3:7], quat_wxyz_from_matrix(T[:3, :3]))) == pytest.approx(1.0, abs=1e-6)
    action = first["action"].numpy()
    np.testing.assert_allclose(action[[0, 1, 2, 7]], demos[0].trajectory.action[0, [0, 1, 2, 7]], atol=1e-6)
    assert abs(np.dot(action[3:7], demos[0].trajectory.action[0, 3:7])) == pytest.approx(1.0, abs=1e-6)
    assert first["task"] == get_task(demos[0].task).description


def _episodes(ds):
    ep = ds.hf_dataset["episode_index"]
    cols = {k: np.asarray(ds.hf_dataset.with_format("numpy")[k]) for k in
            ("observation.state", "action", "observation.environment_state", "next.done", "next.success",
             "lndf.T_world_tcp", "lndf.T_world_obj", "frame_index")}
    ep = np.asarray(ep)
    for e in np.unique(ep):
        rows = np.flatnonzero(ep == e)
        yield int(e), {k: v[rows[np.argsort(cols["frame_index"][rows])]] for k, v in cols.items()}


def test_policy_features_quaternions_never_jump_sign(demos, dataset):
    """No sign jump in any quaternion of any episode (q -> -q is the same rotation but a jumping
    regression target), state and action on the same sign, and every quaternion still the
    rotation of the exact poses; object pose, next.done and next.success per frame."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from scipy.spatial.transform import Rotation

    from lndf.geometry import matrix_from_quat_wxyz

    ds = LeRobotDataset(REPO, root=dataset)
    raw_flips = 0
    for e, c in _episodes(ds):
        d = demos[e]
        q_state, q_action, q_obj = c["observation.state"][:, 3:7], c["action"][:, 3:7], c["observation.environment_state"][:, 3:7]
        for name, q in (("state", q_state), ("action", q_action), ("object", q_obj)):
            steps = np.einsum("ij,ij->i", q[1:], q[:-1])
            assert steps.min() > 0.5, f"episode {e}: {name} quaternion jumps sign (min dot {steps.min():.3f})"
        assert np.einsum("ij,ij->i", q_state, q_action).min() > 0.5, f"episode {e}: state and action on opposite signs"
        raw = np.stack([quat_wxyz_from_matrix(T.reshape(4, 4)[:3, :3]) for T in c["lndf.T_world_tcp"]])
        raw_flips += int((np.einsum("ij,ij->i", raw[1:], raw[:-1]) < 0).sum())
        for q, T in ((q_state, c["lndf.T_world_tcp"]), (q_obj, c["lndf.T_world_obj"])):
            R = np.stack([matrix_from_quat_wxyz(x) for x in q.astype(np.float64)])
            err = (Rotation.from_matrix(R).inv() * Rotation.from_matrix(T.reshape(-1, 4, 4)[:, :3, :3])).magnitude()
            assert err.max() < 1e-3
        np.testing.assert_allclose(c["observation.environment_state"][:, :3], c["lndf.T_world_obj"][:, [3, 7, 11]],
                                   atol=1e-6)
        R_act = np.stack([matrix_from_quat_wxyz(x) for x in d.trajectory.action[:, 3:7]])
        R_pol = np.stack([matrix_from_quat_wxyz(x) for x in q_action.astype(np.float64)])
        assert (Rotation.from_matrix(R_act).inv() * Rotation.from_matrix(R_pol)).magnitude().max() < 1e-3
        done = c["next.done"].reshape(-1)
        assert done[-1] and not done[:-1].any()
        assert c["next.success"].reshape(-1).tolist() == [False] * (len(done) - 1) + [bool(d.trajectory.success)]
    # What this guards against: the w >= 0 convention flips the TCP quaternion of these demos.
    assert raw_flips > 0
    info = json.loads((dataset / "meta" / "info.json").read_text())
    assert info["features"]["observation.environment_state"]["names"] == layout.ENV_STATE_NAMES


def test_rot6d_policy_features_are_the_exact_rotations(demos, tmp_path):
    """``rotation="rot6d"``: the policy features hold each rotation matrix's first two columns,
    named as such, lerobot loads them, the lndf record still round-trips, and an append keeps
    the representation."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lndf.dataset import append_demos
    from lndf.geometry import matrix_from_quat_wxyz, matrix_from_rot6d

    out = export_demos(demos[:2], tmp_path / "six", repo_id=REPO, rotation="rot6d", progress=False)
    info = json.loads((out / "meta" / "info.json").read_text())
    names = layout.policy_names("rot6d")
    for key, size in (("observation.state", 10), ("observation.environment_state", 9), ("action", 10)):
        assert info["features"][key]["shape"] == [size] and info["features"][key]["names"] == names[key]
    ds = LeRobotDataset(REPO, root=out)
    for e, c in _episodes(ds):
        d = demos[e]
        T_tcp = c["lndf.T_world_tcp"].reshape(-1, 4, 4)
        np.testing.assert_allclose(matrix_from_rot6d(c["observation.state"][:, 3:9].astype(np.float64)),
                                   T_tcp[:, :3, :3], atol=1e-6)
        np.testing.assert_allclose(matrix_from_rot6d(c["observation.environment_state"][:, 3:9].astype(np.float64)),
                                   c["lndf.T_world_obj"].reshape(-1, 4, 4)[:, :3, :3], atol=1e-6)
        R_act = np.stack([matrix_from_quat_wxyz(q) for q in d.trajectory.action[:, 3:7]])
        np.testing.assert_allclose(matrix_from_rot6d(c["action"][:, 3:9].astype(np.float64)), R_act, atol=1e-6)
        np.testing.assert_allclose(c["action"][:, 9], d.trajectory.action[:, 7], atol=1e-6)
        # Continuous: neighbouring frames never jump (a quaternion with w >= 0 does here).
        assert np.abs(np.diff(c["observation.state"][:, 3:9], axis=0)).max() < 0.5
    assert "first two columns" in (out / "README.md").read_text()
    for a, b in zip(demos[:2], load_demos(out)):
        assert_demos_equal(a, b)
    append_demos(out, demos[2:3], progress=False)
    assert json.loads((out / "meta" / "info.json").read_text())["features"]["action"]["names"] == names["action"]
    assert len(load_demos(out)) == 3
    with pytest.raises(DatasetError, match="rotation 'euler'"):
        export_demos(demos[:1], tmp_path / "bad", repo_id=REPO, rotation="euler", progress=False)
    assert not (tmp_path / "bad").exists()


def test_sign_continuous_quaternions_unit():
    from lndf.geometry import quats_wxyz_sign_continuous

    rng = np.random.default_rng(3)
    angles = np.linspace(0.0, 3.0, 40)
    q = np.column_stack([np.cos(angles / 2), np.sin(angles / 2) * 0.6, np.sin(angles / 2) * 0.8, 0 * angles])
    flipped = q * rng.choice([-1.0, 1.0], size=(40, 1))
    fixed = quats_wxyz_sign_continuous(flipped, first_near=[1.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(fixed, q)
    np.testing.assert_allclose(quats_wxyz_sign_continuous(-q, align_to=q), q)
    assert quats_wxyz_sign_continuous(np.zeros((0, 4))).shape == (0, 4)


def test_append_demos(demos, tmp_path, monkeypatch):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lndf.dataset import _lerobot, append_demos

    out = export_demos(demos[:2], tmp_path / "grow", repo_id=REPO, progress=False)
    before = _tree(out)
    with pytest.raises(DatasetError, match="duplicates an episode"):
        append_demos(out, [demos[0]], progress=False)
    real = _lerobot.write_episode

    def interrupted(ds, columns, task):
        raise KeyboardInterrupt

    monkeypatch.setattr(_lerobot, "write_episode", interrupted)
    with pytest.raises(KeyboardInterrupt):
        append_demos(out, [demos[2]], progress=False)
    assert _tree(out) == before and sorted(p.name for p in tmp_path.iterdir()) == ["grow"]
    monkeypatch.setattr(_lerobot, "write_episode", real)
    append_demos(out, [demos[2]], progress=False)
    back = load_demos(out)
    assert len(back) == 3
    for a, b in zip(demos, back):
        assert_demos_equal(a, b)
    ds = LeRobotDataset(REPO, root=out, video_backend="pyav")
    assert ds.num_episodes == 3 and len(ds) == sum(len(d.trajectory) for d in demos)
    assert int(ds[len(ds) - 1]["episode_index"]) == 2
    assert dataset_info(out)["side_table_episodes"] == 3
    from lerobot.datasets.io_utils import load_episodes

    ours, lerobots = _lerobot.episode_index(out), load_episodes(out)  # ours reads it 20x faster
    assert ours.features == lerobots.features and ours.column_names == lerobots.column_names
    assert ours[:] == lerobots[:] and ours.num_rows == 3


def test_lerobot_delete_episodes_then_attach(demos, dataset, tmp_path):
    from lerobot.datasets.dataset_tools import delete_episodes
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    edited = tmp_path / "edited"
    delete_episodes(LeRobotDataset(REPO, root=dataset, video_backend="pyav"), [0], output_dir=edited, repo_id=REPO)
    with pytest.raises(SideTableError, match="lndf dataset attach"):
        load_demos(edited)
    assert attach_side_table(edited, [dataset]) == len(demos) - 1
    back = load_demos(edited)
    assert len(back) == len(demos) - 1
    for a, b in zip(demos[1:], back):
        assert_demos_equal(a, b)
    assert object_mesh_path(edited, 0).is_file()

    kept = lndf_delete_episodes(dataset, [0, 2], tmp_path / "kept")
    assert [d.task for d in load_demos(kept)] == [demos[1].task]
    with pytest.raises(SideTableError, match="none of the sources"):
        attach_side_table(edited, [kept])
    with pytest.raises(DatasetError, match="Invalid episode indices"):
        lndf_delete_episodes(dataset, [7], tmp_path / "bad")
    assert not (tmp_path / "bad").exists() and not list(tmp_path.glob(".bad.lndf-*"))


def test_lerobot_merge_then_attach_from_both_sources(demos, tmp_path):
    from lerobot.datasets.dataset_tools import merge_datasets
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    a = export_demos(demos[:2], tmp_path / "a", repo_id="tester/a", progress=False)
    b = export_demos(demos[2:], tmp_path / "b", repo_id="tester/b", progress=False)
    merged = tmp_path / "merged"
    merge_datasets([LeRobotDataset("tester/a", root=a, video_backend="pyav"),
                    LeRobotDataset("tester/b", root=b, video_backend="pyav")], "tester/merged", output_dir=merged)
    assert attach_side_table(merged, [a, b]) == len(demos)
    for x, y in zip(demos, load_demos(merged)):
        assert_demos_equal(x, y)


def test_lerobot_edit_dataset_cli_in_place(demos, dataset, tmp_path):
    work = tmp_path / "work"
    shutil.copytree(dataset, work)
    cli = Path(sys.executable).with_name("lerobot-edit-dataset")
    r = subprocess.run([str(cli), "--repo_id", REPO, "--root", str(work), "--new_root", str(work),
                        "--operation.type", "delete_episodes", "--operation.episode_indices", "[1]"],
                       capture_output=True, text=True, timeout=120, check=False)
    assert r.returncode == 0, r.stderr[-2000:]
    old = work.with_name("work_old")
    with pytest.raises(SideTableError, match="work_old"):
        load_demos(work)
    assert main(["dataset", "attach", str(work), "--source", str(old)]) == 0
    back = load_demos(work)
    assert [d.task for d in back] == [demos[0].task, demos[2].task]
    assert_demos_equal(demos[2], back[1])


@pytest.mark.skipif(not __import__("lndf.sim._cameras", fromlist=["x"]).gl_available(), reason="needs GL rendering")
def test_video_export_renders_rgb_and_depth_from_qpos(demos, tmp_path):
    from lndf.dataset import _lerobot
    from lndf.dataset._render import render_episode

    demo = demos[1]
    cam = demo.cameras[0].name
    out = export_demos([demo], tmp_path / "video", repo_id=REPO, cameras=[cam], image_size=(64, 48),
                       video_codec="h264", depth=True, progress=False)
    assert list((out / "videos" / f"observation.images.{cam}").rglob("*.mp4"))
    assert list((out / "videos" / f"observation.depth.{cam}").rglob("*.mp4"))
    assert not (out / "images").exists()
    assert dataset_info(out)["cameras"] == [cam]
    ds = _lerobot.open_dataset(out, REPO)
    rows = np.array([0, len(demo.trajectory) // 2, len(demo.trajectory) - 1])
    decoded = _lerobot.episode_video_frames(ds, f"observation.images.{cam}", rows)
    rendered = render_episode(demo, [cam], 64, 48, depth=True)[cam]
    rgb = rendered["rgb"][rows]
    assert decoded.shape == rgb.shape == (3, 48, 64, 3)
    assert rgb.std() > 5  # a real image, not a blank frame
    assert np.abs(decoded.astype(float) - rgb.astype(float)).mean() < 12  # lossy h264 at crf 30
    depth_m = rendered["depth"][rows[1], ..., 0]
    assert 0.3 < depth_m.min() < 1.5 and depth_m.max() == pytest.approx(demo.cameras[0].far_m)
    depth_mm = ds[int(rows[1])][f"observation.depth.{cam}"].numpy()[0]
    near = depth_m < 2.0  # the scene, not the far plane
    np.testing.assert_allclose(depth_mm[near] / 1000.0, depth_m[near], rtol=0.005, atol=0.002)
    assert_demos_equal(demo, load_demos(out)[0])

    from lndf.dataset import append_demos

    append_demos(out, [demos[0]], progress=False)
    ds = _lerobot.open_dataset(out, REPO)
    last = len(ds) - 1
    decoded = _lerobot.episode_video_frames(ds, f"observation.images.{cam}", np.array([last]))
    rendered = render_episode(demos[0], [cam], 64, 48)[cam]["rgb"][-1:]
    assert np.abs(decoded.astype(float) - rendered.astype(float)).mean() < 12
    assert [d.task for d in load_demos(out)] == [demo.task, demos[0].task]
    # The wrist camera (in no demo's camera list) rides on the TCP: its view changes as the hand moves.
    wrist = render_episode(demo, ["wrist"], 32, 24)["wrist"]["rgb"]
    assert wrist.shape == (len(demo.trajectory), 24, 32, 3) and wrist.std() > 5
    assert np.abs(wrist[0].astype(float) - wrist[-1].astype(float)).mean() > 5


def test_no_gl_skips_images_with_a_message(demos, tmp_path, monkeypatch, capsys):
    from lndf.dataset import _render as render

    monkeypatch.setattr(render, "rgb_available", lambda: (False, "MUJOCO_GL=egl: no EGL display"))
    out = export_demos([demos[1]], tmp_path / "noimg", repo_id=REPO, cameras=[demos[1].cameras[0].name],
                       depth=True, progress=False)
    assert "no RGB images" in capsys.readouterr().err
    info = dataset_info(out)
    assert info["cameras"] == [] and not any(k.startswith("observation.depth") for k in info["features"])
    assert_demos_equal(demos[1], load_demos(out)[0])


# -- bad input ------------------------------------------------------------------------------


def test_not_a_dataset(tmp_path, demos):
    with pytest.raises(NotADatasetError, match="no such folder"):
        load_demos(tmp_path / "missing")
    (tmp_path / "file.txt").write_text("x")
    with pytest.raises(NotADatasetError, match="is a file"):
        dataset_info(tmp_path / "file.txt")
    (tmp_path / "empty").mkdir()
    with pytest.raises(NotADatasetError, match="no meta/info.json"):
        load_demos(tmp_path / "empty")


def test_v21_dataset_says_how_to_convert(tmp_path):
    old = tmp_path / "old"
    (old / "meta").mkdir(parents=True)
    (old / "meta" / "info.json").write_text(json.dumps({"codebase_version": "v2.1", "fps": 30, "features": {}}))
    with pytest.raises(DatasetVersionError, match="convert_dataset_v21_to_v30"):
        load_demos(old)


def test_foreign_lerobot_dataset_is_not_lndf(tmp_path):
    from lndf.dataset import _lerobot

    feats = {"observation.state": {"dtype": "float32", "shape": (2,), "names": ["a", "b"]},
             "action": {"dtype": "float32", "shape": (2,), "names": ["a", "b"]}}
    root = tmp_path / "foreign"
    with _lerobot.writer(root, "someone/else", 10, feats, robot_type="x", video_codec=None) as ds:
        _lerobot.write_episode(ds, {"observation.state": np.zeros((3, 2), np.float32),
                                    "action": np.zeros((3, 2), np.float32)}, "push")
    assert dataset_info(root)["lndf"] is False
    with pytest.raises(FeatureMismatchError, match="missing features lndf"):
        load_demos(root)


def test_bad_camera_names_are_refused_before_writing(demos, tmp_path):
    with pytest.raises(DatasetError, match=r"no camera nosuchcam: the demos have cam_yaw020.*wrist \(or 'all'\)"):
        export_demos(demos[:1], tmp_path / "a", cameras=["nosuchcam"], progress=False)
    with pytest.raises(DatasetError, match="give it alone"):
        export_demos(demos[:1], tmp_path / "b", cameras=["all", "wrist"], progress=False)
    with pytest.raises(DatasetError, match="twice"):
        export_demos(demos[:1], tmp_path / "c", cameras=["wrist", "wrist"], progress=False)
    assert list(tmp_path.iterdir()) == []


def test_mismatched_demos_write_nothing(demos, tmp_path):
    import dataclasses

    t = demos[1].trajectory
    other = dataclasses.replace(demos[1], trajectory=dataclasses.replace(t, qpos=t.qpos[:, :10]))
    with pytest.raises(FeatureMismatchError, match="qpos"):
        export_demos([demos[0], other], tmp_path / "bad", repo_id=REPO, progress=False)
    slow = dataclasses.replace(demos[1], trajectory=dataclasses.replace(t, fps=10.0))
    with pytest.raises(FeatureMismatchError, match="frame rates"):
        export_demos([demos[0], slow], tmp_path / "bad", repo_id=REPO, progress=False)
    with pytest.raises(FeatureMismatchError, match="does not resample"):
        export_demos([demos[0]], tmp_path / "bad", repo_id=REPO, fps=30, progress=False)
    with pytest.raises(DatasetError, match="USER/NAME"):
        export_demos([demos[0]], tmp_path / "bad", repo_id="noslash", progress=False)
    with pytest.raises(DatasetError, match="duplicate"):
        export_demos([demos[0], demos[0]], tmp_path / "bad", repo_id=REPO, progress=False)
    assert list(tmp_path.iterdir()) == []


def test_interrupted_write_leaves_nothing_and_keeps_the_old_dataset(demos, dataset, tmp_path, monkeypatch):
    from lndf.dataset import _lerobot

    target = tmp_path / "target"
    shutil.copytree(dataset, target)
    before = _tree(target)
    real = _lerobot.write_episode
    calls = []

    def interrupted(ds, columns, task):
        calls.append(task)
        if len(calls) == 2:
            raise KeyboardInterrupt
        real(ds, columns, task)

    monkeypatch.setattr(_lerobot, "write_episode", interrupted)
    with pytest.raises(KeyboardInterrupt):
        export_demos(demos, target, repo_id=REPO, overwrite=True, progress=False)
    with pytest.raises(KeyboardInterrupt):
        calls.clear()
        export_demos(demos, tmp_path / "fresh", repo_id=REPO, progress=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["target"]
    assert _tree(target) == before
    with pytest.raises(DatasetError, match="already exists"):
        export_demos(demos, target, repo_id=REPO, progress=False)


def test_stale_temps_of_a_killed_write_are_cleaned_up(demos, dataset, tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f".out.lndf-partial-{dead.pid}"
    (stale / "meta").mkdir(parents=True)
    export_demos([demos[1]], tmp_path / "out", repo_id=REPO, progress=False)
    assert not stale.exists() and (tmp_path / "out" / "meta" / "info.json").is_file()
    # Killed between the two renames of a replace: the old dataset is put back, not deleted.
    shutil.copytree(dataset, tmp_path / f".swap.lndf-old-{dead.pid}")
    with pytest.raises(DatasetError, match="already exists"):
        export_demos([demos[1]], tmp_path / "swap", repo_id=REPO, progress=False)
    assert len(load_demos(tmp_path / "swap")) == len(demos)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "swap"]


def test_cli_export_info_and_errors(demos, tmp_path, capsys):
    source = export_demos(demos[:2], tmp_path / "demos", repo_id=REPO, progress=False)
    out = tmp_path / "ds"
    # Video of every camera by default (tiny images keep the test fast); --no-video: none.
    assert main(["dataset", "export", "--demos", str(source), "--out", str(out), "--repo-id", REPO,
                 "--image-size", "32", "24"]) == 0
    assert "wrote 2 episodes" in capsys.readouterr().out
    for a, b in zip(demos[:2], load_demos(out)):
        assert_demos_equal(a, b)
    assert main(["dataset", "info", str(out)]) == 0
    text = capsys.readouterr().out
    assert "LeRobot v3.0, 2 episodes" in text and "lndf.qpos" in text
    assert "cameras: cam_yaw020, cam_yaw160, cam_yaw210, cam_yaw330, wrist" in text
    assert main(["dataset", "export", "--demos", str(source), "--out", str(tmp_path / "states"), "--no-video"]) == 0
    capsys.readouterr()
    assert dataset_info(tmp_path / "states")["cameras"] == []
    assert main(["dataset", "info", str(out), "--json-output"]) == 0
    assert json.loads(capsys.readouterr().out)["episodes"] == 2
    more = export_demos([demos[2]], tmp_path / "more", repo_id=REPO, progress=False)
    assert main(["dataset", "export", "--demos", str(more), "--out", str(out), "--append"]) == 0
    assert "appended 1 episodes" in capsys.readouterr().out
    assert main(["dataset", "delete", str(out), "--episodes", "0", "2", "--out", str(tmp_path / "one")]) == 0
    capsys.readouterr()
    assert [d.task for d in load_demos(tmp_path / "one")] == [demos[1].task]
    (tmp_path / "nothing").mkdir()
    assert main(["dataset", "info", str(tmp_path / "nothing")]) == 2
    assert "not a LeRobot dataset" in capsys.readouterr().err
    assert main(["dataset", "export", "--demos", str(tmp_path / "nothing"), "--out", str(tmp_path / "x")]) == 2
    assert "not a LeRobot dataset" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()