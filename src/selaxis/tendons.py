"""Tendon lengths, the coupling matrix and the joint limits that follow from them (the paper's
eqs. 4-11; docs/model.md, "Tendon spans, coupling matrix and limits").

A tendon is fixed at one point on every body, so its span across joint i joins a point on body i-1
to a point on body i and depends on theta_i alone. Which way it runs depends on the side of the bend:

* **concave side** (the joint bends toward the tendon's face: the bend and the tendon's z have the
  same sign): the tendon is taut and takes the straight chord ``||p_i - p_{i-1}||`` (the paper's
  eq. 4 with its misprint corrected: the Euclidean norm of the difference of the two points);
* **convex side**: ``convex="wrap"`` (default) is the geodesic of the tendon's face, which wraps
  the fold as a cylinder of radius |z| about the fold line. Unrolled the face is a plane and the
  span a straight line,

  .. math:: s = \\sqrt{(p_A + p_B + |z|\\,|\\beta|)^2 + q^2},

  with ``p_A``, ``p_B`` the in-plane distances of the span's fixation points from the fold line,
  ``q`` their separation along it and ``beta`` the bend: a helix over the fold. On a transverse
  fold (q = 0) it is the paper's arc; its small-angle moment arm is ``|z| sin(gamma)``, gamma the
  angle between the tendon and the fold line, the same as the concave chord's, so V has no kink
  at the flat strip. ``convex="arc"`` is the paper's eqs. 6-7, span = flat span + |z| |bend|,
  which treats every fold as if the tendon crossed it at right angles; ``convex="chord"`` takes
  the straight chord there too (MuJoCo's spatial tendon without a wrapping object), which passes
  through the fold line once ``|bend| > atan(|z| / p_A) + atan(|z| / p_B)`` (28 degrees on the
  default transverse fold, 39 on a diagonal): :meth:`SpanModel.through_fold` flags it.

At a bend of exactly zero, P uses the one-sided derivative in the direction the tendon pulls
(its concave side), so that the paper's fixed-point iteration can start from the flat strip.

The chord has a closed form. With ``v = p_i - q_i`` (carried by the frozen rotation ``F_i``, see
:mod:`selaxis.kinematics`), ``w = p_{i-1} - q_i`` and Rodrigues' formula about the unit axis u,

.. math:: d^2(\\theta) = \\|R(u, \\theta) v - w\\|^2 = A + B\\cos\\theta + C\\sin\\theta
          = d_{min}^2 + 2\\rho\\cos^2\\frac{\\theta - \\delta}{2},

``A = |v|^2 + |w|^2 - 2 (u.v)(u.w)``, ``B = -2 (w.v - (u.v)(u.w))``, ``C = -2 w.(u x v)``,
``rho = hypot(B, C)``, ``delta = atan2(C, B)``. The chord is shortest at ``theta = delta + pi``:
for a transverse fold it reaches zero there (the faces meet, ``pi - 2 atan(a / s)``); across a
diagonal it only reaches a minimum (about 141 degrees for the default element), beyond which the
tendon would have to lengthen. These are the joint limits (:func:`joint_limits`).

The coupling matrix is ``P = -(dL/dtheta)^T`` (the paper's eq. 11 with h = const - L), so a
tension in tendon 1 (upper, z > 0) gives positive torques. Its entries are the exact derivatives
of the closed form above, which equal ``(p_i - p_{i-1}) . (xi_i'^ p_i) / d`` computed from the
twist carried to the current configuration.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._arrays import EPS, as_float_array, cross3, frozen
from ._errors import InputError
from ._geometry_cache import geometry_cache, kept
from .geometry import Element, as_axes
from .kinematics import FrozenShape, _check_frozen, cases_shape

__all__ = ["tendon_lengths", "coupling_matrix", "joint_limits", "ConvexModel", "CONVEX_MODELS"]

ConvexModel = Literal["wrap", "arc", "chord"]

#: The convex-side span models, the default first.
CONVEX_MODELS: tuple[str, ...] = ("wrap", "arc", "chord")


def _check_convex(convex: str) -> str:
    if convex not in CONVEX_MODELS:
        raise InputError(f"convex must be one of {', '.join(map(repr, CONVEX_MODELS))}, got {convex!r}")
    return convex


@dataclass(frozen=True)
class SpanModel:
    """Per-joint, per-tendon constants of the span model, shapes (..., N, m) unless noted.

    Internal: built by :func:`span_model` for an element, an axis selection and a reference.
    """

    d2min: NDArray[np.float64]  # squared shortest chord
    rho: NDArray[np.float64]
    delta: NDArray[np.float64]
    chord_flat: NDArray[np.float64]  # chord where the summed bend is zero (continuity of the arc)
    wrap_p: NDArray[np.float64]  # unrolled span across the fold, p_A + p_B, at zero bend
    wrap_q: NDArray[np.float64]  # separation of the fixation points along the fold line
    cross: NDArray[np.float64]  # bend beyond which the convex chord passes through the fold line
    bend0: NDArray[np.float64]  # (..., N, 1): frozen bend; the summed bend is bend0 + theta
    z: NDArray[np.float64]  # (m,)
    convex: str
    #: The fields of shape (..., N, m), one value per joint and tendon.
    PER_TENDON = ("d2min", "rho", "delta", "chord_flat", "wrap_p", "wrap_q", "cross")
    # Constants of the inner loop, derived in __post_init__.
    _two_rho: NDArray[np.float64] = field(init=False, repr=False, compare=False)
    _tiny: NDArray[np.float64] = field(init=False, repr=False, compare=False)
    _fold_ratio: NDArray[np.float64] = field(init=False, repr=False, compare=False)

    # -- chord and its derivatives -------------------------------------------------------
    def __post_init__(self) -> None:
        object.__setattr__(self, "_two_rho", 2.0 * self.rho)
        object.__setattr__(self, "_tiny", np.sqrt(EPS) * np.sqrt(self.rho + self.d2min + EPS))
        object.__setattr__(self, "_fold_ratio", 1.0 / np.sqrt(2.0 * self.rho + EPS))

    def chord(self, theta: NDArray[np.float64], order: int = 2) -> tuple[NDArray[np.float64], ...]:
        """Chord and its derivatives up to ``order`` (1 or 2) at ``theta`` (..., N, 1)."""
        half = 0.5 * (theta - self.delta)
        c, s = np.cos(half), np.sin(half)
        d = np.sqrt(self.d2min + self._two_rho * c * c)
        # At the fold of a transverse joint d -> 0 while d' stays finite; the ratio c / d tends to
        # 1 / sqrt(2 rho) from the physical side, which is what the guarded branch uses.
        safe = d > self._tiny
        with np.errstate(divide="ignore", invalid="ignore"):
            c_over_d = np.where(safe, c / d, self._fold_ratio)
        d1 = -self.rho * s * c_over_d
        if order < 2:
            return d, d1
        d2 = -(0.5 * self.rho * (c * c - s * s) + d1 * d1) / np.maximum(d, self._tiny)
        return d, d1, d2

    def _sides(
        self, theta: NDArray[np.float64], direction: NDArray[np.float64] | float | None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
        """theta (..., N, 1), the summed bend, its side (sign; at zero toward ``direction``, by
        default each tendon's pulling side) and whether each span is on its concave side."""
        th = theta[..., None]
        bend = self.bend0 + th
        zsign = np.sign(self.z)
        side = np.sign(bend)
        flat = side == 0.0
        if flat.any():
            default = zsign if direction is None else np.asarray(direction, dtype=float)[..., None]
            side = np.where(flat, default, side)
        return th, bend, side, side == zsign

    def spans(
        self, theta: NDArray[np.float64], direction: NDArray[np.float64] | float | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Span, dspan/dtheta, d2span/dtheta2, each (..., N, m), at ``theta`` (..., N).

        ``direction`` (+1 or -1, broadcastable to (..., N)) picks the one-sided derivative where the
        summed bend is exactly zero; by default each tendon's own pulling direction is used.
        """
        th, bend, side, concave = self._sides(theta, direction)
        d, d1, d2 = self.chord(th)
        if self.convex == "chord":
            return d, d1, d2
        absz = np.abs(self.z)
        if self.convex == "wrap":
            # s = sqrt(X^2 + q^2), X = p + |z| |beta|: s' = side |z| X / s, s'' = z^2 q^2 / s^3.
            x = self.wrap_p + absz * np.abs(bend)
            wrap = np.hypot(x, self.wrap_q)
            safe = np.maximum(wrap, self._tiny)
            return (
                np.where(concave, d, wrap),
                np.where(concave, d1, side * absz * x / safe),
                np.where(concave, d2, (absz * self.wrap_q) ** 2 / safe**3),
            )
        arc = self.chord_flat + absz * np.abs(bend)
        return (
            np.where(concave, d, arc),
            np.where(concave, d1, side * absz),
            np.where(concave, d2, 0.0),
        )

    def slopes(
        self, theta: NDArray[np.float64], direction: NDArray[np.float64] | float | None = None
    ) -> NDArray[np.float64]:
        """dspan/dtheta alone (the inner loop of the solver), (..., N, m)."""
        th, bend, side, concave = self._sides(theta, direction)
        _, d1 = self.chord(th, order=1)
        if self.convex == "chord":
            return d1
        absz = np.abs(self.z)
        if self.convex == "wrap":
            x = self.wrap_p + absz * np.abs(bend)
            return np.where(concave, d1, side * absz * x / np.maximum(np.hypot(x, self.wrap_q), self._tiny))
        return np.where(concave, d1, side * absz)

    def through_fold(self, theta: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Whether each span is a straight chord on the convex side that passes through the fold
        line, (..., N, m), at ``theta`` (..., N); False on the concave side and for the models
        that wrap the fold ("wrap", "arc")."""
        if self.convex != "chord":  # (no span to test: all False, of the shape below)
            th = theta[..., None]
            shape = np.broadcast_shapes(th.shape, self.bend0.shape, self.z.shape, np.shape(self.cross))
            return np.zeros(shape, dtype=bool)
        _, bend, _, concave = self._sides(theta, None)
        return ~concave & (np.abs(bend) > self.cross)

    def limits(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Lower and upper joint limits, rad, each (..., N), measured from the current reference.

        The upper limit is the nearest angle above the flat point at which the chord of an upper
        tendon (z > 0) is shortest; the lower limit likewise for the lower tendons. A side with no
        tendon is limited to a half turn.
        """
        flat = -self.bend0  # (..., N, 1)
        tmin = self.delta + np.pi
        two_pi = 2.0 * np.pi
        up = flat + np.mod(tmin - flat, two_pi)
        down = flat - np.mod(flat - tmin, two_pi)
        up = np.where(self.z > 0, up, np.inf)
        down = np.where(self.z < 0, down, -np.inf)
        hi = np.minimum(np.min(up, axis=-1), flat[..., 0] + np.pi)
        lo = np.maximum(np.max(down, axis=-1), flat[..., 0] - np.pi)
        return lo, hi


def _span_constants(
    u: NDArray[np.float64],
    v: NDArray[np.float64],
    w: NDArray[np.float64],
    bend0: NDArray[np.float64],
    z: NDArray[np.float64],
    convex: str,
    v_flat: NDArray[np.float64] | None = None,
    fixed: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]] | None = None,
) -> SpanModel:
    """The closed-form chord constants of the module docstring, broadcast over leading axes.

    ``v`` may carry a frozen rotation; ``v_flat`` is then its flat-reference value (the
    fold-crossing angle of the chord is measured from the flat strip). ``fixed``: the terms of
    :func:`_fixed_terms`, given where they were made once for the element."""
    uw, ww, cross = _fixed_terms(u, w, v if v_flat is None else v_flat, z) if fixed is None else fixed
    uv = (u * v).sum(-1)
    A = (v * v).sum(-1) + ww - 2.0 * uv * uw
    B = -2.0 * ((w * v).sum(-1) - uv * uw)
    C = -2.0 * (w * cross3(u, v)).sum(-1)
    rho = np.hypot(B, C)
    flat = -bend0
    # The chord's longest point delta is taken within half a turn of the flat strip, so that the
    # physical range (between the chord minima delta -/+ pi around it) has |theta - delta| < pi:
    # then the guarded derivative at a fold (SpanModel.chord) has the physical side's sign even
    # when a frozen reference sits exactly on the fold, where atan2 alone would pick +-pi by
    # round-off.
    delta = flat + np.mod(np.arctan2(C, B) - flat + np.pi, 2.0 * np.pi) - np.pi
    # d^2 >= 0 always; round-off can leave A - rho at -1e-14 for a transverse fold.
    d2min = np.maximum(A - rho, 0.0)
    d2min = np.where(d2min < 1e2 * EPS * A, 0.0, d2min)
    chord_flat = np.sqrt(np.maximum(A + B * np.cos(flat) + C * np.sin(flat), 0.0))
    # Geodesic wrap: the separation along the fold line is invariant under rotation about it; the
    # rest of the flat span is the unrolled distance across it (p_A + p_B in the flat reference).
    wrap_q = np.abs(uv - uw)
    wrap_p = np.sqrt(np.maximum(chord_flat**2 - wrap_q**2, 0.0))
    return SpanModel(d2min, rho, delta, chord_flat, wrap_p, wrap_q, cross, bend0, z, convex)


def _fixed_terms(
    u: NDArray[np.float64], w: NDArray[np.float64], v_flat: NDArray[np.float64], z: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The terms of :func:`_span_constants` that a frozen rotation does not change: ``u . w``,
    ``w . w`` and the bend ``cross`` past which the convex chord passes through the fold line."""
    uw = (u * w).sum(-1)
    ww = (w * w).sum(-1)
    # In-plane distances from the fold line (its normal in the mid-plane is u x e_z); the convex
    # chord passes through the fold line past atan(|z| / p_A) + atan(|z| / p_B).
    normal = cross3(u, np.array([0.0, 0.0, 1.0]))
    p_a, p_b = np.abs((normal * w).sum(-1)), np.abs((normal * v_flat).sum(-1))
    absz = np.abs(z)
    cross = np.arctan2(absz, p_a) + np.arctan2(absz, p_b)
    return uw, ww, cross


@geometry_cache(maxsize=64)
def _axis_terms(
    element: Element,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """:func:`_fixed_terms` of every (segment, axis index, tendon), ``u . w`` and ``cross``
    (N, C+1, m) and ``w . w`` (N, m), read-only, per geometry: every frozen reference's span model
    gathers its axes' rows (the same operations on the same values, so the same bits, as
    computing them for the selection), and elements that differ in stiffness alone (an
    uncertainty's samples) share them."""
    u = np.nan_to_num(element.axis_table)[:, :, None, :]  # (N, C+1, 1, 3); missing: never selected
    v_flat, w = _segment_vectors(element)
    uw, ww, cross = _fixed_terms(u, w[:, None], v_flat[:, None], element.tendon_z)
    return frozen(uw), frozen(ww[:, 0]), frozen(cross)


def _segment_vectors(element: Element) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Fixation points relative to the joint centres: v on body i, w on body i-1, (N, m, 3)
    (read-only; made once per element and kept with it, as its cached tables are: every new
    frozen reference's span model takes them)."""

    def make() -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        pts = element.fixation_points  # (m, N + 1, 3)
        q = element.joint_points[:, None, :]  # (N, 1, 3)
        v, w = np.swapaxes(pts[:, 1:, :], 0, 1) - q, np.swapaxes(pts[:, :-1, :], 0, 1) - q
        return frozen(v), frozen(w)

    return kept(element, "_segment_vectors", None, make)


@dataclass(frozen=True)
class _ReferenceTable:
    """Span constants of every (segment, axis index, tendon) in the flat reference, (N, C+1, m),
    and whether each tendon's span slope is convex going downhill to each side of the flat strip,
    (2, N, C+1, m) (side +1 first)."""

    model: SpanModel
    slope_convex: NDArray[np.bool_]
    lower: NDArray[np.float64]
    upper: NDArray[np.float64]


#: Span rows checked for convexity at a time: bounds the grid's memory (2048 points x m tendons
#: x 8 bytes x a few temporaries per row, about 20 MB per chunk for two tendons).
_CONVEX_CHUNK = 128


def _slope_convex_sides(
    model: SpanModel, lo: NDArray[np.float64], hi: NDArray[np.float64]
) -> NDArray[np.bool_]:
    """Whether each tendon's span slope is convex going downhill to each side of the flat strip,
    (2, N, C+1, m), on a grid of 2048 points per side.

    The answer depends only on a row's constants (and its limits, which follow from them), so it
    is computed once per distinct row (a uniform element has one per axis candidate, whatever
    its length) and in chunks of rows: memory stays bounded and the time is that of the distinct
    segments, not O(N) grids of 2048 points.
    """
    shape = lo.shape  # (N, C+1)
    cols = [getattr(model, f).reshape(-1, model.z.shape[-1]) for f in SpanModel.PER_TENDON]
    keys = np.concatenate(cols + [lo.reshape(-1, 1), hi.reshape(-1, 1)], axis=1)
    uniq, inverse = np.unique(keys, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    u_lo, u_hi = uniq[:, -2], uniq[:, -1]
    per = {
        f: uniq[:, i * cols[0].shape[1] : (i + 1) * cols[0].shape[1]]
        for i, f in enumerate(SpanModel.PER_TENDON)
    }
    t = np.linspace(0.0, 1.0, 2049)[1:]
    out = np.empty((2, len(uniq), model.z.shape[-1]), dtype=bool)
    for c in range(0, len(uniq), _CONVEX_CHUNK):
        sl = slice(c, c + _CONVEX_CHUNK)
        grid = replace(
            model,
            **{f: per[f][sl, None, :] for f in SpanModel.PER_TENDON},  # type: ignore[arg-type]
            bend0=np.zeros((len(u_lo[sl]), 1, 1)),
        )
        for k, (side, bound) in enumerate(((1.0, u_hi[sl]), (-1.0, u_lo[sl]))):
            theta = bound[:, None] * t  # (U, T)
            slope = grid.slopes(theta, side)  # (U, T, m)
            # Going downhill to the side `side`, the directional derivative is side * g(side * tau):
            # it is convex in tau where side * s' is convex in theta (second differences >= 0).
            second = slope[:, 2:, :] - 2 * slope[:, 1:-1, :] + slope[:, :-2, :]
            scale = np.abs(slope).max(axis=-2, keepdims=True) + 1.0
            out[k, sl] = np.all(side * second >= -1e-9 * scale, axis=-2)
    return out[:, inverse].reshape((2,) + shape + (model.z.shape[-1],))


@geometry_cache(maxsize=64)
def _reference_table(element: Element, convex: str) -> _ReferenceTable:
    n = element.n_segments
    table = np.nan_to_num(element.axis_table)  # missing candidates are never selected
    u = table[:, :, None, :]  # (N, C+1, 1, 3)
    v, w = _segment_vectors(element)
    model = _span_constants(u, v[:, None], w[:, None], np.zeros((n, 1, 1)), element.tendon_z, convex)
    # dV/dtheta = k theta + sum_j f_j s_j' is convex on a side of the reference for every f >= 0
    # when each pulled s_j' is; then its first up-crossing there is its only one (see _joint).
    lo, hi = model.limits()
    convex_sides = _slope_convex_sides(model, lo, hi)
    # Cached per equal element: nothing may write into it (read-only, like the element's tables).
    for value in vars(model).values():
        if isinstance(value, np.ndarray):
            value.setflags(write=False)
    for a in (convex_sides, lo, hi):
        a.setflags(write=False)
    return _ReferenceTable(model, convex_sides, lo, hi)


def span_model(
    element: Element,
    axes: NDArray[np.int64],
    frozen: FrozenShape | None = None,
    convex: str = "wrap",
) -> SpanModel:
    """Constants of the span model for validated ``axes`` (..., N) and an optional frozen reference."""
    n = element.n_segments
    if frozen is None:
        # Flat reference: the constants depend on (segment, axis) only; gather them.
        ref = _reference_table(element, convex).model
        idx = (np.arange(n), axes)
        return replace(ref, **{f: getattr(ref, f)[idx] for f in SpanModel.PER_TENDON}, bend0=np.zeros((n, 1)))
    idx = (np.arange(n), axes)
    u = element.axis_table[idx][..., :, None, :]  # (..., N, 1, 3)
    v_flat, w = _segment_vectors(element)
    v = (frozen.rotations[..., :, None, :, :] @ v_flat[..., None])[..., 0]
    uw, ww, cross = _axis_terms(element)
    fixed = (uw[idx], ww, cross[idx])
    return _span_constants(u, v, w, frozen.bend[..., None], element.tendon_z, convex, v_flat, fixed)


def slope_convex(
    element: Element, axes: NDArray[np.int64], forces: NDArray[np.float64], convex: str = "wrap"
) -> NDArray[np.bool_]:
    """Whether each selected joint's dV/dtheta is convex going downhill from the flat strip to
    every side it can go under ``forces`` (..., m), shape (..., N); checked once per element on a
    fine grid.

    From the flat strip a joint can only go downhill toward a side some pulled tendon is concave
    on (every span lengthens at first on its convex side), so only the pulled tendons' slopes on
    those sides matter: one pulled tendon needs its concave-side chord alone to be convex.
    """
    ok = _reference_table(element, convex).slope_convex[:, np.arange(element.n_segments), axes]
    pulled = (np.asarray(forces) > 0.0)[..., None, :]  # (..., 1, m)
    result = np.ones(np.broadcast_shapes(ok.shape[1:-1], pulled.shape[:-1]), dtype=bool)
    for k, sign in enumerate((1.0, -1.0)):
        toward = pulled & (np.sign(element.tendon_z) == sign)  # pulled tendons concave on this side
        reachable = toward.any(-1)
        result &= ~reachable | np.all(ok[k] | ~pulled, axis=-1)
    return result


def _prepare(
    element: Element, axes: ArrayLike, theta: ArrayLike, frozen: FrozenShape | None, convex: str
) -> tuple[SpanModel, NDArray[np.float64]]:
    """Validated inputs of the public span functions: the span model and theta (..., N)."""
    ax = as_axes(element, axes)
    th = as_float_array(theta, "theta", element.n_segments, "rad")
    fz = _check_frozen(element, frozen)
    _check_convex(convex)
    batch = cases_shape(ax.shape[:-1], th.shape[:-1], frozen=fz)
    model = span_model(element, ax, fz, convex)
    return model, np.broadcast_to(th, batch + (element.n_segments,))


def tendon_lengths(
    element: Element,
    axes: ArrayLike,
    theta: ArrayLike,
    *,
    frozen: FrozenShape | None = None,
    convex: ConvexModel = "wrap",
) -> NDArray[np.float64]:
    """Tendon lengths L_j(theta), the sum of their spans across every joint (the paper's
    "extension functions", eqs. 4-7 with eq. 4's misprint corrected).

    .. math:: L_j(\\theta) = \\sum_i s_{ij}(\\theta_i), \\quad s_{ij} = \\begin{cases}
              \\|p_{ij}(\\theta_i) - p_{i-1,j}\\| & \\text{concave side} \\\\
              \\sqrt{(p_{ij} + |z_j|\\,|\\theta_i|)^2 + q_{ij}^2} & \\text{convex side (wrap)} \\\\
              s^0_{ij} + |z_j|\\,|\\theta_i| & \\text{convex side (arc)} \\end{cases}

    Parameters
    ----------
    element : Element
    axes : array_like of int, shape (..., N)
    theta : array_like, shape (..., N)
        Joint angles, rad (positive: upper face concave).
    frozen : FrozenShape, optional
        Frozen reference (successive melting); ``theta`` is measured from it.
    convex : {"wrap", "arc", "chord"}
        Model of a span on the convex side of its bend: the geodesic wrap (default), the paper's
        arc, or the straight chord.

    Returns
    -------
    ndarray, shape (..., m)
        Lengths, mm.
    """
    model, th = _prepare(element, axes, theta, frozen, convex)
    s, _, _ = model.spans(th)
    return s.sum(axis=-2)


def coupling_matrix(
    element: Element,
    axes: ArrayLike,
    theta: ArrayLike,
    *,
    frozen: FrozenShape | None = None,
    convex: ConvexModel = "wrap",
) -> NDArray[np.float64]:
    """Coupling matrix P = -(dL/dtheta)^T, so that joint torques are ``tau = P f`` (the paper's eq. 11).

    Parameters
    ----------
    element : Element
    axes : array_like of int, shape (..., N)
    theta : array_like, shape (..., N)
        Joint angles, rad. Where a bend is exactly zero each tendon's column uses the one-sided
        derivative toward the side it pulls.
    frozen : FrozenShape, optional
    convex : {"wrap", "arc", "chord"}

    Returns
    -------
    ndarray, shape (..., N, m)
        Moment arms, mm (N·mm of torque per N of tension).
    """
    model, th = _prepare(element, axes, theta, frozen, convex)
    _, d1, _ = model.spans(th)
    return -d1


def joint_limits(
    element: Element, axes: ArrayLike, *, frozen: FrozenShape | None = None
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Joint limits that follow from the tendon geometry (docs/model.md, "Tendon spans,
    coupling matrix and limits"), rad.

    The upper limit is where an upper tendon's chord is shortest: the self-contact fold
    ``pi - 2 atan(a / s)`` of a transverse joint, the chord minimum theta* of a diagonal one. The
    lower limit is the same for the lower tendons.

    Parameters
    ----------
    element : Element
    axes : array_like of int, shape (..., N)
    frozen : FrozenShape, optional
        Limits are then measured from the frozen reference.

    Returns
    -------
    lower, upper : ndarray, shape (..., N)
    """
    ax = as_axes(element, axes)
    fz = _check_frozen(element, frozen)
    if fz is None:
        ref = _reference_table(element, "arc")
        idx = (np.arange(element.n_segments), ax)
        return ref.lower[idx], ref.upper[idx]
    return span_model(element, ax, fz).limits()
