"""Joint angles against tendon force: :func:`angle_force_curve` (the numbers, with the force at
which each joint saturates solved between samples) and :func:`plot_angle_force` (the figure)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._arrays import force_bound, whole_number
from .._errors import InputError
from ..geometry import Element
from ..outlines import _single_axes
from ..statics import forward_statics

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes


@dataclass(frozen=True)
class AngleForceCurve:
    """Joint angles against the force on one tendon (what :func:`plot_angle_force` draws).

    Attributes
    ----------
    tendon : int
        Index of the pulled tendon (0-based; the others are slack).
    forces : ndarray, shape (n_points,)
        Tension on that tendon, N, evenly spaced from 0 to ``force_max``.
    theta : ndarray, shape (n_points, N)
        Equilibrium joint angles, rad.
    limits : ndarray, shape (N,)
        The limit each joint bends toward under this tendon, rad (docs/model.md, "Joint limits").
    saturation_forces : tuple of (float or None), length N
        The force at which each joint reaches its limit, N, solved to ``force_tol`` between the
        last sampled force below it and the first at it (not the first sample past it); None if
        the joint stays off its limit up to ``force_max``.
    force_tol : float
        Width of the bracket the saturation forces are solved to, N.
    """

    tendon: int
    forces: NDArray[np.float64]
    theta: NDArray[np.float64]
    limits: NDArray[np.float64]
    saturation_forces: tuple[float | None, ...]
    force_tol: float

    def __post_init__(self) -> None:
        for a in (self.forces, self.theta, self.limits):
            a.setflags(write=False)


def _pulled(element: Element, tendon: int, f: NDArray[np.float64]) -> NDArray[np.float64]:
    """Forces (len(f), m): ``f`` on ``tendon``, the others slack."""
    forces = np.zeros((len(f), element.n_tendons))
    forces[:, tendon] = f
    return forces


def _saturation_force(
    element: Element,
    axes: NDArray[np.int64],
    tendon: int,
    joint: int,
    lo: float,
    hi: float,
    convex: str,
    rounds: int = 3,
    n: int = 16,
) -> tuple[float, float]:
    """Narrow ``[lo, hi]`` (joint off its limit at ``lo``, at it at ``hi``) to the saturation force.

    Each round solves ``n`` forces inside the bracket in one batch and keeps the sub-interval where
    the joint first sits at its limit: the bracket shrinks by ``n + 1`` per round. Returns the
    smallest force found at the limit and the final bracket width (N).
    """
    for _ in range(rounds):
        f = np.linspace(lo, hi, n + 2)[1:-1]
        eq = forward_statics(element, axes, _pulled(element, tendon, f), convex=convex)  # type: ignore[arg-type]
        hit = np.flatnonzero(eq.at_limit[:, joint])
        below = f[: hit[0]] if hit.size else f
        lo, hi = (float(below[-1]) if below.size else lo), (float(f[hit[0]]) if hit.size else hi)
    return hi, hi - lo


def angle_force_curve(
    element: Element,
    axes: ArrayLike,
    *,
    tendon: int = 0,
    force_max: float = 20.0,
    n_points: int = 81,
    convex: str = "wrap",
) -> AngleForceCurve:
    """Forward statics along a force ramp on one tendon, and the force where each joint saturates.

    Parameters
    ----------
    element : Element
    axes : array_like of int, shape (N,)
    tendon : int
        Index of the pulled tendon (0-based; the others are slack).
    force_max : float
        Largest force, N.
    n_points : int
        Number of forces, evenly spaced from 0.
    convex : {"wrap", "arc", "chord"}
        Span model of the convex side.

    Returns
    -------
    AngleForceCurve
    """
    ax_sel = _single_axes(element, axes)
    if not whole_number("tendon", tendon, 0) < element.n_tendons:
        raise InputError(f"tendon must be in 0 .. {element.n_tendons - 1}, got {tendon}")
    force_max = force_bound("force_max", force_max)
    f = np.linspace(0.0, force_max, whole_number("n_points", n_points, 2))
    eq = forward_statics(element, ax_sel, _pulled(element, tendon, f), convex=convex)  # type: ignore[arg-type]
    bound = eq.upper[0] if element.tendons[tendon].z > 0 else eq.lower[0]
    saturation: list[float | None] = []
    width = 0.0
    for i in range(element.n_segments):
        hit = np.flatnonzero(eq.at_limit[:, i])
        if not hit.size:
            saturation.append(None)
        elif hit[0] == 0:
            saturation.append(0.0)
        else:
            fs, w = _saturation_force(element, ax_sel, tendon, i, f[hit[0] - 1], f[hit[0]], convex)
            saturation.append(fs)
            width = max(width, w)
    return AngleForceCurve(
        tendon=int(tendon),
        forces=f,
        theta=np.array(eq.theta),
        limits=np.array(bound, dtype=float),
        saturation_forces=tuple(saturation),
        force_tol=width,
    )


def plot_angle_force(
    element: Element,
    axes: ArrayLike,
    *,
    ax: Axes | None = None,
    tendon: int = 0,
    force_max: float = 20.0,
    n_points: int = 81,
    convex: str = "wrap",
) -> Axes:
    """Joint angles against the force on one tendon, from 0 to ``force_max`` (forward statics).

    A joint's limit (the chord minimum across a diagonal, the faces meeting across a transverse
    fold; docs/model.md, "Joint limits") is drawn as a dotted line in its colour, and the force at
    which the joint reaches its limit (solved between samples, :func:`angle_force_curve`) is marked
    with a dot and labelled.

    Parameters
    ----------
    element : Element
    axes : array_like of int, shape (N,)
    ax : Axes, optional
        2D axes; a new figure if None.
    tendon : int
        Index of the pulled tendon (0-based; the others are slack).
    force_max : float
        N.
    n_points : int
        Number of forces, evenly spaced.
    convex : {"wrap", "arc", "chord"}
        Span model of the convex side.

    Returns
    -------
    Axes
    """
    import matplotlib.pyplot as plt

    ax_sel = _single_axes(element, axes)
    curve = angle_force_curve(
        element, ax_sel, tendon=tendon, force_max=force_max, n_points=n_points, convex=convex
    )
    if ax is None:
        ax = plt.figure(figsize=(6.0, 4.0)).add_subplot()
    f, deg = curve.forces, np.degrees(curve.theta)
    for i in range(element.n_segments):
        color = f"C{i}"
        (line,) = ax.plot(
            f, deg[:, i], color=color, lw=1.8, label=f"θ{i + 1} ({element.axis_name(i, int(ax_sel[i]))})"
        )
        line.set_gid(f"angle-{i + 1}")
        limit = math.degrees(float(curve.limits[i]))
        ref = ax.axhline(limit, color=color, ls=":", lw=1.0)
        ref.set_gid(f"limit-{i + 1}")
        fs = curve.saturation_forces[i]
        if fs is not None:
            (mark,) = ax.plot(fs, limit, "o", color=color, ms=6)
            mark.set_gid(f"saturation-{i + 1}")
            right = fs > 0.6 * force_max
            label = ax.annotate(
                f"limit at {fs:.3g} N",
                (fs, limit),
                textcoords="offset points",
                xytext=(-6 if right else 6, -12 if limit > 0 else 8),
                fontsize=7,
                color=color,
                ha="right" if right else "left",
            )
            label.set_gid(f"saturation-label-{i + 1}")
    name = element.tendons[tendon].name or f"tendon {tendon + 1}"
    ax.set_xlabel(f"force on {name} tendon (N)")
    ax.set_ylabel("joint angle (deg)")
    ax.set_title(f"axes ({', '.join(str(int(a)) for a in ax_sel)}): angles against force", fontsize=10)
    ax.set_xlim(0.0, force_max)
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=8, loc="best")
    return ax
