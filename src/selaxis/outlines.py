"""Outlines of the rigid bodies and of the lattice lines, in reference coordinates (docs/model.md).

The strip is the rectangle ``[0, X_N] x [-W/2, W/2]`` of the mid-plane. The fold line of segment i
for axis index a passes through the joint centre q_i at the angle ``fold_angles[i, a]`` from +x
toward +y (index 0, solid, is the transverse line about which a solid segment flexes). Body i lies
distal of fold line i and proximal of fold line i + 1 (body 0 from the base to fold line 1, body N
from fold line N to the tip), so its outline is the strip rectangle clipped by those two
half-planes. A diagonal fold cuts a square segment corner to corner: the bodies next to it are
triangles and trapezoids, not rectangles.

Every body frame equals the base frame in the flat reference, so a point of an outline is carried to
its current place by the body's pose, ``p_s = T_s_b @ [x, y, z, 1]`` (see :mod:`selaxis.kinematics`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._arrays import EPS, as_float_array
from ._errors import InputError
from .geometry import Element, _check_element, as_axes
from .kinematics import FrozenShape, forward_kinematics

if TYPE_CHECKING:  # pragma: no cover
    from .sequences import MeltState

__all__ = [
    "body_outlines",
    "body_polygons",
    "fold_line_segment",
    "lattice_lines",
    "place_outlines",
    "split_by_bodies",
]


def _single_axes(element: Element, axes: ArrayLike, name: str = "axes") -> NDArray[np.int64]:
    """One axis selection, shape (N,): outlines differ in vertex count, so they are not batched."""
    ax = as_axes(element, axes, name=name)
    if ax.ndim != 1:
        raise InputError(
            f"{name} must be one selection of shape ({element.n_segments},), got shape {ax.shape}"
        )
    return ax


def _check_single(
    element: Element, axes: ArrayLike, theta: ArrayLike
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """One configuration: axes (N,) and joint angles theta (N,) in rad, validated."""
    ax = _single_axes(element, axes)
    th = as_float_array(theta, "theta", element.n_segments, "rad")
    if th.ndim != 1:
        raise InputError(
            f"theta must be one configuration of shape ({element.n_segments},), got shape {th.shape}"
        )
    return ax, th


def _cut_axes(state: MeltState, upto: int) -> NDArray[np.int64]:
    """Fold line each joint is drawn cut along after steps 0..upto: the last axis melted there, or
    the transverse line (index 0) of a joint never melted (a documented drawing choice: a joint
    melted about two different lines in two steps is drawn cut along the later one)."""
    cut = np.zeros(state.element.n_segments, dtype=np.int64)
    for st in state.steps[: upto + 1]:
        cut = np.where(st.axes != 0, st.axes, cut)
    return cut


def _strip_rectangle(element: Element) -> NDArray[np.float64]:
    """Corners of the strip, counter-clockwise, shape (4, 2), mm."""
    x0, x1 = element.boundaries[0], element.boundaries[-1]
    h = 0.5 * element.width
    return np.array([[x0, -h], [x1, -h], [x1, h], [x0, h]])


def _distal_normal(angle: float) -> NDArray[np.float64]:
    """Unit normal of a fold line at ``angle`` pointing to its distal (+x) side, shape (2,)."""
    return np.array([math.sin(angle), -math.cos(angle)])


def _clip(
    poly: NDArray[np.float64], point: NDArray[np.float64], normal: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Sutherland-Hodgman: the part of a convex polygon (k, 2) with ``(p - point) . normal >= 0``."""
    if len(poly) == 0:
        return poly
    side = (poly - point) @ normal
    # Vertices within round-off of the line count as on it, so a corner-to-corner diagonal keeps
    # the corner exactly instead of a sliver.
    tol = 64 * EPS * (1.0 + np.abs(poly).max())
    side = np.where(np.abs(side) <= tol, 0.0, side)
    # The walk in plain floats (the same IEEE operations as on NumPy scalars, without their
    # per-operation overhead: the scenes and contact tables clip thousands of polygons).
    pts = poly.tolist()
    sides = side.tolist()
    out: list[list[float]] = []
    k = len(pts)
    for j in range(k):
        (px, py), (qx, qy) = pts[j], pts[(j + 1) % k]
        sp, sq = sides[j], sides[(j + 1) % k]
        if sp >= 0:
            out.append([px, py])
        if (sp > 0 > sq) or (sp < 0 < sq):
            r = sp / (sp - sq)
            out.append([px + (qx - px) * r, py + (qy - py) * r])
    if not out:
        return np.zeros((0, 2))
    # Drop repeated vertices (a line through a corner produces one twice).
    tol_f = float(tol)
    kept = [
        v
        for j, v in enumerate(out)
        if not (len(out) > 1 and abs(v[0] - out[j - 1][0]) <= tol_f and abs(v[1] - out[j - 1][1]) <= tol_f)
    ]
    return np.array(kept).reshape(-1, 2)


def body_outlines(element: Element, axes: ArrayLike) -> tuple[NDArray[np.float64], ...]:
    """Outline of every rigid body in the mid-plane of the reference, for one axis selection.

    Body i is the strip rectangle clipped to the distal side of fold line i and the proximal side
    of fold line i + 1 (segments numbered from 1). The distal side of a fold line through
    ``q = joint_points[i]`` at angle ``a = fold_angles[i, axes[i]]`` is

    .. math:: \\{p : (p - q) \\cdot (\\sin a, -\\cos a) \\ge 0\\}.

    Parameters
    ----------
    element : Element
    axes : array_like of int, shape (N,)
        Axis index per segment (0 solid: cut at its transverse line, about which it flexes).
        Not batched: the outlines of different selections have different numbers of vertices.

    Raises
    ------
    InputError
        If two selected fold lines cross inside the strip (short segments with diagonals).

    Returns
    -------
    tuple of N + 1 ndarrays, each shape (k_i, 2)
        Convex polygons (x, y) in mm, counter-clockwise, in reference coordinates; body i is mapped
        to the base frame by ``Poses.bodies[i]`` (at z = 0 for the mid-plane, z = +-thickness/2 for
        the faces).

    Examples
    --------
    >>> el = Element.default()
    >>> [len(p) for p in body_outlines(el, (1, 0, 3))]  # a triangle, then trapezoid and rectangles
    [3, 4, 4, 4]
    """
    ax = _single_axes(element, axes)
    n = element.n_segments
    q = element.joint_points[:, :2]
    ang = element.fold_angles[np.arange(n), ax]
    rect = _strip_rectangle(element)
    ends = [fold_line_segment(element, i, int(ax[i])) for i in range(n)]
    for i in range(n):
        for k in range(i + 1, n):
            # Fold line k must lie wholly distal of fold line i (touching at the strip's edge is
            # allowed): crossing fold lines would leave the pieces between them undefined.
            side = (ends[k] - q[i]) @ _distal_normal(ang[i])
            if np.any(side < -1e3 * EPS * (1.0 + element.length)):
                raise InputError(
                    f"axes {ax.tolist()}: the fold lines of segments {i + 1} and {k + 1} cross inside "
                    "the strip; choose fold lines that do not cross"
                )
    out = []
    for b in range(n + 1):
        poly = rect
        if b > 0:
            poly = _clip(poly, q[b - 1], _distal_normal(ang[b - 1]))
        if b < n:
            poly = _clip(poly, q[b], -_distal_normal(ang[b]))
        out.append(poly)
    return tuple(out)


def fold_line_segment(element: Element, segment: int, index: int) -> NDArray[np.float64]:
    """The part of candidate line ``index`` of ``segment`` (0-based) inside the strip, shape (2, 2).

    The line passes through ``joint_points[segment]`` at ``fold_angles[segment, index]``; index 0
    is the solid segment's transverse line. The endpoints are ordered from -y to +y.
    """
    if not 0 <= segment < element.n_segments:
        raise InputError(f"segment must be in 0 .. {element.n_segments - 1}, got {segment}")
    if not 0 <= index <= int(element.n_candidates[segment]):
        raise InputError(
            f"index: segment {segment + 1} has no axis {index}; "
            f"allowed 0 to {int(element.n_candidates[segment])}"
        )
    a = float(element.fold_angles[segment, index])
    d = np.array([math.cos(a), math.sin(a)])
    q = element.joint_points[segment, :2]
    # Parametrise p = q + t d and keep the t for which p is inside the rectangle (sin a > 0).
    x0, x1 = element.boundaries[0], element.boundaries[-1]
    h = 0.5 * element.width
    lo, hi = -h / d[1], h / d[1]
    if abs(d[0]) > EPS:
        tx = sorted(((x0 - q[0]) / d[0], (x1 - q[0]) / d[0]))
        lo, hi = max(lo, tx[0]), min(hi, tx[1])
    return np.array([q + lo * d, q + hi * d])


def lattice_lines(element: Element) -> NDArray[np.float64]:
    """Every candidate lattice line of every segment, clipped to the strip, shape (N, C, 2, 2).

    Entry ``[i, j - 1]`` is candidate line j of segment i (the axis index j >= 1), endpoints (x, y)
    in mm in reference coordinates; missing candidates are NaN. For the default element these are
    both diagonals (corner to corner) and the transverse line of each square.
    """
    _check_element(element)
    n, c = element.n_segments, int(element.n_candidates.max(initial=0))
    out = np.full((n, c, 2, 2), np.nan)
    for i in range(n):
        for j in range(1, int(element.n_candidates[i]) + 1):
            out[i, j - 1] = fold_line_segment(element, i, j)
    return out


def split_by_bodies(
    outlines: tuple[NDArray[np.float64], ...], segment: NDArray[np.float64]
) -> list[tuple[int, NDArray[np.float64]]]:
    """Cut a straight line segment (2, 2) into its pieces on each body outline.

    A lattice line that is not the fold line of its segment crosses it, so one part rides on the
    proximal body and one on the distal one; after bending it is drawn as two pieces.

    Returns
    -------
    list of (body index, ndarray shape (2, 2))
        Pieces of non-zero length, in body order.
    """
    p0, p1 = segment
    d = p1 - p0
    length = float(np.hypot(*d))
    pieces = []
    for b, poly in enumerate(outlines):
        lo, hi = 0.0, 1.0
        k = len(poly)
        for j in range(k):
            a, e = poly[j], poly[(j + 1) % k]
            edge = e - a
            # Inward normal of a counter-clockwise polygon edge.
            nrm = np.array([-edge[1], edge[0]])
            num = (p0 - a) @ nrm
            den = d @ nrm
            if abs(den) <= EPS * (1.0 + abs(num)):
                if num < 0:
                    lo, hi = 1.0, 0.0
                continue
            t = -num / den
            if den > 0:
                lo = max(lo, t)
            else:
                hi = min(hi, t)
        if (hi - lo) * length > 1e3 * EPS * (1.0 + length):
            pieces.append((b, np.array([p0 + lo * d, p0 + hi * d])))
    return pieces


def place_outlines(
    outlines: tuple[NDArray[np.float64], ...], bodies: NDArray[np.float64], z: float = 0.0
) -> tuple[NDArray[np.float64], ...]:
    """Carry reference outlines to the base frame: ``p_s = T_s_b @ [x, y, z, 1]``.

    Parameters
    ----------
    outlines : tuple of N + 1 ndarrays, each shape (k_i, 2)
        From :func:`body_outlines`.
    bodies : ndarray, shape (N + 1, 4, 4)
        ``Poses.bodies`` of one configuration.
    z : float
        Height of the drawn layer in reference coordinates, mm (0 mid-plane, +-thickness/2 faces).

    Returns
    -------
    tuple of N + 1 ndarrays, each shape (k_i, 3), mm in the base frame S.
    """
    T = np.asarray(bodies, dtype=np.float64)
    if T.shape != (len(outlines), 4, 4):
        raise InputError(f"bodies must have shape ({len(outlines)}, 4, 4), got {T.shape}")
    out = []
    for poly, Tb in zip(outlines, T, strict=True):
        p = np.column_stack([poly, np.full(len(poly), float(z))])
        out.append(p @ Tb[:3, :3].T + Tb[:3, 3])
    return tuple(out)


def body_polygons(
    element: Element, axes: ArrayLike, theta: ArrayLike, *, frozen: FrozenShape | None = None, z: float = 0.0
) -> tuple[NDArray[np.float64], ...]:
    """Outline of every rigid body in its bent place, for one configuration.

    Parameters
    ----------
    element : Element
    axes : array_like of int, shape (N,)
        Axis index per segment; also the line each outline is cut along.
    theta : array_like, shape (N,)
        Joint angles, rad; positive bends the distal part toward +z (upper face concave).
    frozen : FrozenShape, optional
        Reference with frozen bends (successive melting); ``theta`` is measured from it.
    z : float
        Layer height in reference coordinates, mm.

    Returns
    -------
    tuple of N + 1 ndarrays, each shape (k_i, 3), mm in the base frame S.
    """
    ax = _single_axes(element, axes)
    poses = forward_kinematics(element, ax, theta, frozen=frozen)
    if poses.bodies.shape != (element.n_segments + 1, 4, 4):
        raise InputError(f"theta must be one configuration of shape ({element.n_segments},), got a batch")
    return place_outlines(body_outlines(element, ax), poses.bodies, z)
