"""Statics both ways (the paper's eqs. 14-22; docs/model.md, "Statics"; Murray, Li & Sastry ch. 6
section 4).

Equilibrium, ignoring inertia as the paper does (and gravity unless ``gravity=`` is given,
see ``docs/model.md``),

.. math:: K(w)\\,\\theta = P(\\theta, w)\\,f \\qquad \\text{(eq. 19)}

is the stationarity condition of the potential energy
``V(theta) = theta^T K theta / 2 + f^T L(theta)``. Forward statics finds theta from the forces;
inverse statics finds the forces that hold a given theta.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, Literal, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _kernel
from ._arrays import FORCE_LIMIT_N, as_float_array, as_forces, boolean, positive_integer, positive_number
from ._errors import ConvergenceError, InputError
from ._geometry_cache import kept
from ._joint import JointProblem, JointSolution, diagnose, solve_energy, solve_fixed_point, tendon_columns
from ._lazy import lazy_getattr
from .contact import (
    APART,
    INTERPENETRATING,
    TOUCHING,
    check_contact_size,
    touching_apart,
    touching_matrix,
    verdict_kind,
)
from .geometry import Element, as_axes
from .gravity import GravityModel, as_gravity, case_rows, coupled_diagnosis, gravity_energy, solve_coupled
from .kinematics import FrozenShape, TipPose, _chain, _check_frozen, broadcast_cases, cases_shape
from .tendons import ConvexModel, SpanModel, _check_convex, joint_limits, slope_convex, span_model

__all__ = [
    "stiffness_matrix",
    "potential_energy",
    "forward_statics",
    "inverse_statics",
    "Equilibrium",
    "InverseStatics",
]


def _joint_stiffness(element: Element, axes: NDArray[np.int64]) -> NDArray[np.float64]:
    return element.stiffness_table[np.arange(element.n_segments), axes]


def stiffness_matrix(element: Element, axes: ArrayLike) -> NDArray[np.float64]:
    """Joint stiffness matrix K(w) = diag(k_1(w_1), ..., k_N(w_N)), N·mm/rad.

    Parameters
    ----------
    element : Element
    axes : array_like of int, shape (..., N)
        Axis index per segment; 0 (solid) takes the segment's solid stiffness.

    Returns
    -------
    ndarray, shape (..., N, N)
    """
    k = _joint_stiffness(element, as_axes(element, axes))
    return k[..., :, None] * np.eye(element.n_segments)


def _check_rest(element: Element, rest: ArrayLike | None) -> NDArray[np.float64] | None:
    if rest is None:
        return None
    return as_float_array(rest, "rest", element.n_segments, "rad")


@dataclass(frozen=True)
class _Problem:
    """What :func:`_problem` validated and built: the inputs, their common batch shape and the
    flat joint problem over it."""

    axes: NDArray[np.int64]  # (..., N)
    forces: NDArray[np.float64]  # (..., m)
    frozen: FrozenShape | None
    batch: tuple[int, ...]
    joints: JointProblem


@dataclass(frozen=True)
class _Reference:
    """What a joint problem takes from the element, the axes, a frozen reference and the convex
    model alone, not from the forces: the checked reference and its span model (the element
    held, so that its id in the memo's key stays its own)."""

    element: Element
    frozen: FrozenShape | None
    model: SpanModel
    #: The joint problems built on it, by batch shape and tendon columns (:meth:`problem`).
    problems: dict[tuple[Any, ...], JointProblem] = field(default_factory=dict)

    def problem(self, ax: NDArray[np.int64], f: NDArray[np.float64], batch: tuple[int, ...]) -> JointProblem:
        """The joint problem of the axes ``ax`` (of the memo's key) and forces ``f`` (..., m) over
        ``batch`` on this frozen reference: what does not depend on the forces' values (the
        stiffness, the tendon columns gathered, the limits) remembered per batch and tendon
        columns (:func:`selaxis._joint.tendon_columns`), the forces put in."""
        ff, order = tendon_columns(f, batch, ax.shape[-1])
        columns = (batch, order.shape, order.tobytes())
        known = self.problems.get(columns)
        if known is not None:
            return known.with_forces(ff, order)
        if len(self.problems) >= _REFERENCES_KEPT:
            self.problems.clear()
        k = _joint_stiffness(self.element, ax)
        built = self.problems[columns] = JointProblem.build(k, f, self.model, batch, columns=(ff, order))
        return built


#: Keys of :func:`_reference_key`: the element's id, the convex model, the axes' and the frozen
#: reference's shapes and bytes.
_ReferenceKey = tuple[Any, ...]

#: The memo of :func:`reusing_references` (None outside it), least recently used first.
_REFERENCES: ContextVar[dict[_ReferenceKey, _Reference] | None] = ContextVar("_REFERENCES", default=None)

#: References the memo keeps (and joint problems per reference): a refinement's trials alternate
#: between a few (axes, reference) pairs, each pulling the same tendons.
_REFERENCES_KEPT = 8


@contextmanager
def reusing_references() -> Iterator[None]:
    """Inside it, forward statics from a frozen reference remembers what depends on the element,
    the axes, the reference and the convex model alone (the reference's check, its span model and
    the joint problem's gathered tendon columns and limits: most of building a small batch's
    problem, which was about half of its call) for calls that change only the forces, as the
    planner's golden-section trials do. A memo keyed on the contents of those inputs (and on the
    tendon columns the forces pull): the same bits as without it. The remembered arrays are the
    read-only ones the problem would hold anyway."""
    token = _REFERENCES.set({})
    try:
        yield
    finally:
        _REFERENCES.reset(token)


def _reference_key(
    element: Element, ax: NDArray[np.int64], frozen: object, convex: object
) -> _ReferenceKey | None:
    """The memo's key of these inputs (None outside :func:`reusing_references`, and for the flat
    reference or inputs the checks have yet to refuse)."""
    if _REFERENCES.get() is None or not isinstance(frozen, FrozenShape) or not isinstance(convex, str):
        return None
    rot, bend = frozen.rotations, frozen.bend
    return (id(element), convex, ax.shape, ax.tobytes(), rot.shape, rot.tobytes(), bend.shape, bend.tobytes())


def _remembered(key: _ReferenceKey | None) -> _Reference | None:
    """The memo's entry of ``key`` (None: not remembered), made the most recently used."""
    memo = _REFERENCES.get()
    if key is None or memo is None or key not in memo:
        return None
    known = memo[key] = memo.pop(key)
    return known


def _remember(key: _ReferenceKey, known: _Reference) -> _Reference:
    """``known``, kept in the memo under ``key``, the least recently
    used entry dropped past :data:`_REFERENCES_KEPT`."""
    memo = _REFERENCES.get()
    if memo is not None:
        memo[key] = known
        if len(memo) > _REFERENCES_KEPT:
            del memo[next(iter(memo))]
    return known


#: Forward statics' default tolerance (``tol``): the residual, N·mm, a joint's solve stops at.
TOL = 1e-10


def _problem(
    element: Element,
    axes: ArrayLike,
    forces: ArrayLike,
    frozen: FrozenShape | None,
    convex: ConvexModel,
    *extra: tuple[int, ...],
    rest: ArrayLike | None = None,
    checked: bool = False,
) -> _Problem:
    """Validate the inputs and build the flat joint problem over their common batch shape (the
    frozen reference's check and span model remembered inside :func:`reusing_references`).
    ``checked``: ``axes`` and ``forces`` are an internal caller's int64 and float64 arrays that
    the checks would return unchanged (:func:`forward_checked`), not checked again."""
    if checked:
        ax, f = cast("NDArray[np.int64]", axes), cast("NDArray[np.float64]", forces)
    else:
        ax = as_axes(element, axes)
        f = as_forces(forces, element.n_tendons)
    key = _reference_key(element, ax, frozen, convex)
    known = _remembered(key)
    fz = _check_frozen(element, frozen) if known is None else known.frozen
    _check_convex(convex)
    rs = _check_rest(element, rest)
    rest_shape = () if rs is None else rs.shape[:-1]
    batch = cases_shape(ax.shape[:-1], f.shape[:-1], rest_shape, *extra, frozen=fz)
    if known is None:
        model = span_model(element, ax, fz, convex)
        if key is not None:
            known = _remember(key, _Reference(element, fz, model))
    else:
        model = known.model
    if known is not None and rs is None:  # remembered: a frozen reference's (no smoothness, limits)
        prob = known.problem(ax, f, batch)
    else:
        if fz is None:  # flat reference: convexity and limits come from the element's table
            smooth, limits = slope_convex(element, ax, f, convex), joint_limits(element, ax)
        else:
            smooth, limits = None, None
        prob = JointProblem.build(_joint_stiffness(element, ax), f, model, batch, smooth, limits, rs)
    return _Problem(ax, f, fz, batch, prob)


def potential_energy(
    element: Element,
    axes: ArrayLike,
    theta: ArrayLike,
    forces: ArrayLike,
    *,
    frozen: FrozenShape | None = None,
    convex: ConvexModel = "wrap",
    gravity: ArrayLike | None = None,
    rest: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """Potential energy V = (theta - rest)^T K (theta - rest) / 2 + f^T L(theta) [- sum_b m_b g . c_b],
    N·mm, shape (...).

    The tendon term is the work of actuators holding constant tensions, so equilibria are the
    stationary points of V and stable equilibria its minima.

    Parameters
    ----------
    element : Element
    axes : array_like of int, shape (..., N)
    theta : array_like, shape (..., N)
        Joint angles, rad.
    forces : array_like, shape (..., m)
        Tendon tensions, N.
    frozen : FrozenShape, optional
    convex : {"wrap", "arc", "chord"}
    gravity : array_like, shape (..., 3), optional
        m/s^2 in the base frame; adds the bodies' weight (:func:`selaxis.gravity.gravity_energy`).
    rest : array_like, shape (..., N), optional
        Angles (rad, from the reference) at which the joints' springs are relaxed; default 0.
    """
    th = as_float_array(theta, "theta", element.n_segments, "rad")
    built = _problem(element, axes, forces, frozen, convex, th.shape[:-1], rest=rest)
    batch, prob = built.batch, built.joints
    n = element.n_segments
    flat = np.broadcast_to(th, batch + (n,)).reshape(-1)
    energy = prob.energy(flat).reshape(batch + (n,)).sum(-1)
    if gravity is not None:
        energy = energy + gravity_energy(element, axes, th, gravity, frozen=frozen)
    return energy


@dataclass(frozen=True)
class Equilibrium(TipPose):
    """Result of :func:`forward_statics`; arrays carry the batch shape ``...`` of the inputs.

    Attributes
    ----------
    theta : ndarray, shape (..., N)
        Joint angles, rad, measured from the reference (the frozen one if given).
    forces : ndarray, shape (..., m)
        Tendon tensions applied, N.
    axes : ndarray of int, shape (..., N)
    converged : ndarray of bool, shape (...)
        The solver converged, every joint lies within its limits and every ``residual`` is within
        tolerance: at most ``2 tol`` times the joint's curvature (or stiffness) plus the round-off
        (64 eps) of the torques that cancel in it.
    iterations : ndarray of int, shape (...)
        Largest iteration count over the joints of each case.
    residual : ndarray, shape (...)
        Largest stationarity residual over the joints, N·mm: ``|K theta - P f|`` at a free joint;
        at a joint against a limit only the part the contact cannot carry.
    stable : ndarray of bool, shape (...)
        Every joint sits at a (constrained) local minimum of V: positive curvature on both sides
        (above its round-off), or held by a kink of V or a limit with slopes beyond round-off.
        False wherever ``converged`` is: a point short of equilibrium is not a stable one.
    at_limit : ndarray of bool, shape (..., N)
        Joint rests on a limit (transverse fold / diagonal chord minimum); the contact torque
        that holds it there is left out of ``residual``.
    lower, upper : ndarray, shape (..., N)
        The joint limits, rad, measured from the reference; from a frozen reference they are
        widened to include the reference itself, or both 0 (the joint clamped for the step) where
        the reference lies beyond a limit of the new line (docs/model.md, "Successive melting").
    limit_margin : ndarray, shape (..., N)
        Distance to the nearer limit, rad. A diagonal joint only approaches its chord minimum
        theta* as the force grows (the tendon's moment arm vanishes there), so this shows how close
        it came where ``at_limit`` stays False.
    energy : ndarray, shape (...)
        Potential energy, N·mm.
    tip : ndarray, shape (..., 4, 4)
        Tip pose ``T_s_tip``, mm.
    method : str
    chord_through_fold : ndarray of bool, shape (..., N)
        With ``convex="chord"``: a pulled tendon's straight chord on the convex side passes
        through the fold line, where that model is unphysical (always False for "wrap", "arc").
    solid_beyond_validity : ndarray of bool, shape (..., N)
        A solid joint (axis 0) bent further than ``element.solid_validity`` from its reference:
        beyond the range where a solid segment is a linear spring (``docs/model.md``).
    touching : ndarray of bool, shape (..., N + 1, N + 1), or None
        Which bodies touch (symmetric; bodies are slabs of ``element.thickness``); None when
        forward statics ran with ``self_contact=False``. ``self_contact`` (shape (...)) is
        whether any do. A case whose unconstrained equilibrium would interpenetrate is the
        constrained one: bodies touching, the energy minimal among contact-free shapes; its
        ``residual`` is then what the contacts and limits cannot carry (KKT residual).
    """

    theta: NDArray[np.float64]
    forces: NDArray[np.float64]
    axes: NDArray[np.int64]
    converged: NDArray[np.bool_]
    iterations: NDArray[np.int64]
    residual: NDArray[np.float64]
    stable: NDArray[np.bool_]
    at_limit: NDArray[np.bool_]
    lower: NDArray[np.float64]
    upper: NDArray[np.float64]
    limit_margin: NDArray[np.float64]
    energy: NDArray[np.float64]
    tip: NDArray[np.float64]
    method: str
    chord_through_fold: NDArray[np.bool_] | None = None
    solid_beyond_validity: NDArray[np.bool_] | None = None
    touching: NDArray[np.bool_] | None = None

    @property
    def self_contact(self) -> NDArray[np.bool_] | None:
        """Some bodies touch, shape (...); None when contact was not checked."""
        return None if self.touching is None else np.asarray(self.touching.any(axis=(-2, -1)))

    @property
    def theta_deg(self) -> NDArray[np.float64]:
        """Joint angles in degrees, shape (..., N)."""
        return np.degrees(self.theta)


Method = Literal["energy", "fixed-point"]


def _check_finite(*arrays: NDArray[np.float64]) -> None:
    if not all(np.isfinite(a).all() for a in arrays):
        raise _non_finite()


def _non_finite() -> ConvergenceError:
    # Only absurd inputs get here (forces or lengths near the float64 range); never pass on NaN.
    return ConvergenceError(
        "forward statics produced non-finite values; the forces or the element's dimensions are "
        "beyond what float64 arithmetic can resolve"
    )


def _check_converged(converged: NDArray[np.bool_], strict: bool, method: str) -> None:
    if strict and not converged.all():
        which = ""  # (one case: no batch to point into)
        if converged.ndim:
            first = tuple(int(i) for i in np.argwhere(~converged)[0])
            which = f" for {int((~converged).sum())} of {converged.size} cases (first at batch index {first})"
        raise ConvergenceError(
            f"forward statics ({method}) did not converge{which}",
            (
                "try method='energy', or "
                if method == "fixed-point"
                else f"raise max_iter if {'they' if converged.ndim else 'it'} stopped at it, or pass "
            )
            + "strict=False to inspect them (their residual, iterations and flags)",
        )


def _candidates(element: Element) -> tuple[int, ...]:
    """The element's candidate counts as Python ints, kept with it (as its cached properties)."""
    return kept(element, "_candidate_counts", None, lambda: tuple(int(c) for c in element.n_candidates))


def _one_case(element: Element, axes: object, forces: object) -> tuple[list[int], list[float]] | None:
    """Axes and forces of one plain case (1-D lists, tuples or arrays of ints and reals) as
    Python lists, when they pass every check of ``as_axes`` and ``as_forces``; None otherwise,
    and the full checks then run (and raise where they should). Microseconds, not the tens of
    microseconds of the array checks."""
    ax = _plain_ints(axes, _candidates(element))
    if ax is None:
        return None
    f = _plain_reals(forces, element.n_tendons, 0.0, FORCE_LIMIT_N)
    return None if f is None else (ax, f)


def _plain_ints(values: object, high: tuple[int, ...]) -> list[int] | None:
    """``values`` as a list of Python ints when it is a 1-D list, tuple or integer array of
    ``len(high)`` integers (not booleans), each ``0 <= values[i] <= high[i]``; None otherwise
    (the full checks then run)."""
    if type(values) is np.ndarray:  # (a plain array: its tolist() holds Python ints only)
        if values.ndim != 1 or values.dtype.kind not in "iu":
            return None
        ints = values.tolist()
        if len(ints) != len(high):
            return None
        for a, c in zip(ints, high, strict=True):
            if not 0 <= a <= c:
                return None
        return ints  # type: ignore[no-any-return]
    if isinstance(values, np.ndarray):  # (a subclass: a masked array's tolist() holds None)
        values = values.tolist() if values.ndim == 1 and values.dtype.kind in "iu" else None
    if not isinstance(values, (list, tuple)) or len(values) != len(high):
        return None
    out = []
    for a, c in zip(values, high, strict=True):
        if type(a) is not int:  # (not bool: a bool's type is bool)
            if not isinstance(a, np.integer):
                return None
            a = int(a)
        if not 0 <= a <= c:
            return None
        out.append(a)
    return out


def _plain_reals(values: object, n: int, low: float, high: float) -> list[float] | None:
    """``values`` as a list of n Python floats when it is a 1-D list, tuple or real array of n
    real numbers, each finite and within [low, high]; None otherwise (the full checks then run)."""
    if type(values) is np.ndarray and values.dtype.kind == "f":  # (tolist(): Python floats only)
        if values.ndim != 1:
            return None
        reals = values.tolist()
        if len(reals) != n:
            return None
        for x in reals:
            if not (low <= x <= high and math.isfinite(x)):  # also refuses NaN
                return None
        return reals  # type: ignore[no-any-return]
    if isinstance(values, np.ndarray):
        values = values.tolist() if values.ndim == 1 and values.dtype.kind in "iuf" else None
    if not isinstance(values, (list, tuple)) or len(values) != n:
        return None
    out = []
    for x in values:
        if type(x) is not float:
            if not (type(x) is int or isinstance(x, np.floating | np.integer)):
                return None
            x = float(x)
        if not (low <= x <= high and math.isfinite(x)):  # also refuses NaN
            return None
        out.append(x)
    return out


def _own_array(values: object, plain: list[Any], dtype: type) -> NDArray[Any]:
    """A new C-contiguous array of ``dtype`` holding ``plain``, the checked values of ``values``
    (:func:`_plain_ints`, :func:`_plain_reals`): the result's own, shared with no caller; a cast
    copy where ``values`` is a plain array (the same values: the check read them from it)."""
    if type(values) is np.ndarray:
        return values.astype(dtype)
    return np.array(plain, dtype=dtype)


def _flat_fused(
    element: Element,
    axes: ArrayLike,
    forces: ArrayLike,
    convex: ConvexModel,
    wanted: str,
    tol: float,
    max_iter: int | None,
    strict: bool,
    check: bool = False,
) -> Equilibrium | None:
    """Forward statics from the flat reference by the fused row code (tables to tip pose in one
    pass, no joint-problem build: :func:`selaxis._rows.flat_case`), compiled for the batches the
    backend gives to the kernel, in plain Python for a few rows; None where the backend chosen is
    NumPy (or plain Python's math refused absurd values), and the caller solves. (One plain case
    takes :func:`_flat_one` instead.) With ``check``, one case's shape (of inputs
    :func:`_one_case` does not take) is checked for self-contact too: ``touching`` filled in
    where no bodies interpenetrate (None where some do: the caller solves it with contact,
    unchecked)."""
    if not isinstance(element, Element):
        return None
    n, m = element.n_segments, element.n_tendons
    ax = as_axes(element, axes)
    f = as_forces(forces, m)
    _check_convex(convex)
    batch = cases_shape(ax.shape[:-1], f.shape[:-1])
    kind = _kernel.choose(wanted, int(np.prod(batch)) * n)
    if kind == "numpy":
        return None
    # as_axes made ax (a new array); as_forces may hand back the caller's own array
    ax_b = ax if ax.shape == batch + (n,) else np.broadcast_to(ax, batch + (n,)).copy()
    f_b = np.broadcast_to(f, batch + (m,)).copy()
    if kind == "compiled" and batch != ():
        fields = _kernel.solve_flat_fields(
            element, convex, ax_b.reshape(-1, n), f_b.reshape(-1, m), tol, max_iter or 200
        )
        if fields is None:
            raise _non_finite()
        return _fields_equilibrium(fields, ax_b, f_b, batch, n, strict)
    ax_in: Any = ax_b.reshape(-1).tolist() if kind == "python" else ax_b.reshape(-1, n)
    f_in: Any = f_b.reshape(-1).tolist() if kind == "python" else f_b.reshape(-1, m)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        out = _kernel.solve_flat(element, convex, ax_in, f_in, tol, max_iter or 200, kind)
    if out is None:
        return None
    _check_finite(out)  # before the contact check reads the angles
    touching = None
    if check and batch == ():  # one case (of any input types)
        touching = touching_apart(element, ax_b, out[0, :n], verdict_kind(wanted, 1))
    return _fused_equilibrium(out, ax_b, f_b, batch, n, strict, touching)


#: What :func:`_flat_one` answers for inputs that are not one plain case.
_NOT_PLAIN: Any = object()


def _flat_one(
    element: Element,
    axes: object,
    forces: object,
    convex: ConvexModel,
    wanted: str,
    tol: float,
    max_iter: int,
    strict: bool,
    check: bool,
) -> Equilibrium | None:
    """:func:`_flat_fused` for one plain case (as :func:`_one_case` takes): the fused row code in
    plain Python or on the compiled serial kernel where it is loaded
    (:func:`selaxis._kernel.choose_single`, the same bits), the shape checked for self-contact
    with ``check`` (:func:`selaxis.contact.touching_apart`), and the Equilibrium built from the
    output row without the batch machinery (:func:`_one_result`); :data:`_NOT_PLAIN` for other
    inputs (the caller's full checks take them). 1-D int64 axes and float64 forces arrays (the
    common call) are checked by the compiled solve-and-check itself where it is loaded
    (:func:`selaxis._kernel.solve_fused`: the values :func:`_one_case` would test, for a
    microsecond less), each in Python otherwise."""
    n, m = element.n_segments, element.n_tendons
    exact = (
        type(axes) is np.ndarray
        and type(forces) is np.ndarray
        and axes.dtype is _INT64
        and forces.dtype is _FLOAT64
        and axes.shape == (n,)
        and forces.shape == (m,)
    )
    case = None if exact else _one_case(element, axes, forces)
    if not exact and case is None:
        return _NOT_PLAIN
    kind = _kernel.choose_single(wanted, n)
    if kind == "numpy":
        return None
    if exact:  # (the result's own copies: C-contiguous, the caller's arrays stay theirs)
        ax_b, f_b = cast("NDArray[np.int64]", axes).copy(), cast("NDArray[np.float64]", forces).copy()
        if kind == "compiled":
            row = _kernel.solve_fused(element, convex, ax_b, f_b, tol, max_iter, wanted if check else None)
            if row is not None:
                if row.item(7 * n + 21) == _REFUSED:
                    return _NOT_PLAIN
                return _row_result(element, row, ax_b, f_b, n, strict, check, wanted)
        case = _one_case(element, axes, forces)  # (where the compiled call is not loaded)
    if case is None:
        return _NOT_PLAIN
    if not exact:
        ax_b, f_b = _own_array(axes, case[0], np.int64), _own_array(forces, case[1], np.float64)
    if kind == "python":
        out = _kernel.solve_flat(element, convex, case[0], case[1], tol, max_iter, "python")
        if out is None:
            return None
        row = out[0]
    else:  # solved and checked in one compiled call where that call is loaded (or, under
        # "auto", its load from the disk cache started: a loop of single calls gets it too)
        row = _kernel.solve_one(element, convex, ax_b, f_b, tol, max_iter, wanted if check else None)
    return _row_result(element, row, ax_b, f_b, n, strict, check, wanted)


_INT64, _FLOAT64 = np.dtype(np.int64), np.dtype(np.float64)
#: The verdict of the compiled solve-and-check for values the plain checks refuse
#: (:data:`selaxis._single_jit.REFUSED`, which a test keeps equal).
_REFUSED = 5.0


def _row_result(
    element: Element,
    row: NDArray[np.float64],
    ax_b: NDArray[np.int64],
    f_b: NDArray[np.float64],
    n: int,
    strict: bool,
    check: bool,
    wanted: str,
) -> Equilibrium:
    """The Equilibrium of one case's output row (out_width(n),) and, where the compiled
    solve-and-check ran, its verdict after it: the row tested for non-finite values, the shape
    checked for self-contact with ``check`` where that call did not (``touching`` None where
    bodies interpenetrate)."""
    width = 7 * n + 21  # (_rows.out_width)
    if row.shape[0] > width:  # the compiled solve-and-check ran (selaxis._single_jit)
        verdict = row.item(width)  # (a Python float: quicker to compare than NumPy's scalar)
        if verdict == APART:
            return _one_result(row, ax_b, f_b, n, strict, np.zeros((n + 1, n + 1), dtype=bool))
        if verdict == _SOLVED or verdict == INTERPENETRATING:  # (not checked, as asked; or to be re-solved)
            return _one_result(row, ax_b, f_b, n, strict, None)
        if verdict == TOUCHING:
            return _one_result(row, ax_b, f_b, n, strict, touching_matrix(element, row[None, width + 1 :])[0])
        if verdict == _REFUSED:  # (only where _flat_one left the values to that call: it looks first)
            raise AssertionError("the compiled single call refused values the input checks passed")
        if verdict != verdict:  # NaN: some value of the row is not finite
            _check_finite(row)
        row = row[:width]  # (UNCHECKED: the check gave a NaN; its own call says what that means)
    # A finite sum means every value is finite (an inf or NaN makes the sum inf or NaN); only a
    # sum that is not (absurd inputs, or finite values whose sum overflows) needs the full test.
    # (Python's sum of floats: no overflow warning, and quicker than NumPy's on a row this short)
    elif not math.isfinite(sum(row.tolist())):
        _check_finite(row)  # before the contact check reads the angles
    touching = touching_apart(element, ax_b, row[:n], verdict_kind(wanted, 1)) if check else None
    return _one_result(row, ax_b, f_b, n, strict, touching)


#: The verdict of the compiled solve-and-check asked not to check (:data:`selaxis._single_jit.SOLVED`).
_SOLVED = 4.0


def _one_result(
    row: NDArray[np.float64],
    axes: NDArray[np.int64],
    forces: NDArray[np.float64],
    n: int,
    strict: bool,
    touching: NDArray[np.bool_] | None,
) -> Equilibrium:
    """The Equilibrium of one case's finite output row (out_width(n),) of the fused kernel: the
    fields of :func:`_fused_equilibrium` for the batch shape (), views of the row and its flags."""
    c = 7 * n  # iterations, converged, residual, stable, energy; then the tip pose
    # (one cast for every flag: at_limit, (3 n of limits and margin), chord_through_fold,
    # solid_beyond_validity, iterations, converged, residual, stable; a float's cast to bool is
    # its != 0)
    flag = row[n : c + 4].astype(bool)
    if not flag[6 * n + 1]:
        _check_converged(flag[6 * n + 1, ...], strict, "energy")
        flag[6 * n + 3] = False  # unconverged: no equilibrium, so not a stable one (_settled)
    return _equilibrium_of(
        {
            "theta": row[:n],
            "forces": forces,
            "axes": axes,
            "converged": flag[6 * n + 1, ...],  # a 0-d array, as batched
            "iterations": _iterations(row.item(c)),  # a scalar, as batched
            "residual": row[c + 2],
            "stable": flag[6 * n + 3, ...],
            "at_limit": flag[:n],
            "lower": row[2 * n : 3 * n],
            "upper": row[3 * n : 4 * n],
            "limit_margin": row[4 * n : c - 2 * n],
            "energy": row[c + 4],
            "tip": row[c + 5 : c + 21].reshape(4, 4),
            "method": "energy",
            "chord_through_fold": flag[4 * n : 5 * n],
            "solid_beyond_validity": flag[5 * n : 6 * n],
            "touching": touching,
        }
    )


#: NumPy's int64 scalars of the iteration counts a single call meets (the default cap 200 and up
#: to the fixed point's 1000): made once, as a scalar is immutable; 0.2 us less than making one.
_ITERATIONS = tuple(np.int64(i) for i in range(1001))


def _iterations(count: float) -> np.int64:
    """The int64 scalar of a whole iteration count held as a float (an output row's)."""
    i = int(count)
    return _ITERATIONS[i] if 0 <= i <= 1000 else np.int64(i)


def solid_beyond_validity(
    element: Element, ax: NDArray[np.int64], theta: NDArray[np.float64]
) -> NDArray[np.bool_]:
    """Which solid joints (axis 0) are bent further than ``element.solid_validity`` (rad) from
    their reference: beyond the range where a solid segment is a linear spring (the flag of an
    :class:`Equilibrium`, and of ``selaxis fk``'s angles)."""
    return np.asarray((ax == 0) & (np.abs(theta) > element.solid_validity))


def _settled(stable: NDArray[np.bool_], converged: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """``stable`` of the cases that converged, False where one did not: the point a solve stopped
    at short of its tolerance is no equilibrium, so not a stable one, whatever its curvature
    (every path to an :class:`Equilibrium` applies it; a single case's row in :func:`_one_result`)."""
    return np.asarray(stable & converged)


def _equilibrium_of(fields: dict[str, Any]) -> Equilibrium:
    """The Equilibrium of ``fields`` (every one) without the dataclass's ``__init__``: a frozen
    dataclass's sets each field through object.__setattr__ (the Python docs' "tiny performance
    penalty" of frozen=True), some 3 us for these 17 fields, a sixth of a single call.
    Equilibrium has no __post_init__: its instance is the dictionary of its fields (every one,
    tests/test_statics_single.py), frozen as any other. (A dictionary passed as one argument:
    17 keyword arguments gathered into ``**fields`` cost 0.9 us more.)"""
    result = _new(Equilibrium)
    result.__dict__.update(fields)
    return cast(Equilibrium, result)


_new = object.__new__


def _fused_equilibrium(
    out: NDArray[np.float64],
    axes: NDArray[np.int64],
    forces: NDArray[np.float64],
    batch: tuple[int, ...],
    n: int,
    strict: bool,
    touching: NDArray[np.bool_] | None = None,
) -> Equilibrium:
    """The Equilibrium of the fused kernel's output (M, out_width(n)), finite, for the batch
    shape; ``touching`` that of one case."""
    if batch == ():  # one case: 1-D views of its row, scalars where the batched path has them
        return _one_result(out[0], axes, forces, n, strict, touching)
    c = 7 * n  # per case: iterations, converged, residual, stable, energy; then the tip pose
    shape_n = batch + (n,)
    per_case = out[:, c : c + 5]
    converged = np.asarray(per_case[:, 1].reshape(batch) != 0.0)
    _check_converged(converged, strict, "energy")
    flags = out[:, n:c] != 0.0
    return Equilibrium(
        theta=out[:, :n].reshape(shape_n),
        forces=forces,
        axes=axes,
        converged=converged,
        iterations=per_case[:, 0].astype(np.int64).reshape(batch),
        residual=per_case[:, 2].reshape(batch),
        stable=_settled(per_case[:, 3].reshape(batch) != 0.0, converged),
        at_limit=flags[:, :n].reshape(shape_n),
        lower=out[:, 2 * n : 3 * n].reshape(shape_n),
        upper=out[:, 3 * n : 4 * n].reshape(shape_n),
        limit_margin=out[:, 4 * n : 5 * n].reshape(shape_n),
        energy=per_case[:, 4].reshape(batch),
        tip=out[:, c + 5 :].reshape(batch + (4, 4)),
        method="energy",
        chord_through_fold=flags[:, 4 * n : 5 * n].reshape(shape_n),
        solid_beyond_validity=flags[:, 5 * n :].reshape(shape_n),
        touching=None,
    )


def _fields_equilibrium(
    fields: Any,
    axes: NDArray[np.int64],
    forces: NDArray[np.float64],
    batch: tuple[int, ...],
    n: int,
    strict: bool,
) -> Equilibrium:
    """The Equilibrium of the compiled kernel's fields (:class:`selaxis._kernel_jit.Fields`, per
    case (M, ...)) for the batch shape: views, no pass over the data."""
    shape_n = batch + (n,)
    converged = fields.converged.reshape(batch)
    _check_converged(converged, strict, "energy")
    return Equilibrium(
        theta=fields.theta.reshape(shape_n),
        forces=forces,
        axes=axes,
        converged=converged,
        iterations=fields.iterations.reshape(batch),
        residual=fields.residual.reshape(batch),
        stable=_settled(fields.stable.reshape(batch), converged),
        at_limit=fields.at_limit.reshape(shape_n),
        lower=fields.lower.reshape(shape_n),
        upper=fields.upper.reshape(shape_n),
        limit_margin=fields.limit_margin.reshape(shape_n),
        energy=fields.energy.reshape(batch),
        tip=fields.tip.reshape(batch + (4, 4)),
        method="energy",
        chord_through_fold=fields.chord_through_fold.reshape(shape_n),
        solid_beyond_validity=fields.solid_beyond_validity.reshape(shape_n),
        touching=None,
    )


def forward_statics(
    element: Element,
    axes: ArrayLike,
    forces: ArrayLike,
    *,
    method: Method = "energy",
    frozen: FrozenShape | None = None,
    convex: ConvexModel = "wrap",
    tol: float = TOL,
    max_iter: int | None = None,
    strict: bool = True,
    gravity: ArrayLike | None = None,
    self_contact: bool = True,
    rest: ArrayLike | None = None,
    backend: str | None = None,
) -> Equilibrium:
    """Joint angles at equilibrium for given axes and tendon forces (the paper's eq. 21).

    Solves ``K theta = P(theta) f`` within the joint limits.

    Parameters
    ----------
    element : Element
    axes : array_like of int, shape (..., N)
        Axis index per segment (0 solid).
    forces : array_like, shape (..., m)
        Tendon tensions, N, non-negative; tendon 1 is the upper one in the default element.
    method : {"energy", "fixed-point"}
        ``"energy"`` (default) minimises V joint by joint (V separates, see ``docs/model.md``),
        going downhill from the reference to the first minimum, with a grid bracket and safeguarded
        Newton steps to ``tol``; it converges for every input, including forces that drive a joint
        to its limit. ``"fixed-point"`` is the paper's iteration ``theta <- K^-1 P(theta) f``; it
        is slow and fails near the limits.
    frozen : FrozenShape, optional
        Frozen reference for successive melting; angles are measured from it.
    convex : {"wrap", "arc", "chord"}
        Span model on the convex side of a bend.
    tol : float
        Tolerance on the angles, rad.
    max_iter : int, optional
        Iteration cap (200 for "energy", 1000 for "fixed-point").
    strict : bool
        If True (default) raise :class:`ConvergenceError` when any case did not converge; if False
        return the result with ``converged`` False for those cases.
    gravity : array_like, shape (..., 3), optional
        Acceleration of gravity in the base frame, m/s^2 (``(0, 0, -9.81)``: the strip lies flat,
        upper face up). The bodies weigh ``element.density`` over their slabs and the energy
        gains ``-sum_b m_b g . c_b``, which couples the joints: they are then solved together
        (:func:`selaxis.gravity.solve_coupled`, method "energy" only). None (default): the paper's
        model, solved joint by joint.
    self_contact : bool
        True (default): bodies are slabs of ``element.thickness`` that must not interpenetrate;
        every case is checked (compiled, microseconds per case, for batches from 64 cases and
        for any call once the compiled check is loaded in the process; NumPy otherwise, some
        170 us for one case; the same answer either way) and one whose equilibrium would
        interpenetrate is re-solved with contact (:mod:`selaxis.contact`, a constrained
        minimisation of the few such cases). False: the paper's model, where bodies may pass
        through each other and ``touching`` is None; batched callers that want it (and no check)
        pass it explicitly. The check serves elements of at most
        :data:`selaxis.contact.MAX_CONTACT_SEGMENTS` (200) segments; a longer one raises
        InputError unless ``self_contact=False``.
    rest : array_like, shape (..., N), optional
        Angles (rad, from the reference) at which the joints' springs are relaxed, default 0 (the
        reference). ``MeltState(..., memory="cast")`` uses it for joints pulled toward the cast.
    backend : {"auto", "numpy", "compiled"}, optional
        How the joints are solved (default ``$SELAXIS_BACKEND``, else "auto"; README, "Statics
        backends"): "auto" takes NumPy or the row code by batch size, and runs a single case's
        row code in plain Python or on the compiled kernel once it is loaded in the process
        (:func:`selaxis._kernel.choose_single`), which give the same bits. With ``gravity`` the
        coupled solve runs compiled where the compiled kernel would (:mod:`selaxis._coupled_jit`),
        on NumPy otherwise: the two agree to ``tol``, not bit for bit.

    Returns
    -------
    Equilibrium
        ``converged`` is not the solver's word alone: it also needs every joint within its limits
        and the stationarity residual at the free joints within tolerance (see ``Equilibrium``).

    Raises
    ------
    InputError
        Bad shapes, axis indices, negative or non-finite forces, unknown method.
    ConvergenceError
        Some case did not converge and ``strict`` is True.
    """
    if method not in ("energy", "fixed-point"):
        raise InputError(f"method must be 'energy' or 'fixed-point', got {method!r}")
    tol = TOL if tol is TOL else positive_number("tol", tol, "rad")  # (the default: checked once)
    if max_iter is not None:
        max_iter = positive_integer("max_iter", max_iter)
    # (identity first: the single call's usual True and False cost no function call)
    if self_contact is not True and self_contact is not False:
        self_contact = boolean("self_contact", self_contact)
    if strict is not True and strict is not False:
        strict = boolean("strict", strict)
    g_vec = as_gravity(gravity)
    if g_vec is not None and method != "energy":
        raise InputError("gravity needs method='energy' (the paper's fixed point has no self-weight)")
    wanted = _kernel.check_backend(backend)
    if self_contact:
        check_contact_size(element)
    if g_vec is None and method == "energy" and frozen is None and rest is None:
        # one plain case (1-D lists or arrays: the common call) takes the lean path, any other
        # the fused batch code
        fast = _NOT_PLAIN
        if isinstance(element, Element) and convex in _kernel.MODEL_CODES:
            its = max_iter or 200
            fast = _flat_one(element, axes, forces, convex, wanted, tol, its, strict, self_contact)
        if fast is _NOT_PLAIN:
            fast = _flat_fused(element, axes, forces, convex, wanted, tol, max_iter, strict, self_contact)
        if fast is not None:
            if not self_contact or fast.touching is not None:  # one case found apart, or no check
                return fast
            single = fast.theta.ndim == 1  # then its check found bodies interpenetrating
            return contact_checked(element, fast, convex, tol, max_iter, strict, wanted, single)
    return _solve(element, axes, forces, method, frozen, convex, tol, max_iter, strict, g_vec, rest,
                  self_contact, wanted, backend)  # fmt: skip


def forward_checked(
    element: Element,
    axes: NDArray[np.int64],
    forces: NDArray[np.float64],
    frozen: FrozenShape,
    convex: ConvexModel,
    gravity: ArrayLike | None,
    backend: str | None,
) -> Equilibrium:
    """``forward_statics(element, axes, forces, frozen=frozen, convex=convex, gravity=gravity,
    strict=False, self_contact=False, backend=backend)`` for an internal caller's own arrays:
    C-contiguous int64 axes (..., N) of existing axis indices and float64 forces (..., m), finite,
    non-negative and at most :data:`FORCE_LIMIT_N` (a planner's trials: its options and its force
    levels), from a frozen reference (the same path, so the same bits), without checking the
    axes and forces again (some 15 us of a 64-case trial's 300)."""
    assert isinstance(frozen, FrozenShape)  # (the flat reference as None takes the fused path)
    g_vec, wanted = as_gravity(gravity), _kernel.check_backend(backend)
    return _solve(element, axes, forces, "energy", frozen, convex, TOL, None, False, g_vec, None, False,
                  wanted, backend, checked=True)  # fmt: skip


def contact_checked(
    element: Element,
    fast: Equilibrium,
    convex: ConvexModel,
    tol: float,
    max_iter: int | None,
    strict: bool,
    backend: str | None,
    apart_checked: bool = False,
) -> Equilibrium:
    """Forward statics with self-contact from the paper's equilibria ``fast`` from the flat
    reference (the fused row code's): each shape checked (compiled where the check is loaded,
    :func:`selaxis.contact.verdict_kind`), and the cases that interpenetrate solved again with
    contact, the constrained solve started from their equilibria in ``fast`` (not solved again:
    every fused path, plain Python, the serial and the parallel kernel, gives the same bits, so a
    case gives the same bits alone and in a batch). ``apart_checked``: ``fast`` is one case
    already found to interpenetrate (:func:`_flat_one` or :func:`_flat_fused` with ``check``), not
    checked again."""
    if fast.theta.ndim == 1:  # one case: its check alone, then contact
        if not apart_checked:
            touching = touching_apart(element, fast.axes, fast.theta, verdict_kind(backend, 1))
            if touching is not None:
                return replace(fast, touching=touching)
            apart_checked = True
        # The compiled solve straight from the element's tables; the batched path below where it
        # does not finish the case alone.
        from ._contact_solver import single_contact

        lean = single_contact(element, fast.theta, fast.axes, fast.forces, int(fast.iterations), convex, tol,
                              backend)  # fmt: skip
        if lean is not None:
            return _equilibrium_of(lean)
    n, m = element.n_segments, element.n_tendons
    ax_c, f_c = fast.axes.reshape(-1, n), fast.forces.reshape(-1, m)
    th_c, its_c = fast.theta.reshape(-1, n), np.asarray(fast.iterations).reshape(-1)

    def again(i: NDArray[np.intp]) -> Equilibrium:  # the cases that interpenetrate
        # (not strict: an error is raised below, of the whole batch, its index the caller's)
        return _solve(element, ax_c[i], f_c[i], "energy", None, convex, tol, max_iter, False, None, None,
                      True, "numpy", backend, start=(th_c[i], its_c[i]))  # fmt: skip

    from .contact import checked_result  # the solver's code, loaded once a case may interpenetrate

    known = np.zeros(1, dtype=np.intp) if apart_checked else None
    result = checked_result(element, fast, again, verdict_kind(backend, ax_c.shape[0]), known)
    _check_converged(np.asarray(result.converged), strict, "energy")
    return result


def _row_start(
    prob: JointProblem, n: int, tol: float, max_iter: int | None
) -> Callable[[NDArray[np.intp]], NDArray[np.float64] | None]:
    """The joints of cases ``bad`` solved by the row code in plain Python (the bits of the fused
    and the compiled paths), (R, N); None where plain Python's math refused absurd values."""

    def start(bad: NDArray[np.intp]) -> NDArray[np.float64] | None:
        rows = _kernel.solve(prob.take(case_rows(bad, n)), tol, max_iter or 200, "python")
        return None if rows is None else rows[0].theta.reshape(-1, n)

    return start


def _solve(
    element: Element,
    axes: ArrayLike,
    forces: ArrayLike,
    method: Method,
    frozen: FrozenShape | None,
    convex: ConvexModel,
    tol: float,
    max_iter: int | None,
    strict: bool,
    g_vec: NDArray[np.float64] | None,
    rest: ArrayLike | None,
    self_contact: bool,
    wanted: str,
    backend: str | None,
    start: tuple[NDArray[np.float64], NDArray[np.int64]] | None = None,
    checked: bool = False,
) -> Equilibrium:
    """Forward statics over a built joint problem (any reference, gravity, the fixed point,
    self-contact), for the arguments :func:`forward_statics` checked (``wanted`` its backend).
    ``start``: the cases' equilibria of the paper's model (R, N) and their iteration counts (R,),
    already solved (by the fused row code) and found to interpenetrate: the joints are not solved
    again, and every case goes to the contact solve from there, unchecked. ``checked``: as
    :func:`_problem`'s."""
    extra = () if g_vec is None else (g_vec.shape[:-1],)
    built = _problem(element, axes, forces, frozen, convex, *extra, rest=rest, checked=checked)
    ax, f, fz, batch, prob = built.axes, built.forces, built.frozen, built.batch, built.joints
    grav = None if g_vec is None else GravityModel.build(element, ax, g_vec, fz, batch)
    # The row solver (plain Python or compiled) covers the separable energy method, and the
    # fixed point runs on NumPy whatever the backend asked for; self-contact is solved afterwards
    # on the shapes either gives (statics_contact, below).
    separable = grav is None and method == "energy"
    kind = _kernel.choose(wanted, prob.k.shape[0]) if separable and start is None else "numpy"
    # Self-weight's coupled solve runs compiled where the row solver would (never in plain Python:
    # it has no row form; a ``start`` comes without gravity).
    coupled = _kernel.choose(wanted, prob.k.shape[0]) if grav is not None else "numpy"
    # Overflow can only come from absurd inputs; it is caught below as non-finite results.
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        rows = _kernel.solve(prob, tol, max_iter or 200, kind) if kind != "numpy" else None
        if start is not None:  # solved already (the joints of each case are independent)
            theta0, its0 = start
            n = element.n_segments
            sol = JointSolution(
                np.ascontiguousarray(theta0, dtype=np.float64).reshape(-1),
                np.repeat(np.asarray(its0, dtype=np.int64).reshape(-1), n),
                np.ones(theta0.size, dtype=bool),
            )
        elif rows is not None:
            sol, diag = rows
        elif grav is not None:  # self-weight couples the joints
            sol = solve_coupled(prob, grav, tol=tol, max_iter=max_iter or 200, kind=coupled)
        elif method == "energy":
            sol = solve_energy(prob, tol=tol, max_iter=max_iter or 200)
        else:
            sol = solve_fixed_point(prob, tol=tol, max_iter=max_iter or 1000)
        contact = None
        if self_contact:
            # From the NumPy solve, the contact solve starts where the row code would have put the
            # joints (its bits, not NumPy's round-off): where a shape has two mirror-image contact
            # minima the last bit of the start picks one, and every backend must pick the same.
            fresh = separable and rows is None and start is None  # the NumPy solve ran
            restart = _row_start(prob, element.n_segments, tol, max_iter) if fresh else None
            from .contact import statics_contact  # the solver's code, loaded when contact is solved

            contact = statics_contact(element, ax, batch, sol.theta, fz, prob, grav, tol, backend,
                                      start is not None, restart)  # fmt: skip
        if contact is not None:  # bodies are slabs: re-solve the cases that interpenetrate
            sol = contact.merge(sol)
        theta = sol.theta
        n = element.n_segments
        fin = None
        if contact is not None and contact.rows.size and fz is None and grav is None and prob.rest is None:
            # The cases solved with contact from the flat reference: the compiled finish where the
            # solve ran compiled, the single call's (selaxis._contact_solver.single_contact), so
            # that a case gives the same bits alone and in any batch.
            from ._contact_solver import compiled_finish, finishes_compiled

            if finishes_compiled(backend, contact.rows.size, n):
                ax_c = np.broadcast_to(ax, batch + (n,)).reshape(-1, n)[contact.rows]
                sub = prob.take(case_rows(contact.rows, n))
                fin = compiled_finish(element, ax_c, theta.reshape(-1, n)[contact.rows], sub)
        # Every case re-solved: the contact solve's residual and stability replace the diagnosis'
        # whole (StaticsContact.override), and the finish has the rest.
        whole = fin is not None and contact is not None and contact.rows.size * n == theta.size
        # Checked, not taken from the solver: the residual with the contact reactions excluded,
        # the limits, and stability (positive curvature, or held by a kink or a limit). Gravity's
        # torque is smooth: it adds to both one-sided slopes, and the Hessian of the whole case
        # decides the curvature (selaxis.gravity.coupled_one_sided).
        if not whole and (rows is None or (contact is not None and contact.rows.size)):
            diag = diagnose(prob, theta, tol) if grav is None else coupled_diagnosis(prob, grav, theta, tol)
    if fin is None or not whole:  # (fin tested for the type checker: whole implies it)
        residual, stable_joint, balanced, at_limit = diag.residual, diag.stable, diag.balanced, diag.at_limit
    else:  # (each of the first three the contact solve's on every row, just below)
        residual, at_limit = np.zeros(theta.shape), fin.at_limit
        stable_joint, balanced = np.zeros(theta.shape, dtype=bool), np.zeros(theta.shape, dtype=bool)
    if contact is not None:  # the re-solved cases: their KKT residual, converged by the contact solve
        residual, stable_joint = contact.override(residual, stable_joint, element.n_segments)
        balanced = balanced.reshape(-1, element.n_segments).copy()
        balanced[contact.rows] = True
        balanced = balanced.reshape(-1)

    shape_n = batch + (n,)
    theta = theta.reshape(shape_n)
    _check_finite(theta, residual)
    converged = np.asarray((sol.converged & balanced).reshape(shape_n).all(-1))
    _check_converged(converged, strict, method)
    if fin is not None and whole:
        tip, energy, through = fin.tip.reshape(batch + (4, 4)), fin.energy.reshape(batch), fin.through
    else:
        _, tip = _chain(element, broadcast_cases(ax, shape_n), theta, fz, keep_bodies=False)
        energy = diag.energy.reshape(shape_n).sum(-1)
        through = np.asarray((prob.model.through_fold(theta.reshape(-1)) & (prob.f > 0)).any(-1))
        if fin is not None and contact is not None:  # the contact cases' from the compiled finish
            tip.reshape(-1, 4, 4)[contact.rows] = fin.tip
            energy = energy.reshape(-1)
            energy[contact.rows] = fin.energy
            energy = energy.reshape(batch)
            through.reshape(-1, n)[contact.rows] = fin.through
    _check_finite(tip)
    return Equilibrium(
        theta=theta,
        forces=broadcast_cases(f, batch + (element.n_tendons,)).copy(),
        axes=broadcast_cases(ax, shape_n).copy(),
        converged=converged,
        iterations=sol.iterations.reshape(shape_n).max(-1),
        residual=residual.reshape(shape_n).max(-1),
        stable=_settled(np.asarray(stable_joint.reshape(shape_n).all(-1)), converged),
        at_limit=at_limit.reshape(shape_n),
        lower=prob.lower.reshape(shape_n),
        upper=prob.upper.reshape(shape_n),
        limit_margin=np.minimum(prob.upper - theta.reshape(-1), theta.reshape(-1) - prob.lower).reshape(
            shape_n
        ),
        energy=energy,
        tip=tip,
        method=method,
        chord_through_fold=through.reshape(shape_n),
        solid_beyond_validity=solid_beyond_validity(element, ax, theta),
        touching=None if contact is None else contact.touching.reshape(batch + (n + 1, n + 1)),
    )


# Inverse statics lives in its own module; its public names are this module's, loaded on first use
# (PEP 562), so that a forward solve alone (``selaxis forward``) does not load the inverse's code.
if TYPE_CHECKING:
    from ._inverse import InverseStatics, inverse_statics
else:  # hidden from mypy, which would otherwise accept any ``statics.<typo>``
    _INVERSE = f"{__package__}._inverse"
    __getattr__ = lazy_getattr(__name__, {"InverseStatics": _INVERSE, "inverse_statics": _INVERSE})
