"""Push and download end to end: the real lerobot / huggingface_hub client code against a local
Hub server on 127.0.0.1 (tests/hub_server.py). The client runs in a subprocess because
huggingface_hub reads HF_ENDPOINT when it is first imported."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from lndf.dataset import export_demos, load_demos
from tests.dataset_demos import assert_demos_equal, oracle_demos
from tests.hub_server import LocalHub

TESTS = Path(__file__).parent
TOKEN = "hf_test_alice"


@pytest.fixture(scope="module")
def hub():
    with LocalHub(tokens={TOKEN: "alice", "hf_test_bob": "bob"}) as server:
        yield server


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("hub") / "demos"
    export_demos(oracle_demos()[:2], out, repo_id="alice/demos", progress=False)
    return out


def _tree(folder: Path) -> dict[str, tuple[int, int]]:
    return {str(p.relative_to(folder)): (p.stat().st_size, p.stat().st_mtime_ns) for p in folder.rglob("*")}


def lndf_client(endpoint: str, home: Path, *args: str, token: str | None = TOKEN) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if not k.startswith("HF_")}
    env.update(HF_ENDPOINT=endpoint, HF_HUB_DISABLE_XET="1", HF_HOME=str(home / "hf_home"),
               HF_LEROBOT_HOME=str(home / "lerobot_home"), HF_HUB_DISABLE_TELEMETRY="1",
               PYTHONPATH=os.pathsep.join([str(TESTS.parent), env.get("PYTHONPATH", "")]))
    if token is not None:
        env["HF_TOKEN"] = token
    return subprocess.run([sys.executable, str(TESTS / "hub_client.py"), *args], env=env, capture_output=True,
                          text=True, timeout=180, check=False)


def test_push_then_download_round_trip(hub, dataset, tmp_path):
    before = _tree(dataset)
    r = lndf_client(hub.url, tmp_path, "push", str(dataset), "--repo-id", "alice/demos")
    assert r.returncode == 0, r.stderr[-3000:]
    assert "pushed" in r.stdout
    assert _tree(dataset) == before  # a push only reads the folder
    files = hub.files("alice/demos", "main")
    local = {str(p.relative_to(dataset)) for p in dataset.rglob("*") if p.is_file()}
    assert local - {"README.md"} <= set(files)
    assert (dataset / "lndf" / "episodes.parquet").read_bytes() == files["lndf/episodes.parquet"]
    card = files["README.md"].decode()
    assert "LeRobot" in card and "Teleoperation-free" in card
    repo = hub.repos["alice/demos"]
    assert repo.tags["v3.0"] == repo.branches["main"] and not repo.private

    out = tmp_path / "downloaded"
    r = lndf_client(hub.url, tmp_path, "download", "alice/demos", "--out", str(out), token=None)
    assert r.returncode == 0, r.stderr[-3000:]
    for a, b in zip(load_demos(dataset), load_demos(out)):
        assert_demos_equal(a, b)
    assert not list(tmp_path.glob(".downloaded.lndf-*"))


def test_private_branch_push(hub, dataset, tmp_path):
    r = lndf_client(hub.url, tmp_path, "push", str(dataset), "--repo-id", "alice/private_demos",
                    "--private", "--branch", "dev")
    assert r.returncode == 0, r.stderr[-3000:]
    repo = hub.repos["alice/private_demos"]
    assert repo.private and "dev" in repo.branches
    assert repo.tags["v3.0"] == repo.branches["dev"]
    assert "meta/info.json" in hub.files("alice/private_demos", "dev")
    assert "meta/info.json" not in hub.files("alice/private_demos", "main")
    r = lndf_client(hub.url, tmp_path, "download", "alice/private_demos", "--out", str(tmp_path / "x"),
                    token="hf_test_bob")
    assert r.returncode == 2 and "not found" in r.stderr
    assert not (tmp_path / "x").exists()


def test_missing_token_refused_push_and_unreachable_hub(hub, dataset, tmp_path):
    before = _tree(dataset)
    r = lndf_client(hub.url, tmp_path, "push", str(dataset), "--repo-id", "alice/x", token=None)
    assert r.returncode == 2 and "no Hugging Face token" in r.stderr, r.stderr[-2000:]
    r = lndf_client(hub.url, tmp_path, "push", str(dataset), "--repo-id", "alice/x", token="hf_wrong")
    assert r.returncode == 2 and "refused" in r.stderr and "HTTP 401" in r.stderr, r.stderr[-2000:]
    r = lndf_client(hub.url, tmp_path, "push", str(dataset), "--repo-id", "carol/x", token="hf_test_bob")
    assert r.returncode == 2 and "refused" in r.stderr and "HTTP 403" in r.stderr, r.stderr[-2000:]
    assert "carol/x" not in hub.repos
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        closed = f"http://127.0.0.1:{s.getsockname()[1]}"
    r = lndf_client(closed, tmp_path, "push", str(dataset), "--repo-id", "alice/x")
    assert r.returncode == 2 and "cannot reach the Hub" in r.stderr, r.stderr[-2000:]
    assert "Traceback" not in r.stderr
    assert _tree(dataset) == before
