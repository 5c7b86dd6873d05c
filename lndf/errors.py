"""Exceptions for input the user can fix. The CLI prints their message, never a traceback."""

from __future__ import annotations


class LndfError(Exception):
    """Base class: an input (file, mesh, parameter, dataset) that cannot be used as given."""


class GeometryError(LndfError):
    """A shape that cannot be built or is not a valid solid."""


class MeshError(LndfError):
    """A mesh file that cannot be read, repaired or used."""


class ParameterError(LndfError, ValueError):
    """A parameter outside its valid range."""
