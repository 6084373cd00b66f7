"""Configuration figures: one shape (:func:`plot_configuration`), one step of successive melting
(:func:`plot_state`) and a whole sequence as a row of panels (:func:`plot_sequence`)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from .._arrays import boolean, single_forces
from .._errors import InputError
from ..geometry import Element
from ..kinematics import FrozenShape, forward_kinematics
from ..obstacles import Obstacle
from ..outlines import _check_single, _cut_axes, _single_axes
from ..sequences import MeltState
from ._draw import _describe, _render

if TYPE_CHECKING:  # pragma: no cover
    from mpl_toolkits.mplot3d.axes3d import Axes3D

#: View (elev, azim) of the final panel of :func:`plot_sequence`, rad: side-on, the x-z plane.
SIDE_VIEW = (0.0, -0.5 * np.pi)


def plot_configuration(
    element: Element,
    axes: ArrayLike,
    theta: ArrayLike,
    *,
    ax: Axes3D | None = None,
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
        Viewing angles in rad (default :data:`~selaxis.plotting._draw.DEFAULT_VIEW`, 38 and -105
        deg); tendon pieces behind the strip from this view are drawn dotted (docs/figures.md).
    title : str, optional
        Default: the axes and the pulled tendons.

    Returns
    -------
    Axes3D
    """
    ax_sel, th = _check_single(element, axes, theta)
    f = None if forces is None else single_forces(forces, element.n_tendons)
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


def _step_index(state: MeltState, step: int) -> int:
    """``step`` as a 0-based index into one sequence's steps, validated."""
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
    *,
    ax: Axes3D | None = None,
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
    show_previous = boolean("show_previous", show_previous)
    frozen_only = boolean("frozen_only", frozen_only)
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
    *,
    axs: Sequence[Axes3D] | None = None,
    final: bool = True,
    final_view: tuple[float, float] = SIDE_VIEW,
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
        Viewing angles of that panel, rad.
    **kwargs
        Passed to :func:`plot_state`.

    Returns
    -------
    list of Axes3D
    """
    import matplotlib.pyplot as plt

    _step_index(state, -1)
    final = boolean("final", final)
    n = len(state.steps) + (1 if final else 0)
    if axs is None:
        fig = plt.figure(figsize=(4.2 * n, 4.2))
        axs = [fig.add_subplot(1, n, i + 1, projection="3d") for i in range(n)]
    elif len(axs) != n:
        raise InputError(
            f"axs must hold {n} 3D Axes (one per step{' and the final shape' if final else ''}), "
            f"got {len(axs)}"
        )
    out = [plot_state(state, k, ax=axs[k], **kwargs) for k in range(len(state.steps))]
    if final:
        kw = {key: v for key, v in kwargs.items() if key not in ("view", "title", "show_previous")}
        last = plot_state(
            state, -1, ax=axs[-1], frozen_only=True, view=final_view, title="combined frozen shape", **kw
        )
        if abs(final_view[0]) < 0.02 and abs(abs(final_view[1]) - 0.5 * np.pi) < 0.02:
            # Seen along y, the y ticks collapse onto one point.
            last.set_yticks([])
            last.set_ylabel("")
        out.append(last)
    return out
