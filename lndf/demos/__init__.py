"""Demos: the format-agnostic ``Demo`` record, oracle demos, the interim on-disk format."""

from lndf.demos.generate import (
    generate_oracle_demos,
    oracle_demo,
    oracle_grasp,
    oracle_grasps,
    oracle_placement,
    oracle_placements,
)
from lndf.demos.io import load_demo, save_demo
from lndf.demos.oracle import grasp_candidates, placement_candidates
from lndf.demos.record import Demo

__all__ = ["Demo", "generate_oracle_demos", "oracle_demo", "oracle_grasp", "oracle_placement", "oracle_grasps",
           "oracle_placements", "load_demo",
           "save_demo", "grasp_candidates", "placement_candidates"]
