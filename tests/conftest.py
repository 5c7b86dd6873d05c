"""Shared fixtures. Tests never touch the user's cache: decompositions go to a temp folder."""

from __future__ import annotations

import os

import pytest

import lndf  # noqa: F401  (first, so the CPU code paths are pinned before any test imports numpy or torch)


@pytest.fixture(autouse=True, scope="session")
def _isolated_cache(tmp_path_factory):
    os.environ["LNDF_CACHE_DIR"] = str(tmp_path_factory.mktemp("lndf-cache"))
    yield


@pytest.fixture(scope="session")
def bottle_demos(tmp_path_factory):
    """Three bottle_shelf oracle demos as a LeRobot dataset, for the tests that transfer."""
    from lndf.dataset import export_demos
    from lndf.demos._generate import generate_oracle_demos

    folder = tmp_path_factory.mktemp("bottle_demos") / "dataset"
    export_demos(generate_oracle_demos("bottle_shelf", 3, 0, progress=False), folder, repo_id="local/bottles",
                 progress=False)
    return folder


@pytest.fixture()
def cheap_geom(monkeypatch):
    """The Geom baseline with fewer RANSAC iterations, so a trial takes seconds: replaces the
    evaluation's ``make_transferer`` (clearance as the evaluation config asks)."""
    from pathlib import Path

    import lndf.evaluation._runner as runner
    from lndf.transfer._clearance import ClearanceConfig
    from lndf.transfer._geom import GeomConfig
    from lndf.transfer._transfer import Transferer

    def cheap(task, method, demos, checkpoint, seed, clearance=False, optimizer=()):
        return Transferer(task, runner.load_task_demos(task, Path(demos)), method, seed=seed,
                          geom_config=GeomConfig(ransac_max_iterations=20_000, seed=seed),
                          clearance=ClearanceConfig(enabled=clearance))

    monkeypatch.setattr(runner, "make_transferer", cheap)


@pytest.fixture()
def quick_studio_geom(monkeypatch):
    """The studio's Geom transfers with fewer RANSAC iterations, so a suggestion takes seconds."""
    import lndf.transfer._transfer as transfer_module
    from lndf.transfer._geom import GeomConfig

    monkeypatch.setattr(transfer_module, "GeomConfig", lambda seed=0: GeomConfig(ransac_max_iterations=20_000, seed=seed))
