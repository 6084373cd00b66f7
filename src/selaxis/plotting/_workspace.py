"""Workspace figures: where the tip goes in each melting mode (:mod:`selaxis.workspace`).

The sweeps hold tens of thousands of tip positions; a scatter of them hides the smaller modes and
says nothing about density. These figures draw instead, per mode (docs/figures.md, "Workspace"):

* projected on a coordinate plane, the *density*: the plane is cut into square cells of the
  result's voxel side, and each cell reached by the mode is shaded in its colour with an opacity
  that grows with the logarithm of the number of configurations whose tip lies in that cell (0.15
  for one, 0.85 for the mode's most visited cell); the projection's convex hull is outlined;
* in 3D, the convex hull of the tip positions, translucent and shaded.

Modes are drawn largest first, so the smaller ones stay on top. :func:`workspace_figure` puts the
three projections beside a bar chart of each mode's figure of merit (occupied voxels), with a
legend of the voxel and configuration counts.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .._arrays import positive_number
from .._errors import InputError
from ..workspace import WorkspaceResult

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

#: Colour of each melting mode.
MODE_COLOURS = {"simultaneous": "#e6550d", "selective": "#3182bd", "successive": "#31a354"}
#: Coordinate plane of each projection: the indices of its horizontal and vertical axes.
PROJECTIONS = {"xy": (0, 1), "xz": (0, 2), "yz": (1, 2)}
#: Opacity of a cell reached once, and of the mode's most visited cell (log scale between).
ALPHA_RANGE = (0.15, 0.85)


def _as_results(results: object) -> list[WorkspaceResult]:
    """One result or a non-empty sequence of them, as a list."""
    if isinstance(results, WorkspaceResult):
        results = [results]
    if isinstance(results, Sequence) and results and all(isinstance(r, WorkspaceResult) for r in results):
        if not any(r.n_configurations for r in results):
            raise InputError("results hold no tip positions (every equilibrium was dropped)")
        return list(results)
    raise InputError(
        f"results must be a WorkspaceResult or a non-empty sequence of them, got {results!r:.80}"
    )


def _colour(mode: str) -> str:
    return MODE_COLOURS.get(mode, "#636363")


def mode_label(result: WorkspaceResult) -> str:
    """Legend text of one mode: its voxel count (figure of merit) and its configurations."""
    return (
        f"{result.mode}: {result.figure_of_merit:,} voxels of {result.resolution:g} mm, "
        f"{result.n_configurations:,} configurations"
    )


def cell_counts(
    points: NDArray[np.float64], cell: float, origin: NDArray[np.float64], shape: tuple[int, int]
) -> NDArray[np.int64]:
    """Configurations per square cell: ``counts[a, b]`` is the number of points (k, 2) with
    ``floor((p - origin) / cell) == (a, b)``, shape ``shape``."""
    idx = np.floor((points - origin) / cell).astype(np.int64)
    counts = np.zeros(shape, dtype=np.int64)
    np.add.at(counts, (idx[:, 0], idx[:, 1]), 1)
    return counts


def _grid(
    results: list[WorkspaceResult], dims: tuple[int, int], cell: float
) -> tuple[NDArray[np.float64], tuple[int, int]]:
    """Origin (a multiple of ``cell``) and shape of one cell grid covering every mode's projection."""
    pts = np.concatenate([r.tip_position[:, dims] for r in results])
    lo = np.floor(pts.min(axis=0) / cell) * cell
    n = np.floor((pts.max(axis=0) - lo) / cell).astype(int) + 1
    return lo, (int(n[0]), int(n[1]))


def _hull_2d(points: NDArray[np.float64]) -> NDArray[np.float64] | None:
    """Closed convex hull polygon (k + 1, 2) of points (n, 2); None if they span no area."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(points)
    except (QhullError, ValueError):
        return None
    v = points[hull.vertices]
    return np.vstack([v, v[:1]])


def _draw_density(ax: Axes, results: list[WorkspaceResult], projection: str, cell: float) -> None:
    from matplotlib.colors import to_rgba

    dims = PROJECTIONS[projection]
    lo, shape = _grid(results, dims, cell)
    extent = (lo[0], lo[0] + shape[0] * cell, lo[1], lo[1] + shape[1] * cell)
    for res in sorted(results, key=lambda r: -r.n_configurations):
        if not res.n_configurations:
            continue  # a mode with nothing to draw keeps its line in the legend
        p = res.tip_position[:, dims]
        counts = cell_counts(p, cell, lo, shape)
        top = counts.max()
        level = np.log(np.maximum(counts, 1)) / np.log(top) if top > 1 else np.ones(shape)
        rgba = np.zeros((*shape, 4))
        rgba[..., :3] = to_rgba(_colour(res.mode))[:3]
        a0, a1 = ALPHA_RANGE
        rgba[..., 3] = np.where(counts > 0, a0 + (a1 - a0) * level, 0.0)
        # imshow takes rows as the vertical axis: transpose (a, b) -> (b, a).
        image = ax.imshow(
            rgba.transpose(1, 0, 2), extent=extent, origin="lower", interpolation="nearest", zorder=1.0
        )
        image.set_gid(f"density-{res.mode}")
        hull = _hull_2d(p)
        if hull is not None:
            (line,) = ax.plot(hull[:, 0], hull[:, 1], color=_colour(res.mode), lw=1.0, zorder=2.0)
            line.set_gid(f"hull-{res.mode}")
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_aspect("equal")


def _draw_hulls_3d(ax: Any, results: list[WorkspaceResult]) -> None:
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection
    from scipy.spatial import ConvexHull, QhullError

    allp = np.concatenate([r.tip_position for r in results])
    for res in sorted(results, key=lambda r: -r.n_configurations):
        p = res.tip_position
        if not len(p):
            continue
        try:
            hull = ConvexHull(p)
        except (QhullError, ValueError):
            # A flat or tiny cloud spans no volume: draw its points (there are few).
            dots = ax.scatter(p[:, 0], p[:, 1], p[:, 2], s=4, color=_colour(res.mode), depthshade=False)
            dots.set_gid(f"hull-{res.mode}")
            continue
        tris = p[hull.simplices]
        # Shaded by a light from the upper left, so the hull reads as a solid; no edges (a hull of
        # many thousand points has thousands of facets).
        surf = Poly3DCollection(
            tris,
            facecolors=_colour(res.mode),
            edgecolors=_colour(res.mode),
            linewidths=0.0,
            alpha=0.12,
            shade=True,
        )
        surf.set_gid(f"hull-{res.mode}")
        ax.add_collection3d(surf, autolim=False)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(tuple(float(v) for v in np.maximum(hi - lo, 1e-3)))
    ax.set_zlabel("z (mm)")


def plot_workspace(
    results: WorkspaceResult | Sequence[WorkspaceResult],
    *,
    ax: Axes | None = None,
    projection: str = "3d",
    cell: float | None = None,
) -> Axes:
    """Where the tip goes, one colour per mode: hulls in 3D, or density and hull on a plane.

    Parameters
    ----------
    results : WorkspaceResult or sequence of them
        Drawn largest first (by number of configurations), so smaller modes stay visible.
    ax : matplotlib Axes, optional
        A 3D Axes for ``"3d"``, a 2D Axes for a plane; a new figure if None.
    projection : {"3d", "xy", "xz", "yz"}
        ``"3d"``: the convex hull of each mode's tip positions (mm), translucent. A plane: each
        cell of side ``cell`` reached by a mode shaded with opacity growing as
        ``log(count) / log(max count)`` from 0.15 (one) to 0.85, and the projection's convex hull
        outlined (gids ``density-<mode>`` and ``hull-<mode>``).
    cell : float, optional
        Cell side of the density, mm (default: the first result's voxel side).

    Returns
    -------
    Axes
    """
    if projection != "3d" and projection not in PROJECTIONS:
        raise InputError(f"projection must be '3d', 'xy', 'xz' or 'yz', got {projection!r}")
    res = _as_results(results)
    side = res[0].resolution if cell is None else positive_number("cell", cell, "mm")
    import matplotlib.pyplot as plt

    if ax is None:
        fig = plt.figure(figsize=(5.0, 4.0))
        ax = fig.add_subplot(projection="3d") if projection == "3d" else fig.add_subplot()
    elif (getattr(ax, "name", "") == "3d") != (projection == "3d"):
        kind = "3D" if projection == "3d" else "2D"
        raise InputError(f"ax must be a {kind} Axes for projection {projection!r}")
    if projection == "3d":
        _draw_hulls_3d(ax, res)
    else:
        _draw_density(ax, res, projection, side)
    i, j = PROJECTIONS.get(projection, (0, 1))
    ax.set_xlabel(f"{'xyz'[i]} (mm)")
    ax.set_ylabel(f"{'xyz'[j]} (mm)")
    return ax


def _draw_counts(ax: Axes, results: list[WorkspaceResult]) -> None:
    """The figure of merit of each mode as a bar, labelled with its count and its ratio to the first."""
    first = results[0].figure_of_merit
    for k, r in enumerate(results):
        (bar,) = ax.bar(k, r.figure_of_merit, color=_colour(r.mode), alpha=0.8, width=0.6)
        bar.set_gid(f"count-{r.mode}")
        ratio = f"\n{r.figure_of_merit / first:.1f} × {results[0].mode}" if k and first else ""
        ax.annotate(
            f"{r.figure_of_merit:,}{ratio}",
            (k, r.figure_of_merit),
            textcoords="offset points",
            xytext=(0, 3),
            ha="center",
            va="bottom",
            fontsize=8,
        )
    ax.set_xticks(range(len(results)), [r.mode for r in results], fontsize=8)
    ax.set_ylabel(f"occupied {results[0].resolution:g} mm voxels")
    ax.set_ylim(0, 1.25 * max(r.figure_of_merit for r in results))
    ax.set_title("figure of merit (tip paths)", fontsize=9)


def workspace_figure(results: WorkspaceResult | Sequence[WorkspaceResult]) -> Figure:
    """Four panels: each mode's figure of merit (occupied voxels) as a bar, and the modes'
    densities and hulls on the xy, xz and yz planes (:func:`plot_workspace`), with a legend of the
    voxel and configuration counts below. ``plot_workspace(results)`` draws the 3D hulls."""
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    res = _as_results(results)
    fig = plt.figure(figsize=(9.0, 8.0))
    _draw_counts(fig.add_subplot(2, 2, 1), res)
    for k, name in enumerate(PROJECTIONS, start=2):
        ax = plot_workspace(res, ax=fig.add_subplot(2, 2, k), projection=name)
        ax.set_title(f"projected on {name}", fontsize=9)
    handles = [
        Patch(facecolor=_colour(r.mode), edgecolor=_colour(r.mode), alpha=0.6, label=mode_label(r))
        for r in res
    ]
    legend = fig.legend(handles=handles, loc="lower center", ncol=1, frameon=False, fontsize=9)
    legend.set_gid("legend")
    r0 = res[0]
    fig.suptitle(
        f"Tip workspace, forces up to {r0.force_max:g} N; shading: configurations per "
        f"{r0.resolution:g} mm cell (log scale), outline: convex hull",
        fontsize=10,
    )
    fig.tight_layout(rect=(0.0, 0.03 + 0.03 * len(res), 1.0, 0.96))
    return fig
