"""The value-type helpers (read-only arrays, field checks) and the renderer's draw-list types."""

import numpy as np
import pytest

from handposture.errors import HandPostureError
from handposture.raster import DrawGroup, DrawItem, DrawKind, sort_draw_list
from handposture.values import (
    check_fields,
    freeze,
    frozen_array,
    is_count,
    is_number_at_least_zero,
    is_positive_number,
)
from handposture.visibility import label_items_for_visibility


def test_frozen_array_is_a_read_only_float_copy():
    source = [1, 2, 3]
    array = frozen_array(source)
    assert array.dtype == float and array.tolist() == [1.0, 2.0, 3.0]
    with pytest.raises(ValueError):
        array[0] = 5.0
    original = np.zeros(2)
    copy = frozen_array(original)
    original[0] = 1.0
    assert copy[0] == 0.0  # a copy, not a view


def test_freeze_makes_the_same_array_read_only():
    a = np.ones(3)
    assert freeze(a) is a
    assert not a.flags.writeable


@pytest.mark.parametrize("value, number, positive, count", [
    (0, True, False, True), (2, True, True, True), (0.5, True, True, False), (-1, False, False, False),
    (float("nan"), False, False, False), (float("inf"), False, False, False), (True, True, True, False),
    ("3", False, False, False),
])
def test_predicates(value, number, positive, count):
    assert is_number_at_least_zero(value) is number
    assert is_positive_number(value) is positive
    assert is_count(value) is count


def test_check_fields_names_the_first_bad_field():
    class Options:
        a, b, c = 1.0, -2.0, -3.0

    check_fields(Options(), ("a",), is_positive_number, "{name} bad: {value!r}", HandPostureError)
    with pytest.raises(HandPostureError, match=r"^b bad: -2.0$"):
        check_fields(Options(), ("a", "b", "c"), is_positive_number, "{name} bad: {value!r}",
                     HandPostureError)


def test_draw_list_sorts_by_group_then_far_to_near_keeping_ties():
    items = [DrawItem(DrawGroup.IN_FRONT, -0.3, DrawKind.PIECE, 0),
             DrawItem(DrawGroup.BEHIND_PALM, -0.2, DrawKind.TIP, 1),
             DrawItem(DrawGroup.PALM, 0.0, DrawKind.PALM, 0),
             DrawItem(DrawGroup.IN_FRONT, -0.5, DrawKind.MARKER, 2),
             DrawItem(DrawGroup.IN_FRONT, -0.3, DrawKind.PIECE, 1)]
    order = [(it.kind, it.index) for it in sort_draw_list(items)]
    assert order == [(DrawKind.TIP, 1), (DrawKind.PALM, 0), (DrawKind.MARKER, 2), (DrawKind.PIECE, 0),
                     (DrawKind.PIECE, 1)]


def test_label_items_for_visibility_start_at_the_first_sphere():
    items = [DrawItem(DrawGroup.BEHIND_PALM, -0.5, DrawKind.PIECE, 0),
             DrawItem(DrawGroup.PALM, 0.0, DrawKind.PALM, 0),
             DrawItem(DrawGroup.IN_FRONT, -0.4, DrawKind.MARKER, 1),
             DrawItem(DrawGroup.IN_FRONT, -0.3, DrawKind.PIECE, 3)]
    assert label_items_for_visibility(items) == items[2:]
    assert label_items_for_visibility(items[:2]) == []
