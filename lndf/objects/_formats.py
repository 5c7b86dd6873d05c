"""Mesh file formats the library reads and writes, and the import options a file may need
(light: the CLI builds its options and checks paths with these)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Literal

__all__ = ["READ_FORMATS", "UpAxis", "Units", "WRITE_FORMATS", "mesh_files"]

READ_FORMATS = (".obj", ".stl", ".ply", ".glb", ".gltf", ".off")
WRITE_FORMATS = (".obj", ".stl", ".ply", ".glb")
Units = Literal["auto", "m", "cm", "mm", "in"]
"""Length unit of a mesh file; "auto" guesses from its size."""
UpAxis = Literal["auto", "z", "y"]
"""Up axis of a mesh file; "auto": the axis the object is round about, or its flat base."""


def mesh_files(folder: str | os.PathLike) -> list[Path]:
    """The readable mesh files directly in ``folder``, sorted by name."""
    return sorted(p for p in Path(folder).iterdir() if p.suffix.lower() in READ_FORMATS)
