"""Shared fixtures. Tests never touch the user's cache: decompositions go to a temp folder."""

from __future__ import annotations

import os

import pytest


@pytest.fixture(autouse=True, scope="session")
def _isolated_cache(tmp_path_factory):
    os.environ["LNDF_CACHE_DIR"] = str(tmp_path_factory.mktemp("lndf-cache"))
    yield
