"""Meshes: procedural families, handle attachment, import and normalisation, convex
decomposition, and object sets."""

from lndf._lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "_decompose": ("CoacdParams", "collision_hulls", "decompose_many", "revolved_convex_parts",),
    "_families": ("CATEGORIES", "ProceduralObject", "make_object",),
    "_handles": ("HandleGeometry", "HandleSpec", "attach_handle",),
    "_formats": ("READ_FORMATS", "UpAxis", "Units", "WRITE_FORMATS", "mesh_files"),
    "_io": ("ImportOptions", "ImportReport", "check_writable_path", "import_mesh", "read_mesh_file", "require_watertight", "save_mesh",),
    "_ref": ("ObjectRef",),
    "_sets": ("ObjectEntry", "ObjectSet", "generate_set", "split_seeds",),
})
