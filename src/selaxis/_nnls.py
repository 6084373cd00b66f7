"""Batched least squares with and without the constraint f >= 0 (tendons only pull)."""

from __future__ import annotations

import itertools

import numpy as np
from numpy.typing import NDArray

from ._arrays import EPS


def least_squares(P: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Minimum-norm least-squares solution of P f = b: f = P^+ b, batched.

    P (..., n, m), b (..., n) -> f (..., m). This is the paper's "P^-1" in its eq. 22.
    """
    return (np.linalg.pinv(P) @ b[..., None])[..., 0]


def nonnegative_least_squares(P: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """argmin ||P f - b|| subject to f >= 0, batched, exact for a few tendons.

    The solution is the unconstrained least-squares solution on its set of positive components, so
    trying every subset of columns and keeping the feasible one of least residual is exact; with m
    tendons that is 2^m small solves, all batched (m is 2 for the paper's element).
    """
    m = P.shape[-1]
    if m > 10:
        from scipy.optimize import nnls

        flatP = P.reshape((-1,) + P.shape[-2:])
        flatb = np.broadcast_to(b, P.shape[:-1]).reshape(-1, P.shape[-2])
        out = np.stack([nnls(Pi, bi)[0] for Pi, bi in zip(flatP, flatb, strict=True)])
        return out.reshape(P.shape[:-2] + (m,))
    batch = np.broadcast_shapes(P.shape[:-2], b.shape[:-1])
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


def one_sided_residuals(
    b: NDArray[np.float64],
    s_left: NDArray[np.float64],
    s_right: NDArray[np.float64],
    left_on: NDArray[np.bool_],
    right_on: NDArray[np.bool_],
    f: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Per-row residual ``max(g_l [left_on], -g_r [right_on], 0)`` of ``g = b + s f``, (..., n).

    Row i asks ``g_l = b_i + s_left_i . f <= 0`` (unless ``left_on`` is False) and
    ``g_r = b_i + s_right_i . f >= 0`` (unless ``right_on`` is False): for a smooth row
    (``s_left == s_right``) that is ``g = 0``; for a kink, zero inside ``[g_l, g_r]``; for a row
    held by a limit on one side, only the other inequality.
    """
    g_l = b + (s_left * f[..., None, :]).sum(-1)
    g_r = b + (s_right * f[..., None, :]).sum(-1)
    r = np.maximum(np.where(left_on, g_l, 0.0), np.where(right_on, -g_r, 0.0))
    return np.maximum(r, 0.0)


def nonnegative_one_sided_least_squares(
    b: NDArray[np.float64],
    s_left: NDArray[np.float64],
    s_right: NDArray[np.float64],
    left_on: NDArray[np.bool_],
    right_on: NDArray[np.bool_],
) -> NDArray[np.float64]:
    """argmin over f >= 0 of the norm of :func:`one_sided_residuals`, batched: (..., n), (..., n, m).

    The objective is a convex piecewise quadratic; on each piece every inequality row is either
    violated on its left side, violated on its right side or satisfied, and the piece's quadratic
    is a non-negative least-squares problem on the rows it violates (plus every smooth row). Its
    minimiser satisfies the KKT conditions of the piece the true minimiser lies in, so solving
    every piece and keeping the least true objective is exact. Rows with a kink or a limit are
    few (joints held exactly flat, or on a limit), so the 3^K pieces are enumerated per group of
    cases with K such rows.
    """
    batch = np.broadcast_shapes(b.shape[:-1], s_left.shape[:-2], left_on.shape[:-1])
    n, m = s_left.shape[-2:]
    flat = lambda a, tail: np.broadcast_to(a, batch + tail).reshape((-1,) + tail)  # noqa: E731
    b_, sl, sr = flat(b, (n,)), flat(s_left, (n, m)), flat(s_right, (n, m))
    lo_on, ro_on = flat(left_on, (n,)), flat(right_on, (n,))
    # A kink smaller than round-off is no kink (a transverse joint's one-sided slopes at the flat
    # strip agree up to a few ulps).
    same = np.abs(sl - sr) <= 1e3 * EPS * (np.abs(sl) + np.abs(sr) + 1.0)
    smooth = lo_on & ro_on & np.all(same, axis=-1)
    constrained = ~smooth
    count = constrained.sum(-1)
    out = np.zeros((b_.shape[0], m))
    best = np.full(b_.shape[0], np.inf)
    for k in np.unique(count):
        rows = np.flatnonzero(count == k)
        which = np.argsort(~constrained[rows], axis=-1, kind="stable")[:, :k]  # the K rows
        base = np.where(smooth[rows, :, None], sl[rows], 0.0)
        for combo in range(3**k):
            A = base.copy()
            for r in range(k):
                state = (combo // 3**r) % 3
                if state == 0:
                    continue
                col = which[:, r]
                pick = np.arange(rows.size)
                src = sl if state == 1 else sr
                on = (lo_on if state == 1 else ro_on)[rows, col]
                A[pick, col] = np.where(on[:, None], src[rows, col], 0.0)
            y = np.where(np.any(A != 0.0, axis=-1), -b_[rows], 0.0)
            f = nonnegative_least_squares(A, y)
            res = np.linalg.norm(
                one_sided_residuals(b_[rows], sl[rows], sr[rows], lo_on[rows], ro_on[rows], f), axis=-1
            )
            better = res < best[rows]
            out[rows[better]] = f[better]
            best[rows[better]] = res[better]
    return out.reshape(batch + (m,))
