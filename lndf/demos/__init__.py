"""Demos: the ``Demo`` record and oracle demos. On disk a demo set is a LeRobot v3.0 dataset
(``lndf.dataset``); this package never writes files itself."""

from lndf._lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "_generate": ("generate_oracle_demos", "oracle_demo", "oracle_grasp", "oracle_grasps", "oracle_placement",
        "oracle_placements",),
    "_oracle": ("grasp_candidates", "placement_candidates",),
    "_record": ("Demo", "build_demo",),
})
