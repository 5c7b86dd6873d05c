"""lerobot as the client of a dataset that `lndf demos oracle` wrote with its default features
(four scene cameras + the wrist camera, object pose, task in words): lerobot-train trains ACT
on it, the checkpoint loads and predicts an action; lerobot-info, lerobot-dataset-viz and a
plain ``LeRobotDataset`` open run without a decoder traceback.

The images are 64x48 (instead of the default 320x240) and the ACT model tiny, so the whole
file takes about a minute on a laptop CPU; everything else is the default.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from lndf.cli import main

REPO = "local/mug_rack_oracle"
BIN = Path(sys.executable).parent
CAMERAS = ["cam_yaw020", "cam_yaw160", "cam_yaw210", "cam_yaw330", "wrist"]


def _needs_policy_extra():
    for module in ("accelerate", "rerun"):
        pytest.importorskip(module, reason="the policy extra is not installed (bash scripts/setup.sh installs it)")


def _run(args: list[str], cwd: Path, timeout: float) -> subprocess.CompletedProcess:
    env = dict(os.environ, HF_HUB_OFFLINE="1", WANDB_MODE="disabled", HF_HOME=str(cwd / "hf_home"))
    return subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def oracle_dataset(tmp_path_factory) -> Path:
    from lndf.dataset._render import rgb_available

    ok, why = rgb_available()
    if not ok:
        pytest.skip(f"MuJoCo cannot render here ({why})")
    out = tmp_path_factory.mktemp("policy") / "mug_rack"
    assert main(["demos", "oracle", "--task", "mug_rack", "--count", "1", "--seed", "0", "--image-size", "64", "48",
                 "--out", str(out)]) == 0
    return out


def test_default_oracle_dataset_is_trainable_as_is(oracle_dataset):
    info = json.loads((oracle_dataset / "meta" / "info.json").read_text())
    feats = info["features"]
    for cam in CAMERAS:
        f = feats[f"observation.images.{cam}"]
        assert f["dtype"] == "video" and f["shape"] == [48, 64, 3] and f["info"]["video.codec"] == "h264"
    assert feats["observation.environment_state"]["shape"] == [7]
    assert feats["next.done"]["dtype"] == "bool"


def test_lerobot_dataset_opens_with_its_default_decoder_without_a_traceback(oracle_dataset, tmp_path):
    """No ``video_backend`` given: lerobot picks torchcodec, which needs the system FFmpeg
    libraries that scripts/setup.sh installs (it used to log a long traceback, then fall back)."""
    code = ("from lerobot.datasets.lerobot_dataset import LeRobotDataset\n"
            "from lerobot.utils.import_utils import get_safe_default_video_backend\n"
            f"ds = LeRobotDataset({REPO!r}, root={str(oracle_dataset)!r})\n"
            "x = ds[len(ds) - 1]\n"
            "print(get_safe_default_video_backend(), tuple(x['observation.images.wrist'].shape), x['task'], sep='|')\n")
    r = _run([sys.executable, "-c", code], tmp_path, 120)
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr and "torchcodec" not in r.stderr.lower(), r.stderr
    backend, shape, task = r.stdout.strip().splitlines()[-1].split("|")
    assert backend == "torchcodec" and shape == "(3, 48, 64)"
    assert task == "grasp a mug by its rim and hang it by the handle on the rack peg"


def test_lerobot_info_runs(tmp_path):
    r = _run([str(BIN / "lerobot-info")], tmp_path, 120)
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr
    assert "LeRobot version: 0.6" in r.stdout


def test_lerobot_dataset_viz_saves_an_rrd(oracle_dataset, tmp_path):
    _needs_policy_extra()
    r = _run([str(BIN / "lerobot-dataset-viz"), "--repo-id", REPO, "--root", str(oracle_dataset), "--episode-index",
              "0", "--save", "1", "--output-dir", str(tmp_path / "viz"), "--num-workers", "0"], tmp_path, 180)
    assert r.returncode == 0, r.stderr[-3000:]
    rrd = list((tmp_path / "viz").glob("*.rrd"))
    assert len(rrd) == 1 and rrd[0].stat().st_size > 10_000


def test_lerobot_train_act_then_the_checkpoint_predicts_an_action(oracle_dataset, tmp_path):
    """lerobot's own training entry point, 2 steps of a tiny ACT, then the saved checkpoint is
    loaded with its processors and predicts an 8-D action from a dataset frame."""
    _needs_policy_extra()
    out = tmp_path / "train"
    r = _run([str(BIN / "lerobot-train"), f"--dataset.repo_id={REPO}", f"--dataset.root={oracle_dataset}",
              "--policy.type=act", "--policy.device=cpu", "--policy.push_to_hub=false",
              "--policy.pretrained_backbone_weights=null", "--policy.dim_model=32", "--policy.n_heads=2",
              "--policy.dim_feedforward=64", "--policy.n_encoder_layers=1", "--policy.n_decoder_layers=1",
              "--policy.latent_dim=8", "--policy.chunk_size=5", "--policy.n_action_steps=5", "--steps=2",
              "--batch_size=2", "--num_workers=0", "--save_freq=2", "--log_freq=1", "--wandb.enable=false",
              f"--output_dir={out}"], tmp_path, 300)
    assert r.returncode == 0, (r.stdout + r.stderr)[-4000:]
    assert "step:2 " in r.stdout + r.stderr
    ckpt = out / "checkpoints" / "last" / "pretrained_model"
    assert (ckpt / "model.safetensors").is_file()

    import torch
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.policies.act.modeling_act import ACTPolicy
    from lerobot.policies.factory import make_pre_post_processors

    policy = ACTPolicy.from_pretrained(ckpt)
    policy.eval()
    assert set(policy.config.image_features) == {f"observation.images.{c}" for c in CAMERAS}
    assert "observation.environment_state" in policy.config.input_features
    pre, post = make_pre_post_processors(policy.config, pretrained_path=str(ckpt))
    frame = LeRobotDataset(REPO, root=oracle_dataset)[10]
    batch = {k: v.unsqueeze(0) if isinstance(v, torch.Tensor) else [v] for k, v in frame.items()
             if k.startswith("observation.") or k == "task"}
    with torch.no_grad():
        action = post(policy.select_action(pre(batch)))
    action = np.asarray(action, dtype=np.float64).reshape(-1)
    assert action.shape == (8,) and np.all(np.isfinite(action))
