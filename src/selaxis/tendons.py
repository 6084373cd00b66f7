"""Tendon lengths, the coupling matrix and the joint limits that follow from them (SPEC 3, 4).

A tendon is fixed at one point on every body, so its span across joint i joins a point on body i-1
to a point on body i and depends on theta_i alone. Which way it runs depends on the side of the bend:

* **concave side** (the joint bends toward the tendon's face: the bend and the tendon's z have the
  same sign): the tendon is taut and takes the straight chord ``||p_i - p_{i-1}||`` (the paper's
  eq. 4 with its misprint corrected: the Euclidean norm of the difference of the two points);
* **convex side**: ``convex="arc"`` (default, the paper's eqs. 6-7) wraps the tendon around the
  bend, span = flat span + |z| |bend|; ``convex="chord"`` takes the straight chord there too.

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

The coupling matrix is ``P = -(dL/dtheta)^T`` (SPEC 4; the paper's eq. 11 with h = const - L), so a
tension in tendon 1 (upper, z > 0) gives positive torques. Its entries are the exact derivatives
of the closed form above, which equal ``(p_i - p_{i-1}) . (xi_i'^ p_i) / d`` computed from the
twist carried to the current configuration.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import lru_cache
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._arrays import EPS, as_float_array
from ._errors import InputError
from .geometry import Element, as_axes
from .kinematics import FrozenShape, _check_frozen, cases_shape

__all__ = ["tendon_lengths", "coupling_matrix", "joint_limits", "ConvexModel"]

ConvexModel = Literal["arc", "chord"]


def _check_convex(convex: str) -> str:
    if convex not in ("arc", "chord"):
        raise InputError(f"convex must be 'arc' or 'chord', got {convex!r}")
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
    bend0: NDArray[np.float64]  # (..., N, 1): frozen bend; the summed bend is bend0 + theta
    z: NDArray[np.float64]  # (m,)
    convex: str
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

    def _sides(self, theta, direction):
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
        th, _, side, concave = self._sides(theta, direction)
        _, d1 = self.chord(th, order=1)
        if self.convex == "chord":
            return d1
        return np.where(concave, d1, side * np.abs(self.z))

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


def _span_constants(u, v, w, bend0, z, convex) -> SpanModel:
    """The closed-form chord constants of the module docstring, broadcast over leading axes."""
    uv = (u * v).sum(-1)
    uw = (u * w).sum(-1)
    A = (v * v).sum(-1) + (w * w).sum(-1) - 2.0 * uv * uw
    B = -2.0 * ((w * v).sum(-1) - uv * uw)
    C = -2.0 * (w * np.cross(u, v)).sum(-1)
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
    return SpanModel(d2min, rho, delta, chord_flat, bend0, z, convex)


def _segment_vectors(element: Element):
    """Fixation points relative to the joint centres: v on body i, w on body i-1, (N, m, 3)."""
    pts = element.fixation_points  # (m, N + 1, 3)
    q = element.joint_points[:, None, :]  # (N, 1, 3)
    return np.swapaxes(pts[:, 1:, :], 0, 1) - q, np.swapaxes(pts[:, :-1, :], 0, 1) - q


@dataclass(frozen=True)
class _ReferenceTable:
    """Span constants of every (segment, axis index, tendon) in the flat reference, (N, C+1, m),
    and whether every span slope is convex on each side of the flat strip, (N, C+1)."""

    model: SpanModel
    slope_convex: NDArray[np.bool_]
    lower: NDArray[np.float64]
    upper: NDArray[np.float64]


@lru_cache(maxsize=64)
def _reference_table(element: Element, convex: str) -> _ReferenceTable:
    n = element.n_segments
    table = np.nan_to_num(element.axis_table)  # missing candidates are never selected
    u = table[:, :, None, :]  # (N, C+1, 1, 3)
    v, w = _segment_vectors(element)
    model = _span_constants(u, v[:, None], w[:, None], np.zeros((n, 1, 1)), element.tendon_z, convex)
    # dV/dtheta = k theta + sum_j f_j s_j' is convex on a side of the reference for every f >= 0
    # when each s_j' is; then its first up-crossing there is its only one (see _joint).
    lo, hi = model.limits()
    t = np.linspace(0.0, 1.0, 2049)[1:]
    ok = np.ones(lo.shape, dtype=bool)
    for side, bound in ((1.0, hi), (-1.0, lo)):
        theta = bound[..., None] * t  # (N, C+1, T)
        grid = replace(
            model,
            **{f: getattr(model, f)[..., None, :] for f in ("d2min", "rho", "delta", "chord_flat")},
            bend0=model.bend0[..., None, :],
        )
        slope = grid.slopes(theta, side)  # (N, C+1, T, m)
        # Going downhill to the side `side`, the directional derivative is side * g(side * tau):
        # it is convex in tau where side * s' is convex in theta (second differences >= 0).
        second = slope[..., 2:, :] - 2 * slope[..., 1:-1, :] + slope[..., :-2, :]
        scale = np.abs(slope).max(axis=-2, keepdims=True) + 1.0
        ok &= np.all(side * second >= -1e-9 * scale, axis=(-2, -1))
    # Cached per equal element: nothing may write into it (read-only, like the element's tables).
    for name in ("d2min", "rho", "delta", "chord_flat", "bend0", "_two_rho", "_tiny", "_fold_ratio"):
        getattr(model, name).setflags(write=False)
    for a in (ok, lo, hi):
        a.setflags(write=False)
    return _ReferenceTable(model, ok, lo, hi)


def span_model(
    element: Element,
    axes: NDArray[np.int64],
    frozen: FrozenShape | None = None,
    convex: str = "arc",
) -> SpanModel:
    """Constants of the span model for validated ``axes`` (..., N) and an optional frozen reference."""
    n = element.n_segments
    if frozen is None:
        # Flat reference: the constants depend on (segment, axis) only; gather them.
        ref = _reference_table(element, convex).model
        idx = (np.arange(n), axes)
        return replace(
            ref,
            d2min=ref.d2min[idx],
            rho=ref.rho[idx],
            delta=ref.delta[idx],
            chord_flat=ref.chord_flat[idx],
            bend0=np.zeros((n, 1)),
        )
    u = element.axis_table[np.arange(n), axes][..., :, None, :]  # (..., N, 1, 3)
    v, w = _segment_vectors(element)
    v = (frozen.rotations[..., :, None, :, :] @ v[..., None])[..., 0]
    return _span_constants(u, v, w, frozen.bend[..., None], element.tendon_z, convex)


def slope_convex(element: Element, axes: NDArray[np.int64], convex: str = "arc") -> NDArray[np.bool_]:
    """Whether each selected joint's dV/dtheta is convex going downhill to either side of the flat
    strip for every f >= 0, (..., N); checked once per element on a fine grid."""
    return _reference_table(element, convex).slope_convex[np.arange(element.n_segments), axes]


def _prepare(element, axes, theta, frozen, convex):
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
    convex: ConvexModel = "arc",
) -> NDArray[np.float64]:
    """Tendon lengths L_j(theta), the sum of their spans across every joint (SPEC 3).

    .. math:: L_j(\\theta) = \\sum_i s_{ij}(\\theta_i), \\quad s_{ij} = \\begin{cases}
              \\|p_{ij}(\\theta_i) - p_{i-1,j}\\| & \\text{concave side} \\\\
              s^0_{ij} + |z_j|\\,|\\theta_i| & \\text{convex side (arc)} \\end{cases}

    Parameters
    ----------
    element : Element
    axes : array_like of int, shape (..., N)
    theta : array_like, shape (..., N)
        Joint angles, rad (positive: upper face concave).
    frozen : FrozenShape, optional
        Frozen reference (successive melting); ``theta`` is measured from it.
    convex : {"arc", "chord"}
        Model of a span on the convex side of its bend.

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
    convex: ConvexModel = "arc",
) -> NDArray[np.float64]:
    """Coupling matrix P = -(dL/dtheta)^T, so that joint torques are ``tau = P f`` (SPEC 4, eq. 11).

    Parameters
    ----------
    element : Element
    axes : array_like of int, shape (..., N)
    theta : array_like, shape (..., N)
        Joint angles, rad. Where a bend is exactly zero each tendon's column uses the one-sided
        derivative toward the side it pulls.
    frozen : FrozenShape, optional
    convex : {"arc", "chord"}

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
    """Joint limits that follow from the tendon geometry (SPEC 3), rad.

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
