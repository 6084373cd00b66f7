"""The constrained equilibrium under self-contact (:mod:`selaxis.contact`'s solver).

Where an equilibrium passes bodies through each other (:func:`selaxis.contact.interpenetrating`),
:func:`statics_contact` re-solves it: the minimum of the potential energy among contact-free
shapes, bodies touching. :func:`solve_contact` is the batched sequential-QP method (contact
features and their smooth gaps, one QP per smooth piece, an l1-merit line search), and
:func:`constrained_equilibrium` the one-case-at-a-time SLSQP minimisation it falls back on;
:func:`checked_result` applies the check and the re-solve to a result of the compiled fast path.
The public names are importable from :mod:`selaxis.contact`.
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass, fields, replace
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from . import _onset_rule as rule
from ._arrays import EPS
from ._contact_points import (
    _CHOICES,
    _FD,
    _NEAR,
    _RANGE,
    _SLOTS,
    _contact_features,
    _parallel,
    contact_constraints,
    face_edge_slots,
    fd_steps,
)
from ._joint import LIMIT_TOL, JointProblem, JointSolution
from ._kernel import check_backend
from ._lazy import module
from .contact import (
    CONTACT_TOL,
    _all_pairs,
    _check_tables,
    _separations,
    _slabs,
    check_kind,
    pair_separations,
    touching_matrix,
    touching_tol,
)
from .geometry import Element
from .gravity import GravityModel, _energy, coupled_state, take_cases
from .kinematics import FrozenShape, _poses

#: Joints this close to a limit (rad) after the constrained minimisation rest on it.
_SNAP = 1e-7
#: KKT residual, relative to the largest torque, accepted as a constrained equilibrium.
_KKT_RTOL = 1e-5
#: The farthest (rad) the polish of an SLSQP result (:func:`statics_contact`) may move it.
_POLISH_MOVE = 1e-3
#: Pairs within this of contact (mm) count as touching in the KKT check of a result
#: (:func:`_kkt_residual`).
_KKT_TOUCH = 1e-5
#: A shape the step's length stops with its step multipliers pressing a contact point farther
#: than this (mm) from touching is checked by :func:`_kkt_residual` (:func:`solve_contact`).
_SHORT_OF_TOUCHING = 1e-7
#: The contact onset along ``s * theta0`` is bracketed to 2**-_ONSET_HALVINGS (:func:`_onset`).
_ONSET_HALVINGS = 40


def solve_kind(backend: str | None, cases: int) -> str:
    """ "compiled" or "numpy": how the constrained solve of ``cases`` evaluations runs, for the
    ``backend`` forward statics was given. As :func:`selaxis.contact.check_kind` (so
    ``backend="compiled"``, what sweeps and a calibration fit ask for, compiles the solve once,
    announced, where nothing is cached), and compiled too wherever Numba is already imported in
    this process and the compiled pieces are loaded or in their disk cache (a one-off process
    that never imported Numba does not pay for the import, and a small case never waits for a
    compile), unless ``$SELAXIS_BACKEND`` is "numpy": an explicit ``backend="numpy"`` chooses
    the joints' solver, and takes the loaded pieces too, so that the backends agree on a
    contact-limited shape. The solve is a minimisation to a tolerance: the kind changes
    round-off (:mod:`selaxis._contact_solve_jit`), and it is the one choice that depends on what
    the process loaded before, so a contact-limited shape's last bits may too. In a hard case
    (large forces folding solid segments, several contacts) that round-off can part the two
    loops' paths, and the case then ends in another constrained minimum or unconverged: a
    review found one of 40 such cases of a fuzz-drawn element, 0.11 rad apart, converged on
    NumPy pieces and unconverged after the compiled ones had loaded (tests/test_contact_solve.py
    asks the same flags of at least 90 % of a hard batch)."""
    kind = check_kind(backend, cases)
    if kind == "numpy" and "numba" in sys.modules and os.environ.get("SELAXIS_BACKEND") != "numpy":
        if module(_SOLVE_JIT).ready():
            return "compiled"
    return kind


#: The compiled modules (they load Numba: imported where first needed, :func:`module`).
_SOLVE_JIT = f"{__package__}._contact_solve_jit"
_LOOP_JIT = f"{__package__}._contact_loop_jit"
_FINISH_JIT = f"{__package__}._finish_jit"


#: Iterations of the SQP before a case is left unconverged (for SLSQP).
MAX_ITER = 60


def _loop_fits(tables: Any) -> bool:
    """Whether the compiled loop's contact slots cover the element's body table (every pair of
    vertex counts: :data:`_SLOTS` at most)."""
    return bool(tables.V.shape[3] ** 2 >= _SLOTS)


def _onset(
    element: Element, ax: NDArray[np.int64], theta0: NDArray[np.float64], fz: FrozenShape | None, kind: str
) -> NDArray[np.float64]:
    """The contact onset s in [0, 1] of ``s * theta0`` (R, N): where a slowly applied load first
    brings bodies into contact, contact-free (no pair's exact phi negative) at s and in contact
    within 2**-40 above it, found by :mod:`selaxis._onset_rule` on the smallest exact separation
    (its compiled twin where ``kind`` is "compiled"; here case by case between evaluations
    batched over the cases still open: the same steps)."""
    r = theta0.shape[0]
    if kind == "compiled":
        rot = None if fz is None else np.broadcast_to(fz.rotations, ax.shape + (3, 3))
        close = _RANGE * element.length  # (the loop's exact range: the result does not depend on it)
        return module(_SOLVE_JIT).onset(ax, theta0, rot, _check_tables(element), _ONSET_HALVINGS, close=close)
    tol = 2.0**-_ONSET_HALVINGS

    def smallest(rows: NDArray[np.intp], s: NDArray[np.float64]) -> NDArray[np.float64]:
        part = None if fz is None else fz.take(rows)
        th = s[:, None] * theta0[rows]
        return pair_separations(element, ax[rows], th, part, exact=True, kind=kind).min(-1, initial=np.inf)

    every = np.arange(r)
    ends = [smallest(every, np.full(r, e)) for e in (0.0, 1.0)]
    state = [rule.start(float(fa), float(fb)) for fa, fb in zip(*ends, strict=True)]
    steps = 0
    while True:
        open_ = np.array([c for c in range(r) if state[c][4] - state[c][0] > tol], dtype=np.intp)
        if open_.size == 0:
            break
        x = np.array([rule.next_point(state[c], tol, steps) for c in open_])
        for c, xc, fc in zip(open_, x, smallest(open_, x), strict=True):
            state[c] = rule.take(state[c], float(xc), float(fc))
        steps += 1
    return np.array([st[0] for st in state], dtype=np.float64)


@dataclass(frozen=True)
class ContactSolution:
    theta: NDArray[np.float64]  # (R, N)
    converged: NDArray[np.bool_]  # (R,)
    iterations: NDArray[np.int64]  # (R,)
    residual: NDArray[np.float64]  # (R,) KKT residual, N·mm


def constrained_equilibrium(
    element: Element,
    ax: NDArray[np.int64],
    theta0: NDArray[np.float64],
    lower: NDArray[np.float64],
    upper: NDArray[np.float64],
    frozen: FrozenShape | None,
    energy: EnergyCallback,
    tol: float,
    kink: NDArray[np.float64] | None = None,
) -> ContactSolution:
    """Minimise the energy of each case among contact-free shapes (SLSQP, one case at a time).

    ``theta0`` (R, N) are the unconstrained equilibria, which interpenetrate; ``energy(r, theta,
    side)`` returns case r's energy and gradient; ``kink`` (R, N) the angles where the tendon term
    has a kink (the check of the result asks both sides there), or None. Each case starts from
    the contact-free shape nearest along the way from the reference to ``theta0`` (``s *
    theta0``, the contact onset s of :func:`_onset`), the shape reached first under a
    slowly applied load, and is minimised
    with ``phi_ab >= 0`` for every checked pair and the joint limits as bounds.

    SLSQP's last bits depend on OpenBLAS's thread count (one thread against two or more) and on
    its CPU kernel (AVX2's against AVX-512's): the same inputs, other bits, and in a hard case
    another path with them. Such a case can end at another shape (6e-5 and 1.3e-3 rad apart
    seen on 4-segment elements under 222 and 391 N), or flagged on one and not the other.
    """
    from scipy.optimize import minimize

    rows = theta0.shape[0]
    theta = np.empty_like(theta0)
    converged = np.zeros(rows, dtype=bool)
    iterations = np.zeros(rows, dtype=np.int64)
    residual = np.zeros(rows)
    for r in range(rows):
        phi, many = _case_separations(element, ax[r], None if frozen is None else frozen.take(np.array([r])))
        start = _bisected_onset(theta0[r], many) * theta0[r]
        res = minimize(
            lambda t, r=r: energy(r, t, None),
            start,
            jac=True,
            method="SLSQP",
            bounds=list(zip(lower[r], upper[r], strict=True)),
            constraints=[{"type": "ineq", "fun": phi}],
            options={"ftol": 1e-12, "maxiter": 200},
        )
        # SLSQP stops within about 1e-8 rad of a bound it rests on: put such joints on it, and
        # pull a hair of remaining overlap back toward the contact-free start.
        x = np.clip(res.x, lower[r], upper[r])
        x = np.where(upper[r] - x < _SNAP, upper[r], np.where(x - lower[r] < _SNAP, lower[r], x))
        x = _restore(x, phi, lower[r], upper[r], many=many)
        theta[r] = x
        iterations[r] = res.nit
        gap = phi(theta[r]).min()
        kink_r = None if kink is None else kink[r]
        residual[r] = _case_residual(energy, r, theta[r], phi, many, lower[r], upper[r], kink_r)
        scale = np.abs(energy(r, theta[r], None)[1]).max() + 1.0
        converged[r] = gap >= 0.0 and residual[r] <= _KKT_RTOL * scale
        _ = tol
    return ContactSolution(theta, converged, iterations, residual)


#: phi at several angles at once, (K, P) for K angle rows (N,) (the rows' bits those of one at a time).
_Many = Callable[[list[NDArray[np.float64]]], NDArray[np.float64]]


def _case_separations(
    element: Element, ax: NDArray[np.int64], fz: FrozenShape | None
) -> tuple[Callable[[NDArray[np.float64]], NDArray[np.float64]], _Many]:
    """phi (P,) of one case (axes ``ax`` (N,), frozen reference ``fz`` of one case or None) at
    angles (N,), exact, and at several angles at once (each row the bits of the single call)."""
    n = element.n_segments
    slabs = _slabs(element, tuple(int(a) for a in ax))
    last: list[Any] = [None, None]  # the last angles asked and their phi (read-only)

    def phi(t: NDArray[np.float64]) -> NDArray[np.float64]:
        # SLSQP asks the constraint at the same angles twice (its value, then the finite
        # differences' base point): the second time is the first's answer.
        key = t.tobytes()
        if key != last[0]:
            bodies = _poses(element, ax[None], t[None], fz).bodies
            value = _separations(slabs, bodies)[0]
            value.setflags(write=False)
            last[0], last[1] = key, value
        out: NDArray[np.float64] = last[1]
        return out

    def many(ts: list[NDArray[np.float64]]) -> NDArray[np.float64]:
        k = len(ts)
        fz_k = None if fz is None else fz.take(np.zeros(k, dtype=np.intp))
        bodies = _poses(element, np.broadcast_to(ax, (k, n)), np.array(ts), fz_k).bodies
        return _separations(slabs, bodies)

    return phi, many


def _refitted_residual(
    element: Element, ax: NDArray[np.int64], theta: NDArray[np.float64], lower: NDArray[np.float64],
    upper: NDArray[np.float64], kink: NDArray[np.float64], fz: FrozenShape | None, prob: JointProblem,
    grav: GravityModel | None,
) -> NDArray[np.float64]:  # fmt: skip
    """The KKT residual (N·mm) of R cases at ``theta`` (R, N) with the multipliers fitted afresh
    to the pairs that touch (within 1e-5 mm) and the limits (:func:`_kkt_residual`, the check of
    SLSQP's results), not the step QP's; ``prob`` and ``grav`` hold these cases' rows."""
    energy = _slsqp_energy(prob, grav, element.n_segments)
    out = np.empty(theta.shape[0])
    for r in range(theta.shape[0]):
        phi, many = _case_separations(element, ax[r], None if fz is None else fz.take(np.array([r])))
        out[r] = _case_residual(energy, r, theta[r], phi, many, lower[r], upper[r], kink[r])
    return out


def _case_residual(
    energy: EnergyCallback, r: int, theta: NDArray[np.float64], phi: Callable[[NDArray[np.float64]],
    NDArray[np.float64]], many: _Many, lower: NDArray[np.float64], upper: NDArray[np.float64],
    kink: NDArray[np.float64] | None,
) -> float:  # fmt: skip
    """:func:`_kkt_residual` of case r of ``energy`` (its gradient) at ``theta`` (N,)."""

    def grad(t: NDArray[np.float64], side: NDArray[np.float64] | None) -> NDArray[np.float64]:
        return energy(r, t, side)[1]

    return _kkt_residual(theta, phi, grad, lower, upper, theta.size, kink, many=many)


def _bisected_onset(theta0: NDArray[np.float64], many: _Many, halvings: int = 50, depth: int = 3) -> float:
    """The largest s found contact-free (every phi >= 0 at ``s * theta0``) by ``halvings``
    bisection steps of [0, 1]: ``lo, hi = (mid, hi)`` where phi(mid * theta0) >= 0, else ``(lo,
    mid)``, mid = (lo + hi) / 2. The midpoints of ``depth`` steps ahead, every one the path may
    take (2**depth - 1), are asked in one call of ``many`` and the steps then walk them: the
    same midpoints and decisions as one step at a time, in a third of the calls."""
    lo, hi = 0.0, 1.0
    done = 0
    while done < halvings:
        d = min(depth, halvings - done)
        nodes = [(lo, hi)]  # a heap: node i's halves at 2i + 1 (lo, mid) and 2i + 2 (mid, hi)
        for i in range(2 ** (d - 1) - 1):
            a, b = nodes[i]
            mid = 0.5 * (a + b)
            nodes += [(a, mid), (mid, b)]
        mids = [0.5 * (a + b) for a, b in nodes]
        free = many([m * theta0 for m in mids]).min(-1) >= 0.0
        i = 0
        for _ in range(d):
            lo, hi = (mids[i], hi) if free[i] else (lo, mids[i])
            i = 2 * i + (2 if free[i] else 1)
        done += d
    return lo


def _solve(K: NDArray[np.float64], rhs: NDArray[np.float64]) -> NDArray[np.float64]:
    """K x = rhs, batched; the pseudo-inverse where a matrix is singular (non-finite input)."""
    try:
        return np.asarray(np.linalg.solve(K, rhs[..., None])[..., 0], dtype=np.float64)
    except np.linalg.LinAlgError:
        K = np.where(np.isfinite(K), K, 0.0)
        return np.asarray(
            (np.linalg.pinv(K) @ np.where(np.isfinite(rhs), rhs, 0.0)[..., None])[..., 0], dtype=np.float64
        )


def _step_qp(
    hess: NDArray[np.float64],
    grad: NDArray[np.float64],
    jac: NDArray[np.float64],
    b: NDArray[np.float64],
    valid: NDArray[np.bool_],
    d_lo: NDArray[np.float64],
    d_hi: NDArray[np.float64],
    held: NDArray[np.bool_],
    iters: int = 50,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """``min g.d + d.H.d / 2`` subject to ``J d >= b`` on the valid contact points and
    ``d_lo <= d <= d_hi``, with ``d = 0`` on the ``held`` joints: a batched primal-dual interior
    point method (H positive definite; dependent or redundant contact points are harmless).
    Returns d (R, N), the contact multipliers (R, S) and those of the lower and upper bounds."""
    r, n = grad.shape
    s_all = valid.shape[-1]
    # Only the valid contact points, packed to the front of each row.
    order = np.argsort(~valid, axis=-1, kind="stable")[:, : max(int(valid.sum(-1).max(initial=0)), 1)]
    v_c = np.take_along_axis(valid, order, -1)
    J_c = np.take_along_axis(jac, order[..., None], 1)
    b_c = np.take_along_axis(b, order, -1)
    free = ~held
    eye = np.broadcast_to(np.eye(n), (r, n, n))
    A = np.concatenate([np.where(v_c[..., None] & free[..., None, :], J_c, 0.0), eye, -eye], 1)
    on = np.concatenate([v_c, free, free], 1)
    A = np.where(on[..., None], A, 0.0)
    bb = np.where(on, np.concatenate([np.where(v_c, b_c, -1.0), d_lo, -d_hi], 1), -1.0)
    H = np.where(free[..., :, None] & free[..., None, :], hess, 0.0)
    H = H + np.where(held[..., None], np.eye(n), 0.0)
    g = np.where(free, grad, 0.0)
    m = A.shape[1]
    scale = np.abs(g).max(-1, keepdims=True) + 1.0
    d = np.zeros((r, n))
    # Rows that are off (no contact point, a held joint's bounds) keep s = 1, z = 0.
    sl = np.where(on, np.maximum((A @ d[..., None])[..., 0] - bb, 1e-2), 1.0)
    z = np.where(on, scale * 1e-2, 0.0)
    m_on = np.maximum(on.sum(-1, keepdims=True), 1)
    rows = np.arange(r)
    # The Newton matrices' regularisation (H stays as it is over the iterations).
    reg = 1e-13 * (np.abs(H).max((-2, -1), keepdims=True) + 1.0) * np.eye(n)
    for _ in range(iters):
        if rows.size == r:  # every row still converging: the arrays themselves, not copies
            Ar, Hr, gr, br, sc, onr, dr, sr, zr, m, reg_r = A, H, g, bb, scale, on, d, sl, z, m_on, reg
        else:
            Ar, Hr, gr, br, sc, onr = A[rows], H[rows], g[rows], bb[rows], scale[rows], on[rows]
            dr, sr, zr, m, reg_r = d[rows], sl[rows], z[rows], m_on[rows], reg[rows]
        At = np.swapaxes(Ar, -1, -2)
        mu = (sr * zr).sum(-1, keepdims=True) / m
        r_d = (Hr @ dr[..., None])[..., 0] + gr - (At @ zr[..., None])[..., 0]
        r_p = np.where(onr, (Ar @ dr[..., None])[..., 0] - br - sr, 0.0)
        go = (mu > 1e-15 * sc) | (np.abs(r_d).max(-1, keepdims=True) > 1e-12 * sc)
        go = (go | (np.abs(r_p).max(-1, keepdims=True) > 1e-13))[:, 0]  # rows still converging
        if not go.all():
            rows, Ar, At, Hr, r_d, r_p, dr, sr, zr, mu, m, onr, reg_r = (
                x[go] for x in (rows, Ar, At, Hr, r_d, r_p, dr, sr, zr, mu, m, onr, reg_r)
            )
        if not rows.size:
            break
        D = zr / sr
        K = Hr + At @ (D[..., None] * Ar) + reg_r

        def direction(r_c: Any, K: Any = K, At: Any = At, Ar: Any = Ar, r_d: Any = r_d, r_p: Any = r_p,
                      sr: Any = sr, zr: Any = zr, onr: Any = onr) -> tuple[Any, Any, Any, Any]:  # fmt: skip
            rhs = -r_d - (At @ ((r_c + zr * r_p) / sr)[..., None])[..., 0]
            dd = _solve(K, rhs)
            ds = np.where(onr, (Ar @ dd[..., None])[..., 0] + r_p, 0.0)
            dz = np.where(onr, -(r_c + zr * ds) / sr, 0.0)
            with np.errstate(divide="ignore", invalid="ignore"):
                a_s = np.where(ds < 0.0, -sr / ds, np.inf).min(-1)
                a_z = np.where(dz < 0.0, -zr / dz, np.inf).min(-1)
            return dd, ds, dz, np.minimum(1.0, np.minimum(a_s, a_z))[:, None]

        # Mehrotra's predictor-corrector: the affine step sets the centring.
        _, ds_a, dz_a, a_aff = direction(np.where(onr, sr * zr, 0.0))
        mu_aff = ((sr + a_aff * ds_a) * (zr + a_aff * dz_a)).sum(-1, keepdims=True) / m
        sigma = np.clip((mu_aff / np.maximum(mu, 1e-300)) ** 3, 0.0, 1.0)
        dd, ds, dz, a_max = direction(np.where(onr, sr * zr + ds_a * dz_a - sigma * mu, 0.0))
        alpha = np.minimum(1.0, 0.99 * a_max)
        d[rows] = dr + alpha * dd
        sl[rows] = np.where(onr, np.maximum(sr + alpha * ds, 1e-30), 1.0)
        z[rows] = np.where(onr, np.maximum(zr + alpha * dz, 1e-30), 0.0)
    z = np.where(on, z, 0.0)
    p = order.shape[-1]
    lam = np.zeros((r, s_all))
    np.put_along_axis(lam, order, np.where(v_c, z[:, :p], 0.0), -1)
    return np.where(held, 0.0, d), lam, z[:, p : p + n], z[:, p + n :]


def _compiled_step_qp(
    hess: NDArray[np.float64], grad: NDArray[np.float64], jac: NDArray[np.float64], b: NDArray[np.float64],
    valid: NDArray[np.bool_], d_lo: NDArray[np.float64], d_hi: NDArray[np.float64], held: NDArray[np.bool_],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:  # fmt: skip
    """:func:`_step_qp` by the compiled interior point (:func:`selaxis._contact_solve_jit.step_qp`,
    the same iteration); rows whose systems it finds not positive definite by :func:`_step_qp`."""
    d, lam, z_lo, z_hi, ok = module(_SOLVE_JIT).step_qp(hess, grad, jac, b, valid, d_lo, d_hi, held, 50)
    # Non-finite input or output (absurd inputs): the NumPy method, whose pseudo-inverse handles it.
    finite = np.isfinite(hess).all((-2, -1)) & np.isfinite(grad).all(-1) & np.isfinite(jac).all((-2, -1))
    finite &= np.isfinite(np.where(valid, b, 0.0)).all(-1) & ~np.isnan(d_lo).any(-1) & ~np.isnan(d_hi).any(-1)
    for out in (d, lam, z_lo, z_hi):
        finite &= np.isfinite(out.reshape(out.shape[0], -1)).all(-1)
    bad = np.flatnonzero(~(ok & finite))
    if bad.size:
        again = _step_qp(hess[bad], grad[bad], jac[bad], b[bad], valid[bad], d_lo[bad], d_hi[bad], held[bad])
        for out, value in zip((d, lam, z_lo, z_hi), again, strict=True):
            out[bad] = value
    return d, lam, z_lo, z_hi


def solve_contact(
    element: Element,
    ax: NDArray[np.int64],
    theta0: NDArray[np.float64],
    lower: NDArray[np.float64],
    upper: NDArray[np.float64],
    frozen: FrozenShape | None,
    prob: JointProblem,
    grav: GravityModel | None,
    kind: str,
    tol: float,
    max_iter: int = MAX_ITER,
    start: NDArray[np.float64] | None = None,
) -> ContactSolution:
    """The constrained equilibria of R interpenetrating cases at once (batched SQP).

    Each case starts from the contact-free shape nearest along the way from the reference to its
    unconstrained equilibrium ``theta0`` (R, N): ``s * theta0`` with s the contact onset
    (:func:`_onset`), the shape first reached under a slowly applied load. Each iteration takes the
    contact points of the pairs within 1 % of the length of touching (:func:`_contact_features`:
    smooth gaps ``n . (y_v - x_u)``, their derivatives by :func:`contact_constraints`) and solves
    the QP ``min g.d + d.H.d / 2`` subject to the linearised gaps, the limits and a 0.25 rad trust
    region (H the exact Hessian of the Lagrangian, made positive definite; :func:`_step_qp`). On
    a joint at a kink of the tendon term (summed bend zero) the energy is smooth piece by piece:
    one QP per piece (each side of each such joint, that side's derivatives, the joint kept on
    it), and likewise one QP per choice of separating axis where a touching pair's axes tie (the
    pair is apart when any axis separates it; :func:`_step_problems`), and the best piece's step.
    A backtracking line search on the l1 merit takes the step, stopped at kinks. A case
    converges when the step is below ``tol`` (or the KKT
    residual is round-off with every pair apart), nothing interpenetrates by more than
    ``CONTACT_TOL``, no working multiplier is negative and the KKT residual (the part of dV
    neither the contacts nor the limits carry), on every piece (every choice of tied axis too), is
    below 1e-5 of the torques; a constrained saddle (negative curvature along the contact surface)
    is stepped off instead. A case whose step stops below ``tol`` with a force on a contact point
    more than ``_SHORT_OF_TOUCHING`` short of touching converges only if the multipliers fitted
    afresh to the touching pairs and the limits balance it (:func:`_kkt_residual`); otherwise it
    stops unconverged.

    ``prob`` holds the R * N joint rows of these cases, ``grav`` their gravity model (or None);
    ``start`` (R, N), contact-free shapes to start from instead of the onset (a polish of
    SLSQP's results, :func:`statics_contact`).
    """
    r, n = theta0.shape
    limit = CONTACT_TOL * element.length
    near = _NEAR * element.length
    target = 1e-11 * element.length  # aim just on the contact-free side
    # Bisection for the first contact along s * theta0, all cases at once.
    theta = _onset(element, ax, theta0, frozen, kind)[:, None] * theta0 if start is None else start.copy()
    p = _all_pairs(n + 1).shape[0] * _SLOTS
    lam = np.zeros((r, p))
    keys = np.full((r, p), -1, dtype=np.int64)
    converged = np.zeros(r, dtype=bool)
    iterations = np.zeros(r, dtype=np.int64)
    residual = np.full(r, np.inf)
    rows = np.arange(r)
    if kind == "compiled" and grav is None and _loop_fits(_check_tables(element)):
        # The whole loop compiled, case by case; an iteration it does not cover (a QP to solve
        # by pseudo-inverse, a non-finite row, a saddle) is handed back to the loop below with
        # the state it started from.
        from . import _contact_loop_jit as L

        theta, lam, keys, iterations, residual, status = _compiled_loop(
            element, ax, theta, lower, upper, frozen, prob, tol, max_iter
        )
        converged = status == L.CONVERGED
        rows = np.flatnonzero(status == L.HANDED_BACK)
    base = iterations.copy()  # iterations taken before the loop below
    kappa = -prob.model.bend0[:, 0].reshape(r, n)  # where the summed bend is zero: a kink
    for it in range(1, max_iter + 1):
        rows = rows[base[rows] + it <= max_iter]
        if not rows.size:
            break
        th, lo, hi, kink = theta[rows], lower[rows], upper[rows], kappa[rows]
        fz = None if frozen is None else frozen.take(rows)
        sub_p, sub_g = take_cases(prob, grav, rows, n)
        sp = _step_problems(element, ax[rows], th, lo, hi, kink, fz, sub_p, sub_g, kind, target,
                            lam[rows], keys[rows])  # fmt: skip
        sep, kkt, broken, phi, key, step_ = sp.sep, sp.kkt, sp.broken, sp.phi, sp.key, sp.step
        d, lm, grad, fixed, lagr, jac = step_.d, step_.lm, step_.grad, step_.fixed, step_.lagr, step_.jac
        valid = np.isfinite(phi)
        w = valid & (phi <= near)
        new = _line_search(
            element, ax[rows], th, d, lo, hi, kink, fz, sub_p, sub_g, sep, lm, grad, kind, target
        )
        step = np.abs(new - th).max(-1)
        scale = np.abs(grad).max(-1) + 1.0
        closest = np.where(np.isfinite(sep), sep, np.inf).min(-1)
        feasible = closest >= -limit
        apart = closest >= 0.0
        # ... and the contact points that carry a force sit on the target separation.
        pressed = valid & (lm > 1e-9 * scale[:, None])
        apart &= ~(pressed & (np.abs(phi - target) > 1e-11 * element.length)).any(-1)
        broken |= ~(np.isfinite(d).all(-1) & np.isfinite(lm).all(-1) & np.isfinite(new).all(-1))
        new = np.where(broken[:, None], th, new)
        done = (
            ((step < tol) | ((kkt <= 1e-3 * _KKT_RTOL * scale) & apart))
            & feasible
            & (kkt <= _KKT_RTOL * scale)
            & ~(w & (lm < 0.0)).any(-1)
            & sp.complete
        )
        # A constrained saddle (negative curvature along the contact surface): step off it. Only
        # a case that would stop here needs the test (the others step on anyway).
        saddle = np.zeros(done.shape, dtype=bool)
        ask = np.flatnonzero(done)
        if ask.size:
            saddle[ask], away = _negative_curvature(lagr[ask], jac[ask], w[ask], fixed[ask], scale[ask])
            off, away = ask[saddle[ask]], away[saddle[ask]]
            new[off] = _project(th[off], th[off] + 0.05 * away, lo[off], hi[off], kink[off])
        done &= ~saddle & ~broken
        # A case the step's length stops with a force on a contact point short of touching (by
        # more than _SHORT_OF_TOUCHING): the step QP's multipliers sit on points a step away. Fitted
        # afresh to the pairs that touch and the limits, the torques must still balance, or the
        # case is no constrained minimum: it stops unconverged (forward statics gives it to SLSQP).
        short = np.flatnonzero(done & (pressed & (phi - target > _SHORT_OF_TOUCHING)).any(-1))
        given_up = np.zeros(done.shape, dtype=bool)
        if short.size:
            sub_s, grav_s = take_cases(sub_p, sub_g, short, n)
            refit = _refitted_residual(element, ax[rows[short]], th[short], lo[short], hi[short], kink[short],
                                       None if fz is None else fz.take(short), sub_s, grav_s)  # fmt: skip
            fails = refit > _KKT_RTOL * scale[short]
            done[short[fails]], given_up[short[fails]] = False, True
            kkt = kkt.copy()
            kkt[short[fails]] = refit[fails]
        theta[rows] = np.where((done | given_up)[:, None], th, new)
        lam[rows], keys[rows] = lm, key
        iterations[rows] = base[rows] + it
        residual[rows] = kkt
        converged[rows[done]] = True
        rows = rows[~(done | broken | given_up)]
    return ContactSolution(theta, converged, iterations, residual)


def _compiled_loop(
    element: Element, ax: NDArray[np.int64], theta: NDArray[np.float64], lower: NDArray[np.float64],
    upper: NDArray[np.float64], frozen: FrozenShape | None, prob: JointProblem, tol: float, max_iter: int,
) -> tuple[NDArray[Any], ...]:  # fmt: skip
    """:func:`selaxis._contact_loop_jit.solve` of R cases from ``theta`` (R, N), the contact
    onset (no self-weight): angles, multipliers, keys, iterations, residual and status."""
    from . import _contact_loop_jit as L
    from ._joint_jit import operands

    r, n = theta.shape
    tb = _check_tables(element)
    _prepare_single(element, prob.model.convex)
    energy = operands(prob)
    rot = None if frozen is None else np.broadcast_to(frozen.rotations, ax.shape + (3, 3))
    kf = face_edge_slots(tb.nn, tb.ne)
    return L.solve(
        ax, tb.ids[np.arange(n), ax], theta, lower, upper, rot, energy, tb, _parallel(element), kf,
        float(element.length), fd_steps(n), _FD, tol, max_iter, _KKT_RTOL, _SLOTS, _CHOICES,
    )  # fmt: skip


@dataclass(frozen=True)
class _StepProblems:
    """One SQP iteration's step problems of R cases (:func:`_step_problems`): the separations
    (R, P), the worst KKT residual over every piece (R,), whether a row broke, whether every
    choice of tied axes was tried (R,), and the best piece's contact gaps, their keys (R, S) and
    step (a :class:`_PieceStep` of R rows)."""

    sep: NDArray[np.float64]
    kkt: NDArray[np.float64]
    broken: NDArray[np.bool_]
    complete: NDArray[np.bool_]
    phi: NDArray[np.float64]
    key: NDArray[np.int64]
    step: _PieceStep


def _step_problems(
    element: Element, ax: NDArray[np.int64], th: NDArray[np.float64], lo: NDArray[np.float64],
    hi: NDArray[np.float64], kink: NDArray[np.float64], fz: FrozenShape | None, prob: JointProblem,
    grav: GravityModel | None, kind: str, target: float, lam: NDArray[np.float64],
    keys: NDArray[np.int64],
) -> _StepProblems:  # fmt: skip
    """The step problems of R cases at ``th`` (R, N), one per piece, and the best piece's step.

    The feasible set is not smooth in two ways, and each gives pieces: at a kink of the tendon
    term the energy is smooth only on each side of it (one piece per side of every joint sitting
    on a kink, that side's derivatives, the joint kept on it; :func:`_pieces`); and two convex
    slabs are apart when *some* axis separates them, so where several axes of a touching pair
    tie for the best, the feasible set near ``th`` is the union of each axis's (one piece per
    choice of tied axis, with that axis's contact points; :func:`_axis_choices`). The best
    piece's step is taken; a case is a minimum only when no piece admits a descent (the worst
    piece's KKT residual vanishes). ``lam`` and ``keys`` (R, S) are the last iteration's
    multipliers and contact-point keys (a contact point kept keeps its multiplier)."""
    n = th.shape[1]
    near = _NEAR * element.length
    sep = pair_separations(element, ax, th, fz, exact=True, kind=kind)
    feat = _contact_features(element, ax, th, fz, sep, None, kind)
    ch = _axis_choices(np.where(sep <= near, feat.ties, 1))
    c = ch.case
    fz_c = None if fz is None else fz.take(c)
    if c.size > th.shape[0]:  # some touching pair's axis is tied: each choice's contact points
        feat = _contact_features(element, ax[c], th[c], fz_c, sep[c], ch.rank, kind)
    phi, jac, phi_hess = contact_constraints(element, ax[c], th[c], fz_c, feat, kind)
    key = np.where(feat.valid, feat.key, -2).reshape(c.size, -1)
    lm = np.where(np.isfinite(phi) & (key == keys[c]), lam[c], 0.0)  # the same contact point as before
    pc, v = _with_choices(_pieces(th, lo, hi, kink), ch)
    step_ = _piece_steps(th[pc.case], lo[pc.case], hi[pc.case], pc, *take_cases(prob, grav, pc.case, n),
                         phi[v], jac[v], phi_hess[v], lm[v], target, kind)  # fmt: skip
    if pc.case.size == th.shape[0]:  # one piece per case: it is the best
        return _StepProblems(sep, step_.kkt, step_.broken, ch.complete, phi[v], key[v], step_)
    best = _argmin_reduceat(step_.model, pc.start)
    chosen = _PieceStep(*(getattr(step_, f.name)[best] for f in fields(step_)))
    return _StepProblems(
        sep, np.maximum.reduceat(step_.kkt, pc.start), np.logical_or.reduceat(step_.broken, pc.start),
        ch.complete, phi[v[best]], key[v[best]], chosen,
    )  # fmt: skip


@dataclass(frozen=True)
class _Choices:
    """The choices of tied separating axes of R cases, V >= R rows: choice row e belongs to case
    ``case[e]`` (grouped by case, the first of case c at ``start[c]``) and takes axis ``rank[e, p]``
    among pair p's tied ones (:func:`_contact_features`); ``complete`` (R,): every combination is
    there (at most ``_CHOICES`` of them)."""

    case: NDArray[np.intp]  # (V,)
    rank: NDArray[np.int64]  # (V, P)
    start: NDArray[np.intp]  # (R,)
    complete: NDArray[np.bool_]  # (R,)


def _axis_choices(ties: NDArray[np.int64], cap: int = _CHOICES) -> _Choices:
    """Every combination of tied axes over the pairs of each case (``ties`` (R, P), 1 on a pair
    without a tie); a case with more than ``cap`` combinations gets the first ``cap`` (the first
    pairs' choices varying fastest) and is marked incomplete."""
    r = ties.shape[0]
    if (ties == 1).all():  # no tie anywhere (the usual case): one choice per case
        one = np.arange(r)
        return _Choices(one, np.zeros(ties.shape, np.int64), one, np.ones(r, dtype=bool))
    total = np.prod(ties.astype(np.float64), -1)
    count = np.minimum(total, cap).astype(np.intp)
    start = np.cumsum(count) - count
    case = np.repeat(np.arange(r), count)
    local = np.arange(case.size) - start[case]
    stride = np.minimum(np.cumprod(ties.astype(np.float64), -1) / ties, cap + 1).astype(np.int64)
    rank = (local[:, None] // stride[case]) % ties[case]
    return _Choices(case, rank, start, total <= cap)


def _with_choices(pc: _Pieces, ch: _Choices) -> tuple[_Pieces, NDArray[np.intp]]:
    """The pieces of every kink piece with every choice of tied axes of its case, and each new
    piece's choice row."""
    r = pc.start.size
    if pc.case.size == r and ch.case.size == r:  # one piece and one choice per case
        return pc, ch.start
    kinks = np.diff(np.append(pc.start, pc.case.size))
    choices = np.diff(np.append(ch.start, ch.case.size))
    count = kinks * choices
    start = np.cumsum(count) - count
    case = np.repeat(np.arange(r), count)
    local = np.arange(case.size) - start[case]
    k = pc.start[case] + local // choices[case]
    return _Pieces(case, pc.side[k], pc.at_kink[k], start), ch.start[case] + local % choices[case]


@dataclass(frozen=True)
class _Pieces:
    """The smooth pieces of the energy at R cases' angles, E >= R rows: piece e belongs to case
    ``case[e]`` (grouped by case, the first of case c at ``start[c]``); on a joint at a kink
    (``at_kink``) it takes the side ``side[e]`` (+1 or -1; +1 elsewhere)."""

    case: NDArray[np.intp]  # (E,)
    side: NDArray[np.float64]  # (E, N)
    at_kink: NDArray[np.bool_]  # (E, N)
    start: NDArray[np.intp]  # (R,)


def _pieces(
    th: NDArray[np.float64], lo: NDArray[np.float64], hi: NDArray[np.float64], kink: NDArray[np.float64]
) -> _Pieces:
    """Every choice of side for the joints of each case that sit on a kink of the tendon term
    between their limits (2^K pieces for K such joints); a kink on a limit has one side only."""
    r = th.shape[0]
    at_k = th == kink
    if not at_k.any():  # no joint on a kink (the usual case): one piece per case
        one = np.arange(r)
        return _Pieces(one, np.ones(th.shape), at_k, one)
    two = at_k & (th > lo) & (th < hi)
    base = np.where(at_k & (th >= hi), -1.0, 1.0)
    count = 2 ** two.sum(-1)
    start = np.cumsum(count) - count
    case = np.repeat(np.arange(r), count)
    local = np.arange(case.size) - start[case]
    bit = (local[:, None] >> np.maximum(np.cumsum(two, -1) - 1, 0)[case]) & 1
    side = np.where(two[case], np.where(bit == 1, -1.0, 1.0), base[case])
    return _Pieces(case, side, at_k[case], start)


@dataclass(frozen=True)
class _PieceStep:
    """The step problem of each piece (E rows): step d, contact multipliers lm, the energy's
    gradient on the piece, the joints a limit or the kink holds, the Hessian of the Lagrangian,
    the contact Jacobian (zero on a broken row), the KKT residual, the step's model value
    ``g.d + d.H.d / 2`` and whether the row's derivatives are not finite."""

    d: NDArray[np.float64]
    lm: NDArray[np.float64]
    grad: NDArray[np.float64]
    fixed: NDArray[np.bool_]
    lagr: NDArray[np.float64]
    jac: NDArray[np.float64]
    kkt: NDArray[np.float64]
    model: NDArray[np.float64]
    broken: NDArray[np.bool_]


def _piece_steps(
    th: NDArray[np.float64],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    pc: _Pieces,
    prob: JointProblem,
    grav: GravityModel | None,
    phi: NDArray[np.float64],
    jac: NDArray[np.float64],
    phi_hess: NDArray[np.float64],
    lm: NDArray[np.float64],
    target: float,
    kind: str = "numpy",
) -> _PieceStep:
    """The QP step of every piece (rows of ``th`` ... ``lm`` are the pieces'): linearised contact
    points, the limits, a 0.25 rad trust region, and a joint at a kink kept on its piece's side."""
    n = th.shape[1]
    state = coupled_state(prob, grav, th, pc.side)
    grad, hess = state.gradient, state.hessian
    valid = np.isfinite(phi)
    # The Hessian of the Lagrangian V - lam . c (made positive definite for the steps).
    lagr = hess - np.einsum("rp,rpij->rij", np.maximum(lm, 0.0), phi_hess)
    # A row with non-finite derivatives (absurd inputs) stops here, unconverged.
    broken = ~(np.isfinite(lagr).all((-2, -1)) & np.isfinite(grad).all(-1) & np.isfinite(jac).all((-2, -1)))
    lagr = np.where(broken[:, None, None], np.eye(n), lagr)
    grad = np.where(broken[:, None], 0.0, grad)
    jac = np.where(broken[:, None, None], 0.0, jac)
    H = _convexified(lagr)
    held = hi - lo <= 0.0  # a joint clamped between equal limits
    kink_lo, kink_hi = pc.at_kink & (pc.side > 0.0), pc.at_kink & (pc.side < 0.0)
    d_lo = np.where(held | kink_lo, 0.0, np.maximum(lo - th, -0.25))
    d_hi = np.where(held | kink_hi, 0.0, np.minimum(hi - th, 0.25))
    args = (H, grad, jac, target - np.where(valid, phi, 0.0), valid, d_lo, d_hi, held)
    d, lm, z_lo, z_hi = _compiled_step_qp(*args) if kind == "compiled" else _step_qp(*args)
    # Joints a limit (or the kink) holds: those whose bound carries a reaction in the step's QP.
    react = 1e-9 * (np.abs(grad).max(-1, keepdims=True) + 1.0)
    fixed = (
        held
        | ((z_lo > react) & ((th - lo <= 1e-9) | kink_lo))
        | ((z_hi > react) & ((hi - th <= 1e-9) | kink_hi))
    )
    # A held joint stays exactly on its bound (the interior point leaves it a hair off, which
    # on a kink would put it on the other piece).
    d = np.where(fixed, np.clip(0.0, d_lo, d_hi), d)
    # KKT at th: what neither the working contacts nor the holding limits carry.
    carried = (np.swapaxes(jac, -1, -2) @ lm[..., None])[..., 0]
    kkt = np.abs(np.where(fixed, 0.0, grad - carried)).max(-1)
    model = (grad * d).sum(-1) + 0.5 * np.einsum("ri,rij,rj->r", d, H, d)
    model = np.where(np.isfinite(model), model, 0.0)
    return _PieceStep(d, lm, grad, fixed, lagr, jac, kkt, model, broken)


def _argmin_reduceat(values: NDArray[np.float64], start: NDArray[np.intp]) -> NDArray[np.intp]:
    """Index of the smallest value of each group of consecutive rows (groups start at ``start``)."""
    group = np.repeat(np.arange(start.size), np.diff(np.append(start, values.size)))
    return np.lexsort((values, group))[start]


def _negative_curvature(
    lagr: NDArray[np.float64],
    jac: NDArray[np.float64],
    work: NDArray[np.bool_],
    fixed: NDArray[np.bool_],
    scale: NDArray[np.float64],
) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """Where the Hessian of the Lagrangian (R, N, N) has negative curvature along the contact-free
    moves that keep the working pairs touching and the held joints still: (R,) and a unit
    direction (R, N) of most negative curvature there."""
    r, n = fixed.shape
    rows = np.concatenate([np.where(work[..., None] & ~fixed[..., None, :], jac, 0.0), np.where(
        fixed[..., None], np.eye(n), 0.0)], axis=1)  # fmt: skip
    proj = np.eye(n) - np.linalg.pinv(rows, rcond=1e-10) @ rows
    lam, vec = np.linalg.eigh(proj @ lagr @ proj)
    return lam[:, 0] < -1e-6 * scale, vec[:, :, 0]


def _convexified(hess: NDArray[np.float64]) -> NDArray[np.float64]:
    """The Hessians (R, N, N) with negative curvature flipped and tiny curvature floored, so that
    every Newton step descends (as in :func:`selaxis.gravity.solve_coupled`)."""
    lam, vec = np.linalg.eigh(hess)
    lam = np.maximum(np.abs(lam), 1e-8 * np.abs(lam).max(-1, keepdims=True) + EPS)
    return (vec * lam[..., None, :]) @ np.swapaxes(vec, -1, -2)


def _merit(
    element: Element,
    ax: NDArray[np.int64],
    theta: NDArray[np.float64],
    fz: FrozenShape | None,
    prob: JointProblem,
    grav: GravityModel | None,
    rho: NDArray[np.float64],
    kind: str,
    target: float,
) -> NDArray[np.float64]:
    """l1 merit: energy plus rho times the summed shortfall of the separations, (R,)."""
    energy = _energy(prob, grav, theta)  # (no derivatives: this runs at every line-search trial)
    phi = pair_separations(element, ax, theta, fz, exact=True, kind=kind)
    return energy + rho * _shortfall(phi, target)


def _shortfall(phi: NDArray[np.float64], target: float) -> NDArray[np.float64]:
    """Summed shortfall of the checked pairs' separations from the step's aim, sum max(target -
    phi, 0) (mm), (R,): the merit's penalty, and the violation its predicted decrease removes.
    Measured from the aim (a hair on the contact-free side), not from zero, so that the steps
    that close the last hair to it count as progress."""
    return np.maximum(target - np.where(np.isfinite(phi), phi, np.inf), 0.0).sum(-1)


def _project(
    th: NDArray[np.float64],
    trial: NDArray[np.float64],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    kink: NDArray[np.float64],
) -> NDArray[np.float64]:
    """The trial angles within the limits, stopped at a kink of the tendon term they cross."""
    trial = np.clip(trial, lo, hi)
    cross = (th != kink) & (np.sign(trial - kink) != np.sign(th - kink))
    return np.where(cross, kink, trial)


def _line_search(
    element: Element,
    ax: NDArray[np.int64],
    th: NDArray[np.float64],
    d: NDArray[np.float64],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    kink: NDArray[np.float64],
    fz: FrozenShape | None,
    prob: JointProblem,
    grav: GravityModel | None,
    phi: NDArray[np.float64],
    lam: NDArray[np.float64],
    grad: NDArray[np.float64],
    kind: str,
    target: float,
) -> NDArray[np.float64]:
    """Backtracking on the l1 merit from th along d (projected onto the limits, stopped at kinks)."""
    # Exact penalty: beyond the contact forces (the multipliers), and at least the torques' size.
    rho = 2.0 * np.abs(lam).sum(-1) + np.abs(grad).max(-1) + 1.0
    viol = _shortfall(phi, target)  # phi: the separations at th, which _merit would compute again
    m0 = _energy(prob, grav, th) + rho * viol
    alpha = np.ones(th.shape[0])
    new = th.copy()
    todo = np.ones(th.shape[0], dtype=bool)
    for _ in range(30):
        idx = np.flatnonzero(todo)
        if not idx.size:
            break
        trial = _project(th[idx], th[idx] + alpha[idx, None] * d[idx], lo[idx], hi[idx], kink[idx])
        fz_i = None if fz is None else fz.take(idx)
        sub_p, sub_g = take_cases(prob, grav, idx, th.shape[1])
        m1 = _merit(element, ax[idx], trial, fz_i, sub_p, sub_g, rho[idx], kind, target)
        decrease = (grad[idx] * (trial - th[idx])).sum(-1) - rho[idx] * viol[idx] * alpha[idx]
        ok = m1 <= m0[idx] + 1e-4 * np.minimum(decrease, 0.0) + 64 * EPS * (np.abs(m0[idx]) + 1.0)
        ok |= alpha[idx] < 1e-6
        new[idx[ok]] = trial[ok]
        todo[idx[ok]] = False
        alpha[idx[~ok]] *= 0.5
    return new


def _restore(
    x: NDArray[np.float64],
    phi: Callable[[NDArray[np.float64]], NDArray[np.float64]],
    lower: NDArray[np.float64],
    upper: NDArray[np.float64],
    steps: int = 8,
    many: _Many | None = None,
) -> NDArray[np.float64]:
    """Remove a remaining hair of overlap: Gauss-Newton steps on the most negative separation,
    moving only the joints no limit holds (the minimum-norm correction). ``many``: phi at
    several angles at once (or None: ``phi`` one at a time)."""
    n = x.size
    moved = np.flatnonzero((upper - x > _SNAP) & (x - lower > _SNAP))  # (the joints no limit holds)
    for _ in range(steps):
        p = phi(x)
        k = int(np.argmin(p))
        if p[k] >= 0.0 or not moved.size:
            break
        grad = np.zeros(n)
        stepped = _phi_steps(x, moved, 1e-7, phi, many)
        for i, (up, down) in zip(moved, stepped, strict=True):
            grad[i] = (up[k] - down[k]) / 2e-7
        if not np.any(grad):
            break
        # Aim a little past zero so that round-off leaves the pair touching, not overlapping.
        x = np.clip(x + (1e-12 - p[k]) * grad / (grad @ grad) * 1.01, lower, upper)
    return x


def _kkt_residual(
    theta: NDArray[np.float64],
    phi: Callable[[NDArray[np.float64]], NDArray[np.float64]],
    gradient: Callable[[NDArray[np.float64], NDArray[np.float64] | None], NDArray[np.float64]],
    lower: NDArray[np.float64],
    upper: NDArray[np.float64],
    n: int,
    kink: NDArray[np.float64] | None = None,
    many: _Many | None = None,
) -> float:
    """Largest part of dV/dtheta that the touching pairs and the limits cannot carry, N·mm.

    At a constrained minimum ``dV/dtheta = sum_k lambda_k dphi_k/dtheta + (limit reactions)`` with
    every lambda_k >= 0; the multipliers are fitted by non-negative least squares. Joints within
    1e-7 rad of a kink of the tendon term (``kink`` (N,), where the summed bend is zero; None:
    none) have two one-sided slopes: the energy is smooth on each side, and the point must be a
    constrained minimum of every piece (each choice of side, that side's slopes, the joint kept on
    it by a one-sided bound of its own), or some move descends; the worst piece's residual counts.
    ``gradient(theta, side)`` gives dV/dtheta with ``side`` (N,) picking the slopes on the kinks;
    ``many`` phi at several angles at once (or None: ``phi`` one at a time).
    """
    from scipy.optimize import nnls

    h = 1e-7
    on_kink = np.zeros(n, dtype=bool) if kink is None else np.abs(theta - kink) <= _SNAP
    if kink is not None:
        theta = np.where(on_kink, kink, theta)
    p0 = phi(theta)
    near = np.flatnonzero(p0 <= _KKT_TOUCH)
    # phi at theta +- h along each joint, taken once for every near pair
    steps = _phi_steps(theta, np.arange(n if near.size else 0), h, phi, many)
    cols = [np.array([(up[k] - down[k]) / (2 * h) for up, down in steps]) for k in near]
    eye = np.eye(n)
    cols += [-eye[i] for i in range(n) if theta[i] >= upper[i] - _SNAP]  # the limit pushes down
    cols += [eye[i] for i in range(n) if theta[i] <= lower[i] + _SNAP]
    two = np.flatnonzero(on_kink & (theta > lower + _SNAP) & (theta < upper - _SNAP))
    worst = 0.0
    for piece in range(2**two.size):
        side = np.ones(n)
        side[two] = np.where((piece >> np.arange(two.size)) & 1, -1.0, 1.0)
        g = gradient(theta, side if kink is not None else None)
        A = np.column_stack(cols + [side[i] * eye[i] for i in two]) if cols or two.size else None
        lam = nnls(A, g)[0] if A is not None else None
        worst = max(worst, float(np.abs(g if A is None else g - A @ lam).max()))
    return worst


def _phi_steps(
    x: NDArray[np.float64], joints: NDArray[np.intp], h: float,
    phi: Callable[[NDArray[np.float64]], NDArray[np.float64]], many: _Many | None,
) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]]:  # fmt: skip
    """phi at ``x`` + h e_i and ``x`` - h e_i for each of the ``joints``, in one call of ``many``
    where given (the same angles, the same phi)."""
    points = []
    for i in joints:
        e = np.zeros(x.size)
        e[i] = h
        points += [x + e, x - e]
    if not points:
        return []
    values: Any = many(points) if many is not None else [phi(t) for t in points]
    return [(values[2 * j], values[2 * j + 1]) for j in range(len(joints))]


@dataclass(frozen=True)
class StaticsContact:
    """The contact step of forward statics over flat joint rows (M * N,)."""

    theta: NDArray[np.float64]  # (M * N,)
    converged: NDArray[np.bool_]  # (M * N,)
    iterations: NDArray[np.int64]  # (M * N,)
    touching: NDArray[np.bool_]  # (M, N + 1, N + 1)
    rows: NDArray[np.intp]  # cases re-solved
    residual: NDArray[np.float64]  # (len(rows),) KKT residual of those cases

    def merge(self, sol: JointSolution) -> JointSolution:
        """The solution with the re-solved cases' angles, iteration counts and convergence."""
        if not self.touching.shape[0]:  # an empty batch: nothing to merge
            return sol
        n = sol.theta.size // self.touching.shape[0]
        conv = sol.converged.reshape(-1, n).copy()
        conv[self.rows] = self.converged.reshape(-1, n)[self.rows]
        return JointSolution(self.theta, sol.iterations + self.iterations, conv.reshape(-1))

    def override(
        self, residual: NDArray[np.float64], stable_joint: NDArray[np.bool_], n: int
    ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Residual and stability per joint row: the re-solved cases get their KKT residual and
        count as stable when the constrained minimisation converged."""
        if not self.rows.size:
            return residual, stable_joint
        residual = residual.reshape(-1, n).copy()
        stable_joint = stable_joint.reshape(-1, n).copy()
        residual[self.rows] = self.residual[:, None]
        stable_joint[self.rows] = self.converged.reshape(-1, n)[self.rows]
        return residual.reshape(-1), stable_joint.reshape(-1)


#: An energy callback ``(r, theta, side) -> (V, dV/dtheta)`` of case r (N·mm, N·mm/rad);
#: ``side`` (N,) of +1 / -1, or None, picks the one-sided derivative on a kink of the tendon term.
EnergyCallback = Callable[
    [int, NDArray[np.float64], NDArray[np.float64] | None], tuple[float, NDArray[np.float64]]
]


def _slsqp_energy(prob: JointProblem, grav: GravityModel | None, n: int) -> EnergyCallback:
    """The energy callback of case r for :func:`constrained_equilibrium` (no Hessian: SLSQP
    builds its own)."""

    def case(
        r: int, t: NDArray[np.float64], side: NDArray[np.float64] | None = None
    ) -> tuple[float, NDArray[np.float64]]:
        sub, g = take_cases(prob, grav, np.array([r]), n)
        energy, grad = float(sub.energy(t).sum()), sub.gradient(t, side)
        if g is not None:
            terms = g.terms(t[None], hessian=False)
            energy, grad = energy + float(terms.energy[0]), grad + terms.gradient[0]
        return energy, grad

    return case


def statics_contact(
    element: Element,
    ax: NDArray[np.int64],
    batch: tuple[int, ...],
    theta: NDArray[np.float64],
    fz: FrozenShape | None,
    prob: JointProblem,
    grav: GravityModel | None,
    tol: float,
    backend: str | None = None,
    checked: bool = False,
    restart: Callable[[NDArray[np.intp]], NDArray[np.float64] | None] | None = None,
) -> StaticsContact:
    """Check solved joint angles ``theta`` (flat rows (M * N,), any backend) for
    interpenetration and re-solve the cases that do: :func:`solve_contact` on all of them at
    once, the SLSQP minimisation (:func:`constrained_equilibrium`) on any it leaves unconverged.

    ``prob`` is the batch's joint problem, ``grav`` its gravity model (or None); ``checked``:
    every case is known to interpenetrate (the caller's check found it), none is checked again;
    ``restart(bad)``: the start of the contact solve of the cases ``bad`` (R, N) in place of their
    ``theta`` (or None: ``theta``).
    """
    n = element.n_segments
    ax_f = np.ascontiguousarray(np.broadcast_to(ax, batch + (n,)).reshape(-1, n))
    fz_f = None if fz is None else fz.flattened(batch)
    th_f = theta.reshape(-1, n).copy()
    limit = CONTACT_TOL * element.length
    if checked:  # (all rows are re-solved below, and their separations computed afresh there)
        bad = np.arange(ax_f.shape[0])
        sep = np.empty((ax_f.shape[0], _all_pairs(n + 1).shape[0]))
    else:
        # (the compiled check wherever the compiled solve would run: a re-solve of a few cases
        # on backend "numpy" for the joints need not check them by NumPy)
        sep = pair_separations(element, ax_f, th_f, fz_f, kind=solve_kind(backend, ax_f.shape[0]))
        bad = np.flatnonzero((sep < -limit).any(-1))
    converged = np.ones(ax_f.shape[0], dtype=bool)
    iterations = np.zeros(ax_f.shape[0], dtype=np.int64)
    residual = np.zeros(bad.size)
    if bad.size and restart is not None:
        again = restart(bad)
        if again is not None:
            th_f[bad] = again
    if bad.size:
        lower, upper = prob.lower.reshape(-1, n)[bad], prob.upper.reshape(-1, n)[bad]
        fz_b = None if fz_f is None else fz_f.take(bad)
        sub_p, sub_g = take_cases(prob, grav, bad, n)
        kind_b = solve_kind(backend, bad.size * (2 * n + 1))
        sol = solve_contact(element, ax_f[bad], th_f[bad], lower, upper, fz_b, sub_p, sub_g, kind_b, tol)
        theta_b, conv_b, its_b, res_b = sol.theta, sol.converged.copy(), sol.iterations, sol.residual.copy()
        slow = np.flatnonzero(~conv_b)
        if slow.size:  # the batched solve did not settle: the one-case-at-a-time minimisation
            fz_s = None if fz_b is None else fz_b.take(slow)
            sub_s, grav_s = take_cases(sub_p, sub_g, slow, n)
            ref = constrained_equilibrium(
                element, ax_f[bad][slow], th_f[bad][slow], lower[slow], upper[slow], fz_s,
                _slsqp_energy(sub_s, grav_s, n), tol, -sub_s.model.bend0[:, 0].reshape(-1, n),
            )  # fmt: skip
            # Its own check differentiates phi, the best axis's gap: where axes tie that misses
            # the moves only another tied axis allows. The batched one asks every piece, but
            # alone it is not enough: its multipliers are the step QP's, which contact points a
            # QP step away (1e-5 rad) may carry, so it can pass a shape a contact-free move of
            # 1e-6 rad lowers. Both must pass (a true minimum where two vertices tie for the
            # closest, where phi has a kink, is then left unconverged: flagged, not claimed).
            kkt, ok = _certified(element, ax_f[bad][slow], ref.theta, lower[slow], upper[slow], fz_s,
                                 sub_s, grav_s, kind_b)  # fmt: skip
            theta_b[slow], conv_b[slow] = ref.theta, ref.converged & ok
            res_b[slow] = np.maximum(ref.residual, kkt)
            its_b[slow] += ref.iterations
            # SLSQP stops within about 1e-7 rad of the minimum, pulled back a hair (4e-7 mm was
            # seen) to the contact-free side, where a contact-free move still lowers the energy:
            # the batched solve, started there, seats its shape to tol where it converges, moves it
            # no more than _POLISH_MOVE and lowers the energy or keeps it to round-off (so the
            # shape stays the minimum SLSQP's checks passed). Its iterations count, kept or not.
            good = slow[ref.converged & ok]
            if good.size:
                fz_g = None if fz_b is None else fz_b.take(good)
                sub_g2, grav_g = take_cases(sub_p, sub_g, good, n)
                pol = solve_contact(element, ax_f[bad][good], theta_b[good], lower[good], upper[good], fz_g,
                                    sub_g2, grav_g, kind_b, tol, start=theta_b[good])  # fmt: skip
                e0, e1 = _energy(sub_g2, grav_g, theta_b[good]), _energy(sub_g2, grav_g, pol.theta)
                keep = (
                    pol.converged
                    & (np.abs(pol.theta - theta_b[good]).max(-1) <= _POLISH_MOVE)
                    & (e1 <= e0 + 1e-9 * (np.abs(e0) + 1.0))
                )
                theta_b[good[keep]], res_b[good[keep]] = pol.theta[keep], pol.residual[keep]
                its_b[good] += pol.iterations
        lost = np.flatnonzero(~np.isfinite(res_b))
        if lost.size:  # a step problem broke down (its QP diverged): unconverged, and as residual
            # the largest torque, which bounds the part no contact carries (multipliers zero).
            energy = _slsqp_energy(sub_p, sub_g, n)
            res_b[lost] = [np.abs(energy(int(j), theta_b[j], None)[1]).max() for j in lost]
            conv_b[lost] = False
        th_f[bad] = theta_b
        converged[bad], iterations[bad], residual = conv_b, its_b, res_b
        sep[bad] = pair_separations(element, ax_f[bad], theta_b, fz_b, kind=kind_b)
    return StaticsContact(
        th_f.reshape(-1),
        np.repeat(converged, n),
        np.repeat(iterations, n),
        touching_matrix(element, sep),
        bad,
        residual,
    )


def _certified(
    element: Element, ax: NDArray[np.int64], theta: NDArray[np.float64], lower: NDArray[np.float64],
    upper: NDArray[np.float64], fz: FrozenShape | None, prob: JointProblem, grav: GravityModel | None,
    kind: str,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:  # fmt: skip
    """The KKT residual over every piece (:func:`_step_problems`: each side of each kink, each
    choice of tied separating axes) of R contact-free shapes ``theta`` (R, N), N·mm, and whether
    each is a constrained minimum by it (the residual below ``_KKT_RTOL`` of the torques, every
    piece asked)."""
    r, n = theta.shape
    kink = -prob.model.bend0[:, 0].reshape(r, n)
    th = np.where(np.abs(theta - kink) <= _SNAP, kink, theta)
    s = _all_pairs(n + 1).shape[0] * _SLOTS
    sp = _step_problems(element, ax, th, lower, upper, kink, fz, prob, grav, kind, 1e-11 * element.length,
                        np.zeros((r, s)), np.full((r, s), -1, dtype=np.int64))  # fmt: skip
    scale = np.abs(sp.step.grad).max(-1) + 1.0
    return sp.kkt, sp.complete & ~sp.broken & (sp.kkt <= _KKT_RTOL * scale)


_E = TypeVar("_E")


def checked_result(
    element: Element,
    eq: _E,
    resolve: Callable[[NDArray[np.intp]], _E],
    kind: str,
    bad: NDArray[np.intp] | None = None,
) -> _E:
    """A forward-statics result from the flat reference (any backend) with the contact check:
    ``touching`` filled in, and the cases that interpenetrate replaced by ``resolve(rows)`` (their
    flat indices), which solves them with contact; ``kind`` the check's
    (:func:`selaxis.contact.verdict_kind`). ``bad``: those rows, known to the caller, when they
    are all of ``eq``'s (a single case found interpenetrating); then nothing is checked."""
    n = element.n_segments
    theta = np.asarray(eq.theta)  # type: ignore[attr-defined]
    batch = theta.shape[:-1]
    if bad is None:
        ax_f = np.ascontiguousarray(np.asarray(eq.axes).reshape(-1, n))  # type: ignore[attr-defined]
        th_f = theta.reshape(-1, n)
        sep = pair_separations(element, ax_f, th_f, None, kind=kind)
        bad = np.flatnonzero((sep < -CONTACT_TOL * element.length).any(-1))
        touching: NDArray[np.bool_] | None = touching_matrix(element, sep)
    else:
        touching = None  # all rows in bad: every row's from the re-solve
    changes: dict[str, object] = {}
    if bad.size:
        sub = resolve(bad)
        for fl in fields(eq):  # type: ignore[arg-type]
            value = getattr(eq, fl.name)
            # (a single case's scalars, np.float64 / np.int64, are replaced too)
            arrayish = isinstance(value, (np.ndarray, np.generic))
            if arrayish and value.shape[: len(batch)] == batch and fl.name != "touching":
                tail = value.shape[len(batch) :]
                out = value.reshape((-1,) + tail).copy()
                out[bad] = np.asarray(getattr(sub, fl.name)).reshape((-1,) + tail)
                changes[fl.name] = out.reshape(value.shape)
        sub_touching = np.asarray(sub.touching).reshape(-1, n + 1, n + 1)  # type: ignore[attr-defined]
        if touching is None:
            touching = sub_touching
        else:
            touching[bad] = sub_touching
    assert touching is not None  # (bad, given, is never empty)
    changes["touching"] = touching.reshape(batch + (n + 1, n + 1))
    return replace(eq, **changes)  # type: ignore[type-var]


@dataclass(frozen=True)
class _SingleTables:
    """What the contact solve of one case from the flat reference reads of its element, built
    once per element and span model (:func:`_single_tables`): the flat reference's span model
    (N, C+1, m) and limits (N, C+1), the joint stiffness table, the compiled check's tables and
    the loop's constants (:func:`_compiled_loop`'s arguments that do not depend on the case,
    the check's tables as the compiled loop takes them), the compiled finish's
    (:func:`selaxis._finish_jit.finish`: the chain's tables and the touching
    tolerance), and the rows of those tables of the axes and pulled tendons met so far
    (:func:`_single_rows`)."""

    rows: NDArray[np.intp]  # (N,) 0 .. N-1
    model: Any  # selaxis.tendons.SpanModel, (N, C+1, m)
    lower: NDArray[np.float64]
    upper: NDArray[np.float64]
    stiffness: NDArray[np.float64]
    tables: Any  # selaxis._contact_jit.CheckTables
    operands: tuple[Any, ...]  # tables[:-1]
    fits: bool  # _loop_fits(tables)
    parallel: tuple[NDArray[np.int64], NDArray[np.int64]]
    kf: int
    steps: NDArray[np.float64]
    zeros: NDArray[np.float64]  # (N,) bend0 and rest of the flat reference
    code: int  # the span model's code in the compiled modules
    chain: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], float, float]
    touch_tol: float
    met: dict[tuple[bytes, tuple[int, ...]], _SingleRows]


@dataclass(frozen=True)
class _SingleRows:
    """One axis selection's rows of :class:`_SingleTables` with the tendons ``order`` (the pulled
    ones, the busiest first: JointProblem.build's columns): stiffness, limits, line ids (N,),
    the span constants (8, N, K) in :data:`selaxis._finish_jit.CONSTANTS`' order, and the
    smallest exact separation of the flat strip with these axes (the contact onset's f(0),
    :func:`selaxis._contact_loop_jit.single`; NaN until the first call has it)."""

    order: NDArray[np.intp]
    k: NDArray[np.float64]
    lower: NDArray[np.float64]
    upper: NDArray[np.float64]
    gax: NDArray[np.int64]
    cst: NDArray[np.float64]
    f0: NDArray[np.float64]  # (1,)


#: The element, span model and tables of the last call of :func:`_single_tables` (found by
#: identity: a loop of single cases on one element does not hash it), one tuple replaced whole.
_last_single: tuple[Any, str, _SingleTables | None] = (None, "", None)


def _single_tables(element: Element, convex: str) -> _SingleTables:
    global _last_single
    last = _last_single
    if last[0] is element and last[1] == convex and last[2] is not None:
        return last[2]
    from ._joint_jit import CONVEX_CODES
    from .tendons import _reference_table

    n = element.n_segments
    tb = _check_tables(element)
    single = _SingleTables(
        np.arange(n), _reference_table(element, convex).model, _reference_table(element, "arc").lower,
        _reference_table(element, "arc").upper, element.stiffness_table, tb, tuple(tb[:-1]), _loop_fits(tb),
        _parallel(element), face_edge_slots(tb.nn, tb.ne), fd_steps(n), np.zeros(n), CONVEX_CODES[convex],
        _chain_tables(element), touching_tol(element), {},
    )  # fmt: skip
    _last_single = (element, convex, single)
    return single


def _chain_tables(element: Element) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64],
                                             float, float]:  # fmt: skip
    """The element's arrays of :func:`selaxis._finish_jit.finish`'s ``chain``, writeable copies (as
    every operand of the finish: Numba types a read-only array apart, which would compile it
    again for the other path)."""
    W, W2 = (np.array(a, dtype=np.float64) for a in element.axis_hat_tables)
    q = np.array(element.joint_points, dtype=np.float64)
    return W, W2, q, float(element.length), float(element.solid_validity)


def _single_rows(st: _SingleTables, ax: NDArray[np.int64], forces: NDArray[np.float64]) -> _SingleRows:
    """The rows of ``st`` for the axes ``ax`` (N,) and the tendons ``forces`` (m,) pulls, kept
    (a few hundred axis selections and pull patterns at most)."""
    # JointProblem.build's columns: the pulled tendons, the busiest first (every joint the same;
    # np.argsort(-forces, kind="stable"), in plain Python: quicker on a few tendons).
    fl = forces.tolist()
    pulled = sorted(range(len(fl)), key=lambda j: -fl[j])[: max(sum(x > 0.0 for x in fl), 1)]
    key = (ax.tobytes(), tuple(pulled))
    rows = st.met.get(key)
    if rows is not None:
        return rows
    CONSTANTS = module(_FINISH_JIT).CONSTANTS
    idx, ref, n, order = (st.rows, ax), st.model, ax.shape[0], np.array(pulled, dtype=np.intp)
    cst = np.empty((len(CONSTANTS), n, order.size))
    for i, name in enumerate(CONSTANTS):
        cst[i] = ref.z[order] if name == "z" else getattr(ref, name)[idx][:, order]
    rows = _SingleRows(order, st.stiffness[idx], st.lower[idx], st.upper[idx], st.tables.ids[idx], cst,
                       np.full(1, np.nan))  # fmt: skip
    if len(st.met) >= 512:
        st.met.clear()
    st.met[key] = rows
    return rows


def _single_operands(
    st: _SingleTables, rows: _SingleRows, ax: NDArray[np.int64], theta0: NDArray[np.float64],
    forces: NDArray[np.float64], tol: float,
) -> tuple[Any, ...]:  # fmt: skip
    """The operands of :func:`selaxis._contact_loop_jit.single` for one case (axes ``ax`` (N,),
    C-contiguous int64, its rows ``rows``, paper-model angles ``theta0`` and ``forces``)."""
    f = np.empty((ax.shape[0], rows.order.size))  # (a new array, as the loop's operands must be)
    f[:] = forces[rows.order]
    return (
        ax, rows.gax, np.array(theta0, dtype=np.float64), rows.lower, rows.upper, rows.k, f, rows.cst,
        st.code, st.zeros, st.operands, st.parallel, st.kf, st.steps, _FD, tol, MAX_ITER, _KKT_RTOL, _SLOTS,
        _CHOICES, 2.0**-_ONSET_HALVINGS, rows.f0, st.chain, LIMIT_TOL, st.touch_tol,
    )  # fmt: skip


def _in_hand(fn: Any) -> bool:
    """Whether the compiled function ``fn`` is loaded or in its disk cache (another Numba's
    internals: no)."""
    if fn.signatures:
        return True
    try:
        return os.path.exists(fn._cache._cache_file._index_path)
    except AttributeError:
        return False


#: Every piece :func:`_prepare_single` makes sure of was found loaded or in its disk cache.
_prepared = False


def _prepare_single(element: Element, convex: str) -> None:
    """Compile (announced, once) the pieces of the constrained solve that a compiled contact
    batch may not run itself, where neither loaded nor in the disk cache, so that later
    processes find every piece :func:`selaxis._contact_solve_jit.ready` asks for and "auto"
    takes the compiled solve (:func:`solve_kind`) for single calls and small batches too: the
    single call's entry (:func:`selaxis._contact_loop_jit.single`, by its signature, without
    running it), the step QP and the contact features that a case the compiled loop hands back
    runs in the loop of :func:`solve_contact`, and the finish a frozen reference's batch never
    reaches; the last three each on one trivial row (the flat strip, a pair at zero separation,
    an unconstrained QP) so that they are compiled for the types their calls have. Called by
    every compiled loop (:func:`_compiled_loop`) and the batched finish."""
    global _prepared
    if _prepared:
        return
    import numba

    from ._joint_jit import CONVEX_CODES

    L, J, F = module(_LOOP_JIT), module(_SOLVE_JIT), module(_FINISH_JIT)
    n, m = element.n_segments, element.n_tendons
    pairs = _all_pairs(n + 1).shape[0]
    flat = np.zeros((1, n))
    if not _in_hand(J._step_qp):
        s = pairs * _SLOTS
        none, out = np.zeros((1, s), dtype=bool), np.zeros((1, n), dtype=bool)
        J.step_qp(np.eye(n)[None], flat, np.zeros((1, s, n)), np.zeros((1, s)), none, flat - 1.0, flat + 1.0,
                  out, 50)  # fmt: skip
    if not _in_hand(J._features):
        phi = np.full((1, pairs), np.inf)
        phi[0, 0] = 0.0
        _contact_features(element, flat.astype(np.int64), flat, None, phi, kind="compiled")
    if not _in_hand(F._finish):
        ones = np.ones(n)
        F.finish(flat.astype(np.int64), flat, ones, np.zeros((n, m)), np.zeros((len(F.CONSTANTS), n, m)),
                 CONVEX_CODES[convex], -ones, ones, _chain_tables(element), None)  # fmt: skip
    if not _in_hand(L._single):
        st = _single_tables(element, convex)
        if not st.fits:
            return
        ax, ones = np.zeros(n, dtype=np.int64), np.ones(m)
        rows = _single_rows(st, ax, ones)
        ops = _single_operands(st, rows, ax, np.zeros(n), ones, 1.0)  # (only their types count)
        L.announce(L._single, 4, "the contact solve")
        L._single.compile(tuple(numba.typeof(x) for x in ops))
    _prepared = True


def single_contact(
    element: Element, theta0: NDArray[np.float64], ax: NDArray[np.int64], forces: NDArray[np.float64],
    its0: int, convex: str, tol: float, backend: str | None,
) -> dict[str, Any] | None:  # fmt: skip
    """The contact-limited equilibrium of one case from the flat reference whose paper-model
    equilibrium ``theta0`` (N,) (``its0`` iterations) interpenetrates, as the fields of its
    Equilibrium: what :func:`statics_contact` and forward statics' finish make of it, the same
    bits, built straight from the element's tables (no joint problem, no batch machinery):
    the compiled onset, SQP loop and finish in one call (:func:`selaxis._contact_loop_jit.single`:
    the functions the batched path calls one after the other, :func:`_onset`,
    :func:`_compiled_loop` and :func:`compiled_finish`). None where that
    path does not finish the case alone (the solve is not compiled, the backend is "numpy",
    whose results come from NumPy's expressions throughout, the loop hands the case back to the
    NumPy loop or stops unconverged, anything not finite): the caller then takes the batched
    path, which starts the same compiled calls again and goes on where they stopped."""
    n = element.n_segments
    if not finishes_compiled(backend, 1, n):
        return None  # (before the imports below: they load Numba)
    L = module(_LOOP_JIT)
    st = _single_tables(element, convex)
    if not st.fits:
        return None
    ax = np.ascontiguousarray(ax, dtype=np.int64)
    rows = _single_rows(st, ax, forces)
    # The onset, the SQP loop and forward statics' finish (the energy from the right-hand spans,
    # the joints on their limits, the tip, the touching pairs from the separations, exact near
    # contact, the same as the check's wherever they touch) in one compiled call.
    out = L.single(*_single_operands(st, rows, ax, theta0, forces, tol))
    theta, its, res, status, energy, at_limit, margin, through, solid, tip, touching = out
    # (a sum is finite only where every term is: Python's sum of floats, quicker on a short row)
    if status != L.CONVERGED or not math.isfinite(res + sum(theta.tolist())):
        return None
    if not math.isfinite(sum(tip.reshape(-1).tolist())):
        return None
    # (a single case's scalars are 0-d arrays, as the batched path's merge leaves them)
    return {
        "theta": theta,
        "forces": forces.copy(),
        "axes": ax.copy(),
        "converged": np.ones((), dtype=bool),
        "iterations": np.asarray(its0 + its, dtype=np.int64).reshape(()),
        "residual": np.asarray(res, dtype=np.float64).reshape(()),
        "stable": np.ones((), dtype=bool),
        "at_limit": at_limit,
        "lower": rows.lower.copy(),
        "upper": rows.upper.copy(),
        "limit_margin": margin,
        "energy": np.asarray(energy, dtype=np.float64).reshape(()),
        "tip": tip,
        "method": "energy",
        "chord_through_fold": through,
        "solid_beyond_validity": solid,
        "touching": touching,
    }


@dataclass(frozen=True)
class ContactFinish:
    """What forward statics reports of R contact-limited cases besides their angles, from the
    compiled finish (:func:`compiled_finish`): energy (R,), N·mm, the joints at a limit, the limit
    margins (rad), the chord-through-fold and solid-beyond-validity flags (R, N), the tip pose
    (R, 4, 4), mm, and the touching pairs (R, N + 1, N + 1) where asked."""

    energy: NDArray[np.float64]
    at_limit: NDArray[np.bool_]
    margin: NDArray[np.float64]
    through: NDArray[np.bool_]
    solid: NDArray[np.bool_]
    tip: NDArray[np.float64]
    touching: NDArray[np.bool_] | None


def finishes_compiled(backend: str | None, cases: int, n: int) -> bool:
    """Whether ``cases`` contact-limited cases of forward statics on an element of ``n``
    segments (from the flat reference, under ``backend``) finish through the compiled
    :func:`selaxis._finish_jit.finish`: where their solve runs compiled (:func:`solve_kind`, as
    :func:`statics_contact` and :func:`single_contact` ask it) and the backend is not "numpy"
    (whose results come from NumPy's expressions throughout)."""
    wanted = check_backend(backend)  # (read once: $SELAXIS_BACKEND where backend is None)
    return wanted != "numpy" and solve_kind(wanted, cases * (2 * n + 1)) == "compiled"


def compiled_finish(
    element: Element, ax: NDArray[np.int64], theta: NDArray[np.float64], prob: JointProblem,
    sep: NDArray[np.float64] | None = None,
) -> ContactFinish:  # fmt: skip
    """:func:`selaxis._finish_jit.finish` of R cases from the flat reference (no rest angles), axes
    ``ax`` and angles ``theta`` (R, N), their joint rows ``prob`` (R N rows): the finish of the
    batched contact path, the same call the single one (:func:`single_contact`) makes; with the
    touching pairs of the separations ``sep`` (R, P) where given."""
    from ._finish_jit import CONSTANTS, finish
    from ._joint_jit import CONVEX_CODES

    r, n = theta.shape
    m = prob.model
    _prepare_single(element, m.convex)
    f = np.array(prob.f, dtype=np.float64)  # (copies: C-contiguous and writeable, as the single call's)
    cst = np.empty((len(CONSTANTS),) + f.shape)
    for i, name in enumerate(CONSTANTS):
        cst[i] = getattr(m, name)  # (broadcast to the joint rows)
    assert prob.rest is None and not m.bend0.any()  # (the finish measures bends from the flat strip)
    touch = None
    if sep is not None:
        touch = (np.array(sep, dtype=np.float64), _all_pairs(n + 1), touching_tol(element))
    energy, at_limit, margin, through, solid, tip, touching = finish(
        np.array(ax, dtype=np.int64), np.array(theta, dtype=np.float64), np.array(prob.k, dtype=np.float64),
        f, cst, CONVEX_CODES[m.convex], np.array(prob.lower, dtype=np.float64),
        np.array(prob.upper, dtype=np.float64), _chain_tables(element), touch,
    )  # fmt: skip
    return ContactFinish(energy, at_limit, margin, through, solid, tip, touching)
