"""The self-contact check of :mod:`selaxis.contact` compiled by Numba, parallel over cases.

One pass per case: the body poses (the product of the joint rotations, frozen reference included,
as :func:`selaxis.kinematics._chain`), then for every pair of non-adjacent bodies a bounding-sphere
test and, only where the spheres come within ``margin``, the separating-axis test of the two slabs
(face normals first, the edge-edge axes only where no face axis separates by more than ``close``).
Imported only when the compiled check first runs; cached on disk like :mod:`selaxis._kernel_jit`.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from ._kernel_jit import announce


@numba.njit(cache=True, error_model="numpy")
def _bodies(
    ax: Any, th: Any, fz: Any, has_fz: Any, W: Any, W2: Any, q: Any, R: Any, p: Any
) -> None:  # pragma: no cover
    """Poses of the N + 1 bodies of one case into R (N + 1, 3, 3) and p (N + 1, 3)."""
    n = ax.shape[0]
    for a in range(3):
        p[0, a] = 0.0
        for b in range(3):
            R[0, a, b] = 1.0 if a == b else 0.0
    Ri = np.empty((3, 3))
    Rf = np.empty((3, 3))
    t = np.empty(3)
    for i in range(n):
        s, c = np.sin(th[i]), 1.0 - np.cos(th[i])
        k = ax[i]
        for a in range(3):
            for b in range(3):
                Ri[a, b] = (1.0 if a == b else 0.0) + s * W[i, k, a, b] + c * W2[i, k, a, b]
        if has_fz:
            for a in range(3):
                for b in range(3):
                    Rf[a, b] = Ri[a, 0] * fz[i, 0, b] + Ri[a, 1] * fz[i, 1, b] + Ri[a, 2] * fz[i, 2, b]
            for a in range(3):
                for b in range(3):
                    Ri[a, b] = Rf[a, b]
        for a in range(3):
            t[a] = q[i, a] - (Ri[a, 0] * q[i, 0] + Ri[a, 1] * q[i, 1] + Ri[a, 2] * q[i, 2])
        for a in range(3):
            p[i + 1, a] = p[i, a] + R[i, a, 0] * t[0] + R[i, a, 1] * t[1] + R[i, a, 2] * t[2]
            for b in range(3):
                R[i + 1, a, b] = R[i, a, 0] * Ri[0, b] + R[i, a, 1] * Ri[1, b] + R[i, a, 2] * Ri[2, b]


@numba.njit(cache=True, error_model="numpy")
def _rotate(R: Any, v: Any, out: Any) -> None:  # pragma: no cover - compiled
    for a in range(3):
        out[a] = R[a, 0] * v[0] + R[a, 1] * v[1] + R[a, 2] * v[2]


@numba.njit(cache=True, error_model="numpy")
def _axis_gap(nx: Any, ny: Any, nz: Any, va: Any, ka: Any, vb: Any, kb: Any) -> Any:  # pragma: no cover
    """Gap between the projections of two placed vertex sets on the axis (nx, ny, nz)."""
    lo_a, hi_a, lo_b, hi_b = np.inf, -np.inf, np.inf, -np.inf
    for j in range(ka):
        d = nx * va[j, 0] + ny * va[j, 1] + nz * va[j, 2]
        lo_a, hi_a = min(lo_a, d), max(hi_a, d)
    for j in range(kb):
        d = nx * vb[j, 0] + ny * vb[j, 1] + nz * vb[j, 2]
        lo_b, hi_b = min(lo_b, d), max(hi_b, d)
    return max(lo_b - hi_a, lo_a - hi_b)


@numba.njit(cache=True, error_model="numpy")
def _sat(
    Ra: Any,
    pa: Any,
    Va: Any,
    ka: Any,
    Na: Any,
    na: Any,
    Ea: Any,
    ea: Any,
    Rb: Any,
    pb: Any,
    Vb: Any,
    kb: Any,
    Nb: Any,
    nb: Any,
    Eb: Any,
    eb: Any,
    close: Any,
    va: Any,
    vb: Any,
    tmp: Any,
    tmp2: Any,
) -> Any:  # pragma: no cover - compiled
    """Separation phi of two placed slabs (the separating-axis test of contact.py)."""
    for j in range(ka):
        _rotate(Ra, Va[j], tmp)
        for a in range(3):
            va[j, a] = tmp[a] + pa[a]
    for j in range(kb):
        _rotate(Rb, Vb[j], tmp)
        for a in range(3):
            vb[j, a] = tmp[a] + pb[a]
    best = -np.inf
    for j in range(na):
        _rotate(Ra, Na[j], tmp)
        best = max(best, _axis_gap(tmp[0], tmp[1], tmp[2], va, ka, vb, kb))
    for j in range(nb):
        _rotate(Rb, Nb[j], tmp)
        best = max(best, _axis_gap(tmp[0], tmp[1], tmp[2], va, ka, vb, kb))
    if best > close:
        return best
    for i in range(ea):
        _rotate(Ra, Ea[i], tmp)
        for j in range(eb):
            _rotate(Rb, Eb[j], tmp2)
            cx = tmp[1] * tmp2[2] - tmp[2] * tmp2[1]
            cy = tmp[2] * tmp2[0] - tmp[0] * tmp2[2]
            cz = tmp[0] * tmp2[1] - tmp[1] * tmp2[0]
            norm = np.sqrt(cx * cx + cy * cy + cz * cz)
            if norm > 1e3 * 2.220446049250313e-16:  # parallel edges give no axis
                best = max(best, _axis_gap(cx / norm, cy / norm, cz / norm, va, ka, vb, kb))
    return best


@numba.njit(cache=True, error_model="numpy")
def _key(ax: Any, b: Any, n: Any) -> Any:  # pragma: no cover - compiled
    """Table indices of body b: the axes of the fold lines on its proximal and distal side."""
    return (ax[b - 1] if b > 0 else 0), (ax[b] if b < n else 0)


def _run(
    ax: Any,
    gax: Any,
    th: Any,
    fz: Any,
    has_fz: Any,
    W: Any,
    W2: Any,
    q: Any,
    tab: Any,
    pairs: Any,
    flat_gap: Any,
    reach: Any,
    flat_tol: Any,
    margin: Any,
    close: Any,
    out: Any,
) -> None:  # pragma: no cover - compiled
    """phi (M, P) of every case and checked pair; +inf where a pair touches in the flat strip.
    Where a lower bound exceeds ``margin`` it is returned instead: first the flat separation less
    the largest motion the joints between the bodies allow (``reach[i]`` mm per rad of joint i),
    then the bounding spheres' gap (the poses are computed only when needed)."""
    V, nv, Nr, nn, Ed, ne, cen, rad = tab
    m_cases, n = ax.shape
    n_pairs = pairs.shape[0]
    k_max = V.shape[3]
    for m in numba.prange(m_cases):
        R = np.empty((n + 1, 3, 3))
        p = np.empty((n + 1, 3))
        va = np.empty((k_max, 3))
        vb = np.empty((k_max, 3))
        tmp = np.empty(3)
        tmp2 = np.empty(3)
        ca = np.empty(3)
        cb = np.empty(3)
        # How far each joint has turned from the flat strip (frozen rotation included).
        turn = np.empty(n)
        for i in range(n):
            turn[i] = abs(th[m, i])
            if has_fz > 0:
                f = fz[m, i]
                turn[i] += np.arccos(min(1.0, max(-1.0, 0.5 * (f[0, 0] + f[1, 1] + f[2, 2] - 1.0))))
        posed = False
        for k in range(n_pairs):
            a, b = pairs[k, 0], pairs[k, 1]
            a0, a1 = _key(gax[m], a, n)
            b0, b1 = _key(gax[m], b, n)
            flat = flat_gap[k, a0, a1, b0, b1]
            if flat <= flat_tol:  # the pair meets in the flat strip: not a contact
                out[m, k] = np.inf
                continue
            # The joints between the bodies move b, relative to a, by at most turn * reach each.
            moved = 0.0
            for i in range(a, b):
                moved += turn[i] * reach[i]
            if flat - moved > margin:
                out[m, k] = flat - moved
                continue
            if not posed:
                _bodies(ax[m], th[m], fz[m * has_fz], has_fz > 0, W, W2, q, R, p)
                posed = True
            _rotate(R[a], cen[a, a0, a1], ca)
            _rotate(R[b], cen[b, b0, b1], cb)
            d = 0.0
            for c in range(3):
                d += (ca[c] + p[a, c] - cb[c] - p[b, c]) ** 2
            gap = np.sqrt(d) - rad[a, a0, a1] - rad[b, b0, b1]
            if gap > margin:
                out[m, k] = gap
                continue
            out[m, k] = _sat(
                R[a], p[a], V[a, a0, a1], nv[a, a0, a1], Nr[a, a0, a1], nn[a, a0, a1], Ed[a, a0, a1],
                ne[a, a0, a1], R[b], p[b], V[b, b0, b1], nv[b, b0, b1], Nr[b, b0, b1], nn[b, b0, b1],
                Ed[b, b0, b1], ne[b, b0, b1], close, va, vb, tmp, tmp2,
            )  # fmt: skip


@numba.njit(cache=True, error_model="numpy")
def _flat_pairs(tab: Any, pairs: Any, flat_tol: Any, out: Any) -> None:  # pragma: no cover
    """out[k, a0, a1, b0, b1]: the separation of pair k with those fold lines in the flat strip
    (the bounding spheres' gap where that exceeds ``flat_tol``, else the slabs')."""
    V, nv, Nr, nn, Ed, ne, cen, rad = tab
    c = V.shape[1]
    k_max = V.shape[3]
    I3 = np.eye(3)
    z3 = np.zeros(3)
    va = np.empty((k_max, 3))
    vb = np.empty((k_max, 3))
    tmp = np.empty(3)
    tmp2 = np.empty(3)
    for k in range(pairs.shape[0]):
        a, b = pairs[k, 0], pairs[k, 1]
        for a0 in range(c):
            for a1 in range(c):
                for b0 in range(c):
                    for b1 in range(c):
                        if nv[a, a0, a1] == 0 or nv[b, b0, b1] == 0:
                            continue
                        d = cen[a, a0, a1] - cen[b, b0, b1]
                        flat = np.sqrt((d * d).sum()) - rad[a, a0, a1] - rad[b, b0, b1]
                        if flat <= flat_tol:
                            flat = _sat(
                                I3, z3, V[a, a0, a1], nv[a, a0, a1], Nr[a, a0, a1], nn[a, a0, a1],
                                Ed[a, a0, a1], ne[a, a0, a1], I3, z3, V[b, b0, b1], nv[b, b0, b1],
                                Nr[b, b0, b1], nn[b, b0, b1], Ed[b, b0, b1], ne[b, b0, b1], np.inf,
                                va, vb, tmp, tmp2,
                            )  # fmt: skip
                        out[k, a0, a1, b0, b1] = flat


def flat_pairs(tab: tuple[NDArray[np.float64] | NDArray[np.int64], ...], pairs: NDArray[np.int64],
               flat_tol: float) -> NDArray[np.float64]:  # fmt: skip
    """The separation of every pair in the flat strip, per pair of fold lines of each body (see
    :func:`_flat_pairs`), shape (P, C, C, C, C)."""
    c = tab[0].shape[1]
    out = np.full((pairs.shape[0], c, c, c, c), np.inf)
    announce(_flat_pairs, 4, "the contact check")
    _flat_pairs(tab, pairs, flat_tol, out)
    return out


#: Cases from which the check runs on threads.
PARALLEL_CASES = 2000

run_parallel = numba.njit(parallel=True, cache=True, error_model="numpy")(_run)
run_serial = numba.njit(cache=True, error_model="numpy")(_run)


def separations(
    ax: NDArray[np.int64],
    gax: NDArray[np.int64],
    th: NDArray[np.float64],
    fz: NDArray[np.float64] | None,
    W: NDArray[np.float64],
    W2: NDArray[np.float64],
    q: NDArray[np.float64],
    tab: tuple[NDArray[np.float64] | NDArray[np.int64], ...],
    pairs: NDArray[np.int64],
    flat_gap: NDArray[np.float64],
    reach: NDArray[np.float64],
    flat_tol: float,
    margin: float,
    close: float,
) -> NDArray[np.float64]:
    """phi (M, P) for flat rows ``ax``, ``th`` (M, N) and frozen rotations ``fz`` (M, N, 3, 3) or
    None; ``gax`` the line ids of ``ax`` and ``tab`` the body table of
    :func:`selaxis.contact._body_table`."""
    m_cases = ax.shape[0]
    out = np.empty((m_cases, pairs.shape[0]))
    if m_cases == 0 or pairs.shape[0] == 0:
        return out
    fn = run_parallel if m_cases >= PARALLEL_CASES else run_serial
    announce(fn, 4, "the contact check")
    has_fz = 0 if fz is None else 1
    fz_a = np.ascontiguousarray(fz) if fz is not None else np.zeros((1, ax.shape[1], 3, 3))
    fn(
        np.ascontiguousarray(ax, dtype=np.int64),
        np.ascontiguousarray(gax, dtype=np.int64),
        np.ascontiguousarray(th, dtype=np.float64),
        fz_a,
        has_fz,
        W,
        W2,
        q,
        tab,
        pairs,
        flat_gap,
        reach,
        flat_tol,
        margin,
        close,
        out,
    )
    return out


@numba.njit(cache=True, error_model="numpy")
def _feature_gaps(
    ax: Any,
    gax: Any,
    th: Any,
    steps: Any,
    fz: Any,
    has_fz: Any,
    W: Any,
    W2: Any,
    q: Any,
    V: Any,
    Nr: Any,
    Ed: Any,
    pairs: Any,
    slot_start: Any,
    slot: Any,
    out: Any,
) -> None:  # pragma: no cover - compiled
    """out[s, j]: the gap ``sign * n . (y_v - x_u)`` of contact point s (the rows of ``slot``:
    pair, axis kind, face or edge i, edge j, sign, vertex u, vertex v; those of case c from
    ``slot_start[c]``) at the angles ``th[c] + steps[j]``."""
    m_cases, n = ax.shape
    R = np.empty((n + 1, 3, 3))
    p = np.empty((n + 1, 3))
    x = np.empty(3)
    y = np.empty(3)
    e1 = np.empty(3)
    e2 = np.empty(3)
    t = np.empty(n)
    for c in range(m_cases):
        if slot_start[c + 1] == slot_start[c]:
            continue
        for j in range(steps.shape[0]):
            for i in range(n):
                t[i] = th[c, i] + steps[j, i]
            _bodies(ax[c], t, fz[c * has_fz], has_fz > 0, W, W2, q, R, p)
            for s in range(slot_start[c], slot_start[c + 1]):
                k, kind, fi, fj, u, v = slot[s, 0], slot[s, 1], slot[s, 2], slot[s, 3], slot[s, 5], slot[s, 6]
                a, b = pairs[k, 0], pairs[k, 1]
                a0, a1 = _key(gax[c], a, n)
                b0, b1 = _key(gax[c], b, n)
                _rotate(R[a], V[a, a0, a1, u], x)
                _rotate(R[b], V[b, b0, b1, v], y)
                if kind == 0:
                    _rotate(R[a], Nr[a, a0, a1, fi], e1)
                elif kind == 1:
                    _rotate(R[b], Nr[b, b0, b1, fi], e1)
                else:
                    _rotate(R[a], Ed[a, a0, a1, fi], e2)
                    _rotate(R[b], Ed[b, b0, b1, fj], x)  # (x is free until re-placed below)
                    cx = e2[1] * x[2] - e2[2] * x[1]
                    cy = e2[2] * x[0] - e2[0] * x[2]
                    cz = e2[0] * x[1] - e2[1] * x[0]
                    norm = max(np.sqrt(cx * cx + cy * cy + cz * cz), 2.220446049250313e-16)
                    e1[0], e1[1], e1[2] = cx / norm, cy / norm, cz / norm
                    _rotate(R[a], V[a, a0, a1, u], x)
                gap = 0.0
                for d in range(3):
                    gap += (y[d] + p[b, d] - x[d] - p[a, d]) * e1[d]
                out[s, j] = slot[s, 4] * gap


def feature_gaps(
    ax: NDArray[np.int64],
    gax: NDArray[np.int64],
    th: NDArray[np.float64],
    steps: NDArray[np.float64],
    fz: NDArray[np.float64] | None,
    W: NDArray[np.float64],
    W2: NDArray[np.float64],
    q: NDArray[np.float64],
    tab: tuple[NDArray[np.float64] | NDArray[np.int64], ...],
    pairs: NDArray[np.int64],
    slot_start: NDArray[np.int64],
    slot: NDArray[np.int64],
) -> NDArray[np.float64]:
    """The contact-point gaps (S, J) of :func:`_feature_gaps` for cases (M, N), angle steps
    (J, N) and frozen rotations ``fz`` (M, N, 3, 3) or None."""
    out = np.zeros((slot.shape[0], steps.shape[0]))
    if slot.shape[0] == 0:
        return out
    announce(_feature_gaps, 4, "the contact check")
    has_fz = 0 if fz is None else 1
    fz_a = np.ascontiguousarray(fz) if fz is not None else np.zeros((1, ax.shape[1], 3, 3))
    _feature_gaps(
        np.ascontiguousarray(ax, dtype=np.int64), np.ascontiguousarray(gax, dtype=np.int64),
        np.ascontiguousarray(th), np.ascontiguousarray(steps), fz_a, has_fz, W, W2, q, tab[0], tab[2],
        tab[4], pairs, np.ascontiguousarray(slot_start), np.ascontiguousarray(slot), out,
    )  # fmt: skip
    return out
