"""The one-sided non-negative least squares behind inverse statics."""

from __future__ import annotations

import numpy as np

from selaxis._nnls import OneSidedRows, nonnegative_one_sided_least_squares


def test_kink_row_whose_pieces_have_many_minimisers():
    # One joint held at a kink of V by two tendons (found by benchmarks/fuzz.py: a transverse
    # joint frozen about another line, back at zero summed bend). Each piece's quadratic has one
    # row and two unknowns; its least-squares minimiser can leave the piece, yet forces that meet
    # both one-sided conditions exist, e.g. f = (0, 60) N.
    b = np.array([165.30707103])
    s_left = np.array([[-3.21717349, -2.92948655]])
    s_right = np.array([[-5.97266669, 2.81387539]])
    on = np.array([True])
    rows = OneSidedRows(b, s_left, s_right, on, on)
    assert not rows.smooth[0]
    assert np.linalg.norm(rows.residuals(np.array([0.0, 60.0]))) == 0.0  # such forces exist
    f = nonnegative_one_sided_least_squares(rows)
    assert np.all(f >= 0.0)
    g_l, g_r = rows.slopes(f)
    assert g_l[0] <= 1e-9 and g_r[0] >= -1e-9
    assert np.linalg.norm(rows.residuals(f)) <= 1e-9


def test_no_holding_forces_gives_the_least_residual():
    # Both slopes push the same way whatever f >= 0 does: nothing holds the joint.
    rows = OneSidedRows(
        np.array([10.0]), np.array([[1.0, 2.0]]), np.array([[1.5, 2.5]]), np.array([True]), np.array([True])
    )
    f = nonnegative_one_sided_least_squares(rows)
    np.testing.assert_allclose(f, [0.0, 0.0], atol=1e-12)
    assert np.linalg.norm(rows.residuals(f)) == 10.0
