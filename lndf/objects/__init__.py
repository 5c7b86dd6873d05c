"""Meshes: procedural families, handle attachment, import and normalisation, convex
decomposition, and object sets."""

from lndf._lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "decompose": ("CoacdParams", "collision_hulls", "decompose_many", "revolved_convex_parts",),
    "families": ("CATEGORIES", "ProceduralObject", "make_object",),
    "handles": ("HandleGeometry", "HandleSpec", "attach_handle",),
    "formats": ("READ_FORMATS", "UpAxis", "Units", "WRITE_FORMATS", "mesh_files"),
    "io": ("ImportOptions", "ImportReport", "import_mesh", "read_mesh_file", "require_watertight", "save_mesh",),
    "ref": ("ObjectRef",),
    "sets": ("ObjectEntry", "ObjectSet", "generate_set", "split_seeds",),
})
