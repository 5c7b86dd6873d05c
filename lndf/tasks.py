"""The four benchmark tasks of the paper's Table I: fixture, demo class, test classes, grasp and
place kinds."""

from __future__ import annotations

from dataclasses import dataclass

from lndf.errors import ParameterError

__all__ = ["Task", "TASKS", "TASK_NAMES", "get_task"]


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
TASK_NAMES = tuple(TASKS)


def get_task(name: str) -> Task:
    try:
        return TASKS[name]
    except KeyError:
        raise ParameterError(f"unknown task {name!r}; choose one of {', '.join(TASK_NAMES)}") from None
