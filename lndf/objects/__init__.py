"""Meshes: procedural families, handle attachment, import and normalisation, convex
decomposition, and object sets."""

from lndf.objects.decompose import CoacdParams, collision_hulls, decompose_many, revolved_convex_parts
from lndf.objects.families import CATEGORIES, TRAIN_CATEGORIES, ProceduralObject, make_object
from lndf.objects.handles import HandleGeometry, HandleSpec, attach_handle
from lndf.objects.io import ImportOptions, ImportReport, import_mesh, read_mesh_file, save_mesh
from lndf.objects.sets import ObjectEntry, ObjectSet, generate_set, split_seeds

__all__ = [
    "CATEGORIES", "TRAIN_CATEGORIES", "ProceduralObject", "make_object",
    "HandleSpec", "HandleGeometry", "attach_handle",
    "ImportOptions", "ImportReport", "import_mesh", "read_mesh_file", "save_mesh",
    "CoacdParams", "collision_hulls", "decompose_many", "revolved_convex_parts",
    "ObjectSet", "ObjectEntry", "generate_set", "split_seeds",
]
