"""The whole SQP loop of the constrained contact solve for one case at a time, by Numba.

:func:`selaxis._contact_solver.solve_contact`'s iteration (separations, exact within 1 % of the
length, contact features, their gaps' central differences, the Hessian of the Lagrangian made
positive definite, the step QP, the l1-merit line search, the convergence test and the saddle
test) in one compiled call per batch, on the pieces the other compiled modules hold: the check's
separations and body poses (:mod:`selaxis._contact_jit`), the contact features and the step QP
(:mod:`selaxis._contact_solve_jit`), the joints' energy (:mod:`selaxis._joint_jit`). A single
contact-limited solve is then a handful of compiled calls instead of thousands of NumPy ones;
one case from the flat reference (the single forward call) is one: :func:`single`, the onset,
the loop and forward statics' finish (:mod:`selaxis._finish_jit`) together.

The separations the loop reads are exact within 1 % of the length of contact (the pairs that
get contact points) and lower bounds above that (:func:`_separations`): each test reads the
same there as on exact values, and a pair far apart skips its edge-edge axes.

It covers every iteration of a case without self-weight, the pieces included (each side of
each joint on a kink of the tendon term, each choice of tied separating axes: one step problem
per piece, the best piece's step), except four, which it hands back (:data:`HANDED_BACK`) with
the state the iteration started from, so that the NumPy loop takes the case from there and it
gets the reference's treatment: a step QP that is not positive definite (the NumPy method's
pseudo-inverse) or anything not finite (a broken row), a converged shape that is a constrained
saddle (the step off it along the NumPy eigenvector), a shape that would converge with a force
on a contact point short of touching (the multipliers fitted afresh to the touching pairs), and
more choices of tied axes than fit in memory. The float operations follow the NumPy functions'
order; eigen-decompositions and pseudo-inverses come from another LAPACK call, so results agree
to round-off, not bit for bit (tests/test_contact_solve.py).

Cached on disk like :mod:`selaxis._kernel_jit`. Numba keys a cache entry on its own file only,
while its code links the compiled pieces of the modules it calls: :data:`DEPENDS_DIGEST` names
their sources, so that an edit of one of them (:mod:`selaxis._contact_jit`,
:mod:`selaxis._contact_solve_jit`, :mod:`selaxis._finish_jit`, :mod:`selaxis._joint_jit`) must
change this file too (a test checks the digest), which invalidates its cache.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from ._contact_jit import CheckTables, _bodies, _case, _feature_gaps, _key, _scratch
from ._contact_jit import _operand as _c
from ._contact_solve_jit import _features_into, _features_work, _onset_case, _qp_work, _step_qp_into
from ._finish_jit import _finish
from ._joint_jit import _energy, _joint, _project
from ._kernel_jit import announce

#: The first 16 hex digits of the sha256 of ``_contact_jit.py``, ``_contact_solve_jit.py``,
#: ``_finish_jit.py`` and ``_joint_jit.py`` read one after the other (see the module's docstring;
#: tests/test_contact_solve.py).
DEPENDS_DIGEST = "a36fae3017d642f0"

#: Status of a case after :func:`solve`: converged; stopped unconverged (iteration cap); handed
#: back to the NumPy loop at the iteration it could not take (its state as that iteration found it).
CONVERGED, UNCONVERGED, HANDED_BACK = 0, 1, 2

_EPS = 2.220446049250313e-16
#: Pairs within this (relative to the length) of contact get contact points: their separations
#: are computed exactly, the others' only as bounds above it (``_contact_points._RANGE``).
_RANGE = 1e-2
#: A converged shape whose multipliers press a contact point farther than this (mm) from
#: touching is handed back (``_contact_solver._SHORT_OF_TOUCHING``).
_SHORT_OF_TOUCHING = 1e-7


@numba.njit(cache=True, error_model="numpy")
def _shortfall(sep: Any, target: Any) -> Any:  # pragma: no cover - compiled
    total = 0.0
    for p in range(sep.shape[0]):
        if np.isfinite(sep[p]):
            total += max(target - sep[p], 0.0)
    return total


@numba.njit(cache=True, error_model="numpy")
def _separations(
    ax: Any, th: Any, fz: Any, has_fz: Any, tab: Any, close: Any, sep: Any, scratch: Any
) -> None:  # pragma: no cover - compiled
    """The separations (P,) of one case by the separating axes: exact wherever at most ``close``
    (mm), a lower bound above ``close`` elsewhere (a pair whose face axes separate it by more
    skips its edge-edge axes, :func:`selaxis._contact_jit._sat`). With ``close`` the range of the
    pairs near contact, every test of the loop reads the same as on exact values: which pairs are
    near (and tie), the closest pair's sign, the merit's shortfall (which only pairs below the
    aim, far inside the range, add to) and the touching pairs."""
    _case(ax, th, fz, has_fz, tab, np.inf, close, np.inf, False, sep, scratch)


@numba.njit(cache=True, error_model="numpy")
def _near_pairs(
    ax: Any, gax: Any, th: Any, fz: Any, has_fz: Any, tab: Any, length: Any, sep: Any, R: Any, p: Any
) -> Any:  # pragma: no cover - compiled
    """The pairs within 1 % of the length of contact (their indices (I,)), both bodies' table keys
    (I, 3) and poses (I, 4, 4) at ``th``, as :func:`selaxis._contact_points._pair_bodies`."""
    W, W2, q, pairs = tab[1], tab[2], tab[3], tab[12]
    n = th.shape[0]
    rows = 0
    for pk in range(pairs.shape[0]):
        if np.isfinite(sep[pk]) and sep[pk] <= _RANGE * length:
            rows += 1
    which = np.empty(rows, np.int64)
    ka, kb = np.empty((rows, 3), np.int64), np.empty((rows, 3), np.int64)
    Ta, Tb = np.zeros((rows, 4, 4)), np.zeros((rows, 4, 4))
    if rows == 0:
        return which, ka, kb, Ta, Tb
    _bodies(ax, th, fz, has_fz > 0, W, W2, q, R, p)
    r = 0
    for pk in range(pairs.shape[0]):
        if not (np.isfinite(sep[pk]) and sep[pk] <= _RANGE * length):
            continue
        which[r] = pk
        for side in range(2):
            b = pairs[pk, side]
            b0, b1 = _key(gax, b, n)
            kk = ka if side == 0 else kb
            T = Ta if side == 0 else Tb
            kk[r, 0], kk[r, 1], kk[r, 2] = b, b0, b1
            for i in range(3):
                for j in range(3):
                    T[r, i, j] = R[b, i, j]
                T[r, i, 3] = p[b, i]
            T[r, 3, 3] = 1.0
        r += 1
    return which, ka, kb, Ta, Tb


@numba.njit(cache=True, error_model="numpy")
def _constraints(
    ax: Any, gax: Any, th: Any, fz: Any, has_fz: Any, tab: Any, par: Any, kf: Any, length: Any,
    steps: Any, h: Any, near: Any, rank: Any, phi: Any, jac: Any, phess: Any, key: Any, ties: Any,
    work: Any,
) -> None:  # pragma: no cover - compiled  # fmt: skip
    """The contact points of one case at ``th`` (:func:`selaxis._contact_points._contact_features`
    on the pairs ``near`` (:func:`_near_pairs`), pair ``which[r]`` taking its ``rank[r]``-th tied
    axis) and their gaps, first and second derivatives by central differences
    (:func:`selaxis._contact_points.contact_constraints`) into ``phi`` (S,) (+inf where a slot is
    empty), ``jac`` (S, N), ``phess`` (S, N, N) and their keys (-2 where empty); ``ties`` (I,)
    each near pair's count of tied axes; ``work`` :func:`_constraints_work`'s arrays."""
    V, nv, Nr, nn, Ed, ne = tab[4], tab[5], tab[6], tab[7], tab[8], tab[9]
    W, W2, q, pairs = tab[1], tab[2], tab[3], tab[12]
    which, ka, kb, Ta, Tb = near
    n = th.shape[0]
    n_slots = phi.shape[0] // pairs.shape[0]
    k = V.shape[3]
    phi[:] = np.inf
    jac[:] = 0.0
    phess[:] = 0.0
    key[:] = -2
    rows = which.shape[0]
    if rows == 0:
        return
    f_work, ok, u, v, kind, fi, fj, sgn, slot, at, val, start = work
    _features_into(
        V, nv, Nr, nn, Ed, ne, par[0], par[1], ka, kb, Ta, Tb, rank, kf, 1e-9 * length, 1e-4 * length, ok,
        kind, fi, fj, sgn, u, v, ties, f_work,
    )  # fmt: skip
    count = 0
    for r in range(rows):
        for s in range(n_slots):
            if ok[r, s]:
                count += 1
    if count == 0:
        return
    e = 0
    for r in range(rows):
        pos = 1 if sgn[r] > 0 else 0
        for s in range(n_slots):
            if ok[r, s]:
                slot[e, 0], slot[e, 1], slot[e, 2], slot[e, 3] = which[r], kind[r], fi[r], fj[r]
                slot[e, 4], slot[e, 5], slot[e, 6] = int(sgn[r]), u[r, s], v[r, s]
                at[e] = which[r] * n_slots + s
                key[at[e]] = ((((kind[r] * k + fi[r]) * k + fj[r]) * 2 + pos) * k + u[r, s]) * k + v[r, s]
                e += 1
    start[0], start[1] = 0, count  # (slot and val: rows 0 .. count - 1)
    _feature_gaps(ax.reshape(1, n), gax.reshape(1, n), th.reshape(1, n), steps, fz.reshape((1,) + fz.shape),
                  has_fz, W, W2, q, V, Nr, Ed, pairs, start, slot, val)  # fmt: skip
    n_two = n * (n - 1) // 2
    for e in range(count):
        s = at[e]
        c0 = val[e, 0]
        phi[s] = c0
        for i in range(n):
            plus, minus = val[e, 1 + i], val[e, 1 + n + i]
            jac[s, i] = (plus - minus) / (2 * h)
            phess[s, i, i] = (plus - 2 * c0 + minus) / (h * h)
        m = 0
        for i in range(n):
            for j in range(i + 1, n):
                pp, mm = val[e, 1 + 2 * n + m], val[e, 1 + 2 * n + n_two + m]
                t = (
                    pp + mm - val[e, 1 + i] - val[e, 1 + n + i] - val[e, 1 + j] - val[e, 1 + n + j] + 2 * c0
                ) / (2 * h * h)
                phess[s, i, j] = t
                phess[s, j, i] = t
                m += 1


@numba.njit(cache=True, error_model="numpy")
def _constraints_work(n_pairs: Any, n_slots: Any, k: Any, kf: Any, n_steps: Any) -> Any:  # pragma: no cover
    """The work arrays of :func:`_constraints` (the features', per near pair and per contact
    point), allocated once per solve instead of once per iteration: every entry it reads is
    written in the same call first."""
    rows, count = n_pairs, n_pairs * n_slots
    return (
        _features_work(k, kf, n_slots), np.empty((rows, n_slots), np.bool_),
        np.empty((rows, n_slots), np.int64), np.empty((rows, n_slots), np.int64), np.empty(rows, np.int64),
        np.empty(rows, np.int64), np.empty(rows, np.int64), np.empty(rows), np.empty((count, 7), np.int64),
        np.empty(count, np.int64), np.empty((count, n_steps)), np.empty(2, np.int64),
    )  # fmt: skip


@numba.njit(cache=True, error_model="numpy")
def _convexified(A: Any, out: Any) -> None:  # pragma: no cover - compiled
    """:func:`selaxis._contact_solver._convexified` of one matrix into ``out``."""
    lam, vec = np.linalg.eigh(A)
    n = A.shape[0]
    big = 0.0
    for i in range(n):
        big = max(big, abs(lam[i]))
    for i in range(n):
        lam[i] = max(abs(lam[i]), 1e-8 * big + _EPS)
    for i in range(n):
        for j in range(n):
            t = 0.0
            for m in range(n):
                t += vec[i, m] * lam[m] * vec[j, m]
            out[i, j] = t


@numba.njit(cache=True, error_model="numpy")
def _saddle(lagr: Any, jac: Any, work: Any, fixed: Any, scale: Any) -> bool:  # pragma: no cover
    """:func:`selaxis._contact_solver._negative_curvature`'s verdict for one case."""
    s, n = jac.shape
    rows = np.zeros((s + n, n))
    for a in range(s):
        if work[a]:
            for i in range(n):
                if not fixed[i]:
                    rows[a, i] = jac[a, i]
    for i in range(n):
        if fixed[i]:
            rows[s + i, i] = 1.0
    proj = np.eye(n) - np.linalg.pinv(rows, rcond=1e-10) @ rows
    lam = np.linalg.eigvalsh(proj @ lagr @ proj)
    return lam[0] < -1e-6 * scale


@numba.njit(cache=True, error_model="numpy")
def _piece_step(
    base: Any, th: Any, lo: Any, hi: Any, side: Any, at_k: Any, en: Any, phi: Any, jac: Any, phess: Any,
    lm: Any, target: Any, qp: Any, lagr: Any, grad: Any, fixed: Any, work: Any,
) -> Any:  # pragma: no cover - compiled  # fmt: skip
    """The step problem of one piece (``side`` (N,) on the kinked joints ``at_k``) with one
    choice's contact points (``phi``, ``jac``, ``phess``, their multipliers ``lm`` carried over),
    as :func:`selaxis._contact_solver._piece_steps`: the step, multipliers and bound reactions
    into ``qp``'s outputs, the Lagrangian's Hessian, the gradient and the held joints into
    ``lagr``, ``grad``, ``fixed`` (``work`` the QP's work arrays, :func:`_qp_work`). Returns
    (usable, KKT residual, model value, largest torque);
    not usable where anything is not finite or the QP not positive definite (the NumPy loop's)."""
    H1, g1, jac1, b1, valid1, lo1, hi1, held1, d1, lam1, zlo1, zhi1, ok1 = qp
    n = th.shape[0]
    s_all = phi.shape[0]
    finite = True
    big_g = 0.0
    for i in range(n):
        _, gi, hi_, _ = _joint(base + i, th[i], side[i], en, 2)
        grad[i] = gi
        big_g = max(big_g, abs(gi))
        for j in range(n):
            lagr[i, j] = hi_ if i == j else 0.0
        finite &= np.isfinite(gi) and np.isfinite(hi_)
    for s in range(s_all):
        w = max(lm[s], 0.0)
        for i in range(n):
            finite &= np.isfinite(jac[s, i])
            for j in range(n):
                lagr[i, j] -= w * phess[s, i, j]
    for i in range(n):
        for j in range(n):
            finite &= np.isfinite(lagr[i, j])
    if not finite:
        return False, np.inf, 0.0, big_g
    _convexified(lagr, H1[0])
    for i in range(n):
        held1[0, i] = hi[i] - lo[i] <= 0.0
        kink_lo, kink_hi = at_k[i] and side[i] > 0.0, at_k[i] and side[i] < 0.0
        lo1[0, i] = 0.0 if (held1[0, i] or kink_lo) else max(lo[i] - th[i], -0.25)
        hi1[0, i] = 0.0 if (held1[0, i] or kink_hi) else min(hi[i] - th[i], 0.25)
        g1[0, i] = grad[i]
    for s in range(s_all):
        valid1[0, s] = np.isfinite(phi[s])
        b1[0, s] = target - (phi[s] if valid1[0, s] else 0.0)
        for i in range(n):
            jac1[0, s, i] = jac[s, i]
    _step_qp_into(H1, g1, jac1, b1, valid1, lo1, hi1, held1, 50, d1, lam1, zlo1, zhi1, ok1, work)
    good = ok1[0]
    for i in range(n):
        good &= np.isfinite(d1[0, i]) and np.isfinite(zlo1[0, i]) and np.isfinite(zhi1[0, i])
    for s in range(s_all):
        good &= np.isfinite(lam1[0, s])
    if not good:
        return False, np.inf, 0.0, big_g
    react = 1e-9 * (big_g + 1.0)
    for i in range(n):
        kink_lo, kink_hi = at_k[i] and side[i] > 0.0, at_k[i] and side[i] < 0.0
        fixed[i] = (
            held1[0, i]
            or (zlo1[0, i] > react and (th[i] - lo[i] <= 1e-9 or kink_lo))
            or (zhi1[0, i] > react and (hi[i] - th[i] <= 1e-9 or kink_hi))
        )
        if fixed[i]:
            d1[0, i] = min(max(0.0, lo1[0, i]), hi1[0, i])
    kkt = 0.0
    for i in range(n):
        if not fixed[i]:
            carried = 0.0
            for s in range(s_all):
                carried += jac[s, i] * lam1[0, s]
            kkt = max(kkt, abs(grad[i] - carried))
    lin, quad = 0.0, 0.0
    for i in range(n):
        lin += grad[i] * d1[0, i]
        for j in range(n):
            quad += d1[0, i] * H1[0, i, j] * d1[0, j]
    model = lin + 0.5 * quad
    return True, kkt, model if np.isfinite(model) else 0.0, big_g


@numba.njit(cache=True, error_model="numpy")
def _choices(ties: Any, cap: Any) -> Any:  # pragma: no cover - compiled
    """The combinations of tied axes of one case's near pairs (``ties`` (I,), 1 where a pair has
    no tie or is not touching), as :func:`selaxis._contact_solver._axis_choices`: the rank of
    each pair's axis per choice (V, I) and whether every combination is there (at most ``cap``)."""
    rows = ties.shape[0]
    total = 1.0
    stride = np.empty(rows, np.int64)
    for r in range(rows):
        stride[r] = int(min(total, cap + 1.0))  # the product of the earlier pairs' ties
        total *= ties[r]
    count = int(min(total, cap))
    rank = np.empty((count, rows), np.int64)
    for e in range(count):
        for r in range(rows):
            rank[e, r] = (e // stride[r]) % ties[r]
    return rank, total <= cap


@numba.njit(cache=True, error_model="numpy")
def _solve(
    ax: Any, gax: Any, theta: Any, lower: Any, upper: Any, fz: Any, has_fz: Any, en: Any, tab: Any,
    par: Any, kf: Any, length: Any, steps: Any, h: Any, tol: Any, max_iter: Any, kkt_rtol: Any, cap: Any,
    lam: Any, keys: Any, iterations: Any, residual: Any, status: Any, sep_out: Any, held: Any,
) -> None:  # pragma: no cover - compiled  # fmt: skip
    """Case by case, :func:`selaxis._contact_solver.solve_contact`'s iterations from ``theta``
    (R, N) (the contact onset) on, updating ``theta``, ``lam`` and ``keys`` (R, S),
    ``iterations``, ``residual`` and ``status`` (R,) (see the module docstring), and into
    ``sep_out`` (R, P) a converged case's separations at its angles (:func:`_separations`:
    exact within ``_RANGE`` of the length, bounds above it). Where ``held[c]``, ``sep_out[c]``
    holds case c's separations at its start already (the onset's), not computed again."""
    r_cases, n = theta.shape
    n_pairs = tab[12].shape[0]
    s_all = lam.shape[1]
    limit = 1e-7 * length  # CONTACT_TOL
    near_tol = 1e-6 * length  # _NEAR
    close = _RANGE * length
    target = 1e-11 * length
    scratch = _scratch(n, tab[4].shape[3])
    R, p = np.empty((n + 1, 3, 3)), np.empty((n + 1, 3))
    sep, sep_t = np.empty(n_pairs), np.empty(n_pairs)
    qp = (
        np.empty((1, n, n)), np.empty((1, n)), np.empty((1, s_all, n)), np.empty((1, s_all)),
        np.empty((1, s_all), np.bool_), np.empty((1, n)), np.empty((1, n)), np.empty((1, n), np.bool_),
        np.empty((1, n)), np.empty((1, s_all)), np.empty((1, n)), np.empty((1, n)), np.empty(1, np.bool_),
    )  # fmt: skip
    qp_work = _qp_work(n, s_all + 2 * n)  # (the step QPs' work arrays, once per call)
    c_work = _constraints_work(n_pairs, s_all // n_pairs, tab[4].shape[3], kf, steps.shape[0])
    lagr, lagr_b = np.empty((n, n)), np.empty((n, n))
    grad, grad_b, d_b = np.empty(n), np.empty(n), np.empty(n)
    fixed, fixed_b = np.empty(n, np.bool_), np.empty(n, np.bool_)
    lm_b = np.empty(s_all)
    kink, trial, new, side = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    at_k, two = np.empty(n, np.bool_), np.empty(n, np.bool_)
    work = np.empty(s_all, np.bool_)
    lm = np.empty(s_all)
    # Choice 0's contact points (every iteration's :func:`_constraints` writes them whole).
    phi0, jac0, ph0 = np.empty((1, s_all)), np.empty((1, s_all, n)), np.empty((1, s_all, n, n))
    key0 = np.empty((1, s_all), np.int64)
    for c in range(r_cases):
        th = theta[c]
        lo, hi = lower[c], upper[c]
        f_c = fz[c * has_fz]
        base = c * n
        for i in range(n):
            kink[i] = -en[9][base + i]
        status[c] = UNCONVERGED
        known = held[c]  # sep holds the separations at th (the onset's, the line search's trial)
        if known:
            for pk in range(n_pairs):
                sep[pk] = sep_out[c, pk]
        for it in range(1, max_iter + 1):
            if not known:
                _separations(ax[c], th, f_c, has_fz, tab, close, sep, scratch)
            near = _near_pairs(ax[c], gax[c], th, f_c, has_fz, tab, length, sep, R, p)
            rows = near[0].shape[0]
            # The choices of tied axes (each touching pair may separate along any of its tied
            # axes) and their contact points: choice 0 takes every pair's best.
            ties = np.ones(rows, np.int64)
            _constraints(ax[c], gax[c], th, f_c, has_fz, tab, par, kf, length, steps, h, near,
                         np.zeros(rows, np.int64), phi0[0], jac0[0], ph0[0], key0[0], ties,
                         c_work)  # fmt: skip
            for r in range(rows):
                if sep[near[0][r]] > near_tol:
                    ties[r] = 1
            rank, complete = _choices(ties, cap)
            count = rank.shape[0]
            if count > 1 and count * s_all * n * n > 4_000_000:  # too large to hold: the NumPy loop's
                status[c] = HANDED_BACK
                break
            phiV, jacV, phV, keyV = phi0, jac0, ph0, key0
            if count > 1:
                phiV, jacV = np.empty((count, s_all)), np.empty((count, s_all, n))
                phV, keyV = np.empty((count, s_all, n, n)), np.empty((count, s_all), np.int64)
                spare = np.ones(rows, np.int64)
                # (choice 0, every pair's best axis, is the one above: copied, not computed again)
                phiV[0], jacV[0], phV[0], keyV[0] = phi0[0], jac0[0], ph0[0], key0[0]
                for e in range(1, count):
                    _constraints(ax[c], gax[c], th, f_c, has_fz, tab, par, kf, length, steps, h, near,
                                 rank[e], phiV[e], jacV[e], phV[e], keyV[e], spare, c_work)  # fmt: skip
            # The pieces: each side of each joint on a kink of the tendon term between its limits.
            n_two = 0
            for i in range(n):
                at_k[i] = th[i] == kink[i]
                two[i] = at_k[i] and th[i] > lo[i] and th[i] < hi[i]
                n_two += 1 if two[i] else 0
            if n_two > 10:
                status[c] = HANDED_BACK
                break
            # Every piece with every choice (pieces first, as the NumPy rows): the best step.
            kkt = 0.0
            best_model = np.inf
            best_e = -1
            usable = True
            for piece in range(2**n_two):
                bit = 0
                for i in range(n):
                    if two[i]:
                        side[i] = -1.0 if (piece >> bit) & 1 else 1.0
                        bit += 1
                    else:
                        side[i] = -1.0 if (at_k[i] and th[i] >= hi[i]) else 1.0
                for e in range(count):
                    for s in range(s_all):
                        ok_s = np.isfinite(phiV[e, s]) and keyV[e, s] == keys[c, s]
                        lm[s] = lam[c, s] if ok_s else 0.0
                    good, kkt_e, model, big_g = _piece_step(
                        base, th, lo, hi, side, at_k, en, phiV[e], jacV[e], phV[e], lm, target, qp, lagr,
                        grad, fixed, qp_work,
                    )  # fmt: skip
                    if not good:
                        usable = False
                        break
                    kkt = max(kkt, kkt_e)
                    if best_e < 0 or model < best_model:
                        best_model, best_e = model, e
                        for i in range(n):
                            d_b[i], grad_b[i], fixed_b[i] = qp[8][0, i], grad[i], fixed[i]
                            for j in range(n):
                                lagr_b[i, j] = lagr[i, j]
                        for s in range(s_all):
                            lm_b[s] = qp[9][0, s]
                if not usable:
                    break
            if not usable:  # a step problem to solve by pseudo-inverse, or not finite
                status[c] = HANDED_BACK
                break
            phi, jac, key = phiV[best_e], jacV[best_e], keyV[best_e]
            big_g = 0.0
            for i in range(n):
                big_g = max(big_g, abs(grad_b[i]))
            # Converged? (as the NumPy loop decides) Every test but the step's length reads the
            # state at th, so it comes first: where the step is shorter than tol from within the
            # limits, with room for the rounding of th + alpha d (half an ulp of it), whatever
            # length the line search gives it stays so (alpha <= 1, and the projection onto the
            # limits and the kink only shortens it), and a converged case needs no line search
            # (the same result: its angles are th, not the step's end).
            scale = big_g + 1.0
            closest = np.inf
            for pk in range(n_pairs):
                if np.isfinite(sep[pk]):
                    closest = min(closest, sep[pk])
            apart = closest >= 0.0
            unseated = False  # a force on a contact point short of touching
            negative = False
            for s in range(s_all):
                valid = np.isfinite(phi[s])
                work[s] = valid and phi[s] <= near_tol
                if valid and lm_b[s] > 1e-9 * scale and abs(phi[s] - target) > 1e-11 * length:
                    apart = False
                    unseated |= phi[s] - target > _SHORT_OF_TOUCHING
                negative |= work[s] and lm_b[s] < 0.0
            rest = closest >= -limit and kkt <= kkt_rtol * scale and not negative and complete
            short = rest
            for i in range(n):
                room = abs(d_b[i]) + _EPS * (abs(th[i]) + abs(d_b[i]))
                short &= room < tol and lo[i] <= th[i] <= hi[i]
            # The line search on the l1 merit (:func:`selaxis._contact_solver._line_search`).
            rho = 0.0
            for s in range(s_all):
                rho += abs(lm_b[s])
            rho = 2.0 * rho + big_g + 1.0
            viol = _shortfall(sep, target)
            m0 = _energy(base, th, en) + rho * viol
            alpha = 1.0
            for i in range(n):
                new[i] = th[i]
            known = False
            for _ in range(0 if short else 30):
                for i in range(n):
                    trial[i] = th[i] + alpha * d_b[i]
                _project(th, trial, lo, hi, kink)
                _separations(ax[c], trial, f_c, has_fz, tab, close, sep_t, scratch)
                m1 = _energy(base, trial, en) + rho * _shortfall(sep_t, target)
                decrease = 0.0
                for i in range(n):
                    decrease += grad_b[i] * (trial[i] - th[i])
                decrease -= rho * viol * alpha
                if m1 <= m0 + 1e-4 * min(decrease, 0.0) + 64 * _EPS * (abs(m0) + 1.0) or alpha < 1e-6:
                    for i in range(n):
                        new[i] = trial[i]
                    known = True
                    break
                alpha *= 0.5
            step = 0.0
            finite = True
            for i in range(n):
                step = max(step, abs(new[i] - th[i]))
                finite &= np.isfinite(new[i])
            if not finite:
                status[c] = HANDED_BACK
                break
            done = short or ((step < tol or (kkt <= 1e-3 * kkt_rtol * scale and apart)) and rest)
            if done and _saddle(lagr_b, jac, work, fixed_b, scale):  # step off it: the NumPy loop's
                status[c] = HANDED_BACK
                break
            if done and unseated:  # the NumPy loop refits the multipliers to the touching pairs
                status[c] = HANDED_BACK
                break
            for s in range(s_all):
                lam[c, s] = lm_b[s]
                keys[c, s] = key[s]
            iterations[c] = it
            residual[c] = kkt
            if done:
                status[c] = CONVERGED
                for pk in range(n_pairs):
                    sep_out[c, pk] = sep[pk]
                break
            for i in range(n):
                th[i] = new[i]
            if known:  # the next iteration's separations, computed by the line search
                for pk in range(n_pairs):
                    sep[pk] = sep_t[pk]


def solve(
    ax: NDArray[np.int64],
    gax: NDArray[np.int64],
    theta: NDArray[np.float64],
    lower: NDArray[np.float64],
    upper: NDArray[np.float64],
    fz: NDArray[np.float64] | None,
    energy: tuple[Any, ...],
    tables: CheckTables,
    parallel: tuple[NDArray[np.int64], NDArray[np.int64]],
    kf: int,
    length: float,
    steps: NDArray[np.float64],
    h: float,
    tol: float,
    max_iter: int,
    kkt_rtol: float,
    slots: int,
    cap: int,
    separations: NDArray[np.float64] | None = None,
) -> tuple[NDArray[Any], ...]:
    """The compiled iterations of R cases from ``theta`` (R, N), the contact onset: the angles
    (R, N), multipliers and contact-point keys (R, S), iterations, KKT residual and status (R,)
    (:data:`CONVERGED`, :data:`UNCONVERGED` or :data:`HANDED_BACK`: the state at the iteration the
    NumPy loop is to take). ``energy`` the joint problem's arrays (:func:`_joint`), ``tables`` the
    check's, ``parallel`` the body table's parallel directions, ``steps`` (J, N) the central
    differences' steps of size ``h``. ``separations`` (R, P), if given, receives each converged
    case's separations at its angles: those of :func:`selaxis.contact.pair_separations` with
    ``exact`` (the same bits) within ``_RANGE`` of the length (every touching pair's), a lower
    bound above that elsewhere (:func:`_separations`)."""
    r, n = theta.shape
    s_all = tables.pairs.shape[0] * slots
    th = np.array(theta, dtype=np.float64)
    lam = np.zeros((r, s_all))
    keys = np.full((r, s_all), -1, dtype=np.int64)
    iterations = np.zeros(r, dtype=np.int64)
    residual = np.full(r, np.inf)
    status = np.full(r, UNCONVERGED, dtype=np.int64)
    if r == 0:
        return th, lam, keys, iterations, residual, status
    announce(_solve, 4, "the contact solve")
    has_fz = 0 if fz is None else 1
    fz_a = tables.no_frozen if fz is None else np.array(fz, dtype=np.float64)
    sep = np.empty((r, tables.pairs.shape[0])) if separations is None else separations
    ax, gax = _c(ax, np.int64), _c(gax, np.int64)
    lower, upper, steps = _c(lower, np.float64), _c(upper, np.float64), _c(steps, np.float64)
    energy = tuple(_c(a, np.float64) if isinstance(a, np.ndarray) else a for a in energy)
    _solve(
        ax, gax, th, lower, upper, fz_a, has_fz, energy, tuple(tables[:-1]), parallel, kf, length, steps, h,
        tol, max_iter, kkt_rtol, cap, lam, keys, iterations, residual, status, sep, np.zeros(r, np.bool_),
    )  # fmt: skip
    return th, lam, keys, iterations, residual, status


@numba.njit(cache=True, error_model="numpy")
def _single(
    ax: Any, gax: Any, th0: Any, lower: Any, upper: Any, k: Any, f: Any, cst: Any, convex: Any, zeros: Any,
    tab: Any, par: Any, kf: Any, steps: Any, h: Any, tol: Any, max_iter: Any, kkt_rtol: Any, slots: Any,
    cap: Any, onset_tol: Any, f0: Any, chain: Any, limit_tol: Any, touch_tol: Any,
) -> Any:  # pragma: no cover - compiled  # fmt: skip
    """One case from the flat reference, its paper-model equilibrium ``th0`` (N,)
    interpenetrating: the contact onset (:func:`selaxis._contact_solve_jit._onset_case`), the
    loop from there (:func:`_solve`, the onset's separations at its start handed on) and, where
    it converges, the finish (:func:`selaxis._finish_jit._finish`) in one call: the steps and the
    bits of the batched path's three calls (the onset, :func:`solve`, the finish), without their
    dispatch. ``k``, ``lower``, ``upper`` (N,), ``f`` (N, K) and ``cst`` (8, N, K) the joint rows
    (:data:`selaxis._finish_jit.CONSTANTS`), ``zeros`` (N,) their bend0 and rest, ``chain`` the
    finish's element arrays (W, W2, q, length, solid_validity); ``f0`` (1,) the onset's f(0)
    where known, else NaN, which it then receives. Returns the angles (N,), iterations, KKT
    residual, status (:data:`CONVERGED` ...), and the finish's energy, at_limit, margin,
    through, solid (N,), tip (4, 4) and touching (N + 1, N + 1) (zeros unless converged)."""
    n = ax.shape[0]
    length = chain[3]
    n_pairs = tab[12].shape[0]
    fz = np.zeros((1, n, 3, 3))
    sep, sep_w, th_w = np.empty((1, n_pairs)), np.empty(n_pairs), np.empty(n)
    held = np.zeros(1, np.bool_)
    scratch = _scratch(n, tab[4].shape[3])
    s, _, fa, known = _onset_case(
        ax, th0, fz[0], 0, tab, onset_tol, _RANGE * length, f0[0], th_w, sep_w, sep[0], scratch
    )  # fmt: skip
    f0[0], held[0] = fa, known
    th = np.empty((1, n))
    for i in range(n):
        th[0, i] = s * th0[i]  # (the batched path's onset[:, None] * theta0)
    s_all = n_pairs * slots
    lam, keys = np.zeros((1, s_all)), np.full((1, s_all), -1, np.int64)
    its, res = np.zeros(1, np.int64), np.full(1, np.inf)
    status = np.full(1, UNCONVERGED, np.int64)
    en = (k, f, cst[0], cst[1], cst[2], cst[3], cst[4], cst[5], cst[7], zeros, zeros, convex)
    ax2, gax2 = ax.reshape(1, n), gax.reshape(1, n)
    _solve(ax2, gax2, th, lower.reshape(1, n), upper.reshape(1, n), fz, 0, en, tab, par, kf, length, steps,
           h, tol, max_iter, kkt_rtol, cap, lam, keys, its, res, status, sep, held)  # fmt: skip
    energy, margin, tip = np.zeros(1), np.zeros((1, n)), np.zeros((1, 4, 4))
    flags = np.zeros((3, 1, n), np.bool_)  # at_limit, through, solid (as finish() passes them)
    at_limit, through, solid = flags[0], flags[1], flags[2]
    touching = np.zeros((1, n + 1, n + 1), np.bool_)
    if status[0] == CONVERGED:
        _finish(ax2, th, k, f, cst, convex, lower, upper, limit_tol, chain[0], chain[1], chain[2], length,
                chain[4], sep, tab[12], touch_tol, energy, at_limit, margin, through, solid, tip,
                touching)  # fmt: skip
    return (th[0], its[0], res[0], status[0], energy[0], at_limit[0], margin[0], through[0], solid[0], tip[0],
            touching[0])  # fmt: skip


def single(*operands: Any) -> tuple[Any, ...]:
    """:func:`_single` of one case (its operands C-contiguous, writeable where the batched path's
    are, and of their dtypes, as :func:`selaxis._contact_solver.single_contact` keeps them)."""
    announce(_single, 4, "the contact solve")
    return _single(*operands)  # type: ignore[no-any-return]
