"""The one-sided non-negative least squares behind inverse statics."""

from __future__ import annotations

import numpy as np
import pytest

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


def test_linear_programme_forces_are_never_negative(monkeypatch):
    # HiGHS meets f >= 0 only to its feasibility tolerance: the fuzz (with gravity) once got
    # -7.6e-10 N from it, which the next step refused as a pushing tendon. The answer is clipped.
    import types

    import scipy.optimize

    from selaxis._nnls import _holding_forces_lp

    rows = OneSidedRows(
        np.array([165.30707103]),
        np.array([[-3.21717349, -2.92948655]]),
        np.array([[-5.97266669, 2.81387539]]),
        np.array([True]),
        np.array([True]),
    )
    exact = _holding_forces_lp(rows)
    assert exact is not None and np.all(exact >= 0.0)
    g_l, g_r = rows.slopes(exact)
    assert g_l[0] <= 1e-9 and g_r[0] >= -1e-9  # the LP's forces meet both one-sided conditions

    def sloppy(*args, **kwargs):  # what HiGHS may return: a bound missed by round-off
        return types.SimpleNamespace(status=0, x=np.array([-7.6e-10, exact[1]]))

    monkeypatch.setattr(scipy.optimize, "linprog", sloppy)
    f = _holding_forces_lp(rows)
    assert f is not None and f[0] == 0.0 and f[1] == exact[1]


def test_no_holding_forces_gives_the_least_residual():
    # Both slopes push the same way whatever f >= 0 does: nothing holds the joint.
    rows = OneSidedRows(
        np.array([10.0]), np.array([[1.0, 2.0]]), np.array([[1.5, 2.5]]), np.array([True]), np.array([True])
    )
    f = nonnegative_one_sided_least_squares(rows)
    np.testing.assert_allclose(f, [0.0, 0.0], atol=1e-12)
    assert np.linalg.norm(rows.residuals(f)) == 10.0


def _brute_force_nnls(P, b):
    """Independent reference: every subset of columns by lstsq, the best feasible one."""
    import itertools

    m = P.shape[1]
    best, best_res = np.zeros(m), np.linalg.norm(b)
    for r in range(1, m + 1):
        for cols in itertools.combinations(range(m), r):
            x = np.linalg.lstsq(P[:, cols], b, rcond=None)[0]
            if np.all(x >= -1e-12):
                f = np.zeros(m)
                f[list(cols)] = np.maximum(x, 0.0)
                res = np.linalg.norm(P @ f - b)
                if res < best_res - 1e-12:
                    best, best_res = f, res
    return best


@pytest.mark.parametrize("m", [1, 2, 3, 4, 5])
def test_nonnegative_least_squares_enumerates_or_calls_scipy_exactly(m):
    from selaxis._nnls import ENUMERATE_MAX, nonnegative_least_squares

    rng = np.random.default_rng(m)
    P = rng.normal(size=(30, 6, m))
    b = rng.normal(size=(30, 6)) * 3.0
    got = nonnegative_least_squares(P, b)
    ref = np.array([_brute_force_nnls(p, y) for p, y in zip(P, b, strict=True)])
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9)
    assert (m > ENUMERATE_MAX) == (m >= 4)


@pytest.mark.parametrize("m", [2, 5])
def test_nonnegative_least_squares_broadcasts_like_its_batched_path(m):
    """One P for a batch of right-hand sides (the SciPy fallback used to broadcast b to P's batch
    shape, which fails for more right-hand sides than matrices), and the other way round."""
    from selaxis._nnls import nonnegative_least_squares

    rng = np.random.default_rng(7)
    P = rng.normal(size=(6, m))  # more rows than tendons: one minimiser
    b = rng.normal(size=(3, 2, 6))
    got = nonnegative_least_squares(P, b)
    assert got.shape == (3, 2, m)
    for idx in np.ndindex(3, 2):
        np.testing.assert_allclose(got[idx], _brute_force_nnls(P, b[idx]), rtol=0, atol=1e-9)
    many = nonnegative_least_squares(np.broadcast_to(P, (5, 6, m)), b[0, 0])
    assert many.shape == (5, m)
    np.testing.assert_allclose(many, np.broadcast_to(_brute_force_nnls(P, b[0, 0]), (5, m)), atol=1e-9)


def _two_columns(rng: np.random.Generator, n: int, sigma_min: float) -> np.ndarray:
    """An n x 2 matrix with singular values 1 and sigma_min, scaled by 10^[-3, 3]."""
    u, _ = np.linalg.qr(rng.normal(size=(n, 2)))
    v, _ = np.linalg.qr(rng.normal(size=(2, 2)))
    return 10.0 ** rng.uniform(-3, 3) * (u * np.array([1.0, sigma_min])) @ v.T


def test_plain_least_squares_of_two_columns_is_the_pseudo_inverse_where_it_answers():
    from selaxis._nnls import least_squares, least_squares_one

    rng = np.random.default_rng(8)
    answered = 0
    for _ in range(2000):
        n = int(rng.integers(2, 7))
        A = _two_columns(rng, n, 10.0 ** rng.uniform(-12, 0))
        b = rng.normal(size=n) * 10.0 ** rng.uniform(-2, 2)
        got = least_squares_one(A.tolist(), b.tolist())
        sv = np.linalg.svd(A, compute_uv=False)
        if got is None:
            assert sv[1] ** 2 <= 1.01e-4 * (sv**2).sum()  # refused only where ill conditioned
            continue
        answered += 1
        ref = least_squares(A, b)
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-11 * (np.abs(ref).max() + 1e-300))
    assert 200 < answered < 2000  # both branches ran
    assert least_squares_one([[1.0, 2.0, 3.0]], [1.0]) is None  # three columns: the array path


def test_a_certain_full_rank_has_no_null_direction_by_the_svd():
    from selaxis._nnls import surely_full_rank

    rng = np.random.default_rng(9)
    said = 0
    for _ in range(3000):
        A = _two_columns(rng, int(rng.integers(1, 6)), 10.0 ** rng.uniform(-14, 0))
        A[rng.random(A.shape[0]) < 0.2] = 0.0  # rows of joints that are not free and smooth
        sv = np.concatenate([np.linalg.svd(A, compute_uv=False), [0.0, 0.0]])[:2]
        null = sv <= 1e-9 * (sv.max() + 1.0)  # the test of _inverse._null_directions
        if surely_full_rank(A.tolist()):
            said += 1
            assert not null.any()
    assert said > 400
    assert not surely_full_rank([[1.0, 2.0], [2.0, 4.0]])  # parallel moment arms
    assert not surely_full_rank([[0.0, 0.0]])
