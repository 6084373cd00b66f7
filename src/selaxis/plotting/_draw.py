"""Drawing a configuration's scene (:mod:`selaxis._scene`) into a matplotlib 3D Axes.

Shared by the configuration figures (:mod:`selaxis.plotting._configuration`), the animations
(:mod:`selaxis.animation`) and the simulated motions (:mod:`selaxis.dynamics`). Angles are in rad
here; matplotlib's ``view_init`` gets degrees at the last call.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._arrays import as_float_array, boolean
from .._errors import InputError
from .._scene import LOWER_FACE, UPPER_FACE, _Scene, _scene, occluded, resample, view_direction
from ..geometry import Element
from ..kinematics import Poses
from ..obstacles import Obstacle

if TYPE_CHECKING:  # pragma: no cover
    from mpl_toolkits.mplot3d.axes3d import Axes3D

MELTED = "#d62728"
LATTICE = "#737373"
TENDON_COLORS = ("#08519c", "#006d2c", "#54278f", "#8c510a")
#: Default view (elev, azim), rad: from above, in front of the strip and a little to its left.
DEFAULT_VIEW = (math.radians(38.0), math.radians(-105.0))
#: Tendons are tested for visibility on pieces of at most this length, mm.
VISIBILITY_STEP = 0.5
#: Opacity of a tendon piece hidden behind the strip (drawn dotted).
HIDDEN_ALPHA = 0.4


def _new_3d_axes(ax: Axes3D | None) -> Axes3D:
    """``ax`` if it is a 3D Axes, a new figure's 3D Axes if None."""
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
    """The obstacle's surface, translucent grey; returns its points (k, 3) for the limits."""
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
    toward: NDArray[np.float64] | None = None,
) -> None:
    """Artists of one scene: plates, lattice lines, tendons (hidden pieces dotted, seen from
    ``toward``, the unit vector to the viewer), labels and the tip frame; ``faded`` draws the
    plates only, pale (a comparison shape)."""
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
        _draw_tendon(ax, element, scene, t, path, forces, toward)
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


def _nan_runs(points: NDArray[np.float64], keep: NDArray[np.bool_]) -> NDArray[np.float64]:
    """The pieces ``points[j]``-``points[j + 1]`` with ``keep[j]``, as one polyline with NaN rows
    between runs (matplotlib breaks a line at NaN), shape (k', 3); empty if nothing is kept."""
    out: list[NDArray[np.float64]] = []
    j = 0
    while j < len(keep):
        if not keep[j]:
            j += 1
            continue
        k = j
        while k < len(keep) and keep[k]:
            k += 1
        if out:
            out.append(np.full((1, 3), np.nan))
        out.append(points[j : k + 1])
        j = k
    return np.concatenate(out) if out else np.zeros((0, 3))


def tendon_visibility(
    scene: _Scene, path: NDArray[np.float64], toward: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """The tendon polyline resampled to :data:`VISIBILITY_STEP` and, per piece, whether the strip
    hides it from the viewer (its midpoint tested by :func:`selaxis._scene.occluded`).

    Returns
    -------
    points : ndarray, shape (k, 3)
    hidden : ndarray of bool, shape (k - 1,)
    """
    pts = resample(path, VISIBILITY_STEP)
    return pts, occluded(0.5 * (pts[1:] + pts[:-1]), scene.faces, toward)


def _draw_tendon(
    ax: Axes3D,
    element: Element,
    scene: _Scene,
    t: int,
    path: NDArray[np.float64],
    forces: NDArray[np.float64] | None,
    toward: NDArray[np.float64] | None,
) -> None:
    """Tendon t: its visible pieces over the plates (gid ``tendon-<t+1>``; a pulled tendon thick,
    a slack one dashed), the pieces behind the strip dotted and faded (``tendon-<t+1>-hidden``),
    its fixation points and, if pulled, its force."""
    color = TENDON_COLORS[t % len(TENDON_COLORS)]
    pulled = forces is not None and forces[t] > 0
    width = 2.6 if pulled else 1.0
    if toward is None:
        pts, hidden = path, np.zeros(len(path) - 1, dtype=bool)
    else:
        pts, hidden = tendon_visibility(scene, path, toward)
    name = element.tendons[t].name or f"tendon {t + 1}"
    for run, gid, style in (
        (_nan_runs(pts, ~hidden), f"tendon-{t + 1}", "-" if pulled or forces is None else "--"),
        (_nan_runs(pts, hidden), f"tendon-{t + 1}-hidden", ":"),
    ):
        behind = gid.endswith("hidden")
        (line,) = ax.plot(
            run[:, 0],
            run[:, 1],
            run[:, 2],
            color=color,
            linewidth=max(0.8, 0.6 * width) if behind else width,
            linestyle=style,
            alpha=HIDDEN_ALPHA if behind else (1.0 if pulled or forces is None else 0.7),
            # Behind the strip: over the plates (so it is seen, faded) but under the lattice lines.
            zorder=1.5 if behind else 3.0,
            label=f"{name}: {forces[t]:.3g} N" if forces is not None and not behind else None,
        )
        line.set_gid(gid)
    fx = scene.fixations[t]
    fx_hidden = np.zeros(len(fx), dtype=bool) if toward is None else occluded(fx, scene.faces, toward)
    for sel, alpha in ((~fx_hidden, 1.0), (fx_hidden, HIDDEN_ALPHA)):
        if sel.any():
            ax.scatter(
                fx[sel, 0],
                fx[sel, 1],
                fx[sel, 2],
                color=color,
                alpha=alpha,
                s=10 if pulled else 5,
                depthshade=False,
                zorder=3.1 if alpha == 1.0 else 1.6,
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


def _add_legend(ax: Axes3D, element: Element, forces: NDArray[np.float64] | None) -> None:
    """Say which colour is which tendon and face, and what a red line is."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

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
        Line2D([], [], color="#404040", lw=1.2, ls=":", alpha=0.7, label="tendon behind the strip"),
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


def check_view(view: ArrayLike | None) -> tuple[float, float]:
    """``(elev, azim)`` in rad (:data:`DEFAULT_VIEW` if None), two finite numbers.

    Angles are radians inside the package (degrees only at the CLI edge): a pair beyond
    ``|elev| <= pi`` or ``|azim| <= 2 pi`` is refused, as it is almost surely given in degrees.
    """
    if view is None:
        return DEFAULT_VIEW
    v = as_float_array(view, "view (elev, azim in rad)")
    if v.shape != (2,):
        raise InputError(f"view must be (elev, azim) in rad, got {view!r}")
    if abs(v[0]) > math.pi or abs(v[1]) > 2 * math.pi:
        raise InputError(
            f"view must be (elev, azim) in rad with |elev| <= pi and |azim| <= 2 pi, got "
            f"({v[0]:g}, {v[1]:g}); degrees? pass numpy.radians(view)"
        )
    return float(v[0]), float(v[1])


def _finish_axes(ax: Axes3D, pts: NDArray[np.float64], view: tuple[float, float], title: str | None) -> None:
    """Orthographic projection at ``view`` (elev, azim in rad), equal mm scale, labels, title."""
    ax.computed_zorder = False  # plates first, then lattice, tendons and labels over them
    ax.set_proj_type("ortho")  # parallel projection: equal lengths look equal everywhere
    _set_equal_limits(ax, pts)
    ax.view_init(elev=math.degrees(view[0]), azim=math.degrees(view[1]))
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
    """Title text: the axes and the pulled tendons with their forces."""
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
    scene: _Scene | None = None,
) -> Axes3D:
    """Draw the configuration ``poses`` cut along ``cut`` (optionally a faded ``compare`` shape
    and obstacles) and finish the axes: the one drawing path of every 3D figure and animation.
    ``scene`` is that configuration's scene if the caller has made it already."""
    show_angles = boolean("show_angles", show_angles)
    show_tip_frame = boolean("show_tip_frame", show_tip_frame)
    thickness = boolean("thickness", thickness)
    ax = _new_3d_axes(ax)
    if scene is None:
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
    elev_azim = check_view(view)
    _draw_scene(
        ax,
        element,
        scene,
        forces,
        show_angles=angles if show_angles else None,
        show_tip_frame=show_tip_frame,
        toward=view_direction(*elev_azim),
    )
    if extra_points is not None:
        pts.append(extra_points)
    _finish_axes(ax, np.concatenate(pts), elev_azim, title)
    _add_legend(ax, element, forces)
    _separate_labels(ax)
    return ax
