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
