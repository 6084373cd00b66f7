"""Self-contact: the bodies are slabs of the element's thickness and must not interpenetrate.

Each rigid body is its mid-plane polygon (:func:`selaxis.outlines.body_outlines`) extruded to
``z = +-thickness / 2`` in its own frame: a convex polyhedron. Two convex polyhedra are disjoint
or touching exactly when some axis separates them (the separating axis theorem): a face normal of
either, or the cross product of an edge of each. The **separation** of a pair is

.. math:: \\phi_{ab}(\\theta) = \\max_{\\mathbf n} \\big( \\min_{y \\in B} \\mathbf n \\cdot y -
          \\max_{x \\in A} \\mathbf n \\cdot x \\ , \\
          \\min_{x \\in A} \\mathbf n \\cdot x - \\max_{y \\in B} \\mathbf n \\cdot y \\big),

mm, over those unit axes: ``phi > 0`` apart (a lower bound of their distance), ``phi = 0``
touching, ``phi < 0`` interpenetrating (then ``-phi`` is the penetration depth). Pairs checked:
bodies that share no fold line (non-adjacent) and are apart in the flat strip (two diagonals that
meet at a corner join their outer bodies at a point: the silicone there deforms, it is not a
contact). Adjacent bodies are kept apart by the joint limits (the transverse fold).

When an equilibrium interpenetrates, :func:`constrained_equilibrium` finds the constrained one:
the minimum of the potential energy among contact-free shapes, bodies touching.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._arrays import EPS, as_float_array
from ._errors import InputError
from .geometry import Element, as_axes
from .kinematics import FrozenShape, _chain, _check_frozen, cases_shape

__all__ = ["body_separation", "contact_pairs", "CONTACT_TOL"]

#: Separation (mm, relative to the element's length) within which two bodies count as touching.
CONTACT_TOL = 1e-7
#: Joints this close to a limit (rad) after the constrained minimisation rest on it.
_SNAP = 1e-7
#: KKT residual, relative to the largest torque, accepted as a constrained equilibrium.
_KKT_RTOL = 1e-5


@dataclass(frozen=True)
class _Slabs:
    """Reference geometry of the bodies of one axis selection (each body's own frame)."""

    vertices: tuple[NDArray[np.float64], ...]  # (2k, 3) per body
    normals: tuple[NDArray[np.float64], ...]  # (k + 2, 3) face normals per body
    edges: tuple[NDArray[np.float64], ...]  # (k + 1, 3) edge directions per body
    pairs: tuple[tuple[int, int], ...]  # the pairs checked
    centre: NDArray[np.float64]  # (N + 1, 3) bounding-sphere centres
    radius: NDArray[np.float64]  # (N + 1,) bounding-sphere radii


def _slab(poly: NDArray[np.float64], half: float):
    k = len(poly)
    top = np.column_stack([poly, np.full(k, half)])
    bottom = np.column_stack([poly, np.full(k, -half)])
    d = np.roll(poly, -1, axis=0) - poly
    d3 = np.column_stack([d, np.zeros(k)])
    side = np.column_stack([d[:, 1], -d[:, 0], np.zeros(k)])
    side /= np.linalg.norm(side, axis=1, keepdims=True)
    normals = np.vstack([[0.0, 0.0, 1.0], side])  # the bottom normal is the top's, reversed
    edges = np.vstack([d3 / np.linalg.norm(d3, axis=1, keepdims=True), [0.0, 0.0, 1.0]])
    return np.vstack([top, bottom]), normals, edges


@lru_cache(maxsize=512)
def _slabs(element: Element, axes: tuple[int, ...]) -> _Slabs:
    from .outlines import body_outlines

    polys = body_outlines(element, np.array(axes))
    half = 0.5 * element.thickness
    parts = [_slab(p, half) for p in polys]
    verts = tuple(p[0] for p in parts)
    normals = tuple(p[1] for p in parts)
    edges = tuple(p[2] for p in parts)
    n = len(polys)
    candidates = [(a, b) for a in range(n) for b in range(a + 2, n)]
    eye = np.broadcast_to(np.eye(4), (1, n, 4, 4))
    centre = np.array([v.mean(axis=0) for v in verts])
    radius = np.array([np.linalg.norm(v - c, axis=1).max() for v, c in zip(verts, centre, strict=True)])
    flat = _Slabs(verts, normals, edges, tuple(candidates), centre, radius)
    gap = _separations(flat, eye)[0] if candidates else np.zeros(0)
    tol = 1e3 * EPS * (1.0 + element.length)
    pairs = tuple(p for p, g in zip(candidates, gap, strict=True) if g > tol)
    return _Slabs(verts, normals, edges, pairs, centre, radius)


def _place(T: NDArray[np.float64], p: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.einsum("mij,kj->mki", T[:, :3, :3], p) + T[:, None, :3, 3]


def _turn(T: NDArray[np.float64], d: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.einsum("mij,kj->mki", T[:, :3, :3], d)


def _axis_gaps(axes, va, vb):
    """Largest gap between the projections of two vertex sets over candidate axes (M, A, 3)."""
    pa = np.einsum("mak,mvk->mav", axes, va)
    pb = np.einsum("mak,mvk->mav", axes, vb)
    gap = np.maximum(pb.min(-1) - pa.max(-1), pa.min(-1) - pb.max(-1))
    return np.where(np.linalg.norm(axes, axis=-1) > 0.5, gap, -np.inf).max(-1)


def _separations(slabs: _Slabs, bodies: NDArray[np.float64]) -> NDArray[np.float64]:
    """phi of every checked pair for M cases of one axis selection: bodies (M, N + 1, 4, 4).

    The face normals are tried first; only where none separates (by more than the contact
    tolerance) are the edge-edge axes added. A separating face axis proves the pair apart, and
    the full set of axes gives the exact separation where it matters (touching or overlapping).
    """
    out = np.empty((bodies.shape[0], len(slabs.pairs)))
    for k, (a, b) in enumerate(slabs.pairs):
        Ta, Tb = bodies[:, a], bodies[:, b]
        va, vb = _place(Ta, slabs.vertices[a]), _place(Tb, slabs.vertices[b])
        faces = np.concatenate([_turn(Ta, slabs.normals[a]), _turn(Tb, slabs.normals[b])], axis=1)
        gap = _axis_gaps(faces, va, vb)
        close = np.flatnonzero(gap <= 1e-3)
        if close.size:
            ea, eb = _turn(Ta[close], slabs.edges[a]), _turn(Tb[close], slabs.edges[b])
            cross = np.cross(ea[:, :, None, :], eb[:, None, :, :]).reshape(close.size, -1, 3)
            norm = np.linalg.norm(cross, axis=-1, keepdims=True)
            cross = np.where(norm > 1e3 * EPS, cross / np.maximum(norm, EPS), 0.0)  # parallel: none
            gap[close] = np.maximum(gap[close], _axis_gaps(cross, va[close], vb[close]))
        out[:, k] = gap
    return out


def contact_pairs(element: Element, axes: ArrayLike) -> tuple[tuple[int, int], ...]:
    """The body pairs (a, b), a < b, checked for contact for one axis selection (N,)."""
    ax = as_axes(element, axes)
    if ax.ndim != 1:
        raise InputError(f"contact_pairs takes one axis selection, shape (N,), got shape {ax.shape}")
    return _slabs(element, tuple(int(a) for a in ax)).pairs


def _pair_matrix(element: Element, ax: NDArray[np.int64], bodies: NDArray[np.float64]):
    """Separation of every body pair as a (M, N + 1, N + 1) matrix (+inf where not checked)."""
    n_b = element.n_segments + 1
    out = np.full((ax.shape[0], n_b, n_b), np.inf)
    keys, inverse = np.unique(ax, axis=0, return_inverse=True)
    for g, key in enumerate(keys):
        rows = np.flatnonzero(inverse.reshape(-1) == g)
        slabs = _slabs(element, tuple(int(a) for a in key))
        if not slabs.pairs:
            continue
        # Bounding spheres first: only cases where some checked pair's spheres overlap go on to
        # the separating-axis test; the others are apart by at least the spheres' gap.
        T = bodies[rows]
        c = np.einsum("mbij,bj->mbi", T[..., :3, :3], slabs.centre) + T[..., :3, 3]
        a_idx, b_idx = np.array(slabs.pairs).T
        gap = np.linalg.norm(c[:, a_idx] - c[:, b_idx], axis=-1) - slabs.radius[a_idx] - slabs.radius[b_idx]
        near = (gap <= 0.0).any(-1)
        sep = gap.copy()
        if near.any():
            sep[near] = _separations(slabs, T[near])
        for k, (a, b) in enumerate(slabs.pairs):
            out[rows, a, b] = out[rows, b, a] = sep[:, k]
    return out


def body_separation(
    element: Element, axes: ArrayLike, theta: ArrayLike, *, frozen: FrozenShape | None = None
) -> NDArray[np.float64]:
    """Separation phi (mm) of every pair of bodies, shape (..., N + 1, N + 1), symmetric.

    ``+inf`` for pairs not checked (the same body, adjacent bodies, bodies joined at a corner in
    the flat strip). Positive: apart; zero: touching; negative: interpenetrating.

    Parameters
    ----------
    element : Element
    axes : array_like of int, shape (..., N)
    theta : array_like, shape (..., N)
        Joint angles, rad.
    frozen : FrozenShape, optional
    """
    ax = as_axes(element, axes)
    th = as_float_array(theta, "theta", element.n_segments, "rad")
    fz = _check_frozen(element, frozen)
    batch = cases_shape(ax.shape[:-1], th.shape[:-1], frozen=fz)
    n = element.n_segments
    ax_f = np.broadcast_to(ax, batch + (n,)).reshape(-1, n)
    th_f = np.broadcast_to(th, batch + (n,)).reshape(-1, n)
    fz_f = None if fz is None else fz.flattened(batch)
    return separations_flat(element, ax_f, th_f, fz_f).reshape(batch + (n + 1, n + 1))


def separations_flat(element, ax_f, th_f, fz_f) -> NDArray[np.float64]:
    """:func:`body_separation` for flat validated rows (M, N)."""
    bodies, _ = _chain(element, ax_f, th_f, fz_f, keep_bodies=True)
    assert bodies is not None
    return _pair_matrix(element, ax_f, bodies)


# -- the constrained equilibrium ---------------------------------------------------------------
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
    energy: Callable[[int, NDArray[np.float64]], tuple[float, NDArray[np.float64]]],
    tol: float,
) -> ContactSolution:
    """Minimise the energy of each case among contact-free shapes (SLSQP, one case at a time).

    ``theta0`` (R, N) are the unconstrained equilibria, which interpenetrate; ``energy(r, theta)``
    returns case r's energy and gradient. Each case starts from the contact-free shape nearest
    along the way from the reference to ``theta0`` (``s * theta0``, the largest s in [0, 1]
    found by bisection), the shape reached first under a slowly applied load, and is minimised
    with ``phi_ab >= 0`` for every checked pair and the joint limits as bounds.
    """
    from scipy.optimize import minimize

    n = element.n_segments
    rows = theta0.shape[0]
    theta = np.empty_like(theta0)
    converged = np.zeros(rows, dtype=bool)
    iterations = np.zeros(rows, dtype=np.int64)
    residual = np.zeros(rows)
    for r in range(rows):
        fz = None if frozen is None else frozen.take(np.array([r]))
        slabs = _slabs(element, tuple(int(a) for a in ax[r]))

        def phi(t, fz=fz, slabs=slabs, r=r):
            bodies, _ = _chain(element, ax[r][None], t[None], fz, keep_bodies=True)
            return _separations(slabs, bodies)[0]

        lo_s, hi_s = 0.0, 1.0
        for _ in range(50):
            mid = 0.5 * (lo_s + hi_s)
            lo_s, hi_s = (mid, hi_s) if phi(mid * theta0[r]).min() >= 0.0 else (lo_s, mid)
        start = lo_s * theta0[r]
        res = minimize(
            lambda t, r=r: energy(r, t),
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
        x = _restore(x, phi, lower[r], upper[r])
        theta[r] = x
        iterations[r] = res.nit
        gap = phi(theta[r]).min()
        residual[r] = _kkt_residual(theta[r], phi, lambda t, r=r: energy(r, t)[1], lower[r], upper[r], n)
        scale = np.abs(energy(r, theta[r])[1]).max() + 1.0
        converged[r] = gap >= 0.0 and residual[r] <= _KKT_RTOL * scale
        _ = tol
    return ContactSolution(theta, converged, iterations, residual)


def _restore(x, phi, lower, upper, steps: int = 8):
    """Remove a remaining hair of overlap: Gauss-Newton steps on the most negative separation,
    moving only the joints no limit holds (the minimum-norm correction)."""
    n = x.size
    free = (upper - x > _SNAP) & (x - lower > _SNAP)
    for _ in range(steps):
        p = phi(x)
        k = int(np.argmin(p))
        if p[k] >= 0.0 or not free.any():
            break
        grad = np.zeros(n)
        for i in np.flatnonzero(free):
            e = np.zeros(n)
            e[i] = 1e-7
            grad[i] = (phi(x + e)[k] - phi(x - e)[k]) / 2e-7
        if not np.any(grad):
            break
        # Aim a little past zero so that round-off leaves the pair touching, not overlapping.
        x = np.clip(x + (1e-12 - p[k]) * grad / (grad @ grad) * 1.01, lower, upper)
    return x


def _kkt_residual(theta, phi, gradient, lower, upper, n) -> float:
    """Largest part of dV/dtheta that the touching pairs and the limits cannot carry, N·mm.

    At a constrained minimum ``dV/dtheta = sum_k lambda_k dphi_k/dtheta + (limit reactions)`` with
    every lambda_k >= 0; the multipliers are fitted by non-negative least squares.
    """
    from scipy.optimize import nnls

    g = gradient(theta)
    h = 1e-7
    p0 = phi(theta)
    active = np.flatnonzero(p0 <= 1e-5)
    cols = []
    for k in active:
        col = np.empty(n)
        for i in range(n):
            e = np.zeros(n)
            e[i] = h
            col[i] = (phi(theta + e)[k] - phi(theta - e)[k]) / (2 * h)
        cols.append(col)
    lim = _SNAP
    for i in range(n):
        e = np.zeros(n)
        if theta[i] >= upper[i] - lim:
            e[i] = -1.0  # the limit pushes down: a reaction along -e_i
            cols.append(e)
        if theta[i] <= lower[i] + lim:
            e = np.zeros(n)
            e[i] = 1.0
            cols.append(e)
    if not cols:
        return float(np.abs(g).max())
    A = np.column_stack(cols)
    lam, _ = nnls(A, g)
    return float(np.abs(g - A @ lam).max())


@dataclass(frozen=True)
class ContactResult:
    """Forward statics after the contact check, flat over the M cases of a batch."""

    theta: NDArray[np.float64]  # (M, N)
    touching: NDArray[np.bool_]  # (M, N + 1, N + 1)
    rows: NDArray[np.intp]  # cases re-solved with contact
    solution: ContactSolution | None


def resolve_contact(element, ax_f, theta_f, fz_f, lower, upper, energy, tol) -> ContactResult:
    """Check every case of a batch for interpenetration; re-solve those that do with contact.

    ``ax_f``, ``theta_f``, ``lower``, ``upper`` are (M, N), ``fz_f`` the flattened frozen
    reference (or None); ``energy(rows)`` returns a callback ``(r, theta) -> (V, dV/dtheta)`` for
    the cases ``rows``.
    """
    sep = separations_flat(element, ax_f, theta_f, fz_f)
    limit = CONTACT_TOL * element.length
    bad = np.flatnonzero((sep < -limit).any(axis=(-2, -1)))
    theta = theta_f.copy()
    solution = None
    if bad.size:
        fz_bad = None if fz_f is None else fz_f.take(bad)
        solution = constrained_equilibrium(
            element, ax_f[bad], theta_f[bad], lower[bad], upper[bad], fz_bad, energy(bad), tol
        )
        theta[bad] = solution.theta
        sep[bad] = separations_flat(element, ax_f[bad], theta[bad], fz_bad)
    return ContactResult(theta, np.abs(sep) <= 1e3 * limit, bad, solution)


@dataclass(frozen=True)
class StaticsContact:
    """The contact step of forward statics over flat joint rows (M * N,)."""

    theta: NDArray[np.float64]  # (M * N,)
    converged: NDArray[np.bool_]  # (M * N,)
    iterations: NDArray[np.int64]  # (M * N,)
    touching: NDArray[np.bool_]  # (M, N + 1, N + 1)
    rows: NDArray[np.intp]  # cases re-solved
    residual: NDArray[np.float64]  # (len(rows),) KKT residual of those cases

    def override(self, residual, stable_joint, n):
        """Residual and stability per joint row: the re-solved cases get their KKT residual and
        count as stable when the constrained minimisation converged."""
        if not self.rows.size:
            return residual, stable_joint
        residual = residual.reshape(-1, n).copy()
        stable_joint = stable_joint.reshape(-1, n).copy()
        residual[self.rows] = self.residual[:, None]
        stable_joint[self.rows] = self.converged.reshape(-1, n)[self.rows]
        return residual.reshape(-1), stable_joint.reshape(-1)


def statics_contact(element, ax, batch, sol, fz, prob, grav, tol) -> StaticsContact:
    """Check the solved rows ``sol`` for interpenetration and re-solve the cases that do."""
    n = element.n_segments
    ax_f = np.broadcast_to(ax, batch + (n,)).reshape(-1, n)
    fz_f = None if fz is None else fz.flattened(batch)
    lower, upper = prob.lower.reshape(-1, n), prob.upper.reshape(-1, n)

    def energy(rows):
        from .gravity import GravityModel, coupled_state

        def case(r, t):
            idx = rows[r] * n + np.arange(n)
            sub = prob.take(idx)
            if grav is None:
                return float(sub.energy(t).sum()), sub.gradient(t)
            g = GravityModel(
                element,
                grav.axes[rows[r]][None],
                grav.mass[rows[r]][None],
                grav.centroid[rows[r]][None],
                grav.gravity[rows[r]][None],
                None if grav.frozen is None else grav.frozen.take(np.array([rows[r]])),
            )
            state = coupled_state(sub, g, t[None])
            return float(state.energy[0]), state.gradient[0]

        return case

    found = resolve_contact(element, ax_f, sol.theta.reshape(-1, n), fz_f, lower, upper, energy, tol)
    converged = sol.converged.copy()
    iterations = sol.iterations.copy()
    residual = np.zeros(0)
    if found.solution is not None:
        rows = found.rows
        conv = converged.reshape(-1, n)
        conv[rows] = found.solution.converged[:, None]
        its = iterations.reshape(-1, n)
        its[rows] = its[rows] + found.solution.iterations[:, None]
        residual = found.solution.residual
    return StaticsContact(
        found.theta.reshape(-1), converged, iterations, found.touching, found.rows, residual
    )
