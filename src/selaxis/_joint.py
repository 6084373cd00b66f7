"""The statics of one joint at a time, batched: the potential energy separates by joint.

Each tendon's span across joint i depends on theta_i alone and K is diagonal, so

.. math:: V(\\theta) = \\tfrac12 \\theta^T K \\theta + f^T L(\\theta)
          = \\sum_i \\Big( \\tfrac12 k_i \\theta_i^2 + \\sum_j f_j s_{ij}(\\theta_i) \\Big),

and the N-dimensional minimisation of SPEC 5 is exactly N independent scalar ones. Here every
(case, joint) pair of a batch is one row of a flat problem, solved together with NumPy.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np
from numpy.typing import NDArray

from .tendons import SpanModel


@dataclass(frozen=True)
class JointProblem:
    """Flat batch of scalar joint problems: stiffness k (M,), forces f (M, m), span model (M, m)."""

    k: NDArray[np.float64]
    f: NDArray[np.float64]
    model: SpanModel
    lower: NDArray[np.float64]
    upper: NDArray[np.float64]

    @classmethod
    def build(
        cls,
        k: NDArray[np.float64],
        f: NDArray[np.float64],
        model: SpanModel,
        batch: tuple[int, ...],
    ) -> JointProblem:
        """Broadcast k (..., N), f (..., m) and the model to ``batch`` and flatten to rows."""
        n = k.shape[-1]
        m = f.shape[-1]
        full = batch + (n, m)

        def flat(a: NDArray[np.float64], shape: tuple[int, ...]) -> NDArray[np.float64]:
            return np.ascontiguousarray(np.broadcast_to(a, shape)).reshape((-1,) + shape[len(batch) + 1 :])

        lo, hi = model.limits()
        ff = flat(f[..., None, :], full)
        # A slack tendon adds nothing to V: keep, per row, only as many tendon columns as the
        # busiest row pulls (largest force first). One tendon at a time halves the work.
        order = np.argsort(-ff, axis=-1, kind="stable")
        keep = max(int((ff > 0).sum(-1).max(initial=0)), 1)
        order = order[:, :keep]

        def cols(a: NDArray[np.float64]) -> NDArray[np.float64]:
            return np.take_along_axis(flat(a, full), order, axis=-1)

        fm = replace(
            model,
            d2min=cols(model.d2min),
            rho=cols(model.rho),
            delta=cols(model.delta),
            chord_at_flat=cols(model.chord_at_flat),
            bend0=flat(model.bend0, batch + (n, 1)),
            z=model.z[order],
        )
        return cls(
            k=flat(k, batch + (n,)),
            f=np.take_along_axis(ff, order, axis=-1),
            model=fm,
            lower=flat(lo, batch + (n,)),
            upper=flat(hi, batch + (n,)),
        )

    def take(self, idx: NDArray[np.intp]) -> JointProblem:
        """The rows ``idx``."""
        sub = {
            fl.name: getattr(self.model, fl.name)[idx]
            for fl in fields(self.model)
            if fl.name != "convex"
        }
        return JointProblem(
            self.k[idx], self.f[idx], replace(self.model, **sub), self.lower[idx], self.upper[idx]
        )

    # -- energy and its derivatives ---------------------------------------------------------
    def gradient(self, theta: NDArray[np.float64], direction=None) -> NDArray[np.float64]:
        """dV_i/dtheta_i = k theta - (P f)_i; one-sided toward ``direction`` at a zero bend."""
        s1 = self.model.slopes(theta, direction)
        return self.k * theta + (self.f * s1).sum(-1)

    def curvature(self, theta: NDArray[np.float64], direction=None) -> NDArray[np.float64]:
        """d2V_i/dtheta_i2 = k + sum_j f_j s_ij''."""
        _, _, s2 = self.model.spans(theta, direction)
        return self.k + (self.f * s2).sum(-1)

    def energy(self, theta: NDArray[np.float64]) -> NDArray[np.float64]:
        """V_i = k theta^2 / 2 + sum_j f_j s_ij, N·mm."""
        s, _, _ = self.model.spans(theta)
        return 0.5 * self.k * theta * theta + (self.f * s).sum(-1)

    def kkt_residual(self, theta: NDArray[np.float64]) -> NDArray[np.float64]:
        """How far theta is from a constrained stationary point, N·mm (0 at a solution).

        A free joint needs g(theta-) <= 0 <= g(theta+) (this is |g| where V is smooth); a joint at
        its upper limit only g(theta-) <= 0, at its lower limit only g(theta+) >= 0: the rest of
        the torque is carried by contact.
        """
        g_left = self.gradient(theta, -1.0)
        g_right = self.gradient(theta, 1.0)
        at_hi = theta >= self.upper
        at_lo = theta <= self.lower
        res = np.maximum(np.maximum(g_left, -g_right), 0.0)
        res = np.where(at_hi, np.maximum(g_left, 0.0), res)
        res = np.where(at_lo, np.maximum(-g_right, 0.0), res)
        return res


@dataclass(frozen=True)
class JointSolution:
    theta: NDArray[np.float64]
    iterations: NDArray[np.int64]
    converged: NDArray[np.bool_]


def _descend(
    prob: JointProblem,
    start: NDArray[np.float64],
    direction: NDArray[np.float64],
    tol: float,
    max_iter: int,
    n_grid: int,
) -> JointSolution:
    """From ``start``, go downhill along ``direction`` (+1 / -1 per row) to the first minimum.

    A grid of ``n_grid`` points between the start and the joint limit finds the first place where
    the directional derivative of V turns non-negative; a safeguarded Newton iteration (bisection
    whenever Newton would leave the bracket) then closes the bracket to ``tol``. If the derivative
    stays negative up to the limit, the joint rests against the limit.
    """
    s = direction
    bound = np.where(s > 0, prob.upper, prob.lower)
    span = np.maximum(s * (bound - start), 0.0)
    frac = np.arange(1, n_grid + 1) / n_grid
    tau = frac[:, None] * span[None, :]  # (G, M)
    grid_theta = start + s * tau
    dV = s * prob.gradient(grid_theta, s)
    up = dV >= 0.0
    found = up.any(axis=0)
    first = np.argmax(up, axis=0)
    cols = np.arange(start.shape[0])
    lo = np.where(first > 0, tau[np.maximum(first - 1, 0), cols], 0.0)
    hi = tau[first, cols]

    theta = np.where(found, start, bound)
    iterations = np.zeros(start.shape, dtype=np.int64)
    converged = ~found | (span == 0.0)
    active = np.flatnonzero(~converged)
    if active.size:
        sub = prob.take(active)
        s_a, st_a = s[active], start[active]
        lo_a, hi_a = lo[active], hi[active]
        x = 0.5 * (lo_a + hi_a)
        it = np.zeros(active.size, dtype=np.int64)
        done = np.zeros(active.size, dtype=bool)
        for _ in range(max_iter):
            th = st_a + s_a * x
            g = s_a * sub.gradient(th, s_a)
            h = sub.curvature(th, s_a)
            lo_a = np.where(~done & (g < 0.0), x, lo_a)
            hi_a = np.where(~done & (g >= 0.0), x, hi_a)
            with np.errstate(divide="ignore", invalid="ignore"):
                newton = x - g / h
            ok = (h > 0.0) & (newton >= lo_a) & (newton <= hi_a)
            x_new = np.where(ok, newton, 0.5 * (lo_a + hi_a))
            step = np.abs(x_new - x)
            x = np.where(done, x, x_new)
            it = it + ~done
            done = done | (step < 0.5 * tol) | (hi_a - lo_a < tol)
            if done.all():
                break
        theta[active] = st_a + s_a * x
        iterations[active] = it
        converged[active] = done
    return JointSolution(theta, iterations, converged)


def solve_energy(
    prob: JointProblem, tol: float = 1e-10, max_iter: int = 200, n_grid: int = 24
) -> JointSolution:
    """Minimise each joint's energy from its reference (theta = 0) within its limits.

    The equilibrium chosen is the local minimum reached by going downhill from the reference
    configuration, the one a slowly applied load reaches (a documented choice: with large forces a
    transverse joint can also have a second minimum against its fold). If V falls both ways (a
    maximum or a concave kink at the reference) the lower of the two minima is taken.
    """
    m_rows = prob.k.shape[0]
    start = np.zeros(m_rows)
    right = prob.gradient(start, 1.0) < 0.0
    left = -prob.gradient(start, -1.0) < 0.0
    theta = start.copy()
    iterations = np.zeros(m_rows, dtype=np.int64)
    converged = np.ones(m_rows, dtype=bool)
    first = np.flatnonzero(right | left)
    if first.size:
        d = np.where(right[first], 1.0, -1.0)
        sol = _descend(prob.take(first), start[first], d, tol, max_iter, n_grid)
        theta[first], iterations[first], converged[first] = sol.theta, sol.iterations, sol.converged
    both = np.flatnonzero(right & left)
    if both.size:
        sub = prob.take(both)
        sol = _descend(sub, start[both], -np.ones(both.size), tol, max_iter, n_grid)
        better = sub.energy(sol.theta) < sub.energy(theta[both])
        pick = both[better]
        theta[pick] = sol.theta[better]
        iterations[both] += sol.iterations
        converged[pick] = sol.converged[better]
    return JointSolution(theta, iterations, converged)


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
