"""Body outlines and lattice lines in the reference (docs/model.md, "Geometry and kinematics"):
cut along the fold lines."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import selaxis
from selaxis.outlines import (
    body_outlines,
    body_polygons,
    fold_line_segment,
    lattice_lines,
    place_outlines,
    split_by_bodies,
)

ATOL = 1e-9
EL = selaxis.Element.default()
ALL_AXES = [np.array(a) for a in itertools.product(range(4), repeat=3)]


def _area(poly: np.ndarray) -> float:
    x, y = poly.T
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _same_vertices(a: np.ndarray, b: np.ndarray) -> bool:
    if a.shape != b.shape:
        return False
    return all(np.min(np.linalg.norm(b - p, axis=1)) < ATOL for p in a)


def test_diagonal_cuts_the_square_corner_to_corner():
    out = body_outlines(EL, (1, 0, 3))
    # Body 0 is the triangle above the +45 deg diagonal of segment 1, not a rectangle.
    assert _same_vertices(out[0], np.array([[0, -10], [20, 10], [0, 10]], float))
    assert _same_vertices(out[1], np.array([[0, -10], [30, -10], [30, 10], [20, 10]], float))
    assert _same_vertices(out[3], np.array([[50, -10], [60, -10], [60, 10], [50, 10]], float))


@pytest.mark.parametrize("axes", ALL_AXES, ids=lambda a: "".join(map(str, a)))
def test_outlines_tile_the_strip_and_hold_their_fixation_points(axes):
    out = body_outlines(EL, axes)
    assert len(out) == EL.n_segments + 1
    areas = [_area(p) for p in out]
    assert min(areas) > 0  # counter-clockwise, non-degenerate
    assert sum(areas) == pytest.approx(EL.length * EL.width, rel=1e-12)
    for k, poly in enumerate(out):
        for t in range(EL.n_tendons):
            p = EL.fixation_points[t, k, :2]
            edges = np.roll(poly, -1, axis=0) - poly
            cross = edges[:, 0] * (p[1] - poly[:, 1]) - edges[:, 1] * (p[0] - poly[:, 0])
            assert np.all(cross >= -ATOL), f"fixation point {k} not on body {k}"


@pytest.mark.parametrize("axes", ALL_AXES[::5], ids=lambda a: "".join(map(str, a)))
def test_neighbouring_bodies_share_exactly_the_fold_line(axes):
    out = body_outlines(EL, axes)
    for i in range(EL.n_segments):
        seg = fold_line_segment(EL, i, int(axes[i]))
        for b in (i, i + 1):
            for end in seg:
                assert np.min(np.linalg.norm(out[b] - end, axis=1)) < ATOL


def test_the_two_diagonals_mirror_each_other():
    for a, b in zip(body_outlines(EL, (1, 1, 1)), body_outlines(EL, (2, 2, 2)), strict=True):
        assert _same_vertices(a * [1, -1], b)


def test_lattice_lines_are_both_diagonals_and_the_transverse_line():
    lines = lattice_lines(EL)
    assert lines.shape == (3, 3, 2, 2)
    np.testing.assert_allclose(lines[1, 0], [[20, -10], [40, 10]], atol=ATOL)
    np.testing.assert_allclose(lines[1, 1], [[40, -10], [20, 10]], atol=ATOL)
    np.testing.assert_allclose(lines[1, 2], [[30, -10], [30, 10]], atol=ATOL)


def test_a_line_crossing_the_fold_splits_onto_both_bodies():
    out = body_outlines(EL, (3, 0, 0))
    pieces = split_by_bodies(out, lattice_lines(EL)[0, 0])
    assert [b for b, _ in pieces] == [0, 1]
    np.testing.assert_allclose(pieces[0][1], [[0, -10], [10, 0]], atol=ATOL)
    np.testing.assert_allclose(pieces[1][1], [[10, 0], [20, 10]], atol=ATOL)


@settings(max_examples=30, deadline=None)
@given(
    st.sampled_from(ALL_AXES),
    st.lists(st.floats(-2.5, 2.5), min_size=3, max_size=3),
)
def test_bending_moves_outlines_rigidly(axes, theta):
    ref = body_outlines(EL, axes)
    bent = body_polygons(EL, axes, theta, z=2.5)
    poses = selaxis.forward_kinematics(EL, axes, theta)
    again = place_outlines(ref, poses.bodies, 2.5)
    for r, b, c in zip(ref, bent, again, strict=True):
        np.testing.assert_allclose(b, c, atol=ATOL)
        d_ref = np.linalg.norm(r[:, None] - r[None], axis=-1)
        d_bent = np.linalg.norm(b[:, None] - b[None], axis=-1)
        np.testing.assert_allclose(d_bent, d_ref, atol=1e-9)
    # The fold line lies on the joint's rotation axis: both neighbours carry it to the same place.
    for i in range(EL.n_segments):
        seg = np.column_stack([fold_line_segment(EL, i, int(axes[i])), [0.0, 0.0]])
        a = seg @ poses.bodies[i, :3, :3].T + poses.bodies[i, :3, 3]
        b = seg @ poses.bodies[i + 1, :3, :3].T + poses.bodies[i + 1, :3, 3]
        np.testing.assert_allclose(a, b, atol=1e-9)


def test_longer_elements_and_zero_angles():
    el = selaxis.Element.uniform(5, length=15.0)
    out = body_outlines(el, (3, 3, 1, 0, 2))
    assert sum(_area(p) for p in out) == pytest.approx(el.length * el.width)
    flat = body_polygons(el, (3, 3, 1, 0, 2), np.zeros(5))
    for r, f in zip(out, flat, strict=True):
        np.testing.assert_allclose(f[:, :2], r, atol=ATOL)
        np.testing.assert_allclose(f[:, 2], 0.0, atol=ATOL)


@pytest.mark.parametrize(
    "call, word",
    [
        (lambda: body_outlines(EL, [[1, 0, 3], [0, 0, 0]]), "axes"),
        (lambda: body_outlines(EL, (1, 0)), "axes"),
        (lambda: body_outlines(EL, (1, 0, 4)), "axes"),
        (lambda: body_polygons(EL, (1, 0, 3), np.zeros((2, 3))), "theta"),
        (lambda: fold_line_segment(EL, 3, 1), "segment"),
        # A fold line that would leave its segment (and cross a neighbour's) is refused up front.
        (
            lambda: selaxis.Element.uniform(
                5, length=15.0, candidates=[selaxis.FoldLine.from_degrees(45.0, 27.0)]
            ),
            "leaves segment",
        ),
        (lambda: fold_line_segment(EL, 0, 4), "index"),
        (lambda: place_outlines(body_outlines(EL, (0, 0, 0)), np.zeros((3, 4, 4))), "bodies"),
    ],
)
def test_bad_input_names_the_argument(call, word):
    with pytest.raises(selaxis.InputError, match=word):
        call()


def test_lattice_lines_name_a_missing_element():
    with pytest.raises(selaxis.InputError, match="^element must be an Element, got NoneType$"):
        lattice_lines(None)  # type: ignore[arg-type]
