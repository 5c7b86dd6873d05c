"""Shared fixtures. Tests never touch the user's cache: decompositions go to a temp folder."""

from __future__ import annotations

import os

import pytest

import lndf  # noqa: F401  (first, so the CPU code paths are pinned before any test imports numpy or torch)


@pytest.fixture(autouse=True, scope="session")
def _isolated_cache(tmp_path_factory):
    os.environ["LNDF_CACHE_DIR"] = str(tmp_path_factory.mktemp("lndf-cache"))
    yield
