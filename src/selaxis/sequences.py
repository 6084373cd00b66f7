"""Successive melting (SPEC 6): melt, load, cool, and carry on from the frozen shape.

Each step melts an axis selection, applies tendon forces, finds the equilibrium from the current
reference and freezes it: the bend becomes part of the reference, later twists are taken in it (an
axis is carried by the body on its proximal side), and the next step's angles are measured from it.
Joints not melted in a step are solid and flex with the solid stiffness about their frozen shape.
The stiffness energy of a step is measured from that step's reference: cooling the lattice holds
the shape, and a re-melted joint relaxes toward the shape it was frozen in.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._arrays import as_forces
from ._errors import InputError
from .geometry import Element, as_axes
from .gravity import as_gravity
from .kinematics import FrozenShape, Poses, forward_kinematics
from .statics import Equilibrium, Method, forward_statics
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
        The step's equilibrium; ``equilibrium.theta`` is relative to the step's reference.
    poses : Poses
        Body and tip poses after the step (the cumulative shape).
    bend : ndarray, shape (..., N)
        Summed angle of every joint after the step, rad.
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
    one more step. Batch shapes broadcast through the steps, so a batch of sequences is one state.

    Examples
    --------
    >>> el = Element.default()
    >>> s = MeltState(el).step((3, 0, 0), (4.0, 0.0)).step((0, 0, 3), (0.0, 4.0))
    >>> bool(s.bend[0] > 0 > s.bend[2])
    True
    """

    element: Element
    frozen: FrozenShape | None = None
    steps: tuple[MeltStep, ...] = ()
    convex: ConvexModel = "wrap"
    method: Method = field(default="energy")
    #: Gravity in the base frame, m/s^2, for every step's equilibrium (None: the paper's model).
    gravity: tuple[float, float, float] | None = None
    #: Bodies are slabs that must not interpenetrate (:func:`~selaxis.forward_statics`).
    self_contact: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.element, Element):
            raise InputError(f"element must be an Element, got {type(self.element).__name__}")
        _check_convex(self.convex)
        if self.gravity is not None:
            g = as_gravity(self.gravity)
            assert g is not None
            if g.shape != (3,):
                raise InputError(
                    f"gravity of a MeltState must be one vector (gx, gy, gz), got shape {g.shape}"
                )
            object.__setattr__(self, "gravity", tuple(float(x) for x in g))
        if self.frozen is None:
            object.__setattr__(self, "frozen", FrozenShape.flat(self.element))

    def step(
        self, axes: ArrayLike, forces: ArrayLike, *, method: Method | None = None, tol: float = 1e-10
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

        Raises
        ------
        ConvergenceError
            If the step's equilibrium did not converge.
        """
        el = self.element
        ax = as_axes(el, axes)
        f = as_forces(forces, el.n_tendons)
        assert self.frozen is not None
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
        )
        poses = forward_kinematics(el, eq.axes, eq.theta, frozen=self.frozen)
        frozen = self.frozen.frozen_with(el, eq.axes, eq.theta)
        record = MeltStep(eq.axes, eq.forces, eq, poses, frozen.bend)
        return MeltState(
            el, frozen, self.steps + (record,), self.convex, self.method, self.gravity, self.self_contact
        )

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
        return forward_kinematics(self.element, np.zeros(n, dtype=np.int64), zeros, frozen=self.frozen)

    @property
    def tip(self) -> NDArray[np.float64]:
        """Tip pose ``T_s_tip`` of the current shape, shape (..., 4, 4)."""
        return self.poses.tip

    @property
    def tip_position(self) -> NDArray[np.float64]:
        """Tip position of the current shape, mm, shape (..., 3)."""
        return self.poses.tip_position


def run_sequence(
    element: Element,
    steps: Iterable[tuple[ArrayLike, ArrayLike]] | Sequence[tuple[ArrayLike, ArrayLike]],
    *,
    method: Method = "energy",
    convex: ConvexModel = "wrap",
    gravity: tuple[float, float, float] | None = None,
    self_contact: bool = False,
) -> MeltState:
    """Apply ``(axes, forces)`` steps in order from the flat strip and return the final state."""
    state = MeltState(element, convex=convex, method=method, gravity=gravity, self_contact=self_contact)
    for i, item in enumerate(steps):
        try:
            axes, forces = item
        except (TypeError, ValueError):
            raise InputError(f"step {i + 1} must be an (axes, forces) pair, got {item!r}") from None
        state = state.step(axes, forces)
    return state
