"""The self-contact check of :mod:`selaxis.contact` compiled by Numba, parallel over cases.

One pass per case: the body poses (the product of the joint rotations, frozen reference included,
as :func:`selaxis.kinematics._chain`), then for every pair of non-adjacent bodies a bound from the
flat strip and the joints' turn, a bounding-sphere test and, only where those come within
``margin``, the separating-axis test of the two slabs (face normals first, the edge-edge axes only
where no face axis separates by more than ``close``). Each slab is placed once per case, at its
first pair that needs it; the work arrays are allocated once per block of cases.

A yes/no answer (``verdict``, :func:`interpenetrating`) stops a case at its first interpenetrating
pair and a pair at its first axis that separates by ``stop`` (``-CONTACT_TOL * length``) or more,
and first tries the two top faces' normals without placing the slabs: the same verdict as phi's,
as phi is the maximum over the axes and each shortcut proves a pair apart.
Imported only when the compiled check first runs; cached on disk like :mod:`selaxis._kernel_jit`.
"""

from __future__ import annotations

import types
from typing import Any, NamedTuple

import numba
import numpy as np
from numpy.typing import NDArray

from ._kernel_jit import announce


@numba.njit(cache=True, error_model="numpy")
def _bodies_into(
    ax: Any, th: Any, fz: Any, has_fz: Any, W: Any, W2: Any, q: Any, R: Any, p: Any, Ri: Any, Rf: Any, t: Any
) -> None:  # pragma: no cover - compiled
    """Poses of the N + 1 bodies of one case into R (N + 1, 3, 3) and p (N + 1, 3); Ri, Rf (3, 3)
    and t (3,) are scratch."""
    n = ax.shape[0]
    for a in range(3):
        p[0, a] = 0.0
        for b in range(3):
            R[0, a, b] = 1.0 if a == b else 0.0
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
def _bodies(
    ax: Any, th: Any, fz: Any, has_fz: Any, W: Any, W2: Any, q: Any, R: Any, p: Any
) -> None:  # pragma: no cover
    """Poses of the N + 1 bodies of one case into R (N + 1, 3, 3) and p (N + 1, 3)."""
    _bodies_into(ax, th, fz, has_fz, W, W2, q, R, p, np.empty((3, 3)), np.empty((3, 3)), np.empty(3))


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
def _place(
    R: Any, p: Any, V: Any, k: Any, Nr: Any, nn: Any, Ed: Any, ne: Any, v: Any, nrm: Any, e: Any
) -> None:  # pragma: no cover
    """One slab in the base frame: its k vertices placed by (R, p) into v, its nn face normals and
    ne edge directions turned by R into nrm and e."""
    for j in range(k):
        _rotate(R, V[j], v[j])
        for a in range(3):
            v[j, a] += p[a]
    for j in range(nn):
        _rotate(R, Nr[j], nrm[j])
    for j in range(ne):
        _rotate(R, Ed[j], e[j])


@numba.njit(cache=True, error_model="numpy")
def _sat(
    va: Any,
    ka: Any,
    Na: Any,
    na: Any,
    Ea: Any,
    ea: Any,
    vb: Any,
    kb: Any,
    Nb: Any,
    nb: Any,
    Eb: Any,
    eb: Any,
    close: Any,
    stop: Any,
) -> Any:  # pragma: no cover - compiled
    """Separation phi of two placed slabs (:func:`_place`; the separating-axis test of
    contact.py). The largest face-axis gap where that exceeds ``close``, and the best gap so far
    as soon as an axis gives ``stop`` or more: a lower bound of phi, which answers "phi <
    stop?" (no) exactly, as phi is the maximum over the axes."""
    best = -np.inf
    for j in range(na):
        best = max(best, _axis_gap(Na[j, 0], Na[j, 1], Na[j, 2], va, ka, vb, kb))
        if best >= stop:
            return best
    for j in range(nb):
        best = max(best, _axis_gap(Nb[j, 0], Nb[j, 1], Nb[j, 2], va, ka, vb, kb))
        if best >= stop:
            return best
    if best > close:
        return best
    for i in range(ea):
        for j in range(eb):
            cx = Ea[i, 1] * Eb[j, 2] - Ea[i, 2] * Eb[j, 1]
            cy = Ea[i, 2] * Eb[j, 0] - Ea[i, 0] * Eb[j, 2]
            cz = Ea[i, 0] * Eb[j, 1] - Ea[i, 1] * Eb[j, 0]
            norm = np.sqrt(cx * cx + cy * cy + cz * cz)
            if norm > 1e3 * 2.220446049250313e-16:  # parallel edges give no axis
                best = max(best, _axis_gap(cx / norm, cy / norm, cz / norm, va, ka, vb, kb))
                if best >= stop:
                    return best
    return best


@numba.njit(cache=True, error_model="numpy")
def _normal_gap(
    Ra: Any, pa: Any, Va: Any, ka: Any, Rb: Any, pb: Any, Vb: Any, kb: Any
) -> Any:  # pragma: no cover
    """Gap between two slabs along body a's z axis (its top face's normal, R_a e_z), without
    placing them: a spans n . p_a + [min z, max z] of its own vertices, b the values
    n . p_b + (R_b^T n) . v of its vertices v (the same projections as the separating-axis
    test's on that axis, up to rounding)."""
    lo_a, hi_a = np.inf, -np.inf
    for j in range(ka):
        lo_a, hi_a = min(lo_a, Va[j, 2]), max(hi_a, Va[j, 2])
    s = 0.0
    for c in range(3):
        s += Ra[c, 2] * (pa[c] - pb[c])
    m0 = Rb[0, 0] * Ra[0, 2] + Rb[1, 0] * Ra[1, 2] + Rb[2, 0] * Ra[2, 2]
    m1 = Rb[0, 1] * Ra[0, 2] + Rb[1, 1] * Ra[1, 2] + Rb[2, 1] * Ra[2, 2]
    m2 = Rb[0, 2] * Ra[0, 2] + Rb[1, 2] * Ra[1, 2] + Rb[2, 2] * Ra[2, 2]
    lo_b, hi_b = np.inf, -np.inf
    for j in range(kb):
        d = m0 * Vb[j, 0] + m1 * Vb[j, 1] + m2 * Vb[j, 2]
        lo_b, hi_b = min(lo_b, d), max(hi_b, d)
    # (in a's frame along n: a spans [lo_a, hi_a], b spans n . (p_b - p_a) + [lo_b, hi_b])
    return max(lo_b - s - hi_a, lo_a - hi_b + s)


@numba.njit(cache=True, error_model="numpy")
def _key(ax: Any, b: Any, n: Any) -> Any:  # pragma: no cover - compiled
    """Table indices of body b: the axes of the fold lines on its proximal and distal side."""
    return (ax[b - 1] if b > 0 else 0), (ax[b] if b < n else 0)


@numba.njit(cache=True, error_model="numpy")
def _scratch(n: Any, k_max: Any) -> Any:  # pragma: no cover - compiled
    """Work arrays of one case of N joints (one set per block of cases, not per case): body
    rotations and positions, each body's placed slab (:func:`_place`: vertices, normals, edges)
    and whether it is placed yet, two 3-vectors, per-joint turn and line ids, and the scratch of
    :func:`_bodies_into`."""
    return (
        np.empty((n + 1, 3, 3)), np.empty((n + 1, 3)), np.empty((n + 1, k_max, 3)),
        np.empty((n + 1, k_max, 3)), np.empty((n + 1, k_max, 3)), np.zeros(n + 1, dtype=np.bool_),
        np.empty(3), np.empty(3), np.empty(n), np.empty(n, dtype=np.int64), np.empty((3, 3)),
        np.empty((3, 3)), np.empty(3),
    )  # fmt: skip


@numba.njit(cache=True, error_model="numpy")
def _case(
    ax: Any,
    th: Any,
    fz: Any,
    has_fz: Any,
    tab: Any,
    margin: Any,
    close: Any,
    stop: Any,
    verdict: Any,
    out: Any,
    scratch: Any,
) -> Any:  # pragma: no cover - compiled
    """phi (P,) of one case's checked pairs into ``out`` (:func:`_run`; ``tab`` its element
    arrays, ids to flat_tol). With ``verdict``, only whether some pair's phi is below ``stop``:
    True at the first such pair (the later ones are not visited), each pair's test stops at its
    first axis that separates by ``stop``, and a pair apart along a top face's normal
    (:func:`_normal_gap`) is not placed. The poses are computed at the first pair that needs
    them, each slab placed at its first pair."""
    ids, W, W2, q, V, nv, Nr, nn, Ed, ne, cen, rad, pairs, flat_gap, reach, flat_tol = tab
    R, p, pv, pn, pe, placed, ca, cb, turn, gax, Ri, Rf, t = scratch
    n = ax.shape[0]
    for i in range(n):
        gax[i] = ids[i, ax[i]]
        # How far each joint has turned from the flat strip (frozen rotation included).
        turn[i] = abs(th[i])
        if has_fz > 0:
            f = fz[i]
            turn[i] += np.arccos(min(1.0, max(-1.0, 0.5 * (f[0, 0] + f[1, 1] + f[2, 2] - 1.0))))
    placed[:] = False
    sat_stop = stop if verdict else np.inf
    posed = False
    for k in range(pairs.shape[0]):
        a, b = pairs[k, 0], pairs[k, 1]
        a0, a1 = _key(gax, a, n)
        b0, b1 = _key(gax, b, n)
        flat = flat_gap[k, a0, a1, b0, b1]
        if flat <= flat_tol:  # the pair meets in the flat strip: not a contact
            out[k] = np.inf
            continue
        # The joints between the bodies move b, relative to a, by at most turn * reach each.
        moved = 0.0
        for i in range(a, b):
            moved += turn[i] * reach[i]
        if flat - moved > margin:
            out[k] = flat - moved
            continue
        if not posed:
            _bodies_into(ax, th, fz, has_fz > 0, W, W2, q, R, p, Ri, Rf, t)
            posed = True
        _rotate(R[a], cen[a, a0, a1], ca)
        _rotate(R[b], cen[b, b0, b1], cb)
        d = 0.0
        for c in range(3):
            d += (ca[c] + p[a, c] - cb[c] - p[b, c]) ** 2
        gap = np.sqrt(d) - rad[a, a0, a1] - rad[b, b0, b1]
        if gap > margin:
            out[k] = gap
            continue
        # A yes/no answer tries the top faces' normals unplaced first: apart along one of them by
        # more than flat_tol (1e3 eps (1 + length): far above these sums' rounding, far below
        # CONTACT_TOL) is apart, phi >= that gap, as the normals are separating-axis candidates.
        if verdict:
            gap = max(
                _normal_gap(R[a], p[a], V[a, a0, a1], nv[a, a0, a1], R[b], p[b], V[b, b0, b1], nv[b, b0, b1]),
                _normal_gap(R[b], p[b], V[b, b0, b1], nv[b, b0, b1], R[a], p[a], V[a, a0, a1], nv[a, a0, a1]),
            )
            if gap > flat_tol:
                out[k] = gap
                continue
        for i, i0, i1 in ((a, a0, a1), (b, b0, b1)):
            if not placed[i]:
                _place(R[i], p[i], V[i, i0, i1], nv[i, i0, i1], Nr[i, i0, i1], nn[i, i0, i1],
                       Ed[i, i0, i1], ne[i, i0, i1], pv[i], pn[i], pe[i])  # fmt: skip
                placed[i] = True
        out[k] = _sat(
            pv[a], nv[a, a0, a1], pn[a], nn[a, a0, a1], pe[a], ne[a, a0, a1], pv[b], nv[b, b0, b1],
            pn[b], nn[b, b0, b1], pe[b], ne[b, b0, b1], close, sat_stop,
        )  # fmt: skip
        if verdict and out[k] < stop:
            return True
    return False


#: Cases per block of the threaded check: each block allocates its work arrays once.
CASE_BLOCK = 64


def _run(
    ax: Any,
    th: Any,
    fz: Any,
    has_fz: Any,
    ids: Any,
    W: Any,
    W2: Any,
    q: Any,
    V: Any,
    nv: Any,
    Nr: Any,
    nn: Any,
    Ed: Any,
    ne: Any,
    cen: Any,
    rad: Any,
    pairs: Any,
    flat_gap: Any,
    reach: Any,
    flat_tol: Any,
    margin: Any,
    close: Any,
    stop: Any,
    verdict: Any,
    out: Any,
    hit: Any,
) -> None:  # pragma: no cover - compiled
    """phi (M, P) of every case and checked pair into ``out``; +inf where a pair touches in the
    flat strip. Where a lower bound exceeds ``margin`` it is returned instead: first the flat
    separation less the largest motion the joints between the bodies allow (``reach[i]`` mm per
    rad of joint i), then the bounding spheres' gap (the poses are computed only when needed).
    With ``verdict``, ``hit[m]`` says whether some pair's phi is below ``stop`` and ``out`` is
    left partly unfilled (:func:`_case`). ``ids`` (N, C + 1) maps axis indices to line ids."""
    m_cases, n = ax.shape
    for blk in numba.prange((m_cases + CASE_BLOCK - 1) // CASE_BLOCK):
        scratch = _scratch(n, V.shape[3])
        tab = (ids, W, W2, q, V, nv, Nr, nn, Ed, ne, cen, rad, pairs, flat_gap, reach, flat_tol)
        for m in range(blk * CASE_BLOCK, min(m_cases, (blk + 1) * CASE_BLOCK)):
            hit[m] = _case(
                ax[m], th[m], fz[m * has_fz], has_fz, tab, margin, close, stop, verdict, out[m], scratch
            )


@numba.njit(cache=True, error_model="numpy")
def _flat_pairs(tab: Any, pairs: Any, flat_tol: Any, out: Any) -> None:  # pragma: no cover
    """out[k, a0, a1, b0, b1]: the separation of pair k with those fold lines in the flat strip
    (the bounding spheres' gap where that exceeds ``flat_tol``, else the slabs')."""
    V, nv, Nr, nn, Ed, ne, cen, rad = tab
    c = V.shape[1]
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
                        if flat <= flat_tol:  # (in the flat strip the slabs are as tabulated)
                            flat = _sat(
                                V[a, a0, a1], nv[a, a0, a1], Nr[a, a0, a1], nn[a, a0, a1], Ed[a, a0, a1],
                                ne[a, a0, a1], V[b, b0, b1], nv[b, b0, b1], Nr[b, b0, b1], nn[b, b0, b1],
                                Ed[b, b0, b1], ne[b, b0, b1], np.inf, np.inf,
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


def _named(name: str) -> Any:
    """:func:`_run` as a function of its own ``name``: the same code object (one body, nothing
    copied), another function object. Numba's disk cache names a function's index file by its
    module, ``__qualname__`` and first line (``numba.core.caching._CacheImpl``) and keys entries
    by signature and target, not by ``parallel``: ``_run`` compiled both ways under one name
    shared one entry, and a small batch could load the threaded code another process had
    compiled (or the other way round). Under two names each variant has its own index file."""
    fn = types.FunctionType(_run.__code__, _run.__globals__, name, _run.__defaults__, _run.__closure__)
    fn.__qualname__ = name
    fn.__doc__ = _run.__doc__
    return fn


run_parallel = numba.njit(parallel=True, cache=True, error_model="numpy")(_named("_run_parallel"))
run_serial = numba.njit(cache=True, error_model="numpy")(_named("_run_serial"))


class CheckTables(NamedTuple):
    """One element's arrays of the compiled check (:func:`selaxis.contact._check_tables`), in
    :func:`_run`'s order after the case arguments, so that a call passes them without a lookup."""

    ids: NDArray[np.int64]  # (N, C + 1) line id of each axis index
    W: NDArray[np.float64]  # (N, C + 1, 3, 3) hat(u)
    W2: NDArray[np.float64]  # (N, C + 1, 3, 3) hat(u)^2
    q: NDArray[np.float64]  # (N, 3) fold-line points
    V: NDArray[np.float64]  # the body table (B, C, C, ...) of contact._body_table
    nv: NDArray[np.int64]
    Nr: NDArray[np.float64]
    nn: NDArray[np.int64]
    Ed: NDArray[np.float64]
    ne: NDArray[np.int64]
    cen: NDArray[np.float64]
    rad: NDArray[np.float64]
    pairs: NDArray[np.int64]  # (P, 2) every non-adjacent pair
    flat_gap: NDArray[np.float64]  # (P, C, C, C, C)
    reach: NDArray[np.float64]  # (N,) mm per rad
    flat_tol: float  # mm
    no_frozen: NDArray[np.float64]  # (1, N, 3, 3) stand-in for absent frozen rotations


def _operand(a: NDArray[Any], dtype: Any = None) -> NDArray[Any]:
    """``a`` as a C-contiguous, writeable array of ``dtype`` (its own by default; copied only where
    it is not), for every Python wrapper of a compiled function (:mod:`selaxis._contact_solve_jit`,
    :mod:`selaxis._contact_loop_jit` too): Numba's
    dispatcher finds no fast match for a read-only array (a result's axes, a broadcast view, a
    frozen shape's rotations) and resolves the overload again at every call, milliseconds each."""
    return np.require(a, dtype=dtype, requirements=("C", "W"))


def check(
    ax: NDArray[np.int64],
    th: NDArray[np.float64],
    fz: NDArray[np.float64] | None,
    tables: CheckTables,
    margin: float,
    close: float,
    stop: float,
    verdict: bool,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """phi (M, P) and the verdicts (M,) of :func:`_run` (threaded from ``PARALLEL_CASES`` cases)
    for flat rows ``ax``, ``th`` (M, N) and frozen rotations ``fz`` (M, N, 3, 3) or None; the
    verdicts only with ``verdict`` (then phi is partly unfilled), phi only without."""
    m_cases = ax.shape[0]
    out = np.empty((m_cases, tables.pairs.shape[0]))
    hit = np.zeros(m_cases, dtype=np.bool_)
    if m_cases == 0 or tables.pairs.shape[0] == 0:
        return out, hit
    fn = run_parallel if m_cases >= PARALLEL_CASES else run_serial
    announce(fn, 5, "the contact check")
    has_fz = 0 if fz is None else 1
    fz_a = tables.no_frozen if fz is None else _operand(fz, np.float64)
    fn(
        _operand(ax, np.int64), _operand(th, np.float64), fz_a,
        has_fz, *tables[:-1], margin, close, stop, verdict, out, hit,
    )  # fmt: skip
    return out, hit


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
    Ri, Rf, tr = np.empty((3, 3)), np.empty((3, 3)), np.empty(3)  # (_bodies_into's, once per call)
    for c in range(m_cases):
        if slot_start[c + 1] == slot_start[c]:
            continue
        for j in range(steps.shape[0]):
            for i in range(n):
                t[i] = th[c, i] + steps[j, i]
            _bodies_into(ax[c], t, fz[c * has_fz], has_fz > 0, W, W2, q, R, p, Ri, Rf, tr)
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
    fz_a = _operand(fz) if fz is not None else np.zeros((1, ax.shape[1], 3, 3))
    _feature_gaps(
        _operand(ax, np.int64), _operand(gax, np.int64), _operand(th), _operand(steps), fz_a, has_fz,
        W, W2, q, tab[0], tab[2], tab[4], pairs, _operand(slot_start), _operand(slot), out,
    )  # fmt: skip
    return out
