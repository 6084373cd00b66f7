"""The self-weight's coupled Newton solve (:func:`selaxis.gravity.solve_coupled`) compiled by Numba.

With gravity the energy no longer separates by joint, and forward statics minimises it over all
joints of a case together by projected Newton. NumPy runs that loop over a batch, with a few
dozen array calls per iteration (the body poses, gravity's gradient and Hessian, the joints'
spans, an eigen-decomposition, a line search): 0.4-0.6 ms per iteration for batches of up to
some 64 cases, so the many small batches of a sweep (a plan's force refinement, a design's
plans) took tens of milliseconds per call. Here each case runs the whole loop in one compiled call, on the
pieces the other compiled modules hold: the body poses of :mod:`selaxis._contact_jit` and the
joints' energy of :mod:`selaxis._joint_jit`.

The iteration is :func:`selaxis.gravity.solve_coupled`'s step for step: the joints a bound or a
kink of the tendon term holds are fixed, the Newton step on the others (negative curvature
flipped, at most 0.25 rad), projected onto the limits, stopped at a kink it would cross, halved
until the energy decreases (Armijo), and the same convergence test. The float operations follow
the NumPy functions' order, but sums over joints and bodies run in another order and the
eigen-decomposition comes from cyclic Jacobi rotations (:func:`_eigh`) instead of LAPACK, so the
two agree to the iteration's tolerance, not bit for bit (tests/test_gravity.py). A case whose
energy or derivatives are not finite (absurd inputs) stops with NaN angles, as the NumPy loop's
would end.

Cached on disk like :mod:`selaxis._kernel_jit`. Numba keys a cache entry on its own file only,
while its code links the compiled pieces of the modules it calls: :data:`DEPENDS_DIGEST` names
their sources (:mod:`selaxis._contact_jit`, :mod:`selaxis._joint_jit`), so that an edit of one of
them must change this file too (a test checks the digest), which invalidates its cache.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from ._contact_jit import _bodies_into
from ._contact_jit import _operand as _c
from ._joint_jit import _energy, _joint, _project
from ._kernel_jit import announce

#: The first 16 hex digits of the sha256 of ``_contact_jit.py`` and ``_joint_jit.py`` read one
#: after the other (see the module's docstring; tests/test_gravity.py).
DEPENDS_DIGEST = "ff8d09d47d519464"

_EPS = 2.220446049250313e-16
#: Cases from which the batch runs in parallel (numba.prange); below it on the calling thread.
PARALLEL_CASES = 64


@numba.njit(cache=True, error_model="numpy")
def _weight(case: Any, th: Any, order: Any, grad: Any, H: Any, wk: Any) -> Any:  # pragma: no cover - compiled
    """Gravity's energy V_g of one case at ``th`` (N,) (:meth:`selaxis.gravity.GravityModel.terms`)
    and the size of the products it sums (its round-off's scale); for ``order`` 2 its gradient
    into ``grad`` (N,) and Hessian into ``H`` (N, N) too. ``case`` holds the case's axes (N,),
    frozen rotations (N, 3, 3) and whether it has them, the element's ``axis_hat_tables`` and
    joint points, the selected joints' axes ``u`` (N, 3), the bodies' ``mass`` (N + 1,), the
    mass ``beyond`` each joint (N,), the bodies' centroids ``cen`` (N + 1, 3) and gravity ``g``
    (3,); ``wk`` the work arrays (:func:`_work`)."""
    ax, fz, has_fz, W, W2, q, u, mass, beyond, cen, g = case
    R, p, Ri, Rf, t, mc, C, om, a, v = wk
    n = th.shape[0]
    _bodies_into(ax, th, fz, has_fz, W, W2, q, R, p, Ri, Rf, t)
    total, size = 0.0, 0.0
    for b in range(n + 1):
        dot = 0.0
        for x in range(3):
            c = R[b, x, 0] * cen[b, 0] + R[b, x, 1] * cen[b, 1] + R[b, x, 2] * cen[b, 2] + p[b, x]
            mc[b, x] = mass[b] * c
            dot += mc[b, x] * g[x]
            size += abs(mc[b, x] * g[x])
        total += dot
    energy = -total
    if order == 0:
        return energy, size
    for x in range(3):  # C_i: the weighted centroids of the bodies beyond joint i (i + 1 .. N)
        acc = 0.0
        for i in range(n - 1, -1, -1):
            acc += mc[i + 1, x]
            C[i, x] = acc
    for i in range(n):
        for x in range(3):
            om[i, x] = R[i, x, 0] * u[i, 0] + R[i, x, 1] * u[i, 1] + R[i, x, 2] * u[i, 2]
            qw = R[i, x, 0] * q[i, 0] + R[i, x, 1] * q[i, 1] + R[i, x, 2] * q[i, 2] + p[i, x]
            v[x] = C[i, x] - beyond[i] * qw
        a[i, 0] = om[i, 1] * v[2] - om[i, 2] * v[1]
        a[i, 1] = om[i, 2] * v[0] - om[i, 0] * v[2]
        a[i, 2] = om[i, 0] * v[1] - om[i, 1] * v[0]
        grad[i] = -(a[i, 0] * g[0] + a[i, 1] * g[1] + a[i, 2] * g[2])
    for j in range(n):  # H_ij = -omega_i . (a_j x g) for i <= j; symmetric
        axg0 = a[j, 1] * g[2] - a[j, 2] * g[1]
        axg1 = a[j, 2] * g[0] - a[j, 0] * g[2]
        axg2 = a[j, 0] * g[1] - a[j, 1] * g[0]
        for i in range(j + 1):
            h = -(om[i, 0] * axg0 + om[i, 1] * axg1 + om[i, 2] * axg2)
            H[i, j] = h
            H[j, i] = h
    return energy, size


@numba.njit(cache=True, error_model="numpy")
def _work(n: Any) -> Any:  # pragma: no cover - compiled
    """The work arrays of :func:`_weight` for a case of ``n`` joints."""
    return (
        np.empty((n + 1, 3, 3)), np.empty((n + 1, 3)), np.empty((3, 3)), np.empty((3, 3)), np.empty(3),
        np.empty((n + 1, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty(3),
    )  # fmt: skip


@numba.njit(cache=True, error_model="numpy")
def _eigh(A: Any, lam: Any, V: Any) -> None:  # pragma: no cover - compiled
    """Eigenvalues ``lam`` (n,) and eigenvectors (the columns of ``V`` (n, n)) of the symmetric,
    finite ``A`` (n, n), which it overwrites: cyclic Jacobi rotations until the off-diagonal part
    is below round-off of the whole (``A``'s Frobenius norm: LAPACK's accuracy, with no call out
    of the loop; a case's matrices are a few joints across). ``A`` is first scaled by the power
    of two nearest its largest entry (exactly), so that the squares the test sums neither
    overflow nor underflow whatever its magnitude."""
    n = A.shape[0]
    big = 0.0
    for i in range(n):
        for j in range(n):
            V[i, j] = 1.0 if i == j else 0.0
            big = max(big, abs(A[i, j]))
    if big == 0.0:
        for i in range(n):
            lam[i] = 0.0
        return
    unit = 2.0 ** np.floor(np.log2(big))
    for i in range(n):
        for j in range(n):
            A[i, j] /= unit
    for sweep in range(64):
        off, total = 0.0, 0.0
        for p in range(n):
            total += A[p, p] * A[p, p]
            for q in range(p + 1, n):
                off += A[p, q] * A[p, q]
        total += 2.0 * off
        if off == 0.0 or 2.0 * off <= _EPS * _EPS * total:
            break
        for p in range(n - 1):
            for q in range(p + 1, n):
                apq = A[p, q]
                if apq == 0.0:
                    continue
                small, dp, dq = 100.0 * abs(apq), abs(A[p, p]), abs(A[q, q])
                if sweep > 3 and dp + small == dp and dq + small == dq:
                    A[p, q] = A[q, p] = 0.0  # below the round-off of both diagonal entries
                    continue
                tau = (A[q, q] - A[p, p]) / (2.0 * apq)
                if abs(tau) > 1e150:
                    t = 0.5 / tau
                else:
                    t = (1.0 if tau >= 0.0 else -1.0) / (abs(tau) + np.sqrt(1.0 + tau * tau))
                c = 1.0 / np.sqrt(1.0 + t * t)
                s = t * c
                for k in range(n):
                    akp, akq = A[k, p], A[k, q]
                    A[k, p] = c * akp - s * akq
                    A[k, q] = s * akp + c * akq
                for k in range(n):
                    apk, aqk = A[p, k], A[q, k]
                    A[p, k] = c * apk - s * aqk
                    A[q, k] = s * apk + c * aqk
                A[p, q] = A[q, p] = 0.0
                for k in range(n):
                    vkp, vkq = V[k, p], V[k, q]
                    V[k, p] = c * vkp - s * vkq
                    V[k, q] = s * vkp + c * vkq
    for i in range(n):
        lam[i] = A[i, i] * unit


@numba.njit(cache=True, error_model="numpy")
def _state(
    base: Any, th: Any, side: Any, en: Any, eg: Any, gg: Any, gH: Any, grad: Any, H: Any, scale: Any
) -> Any:  # pragma: no cover - compiled
    """The full energy of one case at ``th`` (:func:`selaxis.gravity.coupled_state`), gravity's
    energy and its size ``eg``, gradient ``gg`` and Hessian ``gH`` there given (:func:`_weight`): its
    gradient, Hessian and torque scale into ``grad``, ``H``, ``scale``; returns the energy and the
    size of the energies that cancel. ``side`` (N,) the one-sided derivatives' direction at a
    kink (0: each tendon's pulling side)."""
    n = th.shape[0]
    energy, size = 0.0, 0.0
    for i in range(n):
        v, gi, hi, ai = _joint(base + i, th[i], side[i], en, 2)
        energy += v
        size += abs(v)
        grad[i] = gi + gg[i]
        scale[i] = ai + _EPS + abs(gg[i])
        for j in range(n):
            H[i, j] = (hi if i == j else 0.0) + gH[i, j]
    return energy + eg[0], size + eg[1]


@numba.njit(cache=True, error_model="numpy")
def _case(
    r: Any, ax: Any, fz: Any, has_fz: Any, W: Any, W2: Any, q: Any, u: Any, beyond: Any, mass: Any, cen: Any,
    g: Any, en: Any, lower: Any, upper: Any, tol: Any, max_iter: Any, bound_tol: Any, max_step: Any,
    theta: Any, iterations: Any, converged: Any,
) -> None:  # pragma: no cover - compiled  # fmt: skip
    """:func:`selaxis.gravity.solve_coupled` of case ``r`` from theta = 0: its angles, iterations
    and convergence into row r of ``theta``, ``iterations``, ``converged``."""
    n = ax.shape[1]
    base = r * n
    axr = ax[r]
    fzr = fz[r] if has_fz else fz[0]
    case = (axr, fzr, has_fz, W, W2, q, u[r], mass[r], beyond[r], cen[r], g[r])
    lo, hi = lower[r], upper[r]
    kink = np.empty(n)
    for i in range(n):
        kink[i] = -en[9][base + i]
    wk = _work(n)
    th = np.zeros(n)
    grad, gl, gr_, scale, gg = np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    H, gH, Hm, vec = np.empty((n, n)), np.empty((n, n)), np.empty((n, n)), np.empty((n, n))
    lam = np.empty(n)
    on = np.zeros(n, dtype=np.bool_)
    free = np.zeros(n, dtype=np.bool_)
    side = np.zeros(n)
    d, trial, new = np.empty(n), np.empty(n), np.empty(n)
    for it in range(1, max_iter + 1):
        any_on = False
        for i in range(n):
            on[i] = th[i] == kink[i]
            any_on |= on[i]
            side[i] = 0.0
        eg = _weight(case, th, 2, gg, gH, wk)  # (smooth: the same on both sides of a kink)
        if any_on:  # each kinked joint's one-sided derivatives toward the side it descends to
            for i in range(n):
                side[i] = -1.0
            _state(base, th, side, en, eg, gg, gH, gl, H, scale)
            for i in range(n):
                side[i] = 1.0
            _state(base, th, side, en, eg, gg, gH, gr_, H, scale)
            for i in range(n):
                free[i] = not (on[i] and gl[i] <= 0.0 and gr_[i] >= 0.0)  # (a kink holds it)
                side[i] = -1.0 if on[i] and gl[i] > 0.0 and gl[i] > -gr_[i] else 1.0
        else:
            for i in range(n):
                free[i] = True
        e0, size = _state(base, th, side, en, eg, gg, gH, grad, H, scale)
        finite = np.isfinite(e0)
        for i in range(n):
            finite &= np.isfinite(grad[i])
            for j in range(n):
                finite &= np.isfinite(H[i, j])
        if not finite:
            for i in range(n):
                theta[r, i] = np.nan
            iterations[r] = it
            converged[r] = False
            return
        for i in range(n):
            at_lo = th[i] <= lo[i] + bound_tol and grad[i] > 0.0
            at_hi = th[i] >= hi[i] - bound_tol and grad[i] < 0.0
            free[i] &= not (at_lo or at_hi)
        # Newton step on the free joints, negative curvature flipped: a descent direction always.
        for i in range(n):
            for j in range(n):
                Hm[i, j] = H[i, j] if free[i] and free[j] else (1.0 if i == j else 0.0)
        _eigh(Hm, lam, vec)
        big_lam = 0.0
        for k in range(n):
            big_lam = max(big_lam, abs(lam[k]))
        floor = 1e-8 * big_lam + _EPS
        big = 0.0
        for i in range(n):
            d[i] = 0.0
        for k in range(n):
            proj = 0.0
            for i in range(n):
                if free[i]:
                    proj += vec[i, k] * grad[i]
            w = proj / max(abs(lam[k]), floor)
            for i in range(n):
                d[i] -= vec[i, k] * w
        for i in range(n):
            if not free[i]:
                d[i] = 0.0
            big = max(big, abs(d[i]))
        shrink = min(1.0, max_step / max(big, _EPS))
        for i in range(n):
            d[i] *= shrink
        # Armijo: halve the step until the energy decreases.
        alpha = 1.0
        for i in range(n):
            new[i] = th[i]
        for _ in range(40):
            for i in range(n):
                trial[i] = th[i] + alpha * d[i]
            _project(th, trial, lo, hi, kink)  # (stopped at a kink it would cross)
            drop = 0.0
            for i in range(n):
                drop += grad[i] * (trial[i] - th[i])
            e_trial = _energy(base, trial, en) + _weight(case, trial, 0, gg, gH, wk)[0]
            if e_trial <= e0 + 1e-4 * drop + 64 * _EPS * size:
                for i in range(n):
                    new[i] = trial[i]
                break
            alpha *= 0.5
        step = 0.0
        small = True
        for i in range(n):
            step = max(step, abs(new[i] - th[i]))
            reach = 0.0
            for j in range(n):
                reach += abs(H[i, j])
            proj_g = grad[i] if free[i] else 0.0
            small &= abs(proj_g) <= 1e-9 * scale[i] + 2.0 * tol * reach
        for i in range(n):
            th[i] = new[i]
            theta[r, i] = new[i]
        iterations[r] = it
        if (step < tol and small) or step == 0.0:
            converged[r] = small
            return
    converged[r] = False


@numba.njit(cache=True, error_model="numpy")
def _run_serial(
    ax: Any, fz: Any, has_fz: Any, W: Any, W2: Any, q: Any, u: Any, beyond: Any, mass: Any, cen: Any, g: Any,
    en: Any, lower: Any, upper: Any, tol: Any, max_iter: Any, bound_tol: Any, max_step: Any, theta: Any,
    iterations: Any, converged: Any,
) -> None:  # pragma: no cover - compiled  # fmt: skip
    """:func:`_case` for every case, on the calling thread."""
    for r in range(ax.shape[0]):
        _case(r, ax, fz, has_fz, W, W2, q, u, beyond, mass, cen, g, en, lower, upper, tol, max_iter,
              bound_tol, max_step, theta, iterations, converged)  # fmt: skip


@numba.njit(parallel=True, cache=True, error_model="numpy")
def _run_parallel(
    ax: Any, fz: Any, has_fz: Any, W: Any, W2: Any, q: Any, u: Any, beyond: Any, mass: Any, cen: Any, g: Any,
    en: Any, lower: Any, upper: Any, tol: Any, max_iter: Any, bound_tol: Any, max_step: Any, theta: Any,
    iterations: Any, converged: Any,
) -> None:  # pragma: no cover - compiled  # fmt: skip
    """:func:`_case` for every case, in parallel (each case alone: the same bits as serial)."""
    for r in numba.prange(ax.shape[0]):
        _case(r, ax, fz, has_fz, W, W2, q, u, beyond, mass, cen, g, en, lower, upper, tol, max_iter,
              bound_tol, max_step, theta, iterations, converged)  # fmt: skip


def solve(
    ax: NDArray[np.int64],
    fz: NDArray[np.float64] | None,
    chain: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]],
    axes_u: NDArray[np.float64],
    beyond: NDArray[np.float64],
    mass: NDArray[np.float64],
    centroid: NDArray[np.float64],
    gravity: NDArray[np.float64],
    energy: tuple[Any, ...],
    lower: NDArray[np.float64],
    upper: NDArray[np.float64],
    tol: float,
    max_iter: int,
    bound_tol: float,
    max_step: float,
) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.bool_]]:
    """The coupled solve of M cases: axes ``ax`` (M, N), frozen rotations ``fz`` (M, N, 3, 3) or
    None, ``chain`` the element's ``axis_hat_tables`` and joint points, the selected joints' axes
    ``axes_u`` (M, N, 3) and the mass ``beyond`` each joint (M, N) (the gravity model's), the
    bodies' ``mass`` (M, N + 1) and ``centroid`` (M, N + 1, 3), ``gravity`` (M, 3), the joint problem's
    arrays ``energy`` (:func:`selaxis._joint_jit.operands`, M * N rows) and limits (M, N).
    Returns the angles (M, N), iterations (M,) and whether each case converged (M,)."""
    m_rows, n = ax.shape
    theta = np.zeros((m_rows, n))
    iterations = np.zeros(m_rows, dtype=np.int64)
    converged = np.zeros(m_rows, dtype=np.bool_)
    if m_rows == 0:
        return theta, iterations, converged
    fn = _run_parallel if m_rows >= PARALLEL_CASES else _run_serial
    announce(fn, 5, "the coupled gravity solve")
    W, W2, q = (_c(a, np.float64) for a in chain)
    has_fz = fz is not None
    fz_a = np.zeros((1, n, 3, 3)) if fz is None else _c(np.broadcast_to(fz, (m_rows, n, 3, 3)), np.float64)
    energy = tuple(_c(a, np.float64) if isinstance(a, np.ndarray) else a for a in energy)
    fn(
        _c(ax, np.int64), fz_a, has_fz, W, W2, q, _c(axes_u, np.float64), _c(beyond, np.float64),
        _c(mass, np.float64), _c(centroid, np.float64),
        _c(gravity, np.float64), energy, _c(lower, np.float64), _c(upper, np.float64), float(tol),
        int(max_iter), float(bound_tol), float(max_step), theta, iterations, converged,
    )  # fmt: skip
    return theta, iterations, converged
