"""Compiled pieces of the constrained contact solve (:mod:`selaxis._contact_solver`), by Numba.

Three steps of the solve cost NumPy call overhead on tiny arrays rather than arithmetic, and run
here when the compiled contact check (:mod:`selaxis._contact_jit`) is loaded in the process:

* :func:`onset`: the first contact along ``s * theta0`` (the root finder of
  :mod:`selaxis._onset_rule` on the smallest exact separation of :func:`selaxis._contact_jit._case`),
  every case in one call;
* :func:`step_qp`: the step QP's primal-dual interior-point method, the same iteration as
  :func:`selaxis._contact_solver._step_qp` (Mehrotra's predictor-corrector) row by row, with a
  Cholesky factorisation of the reduced system; a row whose system is not positive definite is
  flagged and solved by the NumPy method instead;
* :func:`features`: the contact points of the pairs near contact
  (:func:`selaxis._contact_points._contact_features`), pair by pair, the same float operations
  and the same stable orderings, so the same slots.

Cached on disk like :mod:`selaxis._kernel_jit`.
"""

from __future__ import annotations

import os
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from . import _contact_jit, _onset_rule
from ._contact_jit import _case, _operand, _scratch, run_serial
from ._kernel_jit import announce

#: The first 16 hex digits of the sha256 of ``_contact_jit.py`` and ``_onset_rule.py`` read one
#: after the other, whose compiled pieces this module's code links. Numba's disk cache is keyed
#: by this file's time stamp alone, so a change there must change this file too, or stale code
#: would load: tests/test_contact_solve.py checks that the digest is current.
DEPENDS_DIGEST = "d841d61c0e0f3040"


#: The onset's root finder (:mod:`selaxis._onset_rule`), compiled.
_start = numba.njit(cache=True, error_model="numpy")(_onset_rule.start)
_next = numba.njit(cache=True, error_model="numpy")(_onset_rule.next_point)
_take = numba.njit(cache=True, error_model="numpy")(_onset_rule.take)


@numba.njit(cache=True, error_model="numpy")
def _onset_min(
    ax: Any, th0: Any, s: Any, f: Any, has_fz: Any, tab: Any, close: Any, th: Any, sep: Any, scratch: Any
) -> Any:  # pragma: no cover - compiled
    """The smallest exact separation of one case's checked pairs at ``s * th0`` (+inf if none),
    each pair's into ``sep``: exact wherever at most ``close`` (mm), elsewhere a lower bound above
    it (:func:`selaxis._contact_jit._sat`: a pair whose face axes already separate it by more
    than ``close`` skips its edge-edge axes, most of the test's work). The smallest is exact
    either way: a pair whose exact value is at most ``close`` is tested on every axis, and a
    bound above ``close`` only ever stands for a larger exact value; where every value is above
    ``close`` (none need be exact) they are computed again on every axis."""
    for i in range(th0.shape[0]):
        th[i] = s * th0[i]
    _case(ax, th, f, has_fz, tab, np.inf, close, np.inf, False, sep, scratch)
    low = np.inf
    for k in range(sep.shape[0]):
        low = min(low, sep[k])
    if low > close:
        _case(ax, th, f, has_fz, tab, np.inf, np.inf, np.inf, False, sep, scratch)
        low = np.inf
        for k in range(sep.shape[0]):
            low = min(low, sep[k])
    return low


@numba.njit(cache=True, error_model="numpy")
def _onset_case(
    ax: Any, th0: Any, f: Any, has_fz: Any, tab: Any, tol: Any, close: Any, f0: Any, th: Any, sep: Any,
    sep_a: Any, scratch: Any,
) -> Any:  # pragma: no cover - compiled  # fmt: skip
    """The contact onset s of one case along ``s * th0`` (:mod:`selaxis._onset_rule`: contact-free
    at s, in contact within ``tol`` above), its count of evaluations of the smallest exact
    separation (:func:`_onset_min`, ``close`` its range of exact values), f(0) and whether
    ``sep_a`` holds the separations at ``s * th0`` (those of the latest contact-free point). f(0)
    depends on the axes alone: ``f0`` is it where known (NaN: evaluated here, and then counted)."""
    fa, held, ends = f0, False, 1
    if not fa == fa:  # (NaN: not known)
        fa, held, ends = _onset_min(ax, th0, 0.0, f, has_fz, tab, close, th, sep_a, scratch), True, 2
    st = _start(fa, _onset_min(ax, th0, 1.0, f, has_fz, tab, close, th, sep, scratch))
    steps = 0
    while st[4] - st[0] > tol:
        x = _next(st, tol, steps)
        fx = _onset_min(ax, th0, x, f, has_fz, tab, close, th, sep, scratch)
        st = _take(st, x, fx)
        if fx >= 0.0:  # x is the new contact-free end (as _take decides): keep its separations
            sep_a[:] = sep
            held = True
        steps += 1
    return st[0], ends + steps, fa, held


@numba.njit(cache=True, error_model="numpy")
def _onset(
    ax: Any, th0: Any, fz: Any, has_fz: Any, tab: Any, tol: Any, close: Any, out: Any, evals: Any
) -> None:  # pragma: no cover - compiled
    """out[c]: the contact onset s of case c along ``s * th0[c]`` (:func:`_onset_case`),
    ``evals[c]`` the evaluations of its smallest exact separation; ``tab`` the check's element
    arrays (ids to flat_tol)."""
    m_cases, n = ax.shape
    th = np.empty(n)
    sep, sep_a = np.empty(tab[12].shape[0]), np.empty(tab[12].shape[0])
    scratch = _scratch(n, tab[4].shape[3])  # (the check's work arrays, once for every evaluation)
    for c in range(m_cases):
        out[c], evals[c], _, _ = _onset_case(
            ax[c], th0[c], fz[c * has_fz], has_fz, tab, tol, close, np.nan, th, sep, sep_a, scratch
        )


def onset(
    ax: NDArray[np.int64],
    th0: NDArray[np.float64],
    fz: NDArray[np.float64] | None,
    tables: _contact_jit.CheckTables,
    halvings: int,
    evals: NDArray[np.int64] | None = None,
    close: float = np.inf,
) -> NDArray[np.float64]:
    """The contact onset s (M,) of flat rows ``ax``, ``th0`` (M, N) (frozen rotations ``fz``
    (M, N, 3, 3) or None), to 2**-``halvings``; ``tables`` the element's arrays of the compiled
    check (:func:`selaxis.contact._check_tables`); ``evals`` (M,), if given, receives each case's
    count of separations evaluated; ``close`` (mm) the range in which the separations of every
    pair are evaluated exactly (:func:`_onset_min`: the result does not depend on it)."""
    m_cases = ax.shape[0]
    out = np.zeros(m_cases)
    count = np.zeros(m_cases, dtype=np.int64) if evals is None else evals
    if m_cases == 0:
        return out
    announce(_onset, 4, "the contact solve")
    has_fz = 0 if fz is None else 1
    fz_a = tables.no_frozen if fz is None else _operand(fz, np.float64)
    _onset(
        _operand(ax, np.int64), _operand(th0, np.float64), fz_a, has_fz, tuple(tables[:-1]), 2.0**-halvings,
        float(close), out, count,
    )  # fmt: skip
    return out


@numba.njit(cache=True, error_model="numpy")
def _cholesky_solve(K: Any, rhs: Any, L: Any, x: Any) -> bool:  # pragma: no cover - compiled
    """x = K^-1 rhs by Cholesky (K symmetric); False where K is not positive definite."""
    n = K.shape[0]
    for j in range(n):
        s = K[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:  # (also NaN)
            return False
        L[j, j] = np.sqrt(s)
        for i in range(j + 1, n):
            t = K[i, j]
            for k in range(j):
                t -= L[i, k] * L[j, k]
            L[i, j] = t / L[j, j]
    for i in range(n):
        t = rhs[i]
        for k in range(i):
            t -= L[i, k] * x[k]
        x[i] = t / L[i, i]
    for i in range(n - 1, -1, -1):
        t = x[i]
        for k in range(i + 1, n):
            t -= L[k, i] * x[k]
        x[i] = t / L[i, i]
    return True


@numba.njit(cache=True, error_model="numpy")
def _direction(
    K: Any, A: Any, r_d: Any, r_p: Any, s: Any, z: Any, r_c: Any, L: Any, dd: Any, ds: Any, dz: Any,
    rhs: Any,
) -> Any:  # pragma: no cover - compiled  # fmt: skip
    """One Newton direction of the interior point (``direction`` of the NumPy method); returns
    the largest step in (0, 1] keeping s and z positive, or -1 where K is not positive definite.
    ``rhs`` (N,) is scratch (the caller's, once per QP, not once per direction)."""
    m, n = A.shape
    for i in range(n):
        rhs[i] = -r_d[i]
    for k in range(m):
        w = (r_c[k] + z[k] * r_p[k]) / s[k]
        for i in range(n):
            rhs[i] -= A[k, i] * w
    if not _cholesky_solve(K, rhs, L, dd):
        return -1.0
    a_max = 1.0
    for k in range(m):
        t = r_p[k]
        for i in range(n):
            t += A[k, i] * dd[i]
        ds[k] = t
        dz[k] = -(r_c[k] + z[k] * t) / s[k]
        if ds[k] < 0.0:
            a_max = min(a_max, -s[k] / ds[k])
        if dz[k] < 0.0:
            a_max = min(a_max, -z[k] / dz[k])
    return a_max


@numba.njit(cache=True, error_model="numpy")
def _qp_work(n: Any, m: Any) -> Any:  # pragma: no cover - compiled
    """The work arrays of :func:`_step_qp_into` for rows of N joints and at most M constraints:
    the row's system (A, b, H, g, z, d) and the interior point's vectors and matrices, allocated
    once per solve instead of once per row and QP (every entry is written before it is read)."""
    return (
        np.empty((m, n)), np.empty(m), np.empty((n, n)), np.empty(n), np.empty(m), np.empty(n),
        np.empty(m), np.empty(n), np.empty(m), np.empty((n, n)), np.empty((n, n)), np.empty(n), np.empty(m),
        np.empty(m), np.empty(n), np.empty(m), np.empty(m), np.empty(m), np.empty(m), np.empty(n),
    )  # fmt: skip


@numba.njit(cache=True, error_model="numpy")
def _qp_row(
    H: Any, g: Any, A: Any, b: Any, iters: Any, d: Any, z: Any, work: Any
) -> bool:  # pragma: no cover - compiled
    """The interior point of one row: ``min g.d + d.H.d / 2`` s.t. ``A d >= b`` (the on rows
    only), into d (N,) and the multipliers z (M,); False where a system was not positive
    definite. ``work`` :func:`_qp_work`'s arrays (of at least these sizes)."""
    m, n = A.shape
    scale = 1.0
    for i in range(n):
        scale = max(scale, abs(g[i]) + 1.0)
    h_max = 0.0
    for i in range(n):
        d[i] = 0.0
        for j in range(n):
            h_max = max(h_max, abs(H[i, j]))
    s, r_d, r_p = work[6][:m], work[7][:n], work[8][:m]
    K, L = work[9][:n, :n], work[10][:n, :n]  # (L: Cholesky reads only what it wrote)
    dd, ds, dz = work[11][:n], work[12][:m], work[13][:m]
    dd_a, ds_a, dz_a = work[14][:n], work[15][:m], work[16][:m]
    r_c, w, rhs = work[17][:m], work[18][:m], work[19][:n]
    for k in range(m):
        s[k] = max(-b[k], 1e-2)
        z[k] = scale * 1e-2
    m_on = max(m, 1)
    for _ in range(iters):
        mu = 0.0
        for k in range(m):
            mu += s[k] * z[k]
        mu /= m_on
        r_big = 0.0
        for i in range(n):
            t = g[i]
            for j in range(n):
                t += H[i, j] * d[j]
            for k in range(m):
                t -= A[k, i] * z[k]
            r_d[i] = t
            r_big = max(r_big, abs(t))
        p_big = 0.0
        for k in range(m):
            t = -b[k] - s[k]
            for i in range(n):
                t += A[k, i] * d[i]
            r_p[k] = t
            p_big = max(p_big, abs(t))
        if not (mu > 1e-15 * scale or r_big > 1e-12 * scale or p_big > 1e-13):
            break
        ridge = 1e-13 * (h_max + 1.0)
        for k in range(m):  # (the quotients once, not once per entry of K: the same bits)
            w[k] = z[k] / s[k]
        for i in range(n):
            for j in range(n):
                t = H[i, j]
                for k in range(m):
                    t += A[k, i] * w[k] * A[k, j]
                K[i, j] = t
            K[i, i] += ridge
        # Mehrotra's predictor-corrector: the affine step sets the centring.
        for k in range(m):
            r_c[k] = s[k] * z[k]
        a_aff = _direction(K, A, r_d, r_p, s, z, r_c, L, dd_a, ds_a, dz_a, rhs)
        if a_aff < 0.0:
            return False
        mu_aff = 0.0
        for k in range(m):
            mu_aff += (s[k] + a_aff * ds_a[k]) * (z[k] + a_aff * dz_a[k])
        mu_aff /= m_on
        sigma = min(max((mu_aff / max(mu, 1e-300)) ** 3, 0.0), 1.0)
        for k in range(m):
            r_c[k] = s[k] * z[k] + ds_a[k] * dz_a[k] - sigma * mu
        a_max = _direction(K, A, r_d, r_p, s, z, r_c, L, dd, ds, dz, rhs)
        if a_max < 0.0:
            return False
        alpha = min(1.0, 0.99 * a_max)
        for i in range(n):
            d[i] += alpha * dd[i]
        for k in range(m):
            s[k] = max(s[k] + alpha * ds[k], 1e-30)
            z[k] = max(z[k] + alpha * dz[k], 1e-30)
    return True


@numba.njit(cache=True, error_model="numpy")
def _step_qp(
    hess: Any, grad: Any, jac: Any, b: Any, valid: Any, d_lo: Any, d_hi: Any, held: Any, iters: Any,
    d: Any, lam: Any, z_lo: Any, z_hi: Any, ok: Any,
) -> None:  # pragma: no cover - compiled  # fmt: skip
    """Row by row: the on constraints (valid contact points, the bounds of the free joints) as
    a dense system, the interior point, the multipliers back in their slots."""
    n = grad.shape[1]
    work = _qp_work(n, valid.shape[1] + 2 * n)
    _step_qp_into(hess, grad, jac, b, valid, d_lo, d_hi, held, iters, d, lam, z_lo, z_hi, ok, work)


@numba.njit(cache=True, error_model="numpy")
def _step_qp_into(
    hess: Any, grad: Any, jac: Any, b: Any, valid: Any, d_lo: Any, d_hi: Any, held: Any, iters: Any,
    d: Any, lam: Any, z_lo: Any, z_hi: Any, ok: Any, work: Any,
) -> None:  # pragma: no cover - compiled  # fmt: skip
    """:func:`_step_qp` on the work arrays ``work`` (:func:`_qp_work`, for S + 2 N constraints)."""
    r, n = grad.shape
    s_all = valid.shape[1]
    for row in range(r):
        nv = 0
        for k in range(s_all):
            if valid[row, k]:
                nv += 1
        nf = 0
        for i in range(n):
            if not held[row, i]:
                nf += 1
        m = nv + 2 * nf
        A, bb, H, g, z, dr = work[0][:m], work[1][:m], work[2], work[3], work[4][:m], work[5]
        A[:] = 0.0
        H[:] = 0.0
        g[:] = 0.0
        e = 0
        for k in range(s_all):
            if valid[row, k]:
                for i in range(n):
                    if not held[row, i]:
                        A[e, i] = jac[row, k, i]
                bb[e] = b[row, k]
                e += 1
        for i in range(n):
            if not held[row, i]:
                A[e, i] = 1.0
                bb[e] = d_lo[row, i]
                A[e + nf, i] = -1.0
                bb[e + nf] = -d_hi[row, i]
                e += 1
        for i in range(n):
            if held[row, i]:
                H[i, i] = 1.0
                continue
            g[i] = grad[row, i]
            for j in range(n):
                if not held[row, j]:
                    H[i, j] = hess[row, i, j]
        ok[row] = _qp_row(H, g, A, bb, iters, dr, z, work)
        e = 0
        for k in range(s_all):
            lam[row, k] = 0.0
            if valid[row, k]:
                lam[row, k] = z[e]
                e += 1
        for i in range(n):
            d[row, i] = 0.0 if held[row, i] else dr[i]
            z_lo[row, i] = 0.0
            z_hi[row, i] = 0.0
            if not held[row, i]:
                z_lo[row, i] = z[e]
                z_hi[row, i] = z[e + nf]
                e += 1


def step_qp(
    hess: NDArray[np.float64],
    grad: NDArray[np.float64],
    jac: NDArray[np.float64],
    b: NDArray[np.float64],
    valid: NDArray[np.bool_],
    d_lo: NDArray[np.float64],
    d_hi: NDArray[np.float64],
    held: NDArray[np.bool_],
    iters: int,
) -> tuple[
    NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]
]:
    """d (R, N), the contact multipliers (R, S), those of the lower and upper bounds (R, N) of
    :func:`selaxis._contact_solver._step_qp`, and whether each row's systems were positive
    definite (R,) (where not, the other results of the row are not to be used)."""
    r, n = grad.shape
    d, lam, z_lo, z_hi = np.zeros((r, n)), np.zeros((r, valid.shape[1])), np.zeros((r, n)), np.zeros((r, n))
    ok = np.ones(r, dtype=np.bool_)
    if r == 0:
        return d, lam, z_lo, z_hi, ok
    announce(_step_qp, 4, "the contact solve")
    c = _operand
    _step_qp(
        c(hess), c(grad), c(jac), c(b), c(valid), c(d_lo), c(d_hi), c(held), iters, d, lam, z_lo, z_hi, ok
    )  # fmt: skip
    return d, lam, z_lo, z_hi, ok


#: Every piece of :func:`ready` was found loaded or in its disk cache in this process.
_loaded = False


def ready() -> bool:
    """Whether every compiled piece of the constrained solve of one case is loaded or in its disk
    cache (so a call loads it instead of compiling it): the single case's onset, loop and finish
    in one, the compiled SQP loop, the check's kernel, the contact gaps, the flat-strip table,
    the onset, the step QP, the contact features and the finish of a contact-limited case
    (:mod:`selaxis._finish_jit`). A yes is remembered (asking for signatures and cache files
    costs a tenth of a millisecond, and the pieces the loop calls inside it never show
    signatures of their own)."""
    global _loaded
    if _loaded:
        return True
    from . import _contact_loop_jit, _finish_jit

    pieces: tuple[Any, ...] = (
        _contact_loop_jit._single,
        _contact_loop_jit._solve,
        _finish_jit._finish,
        run_serial,
        _contact_jit._feature_gaps,
        _contact_jit._flat_pairs,
        _onset,
        _step_qp,
        _features,
    )
    for fn in pieces:
        if fn.signatures:
            continue
        try:
            index = fn._cache._cache_file._index_path
        except AttributeError:  # another Numba's internals: do not guess
            return False
        if not os.path.exists(index):
            return False
    _loaded = True
    return True


@numba.njit(cache=True, error_model="numpy")
def _dot(a0: Any, a1: Any, a2: Any, b: Any) -> Any:  # pragma: no cover - compiled
    """(a0, a1, a2) . b summed as NumPy's einsum sums a contraction over three terms, the first
    and the last first (so that :func:`_features` gives the bits of the NumPy features; the
    test of the two finds any other order)."""
    return (a0 * b[0] + a2 * b[2]) + a1 * b[1]


@numba.njit(cache=True, error_model="numpy")
def _before(x: Any, i: Any, y: Any, j: Any) -> bool:  # pragma: no cover - compiled
    """Whether entry i of value x comes before entry j of value y in a stable ascending sort
    with NaN last (np.argsort's order with ``kind="mergesort"``)."""
    if x != x:
        return y != y and i < j
    if y != y:
        return True
    return x < y or (x == y and i < j)


@numba.njit(cache=True, error_model="numpy")
def _features(
    V: Any, nv: Any, Nr: Any, nn: Any, Ed: Any, ne: Any, par_n: Any, par_e: Any, ka: Any, kb: Any,
    Ta: Any, Tb: Any, rank: Any, kf: Any, tie: Any, delta: Any, ok: Any, kind: Any, fi: Any, fj: Any,
    sgn: Any, u: Any, v: Any, ties: Any,
) -> None:  # pragma: no cover - compiled  # fmt: skip
    """Row by row (a pair of a case near contact): the contact features of
    :func:`selaxis._contact_points._contact_features`, the same float operations in the same
    order (:func:`_dot`; the norms as ``np.linalg.norm``'s, in order) and the same stable
    orderings (the parts of them it reads, without sorting whole arrays: :func:`_before`), so
    the same slots. ``ka``, ``kb`` (I, 3) the bodies'
    table keys, ``Ta``, ``Tb`` (I, 4, 4) their poses, ``rank`` (I,) the tied axis to pick, ``kf``
    the face normals and edges per body, ``tie`` and ``delta`` (mm) the tolerances; into ``ok``,
    ``u``, ``v`` (I, S) and ``kind``, ``fi``, ``fj``, ``sgn``, ``ties`` (I,)."""
    work = _features_work(V.shape[3], kf, ok.shape[1])
    _features_into(V, nv, Nr, nn, Ed, ne, par_n, par_e, ka, kb, Ta, Tb, rank, kf, tie, delta, ok, kind, fi,
                   fj, sgn, u, v, ties, work)  # fmt: skip


@numba.njit(cache=True, error_model="numpy")
def _features_work(k: Any, kf: Any, n_slots: Any) -> Any:  # pragma: no cover - compiled
    """The work arrays of :func:`_features_into` for bodies of at most ``k`` vertices, ``kf``
    face normals and edges and ``n_slots`` slots per pair, allocated once per solve instead of
    once per call (every entry is written before it is read)."""
    nq = 2 * kf + kf * kf
    return (
        np.empty((k, 3)), np.empty((k, 3)), np.empty((nq, 3)), np.empty(nq, dtype=np.bool_),
        np.empty(nq, dtype=np.int64), np.empty((nq, k)), np.empty((nq, k)), np.empty((kf, 3)),
        np.empty((kf, 3)), np.empty(2 * nq), np.empty(2 * nq, dtype=np.bool_), np.empty(k), np.empty(k),
        np.empty(k, dtype=np.bool_), np.empty(k, dtype=np.bool_), np.empty(k * k),
        np.empty(2 * nq, dtype=np.int64), np.empty(n_slots, dtype=np.int64),
    )  # fmt: skip


@numba.njit(cache=True, error_model="numpy")
def _features_into(
    V: Any, nv: Any, Nr: Any, nn: Any, Ed: Any, ne: Any, par_n: Any, par_e: Any, ka: Any, kb: Any,
    Ta: Any, Tb: Any, rank: Any, kf: Any, tie: Any, delta: Any, ok: Any, kind: Any, fi: Any, fj: Any,
    sgn: Any, u: Any, v: Any, ties: Any, work: Any,
) -> None:  # pragma: no cover - compiled  # fmt: skip
    """:func:`_features` on the work arrays ``work`` (:func:`_features_work`)."""
    rows = ka.shape[0]
    k = V.shape[3]
    n_slots = ok.shape[1]
    nq = 2 * kf + kf * kf
    xa, xb, axes, m_axes, cls, pa, pb, ea, eb, neg, first, sa, sb, near_u, near_v, score, tied, o2 = work
    for r in range(rows):
        a, a0, a1 = ka[r, 0], ka[r, 1], ka[r, 2]
        b, b0, b1 = kb[r, 0], kb[r, 1], kb[r, 2]
        na, nb = nv[a, a0, a1], nv[b, b0, b1]
        for side in range(2):
            T = Ta[r] if side == 0 else Tb[r]
            c, c0, c1 = (a, a0, a1) if side == 0 else (b, b0, b1)
            x = xa if side == 0 else xb
            e = ea if side == 0 else eb
            for j in range(k):
                for i in range(3):
                    x[j, i] = _dot(T[i, 0], T[i, 1], T[i, 2], V[c, c0, c1, j]) + T[i, 3]
            for j in range(kf):
                q = side * kf + j
                for i in range(3):
                    axes[q, i] = _dot(T[i, 0], T[i, 1], T[i, 2], Nr[c, c0, c1, j])
                    e[j, i] = _dot(T[i, 0], T[i, 1], T[i, 2], Ed[c, c0, c1, j])
                m_axes[q] = j < nn[c, c0, c1]
                cls[q] = side * kf + par_n[c, c0, c1, j]
        for j1 in range(kf):
            for j2 in range(kf):
                q = 2 * kf + j1 * kf + j2
                c0_ = ea[j1, 1] * eb[j2, 2] - ea[j1, 2] * eb[j2, 1]
                c1_ = ea[j1, 2] * eb[j2, 0] - ea[j1, 0] * eb[j2, 2]
                c2_ = ea[j1, 0] * eb[j2, 1] - ea[j1, 1] * eb[j2, 0]
                norm = np.sqrt(c0_ * c0_ + c1_ * c1_ + c2_ * c2_)
                m_axes[q] = (j1 < ne[a, a0, a1]) and (j2 < ne[b, b0, b1]) and norm > 1e-6
                s = max(norm, 2.220446049250313e-16)
                axes[q, 0], axes[q, 1], axes[q, 2] = c0_ / s, c1_ / s, c2_ / s
                cls[q] = 2 * kf + par_e[a, a0, a1, j1] * kf + par_e[b, b0, b1, j2]
        for q in range(nq):
            if not m_axes[q]:
                cls[q] = -1 - q  # a masked axis: a class of its own
            lo_a, hi_a, lo_b, hi_b = np.inf, -np.inf, np.inf, -np.inf
            for j in range(k):
                pa[q, j] = _dot(axes[q, 0], axes[q, 1], axes[q, 2], xa[j])
                pb[q, j] = _dot(axes[q, 0], axes[q, 1], axes[q, 2], xb[j])
                if j < na:
                    lo_a, hi_a = min(lo_a, pa[q, j]), max(hi_a, pa[q, j])
                if j < nb:
                    lo_b, hi_b = min(lo_b, pb[q, j]), max(hi_b, pb[q, j])
            gp, gn = (lo_b - hi_a, lo_a - hi_b) if m_axes[q] else (-np.inf, -np.inf)
            neg[2 * q], neg[2 * q + 1] = -gp, -gn
        # The stable ascending order of neg (NaN last, as np.argsort's) matters only on its
        # prefix of tied axes (within tie of the top gap), which is what is sorted here.
        m0 = 0
        for g in range(1, 2 * nq):
            if _before(neg[g], g, neg[m0], m0):
                m0 = g
        top0 = -neg[m0]
        nt = 0
        for g in range(2 * nq):
            if -neg[g] >= top0 - tie:
                pos = nt
                while pos > 0 and _before(neg[g], g, neg[tied[pos - 1]], tied[pos - 1]):
                    tied[pos] = tied[pos - 1]
                    pos -= 1
                tied[pos] = g
                nt += 1
        count = 0
        pick = -1
        for g in range(nt):
            first[g] = True
            for h in range(g):
                if first[h] and cls[tied[h] // 2] == cls[tied[g] // 2]:
                    first[g] = False  # (a class counts once)
                    break
            if first[g]:
                count += 1
        ties[r] = count
        want = min(rank[r], count - 1)
        seen = 0
        for g in range(nt):
            if first[g]:
                if seen == want:
                    pick = g
                    break
                seen += 1
        best = tied[pick] if pick >= 0 else m0
        q = best // 2
        sg = 1.0 if best % 2 == 0 else -1.0
        kd = 0 if q < kf else (1 if q < 2 * kf else 2)
        hi_u, lo_v = -np.inf, np.inf
        for j in range(k):
            sa[j] = sg * pa[q, j] if j < na else -np.inf
            sb[j] = sg * pb[q, j] if j < nb else np.inf
            hi_u = max(hi_u, sa[j])
            lo_v = min(lo_v, sb[j])
        # (on a face normal, its face's first vertex: see the NumPy features)
        arg_u, arg_v = -1, -1
        for j in range(k):
            near_u[j] = sa[j] >= hi_u - delta
            near_v[j] = sb[j] <= lo_v + delta
            if near_u[j] and arg_u < 0:
                arg_u = j
            if near_v[j] and arg_v < 0:
                arg_v = j
        for j in range(k):
            if kd == 0:
                near_u[j] = j == arg_u
            if kd == 1:
                near_v[j] = j == arg_v
        for i in range(k):
            for j in range(k):
                score[i * k + j] = sb[j] - sa[i] if near_u[i] and near_v[j] else np.inf
        # The first n_slots of score's stable ascending order (np.argsort's), kept in o2.
        kept = 0
        for idx in range(k * k):
            pos = kept
            while pos > 0 and _before(score[idx], idx, score[o2[pos - 1]], o2[pos - 1]):
                pos -= 1
            if pos < n_slots:
                for t in range(min(kept, n_slots - 1), pos, -1):
                    o2[t] = o2[t - 1]
                o2[pos] = idx
                kept = min(kept + 1, n_slots)
        for s in range(n_slots):
            ok[r, s] = score[o2[s]] < np.inf
            u[r, s] = o2[s] // k
            v[r, s] = o2[s] % k
        kind[r] = kd
        fi[r] = (q - 2 * kf) // kf if kd == 2 else (q - kf if kd == 1 else q)
        fj[r] = (q - 2 * kf) % kf if kd == 2 else 0
        sgn[r] = sg


def features(
    tables: tuple[NDArray[Any], ...],
    parallel: tuple[NDArray[np.int64], NDArray[np.int64]],
    ka: NDArray[np.int64],
    kb: NDArray[np.int64],
    Ta: NDArray[np.float64],
    Tb: NDArray[np.float64],
    rank: NDArray[np.int64],
    kf: int,
    tie: float,
    delta: float,
    slots: int,
) -> tuple[NDArray[Any], ...]:
    """The features of I rows (:func:`_features`): ok, u, v (I, slots) and kind, fi, fj, sgn,
    ties (I,). ``tables`` the body table (:func:`selaxis.contact._body_table`: V, nv, Nr, nn, Ed,
    ne), ``parallel`` its parallel directions (:func:`selaxis._contact_points._parallel_table`)."""
    rows = ka.shape[0]
    ok = np.zeros((rows, slots), dtype=np.bool_)
    u, v = np.zeros((rows, slots), np.int64), np.zeros((rows, slots), np.int64)
    kind, fi, fj, ties = (np.zeros(rows, np.int64) for _ in range(4))
    sgn = np.ones(rows)
    if rows == 0:
        return ok, kind, fi, fj, sgn, u, v, ties
    announce(_features, 4, "the contact solve")
    c = _operand
    V, nv, Nr, nn, Ed, ne = (c(t) for t in tables[:6])
    _features(
        V, nv, Nr, nn, Ed, ne, c(parallel[0]), c(parallel[1]), c(ka, dtype=np.int64), c(kb, dtype=np.int64),
        c(Ta, dtype=np.float64), c(Tb, dtype=np.float64), c(rank, dtype=np.int64), kf, tie, delta, ok, kind,
        fi, fj, sgn, u, v, ties,
    )  # fmt: skip
    return ok, kind, fi, fj, sgn, u, v, ties
