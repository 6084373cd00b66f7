"""The statics of one joint at a time, batched: the potential energy separates by joint.

Each tendon's span across joint i depends on theta_i alone and K is diagonal, so

.. math:: V(\\theta) = \\tfrac12 \\theta^T K \\theta + f^T L(\\theta)
          = \\sum_i \\Big( \\tfrac12 k_i \\theta_i^2 + \\sum_j f_j s_{ij}(\\theta_i) \\Big),

and the N-dimensional minimisation behind the paper's eq. 21 (docs/model.md, "Statics") is exactly
N independent scalar ones. Here every (case, joint) pair of a batch is one row of a flat problem,
solved together with NumPy.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._arrays import EPS
from .tendons import SpanModel

#: Relative size of a torque (or energy) difference that counts as zero.
_FLAT = 64 * EPS

#: Joints this close to a limit (rad) rest on it: the solver puts a joint that the forces push
#: against its limit exactly there, so a few ulps of pi suffice.
LIMIT_TOL = 64 * EPS * np.pi


def tendon_columns(
    f: NDArray[np.float64], batch: tuple[int, ...], n: int
) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
    """The tensions ``f`` (..., m) of a problem over ``batch`` with ``n`` joints, one row per
    (case, joint) (M, m), and the tendon columns each row keeps (M, kept).

    A slack tendon adds nothing to V: every row keeps only as many tendon columns as the busiest
    row pulls (at least one), largest force first. One tendon at a time halves the work.
    """
    m = f.shape[-1]
    ff = np.ascontiguousarray(np.broadcast_to(f[..., None, :], batch + (n, m))).reshape(-1, m)
    order = np.argsort(-ff, axis=-1, kind="stable")
    keep = max(int((ff > 0).sum(-1).max(initial=0)), 1)
    return ff, order[:, :keep]


@dataclass(frozen=True)
class JointProblem:
    """Flat batch of scalar joint problems: stiffness k (M,), forces f (M, m), span model (M, m)."""

    k: NDArray[np.float64]
    f: NDArray[np.float64]
    model: SpanModel
    lower: NDArray[np.float64]
    upper: NDArray[np.float64]
    smooth: NDArray[np.bool_]  # dV/dtheta known convex going downhill either way (no grid needed)
    # Angle (M,) at which the joint's spring is relaxed, from the reference; None means 0 there.
    rest: NDArray[np.float64] | None = None

    @classmethod
    def build(
        cls,
        k: NDArray[np.float64],
        f: NDArray[np.float64],
        model: SpanModel,
        batch: tuple[int, ...],
        smooth: NDArray[np.bool_] | None = None,
        limits: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None,
        rest: NDArray[np.float64] | None = None,
        columns: tuple[NDArray[np.float64], NDArray[np.intp]] | None = None,
    ) -> JointProblem:
        """Broadcast k (..., N), f (..., m), the model, ``smooth`` and ``rest`` (..., N) to
        ``batch`` and flatten to rows (``columns``: :func:`tendon_columns` of these forces, where
        the caller has them already).

        Limits computed from the model (a frozen reference) must hold the reference itself. A
        reference on a limit up to round-off widens the limit to it. A reference beyond a limit
        of its new fold line (possible only when the line changed, through the summed-bend
        approximation) clamps the joint at its reference for the step, both limits 0: its faces
        are past the new line's fold, the model has no physical span there to move it through,
        and a vanishing force must not make it jump (docs/model.md, "Successive melting").
        """
        n = k.shape[-1]
        m = f.shape[-1]
        full = batch + (n, m)

        def flat(a: NDArray[Any], shape: tuple[int, ...]) -> NDArray[Any]:
            return np.ascontiguousarray(np.broadcast_to(a, shape)).reshape((-1,) + shape[len(batch) + 1 :])

        if limits is None:
            lo, hi = model.limits()
            beyond = (lo > LIMIT_TOL) | (hi < -LIMIT_TOL)
            lo = np.where(beyond, 0.0, np.minimum(lo, 0.0))
            hi = np.where(beyond, 0.0, np.maximum(hi, 0.0))
        else:
            lo, hi = limits
        ff, order = tendon_columns(f, batch, n) if columns is None else columns

        def cols(a: NDArray[np.float64]) -> NDArray[np.float64]:
            return np.take_along_axis(flat(a, full), order, axis=-1)

        fm = replace(
            model,
            **{name: cols(getattr(model, name)) for name in model.PER_TENDON},  # type: ignore[arg-type]
            bend0=flat(model.bend0, batch + (n, 1)),
            z=model.z[order],
        )
        return cls(
            k=flat(k, batch + (n,)),
            f=np.take_along_axis(ff, order, axis=-1),
            model=fm,
            lower=flat(lo, batch + (n,)),
            upper=flat(hi, batch + (n,)),
            smooth=flat(np.zeros(n, dtype=bool) if smooth is None else smooth, batch + (n,)),
            rest=None if rest is None else flat(rest, batch + (n,)),
        )

    def with_forces(self, ff: NDArray[np.float64], order: NDArray[np.intp]) -> JointProblem:
        """This problem with the forces ``ff`` (M, m) on the tendon columns ``order`` it was built
        for (:func:`tendon_columns`: those of the forces it was built with)."""
        taken = np.take_along_axis(ff, order, axis=-1)
        return JointProblem(self.k, taken, self.model, self.lower, self.upper, self.smooth, self.rest)

    def take(self, idx: NDArray[np.intp]) -> JointProblem:
        """The rows ``idx`` (the problem itself when that is every row, in order)."""
        if idx.size == self.k.shape[0] and np.array_equal(idx, np.arange(idx.size)):
            return self
        sub = {
            fl.name: getattr(self.model, fl.name)[idx]
            for fl in fields(self.model)
            if fl.init and fl.name != "convex"
        }
        return JointProblem(
            self.k[idx],
            self.f[idx],
            replace(self.model, **sub),
            self.lower[idx],
            self.upper[idx],
            self.smooth[idx],
            None if self.rest is None else self.rest[idx],
        )

    # -- energy and its derivatives ---------------------------------------------------------
    # V_i = k (theta - rest)^2 / 2 + sum_j f_j s_ij; dV/dtheta = k (theta - rest) - (P f)_i;
    # d2V = k + sum_j f_j s_ij''.
    def _stretch(self, theta: NDArray[np.float64]) -> NDArray[np.float64]:
        return theta if self.rest is None else theta - self.rest

    def _g(self, theta: NDArray[np.float64], s1: NDArray[np.float64]) -> NDArray[np.float64]:
        return self.k * self._stretch(theta) + (self.f * s1).sum(-1)

    def _h(self, s2: NDArray[np.float64]) -> NDArray[np.float64]:
        return self.k + (self.f * s2).sum(-1)

    def _v(self, theta: NDArray[np.float64], s: NDArray[np.float64]) -> NDArray[np.float64]:
        e = self._stretch(theta)
        return 0.5 * self.k * e * e + (self.f * s).sum(-1)

    def gradient(
        self, theta: NDArray[np.float64], direction: float | NDArray[np.float64] | None = None
    ) -> NDArray[np.float64]:
        """dV_i/dtheta_i; one-sided toward ``direction`` at a zero bend."""
        return self._g(theta, self.model.slopes(theta, direction))

    def derivatives(
        self, theta: NDArray[np.float64], direction: float | NDArray[np.float64] | None = None
    ) -> tuple[NDArray[np.float64], ...]:
        """(dV/dtheta, d2V/dtheta2) from one evaluation of the spans."""
        _, s1, s2 = self.model.spans(theta, direction)
        return self._g(theta, s1), self._h(s2)

    def one_sided(self, theta: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
        """g(theta-), g(theta+), h(theta-), h(theta+), V(theta), and the sizes of the torques and
        curvatures that cancel in g and h (``|k (theta - rest)| + sum_j f_j |s_j'|`` and
        ``k + sum_j f_j |s_j''|``), with one evaluation of the spans except at rows whose summed
        bend is exactly zero (the only place the two sides differ)."""
        s, s1, s2 = self.model.spans(theta, 1.0)
        g_r, h_r, energy = self._g(theta, s1), self._h(s2), self._v(theta, s)
        torque = np.abs(self.k * self._stretch(theta)) + (self.f * np.abs(s1)).sum(-1) + EPS
        curv = self.k + (self.f * np.abs(s2)).sum(-1)
        g_l, h_l = g_r.copy(), h_r.copy()
        kink = np.flatnonzero((self.model.bend0[:, 0] + theta) == 0.0)
        if kink.size:
            g_l[kink], h_l[kink] = self.take(kink).derivatives(theta[kink], -1.0)
            torque[kink] = np.maximum(torque[kink], _torque_scale(self.take(kink), theta[kink], -1.0))
        return g_l, g_r, h_l, h_r, energy, torque, curv

    def curvature(
        self, theta: NDArray[np.float64], direction: float | NDArray[np.float64] | None = None
    ) -> NDArray[np.float64]:
        """d2V_i/dtheta_i2."""
        return self._h(self.model.spans(theta, direction)[2])

    def energy(self, theta: NDArray[np.float64]) -> NDArray[np.float64]:
        """V_i, N·mm."""
        return self._v(theta, self.model.spans(theta)[0])


@dataclass(frozen=True)
class JointSolution:
    theta: NDArray[np.float64]
    iterations: NDArray[np.int64]
    converged: NDArray[np.bool_]


@dataclass
class _Bracket:
    """Per row of a descent: the bracket [lo, hi] in tau (distance travelled from the start along
    the direction) with the directional derivative ``g_lo < 0`` at lo and ``g_hi`` at hi, and
    whether a first up-crossing of it was found before the limit (mutable: each phase narrows it)."""

    start: NDArray[np.float64]
    s: NDArray[np.float64]  # direction, +1 / -1
    bound: NDArray[np.float64]  # the limit the descent heads for
    span: NDArray[np.float64]  # distance from the start to that limit
    lo: NDArray[np.float64]
    hi: NDArray[np.float64]
    g_lo: NDArray[np.float64]
    g_hi: NDArray[np.float64]
    h0: NDArray[np.float64]  # d2V/dtheta2 at the start, one-sided toward the descent
    found: NDArray[np.bool_]


def _open_bracket(
    prob: JointProblem,
    start: NDArray[np.float64],
    s: NDArray[np.float64],
    at_start: tuple[NDArray[np.float64], NDArray[np.float64]] | None,
) -> _Bracket:
    """The whole way from the start to the limit, as a smooth row brackets it."""
    bound = np.where(s > 0, prob.upper, prob.lower)
    span = np.maximum(s * (bound - start), 0.0)
    # dV/dtheta and d2V/dtheta2 at the start, one-sided toward the descent (reused if given).
    g0, h0 = prob.derivatives(start, s) if at_start is None else at_start
    g_hi = s * prob.gradient(bound, s)
    lo = np.zeros(start.shape[0])
    return _Bracket(start, s, bound, span, lo, span.copy(), s * g0, g_hi, h0, found=g_hi >= 0.0)


def _leave_balanced_maximum(prob: JointProblem, b: _Bracket) -> None:
    """Starting on a balanced maximum (dV = 0, d2V < 0) the bracket opens a hair past the start,
    where the directional derivative is already negative."""
    top = np.flatnonzero((b.g_lo >= 0.0) & (b.h0 < 0.0) & (b.span > 0.0))
    if top.size:
        s, nudge = b.s[top], np.minimum(np.sqrt(EPS), 0.5 * b.span[top])
        g_n = s * prob.take(top).gradient(b.start[top] + s * nudge, s)
        b.lo[top] = np.where(g_n < 0.0, nudge, b.lo[top])
        b.g_lo[top] = np.where(g_n < 0.0, g_n, b.g_lo[top])


def _grid_bracket(prob: JointProblem, b: _Bracket, n_grid: int) -> None:
    """On rows not known smooth, sample the directional derivative at ``n_grid`` points up to the
    limit and bracket its first up-crossing between neighbouring samples."""
    rough = np.flatnonzero(~prob.smooth)
    if not rough.size:
        return
    sub, s_r, st_r = prob.take(rough), b.s[rough], b.start[rough]
    tau = (np.arange(1, n_grid + 1) / n_grid)[:, None] * b.span[rough][None, :]  # (G, R)
    dV = s_r * sub.gradient(st_r + s_r * tau, s_r)
    up = dV >= 0.0
    first = np.argmax(up, axis=0)
    cols = np.arange(rough.size)
    prev = np.maximum(first - 1, 0)
    b.found[rough] = up.any(axis=0)
    b.lo[rough] = np.where(first > 0, tau[prev, cols], 0.0)
    b.g_lo[rough] = np.where(first > 0, dV[prev, cols], b.g_lo[rough])
    b.hi[rough] = np.where(b.found[rough], tau[first, cols], b.span[rough])
    b.g_hi[rough] = dV[first, cols]


def _kink_bracket(prob: JointProblem, b: _Bracket) -> NDArray[np.intp]:
    """In a frozen reference V has a kink where the summed bend crosses zero (a tendon changes
    side); a minimum can sit exactly there, narrower than any grid cell, so test it directly.
    Narrows the bracket to end at the kink where the derivative turns there; returns the rows
    whose minimum is the kink itself (still going downhill on arrival)."""
    s, start = b.s, b.start
    tau_kink = s * (-prob.model.bend0[:, 0] - start)
    kinked = np.flatnonzero((tau_kink > 0.0) & (tau_kink < b.hi))
    if not kinked.size:
        return np.zeros(0, dtype=np.intp)
    tk = tau_kink[kinked]
    g_k = s[kinked] * prob.take(kinked).gradient(start[kinked] + s[kinked] * tk, s[kinked])
    stop = g_k >= 0.0
    rows_k = kinked[stop]
    # Bracket [lo, kink]; lo is the grid point before the first up-crossing, or the start.
    keep_lo = b.lo[rows_k] < tk[stop]
    sub_k = prob.take(rows_k)
    g_start = s[rows_k] * sub_k.gradient(start[rows_k], s[rows_k])
    b.lo[rows_k] = np.where(keep_lo, b.lo[rows_k], 0.0)
    b.g_lo[rows_k] = np.where(keep_lo, b.g_lo[rows_k], g_start)
    b.hi[rows_k] = tk[stop]
    b.g_hi[rows_k] = g_k[stop]
    b.found[rows_k] = True
    # Still going downhill on arrival: the minimum is the kink itself, exactly.
    g_arrive = s[rows_k] * sub_k.gradient(start[rows_k] + s[rows_k] * tk[stop], -s[rows_k])
    return rows_k[g_arrive < 0.0]


def _first_guess(prob: JointProblem, b: _Bracket, rows: NDArray[np.intp]) -> NDArray[np.float64]:
    """Where the iteration starts in the bracket of ``rows``: on a smooth row the Newton step from
    the reference (for a convex derivative the tangent's zero lies past the root, so the
    iteration then descends onto it); elsewhere regula falsi inside the grid bracket."""
    lo, hi, g_lo, g_hi, h0 = b.lo[rows], b.hi[rows], b.g_lo[rows], b.g_hi[rows], b.h0[rows]
    with np.errstate(divide="ignore", invalid="ignore"):
        x = lo - g_lo * (hi - lo) / (g_hi - g_lo)
        tangent = -g_lo / h0
    use_tangent = prob.smooth[rows] & (h0 > 0) & (tangent > lo) & (tangent < hi)
    x = np.where(use_tangent, tangent, x)
    return np.where(np.isfinite(x), x, 0.5 * (lo + hi))


def _close_bracket(
    prob: JointProblem, b: _Bracket, rows: NDArray[np.intp], tol: float, max_iter: int
) -> JointSolution:
    """Safeguarded Newton on the bracketed ``rows`` (bisection whenever Newton would leave the
    bracket), dropping rows as they converge to ``tol``: the solution of those rows, in order."""
    theta = np.empty(rows.size)
    iterations = np.full(rows.size, max_iter, dtype=np.int64)
    converged = np.zeros(rows.size, dtype=bool)
    live = np.arange(rows.size)  # positions in ``rows`` still iterating
    x = _first_guess(prob, b, rows)
    lo_a, hi_a = b.lo[rows], b.hi[rows]
    sub = prob.take(rows)
    s_a, st_a = b.s[rows], b.start[rows]
    for it in range(1, max_iter + 1):
        g, h = sub.derivatives(st_a + s_a * x, s_a)
        g = s_a * g
        lo_a = np.where(g < 0.0, x, lo_a)
        hi_a = np.where(g >= 0.0, x, hi_a)
        with np.errstate(divide="ignore", invalid="ignore"):
            newton = x - g / h
        ok = (h > 0.0) & (newton >= lo_a) & (newton <= hi_a)
        x_new = np.where(ok, newton, 0.5 * (lo_a + hi_a))
        done = (np.abs(x_new - x) < 0.5 * tol) | (hi_a - lo_a < tol)
        x = x_new
        if done.any():
            idx = live[done]
            theta[idx] = st_a[done] + s_a[done] * x[done]
            iterations[idx] = it
            converged[idx] = True
            keep = ~done
            live, x, lo_a, hi_a = live[keep], x[keep], lo_a[keep], hi_a[keep]
            s_a, st_a = s_a[keep], st_a[keep]
            if not live.size:
                break
            sub = sub.take(np.flatnonzero(keep))
    theta[live] = st_a + s_a * x  # not converged within max_iter: where it stopped
    return JointSolution(theta, iterations, converged)


def _descend(
    prob: JointProblem,
    start: NDArray[np.float64],
    direction: NDArray[np.float64],
    tol: float,
    max_iter: int,
    n_grid: int,
    at_start: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None,
) -> JointSolution:
    """From ``start``, go downhill along ``direction`` (+1 / -1 per row) to the first minimum.

    The directional derivative of V is sampled at ``n_grid`` points between the start and the
    joint limit to bracket the first place where it turns non-negative; safeguarded Newton steps
    (bisection whenever Newton would leave the bracket, rows dropped as they converge) then close
    the bracket to ``tol``. If the derivative stays negative up to the limit, the joint rests
    against it. With the arc model and a single pulled tendon dV/dtheta is convex on each
    side of the reference, so its first up-crossing is its only one and the bracket is exact; the
    grid guards the other cases (co-contraction, frozen references, other geometries).
    """
    b = _open_bracket(prob, start, direction, at_start)
    _leave_balanced_maximum(prob, b)
    _grid_bracket(prob, b, n_grid)
    on_kink = _kink_bracket(prob, b)
    # A row whose derivative stays negative up to the limit rests against it.
    theta = np.where(b.found, start, b.bound)
    iterations = np.zeros(start.shape, dtype=np.int64)
    converged = ~b.found | (b.span == 0.0)
    if on_kink.size:
        # The kink is where the summed bend is zero: theta = -bend0 exactly, so that the one-sided
        # derivatives of the diagnostics see it.
        theta[on_kink] = -prob.model.bend0[on_kink, 0]
        converged[on_kink] = True
    rows = np.flatnonzero(~converged)
    if rows.size:
        closed = _close_bracket(prob, b, rows, tol, max_iter)
        theta[rows], iterations[rows], converged[rows] = closed.theta, closed.iterations, closed.converged
    return JointSolution(theta, iterations, converged)


def _torque_scale(prob: JointProblem, theta: NDArray[np.float64], direction: float) -> NDArray[np.float64]:
    """Size of the torques that cancel in dV/dtheta, N·mm (for dtype-scaled zero tests)."""
    s1 = prob.model.slopes(theta, direction)
    return np.abs(prob.k * prob._stretch(theta)) + (prob.f * np.abs(s1)).sum(-1) + EPS


@dataclass(frozen=True)
class JointDiagnosis:
    """What a solution is, joint by joint (rows of a :class:`JointProblem`), from one-sided
    derivatives of V at theta; used alike by forward and inverse statics."""

    at_limit: NDArray[np.bool_]  # pushed onto (or resting on) a limit
    stable: NDArray[np.bool_]  # a constrained local minimum above the noise of V
    residual: NDArray[np.float64]  # N·mm; the part of dV/dtheta no contact or kink can carry
    balanced: NDArray[np.bool_]  # residual within tolerance of zero and theta within the limits
    within: NDArray[np.bool_]
    energy: NDArray[np.float64]


def kink_holds(
    g_l: NDArray[np.float64], g_r: NDArray[np.float64], torque: NDArray[np.float64]
) -> NDArray[np.bool_]:
    """Joints a kink of V holds: both one-sided slopes ``g_l``, ``g_r`` point inward beyond the
    round-off of the torques involved (``_FLAT * torque``)."""
    noise = _FLAT * torque
    return (g_l < -noise) & (g_r > noise)


def diagnose(
    prob: JointProblem,
    theta: NDArray[np.float64],
    tol: float,
    one_sided: tuple | None = None,
    reach: NDArray[np.float64] | None = None,
) -> JointDiagnosis:
    """Stationarity, stability and contact of every row at ``theta`` (rad, from the reference).

    ``one_sided`` is ``prob.one_sided(theta)``, computed here unless given (forward statics with
    gravity passes it with the weight's torque added, and as ``reach`` each joint's absolute row
    sum of the coupled Hessian, which then stands for the curvature in the tolerance below).

    * A joint on its upper (lower) limit is *at the limit* when the forces push it there
      (dV/dtheta from the inside <= 0, resp. >= 0); the contact carries that torque, so the
      residual is only what pulls it off the limit.
    * Elsewhere the residual is how far zero lies outside [dV/dtheta-, dV/dtheta+]: |dV/dtheta|
      at a smooth point, zero at a kink whose one-sided slopes point inward.
    * *balanced*: the residual is below ``2 tol`` rad's worth of curvature (or stiffness) plus
      the round-off of the torques involved (``_FLAT`` times
      ``|k (theta - rest)| + sum_j f_j |s_j'|``) and theta lies within the limits.
    * *stable*: a kink or limit holds the joint with slopes beyond that noise, or the curvature is
      positive on both sides and above its own round-off (``_FLAT`` times ``k + sum_j f_j |s_j''|``):
      a minimum whose curvature is lost in the noise has a barrier below the noise of V too.
    """
    g_l, g_r, h_l, h_r, energy, torque, curv = prob.one_sided(theta) if one_sided is None else one_sided
    noise = _FLAT * torque
    h_noise = _FLAT * curv
    at_hi = theta >= prob.upper - LIMIT_TOL
    at_lo = theta <= prob.lower + LIMIT_TOL
    clamped = at_hi & at_lo  # a reference beyond a limit of its new line (JointProblem.build)
    held = (at_hi & (g_l <= noise)) | (at_lo & (g_r >= -noise)) | kink_holds(g_l, g_r, torque) | clamped
    stable = held | ((h_l > h_noise) & (h_r > h_noise))
    residual = np.maximum(np.maximum(g_l, -g_r), 0.0)
    residual = np.where(at_hi, np.maximum(g_l, 0.0), residual)
    residual = np.where(at_lo, np.maximum(-g_r, 0.0), residual)
    residual = np.where(clamped, 0.0, residual)
    within = (theta >= prob.lower - LIMIT_TOL) & (theta <= prob.upper + LIMIT_TOL)
    curvature = np.maximum(np.abs(h_l), np.abs(h_r)) if reach is None else reach
    res_tol = 2.0 * tol * np.maximum(curvature, prob.k) + noise
    return JointDiagnosis(at_hi | at_lo, stable, residual, (residual <= res_tol) & within, within, energy)


def _slope_at(
    prob: JointProblem, theta: NDArray[np.float64], direction: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """dV/dtheta and d2V/dtheta2 one-sided toward ``direction``, and the round-off of the slope."""
    _, s1, s2 = prob.model.spans(theta, direction)
    noise = _FLAT * (np.abs(prob.k * prob._stretch(theta)) + (prob.f * np.abs(s1)).sum(-1) + EPS)
    return prob._g(theta, s1), prob._h(s2), noise


def solve_energy(
    prob: JointProblem, tol: float = 1e-10, max_iter: int = 200, n_grid: int = 8
) -> JointSolution:
    """Minimise each joint's energy from its reference (theta = 0) within its limits.

    The equilibrium chosen is the local minimum reached by going downhill from the reference
    configuration, the one a slowly applied load reaches (a documented choice: with large forces a
    transverse joint can also have a second minimum against its fold). If V falls both ways (a
    maximum or a concave kink at the reference) the lower of the two minima is taken.
    """
    m_rows = prob.k.shape[0]
    start = np.zeros(m_rows)
    (g_r, h_r, noise_r), (g_l, h_l, noise_l) = (_slope_at(prob, start, d) for d in (1.0, -1.0))
    # A slope within the round-off of the torques that cancel in it is no slope: the energy
    # there is flat to within its noise, and a minimum reached by following such a slope would
    # sit behind a barrier below that noise (docs/model.md). So the joint moves only where the
    # slope is beyond the noise, or where the reference is a balanced maximum (equal
    # co-contraction of a transverse joint: dV = 0 but d2V < 0), which buckles: it counts as
    # downhill both ways, and ties go to the positive side.
    flat_r = (np.abs(g_r) <= noise_r) & (h_r < 0.0)
    flat_l = (np.abs(g_l) <= noise_l) & (h_l < 0.0)
    right = (g_r < -noise_r) | flat_r
    left = (g_l > noise_l) | flat_l
    theta = start.copy()
    iterations = np.zeros(m_rows, dtype=np.int64)
    converged = np.ones(m_rows, dtype=bool)
    first = np.flatnonzero(right | left)
    if first.size:
        d = np.where(right[first], 1.0, -1.0)
        at_start = (np.where(d > 0, g_r[first], g_l[first]), np.where(d > 0, h_r[first], h_l[first]))
        sol = _descend(prob.take(first), start[first], d, tol, max_iter, n_grid, at_start)
        theta[first], iterations[first], converged[first] = sol.theta, sol.iterations, sol.converged
    both = np.flatnonzero(right & left)
    if both.size:
        sub = prob.take(both)
        sol = _descend(sub, start[both], -np.ones(both.size), tol, max_iter, n_grid, (g_l[both], h_l[both]))
        better = sub.energy(sol.theta) < sub.energy(theta[both]) - _FLAT * np.abs(sub.energy(theta[both]))
        pick = both[better]
        theta[pick] = sol.theta[better]
        iterations[both] += sol.iterations
        converged[pick] = sol.converged[better]
    _snap_to_kinks(prob, theta, tol)
    return JointSolution(theta, iterations, converged)


def _snap_to_kinks(prob: JointProblem, theta: NDArray[np.float64], tol: float) -> None:
    """Put a joint that closed its bracket within ``tol`` of a kink of V (summed bend zero in a
    frozen reference) exactly on the kink where the kink is the minimum, in place: a bracket
    closing on a kink stops an ulp off it, where the one-sided slopes would show the jump as a
    residual."""
    kink = -prob.model.bend0[:, 0]
    near = np.flatnonzero((np.abs(theta - kink) <= tol) & (theta != kink))
    if near.size:
        sub = prob.take(near)
        g_l, _, noise_l = _slope_at(sub, kink[near], -1.0)
        g_r, _, noise_r = _slope_at(sub, kink[near], 1.0)
        hold = (g_l <= noise_l) & (g_r >= -noise_r)
        theta[near[hold]] = kink[near[hold]]


def solve_fixed_point(prob: JointProblem, tol: float = 1e-10, max_iter: int = 1000) -> JointSolution:
    """The paper's iteration theta <- K^-1 P(theta) f (its eq. 21), from the flat strip.

    Converged where successive iterates differ by less than ``tol``; it stops as not converged on
    leaving the joint limits (where the model is not physical) or after ``max_iter`` iterations.
    """
    theta = np.zeros(prob.k.shape[0])
    iterations = np.zeros(theta.shape, dtype=np.int64)
    done = np.zeros(theta.shape, dtype=bool)
    failed = np.zeros(theta.shape, dtype=bool)
    for _ in range(max_iter):
        s1 = prob.model.slopes(theta)
        new = -(prob.f * s1).sum(-1) / prob.k
        live = ~(done | failed)
        out = (new > prob.upper) | (new < prob.lower)
        failed = failed | (live & out)
        live = live & ~out
        step = np.abs(new - theta)
        theta = np.where(live, new, theta)
        iterations = iterations + live
        done = done | (live & (step < tol))
        if (done | failed).all():
            break
    return JointSolution(theta, iterations, done)
