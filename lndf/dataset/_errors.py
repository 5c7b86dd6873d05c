"""Errors of the dataset toolkit: each names the input and the fix (the CLI prints them, exit 2)."""

from __future__ import annotations

from lndf.errors import LndfError

__all__ = ["DatasetError", "NotADatasetError", "DatasetVersionError", "FeatureMismatchError", "SideTableError",
           "HubError"]


class DatasetError(LndfError):
    """A dataset folder or its inputs cannot be used."""


class NotADatasetError(DatasetError):
    """The folder is not a LeRobot dataset."""


class DatasetVersionError(DatasetError):
    """A LeRobot dataset of another codebase version (v2.1 needs converting)."""


class FeatureMismatchError(DatasetError):
    """Missing or inconsistent features (between demos, or between a dataset and what lndf needs)."""


class SideTableError(DatasetError):
    """The per-episode side table is missing or does not match the frame data."""


class HubError(DatasetError):
    """Publishing or downloading failed: no token, a refused request or an unreachable Hub."""
