"""Batched least squares with and without the constraint f >= 0 (tendons only pull)."""

from __future__ import annotations

import itertools
import math
import operator
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._arrays import EPS


def least_squares(P: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Minimum-norm least-squares solution of P f = b: f = P^+ b, batched.

    P (..., n, m), b (..., n) -> f (..., m). This is the paper's "P^-1" in its eq. 22.
    """
    if P.size == 0:
        return (np.linalg.pinv(P) @ b[..., None])[..., 0]
    # np.linalg.pinv's steps with its default cutoff (1e-15 of the largest singular value), the
    # same bits, without its argument handling (a third of a single inverse call's linear algebra)
    u, s, vt = np.linalg.svd(P, full_matrices=False)
    large = s > 1e-15 * s.max(-1, keepdims=True)
    s_inv = np.divide(1.0, s, out=np.zeros_like(s), where=large)
    pinv = np.swapaxes(vt, -1, -2) @ (s_inv[..., None] * np.swapaxes(u, -1, -2))
    return (pinv @ b[..., None])[..., 0]


def _gram_two(A: list[list[float]]) -> tuple[float, float, float, float, float]:
    """The Gram matrix ``A^T A`` (g00, g01, g11) of n rows of two columns, with its trace and the
    smaller eigenvalue, det / lambda_max (no cancellation in the subtraction of the larger)."""
    g00 = sum(a * a for a, _ in A)
    g01 = sum(a * b for a, b in A)
    g11 = sum(b * b for _, b in A)
    tr = g00 + g11
    lam_max = 0.5 * tr + math.sqrt(0.25 * (g00 - g11) ** 2 + g01 * g01)
    lam_min = (g00 * g11 - g01 * g01) / lam_max if lam_max > 0.0 else 0.0
    return g00, g01, g11, tr, lam_min


def least_squares_one(A: list[list[float]], b: list[float]) -> list[float] | None:
    """:func:`least_squares` for one problem of two columns in plain floats, by the normal
    equations where ``A`` is well conditioned (``lambda_min(A^T A) > 1e-4 lambda_max``: the
    solve then loses at most about 1e4 eps: it agrees with the pseudo-inverse to about 1e-12
    relative); None otherwise, and for other column counts (the caller takes the array path)."""
    if not A or len(A[0]) != 2:
        return None
    g00, g01, g11, tr, lam_min = _gram_two(A)
    if not lam_min > 1e-4 * tr:
        return None
    h0 = sum(row[0] * y for row, y in zip(A, b, strict=True))
    h1 = sum(row[1] * y for row, y in zip(A, b, strict=True))
    det = g00 * g11 - g01 * g01
    return [(g11 * h0 - g01 * h1) / det, (g00 * h1 - g01 * h0) / det]


def surely_full_rank(A: list[list[float]]) -> bool:
    """``A`` (n rows of two columns) has no singular value within 1e-9 of the largest (+ 1), the
    null test of the co-contraction directions, and that is certain in plain floats: the smaller
    eigenvalue of ``A^T A`` exceeds 1e-10 of (its trace + 1), far beyond its round-off (a few eps
    of the trace). False when unsure, or for other column counts: the caller then runs the SVD."""
    if not A or len(A[0]) != 2:
        return False
    *_, tr, lam_min = _gram_two(A)
    return lam_min > 1e-10 * (tr + 1.0)


#: Most tendons for which the exact enumeration of column subsets runs (2^m batched solves);
#: from 4 on, SciPy's active-set ``nnls`` per case is quicker.
ENUMERATE_MAX = 3


def nonnegative_least_squares(P: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """argmin ||P f - b|| subject to f >= 0, batched: P (..., n, m), b (..., n) -> f (..., m),
    over the broadcast batch shape of P and b.

    The solution is the unconstrained least-squares solution on its set of positive components,
    so for up to :data:`ENUMERATE_MAX` tendons trying every subset of columns and keeping the
    feasible one of least residual is exact: 2^m small solves, all batched (m is 2 for the
    paper's element). More tendons go to SciPy's Lawson-Hanson ``nnls``, one case at a time.
    """
    m = P.shape[-1]
    batch = np.broadcast_shapes(P.shape[:-2], b.shape[:-1])
    if m > ENUMERATE_MAX:
        from scipy.optimize import nnls  # here: scipy.optimize takes a while to import

        n = P.shape[-2]
        flat_p = np.broadcast_to(P, batch + (n, m)).reshape(-1, n, m)
        flat_b = np.broadcast_to(b, batch + (n,)).reshape(-1, n)
        out = np.zeros((flat_b.shape[0], m))
        for i, (p_i, b_i) in enumerate(zip(flat_p, flat_b, strict=True)):
            out[i] = nnls(p_i, b_i)[0]
        return out.reshape(batch + (m,))
    best = np.zeros(batch + (m,))
    best_res = np.broadcast_to(np.linalg.norm(b, axis=-1), batch).copy()
    scale = np.linalg.norm(P, axis=(-2, -1)) * np.linalg.norm(b, axis=-1) + 1.0
    for r in range(1, m + 1):
        for cols in itertools.combinations(range(m), r):
            idx = list(cols)
            f_sub = least_squares(P[..., idx], b)
            f = np.zeros(batch + (m,))
            f[..., idx] = f_sub
            res = np.linalg.norm((P @ f[..., None])[..., 0] - b, axis=-1)
            feasible = np.all(f_sub >= -1e2 * EPS * scale[..., None], axis=-1)
            better = feasible & (res < best_res - 1e2 * EPS * scale)
            best = np.where(better[..., None], np.maximum(f, 0.0), best)
            best_res = np.where(better, res, best_res)
    return best


@dataclass(frozen=True)
class OneSidedRows:
    """Linear conditions ``g = b + s f`` on forces f, one row per joint, batched.

    Row i asks ``g_l = b_i + s_left_i . f <= 0`` (unless ``left_on`` is False) and
    ``g_r = b_i + s_right_i . f >= 0`` (unless ``right_on`` is False): for a smooth row
    (``s_left == s_right``) that is ``g = 0``; for a kink, zero inside ``[g_l, g_r]``; for a row
    held by a limit on one side, only the other inequality. Shapes: b, left_on, right_on
    (..., n); s_left, s_right (..., n, m).
    """

    b: NDArray[np.float64]
    s_left: NDArray[np.float64]
    s_right: NDArray[np.float64]
    left_on: NDArray[np.bool_]
    right_on: NDArray[np.bool_]

    @property
    def smooth(self) -> NDArray[np.bool_]:
        """Rows that are one equation: both sides asked and the slopes equal. A kink smaller
        than round-off is no kink (a transverse joint's one-sided slopes at the flat strip agree
        up to a few ulps)."""
        sl, sr = self.s_left, self.s_right
        same = np.abs(sl - sr) <= 1e3 * EPS * (np.abs(sl) + np.abs(sr) + 1.0)
        return self.left_on & self.right_on & np.all(same, axis=-1)

    def slopes(self, f: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(g_l, g_r) at forces f (..., m)."""
        return self.b + (self.s_left * f[..., None, :]).sum(-1), self.b + (
            self.s_right * f[..., None, :]
        ).sum(-1)

    def residuals(self, f: NDArray[np.float64]) -> NDArray[np.float64]:
        """Per-row residual ``max(g_l [left_on], -g_r [right_on], 0)``, (..., n)."""
        g_l, g_r = self.slopes(f)
        r = np.maximum(np.where(self.left_on, g_l, 0.0), np.where(self.right_on, -g_r, 0.0))
        return np.maximum(r, 0.0)

    def flattened(self) -> OneSidedRows:
        """Broadcast to the common batch shape, flattened to one batch axis."""
        batch = np.broadcast_shapes(self.b.shape[:-1], self.s_left.shape[:-2], self.left_on.shape[:-1])
        n, m = self.s_left.shape[-2:]

        def flat(a: NDArray[Any], tail: tuple[int, ...]) -> NDArray[Any]:
            return np.broadcast_to(a, batch + tail).reshape((-1,) + tail)

        return OneSidedRows(
            flat(self.b, (n,)),
            flat(self.s_left, (n, m)),
            flat(self.s_right, (n, m)),
            flat(self.left_on, (n,)),
            flat(self.right_on, (n,)),
        )

    def take(self, idx: NDArray[np.intp]) -> OneSidedRows:
        """Cases ``idx`` of a flattened set."""
        return OneSidedRows(
            self.b[idx], self.s_left[idx], self.s_right[idx], self.left_on[idx], self.right_on[idx]
        )


def nonnegative_one_sided_least_squares(rows: OneSidedRows) -> NDArray[np.float64]:
    """argmin over f >= 0 of the norm of ``rows.residuals(f)``, batched, shape (..., m).

    The objective is a convex piecewise quadratic; on each piece every inequality row is either
    violated on its left side, violated on its right side or satisfied, and the piece's quadratic
    is a non-negative least-squares problem on the rows it violates (plus every smooth row). Its
    minimiser satisfies the KKT conditions of the piece the true minimiser lies in, so solving
    every piece and keeping the least true objective is exact. Rows with a kink or a limit are
    few (joints held exactly flat, or on a limit), so the 3^K pieces are enumerated per group of
    cases with K such rows.
    """
    batch = np.broadcast_shapes(rows.b.shape[:-1], rows.s_left.shape[:-2], rows.left_on.shape[:-1])
    m = rows.s_left.shape[-1]
    fl = rows.flattened()
    smooth = fl.smooth
    constrained = ~smooth
    count = constrained.sum(-1)
    out = np.zeros((fl.b.shape[0], m))
    best = np.full(fl.b.shape[0], np.inf)
    for k in np.unique(count):
        cases = np.flatnonzero(count == k)
        sub = fl.take(cases)
        which = np.argsort(~constrained[cases], axis=-1, kind="stable")[:, :k]  # the K rows
        base = np.where(smooth[cases, :, None], sub.s_left, 0.0)
        pick = np.arange(cases.size)
        for combo in range(3**k):
            A = base.copy()
            for r in range(k):
                state = (combo // 3**r) % 3
                if state == 0:
                    continue
                col = which[:, r]
                src = sub.s_left if state == 1 else sub.s_right
                on = (sub.left_on if state == 1 else sub.right_on)[pick, col]
                A[pick, col] = np.where(on[:, None], src[pick, col], 0.0)
            y = np.where(np.any(A != 0.0, axis=-1), -sub.b, 0.0)
            f = nonnegative_least_squares(A, y)
            res = np.linalg.norm(sub.residuals(f), axis=-1)
            better = res < best[cases]
            out[cases[better]] = f[better]
            best[cases[better]] = res[better]
    # A piece whose quadratic has many minimisers (fewer independent rows than tendons) may hand
    # back one that leaves the piece, so the enumeration can miss forces that hold theta exactly.
    # Where it found none, a linear programme decides whether any f >= 0 satisfies every row.
    scale = np.abs(fl.b).sum(-1) + 1.0
    for c in np.flatnonzero(best > 1e-9 * scale):
        row = fl.take(np.array([c]))
        lp = _holding_forces_lp(row)
        if lp is not None:
            res = float(np.linalg.norm(row.residuals(lp[None]), axis=-1)[0])
            if res < best[c]:
                out[c], best[c] = lp, res
    return out.reshape(batch + (m,))


def _holding_forces_lp(row: OneSidedRows) -> NDArray[np.float64] | None:
    """The least total f >= 0 meeting every condition of one case exactly: ``g = 0`` on smooth
    rows, ``g_l <= 0`` and ``g_r >= 0`` on the others (where asked); None if there is none."""
    from scipy.optimize import linprog

    b, sl, sr = row.b[0], row.s_left[0], row.s_right[0]
    smooth = row.smooth[0]
    left, right = row.left_on[0] & ~smooth, row.right_on[0] & ~smooth
    a_ub = np.concatenate([sl[left], -sr[right]])
    b_ub = np.concatenate([-b[left], b[right]])
    res = linprog(
        np.ones(sl.shape[-1]),
        A_ub=a_ub if a_ub.size else None,
        b_ub=b_ub if b_ub.size else None,
        A_eq=sl[smooth] if smooth.any() else None,
        b_eq=-b[smooth] if smooth.any() else None,
        bounds=(0, None),
        method="highs",
    )
    if res.status != 0:
        return None
    # HiGHS meets the bounds to its feasibility tolerance (1e-7): a force of -1e-10 N is a zero.
    return np.maximum(res.x, 0.0)


def _solve_small(G: list[list[float]], h: list[float]) -> list[float] | None:
    """x with G x = h for a small symmetric positive definite G (Gaussian elimination with
    partial pivoting, plain floats); None when G is singular to round-off."""
    r = len(h)
    size = max((abs(v) for row in G for v in row), default=0.0)
    if r == 1:  # the steps below for one unknown
        return None if abs(G[0][0]) <= 1e3 * EPS * size or size == 0.0 else [h[0] / G[0][0]]
    a = [row[:] + [h[i]] for i, row in enumerate(G)]
    for c in range(r):
        p = max(range(c, r), key=lambda i: abs(a[i][c]))
        if abs(a[p][c]) <= 1e3 * EPS * size or size == 0.0:
            return None
        a[c], a[p] = a[p], a[c]
        for i in range(c + 1, r):
            q = a[i][c] / a[c][c]
            for k in range(c, r + 1):
                a[i][k] -= q * a[c][k]
    x = [0.0] * r
    for i in range(r - 1, -1, -1):
        x[i] = (a[i][r] - sum(a[i][k] * x[k] for k in range(i + 1, r))) / a[i][i]
    return x


def nonnegative_least_squares_one(A: list[list[float]], y: list[float]) -> list[float] | None:
    """:func:`nonnegative_least_squares` for one small problem in plain floats: A (n rows of m),
    y (n); the same enumeration of column subsets and the same tolerances, each subset's least
    squares by its normal equations. A subset whose normal matrix is singular to round-off is
    skipped for m <= 2 (its columns span one line or none, so its minimum-norm solution, which
    the batched path takes, reaches at best the residual of a single column, never less by the
    margin that counts as better); for more tendons the answer is then None (the caller takes
    the batched path)."""
    m = len(A[0])
    norm_a = math.sqrt(sum(v * v for row in A for v in row))
    norm_y = math.sqrt(sum(map(operator.mul, y, y)))
    scale = norm_a * norm_y + 1.0
    best, best_res = [0.0] * m, norm_y
    columns = list(zip(*A, strict=True))  # sums over the rows in order, as generator sums did
    gram = [[sum(map(operator.mul, a, b)) for b in columns] for a in columns]
    moment = [sum(map(operator.mul, a, y)) for a in columns]
    for r in range(1, m + 1):
        for cols in itertools.combinations(range(m), r):
            x = _solve_small([[gram[p][q] for q in cols] for p in cols], [moment[p] for p in cols])
            if x is None:
                if m <= 2:
                    continue
                return None
            f = [0.0] * m
            for c, v in zip(cols, x, strict=True):
                f[c] = v
            res = math.sqrt(
                sum((sum(map(operator.mul, row, f)) - yi) ** 2 for row, yi in zip(A, y, strict=True))
            )
            if all(v >= -1e2 * EPS * scale for v in x) and res < best_res - 1e2 * EPS * scale:
                best, best_res = [max(v, 0.0) for v in f], res
    return best
