"""Successive melting (docs/model.md): melt, load, cool, release, and carry on from the frozen shape.

Each step melts an axis selection, applies tendon forces and finds the equilibrium from the
current reference. The lattice then cools with the load still on, and the load is released:

* only the joints melted in the step freeze; a solid joint's flex is elastic and springs back;
* ``memory="reference"`` (default, the paper's: "each time a segment is deformed and then cooled,
  the reference configuration ... must be updated"): a cooled joint keeps the angle it froze at,
  which becomes part of the reference for the next step;
* ``memory="cast"``: the silicone remembers its cast (flat) shape. The solid stiffness is silicone
  plus lattice, ``k_solid = k_melt + k_lattice``, and the lattice freezes stress-free at the cooled
  angle, so on release a cooled joint springs back by ``k_melt / k_solid`` of its summed bend, and
  a re-melted joint is pulled toward flat by its melted stiffness.

Later twists are taken in the frozen reference (an axis is carried by the body on its proximal
side) and each step's angles are measured from it. See docs/model.md, "Successive melting".
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field, fields
from typing import Any, get_args

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._arrays import as_forces, as_items, boolean, one_of
from ._errors import InputError
from .geometry import Element, _check_element, as_axes
from .gravity import one_gravity
from .kinematics import FrozenShape, Memory, Poses, _poses, forward_kinematics
from .statics import TOL, Equilibrium, Method, forward_statics
from .tendons import ConvexModel, _check_convex

__all__ = ["MeltStep", "MeltState", "run_sequence"]


@dataclass(frozen=True)
class MeltStep:
    """One step of a melt sequence and what it produced.

    Attributes
    ----------
    axes : ndarray of int, shape (..., N)
        Axes melted in this step (0: solid).
    forces : ndarray, shape (..., m)
        Tendon tensions of this step, N.
    equilibrium : Equilibrium
        The step's equilibrium under load; ``equilibrium.theta`` is relative to the step's
        reference.
    poses : Poses
        Body and tip poses under the step's load (before cooling and release).
    bend : ndarray, shape (..., N)
        Summed angle of every joint after cooling and release, rad (the state's ``bend``).
    """

    axes: NDArray[np.int64]
    forces: NDArray[np.float64]
    equilibrium: Equilibrium
    poses: Poses
    bend: NDArray[np.float64]

    @property
    def theta(self) -> NDArray[np.float64]:
        """Angles of this step relative to its reference, rad, shape (..., N)."""
        return self.equilibrium.theta


@dataclass(frozen=True)
class MeltState:
    """The element's shape after a sequence of melt-load-cool steps (immutable).

    ``MeltState(element)`` is the flat strip; ``state.step(axes, forces)`` returns the state after
    one more step (melt, load, cool, release). Batch shapes broadcast through the steps, so a batch
    of sequences is one state.

    Parameters
    ----------
    element : Element
    frozen : FrozenShape, optional
        The current reference (default flat).
    steps : tuple of MeltStep
    convex : {"arc", "chord"}
    method : {"energy", "fixed-point"}
    memory : {"reference", "cast"}
        How a cooled joint remembers its shape (module docstring): ``"reference"`` (default, the
        paper's) keeps the cooled angle; ``"cast"`` springs back by ``k_melt / k_solid`` on
        release and pulls a re-melted joint toward flat. ``"cast"`` needs every melted stiffness
        below its segment's solid stiffness (``k_lattice > 0``).
    gravity : tuple of float, optional
        m/s^2, in the base frame, for every step (None: weightless, the paper's model).
    self_contact : bool
        True (default): bodies are slabs of ``element.thickness`` that must not interpenetrate,
        and a step whose equilibrium would is its contact-limited equilibrium
        (:func:`~selaxis.forward_statics`); ``steps[k].equilibrium.touching`` says which touch.
        False: the paper's model.

    Examples
    --------
    >>> el = Element.default()
    >>> s = MeltState(el).step((3, 0, 0), (4.0, 0.0)).step((0, 0, 3), (0.0, 4.0))
    >>> bool(s.bend[0] > 0 > s.bend[2])
    True
    >>> c = MeltState(el, memory="cast").step((3, 0, 0), (4.0, 0.0))
    >>> round(float(c.bend[0] / c.steps[0].theta[0]), 3)  # 1 - 21.7 / 115
    0.811
    """

    element: Element
    frozen: FrozenShape | None = None
    steps: tuple[MeltStep, ...] = ()
    convex: ConvexModel = "wrap"
    method: Method = field(default="energy")
    memory: Memory = "reference"
    #: Gravity in the base frame, m/s^2, for every step's equilibrium (None: the paper's model).
    gravity: tuple[float, float, float] | None = None
    #: Bodies are slabs that must not interpenetrate (:func:`~selaxis.forward_statics`); False:
    #: the paper's model, where they may pass through each other.
    self_contact: bool = True

    def __post_init__(self) -> None:
        _check_element(self.element)
        _check_convex(self.convex)
        one_of("method", self.method, get_args(Method))
        _check_memory(self.element, self.memory)
        object.__setattr__(self, "gravity", one_gravity(self.gravity))
        object.__setattr__(self, "self_contact", boolean("self_contact", self.self_contact))
        if self.frozen is None:
            object.__setattr__(self, "frozen", FrozenShape.flat(self.element))
        elif not isinstance(self.frozen, FrozenShape):
            raise InputError(f"frozen must be a FrozenShape or None, got {type(self.frozen).__name__}")
        else:
            self.frozen.check(self.element)

    def step(
        self,
        axes: ArrayLike,
        forces: ArrayLike,
        *,
        method: Method | None = None,
        tol: float = TOL,
        strict: bool = True,
    ) -> MeltState:
        """Melt ``axes``, pull with ``forces``, settle, cool: the state after one more step.

        Parameters
        ----------
        axes : array_like of int, shape (..., N)
            Axis to melt per segment (0: leave solid).
        forces : array_like, shape (..., m)
            Tendon tensions, N.
        method : {"energy", "fixed-point"}, optional
            Forward-statics solver (default: the state's).
        tol : float
            Angle tolerance, rad.
        strict : bool
            If True (default) raise when a case did not converge; if False carry on and leave
            ``steps[-1].equilibrium.converged`` False for it.

        Raises
        ------
        ConvergenceError
            If the step's equilibrium did not converge and ``strict`` is True.
        """
        return self._step(axes, forces, method=method, tol=tol, strict=strict)

    def _step(
        self,
        axes: ArrayLike,
        forces: ArrayLike,
        *,
        method: Method | None = None,
        tol: float = TOL,
        strict: bool = True,
        as_solid: NDArray[np.bool_] | None = None,
    ) -> MeltState:
        """:meth:`step`. ``as_solid`` (..., N), or None: joints that behave as a solid segment
        does, whatever their axis: relaxed where they are and released back to their reference,
        not frozen. So a line of solid stiffness stands for a solid segment (the one element of
        every uncertainty sample, :mod:`selaxis.uncertainty`)."""
        el = self.element
        ax = as_axes(el, axes)
        f = as_forces(forces, el.n_tendons)
        strict = boolean("strict", strict)
        assert self.frozen is not None
        melted = ax if as_solid is None else np.where(as_solid, 0, ax)  # the joints that freeze
        rest = self.rest(melted)
        eq = forward_statics(
            el,
            ax,
            f,
            method=method or self.method,
            frozen=self.frozen,
            convex=self.convex,
            tol=tol,  # type: ignore[arg-type]
            gravity=self.gravity,
            self_contact=self.self_contact,
            strict=strict,
            rest=rest,
        )
        poses = _poses(el, eq.axes, eq.theta, self.frozen)
        _freeze_arrays(eq)  # the state holds them: read-only, like everything it holds
        _freeze_arrays(poses)
        frozen = self.frozen.frozen_with(el, np.broadcast_to(melted, eq.axes.shape), eq.theta, self.memory)
        record = MeltStep(eq.axes, eq.forces, eq, poses, frozen.bend)
        return MeltState(
            el,
            frozen,
            self.steps + (record,),
            self.convex,
            self.method,
            self.memory,
            self.gravity,
            self.self_contact,
        )

    def rest(self, axes: ArrayLike) -> NDArray[np.float64] | None:
        """Angles (rad, from the current reference) at which the joints' springs are relaxed in a
        step melting ``axes``, for ``forward_statics(..., rest=...)``; None (all zero) with the
        reference memory. With the cast memory a melted joint's silicone pulls toward the cast,
        relaxed where its summed bend is zero (``-bend``); a solid joint rests where it is."""
        if self.memory != "cast":
            return None
        assert self.frozen is not None
        return np.where(as_axes(self.element, axes) != 0, -self.frozen.bend, 0.0)

    # ---------------------------------------------------------------- the current shape
    @property
    def bend(self) -> NDArray[np.float64]:
        """Summed angle of every joint, rad, shape (..., N)."""
        assert self.frozen is not None
        return self.frozen.bend

    @property
    def poses(self) -> Poses:
        """Body and tip poses of the current (frozen) shape."""
        n = self.element.n_segments
        assert self.frozen is not None
        zeros = np.zeros(self.frozen.bend.shape)
        # (checked: a state made with a caller's FrozenShape holds what its arrays hold now)
        return forward_kinematics(self.element, np.zeros(n, dtype=np.int64), zeros, frozen=self.frozen)

    @property
    def tip(self) -> NDArray[np.float64]:
        """Tip pose ``T_s_tip`` of the current shape, shape (..., 4, 4)."""
        return self.poses.tip

    @property
    def tip_position(self) -> NDArray[np.float64]:
        """Tip position of the current shape, mm, shape (..., 3)."""
        return self.poses.tip_position


def _freeze_arrays(result: object) -> None:
    """Mark the array fields of a freshly made result (shared with no one) read-only."""
    for f in fields(result):  # type: ignore[arg-type]
        value = getattr(result, f.name)
        if isinstance(value, np.ndarray):
            value.setflags(write=False)


def _check_memory(element: Element, memory: object) -> None:
    if memory not in ("reference", "cast"):
        raise InputError(f"memory must be 'reference' or 'cast', got {memory!r}")
    if memory == "cast":
        table = element.stiffness_table
        bad = np.argwhere(table[:, 1:] >= table[:, :1])
        if bad.size:
            i, j = (int(v) for v in bad[0])
            raise InputError(
                f"memory='cast' needs each melted stiffness below the solid one (k_lattice = k_solid - "
                f"k_melt > 0); segment {i + 1} axis {j + 1} has {table[i, j + 1]:g} >= "
                f"{table[i, 0]:g} N·mm/rad"
            )


def run_sequence(
    element: Element,
    steps: Iterable[tuple[ArrayLike, ArrayLike]] | Sequence[tuple[ArrayLike, ArrayLike]],
    *,
    method: Method = "energy",
    convex: ConvexModel = "wrap",
    memory: Memory = "reference",
    gravity: tuple[float, float, float] | None = None,
    self_contact: bool = True,
) -> MeltState:
    """Apply ``(axes, forces)`` steps in order from the flat strip and return the final state.

    ``memory`` is the cooled joints' memory model, ``self_contact`` whether bodies are slabs
    that must not interpenetrate (default; False: the paper's model), see :class:`MeltState`.
    """
    start = MeltState(
        element, convex=convex, method=method, memory=memory, gravity=gravity, self_contact=self_contact
    )
    *_, state = _states(start, steps)
    return state


def _states(
    start: MeltState, steps: Iterable[Any], as_solid: Sequence[NDArray[np.bool_]] | None = None
) -> Iterator[MeltState]:
    """``start``, then the state after each ``(axes, forces)`` step of ``steps`` in turn: the one
    replay loop (:func:`run_sequence` keeps the last; a caller needing every step's state, or the
    one before the last step, reads them here instead of stepping a MeltState by hand).
    ``as_solid``: per step, the joints that behave as solid ones (``MeltState._step``)."""
    state = start
    yield state
    for k, axes, forces in _step_pairs(steps):
        state = state._step(axes, forces, as_solid=None if as_solid is None else as_solid[k])
        yield state


def _step_pairs(steps: Iterable[Any]) -> Iterator[tuple[int, Any, Any]]:
    """``(k, axes, forces)`` of every step of a sequence, k 0-based, unpacked as they are reached;
    a step that is no ``(axes, forces)`` pair raises InputError naming it (1-based)."""
    for k, item in enumerate(as_items("steps", steps, "a sequence of (axes, forces) pairs")):
        try:
            axes, forces = item
        except (TypeError, ValueError):
            raise InputError(f"step {k + 1} must be an (axes, forces) pair, got {item!r}") from None
        yield k, axes, forces
