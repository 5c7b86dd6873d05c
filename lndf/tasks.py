"""The benchmark's vocabulary: the four tasks of the paper's Table I (fixture, demo class, test
classes, grasp and place kinds), the object categories, the pose kinds and the transfer methods.

Every name list in the library, the CLI and the studio comes from here. This module imports
nothing heavy: the CLI builds its ``--help`` from these types without loading the library.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, get_args

from lndf.errors import ParameterError

__all__ = ["CATEGORIES", "Category", "DEFAULT_METHOD", "FIELD_METHODS", "FieldMethod", "METHODS", "MethodName", "POSE_KINDS", "PoseKind", "Task",
           "TASKS", "TASK_NAMES", "TaskName", "TRAIN_CATEGORIES", "get_task"]

TaskName = Literal["mug_rack", "bowl_shelf", "bottle_shelf", "handle_grasp"]
Category = Literal["mug", "bowl", "bottle", "bowl_handle", "bottle_handle"]
"""Object categories: the paper's three classes and the two handled ones made from them."""
PoseKind = Literal["upright", "arbitrary"]
"""Initial pose of a test object: standing on the table, or any orientation above it."""
MethodName = Literal["lndf", "ndf", "geom", "elndf"]
"""Transfer methods: L-NDF (the paper's), NDF and Geom (its baselines), E-L-NDF (ours)."""

CATEGORIES: tuple[str, ...] = get_args(Category)
POSE_KINDS: tuple[str, ...] = get_args(PoseKind)
TRAIN_CATEGORIES: tuple[str, ...] = ("mug", "bowl", "bottle")
"""The categories the descriptor networks train on (the handled ones are for transfer only)."""
METHODS: tuple[str, ...] = get_args(MethodName)
FieldMethod = Literal["lndf", "ndf", "elndf"]
"""The methods that read a descriptor field (a network checkpoint, whose model kind has the same
name); Geom registers point clouds."""
FIELD_METHODS: tuple[str, ...] = get_args(FieldMethod)
DEFAULT_METHOD: FieldMethod = "elndf"
"""The method (and network) used wherever none is named: E-L-NDF, chosen over L-NDF on validation
objects (docs/model.md, the design study); L-NDF, NDF and Geom stay available by name."""


@dataclass(frozen=True)
class Task:
    name: str
    fixture: str
    """Scene fixture: 'rack', 'shelf' or 'none'."""
    demo_category: str
    test_categories: tuple[str, ...]
    grasp_kind: str
    place_kind: str | None
    """None for grasp-only tasks."""
    description: str

    @property
    def has_place(self) -> bool:
        return self.place_kind is not None


TASKS: dict[str, Task] = {
    t.name: t
    for t in (
        Task("mug_rack", "rack", "mug", ("mug", "bowl_handle", "bottle_handle"), "rim", "rack_hang",
             "grasp a mug by its rim and hang it by the handle on the rack peg"),
        Task("bowl_shelf", "shelf", "bowl", ("bowl", "bowl_handle", "mug"), "rim", "shelf_upright",
             "grasp a bowl by its rim and place it upright on the shelf"),
        Task("bottle_shelf", "shelf", "bottle", ("bottle", "bottle_handle"), "neck", "shelf_upright",
             "grasp a bottle by its neck and place it upright on the shelf"),
        Task("handle_grasp", "none", "mug", ("mug", "bowl_handle", "bottle_handle", "bowl"), "handle", None,
             "grasp a mug by its handle"),
    )
}
TASK_NAMES: tuple[str, ...] = get_args(TaskName)
assert TASK_NAMES == tuple(TASKS), "TaskName and TASKS must name the same tasks in the same order"


def get_task(name: str) -> Task:
    try:
        return TASKS[name]
    except KeyError:
        raise ParameterError(f"unknown task {name!r}; choose one of {', '.join(TASK_NAMES)}") from None
