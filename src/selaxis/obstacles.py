"""Obstacles drawn with a configuration: the pen of the paper's Fig. 6, or any other body.

An obstacle is a frozen value with a ``surface()`` method returning three (U, V) grids of x, y, z
(mm, base frame) for matplotlib's ``plot_surface``. :func:`wrap_cylinder` finds the pen a bent
strip wraps around.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._arrays import EPS, as_vector, positive_number
from ._errors import InputError
from .geometry import Element
from .kinematics import FrozenShape, forward_kinematics, rotation_vector
from .outlines import _check_single, body_outlines, place_outlines

__all__ = [
    "Box",
    "Cylinder",
    "Obstacle",
    "Sphere",
    "wrap_cylinder",
]

Grid = tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]


class Obstacle:
    """Base of the obstacles: ``surface()`` gives (X, Y, Z) grids of its boundary, mm."""

    def surface(self) -> Grid:  # pragma: no cover - every obstacle overrides it
        raise NotImplementedError


def _frame(w: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Two unit vectors completing ``w`` to a right-handed orthonormal frame."""
    e1 = np.cross(w, [1.0, 0.0, 0.0] if abs(w[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(w, e1)


@dataclass(frozen=True)
class Cylinder(Obstacle):
    """A cylinder to draw with a configuration, e.g. the pen of the paper's Fig. 6.

    Attributes
    ----------
    point : ndarray, shape (3,)
        A point on the axis, mm, base frame.
    direction : ndarray, shape (3,)
        Axis direction (normalised on construction).
    radius : float
        mm.
    extent : tuple of float
        Axial range (start, end) from ``point`` along ``direction``, mm, start < end.
    """

    point: NDArray[np.float64]
    direction: NDArray[np.float64]
    radius: float
    extent: tuple[float, float] = (-30.0, 30.0)

    def __post_init__(self) -> None:
        p = as_vector(self.point, "point", 3, "mm")
        d = as_vector(self.direction, "direction", 3)
        norm = float(np.linalg.norm(d))
        if norm <= 1e3 * EPS:
            raise InputError(f"direction must be a non-zero vector of shape (3,), got {d.tolist()}")
        object.__setattr__(self, "radius", positive_number("radius", self.radius, "mm"))
        object.__setattr__(self, "point", p)
        object.__setattr__(self, "direction", d / norm)
        # (here, not where MuJoCo compiles the pen: a reversed or empty range is no cylinder)
        start, end = as_vector(self.extent, "extent (start, end)", 2, "mm")
        if not start < end:
            raise InputError(f"extent must be (start, end) with start < end (mm), got {self.extent!r}")
        object.__setattr__(self, "extent", (float(start), float(end)))

    def surface(self) -> Grid:
        """The mantle, 33 points round and 2 along, (2, 33) grids."""
        w = self.direction
        e1, e2 = _frame(w)
        phi, s = np.meshgrid(np.linspace(0, 2 * np.pi, 33), np.linspace(*self.extent, 2))
        P = (
            self.point
            + s[..., None] * w
            + self.radius * (np.cos(phi)[..., None] * e1 + np.sin(phi)[..., None] * e2)
        )
        return P[..., 0], P[..., 1], P[..., 2]


@dataclass(frozen=True)
class Sphere(Obstacle):
    """A ball of ``radius`` (mm) about ``centre`` (mm, base frame)."""

    centre: NDArray[np.float64]
    radius: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "centre", as_vector(self.centre, "centre", 3, "mm"))
        object.__setattr__(self, "radius", positive_number("radius", self.radius, "mm"))

    def surface(self) -> Grid:
        u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 33), np.linspace(0, np.pi, 17))
        c, r = self.centre, self.radius
        return c[0] + r * np.cos(u) * np.sin(v), c[1] + r * np.sin(u) * np.sin(v), c[2] + r * np.cos(v)


@dataclass(frozen=True)
class Box(Obstacle):
    """An axis-aligned box between corners ``lower`` and ``upper`` (mm, base frame)."""

    lower: NDArray[np.float64]
    upper: NDArray[np.float64]

    def __post_init__(self) -> None:
        lo = as_vector(self.lower, "lower", 3, "mm")
        hi = as_vector(self.upper, "upper", 3, "mm")
        if np.any(hi <= lo):
            raise InputError(f"upper must exceed lower on every axis, got {lo.tolist()} and {hi.tolist()}")
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)

    def surface(self) -> Grid:
        """The six faces as one closed strip of quadrilaterals (a (2, 5) grid round, capped)."""
        lo, hi = self.lower, self.upper
        ring = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]], [lo[0], lo[1]]])
        mid = 0.5 * (lo[:2] + hi[:2])
        # rows: bottom centre, bottom ring, top ring, top centre
        xy = np.stack([np.broadcast_to(mid, ring.shape), ring, ring, np.broadcast_to(mid, ring.shape)])
        z = np.array([lo[2], lo[2], hi[2], hi[2]])[:, None] * np.ones(ring.shape[0])
        return xy[..., 0], xy[..., 1], z


def _screw_axis(T: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Point on and direction of the screw axis of a rigid motion (4, 4) with a non-zero rotation."""
    rotvec = rotation_vector(T[:3, :3])
    angle = float(np.linalg.norm(rotvec))
    if angle <= 1e3 * EPS:
        raise InputError("the configuration is not bent, so it has no axis to wrap around")
    w = rotvec / angle
    p = T[:3, 3]
    # (I - R) c = p - (w . p) w has a line of solutions along w; lstsq picks the one nearest the origin.
    c = np.asarray(np.linalg.lstsq(np.eye(3) - T[:3, :3], p - (w @ p) * w, rcond=None)[0], dtype=np.float64)
    return c, w


def wrap_cylinder(
    element: Element,
    axes: ArrayLike,
    theta: ArrayLike,
    *,
    frozen: FrozenShape | None = None,
    clearance: float = 0.3,
) -> Cylinder:
    """The largest cylinder the bent strip wraps around (the pen of the paper's Fig. 6).

    The axis is the screw axis of the base-to-tip motion ``T_s_tip``; for equal segments bent by
    equal angles about parallel diagonals every segment advances by the same screw motion, so the
    strip is a helix about this axis. The radius is the distance from the axis to the nearest point
    of the concave face, less ``clearance`` (mm).

    Parameters
    ----------
    element : Element
    axes : array_like of int, shape (N,)
    theta : array_like, shape (N,)
        Joint angles, rad.
    frozen : FrozenShape, optional
    clearance : float
        Gap left between pen and strip, mm.

    Returns
    -------
    Cylinder
    """
    ax, th = _check_single(element, axes, theta)
    poses = forward_kinematics(element, ax, th, frozen=frozen)
    c, w = _screw_axis(poses.tip)
    pts = []
    for z in (0.5 * element.thickness, -0.5 * element.thickness):
        for poly in place_outlines(body_outlines(element, ax), poses.bodies, z):
            # Sample each convex face on a fan grid; its nearest point to the axis may be interior.
            for a, b in zip(poly[1:-1], poly[2:], strict=True):
                s, t = np.meshgrid(np.linspace(0, 1, 13), np.linspace(0, 1, 13))
                keep = s + t <= 1.0
                pts.append(poly[0] + s[keep, None] * (a - poly[0]) + t[keep, None] * (b - poly[0]))
    allp = np.concatenate(pts)
    rel = allp - c
    along = rel @ w
    dist = np.linalg.norm(rel - along[:, None] * w, axis=1)
    radius = float(dist.min()) - clearance
    if radius <= 0:
        raise InputError("the strip passes through its own screw axis, so no cylinder fits inside it")
    margin = 0.25 * element.width
    return Cylinder(c, w, radius, (float(along.min()) - margin, float(along.max()) + margin))
