"""Demos: the ``Demo`` record and oracle demos. On disk a demo set is a LeRobot v3.0 dataset
(``lndf.dataset``); this package never writes files itself."""

from lndf.demos.generate import (
    generate_oracle_demos,
    oracle_demo,
    oracle_grasp,
    oracle_grasps,
    oracle_placement,
    oracle_placements,
)
from lndf.demos.oracle import grasp_candidates, placement_candidates
from lndf.demos.record import Demo

__all__ = ["Demo", "generate_oracle_demos", "oracle_demo", "oracle_grasp", "oracle_placement", "oracle_grasps",
           "oracle_placements", "grasp_candidates", "placement_candidates"]
