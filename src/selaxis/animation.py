"""Animations (GIF) of a force ramp or a melt sequence, drawn like :mod:`selaxis.plotting`.

Conventions (``docs/conventions.md``): mm, N, rad inside, degrees in labels. matplotlib is
imported lazily; save the returned animation with ``anim.save("ramp.gif", writer="pillow")``.
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import pairwise
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from ._arrays import positive_number, single_forces, whole_number
from ._errors import InputError
from ._scene import _scene
from .geometry import Element
from .kinematics import Memory, forward_kinematics
from .outlines import _cut_axes, _single_axes
from .plotting._draw import _describe, _render, _set_equal_limits
from .sequences import MeltState, _states, _step_pairs
from .statics import forward_statics
from .tendons import ConvexModel

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.animation import FuncAnimation

__all__ = ["animate_force_ramp", "animate_sequence"]


def _animate(
    frames: list[dict[str, Any]],
    element: Element,
    fig: Any,
    interval_ms: float,
    obstacles: Sequence[Any] = (),
) -> FuncAnimation:
    """Animation over precomputed frames (keyword sets of :func:`_render`) with fixed limits."""
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation

    if fig is None:
        fig = plt.figure(figsize=(5.0, 4.2))
    # Room below the axes for the legend (a GIF is saved without a tight bounding box).
    fig.subplots_adjust(bottom=0.2, top=0.95)
    ax = fig.add_subplot(projection="3d")
    # Each frame's scene, made once: its points fix the limits of all frames, then it is drawn.
    scenes = [
        _scene(element, fr["poses"].bodies, fr["poses"].tip, fr["cut"], fr["melted"], True) for fr in frames
    ]
    allpts = np.concatenate([s.points() for s in scenes])

    def draw(k: int) -> list[Any]:
        # The limits are the same in every frame, so the axes stay (their ticks, panes and axis
        # labels are made once, not again after a clear): only the last frame's artists go.
        for artist in [*ax.collections, *ax.lines, *ax.texts, *ax.patches]:
            artist.remove()
        fr = frames[k]
        _render(
            element,
            fr["poses"],
            fr["cut"],
            fr["melted"],
            fr["angles"],
            ax,
            forces=fr["forces"],
            compare=None,
            compare_cut=None,
            obstacles=obstacles,
            show_angles=True,
            show_tip_frame=False,
            thickness=True,
            view=None,
            title=fr["title"],
            extra_points=allpts,
            scene=scenes[k],
        )
        _set_equal_limits(ax, allpts)
        return []

    def first() -> list[Any]:
        # Saving draws every frame after this, the first one included: draw it here only for a
        # figure shown on screen.
        return [] if fig.canvas.is_saving() else draw(0)

    class _Animation(FuncAnimation):
        def save(self, *args: Any, **kwargs: Any) -> None:
            """:meth:`FuncAnimation.save`, each frame drawn once: after drawing a frame the
            animation asks the canvas for an idle redraw, which on Agg is a full second draw
            before the one that grabs the frame."""
            canvas = fig.canvas
            canvas.draw_idle = lambda *a, **k: None  # type: ignore[method-assign]
            try:
                super().save(*args, **kwargs)
            finally:
                del canvas.draw_idle

    return _Animation(fig, draw, frames=len(frames), init_func=first, interval=interval_ms, blit=False)


def animate_force_ramp(
    element: Element,
    axes: ArrayLike,
    forces: ArrayLike,
    *,
    n_frames: int = 24,
    fig: Any = None,
    interval_ms: float = 100.0,
    convex: ConvexModel = "wrap",
) -> FuncAnimation:
    """Animation of the equilibrium shape as the tendon forces ramp from 0 to ``forces``.

    Save it with ``anim.save("ramp.gif", writer=matplotlib.animation.PillowWriter(fps=10))``.

    Parameters
    ----------
    element : Element
    axes : array_like of int, shape (N,)
    forces : array_like, shape (m,)
        Final tendon tensions, N; frame k applies ``k / (n_frames - 1) * forces``.
    n_frames : int
    fig : Figure, optional
    interval_ms : float
        Delay between frames when shown on screen, ms (> 0).
    convex : {"wrap", "arc", "chord"}
        Span model of the convex side (as in ``forward_statics``).

    Returns
    -------
    matplotlib.animation.FuncAnimation
    """
    interval_ms = positive_number("interval_ms", interval_ms, "ms")
    ax_sel = _single_axes(element, axes)
    f = single_forces(forces, element.n_tendons)
    ramp = np.linspace(0.0, 1.0, whole_number("n_frames", n_frames, 2))[:, None] * f
    eq = forward_statics(element, ax_sel, ramp, convex=convex)
    frames = []
    for k in range(len(ramp)):
        frames.append(
            {
                "poses": forward_kinematics(element, ax_sel, eq.theta[k]),
                "cut": ax_sel,
                "melted": ax_sel,
                "angles": eq.theta[k],
                "forces": ramp[k],
                "title": _describe(element, ax_sel, ramp[k]),
            }
        )
    return _animate(frames, element, fig, interval_ms)


def _sequence_frames(
    element: Element,
    steps: Sequence[tuple[ArrayLike, ArrayLike]],
    frames_per_step: int,
    convex: ConvexModel,
    memory: Memory = "reference",
) -> list[dict[str, Any]]:
    """Frames of a melt sequence: in each step the forces ramp up from the previous frozen shape."""
    n_ramp = whole_number("frames_per_step", frames_per_step, 2)
    checked = [
        (
            _single_axes(element, axes, f"steps[{k}] axes"),
            single_forces(forces, element.n_tendons, f"steps[{k}] forces"),
        )
        for k, axes, forces in _step_pairs(steps)
    ]
    if not checked:
        raise InputError("steps must hold at least one (axes, forces) pair")
    states = pairwise(_states(MeltState(element, convex=convex, memory=memory), checked))
    frames: list[dict[str, Any]] = []
    for k, ((state, nxt), (ax_sel, f)) in enumerate(zip(states, checked, strict=True)):
        ramp = np.linspace(0.0, 1.0, n_ramp)[:, None] * f
        eq = forward_statics(
            element,
            ax_sel,
            ramp,
            frozen=state.frozen,
            convex=convex,  # type: ignore[arg-type]
            rest=state.rest(ax_sel),
        )
        cut = _cut_axes(nxt, k)
        for j in range(len(ramp)):
            frames.append(
                {
                    "poses": forward_kinematics(element, ax_sel, eq.theta[j], frozen=state.frozen),
                    "cut": cut,
                    "melted": ax_sel,
                    "angles": state.bend + eq.theta[j],
                    "forces": ramp[j],
                    "title": f"step {k + 1}: " + _describe(element, ax_sel, ramp[j]),
                }
            )
    return frames


def animate_sequence(
    element: Element,
    steps: Sequence[tuple[ArrayLike, ArrayLike]],
    *,
    frames_per_step: int = 12,
    convex: ConvexModel = "wrap",
    fig: Any = None,
    interval_ms: float = 100.0,
    memory: Memory = "reference",
) -> FuncAnimation:
    """Animation of a melt sequence: in each step the force ramps up from the previous frozen shape.

    Parameters
    ----------
    element : Element
    steps : sequence of (axes, forces)
        As for :func:`selaxis.sequences.run_sequence`.
    frames_per_step : int
    convex : {"wrap", "arc", "chord"}
    fig : Figure, optional
    interval_ms : float
    memory : {"reference", "cast"}
        The cooled joints' memory model, see :class:`~selaxis.sequences.MeltState`.

    Returns
    -------
    matplotlib.animation.FuncAnimation
    """
    interval_ms = positive_number("interval_ms", interval_ms, "ms")
    frames = _sequence_frames(element, steps, frames_per_step, convex, memory)
    return _animate(frames, element, fig, interval_ms)
