"""Figures: the bent element in 3D and angle-force curves (matplotlib, imported lazily).

Animations of the same scenes are in :mod:`selaxis.animation`.

Conventions (``docs/conventions.md``): mm, N, rad inside (figures label degrees); a positive joint
angle bends the distal part toward +z, so the upper face (tendon 1) becomes concave. What a
configuration figure shows:

* each rigid body as a solid plate cut along its fold lines (:func:`selaxis.outlines.body_outlines`):
  upper face blue, lower face orange, the strip's thickness as side walls, and on the convex side
  of every bent joint the face wrapped around the fold as a short arc;
* the lattice lines of every segment at the mid-plane, the melted ones red (the paper's Fig. 5 marks
  the activated heaters so), the others grey; a line that is not its segment's fold line crosses
  the fold and is drawn in two pieces, one on each body;
* every tendon through its fixation points: across a joint where its face is concave it is the
  straight chord, where its face is convex it follows the face's geodesic over the fold, a helix
  of radius |z| (the default ``convex="wrap"``; on a transverse fold the paper's arc, eqs. 6-7); a
  pulled tendon is drawn thick with its force.

Lines and labels are drawn over the plates (an X-ray view), so a melted line on the far face is
still seen. Every function takes ``ax=None`` (a new figure) and returns the Axes it drew on.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._arrays import as_float_array, as_forces
from ._errors import InputError
from ._scene import _Scene, _scene
from .geometry import Element
from .kinematics import FrozenShape, Poses, forward_kinematics
from .obstacles import Obstacle
from .outlines import (
    _single_axes,
)
from .sequences import MeltState
from .statics import forward_statics

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from mpl_toolkits.mplot3d.axes3d import Axes3D

__all__ = [
    "AngleForceCurve",
    "angle_force_curve",
    "plot_angle_force",
    "plot_configuration",
    "plot_sequence",
    "plot_state",
]

MELTED = "#d62728"
LATTICE = "#737373"
TENDON_COLORS = ("#08519c", "#006d2c", "#54278f", "#8c510a")
DEFAULT_VIEW = (38.0, -105.0)


def _check_single(
    element: Element, axes: ArrayLike, theta: ArrayLike
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    ax = _single_axes(element, axes)
    th = as_float_array(theta, "theta", element.n_segments, "rad")
    if th.ndim != 1:
        raise InputError(
            f"theta must be one configuration of shape ({element.n_segments},), got shape {th.shape}"
        )
    return ax, th


# ----------------------------------------------------------------------------- drawing
def _new_3d_axes(ax: Axes3D | None) -> Axes3D:
    import matplotlib.pyplot as plt

    if ax is None:
        fig = plt.figure(figsize=(6.0, 4.8))
        ax = fig.add_subplot(projection="3d")
    elif getattr(ax, "name", "") != "3d":
        raise InputError("ax must be a 3D Axes (created with projection='3d'), got a 2D Axes")
    return ax


def _set_equal_limits(ax: Axes3D, pts: NDArray[np.float64], pad: float = 2.0) -> None:
    """Limits around pts (k, 3) with the same mm scale along x, y and z (box aspect = ranges)."""
    lo, hi = pts.min(axis=0) - pad, pts.max(axis=0) + pad
    span = hi - lo
    # A flat strip would give a box of no height; keep every side at least a quarter of the longest.
    grow = np.maximum(span, 0.25 * span.max()) - span
    lo, hi = lo - 0.5 * grow, hi + 0.5 * grow
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect((float(hi[0] - lo[0]), float(hi[1] - lo[1]), float(hi[2] - lo[2])))


def _draw_obstacle(ax: Axes3D, obstacle: Obstacle) -> NDArray[np.float64]:
    X, Y, Z = obstacle.surface()
    surf = ax.plot_surface(X, Y, Z, color="#8c8c8c", alpha=0.35, linewidth=0, zorder=0.5)
    surf.set_gid("obstacle")
    return np.stack([X, Y, Z], axis=-1).reshape(-1, 3)


def _draw_scene(
    ax: Axes3D,
    element: Element,
    scene: _Scene,
    forces: NDArray[np.float64] | None,
    *,
    faded: bool = False,
    show_angles: NDArray[np.float64] | None = None,
    show_tip_frame: bool = False,
) -> None:
    from matplotlib.colors import to_rgba
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    alpha = 0.12 if faded else 0.85
    # Plates get outlines; walls and hinge fans none, so a hinge reads as one smooth surface.
    edge = to_rgba("#969696" if faded else "#404040", 0.5 if faded else 0.9)
    strip = Poly3DCollection(
        scene.faces,
        facecolors=[to_rgba("#d9d9d9" if faded else c, alpha) for c in scene.colors],
        edgecolors=[edge if e else (0.0, 0.0, 0.0, 0.0) for e in scene.edged],
        linewidths=0.3 if faded else 0.6,
        zorder=0.9 if faded else 1.0,
    )
    strip.set_gid("strip-faded" if faded else "strip")
    # No autoscaling: the limits are set from the scene's own points (_set_equal_limits), and
    # matplotlib pads ragged polygon lists (triangles beside pentagons once a diagonal cuts a
    # segment) with uninitialised rows that it would otherwise autoscale over.
    ax.add_collection3d(strip, autolim=False)
    if faded:
        return
    for pieces, color, width, gid, zorder in (
        (scene.lattice, LATTICE, 0.8, "lattice", 2.0),
        (scene.melted, MELTED, 2.6, "lattice-melted", 2.1),
    ):
        if pieces:
            lines = Line3DCollection(pieces, colors=color, linewidths=width, zorder=zorder)
            lines.set_gid(gid)
            ax.add_collection3d(lines, autolim=False)
    for t, path in enumerate(scene.tendons):
        color = TENDON_COLORS[t % len(TENDON_COLORS)]
        pulled = forces is not None and forces[t] > 0
        name = element.tendons[t].name or f"tendon {t + 1}"
        (line,) = ax.plot(
            path[:, 0],
            path[:, 1],
            path[:, 2],
            color=color,
            linewidth=2.6 if pulled else 1.0,
            linestyle="-" if pulled or forces is None else "--",
            alpha=1.0 if pulled or forces is None else 0.7,
            zorder=3.0,
            label=f"{name}: {forces[t]:.3g} N" if forces is not None else name,
        )
        line.set_gid(f"tendon-{t + 1}")
        fx = scene.fixations[t]
        ax.scatter(
            fx[:, 0], fx[:, 1], fx[:, 2], color=color, s=10 if pulled else 5, depthshade=False, zorder=3.1
        )
        if pulled and forces is not None:
            end = path[-1]
            ax.text(
                end[0],
                end[1],
                end[2] + 2.0,
                f" {forces[t]:.3g} N",
                color=color,
                fontsize=9,
                fontweight="bold",
                zorder=4.0,
                gid=f"force-label-{t + 1}",
            )
    if show_angles is not None:
        for i, p in enumerate(scene.joints):
            ax.text(
                p[0],
                p[1],
                p[2],
                f" θ{i + 1} {math.degrees(show_angles[i]):.1f}°",
                fontsize=7,
                color="#252525",
                zorder=4.0,
                gid=f"angle-label-{i + 1}",
            )
    if show_tip_frame:
        T = scene.tip
        size = 0.4 * float(np.mean(element.segment_lengths))
        for k, c in enumerate(("#e41a1c", "#4daf4a", "#377eb8")):
            ax.quiver(*T[:3, 3], *(size * T[:3, k]), color=c, linewidth=1.5, zorder=4.0)


def _add_legend(ax: Axes3D, element: Element, forces: NDArray[np.float64] | None) -> None:
    """Say which colour is which tendon and face, and what a red line is."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    from ._scene import LOWER_FACE, UPPER_FACE

    handles: list[Any] = []
    for t in range(element.n_tendons):
        name = element.tendons[t].name or f"tendon {t + 1}"
        side = "upper" if element.tendons[t].z > 0 else "lower"
        pulled = forces is not None and forces[t] > 0
        handles.append(
            Line2D(
                [],
                [],
                color=TENDON_COLORS[t % len(TENDON_COLORS)],
                lw=2.0 if pulled or forces is None else 1.0,
                ls="-" if pulled or forces is None else "--",
                label=f"{name} ({side})" if name.startswith("tendon") else f"tendon {t + 1}: {name}",
            )
        )
    handles += [
        Patch(facecolor=UPPER_FACE, edgecolor="#404040", lw=0.5, label="upper face"),
        Patch(facecolor=LOWER_FACE, edgecolor="#404040", lw=0.5, label="lower face"),
        Line2D([], [], color=MELTED, lw=2.0, label="melted line"),
    ]
    # Below the axes, clear of the strip and of the tick labels.
    legend = ax.legend(
        handles=handles,
        fontsize=6,
        loc="upper center",
        bbox_to_anchor=(0.5, -0.16),
        ncol=3,
        frameon=False,
        columnspacing=1.0,
        handlelength=1.6,
    )
    legend.set_gid("legend")


def _separate_labels(ax: Axes3D) -> None:
    """Move a force label off any joint-angle or other force label it would cover.

    The labels are anchored at 3D points (the tendon's end, the joints); after projection two can
    land on each other (the tip's force on the last joint's angle). Each force label that overlaps
    an earlier-placed label is shifted up in steps of its own height until it is clear.
    """
    from matplotlib.transforms import ScaledTranslation
    from mpl_toolkits.mplot3d import proj3d

    texts = [t for t in ax.texts if str(t.get_gid()).startswith(("angle-label-", "force-label-"))]
    if len(texts) < 2:
        return
    fig = ax.figure
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    M = ax.get_proj()

    def extent(t: Any) -> Any:
        # A 3D text's window box at its projected anchor (as Text3D.draw places it).
        x, y, z = t.get_position_3d()
        px, py, _ = proj3d.proj_transform(x, y, z, M)
        old = t._x, t._y
        t._x, t._y = px, py
        try:
            return t.get_window_extent(renderer)
        finally:
            t._x, t._y = old

    placed = [extent(t) for t in texts if str(t.get_gid()).startswith("angle-label-")]
    for t in texts:
        if not str(t.get_gid()).startswith("force-label-"):
            continue
        base = t.get_transform()
        box = extent(t)
        step = box.height / fig.dpi  # inches
        shift = 0.0
        for _ in range(8):
            if not any(box.overlaps(b) for b in placed):
                break
            shift += step
            t.set_transform(base + ScaledTranslation(0.0, shift, fig.dpi_scale_trans))
            box = extent(t)
        placed.append(box)


def _check_view(view: ArrayLike) -> tuple[float, float]:
    """``(elev, azim)`` in degrees, two finite numbers."""
    v = as_float_array(view, "view (elev, azim in degrees)")
    if v.shape != (2,):
        raise InputError(f"view must be (elev, azim) in degrees, got {view!r}")
    return float(v[0]), float(v[1])


def _finish_axes(
    ax: Axes3D, pts: NDArray[np.float64], view: tuple[float, float] | None, title: str | None
) -> None:
    ax.computed_zorder = False  # plates first, then lattice, tendons and labels over them
    ax.set_proj_type("ortho")  # parallel projection: equal lengths look equal everywhere
    _set_equal_limits(ax, pts)
    elev, azim = DEFAULT_VIEW if view is None else _check_view(view)
    ax.view_init(elev=elev, azim=azim)
    # A positive pad keeps each axis label clear of its tick labels.
    ax.set_xlabel("x (mm)", fontsize=8, labelpad=2)
    ax.set_ylabel("y (mm)", fontsize=8, labelpad=2)
    ax.set_zlabel("z (mm)", fontsize=8, labelpad=2)
    ax.tick_params(labelsize=7, pad=0)
    from matplotlib.ticker import MaxNLocator

    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(4))
    if title is not None:
        ax.set_title(title, fontsize=9)


def _describe(element: Element, axes: NDArray[np.int64], forces: NDArray[np.float64] | None) -> str:
    text = "axes (" + ", ".join(str(int(a)) for a in axes) + ")"
    if forces is not None:
        pulls = [
            f"{element.tendons[t].name or f'tendon {t + 1}'} {forces[t]:.3g} N"
            for t in range(element.n_tendons)
            if forces[t] > 0
        ]
        text += ", " + (", ".join(pulls) if pulls else "no force")
    return text


def _render(
    element: Element,
    poses: Poses,
    cut: NDArray[np.int64],
    melted: NDArray[np.int64],
    angles: NDArray[np.float64],
    ax: Axes3D | None,
    *,
    forces: NDArray[np.float64] | None,
    compare: Poses | None,
    compare_cut: NDArray[np.int64] | None,
    obstacles: Sequence[Obstacle],
    show_angles: bool,
    show_tip_frame: bool,
    thickness: bool,
    view: tuple[float, float] | None,
    title: str | None,
    extra_points: NDArray[np.float64] | None = None,
) -> Axes3D:
    ax = _new_3d_axes(ax)
    scene = _scene(element, poses.bodies, poses.tip, cut, melted, thickness)
    pts = [scene.points()]
    for obstacle in obstacles:
        if not isinstance(obstacle, Obstacle):
            raise InputError(
                f"obstacles must hold Obstacle values (Cylinder, Sphere, Box), got {type(obstacle).__name__}"
            )
        pts.append(_draw_obstacle(ax, obstacle))
    if compare is not None:
        assert compare_cut is not None
        ghost = _scene(element, compare.bodies, compare.tip, compare_cut, compare_cut, thickness)
        _draw_scene(ax, element, ghost, None, faded=True)
        pts.append(ghost.points())
    _draw_scene(
        ax, element, scene, forces, show_angles=angles if show_angles else None, show_tip_frame=show_tip_frame
    )
    if extra_points is not None:
        pts.append(extra_points)
    _finish_axes(ax, np.concatenate(pts), view, title)
    _add_legend(ax, element, forces)
    _separate_labels(ax)
    return ax


def plot_configuration(
    element: Element,
    axes: ArrayLike,
    theta: ArrayLike,
    ax: Axes3D | None = None,
    *,
    forces: ArrayLike | None = None,
    frozen: FrozenShape | None = None,
    melted: ArrayLike | None = None,
    compare: tuple[ArrayLike, ArrayLike] | None = None,
    obstacles: Sequence[Obstacle] = (),
    show_angles: bool = True,
    show_tip_frame: bool = False,
    thickness: bool = True,
    view: tuple[float, float] | None = None,
    title: str | None = None,
) -> Axes3D:
    """Draw one configuration of the element in 3D with equal aspect.

    The plates are the rigid bodies cut along the fold lines of ``axes``, placed by
    :func:`selaxis.forward_kinematics` (``p_s = T_s_b @ [p_ref, 1]``); the red lattice lines are the
    melted axes; tendons run as chords on the concave side of a bend and as helices of radius |z|
    over the fold on the convex side (the geodesic wrap; see the module docstring).

    Parameters
    ----------
    element : Element
    axes : array_like of int, shape (N,)
        Axis index per segment (0 solid; a solid segment is drawn cut at its transverse line, about
        which it flexes).
    theta : array_like, shape (N,)
        Joint angles, rad; positive bends the distal part toward +z (upper face concave).
    ax : mpl_toolkits.mplot3d.Axes3D, optional
        Axes to draw on; a new figure if None.
    forces : array_like, shape (m,), optional
        Tendon tensions, N: a pulled tendon (f > 0) is drawn thick and labelled with its force,
        slack ones dashed.
    frozen : FrozenShape, optional
        Frozen reference (successive melting); ``theta`` is measured from it.
    melted : array_like of int, shape (N,), optional
        Lattice lines to draw red (default: ``axes``; 0 marks none on that segment).
    compare : (axes, theta), optional
        A second configuration drawn faded (flat reference, same ``frozen``), for comparison.
    obstacles : sequence of Obstacle (Cylinder, Sphere, Box)
        Drawn translucent, e.g. the pen of :func:`wrap_cylinder`.
    show_angles : bool
        Label each joint with its angle (degrees).
    show_tip_frame : bool
        Draw the tip frame's axes (x red, y green, z blue).
    thickness : bool
        Draw the faces at +-thickness/2 with side walls; otherwise only the mid-surface.
    view : (elev, azim), optional
        Viewing angles in degrees.
    title : str, optional
        Default: the axes and the pulled tendons.

    Returns
    -------
    Axes3D
    """
    ax_sel, th = _check_single(element, axes, theta)
    f = None if forces is None else as_forces(forces, element.n_tendons)
    if f is not None and f.ndim != 1:
        raise InputError(f"forces must have shape ({element.n_tendons},), got shape {f.shape}")
    mel = ax_sel if melted is None else _single_axes(element, melted, "melted")
    poses = forward_kinematics(element, ax_sel, th, frozen=frozen)
    ghost = ghost_cut = None
    if compare is not None:
        try:
            c_axes, c_theta = compare
        except (TypeError, ValueError):
            raise InputError("compare must be an (axes, theta) pair") from None
        ghost_cut, c_th = _check_single(element, c_axes, c_theta)
        ghost = forward_kinematics(element, ghost_cut, c_th, frozen=frozen)
    return _render(
        element,
        poses,
        ax_sel,
        mel,
        th,
        ax,
        forces=f,
        compare=ghost,
        compare_cut=ghost_cut,
        obstacles=obstacles,
        show_angles=show_angles,
        show_tip_frame=show_tip_frame,
        thickness=thickness,
        view=view,
        title=_describe(element, ax_sel, f) if title is None else title,
    )


def _cut_axes(state: MeltState, upto: int) -> NDArray[np.int64]:
    """Fold line each joint is drawn cut along after steps 0..upto: the last axis melted there, or
    the transverse line (index 0) of a joint never melted (a documented drawing choice: a joint
    melted about two different lines in two steps is drawn cut along the later one)."""
    cut = np.zeros(state.element.n_segments, dtype=np.int64)
    for st in state.steps[: upto + 1]:
        cut = np.where(st.axes != 0, st.axes, cut)
    return cut


def _step_index(state: MeltState, step: int) -> int:
    if not isinstance(state, MeltState):
        raise InputError(f"state must be a MeltState, got {type(state).__name__}")
    if not state.steps:
        raise InputError("state has no steps; call state.step(axes, forces) first")
    if state.bend.ndim != 1:
        raise InputError(f"state must be one sequence (batch shape ()), got bend of shape {state.bend.shape}")
    k = len(state.steps)
    if not -k <= step < k:
        raise InputError(f"step must be in {-k} .. {k - 1} (the state has {k} steps), got {step}")
    return step % k


def plot_state(
    state: MeltState,
    step: int = -1,
    ax: Axes3D | None = None,
    *,
    show_previous: bool = True,
    frozen_only: bool = False,
    obstacles: Sequence[Obstacle] = (),
    show_angles: bool = True,
    show_tip_frame: bool = False,
    thickness: bool = True,
    view: tuple[float, float] | None = None,
    title: str | None = None,
) -> Axes3D:
    """Draw the shape after one step of successive melting (docs/model.md, "Successive melting").

    The lattice lines melted in that step are red and its pulled tendons are thick; the shape
    before the step is drawn faded. Each joint is cut along the last line melted there so far (a
    joint never melted along its transverse line); angle labels give the summed bend.

    Parameters
    ----------
    state : MeltState
        One sequence (batch shape ()), with at least one step.
    step : int
        Which step's result to draw (0-based, negative from the end).
    ax : Axes3D, optional
    show_previous : bool
        Draw the shape before the step faded.
    frozen_only : bool
        Draw the frozen result of the step without its forces and melted lines (the shape kept once
        the lattice has cooled and the tendons are released).
    obstacles, show_angles, show_tip_frame, thickness, view, title
        As in :func:`plot_configuration`.

    Returns
    -------
    Axes3D
    """
    k = _step_index(state, step)
    el = state.element
    st = state.steps[k]
    cut = _cut_axes(state, k)
    # The flat strip before step 1 needs no ghost; later steps show the shape they started from.
    prev = state.steps[k - 1].poses if show_previous and not frozen_only and k > 0 else None
    melted = np.zeros_like(cut) if frozen_only else st.axes
    forces = None if frozen_only else st.forces
    if title is None:
        title = "frozen shape" if frozen_only else f"step {k + 1}: " + _describe(el, st.axes, st.forces)
    return _render(
        el,
        st.poses,
        cut,
        melted,
        st.bend,
        ax,
        forces=forces,
        compare=prev,
        compare_cut=_cut_axes(state, k - 1) if k > 0 else cut,
        obstacles=obstacles,
        show_angles=show_angles,
        show_tip_frame=show_tip_frame,
        thickness=thickness,
        view=view,
        title=title,
    )


def plot_sequence(
    state: MeltState,
    axs: Sequence[Axes3D] | None = None,
    *,
    final: bool = True,
    final_view: tuple[float, float] = (0.0, -90.0),
    **kwargs: Any,
) -> list[Axes3D]:
    """Successive melting as a row of panels: one per step, then the frozen result side-on.

    Parameters
    ----------
    state : MeltState
        One sequence with at least one step.
    axs : sequence of Axes3D, optional
        One per step (plus one if ``final``); a new figure if None.
    final : bool
        Add a panel with the combined frozen shape, seen along -y by default (the x-z plane), where
        a two-direction bend reads as an S.
    final_view : (elev, azim)
        Viewing angles of that panel, degrees.
    **kwargs
        Passed to :func:`plot_state`.

    Returns
    -------
    list of Axes3D
    """
    import matplotlib.pyplot as plt

    _step_index(state, -1)
    n = len(state.steps) + (1 if final else 0)
    if axs is None:
        fig = plt.figure(figsize=(4.2 * n, 4.2))
        axs = [fig.add_subplot(1, n, i + 1, projection="3d") for i in range(n)]
    elif len(axs) != n:
        raise InputError(
            f"axs must hold {n} 3D Axes (one per step{' and the final shape' if final else ''}), "
            f"got {len(axs)}"
        )
    out = [plot_state(state, k, axs[k], **kwargs) for k in range(len(state.steps))]
    if final:
        kw = {key: v for key, v in kwargs.items() if key not in ("view", "title", "show_previous")}
        last = plot_state(
            state, -1, axs[-1], frozen_only=True, view=final_view, title="combined frozen shape", **kw
        )
        if abs(final_view[0]) < 1.0 and abs(abs(final_view[1]) - 90.0) < 1.0:
            # Seen along y, the y ticks collapse onto one point.
            last.set_yticks([])
            last.set_ylabel("")
        out.append(last)
    return out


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
    if isinstance(tendon, bool) or not isinstance(tendon, (int, np.integer)):
        raise InputError(f"tendon must be an integer index, got {tendon!r}")
    if not 0 <= tendon < element.n_tendons:
        raise InputError(f"tendon must be in 0 .. {element.n_tendons - 1}, got {tendon}")
    if not (math.isfinite(force_max) and force_max > 0):
        raise InputError(f"force_max must be a finite positive number (N), got {force_max!r}")
    if n_points < 2:
        raise InputError(f"n_points must be at least 2, got {n_points}")
    f = np.linspace(0.0, force_max, int(n_points))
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
    ax: Axes | None = None,
    *,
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
