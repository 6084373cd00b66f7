"""Self-weight of the strip: body masses, the gravity energy and the coupled statics it needs.

The paper neglects gravity. The strip weighs about 65 mN (60 x 20 x 5 mm of silicone at
1100 kg/m^3); held horizontal with every transverse line melted its tip sags by millimetres. Each
rigid body b (the piece between two fold lines, a polygon in the mid-plane) is a slab of the
element's ``thickness`` with uniform ``density``, so its mass is ``m_b = density * area_b *
thickness`` and its centre of mass the polygon's centroid ``c_b`` (on the mid-plane). With
gravity ``g`` (m/s^2, base frame) the potential energy gains

.. math:: V_g(\\theta) = -\\sum_b m_b\\, g \\cdot c_b(\\theta)
          \\qquad (\\text{kg} \\cdot \\text{m/s}^2 \\cdot \\text{mm} = \\text{N·mm}),

and because ``c_b`` depends on every joint proximal to b, the energy no longer separates by joint.
Its derivatives follow from ``dc_b/dtheta_i = omega_i' x (c_b - q_i')`` for b beyond joint i
(``omega_i'``, ``q_i'`` the joint's axis and point carried by its proximal body). With
``C_i = sum_{b > i} m_b c_b``, ``M_i = sum_{b > i} m_b`` and ``a_i = omega_i' x (C_i - M_i q_i')``,

.. math:: \\partial_i V_g = -g \\cdot a_i, \\qquad
          \\partial_i \\partial_j V_g = -g \\cdot (\\omega_i' \\times a_j) \\quad (i \\le j).

:func:`solve_coupled` minimises the full energy ``V = sum_i V_i(theta_i) + V_g(theta)`` over all
joints together (projected Newton with bounds, batched).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property, lru_cache
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._arrays import EPS, cross3, frozen
from ._errors import InputError
from ._joint import LIMIT_TOL, JointDiagnosis, JointProblem, JointSolution, diagnose, kink_holds
from .geometry import Element, as_axes
from .kinematics import FrozenShape, _check_frozen, _poses
from .tendons import ConvexModel

__all__ = ["mass_properties", "gravity_energy", "as_gravity"]

#: mm^3 to m^3.
_MM3 = 1e-9
#: The largest gravity (m/s^2, a vector's size) the model takes: some 1e5 g, the counterpart of
#: the forces' 1e6 N. Far beyond it the weight's energy reaches the end of the floating-point
#: range, and the round-off its flags allow with it (at 1e300 m/s^2 a residual of 1e283 N·mm
#: passed as round-off).
MAX_GRAVITY = 1e6


def as_gravity(gravity: ArrayLike | None, name: str = "gravity") -> NDArray[np.float64] | None:
    """Validate a gravity vector (m/s^2, base frame), shape (..., 3); None stays None."""
    if gravity is None:
        return None
    try:
        g = np.asarray(gravity, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be three numbers (gx, gy, gz) in m/s^2, got {gravity!r}") from None
    if g.ndim == 0 or g.shape[-1] != 3:
        raise InputError(f"{name} must have 3 components (gx, gy, gz) in m/s^2, got shape {g.shape}")
    if not np.all(np.isfinite(g)):
        raise InputError(f"{name} must be finite (m/s^2), got {gravity!r}")
    if g.ndim == 1:  # one vector (the usual call): hypot, which does not overflow
        size = math.hypot(float(g[0]), float(g[1]), float(g[2]))
    else:  # a batch, scaled by its largest component (no overflow)
        big = float(np.abs(g).max(initial=0.0))
        size = big * float(np.sqrt(np.einsum("...k,...k->...", g / big, g / big)).max()) if big else 0.0
    if size > MAX_GRAVITY:
        raise InputError(f"{name} must be at most {MAX_GRAVITY:g} m/s^2 in size, got {size:g} m/s^2")
    return g


def one_gravity(gravity: ArrayLike | None, name: str = "gravity") -> tuple[float, float, float] | None:
    """One gravity vector (gx, gy, gz), m/s^2, as floats (a state, a plan, a task hold one); None
    stays None."""
    g = as_gravity(gravity, name)
    if g is None:
        return None
    if g.shape != (3,):
        raise InputError(f"{name} must be one vector (gx, gy, gz) in m/s^2, got shape {g.shape}")
    return (float(g[0]), float(g[1]), float(g[2]))


def _polygon_area_centroid(poly: NDArray[np.float64]) -> tuple[float, NDArray[np.float64]]:
    """Area (mm^2) and centroid (2,) of a simple polygon (shoelace formula)."""
    if len(poly) < 3:
        return 0.0, np.zeros(2)
    x, y = poly[:, 0], poly[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = 0.5 * cross.sum()
    if abs(area) <= EPS:
        return 0.0, poly.mean(axis=0)
    cx = ((x + xn) * cross).sum() / (6.0 * area)
    cy = ((y + yn) * cross).sum() / (6.0 * area)
    return abs(area), np.array([cx, cy])


@lru_cache(maxsize=64)
def _part_table(element: Element) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Area (N, C+1, 2) and centroid (N, C+1, 2, 3) of the proximal (0) and distal (1) part of each
    segment cut by each of its fold lines (axis 0: the transverse line a solid segment flexes about)."""
    from .outlines import _clip

    n = element.n_segments
    n_c = element.axis_table.shape[1]
    area = np.zeros((n, n_c, 2))
    centroid = np.zeros((n, n_c, 2, 3))
    x = element.boundaries
    half = 0.5 * element.width
    for i in range(n):
        rect = np.array([[x[i], -half], [x[i + 1], -half], [x[i + 1], half], [x[i], half]])
        q = element.joint_points[i, :2]
        for a in range(int(element.n_candidates[i]) + 1):
            ang = float(element.fold_angles[i, a])
            normal = np.array([np.sin(ang), -np.cos(ang)])  # toward the distal side
            for part, sign in ((0, -1.0), (1, 1.0)):
                ar, c = _polygon_area_centroid(_clip(rect, q, sign * normal))
                area[i, a, part] = ar
                centroid[i, a, part, :2] = c
    return area, centroid


def mass_properties(element: Element, axes: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Mass and centre of mass of every rigid body for an axis selection.

    Body b is the distal part of segment b (1-based) and the proximal part of segment b + 1, each
    cut by its selected fold line; a slab of ``element.thickness`` with ``element.density``.

    Parameters
    ----------
    element : Element
    axes : array_like of int, shape (..., N)

    Returns
    -------
    mass : ndarray, shape (..., N + 1)
        kg.
    centroid : ndarray, shape (..., N + 1, 3)
        Centre of mass in the reference (flat) coordinates of the body, mm (z = 0, the mid-plane);
        ``T_s_b @ [c, 1]`` places it.
    """
    ax = as_axes(element, axes)
    area, cen = _part_table(element)
    n = element.n_segments
    idx = (np.arange(n), ax)
    a = area[idx]  # (..., N, 2)
    c = cen[idx]  # (..., N, 2, 3)
    batch = ax.shape[:-1]
    body_area = np.zeros(batch + (n + 1,))
    moment = np.zeros(batch + (n + 1, 3))
    body_area[..., :n] += a[..., 0]
    body_area[..., 1:] += a[..., 1]
    moment[..., :n, :] += a[..., 0, None] * c[..., 0, :]
    moment[..., 1:, :] += a[..., 1, None] * c[..., 1, :]
    mass = element.density * element.thickness * body_area * _MM3
    centroid = moment / np.maximum(body_area, EPS)[..., None]
    return mass, centroid


@dataclass(frozen=True)
class _GravityTerms:
    energy: NDArray[np.float64]  # (M,)
    gradient: NDArray[np.float64]  # (M, N)
    hessian: NDArray[np.float64] | None  # (M, N, N)
    #: The size of the products the energy sums, sum_b sum_x |m_b c_bx g_x| (M,): its round-off's
    #: scale (the bodies' terms cancel in a strip that hangs folded, and so do their components).
    size: NDArray[np.float64]


@dataclass(frozen=True)
class GravityModel:
    """Flat batch (M rows) of what V_g needs: axes, masses, centroids, gravity, frozen reference."""

    element: Element
    axes: NDArray[np.int64]  # (M, N)
    mass: NDArray[np.float64]  # (M, N + 1)
    centroid: NDArray[np.float64]  # (M, N + 1, 3)
    gravity: NDArray[np.float64]  # (M, 3)
    frozen: FrozenShape | None  # flattened to (M,) or None

    @classmethod
    def build(
        cls, element: Element, axes: Any, gravity: Any, frozen: FrozenShape | None, batch: tuple[int, ...]
    ) -> GravityModel:
        n = element.n_segments
        ax = np.broadcast_to(axes, batch + (n,)).reshape(-1, n)
        mass, centroid = mass_properties(element, ax)
        g = np.broadcast_to(gravity, batch + (3,)).reshape(-1, 3)
        fz = None if frozen is None else frozen.flattened(batch)
        return cls(element, ax, mass, centroid, g, fz)

    def take(self, rows: NDArray[np.intp]) -> GravityModel:
        """The cases ``rows`` (M',) of the model."""
        fz = None if self.frozen is None else self.frozen.take(rows)
        return GravityModel(
            self.element, self.axes[rows], self.mass[rows], self.centroid[rows], self.gravity[rows], fz
        )

    @cached_property
    def _joint_axes(self) -> NDArray[np.float64]:
        """The selected joints' unit axes u (M, N, 3) in the proximal body's frame: the axes'
        alone, looked up once per model, not at every one of a solve's iterations."""
        return self.element.axis_table[np.arange(self.element.n_segments), self.axes]

    @cached_property
    def _mass_beyond(self) -> NDArray[np.float64]:
        """Mass of the bodies beyond joint i (bodies i + 1 .. N), (M, N): the axes' alone."""
        return np.flip(np.cumsum(np.flip(self.mass, -1), -1), -1)[..., 1:]

    def _weights(
        self, theta: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """The bodies' rotations (M, N + 1, 3, 3) and origins (M, N + 1, 3), their weighted
        centroids m_b c_b (M, N + 1, 3) and V_g (M,) at ``theta`` (M, N)."""
        bodies = _poses(self.element, self.axes, theta, self.frozen).bodies
        R, t = bodies[..., :3, :3], bodies[..., :3, 3]
        c_world = (R @ self.centroid[..., None])[..., 0] + t  # (M, N + 1, 3)
        mc = self.mass[..., None] * c_world
        energy = -(mc @ self.gravity[:, :, None])[..., 0].sum(-1)
        return R, t, mc, energy

    def _size(self, mc: NDArray[np.float64]) -> NDArray[np.float64]:
        """sum_b sum_x |m_b c_bx g_x| (M,) of the weighted centroids ``mc`` (M, N + 1, 3)."""
        return np.abs(mc * self.gravity[:, None, :]).sum((-2, -1))

    def energy(self, theta: NDArray[np.float64]) -> NDArray[np.float64]:
        """V_g (M,) at ``theta`` (M, N) alone (a line search's trials): :meth:`terms`' energy."""
        return self._weights(theta)[3]

    def terms(self, theta: NDArray[np.float64], hessian: bool = True) -> _GravityTerms:
        """V_g (M,), its gradient (M, N) and Hessian (M, N, N) at ``theta`` (M, N)."""
        el = self.element
        n = el.n_segments
        R, t, mc, energy = self._weights(theta)
        g = self.gravity
        # Sums over the bodies beyond joint i (bodies i + 1 .. N).
        C = np.flip(np.cumsum(np.flip(mc, -2), -2), -2)[..., 1:, :]  # (M, N, 3)
        M = self._mass_beyond  # (M, N)
        u = self._joint_axes  # (M, N, 3), in the proximal body's frame
        omega = (R[..., :n, :, :] @ u[..., None])[..., 0]
        q = (R[..., :n, :, :] @ el.joint_points[:, :, None])[..., 0] + t[..., :n, :]
        a = cross3(omega, C - M[..., None] * q)
        gradient = -(a @ g[:, :, None])[..., 0]
        if not hessian:
            return _GravityTerms(energy, gradient, None, self._size(mc))
        # H_ij = -g . (omega_i x a_j) = -omega_i . (a_j x g) for i <= j; symmetric.
        axg = cross3(a, g[:, None, :])  # (M, N, 3)
        full = -np.einsum("mik,mjk->mij", omega, axg)
        H = np.where(_upper(n), full, np.swapaxes(full, -1, -2))
        return _GravityTerms(energy, gradient, H, self._size(mc))


@lru_cache(maxsize=32)
def _upper(n: int) -> NDArray[np.bool_]:
    """The upper triangle (diagonal included) of an n x n matrix, (n, n), read-only."""
    return frozen(np.triu(np.ones((n, n), dtype=bool)))


@lru_cache(maxsize=32)
def _identity(n: int) -> NDArray[np.float64]:
    """The n x n identity, read-only: made once, not at every Newton iteration."""
    return frozen(np.eye(n))


def gravity_energy(
    element: Element,
    axes: ArrayLike,
    theta: ArrayLike,
    gravity: ArrayLike,
    *,
    frozen: FrozenShape | None = None,
) -> NDArray[np.float64]:
    """Gravity's potential energy ``-sum_b m_b g . c_b(theta)``, N·mm, shape (...).

    Parameters
    ----------
    element : Element
    axes : array_like of int, shape (..., N)
    theta : array_like, shape (..., N)
        Joint angles, rad.
    gravity : array_like, shape (..., 3)
        Acceleration of gravity in the base frame, m/s^2 (e.g. (0, 0, -9.81)).
    frozen : FrozenShape, optional
    """
    terms, batch = _public_terms(element, axes, theta, gravity, frozen)
    return terms.energy.reshape(batch)


def _public_terms(
    element: Element, axes: ArrayLike, theta: ArrayLike, gravity: ArrayLike, frozen: FrozenShape | None
) -> tuple[_GravityTerms, tuple[int, ...]]:
    """Validated inputs of :func:`gravity_energy` and :func:`gravity_torque`, and gravity's energy
    and gradient at every case (flat rows) with the cases' batch shape."""
    from ._arrays import as_float_array
    from .kinematics import cases_shape

    ax = as_axes(element, axes)
    n = element.n_segments
    th = as_float_array(theta, "theta", n, "rad")
    g = as_gravity(gravity)
    if g is None:
        raise InputError("gravity must be given (gx, gy, gz) in m/s^2, got None")
    fz = _check_frozen(element, frozen)
    batch = cases_shape(ax.shape[:-1], th.shape[:-1], g.shape[:-1], frozen=fz)
    model = GravityModel.build(element, ax, g, fz, batch)
    flat = np.broadcast_to(th, batch + (n,)).reshape(-1, n)
    return model.terms(flat, hessian=False), batch


# -- the coupled minimisation ---------------------------------------------------------------------
#: Largest Newton step per iteration, rad: keeps the descent in the basin it starts in.
_MAX_STEP = 0.25


@dataclass(frozen=True)
class CoupledState:
    """Energy, gradient and Hessian of the full energy at theta (M, N)."""

    energy: NDArray[np.float64]
    gradient: NDArray[np.float64]
    hessian: NDArray[np.float64]
    scale: NDArray[np.float64]  # size of the torques that cancel, N·mm (M, N)
    size: NDArray[np.float64]  # size of the energies that cancel, N·mm (M,): its round-off's scale

    @property
    def reach(self) -> NDArray[np.float64]:
        """Each joint's absolute row sum of the Hessian, N·mm/rad (M, N): the most its torque
        changes when every joint moves by 1 rad, what the angles' tolerance multiplies."""
        return np.abs(self.hessian).sum(-1)


def coupled_state(
    prob: JointProblem,
    grav: GravityModel | None,
    theta: NDArray[np.float64],
    direction: NDArray[np.float64] | float | None = None,
    terms: _GravityTerms | None = None,
) -> CoupledState:
    """The full energy ``sum_i V_i + V_g`` and its exact derivatives at theta (M, N); the joints'
    alone when ``grav`` is None. ``direction`` (+1 or -1, broadcastable to (M, N)) picks the
    one-sided derivatives where a joint's summed bend is zero (a kink of the tendon term), as for
    :meth:`selaxis.tendons.SpanModel.spans`. ``terms`` is ``grav.terms(theta)`` where the caller
    has it already."""
    m_rows, n = theta.shape
    flat = theta.reshape(-1)
    side = None if direction is None else np.broadcast_to(direction, theta.shape).reshape(-1)
    s, s1, s2 = prob.model.spans(flat, side)
    v_joints = prob._v(flat, s).reshape(m_rows, n)
    v, size = v_joints.sum(-1), np.abs(v_joints).sum(-1)
    g = prob._g(flat, s1).reshape(m_rows, n)
    H = prob._h(s2).reshape(m_rows, n)[..., None] * _identity(n)
    scale = (np.abs(prob.k * flat) + (prob.f * np.abs(s1)).sum(-1)).reshape(m_rows, n) + EPS
    if grav is None:
        return CoupledState(v, g, H, scale, size)
    terms = grav.terms(theta) if terms is None else terms
    assert terms.hessian is not None
    return CoupledState(
        v + terms.energy, g + terms.gradient, H + terms.hessian, scale + np.abs(terms.gradient),
        size + terms.size,
    )  # fmt: skip


def _free(
    theta: NDArray[np.float64],
    gradient: NDArray[np.float64],
    lower: NDArray[np.float64],
    upper: NDArray[np.float64],
    tol: float,
) -> NDArray[np.bool_]:
    """Joints not held at a bound by a gradient pushing outward."""
    at_lo = (theta <= lower + tol) & (gradient > 0.0)
    at_hi = (theta >= upper - tol) & (gradient < 0.0)
    return ~(at_lo | at_hi)


def _newton_direction(state: CoupledState, free: NDArray[np.bool_]) -> NDArray[np.float64]:
    """Newton step on the free joints; negative curvature flipped (a descent direction always)."""
    n = free.shape[-1]
    mask = free[..., :, None] & free[..., None, :]
    H = np.where(mask, state.hessian, _identity(n))
    lam, vec = np.linalg.eigh(H)
    floor = 1e-8 * np.abs(lam).max(-1, keepdims=True) + EPS
    lam = np.maximum(np.abs(lam), floor)
    g = np.where(free, state.gradient, 0.0)
    d = -(vec @ ((vec.swapaxes(-1, -2) @ g[..., None])[..., 0] / lam)[..., None])[..., 0]
    d = np.where(free, d, 0.0)
    big = np.abs(d).max(-1, keepdims=True)
    return d * np.minimum(1.0, _MAX_STEP / np.maximum(big, EPS))


def _kink_sides(
    prob: JointProblem, grav: GravityModel, th: NDArray[np.float64], on: NDArray[np.bool_]
) -> tuple[CoupledState, NDArray[np.bool_]]:
    """At angles ``th`` (M, N) with the joints ``on`` exactly on their kink (summed bend zero):
    the full energy's state with each such joint's one-sided derivatives toward the side it
    descends to (the steeper where both do), and which of them the kink holds (neither side
    descends: the slope to the left <= 0 <= the slope to the right)."""
    terms = grav.terms(th)
    g_l = coupled_state(prob, grav, th, -1.0, terms).gradient
    g_r = coupled_state(prob, grav, th, 1.0, terms).gradient
    held = on & (g_l <= 0.0) & (g_r >= 0.0)
    side = np.where(on & (g_l > 0.0) & (g_l > -g_r), -1.0, 1.0)
    return coupled_state(prob, grav, th, side, terms), held


def solve_coupled(
    prob: JointProblem, grav: GravityModel, tol: float = 1e-10, max_iter: int = 200, kind: str = "numpy"
) -> JointSolution:
    """Minimise the full energy over all joints at once, within the joint limits.

    Projected Newton from the reference (theta = 0): each iteration fixes the joints a bound
    holds (at the bound, gradient pushing outward) and those a kink of the tendon term holds
    (where the summed bend is zero: neither one-sided slope descends), takes a Newton step on the
    others (exact Hessian, one-sided toward the descent on a kink, negative curvature flipped, at
    most 0.25 rad), projects onto the limits, stops each joint at a kink it would cross (the
    energy is smooth between kinks), and halves the step until the energy decreases (Armijo).
    Converged when the step is below ``tol`` and the projected gradient vanishes to round-off
    and to what ``tol`` rad of the angles accounts for (twice ``tol`` times the joint's absolute
    row sum of the Hessian, as :func:`coupled_diagnosis` allows). Rows drop out as they converge.

    ``kind`` "compiled" runs the same iteration case by case in one compiled call
    (:mod:`selaxis._coupled_jit`: the same steps, round-off apart); any other kind runs it here,
    on NumPy over the batch.

    Returns a :class:`JointSolution` over the flat rows (M * N,) of ``prob``.
    """
    m_rows = grav.axes.shape[0]
    n = grav.element.n_segments
    if kind == "compiled":
        return _compiled_coupled(prob, grav, tol, max_iter)
    lower = prob.lower.reshape(m_rows, n)
    upper = prob.upper.reshape(m_rows, n)
    kinks = -prob.model.bend0[:, 0].reshape(m_rows, n)
    theta = np.zeros((m_rows, n))
    iterations = np.zeros(m_rows, dtype=np.int64)
    converged = np.zeros(m_rows, dtype=bool)
    rows = np.arange(m_rows)
    bound_tol = LIMIT_TOL
    sub_p, sub_g = prob, grav
    for it in range(1, max_iter + 1):
        th = theta[rows]
        lo, hi, kink = lower[rows], upper[rows], kinks[rows]
        on = th == kink
        if on.any():
            state, held = _kink_sides(sub_p, sub_g, th, on)
        else:
            state, held = coupled_state(sub_p, sub_g, th), on
        free = _free(th, state.gradient, lo, hi, bound_tol) & ~held
        d = _newton_direction(state, free)
        alpha = np.ones(rows.size)
        accepted = np.zeros(rows.size, dtype=bool)
        new = th.copy()
        for _ in range(40):
            trial = np.clip(th + alpha[:, None] * d, lo, hi)
            trial = np.where(~on & (np.sign(trial - kink) != np.sign(th - kink)), kink, trial)
            e_trial = _energy(sub_p, sub_g, trial)
            drop = (state.gradient * (trial - th)).sum(-1)
            # (round-off measured on the energies that cancel: the springs' and the weight's
            # nearly cancel in a strip that hangs folded, and so do the bodies' weight terms and
            # their components, and the sum's own size is then far below its noise)
            ok = e_trial <= state.energy + 1e-4 * drop + 64 * EPS * state.size
            take = ok & ~accepted
            new[take] = trial[take]
            accepted |= ok
            if accepted.all():
                break
            alpha = np.where(accepted, alpha, 0.5 * alpha)
        step = np.abs(new - th).max(-1)
        proj = np.where(free, state.gradient, 0.0)
        # Round-off of the torques, and what the angles' tolerance accounts for where the
        # curvature is steep (near a limit the chord's curvature reaches 1e9 N·mm/rad, and one
        # ulp of the angle moves the torque by more than round-off): the diagnosis' tolerance.
        slack = 1e-9 * state.scale + 2.0 * tol * state.reach
        small: NDArray[np.bool_] = np.all(np.abs(proj) <= slack, axis=-1)
        done = (step < tol) & small | (step == 0.0)
        theta[rows] = new
        iterations[rows] = it
        converged[rows[done]] = small[done]
        keep = ~done
        if not keep.any():
            rows = rows[:0]
            break
        rows = rows[keep]
        sub_p, sub_g = prob.take(case_rows(rows, n)), grav.take(rows)
    return JointSolution(theta.reshape(-1), np.repeat(iterations, n), np.repeat(converged, n))


def _compiled_coupled(prob: JointProblem, grav: GravityModel, tol: float, max_iter: int) -> JointSolution:
    """:func:`solve_coupled` by :func:`selaxis._coupled_jit.solve`."""
    from . import _coupled_jit
    from ._joint_jit import operands

    el = grav.element
    n = el.n_segments
    m_rows = grav.axes.shape[0]
    W, W2 = el.axis_hat_tables
    fz = None if grav.frozen is None else np.broadcast_to(grav.frozen.rotations, (m_rows, n, 3, 3))
    theta, iterations, converged = _coupled_jit.solve(
        grav.axes, fz, (W, W2, el.joint_points), grav._joint_axes, grav._mass_beyond, grav.mass,
        grav.centroid, grav.gravity, operands(prob),
        prob.lower.reshape(m_rows, n), prob.upper.reshape(m_rows, n), tol, max_iter, LIMIT_TOL, _MAX_STEP,
    )  # fmt: skip
    return JointSolution(theta.reshape(-1), np.repeat(iterations, n), np.repeat(converged, n))


def _energy(prob: JointProblem, grav: GravityModel | None, theta: NDArray[np.float64]) -> NDArray[np.float64]:
    """The full energy of each case (M,) at theta (M, N), without derivatives; the joints'
    alone when ``grav`` is None."""
    m_rows, n = theta.shape
    joints = prob.energy(theta.reshape(-1)).reshape(m_rows, n).sum(-1)
    return joints if grav is None else joints + grav.energy(theta)


def case_rows(rows: NDArray[np.intp], n: int) -> NDArray[np.intp]:
    """The flat joint rows (M' * N,) of cases ``rows`` (M',): case r holds rows r * N .. r * N + N - 1."""
    return (np.asarray(rows)[:, None] * n + np.arange(n)).reshape(-1)


def take_cases(
    prob: JointProblem, grav: GravityModel | None, rows: NDArray[np.intp], n: int
) -> tuple[JointProblem, GravityModel | None]:
    """The cases ``rows`` of the problem (their N joint rows each) and of the gravity model."""
    return prob.take(case_rows(rows, n)), None if grav is None else grav.take(rows)


def coupled_one_sided(
    prob: JointProblem, grav: GravityModel, theta_rows: NDArray[np.float64], one_sided: tuple
) -> tuple[tuple[NDArray[np.float64], ...], NDArray[np.float64]]:
    """The per-joint diagnostics of forward statics for the full energy, flat rows (M * N,): the
    tuple :func:`selaxis._joint.diagnose` takes, and each joint's reach.

    ``one_sided`` is ``prob.one_sided(theta_rows)`` (the separable part). Gravity's gradient is
    smooth, so it adds to both one-sided derivatives, and its size to the torques whose round-off
    the slopes carry. Curvature is no longer per joint: both curvature entries carry +1 on every
    joint of a case whose Hessian, reduced to the joints no bound or kink holds (a kink held as
    :func:`selaxis._joint.diagnose` holds it: both one-sided slopes pointing inward beyond their
    round-off), is positive definite, and -1 otherwise. The case's gravity energy is added on its
    first joint, so that the energies summed over joints are the full energy. The reach is the
    absolute sum of a joint's row of the Hessian, N·mm/rad, the most its torque changes when
    every joint moves by 1 rad: what the angles' tolerance multiplies in the residual a solution
    within it may keep.
    """
    g_l, g_r, _, _, energy, torque, curv = one_sided
    n = grav.element.n_segments
    theta = theta_rows.reshape(-1, n)
    terms = grav.terms(theta)  # once, for the slopes here and the Hessian of coupled_state
    G = terms.gradient.reshape(-1)
    torque = torque + np.abs(G)
    g_l, g_r = g_l + G, g_r + G
    state = coupled_state(prob, grav, theta, terms=terms)
    bound_tol = LIMIT_TOL
    free = _free(theta, state.gradient, prob.lower.reshape(-1, n), prob.upper.reshape(-1, n), bound_tol)
    free &= ~kink_holds(g_l, g_r, torque).reshape(-1, n)
    mask = free[..., :, None] & free[..., None, :]
    lam = np.linalg.eigvalsh(np.where(mask, state.hessian, _identity(n)))
    sign = np.where((lam > 0.0).all(-1), 1.0, -1.0)
    curvature = np.repeat(sign, n)
    energy = energy.reshape(-1, n).copy()
    energy[:, 0] += terms.energy
    return (g_l, g_r, curvature, curvature, energy.reshape(-1), torque, curv), state.reach.reshape(-1)


def coupled_diagnosis(
    prob: JointProblem, grav: GravityModel, theta_rows: NDArray[np.float64], tol: float
) -> JointDiagnosis:
    """The forward-statics diagnosis (:func:`selaxis._joint.diagnose`) of flat joint rows
    ``theta_rows`` (M * N,) under the full energy: gravity's torque on both one-sided slopes, the
    whole case's Hessian for the curvature and the tolerance (:func:`coupled_one_sided`)."""
    one_sided, reach = coupled_one_sided(prob, grav, theta_rows, prob.one_sided(theta_rows))
    return diagnose(prob, theta_rows, tol, one_sided, reach)


def gravity_torque(
    element: Element,
    axes: ArrayLike,
    theta: ArrayLike,
    gravity: ArrayLike,
    *,
    frozen: FrozenShape | None = None,
) -> NDArray[np.float64]:
    """Gravity's generalised torque ``dV_g/dtheta`` (N·mm), shape (..., N): the torque the
    tendons and springs must balance on top of their own at ``theta``.

    Parameters are those of :func:`gravity_energy`.
    """
    terms, batch = _public_terms(element, axes, theta, gravity, frozen)
    return terms.gradient.reshape(batch + (element.n_segments,))


def weight_as_rest(
    element: Element,
    ax: NDArray[np.int64],
    theta: NDArray[np.float64],
    gravity: NDArray[np.float64],
    frozen: FrozenShape | None,
    rest: NDArray[np.float64] | None,
) -> NDArray[np.float64]:
    """For inverse statics at fixed angles ``theta`` (..., N): the weight's torque ``G(theta)``
    enters the balance ``k (theta - rest) + G = P f`` exactly like a shift of the springs' rest
    angles, ``rest - G / k``; returned with the batch shape of ``theta``."""
    k = element.stiffness_table[np.arange(element.n_segments), ax]
    base = 0.0 if rest is None else rest
    return base - gravity_torque(element, ax, theta, gravity, frozen=frozen) / k


def weight_stable(
    element: Element,
    ax: NDArray[np.int64],
    theta: NDArray[np.float64],
    forces: NDArray[np.float64],
    gravity: NDArray[np.float64],
    frozen: FrozenShape | None,
    convex: ConvexModel,
    rest: NDArray[np.float64] | None,
    tol: float,
) -> NDArray[np.bool_]:
    """Whether ``forces`` (..., m) hold ``theta`` (..., N) at a (constrained) local minimum of the
    full energy with gravity, shape (...): the test of ``Equilibrium.stable`` with the weight."""
    from .statics import _problem

    n = element.n_segments
    p = _problem(element, ax, forces, frozen, convex, theta.shape[:-1], rest=rest)
    batch, prob = p.batch, p.joints
    grav = GravityModel.build(element, ax, gravity, p.frozen, batch)
    flat = np.broadcast_to(theta, batch + (n,)).reshape(-1)
    return np.asarray(coupled_diagnosis(prob, grav, flat, tol).stable.reshape(batch + (n,)).all(-1))
