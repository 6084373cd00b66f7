"""Tables of an element's geometry are shared by elements that differ only in stiffness (a
calibration's trial elements), and each is the table built afresh for either element."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import selaxis as sx
from selaxis import contact, tendons
from selaxis._parameters import parameter_set

EL = sx.Element.default()
#: The same geometry, other stiffnesses and stds (what a calibration evaluates).
STIFFER = parameter_set(EL, geometry=False).apply(np.array([31.0, 22.0, 17.0, 140.0]), np.ones(4))
TABLES = [
    (contact._slabs, ((1, 2, 3),)),
    (contact._line_ids, ()),
    (contact._body_table, ()),
    (contact._flat_gaps, ()),
    (contact._build_tables, ()),
    (tendons._reference_table, ("wrap",)),
    (tendons._axis_terms, ()),
]


def _same(a, b):
    """Equal values, element by element, through tuples, dataclasses and arrays."""
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and a.shape == b.shape and np.array_equal(a, b, equal_nan=True)
    if dataclasses.is_dataclass(a):
        return type(a) is type(b) and all(
            _same(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a)
        )
    if hasattr(a, "__dict__") and not isinstance(a, type):
        return type(a) is type(b) and _same(vars(a), vars(b))
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (tuple, list)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return a == b


def test_stiffness_is_not_geometry():
    assert STIFFER != EL and STIFFER.geometry_key == EL.geometry_key
    for change in ({"thickness": 6.0}, {"width": 19.0}, {"segment_lengths": (21.0, 22.0, 21.0)}):
        assert dataclasses.replace(EL, **change).geometry_key != EL.geometry_key, change
    turned = [list(g) for g in EL.candidates]
    turned[1][0] = dataclasses.replace(turned[1][0], angle=turned[1][0].angle + 0.1)
    assert dataclasses.replace(EL, candidates=turned).geometry_key != EL.geometry_key


@pytest.mark.parametrize(("table", "args"), TABLES, ids=lambda t: getattr(t, "__name__", ""))
def test_geometry_tables_are_shared_and_stiffness_free(table, args):
    """One table for both elements, and it is what either element builds from scratch (so the
    table does not depend on what the key leaves out)."""
    shared = table(EL, *args)
    assert table(STIFFER, *args) is shared
    assert _same(table.__wrapped__(STIFFER, *args), shared)
    longer = dataclasses.replace(EL, segment_lengths=(21.0, 22.0, 21.0))
    if table is not contact._line_ids:  # (fold-line ids depend on the angles alone)
        assert not _same(table(longer, *args), shared)


def test_cache_clear_and_size():
    tendons._reference_table.cache_clear()
    first = tendons._reference_table(EL, "wrap")
    tendons._reference_table.cache_clear()
    again = tendons._reference_table(EL, "wrap")
    assert again is not first and _same(again, first)
    for k in range(70):  # more geometries than the cache keeps (64): the first is evicted
        tendons._reference_table(dataclasses.replace(EL, width=20.0 - 0.01 * (k + 1)), "wrap")
    assert tendons._reference_table(EL, "wrap") is not again


def test_clear_all_empties_every_geometry_cache():
    from selaxis import _geometry_cache

    before = [table(EL, *args) for table, args in TABLES]
    _geometry_cache.clear_all()
    after = [table(EL, *args) for table, args in TABLES]
    assert all(a is not b and _same(a, b) for a, b in zip(after, before, strict=True))


def test_kept_values_are_made_once_per_element_and_key():
    """:func:`selaxis._geometry_cache.kept`: one make per (element, key), none shared between two
    equal elements (a value of the element itself), and at most ``limit`` keys."""
    from selaxis._geometry_cache import kept

    a, b = sx.Element.default(), sx.Element.default()
    made: list[tuple[int, object]] = []

    def get(el, key, limit=None):
        return kept(el, "_test_kept", key, lambda: made.append((id(el), key)) or (id(el), key), limit)

    first = get(a, "x")
    assert get(a, "x") is first and first == (id(a), "x") and made == [(id(a), "x")]
    assert get(b, "x") == (id(b), "x") and len(made) == 2
    get(a, None)
    assert len(made) == 3 and set(a.__dict__["_test_kept"]) == {"x", None}
    for key in range(3):
        get(b, key, limit=2)
    # b held "x", then "x" and 0 (the limit); 1 emptied it first, and 2 joined 1
    assert list(b.__dict__["_test_kept"]) == [1, 2] and len(made) == 6
    # the library's per-element caches go through it: the flat reference is one object per element
    flat_a = sx.FrozenShape.flat(a)
    assert sx.FrozenShape.flat(a) is flat_a and sx.FrozenShape.flat(b) is not flat_a
