"""The four tasks match the paper's Table I benchmark."""

from __future__ import annotations

import pytest

from lndf.errors import ParameterError
from lndf.objects._families import CATEGORIES
from lndf.tasks import TASK_NAMES, get_task


def test_tasks_match_the_design_table():
    assert TASK_NAMES == ("mug_rack", "bowl_shelf", "bottle_shelf", "handle_grasp")
    t = get_task("mug_rack")
    assert (t.fixture, t.demo_category, t.grasp_kind, t.place_kind) == ("rack", "mug", "rim", "rack_hang")
    assert t.test_categories == ("mug", "bowl_handle", "bottle_handle")
    t = get_task("bowl_shelf")
    assert (t.fixture, t.demo_category, t.grasp_kind, t.place_kind) == ("shelf", "bowl", "rim", "shelf_upright")
    assert t.test_categories == ("bowl", "bowl_handle", "mug")
    t = get_task("bottle_shelf")
    assert (t.grasp_kind, t.test_categories) == ("neck", ("bottle", "bottle_handle"))
    t = get_task("handle_grasp")
    assert not t.has_place and t.fixture == "none" and t.grasp_kind == "handle"
    for name in TASK_NAMES:
        assert set(get_task(name).test_categories) <= set(CATEGORIES)


def test_unknown_task_names_the_choices():
    with pytest.raises(ParameterError, match="mug_rack, bowl_shelf, bottle_shelf, handle_grasp"):
        get_task("mug_shelf")
