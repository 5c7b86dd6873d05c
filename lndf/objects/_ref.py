"""``ObjectRef``: how to rebuild exactly the object that was simulated.

A demo, an evaluation trial and a dataset episode name their object with one of these: a
procedural object (class and seed) or a user's mesh file (with the import options it was read
with), either optionally with a handle attached (the ``HandleSpec`` fields as requested), at a
uniform scale. ``mesh()`` rebuilds the canonical, unscaled mesh; ``lndf.sim.SimObject.from_ref`` the scaled
object with collision hulls. The same reference always gives the same vertices, bit for bit.

On disk (a dataset's side table, a session) it is the plain dict of ``to_dict()``;
``from_dict`` also reads the keys older versions wrote (``file`` and ``mesh_path`` for the mesh
file, a studio object with a handle written as kind ``mesh`` with its class and seed).
"""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import trimesh

from lndf.errors import MeshError, ParameterError
from lndf.objects._families import make_object
from lndf.objects._handles import HandleSpec, attach_handle
from lndf.objects._io import ImportOptions, import_mesh, require_watertight

__all__ = ["ObjectRef"]

ObjectKind = Literal["procedural", "mesh"]


@dataclass(frozen=True)
class ObjectRef:
    """One object of a demo or a trial, as a recipe."""

    kind: ObjectKind
    """"procedural" (``category`` and ``seed``) or "mesh" (``mesh_file``)."""
    category: str | None = None
    """The object's class (procedural: its family; mesh: what the user called it, or None)."""
    seed: int | None = None
    """Seed of a procedural object."""
    scale: float = 1.0
    """Uniform scale applied about the canonical origin for the simulation."""
    object_id: str = ""
    """A name for the object (file names and summaries)."""
    mesh_file: str | None = None
    """The source mesh file of a "mesh" object: absolute, or relative to ``base_dir``."""
    import_options: dict[str, Any] | None = None
    """``ImportOptions`` fields the mesh file was read with (None: the defaults)."""
    handle: dict[str, Any] | None = None
    """``HandleSpec`` fields of a handle attached to the object (None: no handle)."""
    shipped_mesh: str | None = None
    """Where a dataset ships the rebuilt mesh, relative to the dataset folder: used when the
    source mesh file is not there any more (the dataset was copied elsewhere)."""
    extra: dict[str, Any] = field(default_factory=dict)
    """Keys of the stored dict this version does not know, kept so they round-trip."""

    def __post_init__(self) -> None:
        if self.kind not in ("procedural", "mesh"):
            raise ParameterError(f"object kind must be procedural or mesh, got {self.kind!r}")
        if self.kind == "procedural" and (self.category is None or self.seed is None):
            raise ParameterError("a procedural object needs its category and seed")
        if self.kind == "mesh" and not self.mesh_file:
            raise ParameterError("a mesh object needs its mesh_file")
        if not (0.2 <= float(self.scale) <= 5.0):
            raise ParameterError(f"object scale must be in [0.2, 5], got {self.scale}")

    # -- construction -------------------------------------------------------------------------
    @staticmethod
    def procedural(category: str, seed: int, scale: float = 1.0, handle: dict[str, Any] | None = None,
                   object_id: str | None = None) -> "ObjectRef":
        """A procedural object; ``object_id`` defaults to the family's id (+ "-h" with a handle)."""
        if object_id is None:
            object_id = make_object(category, int(seed)).object_id + ("-h" if handle is not None else "")
        return ObjectRef("procedural", category, int(seed), float(scale), object_id,
                         handle=None if handle is None else dict(handle))

    @staticmethod
    def from_file(path: str | os.PathLike, scale: float = 1.0, import_options=None, handle: dict[str, Any] | None = None,
                  category: str | None = None, object_id: str | None = None) -> "ObjectRef":
        """A user's mesh file; ``import_options`` is an ``ImportOptions`` (None: the defaults)."""
        options = None if import_options is None else asdict(import_options)
        stem = Path(path).stem
        return ObjectRef("mesh", category, None, float(scale), object_id or (stem + ("-h" if handle is not None else "")),
                         mesh_file=str(path), import_options=options, handle=None if handle is None else dict(handle))

    def with_shipped_mesh(self, rel: str) -> "ObjectRef":
        return ObjectRef(**{**self._fields(), "shipped_mesh": rel})

    # -- dict form ------------------------------------------------------------------------------
    def _fields(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}

    def to_dict(self) -> dict[str, Any]:
        """The stored form: only the keys that are set (plus any unknown keys read earlier)."""
        out: dict[str, Any] = {"kind": self.kind, "object_id": self.object_id, "scale": float(self.scale)}
        if self.category is not None:
            out["category"] = self.category
        if self.seed is not None:
            out["seed"] = int(self.seed)
        for key in ("mesh_file", "import_options", "handle", "shipped_mesh"):
            if getattr(self, key) is not None:
                out[key] = getattr(self, key)
        return {**self.extra, **out}

    @staticmethod
    def from_dict(d: dict[str, Any]) -> "ObjectRef":
        """Read a stored reference, including the keys older versions wrote."""
        if not isinstance(d, dict) or "kind" not in d:
            raise ParameterError(f"not an object reference (a dict with 'kind'): {d!r}")
        known = {"kind", "category", "seed", "scale", "object_id", "mesh_file", "file", "mesh_path",
                 "import_options", "handle", "shipped_mesh"}
        extra = {k: v for k, v in d.items() if k not in known}
        mesh_file = d.get("mesh_file") or d.get("file") or d.get("mesh_path")
        kind = d["kind"]
        category, seed = d.get("category") or None, d.get("seed")
        if kind == "mesh" and not mesh_file and category is not None and seed is not None:
            kind = "procedural"  # the studio wrote a procedural object with a handle this way
        return ObjectRef(kind, category, int(seed) if kind == "procedural" and seed is not None else None,
                         float(d.get("scale", 1.0)), str(d.get("object_id", "")), mesh_file,
                         d.get("import_options"), d.get("handle"), d.get("shipped_mesh"), extra)

    # -- rebuilding -----------------------------------------------------------------------------
    def source_path(self, base_dir: str | os.PathLike | None = None) -> Path | None:
        """The source mesh file (None for a procedural object)."""
        if self.mesh_file is None:
            return None
        p = Path(self.mesh_file)
        return p if p.is_absolute() or base_dir is None else Path(base_dir) / p

    def mesh(self, base_dir: str | os.PathLike | None = None, dataset_dir: str | os.PathLike | None = None
             ) -> trimesh.Trimesh:
        """The object's mesh in its canonical frame (metres, Z-up, base at z = 0), unscaled.

        A mesh file is read with the recorded import options (and repaired the same way); a
        handle is attached with the recorded spec. If the source file is gone and
        ``dataset_dir`` holds the shipped copy, that copy is read instead."""
        return self.mesh_and_repair(base_dir, dataset_dir)[0]

    def mesh_and_repair(self, base_dir=None, dataset_dir=None) -> tuple[trimesh.Trimesh, Any]:
        """``mesh()`` and the ``ImportReport`` of the mesh file (None for procedural objects)."""
        mesh, report, _, _ = self.build_parts(base_dir, dataset_dir)
        return mesh, report

    def build_parts(self, base_dir=None, dataset_dir=None):
        """(mesh, import report, attached HandleGeometry, ProceduralObject), the last three
        None where they do not apply."""
        report, procedural, handle = None, None, None
        if self.kind == "procedural":
            procedural = make_object(str(self.category), int(self.seed))
            mesh = procedural.mesh.copy()
        else:
            path = self.source_path(base_dir)
            if not path.is_file():
                shipped = None if dataset_dir is None or self.shipped_mesh is None else Path(dataset_dir) / self.shipped_mesh
                if shipped is not None and shipped.is_file():
                    # The shipped copy already has the handle and the import applied.
                    return trimesh.load(shipped, force="mesh", process=False), None, None, None
                raise MeshError(f"{path}: the mesh file of object {self.object_id!r} is not there any more; "
                                "put it back, or load the dataset that ships it")
            mesh, report = _import_cached(str(path), self.import_options)
            mesh = mesh.copy()
        if self.handle is not None:
            mesh, handle = attach_handle(mesh, HandleSpec(**self.handle))
        return mesh, report, handle, procedural



_IMPORT_CACHE: dict[tuple, tuple[trimesh.Trimesh, Any]] = {}


def _import_cached(path: str, options: dict[str, Any] | None):
    """``import_mesh`` + ``require_watertight``, memoised on the file's identity (path, size, mtime)
    and the options: a user mesh is read once per process, not once per episode."""
    st = os.stat(path)
    key = (path, st.st_size, st.st_mtime_ns, tuple(sorted((options or {}).items())))
    if key not in _IMPORT_CACHE:
        mesh, report = import_mesh(path, ImportOptions(**(options or {})))
        require_watertight(mesh, path)
        if len(_IMPORT_CACHE) > 32:
            _IMPORT_CACHE.clear()
        _IMPORT_CACHE[key] = (mesh, report)
    return _IMPORT_CACHE[key]
