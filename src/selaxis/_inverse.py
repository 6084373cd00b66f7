"""Inverse statics (the paper's eq. 22; docs/model.md, "Statics", "Inverse statics"): the forces
that hold given angles, whether they are stable, and the nearest reachable configuration.

Private: :func:`inverse_statics` and :class:`InverseStatics` are imported from
:mod:`selaxis.statics`, which re-exports them.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, replace
from typing import Any, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _kernel
from ._arrays import EPS, FORCE_LIMIT_N, as_float_array, boolean, force_bound, frozen, positive_number
from ._errors import InputError
from ._joint import LIMIT_TOL, JointDiagnosis, diagnose
from ._nnls import (
    OneSidedRows,
    least_squares,
    least_squares_one,
    nonnegative_least_squares_one,
    nonnegative_one_sided_least_squares,
    surely_full_rank,
)
from ._rows import _PER, _ROW, _span, block_size, diagnose_row, finish_row, row_size
from .contact import check_contact_size, interpenetrating
from .geometry import Element, as_axes
from .gravity import one_gravity, weight_as_rest, weight_stable
from .kinematics import FrozenShape, _check_frozen, cases_shape
from .statics import (
    TOL,
    Equilibrium,
    _check_rest,
    _joint_stiffness,
    _one_case,
    _plain_reals,
    _problem,
    contact_checked,
    forward_statics,
)
from .tendons import ConvexModel, _check_convex, coupling_matrix, joint_limits, span_model

#: Per-case inputs flattened to one batch axis (:func:`_flat_cases`): axes, theta, frozen, rest.
_Cases = tuple[NDArray[np.int64], NDArray[np.float64], FrozenShape | None, NDArray[np.float64] | None]


@dataclass(frozen=True)
class InverseStatics:
    """Result of :func:`inverse_statics`; arrays carry the batch shape ``...``.

    Attributes
    ----------
    theta : ndarray, shape (..., N)
        The requested angles, rad.
    forces : ndarray, shape (..., m)
        Least-squares forces ``P^+ K theta`` (the paper's eq. 22), N; may be negative.
    forces_nonneg : ndarray, shape (..., m)
        Non-negative forces (tendons only pull), N, that come closest to holding theta: least
        squares on the stationarity of every free joint, where a joint held exactly flat at a kink
        of V (a diagonal between co-contracted tendons, a frozen joint back at zero summed bend)
        only needs its one-sided slopes to point inward, and a joint on a limit only needs to be
        pushed onto it (the same conditions forward statics checks).
    forces_unique : ndarray of bool, shape (...)
        Where theta is reachable: no other non-negative forces hold it stably. False where a range
        of forces does (co-contraction along a null direction of the free joints' moment arms, a
        kink or a limit with slack), and where theta is not reachable.
    residual : ndarray, shape (...)
        Norm over the joints of the part of ``dV/dtheta`` that no kink or limit carries, with
        ``forces_nonneg``, N·mm (``||P f - K theta||`` when every joint is free and smooth).
    residual_ls : ndarray, shape (...)
        ``||P f - K theta||`` with the unconstrained ``forces``.
    stable : ndarray of bool, shape (...)
        Every joint is at a (constrained) local minimum of V under ``forces_nonneg``, by the same
        test as ``Equilibrium.stable``.
    within_limits : ndarray of bool, shape (...)
    reachable : ndarray of bool, shape (...)
        Non-negative forces hold theta (residual at most ``theta_tol`` times the stiffest joint),
        inside the limits, stably; see ``from_reference`` for the loading path.
    from_reference : ndarray of bool, shape (...)
        Forward statics from the reference with ``forces_nonneg`` returns theta (to theta_tol).
    theta_nearest : ndarray, shape (..., N)
        Where theta is not reachable, the nearest configuration (rad) that forward statics reaches
        from the reference with forces up to ``force_max``; equal to ``theta`` where reachable.
    forces_nearest : ndarray, shape (..., m)
        Forces that produce ``theta_nearest``, N.
    distance : ndarray, shape (...)
        ``||theta_nearest - theta||``, rad.
    interpenetrating : ndarray of bool, shape (...), or None
        Where theta itself passes bodies through each other (slabs of ``element.thickness``):
        never reachable, and ``theta_nearest`` / ``forces_nearest`` are then the contact-limited
        shape that forward statics gives with ``forces_nonneg`` (where those hold theta in the
        paper's model) or the paper's nearest configuration. None with ``self_contact=False``.
    """

    theta: NDArray[np.float64]
    forces: NDArray[np.float64]
    forces_nonneg: NDArray[np.float64]
    forces_unique: NDArray[np.bool_]
    residual: NDArray[np.float64]
    residual_ls: NDArray[np.float64]
    stable: NDArray[np.bool_]
    within_limits: NDArray[np.bool_]
    reachable: NDArray[np.bool_]
    from_reference: NDArray[np.bool_]
    theta_nearest: NDArray[np.float64]
    forces_nearest: NDArray[np.float64]
    distance: NDArray[np.float64]
    interpenetrating: NDArray[np.bool_] | None = None


def inverse_statics(
    element: Element,
    axes: ArrayLike,
    theta: ArrayLike,
    *,
    frozen: FrozenShape | None = None,
    convex: ConvexModel = "wrap",
    theta_tol: float = 1e-6,
    force_max: float = 50.0,
    nearest: bool = True,
    rest: ArrayLike | None = None,
    gravity: ArrayLike | None = None,
    self_contact: bool = True,
) -> InverseStatics:
    """Tendon forces that hold the joints at ``theta`` (the paper's eq. 22).

    P is N x m (3 x 2 for the paper), so the paper's ``P^-1`` is a least-squares solve
    ``f = P^+ K theta``; because tendons only pull, non-negative forces are also given. These
    solve the same conditions forward statics checks: ``K (theta - rest) = P f`` at every free
    joint; at a joint held exactly flat at a kink of V (e.g. a diagonal whose concave moment arm
    differs from its convex one) the one-sided slopes of V must point inward; at a joint on a
    limit the forces must push it there. theta is *reachable* when such forces hold it (residual
    at most ``theta_tol`` times the stiffest joint's stiffness), it lies within the joint limits
    and the equilibrium is stable (the test of ``Equilibrium.stable``), so co-contraction
    solutions that buckle are not reachable. Every stable forward equilibrium with no joint at a
    limit is reachable this way; ``from_reference`` says whether forward statics from the
    reference with those forces lands there (co-contraction can hold shapes that a load applied
    from the reference does not reach), and ``forces_unique`` whether other forces hold it too.

    Parameters
    ----------
    element : Element
    axes : array_like of int, shape (..., N)
    theta : array_like, shape (..., N)
        Desired joint angles, rad, from the reference (the frozen one if given).
    frozen : FrozenShape, optional
    convex : {"wrap", "arc", "chord"}
    theta_tol : float
        Largest angle error (rad, any joint) for theta to count as reached.
    force_max : float
        Largest tension (N) considered when searching for the nearest reachable configuration.
    nearest : bool
        Search for the nearest reachable configuration where theta is not reachable (default).
    rest : array_like, shape (..., N), optional
        Angles (rad, from the reference) at which the joints' springs are relaxed; default 0.
    gravity : array_like, shape (3,), optional
        m/s^2 in the base frame: the balance gains the weight's torque at theta,
        ``K (theta - rest) + dV_g/dtheta = P f`` (:func:`selaxis.gravity.weight_as_rest`),
        ``stable`` uses the full energy's Hessian and ``from_reference`` replays with gravity. The
        nearest-configuration search keeps the weight's torque of the target shape.
    self_contact : bool
        True (default): a theta whose bodies pass through each other is not reachable
        (``interpenetrating``), as forward statics never returns it. The forces are those of the
        paper's model either way: a shape that touches but does not interpenetrate is held by
        them without contact reactions. False: the paper's model alone.

    Returns
    -------
    InverseStatics
    """
    self_contact = boolean("self_contact", self_contact)
    if self_contact:  # before any work: the check serves elements up to 200 segments
        check_contact_size(element)
    solved = _inverse_model(
        element, axes, theta, frozen, convex, theta_tol, force_max, nearest, rest, gravity
    )  # fmt: skip
    if not self_contact:
        return solved.sol
    return _without_interpenetration(element, solved, convex, gravity)


@dataclass(frozen=True)
class _Solved:
    """The paper model's answer and the inputs it validated, for the contact check."""

    sol: InverseStatics
    axes: NDArray[np.int64]  # (..., N), broadcast to the batch
    frozen: FrozenShape | None
    rest: NDArray[np.float64] | None  # the springs' rest angles given (..., N) or None
    #: One target's forward statics (paper's model) under forces_nonneg, from the flat reference
    #: (what the scalar path replayed), else None.
    replay: Equilibrium | None = None


def _without_interpenetration(
    element: Element, solved: _Solved, convex: ConvexModel, gravity: ArrayLike | None
) -> InverseStatics:
    """The paper model's answer with targets whose bodies interpenetrate marked unreachable (see
    :attr:`InverseStatics.interpenetrating`); its inputs are the validated ones."""
    sol = solved.sol
    n = element.n_segments
    batch = sol.reachable.shape
    ax_f = np.ascontiguousarray(solved.axes.reshape(-1, n))
    fz_f = None if solved.frozen is None else solved.frozen.flattened(batch)
    th_f = np.ascontiguousarray(sol.theta.reshape(-1, n))
    bad = interpenetrating(element, ax_f, th_f, fz_f).reshape(batch)
    if not bad.any():
        return replace(sol, interpenetrating=bad)
    near_t, near_f = sol.theta_nearest.copy(), sol.forces_nearest.copy()
    held = bad & sol.reachable  # the paper's forces hold theta: where they really bring the strip
    if held.any():
        idx = np.flatnonzero(held.reshape(-1))
        f_i = sol.forces_nonneg.reshape(-1, element.n_tendons)[idx]
        if solved.replay is not None:  # the replay's shape, checked, and solved with contact
            eq = contact_checked(element, solved.replay, convex, TOL, None, False, None)
        else:
            fz_i = None if fz_f is None else fz_f.take(idx)
            rs = None if solved.rest is None else np.broadcast_to(solved.rest, batch + (n,)).reshape(-1, n)
            eq = forward_statics(
                element, ax_f[idx], f_i, frozen=fz_i, convex=convex, strict=False,
                rest=None if rs is None else rs[idx], gravity=gravity,
            )  # fmt: skip
        near_t.reshape(-1, n)[idx] = eq.theta
        near_f.reshape(-1, element.n_tendons)[idx] = f_i
    return replace(
        sol,
        reachable=sol.reachable & ~bad,
        forces_unique=sol.forces_unique & ~bad,
        from_reference=sol.from_reference & ~bad,
        theta_nearest=near_t,
        forces_nearest=near_f,
        distance=np.linalg.norm(near_t - sol.theta, axis=-1),
        interpenetrating=bad,
    )


def _inverse_model(
    element: Element,
    axes: ArrayLike,
    theta: ArrayLike,
    frozen: FrozenShape | None,
    convex: ConvexModel,
    theta_tol: float,
    force_max: float,
    nearest: bool,
    rest: ArrayLike | None,
    gravity: ArrayLike | None,
) -> _Solved:
    """:func:`inverse_statics` in the paper's model (no contact), with the inputs validated."""
    nearest = boolean("nearest", nearest)
    theta_tol = positive_number("theta_tol", theta_tol, "rad")
    force_max = force_bound("force_max", force_max)
    plain = gravity is None and frozen is None and rest is None
    if plain and convex in _kernel.MODEL_CODES and isinstance(element, Element):
        one = _one_target(element, axes, theta)  # one plain target: try the scalar path first
        lean = None if one is None else _lean_one(element, one[0], one[1], convex, theta_tol)
        if lean is not None:
            return _Solved(lean[0], lean[1].axes, None, None, lean[1])
    ax = as_axes(element, axes)
    th = as_float_array(theta, "theta", element.n_segments, "rad")
    fz = _check_frozen(element, frozen)
    _check_convex(convex)
    rs = _check_rest(element, rest)
    n, m = element.n_segments, element.n_tendons
    batch = cases_shape(ax.shape[:-1], th.shape[:-1], () if rs is None else rs.shape[:-1], frozen=fz)
    ax = np.broadcast_to(ax, batch + (n,))
    th = np.broadcast_to(th, batch + (n,))
    g_vec, rs_own = one_gravity(gravity), rs
    if g_vec is not None:  # the weight's torque at theta: a shift of the springs' rest angles
        rs = weight_as_rest(element, ax, th, np.array(g_vec), fz, rs)
    k = _joint_stiffness(element, ax)
    tau = k * (th if rs is None else th - rs)
    P = coupling_matrix(element, ax, th, frozen=fz, convex=convex)
    f_ls = least_squares(P, tau)
    res_ls = np.linalg.norm((P @ f_ls[..., None])[..., 0] - tau, axis=-1)

    hold = _holding_forces(element, ax, th, fz, convex, rs, tau, theta_tol, g_vec)
    f_nn, res, stable, within, conditions = hold.forces, hold.residual, hold.stable, hold.within, hold.rows
    res_tol = theta_tol * k.max(-1)
    if g_vec is not None:  # stability and the replay with the weight itself
        stable = weight_stable(element, ax, th, f_nn, np.array(g_vec), fz, convex, rs_own, theta_tol)
    rs_replay = rs if g_vec is None else rs_own
    replay = forward_statics(  # inverse statics knows no contact: nor do its replays
        element, ax, f_nn, frozen=fz, convex=convex, strict=False, rest=rs_replay, gravity=g_vec,
        self_contact=False,
    )  # fmt: skip
    replay_ok = replay.converged & (np.abs(replay.theta - th).max(-1) <= theta_tol)
    reachable = (res <= res_tol) & stable & within
    cases = _flat_cases(element, ax, th, fz, rs, batch)
    others = _other_forces_hold(element, cases, convex, theta_tol, conditions, f_nn, reachable)
    unique = reachable & ~others
    if np.any(others & ~replay_ok):
        # Other forces hold theta too: prefer ones that a load applied from the reference brings
        # there, so that forward statics with forces_nonneg gives the angles back.
        f_nn, moved = _forces_from_reference(
            element, cases, convex, theta_tol, conditions, f_nn, others & ~replay_ok
        )
        res = np.linalg.norm(conditions.residuals(f_nn), axis=-1)
        replay_ok = replay_ok | moved

    theta_near = np.where(reachable[..., None], th, replay.theta).reshape(-1, n)
    forces_near = f_nn.reshape(-1, m).copy()
    if nearest and not reachable.all():
        sub = np.flatnonzero(~reachable.reshape(-1))
        theta_near[sub], forces_near[sub] = _nearest_in_chunks(element, cases, sub, convex, force_max)
    theta_near = theta_near.reshape(batch + (n,))
    forces_near = forces_near.reshape(batch + (m,))
    sol = InverseStatics(
        theta=th.copy(),
        forces=f_ls,
        forces_nonneg=f_nn,
        forces_unique=unique,
        residual=res,
        residual_ls=res_ls,
        stable=stable,
        within_limits=within,
        reachable=reachable,
        from_reference=replay_ok,
        theta_nearest=theta_near,
        forces_nearest=forces_near,
        distance=np.linalg.norm(theta_near - th, axis=-1),
    )
    return _Solved(sol, ax, fz, rs_own)


def _one_target(element: Element, axes: object, theta: object) -> tuple[list[int], list[float]] | None:
    """Axes and angles of one plain target as Python lists when they pass the checks of
    ``as_axes`` and ``as_float_array`` (else None: the full checks run)."""
    one = _one_case(element, axes, [0.0] * element.n_tendons)
    if one is None:
        return None
    th = _plain_reals(theta, element.n_segments, -math.inf, math.inf)
    return None if th is None else (one[0], th)


@dataclass(slots=True)
class _ScalarJoint:
    """One joint of one target for the scalar inverse path: its row buffer (forces unset), and
    stiffness, limits, ``tau = k theta``, the one-sided and pulling-side span slopes and which
    one-sided conditions hold it (those of :class:`selaxis._nnls.OneSidedRows`)."""

    buffer: list[float]
    k: float
    lower: float
    upper: float
    tau: float
    s_left: list[float]
    s_right: list[float]
    s_pull: list[float]
    left_on: bool  # g_left <= 0 is asked (not on the lower limit); OneSidedRows
    right_on: bool  # g_right >= 0 is asked (not on the upper limit)
    smooth: bool  # both asked and the one-sided slopes equal: one equation


def _scalar_joints(
    element: Element, ax: list[int], th: list[float], convex: ConvexModel
) -> list[_ScalarJoint]:
    """The joints of one flat-reference target."""
    n, m = element.n_segments, element.n_tendons
    tab = _kernel._flat_list(element, convex)
    c1 = element.stiffness_table.shape[1]
    bs = block_size(m)
    zo = n * c1 * bs + 3 * n
    model = _kernel.MODEL_CODES[convex]
    rb = [0.0] * row_size(m)
    joints = []
    for i in range(n):
        base = (i * c1 + ax[i]) * bs
        k, lo, hi, t = tab[base], tab[base + 1], tab[base + 2], th[i]
        rb[0], rb[1], rb[2] = k, 0.0, 0.0
        for q in range(m):
            o, b = _ROW + _PER * q, base + 3 + 9 * q
            rb[o : o + 6] = tab[b : b + 6]
            rb[o + 6], rb[o + 7] = tab[zo + q], 1.0
        finish_row(rb, m)
        # left, right, and each tendon's pulling side (P); they differ only at a zero bend
        slopes = [
            [_span(rb, _ROW + _PER * q, t, t, direction, model)[1] for q in range(m)]
            for direction in ((-1.0, 1.0, 0.0) if t == 0.0 else (0.0,))
        ]
        if t != 0.0:
            slopes *= 3
        s_l, s_r = slopes[0], slopes[1]
        same = all(abs(a - b) <= 1e3 * EPS * (abs(a) + abs(b) + 1.0) for a, b in zip(s_l, s_r, strict=True))
        left_on, right_on = t > lo + LIMIT_TOL, t < hi - LIMIT_TOL
        smooth = left_on and right_on and same  # OneSidedRows.smooth
        joints.append(_ScalarJoint(rb[:], k, lo, hi, k * t, s_l, s_r, slopes[2], left_on, right_on, smooth))
    return joints


def _scalar_residual(joints: list[_ScalarJoint], f: list[float]) -> float:
    """``||OneSidedRows.residuals(f)||``: per joint max(g_left [left_on], -g_right [right_on], 0)."""
    total = 0.0
    for j in joints:
        g_l = j.tau + sum(a * b for a, b in zip(j.s_left, f, strict=True))
        g_r = j.tau + sum(a * b for a, b in zip(j.s_right, f, strict=True))
        r = max(g_l if j.left_on else 0.0, -g_r if j.right_on else 0.0, 0.0)
        total += r * r
    return math.sqrt(total)


def _scalar_holding_forces(joints: list[_ScalarJoint], m: int) -> tuple[list[float], float] | None:
    """:func:`selaxis._nnls.nonnegative_one_sided_least_squares` for one target: every piece of
    the 3^K pieces of its K kink or limit rows (in the same order), a non-negative least squares
    on each, the least true residual; (forces, residual), or None where a piece's least squares
    is not exact in plain floats."""
    constrained = [i for i, j in enumerate(joints) if not j.smooth]
    best: tuple[list[float], float] | None = None
    zero = [0.0] * m
    for combo in range(3 ** len(constrained)):
        rows = [j.s_left if j.smooth else zero for j in joints]
        for r, i in enumerate(constrained):
            state, j = (combo // 3**r) % 3, joints[i]
            if state == 1 and j.left_on:
                rows[i] = j.s_left
            elif state == 2 and j.right_on:
                rows[i] = j.s_right
        y = [-j.tau if any(v != 0.0 for v in row) else 0.0 for j, row in zip(joints, rows, strict=True)]
        f = nonnegative_least_squares_one(rows, y)
        if f is None:
            return None
        res = _scalar_residual(joints, f)
        if best is None or res < best[1]:
            best = (f, res)
    return best


def _scalar_diagnosis(
    joints: list[_ScalarJoint], th: list[float], f: list[float], tol: float, convex: ConvexModel
) -> tuple[bool, bool, bool]:
    """(stable, within, holds) of :func:`_diagnosis` and :func:`_holds` under forces f, every
    joint by :func:`selaxis._rows.diagnose_row`: holds = stable with each residual within
    ``tol`` times its stiffness."""
    model = _kernel.MODEL_CODES[convex]
    out = [0.0] * 9
    stable = within = holds = True
    for j, t in zip(joints, th, strict=True):
        rb = j.buffer[:]
        for q, fq in enumerate(f):
            rb[_ROW + _PER * q + 7] = fq
        diagnose_row(rb, len(f), t, j.lower, j.upper, tol, model, out)
        stable = stable and out[4] != 0.0
        within = within and out[7] != 0.0
        holds = holds and out[4] != 0.0 and out[5] <= tol * j.k
    return stable, within, holds


def _scalar_others_hold(
    joints: list[_ScalarJoint],
    th: list[float],
    f: list[float],
    tol: float,
    convex: ConvexModel,
    dirs: list[tuple[NDArray[np.float64], NDArray[np.bool_]]],
) -> bool:
    """:func:`_other_forces_hold` for one target: a short move along each of its
    :func:`_null_directions` that is a null direction, as far as f >= 0 and the one-sided
    conditions of kinks and limits allow, and whether the moved forces hold it stably too."""
    scale = 1.0 + max(abs(v) for v in f)

    def dot(a: list[float], b: list[float]) -> float:
        return sum(x * y for x, y in zip(a, b, strict=True))

    for d0, ok in dirs:
        if not ok:
            continue
        for d in (d0.tolist(), (-d0).tolist()):
            t_max = min((fq / -dq for fq, dq in zip(f, d, strict=True) if dq < 0), default=math.inf)
            for j in joints:  # as far as the one-sided conditions of kinks and limits allow
                if j.smooth:
                    continue
                a_l, a_r = dot(j.s_left, d), dot(j.s_right, d)
                if j.left_on and a_l > 0:
                    t_max = min(t_max, -(j.tau + dot(j.s_left, f)) / a_l)
                if j.right_on and a_r < 0:
                    t_max = min(t_max, -(j.tau + dot(j.s_right, f)) / a_r)
            t_max = max(t_max, 0.0)
            if t_max > 1e-6 * scale:
                t = min(0.5 * t_max, 1e-3 * scale)
                f_try = [max(fq + t * dq, 0.0) for fq, dq in zip(f, d, strict=True)]
                if _scalar_diagnosis(joints, th, f_try, tol, convex)[2]:
                    return True
    return False


def _lean_one(
    element: Element, ax: list[int], th: list[float], convex: ConvexModel, theta_tol: float
) -> tuple[InverseStatics, Equilibrium] | None:
    """:func:`inverse_statics` of one reachable target from the flat reference, in plain floats
    (the packed table of :func:`selaxis._kernel.flat_table` and the row code of
    :mod:`selaxis._rows`): the same conditions, pieces and tolerances as the batched path
    (:func:`_holding_forces`, :func:`_other_forces_hold`) with every least squares exact in
    plain floats; None wherever that path has more to do (a linear programme for forces the
    pieces miss or for stable ones among buckling ones, other holding forces that a load from
    the reference reaches where these do not, an unreachable target and its nearest-point
    search). With the answer, the replay: forward statics (the paper's model) of its forces."""
    m = element.n_tendons
    joints = _scalar_joints(element, ax, th, convex)
    held = _scalar_holding_forces(joints, m)
    if held is None:
        return None
    f, res = held
    if res > 1e-9 * (sum(abs(j.tau) for j in joints) + 1.0):
        return None  # the batched path then asks a linear programme
    stable, within, _ = _scalar_diagnosis(joints, th, f, theta_tol, convex)
    if not (stable and within and res <= theta_tol * max(j.k for j in joints)):
        return None
    replay = forward_statics(element, ax, f, convex=convex, tol=TOL, strict=False, self_contact=False)
    replay_ok = bool(replay.converged) and float(np.abs(replay.theta - np.array(th)).max()) <= theta_tol
    # co-contraction along a null direction of the free smooth joints' moment arms (_null_moves)
    arms = [j.s_left if j.smooth else [0.0] * m for j in joints]
    dirs = None if surely_full_rank(arms) else _null_directions(np.array(arms))
    others = dirs is not None and _scalar_others_hold(joints, th, f, theta_tol, convex, dirs)
    if others and not replay_ok:
        return None  # look for forces a load from the reference reaches (_forces_from_reference)
    pulls = [[-s for s in j.s_pull] for j in joints]
    tau = np.array([j.tau for j in joints])
    plain_ls = least_squares_one(pulls, tau.tolist())
    P = np.array(pulls)
    f_ls = least_squares(P, tau) if plain_ls is None else np.array(plain_ls)
    yes = np.bool_(True)
    fields: dict[str, Any] = {  # numpy scalars where the batched path gives them for one case
        "theta": np.array(th),
        "forces": f_ls,
        "forces_nonneg": np.array(f),
        "forces_unique": np.bool_(not others),
        "residual": np.float64(res),
        "residual_ls": np.linalg.norm(P @ f_ls - tau),
        "stable": yes,
        "within_limits": yes,
        "reachable": yes,
        "from_reference": np.bool_(replay_ok),
        "theta_nearest": np.array(th),
        "forces_nearest": np.array(f),
        "distance": np.float64(0.0),
    }
    return InverseStatics(**fields), replay


@dataclass(frozen=True)
class _Holding:
    """Non-negative forces that come closest to holding theta, and what they do there."""

    forces: NDArray[np.float64]  # (..., m)
    residual: NDArray[np.float64]  # (...)
    stable: NDArray[np.bool_]  # (...)
    within: NDArray[np.bool_]  # (...)
    rows: OneSidedRows


def _holding_forces(
    element: Element,
    ax: NDArray[np.int64],
    th: NDArray[np.float64],
    fz: FrozenShape | None,
    convex: ConvexModel,
    rs: NDArray[np.float64] | None,
    tau: NDArray[np.float64],
    theta_tol: float,
    gravity: tuple[float, float, float] | None = None,
) -> _Holding:
    """The forces of :func:`inverse_statics`: one-sided least squares over f >= 0, then, where
    they hold theta but buckle, a stable choice among the other holding forces. ``gravity`` (in
    ``tau`` and ``rs`` already) names the load in the error of forces beyond the model's range."""
    batch, n, m = th.shape[:-1], element.n_segments, element.n_tendons
    k = _joint_stiffness(element, ax)
    # dV/dtheta_i = k_i (theta_i - rest_i) + sum_j f_j s_ij', one-sided at a kink; linear in f.
    model = span_model(element, ax, fz, convex)
    s_left, s_right = model.slopes(th, -1.0), model.slopes(th, 1.0)
    if fz is None:  # the flat reference's limits: the element's table (what _problem takes)
        lo, hi = (np.broadcast_to(a, batch + (n,)) for a in joint_limits(element, ax))
    else:  # a frozen one's, widened to hold the reference (JointProblem.build)
        prob0 = _problem(element, ax, np.zeros(m), fz, convex, rest=rs).joints
        lo, hi = prob0.lower.reshape(batch + (n,)), prob0.upper.reshape(batch + (n,))
    # On the lower limit only g_right >= 0 is asked for, on the upper only g_left <= 0.
    rows = OneSidedRows(tau, s_left, s_right, th > lo + LIMIT_TOL, th < hi - LIMIT_TOL)

    def judged(f: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_]]:
        """The torque residual of forces f (..., m), and whether they hold theta stably and
        within the limits, each (...)."""
        diag = _diagnosis(element, ax, f, fz, convex, rs, th, theta_tol)
        return (
            np.linalg.norm(rows.residuals(f), axis=-1),
            cast(NDArray[np.bool_], diag.stable.reshape(batch + (n,)).all(-1)),
            cast(NDArray[np.bool_], diag.within.reshape(batch + (n,)).all(-1)),
        )

    f_nn = np.broadcast_to(nonnegative_one_sided_least_squares(rows), batch + (m,)).copy()
    largest = float(f_nn.max(initial=0.0))
    if largest > FORCE_LIMIT_N:  # (no solve takes them: their energies overflow)
        what = (  # (gravity is bounded, the density not: their weight may be beyond the model)
            f"gravity {tuple(gravity)} m/s^2 on the element's {element.density:g} kg/m^3 is too strong "
            "for the model: holding theta against the weight"
            if gravity is not None
            else "theta cannot be held in the model: holding it"
        )
        raise InputError(
            f"{what} takes tensions up to {largest:g} N, beyond the {FORCE_LIMIT_N:g} N the model "
            "takes (its energies overflow; a silicone strip has long torn)"
        )
    res, stable, within = judged(f_nn)
    # A torque error worth theta_tol of angle at the stiffest joint counts as zero.
    res_tol = theta_tol * k.max(-1)
    retry = np.flatnonzero(((res <= res_tol) & within & ~stable).reshape(-1))
    if retry.size:
        # The forces that hold theta are not unique and the least-squares ones buckle: look for
        # stable ones among the others (curvature is linear in f, so this is a small LP).
        curvatures = (model.spans(th, -1.0)[2], model.spans(th, 1.0)[2])
        f_flat = f_nn.reshape(-1, m)
        f_flat[retry] = _stable_forces(k, rows, curvatures, batch, retry, f_flat[retry], res_tol)
        f_nn = f_flat.reshape(batch + (m,))
        res, stable, _ = judged(f_nn)
    return _Holding(f_nn, res, stable, within, rows)


def _nearest_in_chunks(
    element: Element, cases: _Cases, sub: NDArray[np.intp], convex: ConvexModel, force_max: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """:func:`_nearest_reachable` for the flat cases ``sub``, in chunks of targets."""
    ax, th, fz, rest = cases
    n, m = element.n_segments, element.n_tendons
    t_near = np.empty((sub.size, n))
    f_near = np.empty((sub.size, m))
    # In chunks: the coarse search solves about 2 * 41 * m equilibria per target.
    for c in range(0, sub.size, _NEAREST_CHUNK):
        rows = sub[c : c + _NEAREST_CHUNK]
        t_near[c : c + rows.size], f_near[c : c + rows.size] = _nearest_reachable(
            element,
            ax[rows],
            th[rows],
            None if fz is None else fz.take(rows),
            convex,
            force_max,
            None if rest is None else rest[rows],
        )
    return t_near, f_near


def _diagnosis(
    element: Element,
    ax: NDArray[np.int64],
    f: NDArray[np.float64],
    fz: FrozenShape | None,
    convex: ConvexModel,
    rest: NDArray[np.float64] | None,
    th: NDArray[np.float64],
    tol: float,
) -> JointDiagnosis:
    """The forward-statics diagnosis of angles ``th`` under forces ``f`` (flat rows)."""
    built = _problem(element, ax, f, fz, convex, th.shape[:-1], rest=rest)
    flat = np.broadcast_to(th, built.batch + (element.n_segments,)).reshape(-1)
    return diagnose(built.joints, flat, tol)


def _stable_forces(
    k: NDArray[np.float64],
    conditions: OneSidedRows,
    curvatures: tuple[NDArray[np.float64], NDArray[np.float64]],
    batch: tuple[int, ...],
    cases: NDArray[np.intp],
    f0: NDArray[np.float64],
    res_tol: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Non-negative forces that hold theta with every free joint's curvature positive, for the
    flat case indices ``cases`` (f0 where there are none), one small linear programme per case.

    Holding: equal rows ``b + s f = 0`` at free smooth joints, ``b + s_left f <= 0`` and
    ``b + s_right f >= 0`` where a kink or limit allows; stability: ``k + sum_j f_j s_j'' >= c k``
    on both sides of every free smooth joint and kink slopes inward by ``c 1e-4 k``, maximising
    the margin c (up to 1/2).
    """
    from scipy.optimize import linprog

    m = f0.shape[-1]
    n = conditions.b.shape[-1]

    def flat(a: NDArray[Any], tail: tuple[int, ...]) -> NDArray[Any]:
        return np.broadcast_to(a, batch + tail).reshape((-1,) + tail)

    fl = conditions.flattened()
    tau, sl, sr, lo_on, ro_on = fl.b, fl.s_left, fl.s_right, fl.left_on, fl.right_on
    h_l, h_r = flat(curvatures[0], (n, m)), flat(curvatures[1], (n, m))
    kk = flat(k, (n,))
    out = f0.copy()
    smooth = fl.smooth
    for c, r in enumerate(cases):
        a_eq, b_eq, a_ub, b_ub = [], [], [], []
        for i in range(n):
            if smooth[r, i]:
                a_eq.append(np.append(sl[r, i], 0.0))
                b_eq.append(-tau[r, i])
                for h in (h_l, h_r):  # -(k + h f) + c k <= 0
                    a_ub.append(np.append(-h[r, i], kk[r, i]))
                    b_ub.append(kk[r, i])
                continue
            # A kink holds with both slopes pointing inward by a margin (1e-4 rad of stiffness
            # per unit of c, far above round-off); a limit only needs the push onto it.
            kink = lo_on[r, i] and ro_on[r, i]
            margin = 1e-4 * kk[r, i] if kink else 0.0
            if lo_on[r, i]:
                a_ub.append(np.append(sl[r, i], margin))
                b_ub.append(-tau[r, i])
            if ro_on[r, i]:
                a_ub.append(np.append(-sr[r, i], margin))
                b_ub.append(tau[r, i])
        cost = np.append(np.full(m, 1e-9), -1.0)  # the largest margin, then the smallest forces
        sol = linprog(
            cost,
            A_ub=np.array(a_ub) if a_ub else None,
            b_ub=np.array(b_ub) if b_ub else None,
            A_eq=np.array(a_eq) if a_eq else None,
            b_eq=np.array(b_eq) if b_eq else None,
            bounds=[(0.0, None)] * m + [(None, 0.5)],
            method="highs",
        )
        if sol.status == 0 and sol.x[-1] > 0.0:
            f = np.maximum(sol.x[:m], 0.0)
            if np.linalg.norm(fl.take(np.array([r])).residuals(f[None])) <= res_tol.reshape(-1)[r]:
                out[c] = f
    return out


def _null_directions(
    arms: NDArray[np.float64],
) -> list[tuple[NDArray[np.float64], NDArray[np.bool_]]] | None:
    """The directions of co-contraction for the moment arms ``arms`` (..., n, m) of the free smooth
    joints (zero rows elsewhere): each right singular vector and the normalised pairwise sums
    and differences, with whether it is a null direction (singular value below 1e-9 of the
    largest + 1), each (..., m) and (...); None where none is (nothing to move along)."""
    batch, m = arms.shape[:-2], arms.shape[-1]
    _, sv, vt = np.linalg.svd(arms)
    sv = np.concatenate([sv, np.zeros(batch + (max(m - sv.shape[-1], 0),))], axis=-1)[..., :m]
    null = sv <= 1e-9 * (sv.max(-1, keepdims=True) + 1.0)  # (..., m)
    if not null.any():
        return None
    dirs = [(vt[..., i, :], null[..., i]) for i in range(m)]
    for i in range(m):
        for j in range(i + 1, m):
            for sign in (1.0, -1.0):
                d = vt[..., i, :] + sign * vt[..., j, :]
                dirs.append((d / np.linalg.norm(d, axis=-1, keepdims=True), null[..., i] & null[..., j]))
    return dirs


def _null_moves(
    conditions: OneSidedRows, f: NDArray[np.float64]
) -> Iterator[tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """Moves f + t d, 0 <= t <= t_max, that keep every free smooth joint's torque balance: along
    each null direction of those joints' slopes (and the pairwise sums), as far as f >= 0 and the
    one-sided conditions of kinks and limits allow. Yields (d (..., m), t_max (...)); t_max is 0
    where d is not a null direction, and may be inf."""
    s_left, s_right = conditions.s_left, conditions.s_right
    smooth = conditions.smooth
    dirs = _null_directions(np.where(smooth[..., None], s_left, 0.0))
    if dirs is None:  # every t_max below would be 0: nothing to move along
        return
    g_l0, g_r0 = conditions.slopes(f)
    lo_ok = conditions.left_on & ~smooth
    hi_ok = conditions.right_on & ~smooth
    for d0, ok in dirs:
        for d in (d0, -d0):
            with np.errstate(divide="ignore", invalid="ignore"):
                t_f = np.where(d < 0, f / -d, np.inf).min(-1)
                a_l = (s_left * d[..., None, :]).sum(-1)
                a_r = (s_right * d[..., None, :]).sum(-1)
                t_l = np.where(lo_ok & (a_l > 0), -g_l0 / a_l, np.inf).min(-1)
                t_r = np.where(hi_ok & (a_r < 0), -g_r0 / a_r, np.inf).min(-1)
            yield d, np.where(ok, np.maximum(np.minimum(np.minimum(t_f, t_l), t_r), 0.0), 0.0)


def _flat_cases(
    element: Element,
    ax: NDArray[np.int64],
    th: NDArray[np.float64],
    fz: FrozenShape | None,
    rest: NDArray[np.float64] | None,
    batch: tuple[int, ...],
) -> _Cases:
    """The per-case inputs flattened to one batch axis: (axes, theta, frozen, rest)."""
    n = element.n_segments
    flat = lambda a: np.broadcast_to(a, batch + (n,)).reshape(-1, n)  # noqa: E731
    return (
        flat(ax),
        flat(th),
        None if fz is None else fz.flattened(batch),
        None if rest is None else flat(rest),
    )


def _holds(
    element: Element,
    cases: _Cases,
    idx: NDArray[np.intp],
    convex: ConvexModel,
    tol: float,
    f: NDArray[np.float64],
) -> NDArray[np.bool_]:
    """Forces f (len(idx), m) hold the flat cases ``idx`` stably: every joint stable with its
    residual within ``tol`` rad's worth of its stiffness."""
    ax, th, fz, rest = cases
    ax, th = ax[idx], th[idx]
    fz, rest = None if fz is None else fz.take(idx), None if rest is None else rest[idx]
    diag = _diagnosis(element, ax, f, fz, convex, rest, th, tol)
    k = _joint_stiffness(element, ax).reshape(-1)
    return cast(NDArray[np.bool_], (diag.stable & (diag.residual <= tol * k)).reshape(th.shape).all(-1))


def _other_forces_hold(
    element: Element,
    cases: _Cases,
    convex: ConvexModel,
    tol: float,
    conditions: OneSidedRows,
    f: NDArray[np.float64],
    candidates: NDArray[np.bool_],
) -> NDArray[np.bool_]:
    """Whether forces other than ``f`` (..., m) hold the cases stably too, shape (...), tested
    where ``candidates``, a short way along each of :func:`_null_moves`."""
    batch, m = f.shape[:-1], f.shape[-1]
    out = np.zeros(int(np.prod(batch)), dtype=bool)
    f_flat, cand = f.reshape(-1, m), np.broadcast_to(candidates, batch).reshape(-1)
    scale = 1.0 + np.abs(f_flat).max(-1)
    for d, t_max in _null_moves(conditions, f):
        d, t_max = d.reshape(-1, m), t_max.reshape(-1)
        idx = np.flatnonzero(cand & ~out & (t_max > 1e-6 * scale))
        if idx.size:
            t = np.minimum(0.5 * t_max[idx], 1e-3 * scale[idx])
            f_try = np.maximum(f_flat[idx] + t[:, None] * d[idx], 0.0)
            out[idx] |= _holds(element, cases, idx, convex, tol, f_try)
    return out.reshape(batch)


def _forces_from_reference(
    element: Element,
    cases: _Cases,
    convex: ConvexModel,
    tol: float,
    conditions: OneSidedRows,
    f: NDArray[np.float64],
    todo: NDArray[np.bool_],
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Where ``todo``, look along :func:`_null_moves` for other forces that hold the case stably
    and that forward statics from the reference brings back to its theta (the loading path).
    Returns the forces (f where none was found) and where one was found."""
    batch, m = f.shape[:-1], f.shape[-1]
    ax, th, fz, rest = cases
    f_flat = f.reshape(-1, m).copy()
    todo = np.broadcast_to(todo, batch).reshape(-1)
    found = np.zeros(todo.shape, dtype=bool)
    scale = 1.0 + np.abs(f_flat).max(-1)
    for d, t_max in _null_moves(conditions, f):
        d, t_max = d.reshape(-1, m), t_max.reshape(-1)
        reach = np.minimum(t_max, 10.0 * scale)  # an unbounded co-contraction: up to 10x
        for frac in np.linspace(0.02, 1.0, 50):
            idx = np.flatnonzero(todo & ~found & (t_max > 1e-6 * scale))
            if not idx.size:
                break
            f_try = np.maximum(f_flat[idx] + (frac * reach[idx])[:, None] * d[idx], 0.0)
            back = forward_statics(
                element,
                ax[idx],
                f_try,
                frozen=None if fz is None else fz.take(idx),
                convex=convex,
                strict=False,
                self_contact=False,
                rest=None if rest is None else rest[idx],
            )
            ok = back.converged & (np.abs(back.theta - th[idx]).max(-1) <= tol)
            ok &= _holds(element, cases, idx, convex, tol, f_try)
            f_flat[idx[ok]] = f_try[ok]
            found[idx[ok]] = True
    return f_flat.reshape(batch + (m,)), found.reshape(batch)


#: Targets per chunk of the nearest-configuration search (bounds its memory).
_NEAREST_CHUNK = 2000


def _nearest_reachable(
    element: Element,
    ax: NDArray[np.int64],
    th: NDArray[np.float64],
    fz: FrozenShape | None,
    convex: ConvexModel,
    force_max: float,
    rest: NDArray[np.float64] | None = None,
    n_grid: int = 41,
    n_steps: int = 30,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Closest equilibrium (in rad) to each target over forces in [0, force_max]^m.

    A coarse search over each tendon pulled alone, then damped Gauss-Newton steps on the forces
    with the exact sensitivity d theta / d f = H^-1 P (implicit function theorem on eq. 19;
    zero for a joint held at its limit), projected onto the force box.
    """
    k_cases, n = th.shape
    m = element.n_tendons
    levels = np.linspace(0.0, force_max, n_grid)
    grid = np.zeros((m, n_grid, m))
    for j in range(m):
        grid[j, :, j] = levels
    cand = grid.reshape(-1, m)  # (C, m)
    C = cand.shape[0]
    rep = lambda a: np.repeat(a[None], C, axis=0)  # noqa: E731 - local broadcast helper
    # (copies of a checked reference: they keep its mark, as take()'s do, and are not checked again)
    fz_rep = None
    if fz is not None:
        fz_rep = FrozenShape._of_checked(frozen(rep(fz.rotations)), frozen(rep(fz.bend)))._checked_like(fz)
    eq = forward_statics(
        element,
        rep(ax),
        np.broadcast_to(cand[:, None, :], (C, k_cases, m)),
        frozen=fz_rep,
        convex=convex,
        strict=False,
        rest=None if rest is None else rep(rest),
        self_contact=False,
    )
    err = np.linalg.norm(eq.theta - th, axis=-1)
    err = np.where(eq.converged, err, np.inf)
    best = np.argmin(err, axis=0)
    f = cand[best]
    lam = np.full(k_cases, 1e-3)
    # The damped steps amplify the last bits of each solve: on NumPy whatever the chunk's size,
    # so that a target gives the same answer alone as in a batch (a chunk of 1-3 targets would
    # otherwise take the plain-Python row code, and a larger one NumPy).
    cur = forward_statics(
        element, ax, f, frozen=fz, convex=convex, strict=False, rest=rest, backend="numpy", self_contact=False
    )
    cur_theta, cur_at = cur.theta, cur.at_limit
    cur_err = np.linalg.norm(cur_theta - th, axis=-1)
    for _ in range(n_steps):
        prob = _problem(element, ax, f, fz, convex, rest=rest).joints
        flat = cur_theta.reshape(-1)
        h = np.maximum(prob.curvature(flat, 1.0), prob.curvature(flat, -1.0)).reshape(k_cases, n)
        P = coupling_matrix(element, ax, cur_theta, frozen=fz, convex=convex)
        free = ~cur_at & (h > 0)
        J = np.where(free[..., None], P / np.where(free, h, 1.0)[..., None], 0.0)
        r = th - cur_theta
        JtJ = np.swapaxes(J, -1, -2) @ J
        step = np.linalg.solve(JtJ + lam[:, None, None] * np.eye(m), (np.swapaxes(J, -1, -2) @ r[..., None]))[
            ..., 0
        ]
        f_try = np.clip(f + step, 0.0, force_max)
        trial = forward_statics(
            element,
            ax,
            f_try,
            frozen=fz,
            convex=convex,
            strict=False,
            rest=rest,
            backend="numpy",
            self_contact=False,
        )
        t_err = np.where(trial.converged, np.linalg.norm(trial.theta - th, axis=-1), np.inf)
        better = t_err < cur_err
        f = np.where(better[:, None], f_try, f)
        cur_theta = np.where(better[:, None], trial.theta, cur_theta)
        cur_at = np.where(better[:, None], trial.at_limit, cur_at)
        cur_err = np.where(better, t_err, cur_err)
        lam = np.where(better, lam / 3.0, lam * 10.0)
        if np.all(lam > 1e8):
            break
    return cur_theta, f
