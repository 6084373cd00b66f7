"""Design for a task: choose fold lines, segment lengths and tendon offsets (docs/design.md).

The paper selects axes on a fixed element; a designer asks which element to build so that a set of
tip targets is reachable with few melt steps and little force. :func:`design_element` searches a few bounded
design variables,

- ``diagonal_angle_deg``: the two diagonal fold lines of every segment at +-angle from x, deg;
- ``segment_length``: one length for all segments, or one range per segment, mm;
- ``tendon_offset``: |z| of the tendons, mm;
- ``segments``: the number of segments (an integer),

with the planner inside: each candidate element is scored by planning every target
(:func:`~selaxis.plan`) and taking the weighted mean of the errors the plans leave, plus optional
terms for the largest plan force and the selective workspace.

**The optimiser** is SciPy's differential evolution with ``integrality`` for ``segments``. The
objective is a handful of bounded variables, one of them an integer, and it is non-smooth (the
planner's discrete choice of axes jumps as the geometry changes, and a target switches between
reached and missed), so gradient methods and CMA-ES's smooth-model assumption fit it badly, while
differential evolution needs only values, handles bounds and integers natively, evaluates a whole
generation at once (``vectorized``), which is what the scale-out needs, and is deterministic for a
seed. It is already a dependency. A design that puts a fold line outside its segment (the angle
below ``atan(width / length)``) is infeasible: it gets a penalty above every feasible value that
grows with the violation, so the search is pushed back into the feasible set.

The task is read from TOML (format in ``examples/task.toml``); degrees appear only there.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ._arrays import (
    as_float_array,
    as_items,
    as_vector,
    boolean,
    finite_number,
    force_bound,
    nonnegative_number,
    positive_integer,
    positive_number,
    seed_value,
)
from ._distributed import check_client, run_tasks
from ._errors import ElementFileError, InputError
from .geometry import TRANSVERSE_DEG, Element, FoldLine, Tendon, _check_element
from .gravity import one_gravity
from .io import _check_keys, read_toml
from .planning import Plan, _plan_each, _tip_position, _tip_rotation
from .tendons import _check_convex

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

__all__ = ["Design", "DesignResult", "Evaluation", "Target", "Task", "design_element", "design_figure"]

#: Objective of an infeasible design, mm, before its violation (deg) is added: above any error.
_PENALTY_MM = 1e4
_VARIABLES = ("segments", "diagonal_angle_deg", "segment_length", "tendon_offset")


# ------------------------------------------------------------------------------- the task
def _read_only(obj: Any, name: str) -> None:
    """Store a read-only copy of the array attribute ``name`` of a frozen dataclass (STYLE 17)."""
    value = getattr(obj, name)
    if value is not None:
        arr = np.array(value, copy=True)
        arr.setflags(write=False)
        object.__setattr__(obj, name, arr)


@dataclass(frozen=True)
class Target:
    """One tip target of a task.

    Attributes
    ----------
    position : ndarray, shape (3,)
        Tip position in the base frame S, mm.
    rotation : ndarray, shape (3, 3), or None
        Tip orientation ``R_s_tip``.
    shape : ndarray, shape (N, 3), or None
        Mid-line points at the segment ends X_1 .. X_N, mm (needs a fixed number of segments).
    weight : float
        Weight of this target's error in the objective.
    """

    position: NDArray[np.float64]
    rotation: NDArray[np.float64] | None = None
    shape: NDArray[np.float64] | None = None
    weight: float = 1.0

    def __post_init__(self) -> None:
        # The checks of a task file's [[target]] tables too (the reader builds its Targets here).
        object.__setattr__(self, "position", _tip_position(self.position, "position"))
        if self.rotation is not None:
            object.__setattr__(self, "rotation", _tip_rotation(self.rotation, "rotation"))
        if self.shape is not None:
            shape = as_float_array(self.shape, "shape", 3, "mm")
            if shape.ndim != 2:
                raise InputError(f"shape must be a list of [x, y, z] points (mm), got shape {shape.shape}")
            object.__setattr__(self, "shape", shape)
        object.__setattr__(self, "weight", positive_number("weight", self.weight))
        for name in ("position", "rotation", "shape"):
            _read_only(self, name)


@dataclass(frozen=True)
class Task:
    """What the designed element must do, and the design space.

    Attributes
    ----------
    targets : tuple of Target
    steps : int
        Melt steps allowed per target.
    force_max : float
        Largest tension of any step, N.
    tolerance_mm : float
        A target is reached when the plan's error is at most this, mm.
    angle_tolerance : float
        Orientation tolerance, rad.
    space : dict
        Design variable -> (lo, hi) bounds; ``segment_length`` may instead hold one (lo, hi) per
        segment. Units: deg for ``diagonal_angle_deg``, mm for lengths and offsets, a count for
        ``segments``. Variables not given keep the base element's value.
    force_weight : float
        Objective term per N of the largest total force of any target's plan, mm/N.
    workspace_weight : float
        Objective reduction per 1,000 occupied 2 mm voxels of the selective workspace, mm.
    convex : {"wrap", "arc", "chord"}
        Convex-side span model of every equilibrium of the search (TOML ``[task] convex``).
    gravity : tuple of float or None
        Gravity in the base frame, m/s^2 (TOML ``[task] gravity``); None: weightless.
    self_contact : bool
        Bodies are slabs that must not interpenetrate in the plans and the workspace sweep
        (TOML ``[task] self_contact``, default true; false: the paper's model).
    """

    targets: tuple[Target, ...]
    steps: int = 1
    force_max: float = 20.0
    tolerance_mm: float = 0.5
    angle_tolerance: float = math.radians(2.0)
    space: dict[str, Any] = field(default_factory=dict)
    force_weight: float = 0.0
    workspace_weight: float = 0.0
    convex: str = "wrap"
    gravity: tuple[float, float, float] | None = None
    self_contact: bool = True

    def __post_init__(self) -> None:
        # Every check of a task file too: the reader builds its Task here (_task_from_dict).
        _check_convex(self.convex)
        object.__setattr__(self, "self_contact", boolean("self_contact", self.self_contact))
        object.__setattr__(self, "gravity", one_gravity(self.gravity))
        targets = as_items("targets", self.targets, "a non-empty sequence of Target")
        if not targets or not all(isinstance(t, Target) for t in targets):
            raise InputError(f"targets must be a non-empty sequence of Target, got {self.targets!r:.80}")
        object.__setattr__(self, "targets", targets)
        object.__setattr__(self, "steps", positive_integer("steps", self.steps))
        object.__setattr__(self, "force_max", force_bound("force_max", self.force_max))
        object.__setattr__(self, "tolerance_mm", positive_number("tolerance_mm", self.tolerance_mm, "mm"))
        object.__setattr__(
            self, "angle_tolerance", positive_number("angle_tolerance", self.angle_tolerance, "rad")
        )
        object.__setattr__(self, "space", _checked_space(self.space))
        # (named by the task file's keys too, which differ)
        for name, key, unit in (("force_weight", "force", "mm/N"), ("workspace_weight", "workspace", "mm")):
            weight = nonnegative_number(f"{name} ([objectives] {key})", getattr(self, name), unit)
            object.__setattr__(self, name, weight)

    @classmethod
    def from_toml(cls, path: str | Path) -> Task:
        """Read a task file (format in ``examples/task.toml``); errors name the file and key."""
        return _task_from_dict(read_toml(path), str(path))


def _pair(name: str, value: Any, integer: bool = False) -> tuple[float, float]:
    """The bounds (lo, hi) of a design variable: two finite numbers, lo <= hi (whole numbers for
    ``integer``), as floats."""
    lo = hi = math.nan
    if isinstance(value, (list, tuple, np.ndarray)) and len(value) == 2:
        try:
            lo, hi = (finite_number(name, v) for v in value)
        except InputError:
            pass
    if not lo <= hi or (integer and not (lo.is_integer() and hi.is_integer())):  # (NaN: not ok)
        kind = "whole numbers" if integer else "numbers"
        raise InputError(f"{name} must be [lo, hi] with lo <= hi ({kind}), got {value!r}")
    return lo, hi


def _listed_pairs(value: Any) -> bool:
    """Whether ``value`` lists one (lo, hi) pair per segment (not one pair)."""
    return (
        isinstance(value, (list, tuple)) and bool(value) and all(isinstance(x, (list, tuple)) for x in value)
    )


def _checked_space(space: Any) -> dict[str, Any]:
    """A task's design space, checked: variable -> (lo, hi) with lo <= hi, a whole segment count of
    at least 1, a diagonal angle in (0, 90) deg, positive lengths and offsets (mm). One (lo, hi)
    per segment of ``segment_length`` fixes ``segments`` at their number."""
    if not isinstance(space, Mapping):
        raise InputError(f"space must be a dict of design variable -> (lo, hi), got {space!r}")
    unknown = [name for name in space if name not in _VARIABLES]
    if unknown:
        raise InputError(f"space: unknown variable {unknown[0]!r}; allowed: {', '.join(_VARIABLES)}")
    out: dict[str, Any] = {}
    if "segments" in space:
        lo, hi = _pair("space: segments", space["segments"], integer=True)
        if lo < 1:
            raise InputError(f"space: segments must be at least 1, got {space['segments']!r}")
        out["segments"] = (lo, hi)
    if "diagonal_angle_deg" in space:
        lo, hi = _pair("space: diagonal_angle_deg", space["diagonal_angle_deg"])
        if not 0.0 < lo <= hi < TRANSVERSE_DEG:
            raise InputError(
                "space: diagonal_angle_deg must lie in (0, 90) deg (90 is the transverse line), got "
                f"{space['diagonal_angle_deg']!r}"
            )
        out["diagonal_angle_deg"] = (lo, hi)
    if "segment_length" in space:
        v = space["segment_length"]
        ranges: Any
        if _listed_pairs(v):
            ranges = tuple(_pair(f"space: segment_length[{i}]", x) for i, x in enumerate(v))
            if "segments" in out and out["segments"] != (len(ranges), len(ranges)):
                raise InputError(
                    f"space: segment_length gives {len(ranges)} ranges (one per segment), so segments "
                    f"must be fixed at {len(ranges)}, got {space['segments']!r}"
                )
            out["segments"] = (float(len(ranges)),) * 2
        else:
            ranges = _pair("space: segment_length", v)
        if min(np.reshape(ranges, (-1, 2))[:, 0]) <= 0:
            raise InputError(f"space: segment_length must be positive (mm), got {v!r}")
        out["segment_length"] = ranges
    if "tendon_offset" in space:
        lo, hi = _pair("space: tendon_offset", space["tendon_offset"])
        if lo <= 0:
            raise InputError(f"space: tendon_offset must be positive (mm), got {space['tendon_offset']!r}")
        out["tendon_offset"] = (lo, hi)
    return out


def _target_from_dict(where: str, t: Any) -> Target:
    """A ``[[target]]`` table's Target, checked by its constructor (rotation_deg turned into R)."""
    _check_keys(where, t, {"position", "rotation_deg", "shape", "weight"})
    if "position" not in t:
        raise ElementFileError(f"{where}: missing key 'position' (x, y, z in mm)")
    try:
        rot = None
        if "rotation_deg" in t:
            rpy = as_vector(t["rotation_deg"], "rotation_deg (roll, pitch, yaw)", 3, "deg")
            from scipy.spatial.transform import Rotation

            rot = Rotation.from_euler("xyz", rpy, degrees=True).as_matrix()
        return Target(t["position"], rot, t.get("shape"), t.get("weight", 1.0))
    except InputError as exc:
        raise ElementFileError(f"{where}: {exc}") from None


def _task_from_dict(data: dict[str, Any], source: str) -> Task:
    """A task file's Task: its tables' keys here, their values checked by the constructors."""
    _check_keys(source, data, {"task", "target", "space", "objectives"})
    head = _check_keys(
        f"{source}: [task]",
        data.get("task", {}),
        {"steps", "force_max", "tolerance_mm", "angle_tolerance_deg", "convex", "gravity", "self_contact"},
    )
    targets = data.get("target")
    if not isinstance(targets, list) or not targets:
        raise ElementFileError(f"{source}: needs at least one [[target]] table")
    obj = _check_keys(f"{source}: [objectives]", data.get("objectives", {}), {"force", "workspace"})
    space = _check_keys(f"{source}: [space]", data.get("space", {}), set(_VARIABLES))
    checked = tuple(_target_from_dict(f"{source}: target[{i}]", t) for i, t in enumerate(targets))
    try:
        return Task(
            targets=checked,
            steps=head.get("steps", 1),
            force_max=head.get("force_max", 20.0),
            tolerance_mm=head.get("tolerance_mm", 0.5),
            angle_tolerance=math.radians(
                positive_number("angle_tolerance_deg", head.get("angle_tolerance_deg", 2.0), "deg")
            ),
            space=space,
            force_weight=obj.get("force", 0.0),
            workspace_weight=obj.get("workspace", 0.0),
            convex=head.get("convex", "wrap"),
            gravity=head.get("gravity"),
            self_contact=head.get("self_contact", True),
        )
    except InputError as exc:  # the constructor's words, in the file's: its table and key
        raise ElementFileError(f"{source}: {_file_words(str(exc))}") from None


#: The Task constructor's argument names as a task file writes them (table and key).
_FILE_KEYS = {
    "force_weight ([objectives] force)": "[objectives] force",
    "workspace_weight ([objectives] workspace)": "[objectives] workspace",
    "space: ": "[space] ",
    **{
        key: f"[task] {key}"
        for key in ("steps", "force_max", "tolerance_mm", "convex", "gravity", "self_contact")
    },
}


def _file_words(message: str) -> str:
    """``message`` of the Task constructor with its leading argument named as the file names it."""
    for name, key in _FILE_KEYS.items():
        if message.startswith(name):
            return key + message[len(name) :]
    return message


# --------------------------------------------------------------------- variables <-> element
@dataclass(frozen=True)
class _Space:
    """The search box: names, bounds and which are integers (internal)."""

    names: tuple[str, ...]
    lower: NDArray[np.float64]
    upper: NDArray[np.float64]
    integer: NDArray[np.bool_]
    fixed: dict[str, float | int]  # ranges with lo == hi: not searched

    @classmethod
    def of(cls, task: Task) -> _Space:
        names: list[str] = []
        lo: list[float] = []
        hi: list[float] = []
        integer: list[bool] = []
        for name in _VARIABLES:
            if name not in task.space:
                continue
            bounds = task.space[name]
            if name == "segment_length" and isinstance(bounds[0], tuple):
                for i, b in enumerate(bounds):
                    names.append(f"segment_length_{i + 1}")
                    lo.append(b[0])
                    hi.append(b[1])
                    integer.append(False)
                continue
            names.append(name)
            lo.append(bounds[0])
            hi.append(bounds[1])
            integer.append(name == "segments")
        lower, upper, isint = np.array(lo), np.array(hi), np.array(integer, dtype=bool)
        pinned = lower == upper
        fixed = {
            n: int(v) if i else float(v) for n, v, i, p in zip(names, lower, isint, pinned, strict=True) if p
        }
        free = ~pinned
        return cls(
            tuple(n for n, f in zip(names, free, strict=True) if f),
            lower[free],
            upper[free],
            isint[free],
            fixed,
        )

    def values(self, x: NDArray[np.float64]) -> dict[str, float | int]:
        """Design values of a search vector, the fixed ones included (integers rounded)."""
        v = {n: int(round(a)) if i else float(a) for n, a, i in zip(self.names, x, self.integer, strict=True)}
        return {**self.fixed, **v}


def _diagonal_angle(base: Element) -> float:
    """The base element's diagonal angle, rad (its first non-transverse candidate), or 45 deg."""
    for fl in base.candidates[0]:
        if abs(fl.angle - math.pi / 2) > 1e-12:
            return min(fl.angle, math.pi - fl.angle)
    return math.pi / 4


def _lengths(base: Element, v: dict[str, float | int]) -> tuple[float, ...]:
    """Segment lengths of design values ``v``: one per segment, one shared, or the base's."""
    if "segment_length_1" in v:  # one range per segment: the count is theirs
        return tuple(
            float(v[f"segment_length_{i + 1}"]) for i in range(len(v)) if f"segment_length_{i + 1}" in v
        )
    n = int(v.get("segments", base.n_segments))
    if "segment_length" in v:
        return (float(v["segment_length"]),) * n
    if n == base.n_segments:
        return base.segment_lengths
    return (float(np.mean(base.segment_lengths)),) * n


def _build(base: Element, v: dict[str, float | int]) -> Element:
    """The element of design values ``v`` (missing ones from ``base``); raises InputError if invalid.

    Every segment takes segment 1's candidates of ``base`` with the diagonals turned to +-angle
    (their stiffness kept); tendons keep their y and side, with |z| = ``tendon_offset``, and are
    fixed at the segment boundaries.
    """
    lengths = _lengths(base, v)
    n = len(lengths)
    angle = (
        math.radians(float(v["diagonal_angle_deg"])) if "diagonal_angle_deg" in v else _diagonal_angle(base)
    )
    group = []
    for fl in base.candidates[0]:
        if abs(fl.angle - math.pi / 2) <= 1e-12:
            group.append(fl)
        else:
            a = angle if fl.angle < math.pi / 2 else -angle
            group.append(FoldLine(a, fl.stiffness, f"diagonal {math.degrees(a):+.4g}"))
    tendons = base.tendons
    thickness = base.thickness
    if "tendon_offset" in v:
        a = float(v["tendon_offset"])
        tendons = tuple(Tendon(t.y, math.copysign(a, t.z), None, t.name) for t in base.tendons)
        thickness = 2 * a
    elif n != base.n_segments or lengths != base.segment_lengths:
        tendons = tuple(Tendon(t.y, t.z, None, t.name) for t in base.tendons)
    return Element(
        segment_lengths=lengths,
        width=base.width,
        candidates=(tuple(group),) * n,
        solid_stiffness=(base.solid_stiffness[0],) * n,
        tendons=tendons,
        thickness=thickness,
        name="designed element",
    )


def _violation_deg(base: Element, v: dict[str, float | int]) -> float:
    """How far (deg) the diagonal angle is below ``atan(width / length)`` of the shortest segment."""
    if "diagonal_angle_deg" not in v:
        return 0.0
    least = math.degrees(math.atan2(base.width, min(_lengths(base, v))))
    return max(0.0, least - float(v["diagonal_angle_deg"]))


# ----------------------------------------------------------------------------- evaluation
@dataclass(frozen=True)
class Evaluation:
    """One design the search scored.

    Attributes
    ----------
    variables : dict
        Design variable -> value (deg, mm, or a count for ``segments``).
    objective : float
        Weighted mean target error plus the optional terms, mm (a penalty if infeasible).
    errors_mm : ndarray, shape (T,)
        Planner error per target (position plus orientation and shape terms), mm; NaN if infeasible.
    max_force : float
        Largest total force of any target's plan, N (NaN if infeasible).
    voxels : int or None
        Selective-workspace 2 mm voxels, if the task weighs the workspace.
    feasible : bool
    reached : ndarray of bool, shape (T,)
        The plan meets every tolerance of the target (position, orientation, shape).
    """

    variables: dict[str, float | int]
    objective: float
    errors_mm: NDArray[np.float64]
    max_force: float
    voxels: int | None
    feasible: bool
    reached: NDArray[np.bool_]

    def __post_init__(self) -> None:
        _read_only(self, "errors_mm")
        _read_only(self, "reached")


def _plans(task: Task, element: Element) -> list[Plan]:
    """Plan every target of the task on ``element`` (the planner inside the search): each the plan
    :func:`~selaxis.planning.plan` makes of it, the work that does not depend on the target done
    once (``planning._plan_each``)."""
    return _plan_each(
        element,
        [(t.position, t.rotation, t.shape) for t in task.targets],
        steps=task.steps,
        tol=task.tolerance_mm,
        angle_tol=task.angle_tolerance,
        force_max=task.force_max,
        convex=task.convex,  # type: ignore[arg-type]
        gravity=task.gravity,
        self_contact=task.self_contact,
    )


def _score(task: Task, element: Element, plans: list[Plan]) -> tuple[float, NDArray, float, int | None]:
    errors = np.array([p.cost_mm for p in plans])
    weights = np.array([t.weight for t in task.targets])
    max_force = max(p.total_force for p in plans)
    objective = float(weights @ errors / weights.sum()) + task.force_weight * max_force
    voxels = None
    if task.workspace_weight > 0:
        from .workspace import sweep_workspace

        voxels = sweep_workspace(
            element,
            "selective",
            force_max=task.force_max,
            convex=task.convex,  # type: ignore[arg-type]
            gravity=task.gravity,
            self_contact=task.self_contact,
        ).figure_of_merit
        objective -= task.workspace_weight * voxels / 1000.0
    return objective, errors, max_force, voxels


def _evaluate(task: Task, base: Element, space: _Space, x: NDArray[np.float64]) -> Evaluation:
    """Score one design vector ``x`` (module level: a Dask task)."""
    return _evaluate_with_plans(task, base, space, x)[0]


def _evaluate_with_plans(
    task: Task, base: Element, space: _Space, x: NDArray[np.float64]
) -> tuple[Evaluation, list[Plan] | None]:
    """The evaluation of ``x`` and its plans (None for an infeasible design)."""
    v = space.values(x)
    violation = _violation_deg(base, v)
    nan = np.full(len(task.targets), np.nan)
    if violation > 0:
        return Evaluation(v, _PENALTY_MM + violation, nan, math.nan, None, False, nan > 0), None
    try:
        element = _build(base, v)
    except InputError:  # another geometric check of Element (e.g. a fixation point off its body)
        return Evaluation(v, 2 * _PENALTY_MM, nan, math.nan, None, False, nan > 0), None
    plans = _plans(task, element)
    objective, errors, max_force, voxels = _score(task, element, plans)
    reached = np.array([p.reachable for p in plans])
    return Evaluation(v, objective, errors, max_force, voxels, True, reached), plans


# ------------------------------------------------------------------------------- results
@dataclass(frozen=True)
class Design:
    """The best design found and what it does for each target.

    Attributes
    ----------
    element : Element
    variables : dict
        Design variable -> value (deg, mm, or a count).
    errors_mm : ndarray, shape (T,)
        Error the plan leaves per target, mm.
    plans : tuple of Plan
        Per target: the melt steps (axes, forces) and the tip reached.
    objective : float
    reached : ndarray of bool, shape (T,)
        The plan meets every tolerance of the target (position, orientation, shape).
    """

    element: Element
    variables: dict[str, float | int]
    errors_mm: NDArray[np.float64]
    plans: tuple[Plan, ...]
    objective: float
    reached: NDArray[np.bool_]

    def __post_init__(self) -> None:
        _read_only(self, "errors_mm")
        _read_only(self, "reached")

    @property
    def all_reached(self) -> bool:
        return bool(self.reached.all())


@dataclass(frozen=True)
class DesignResult:
    """What :func:`design_element` found.

    Attributes
    ----------
    best : Design
    history : tuple of Evaluation
        Every design scored, in the order the search asked for them.
    pareto : tuple of Evaluation
        Feasible designs no other design beats in both mean target error and largest force (and
        workspace, when weighed), sorted by error.
    n_evaluations : int
        Designs scored (cached repeats not counted).
    seconds : float
        Wall time of the search.
    message : str
        Why the search stopped.
    base : Element
        The element the variables not searched were taken from.
    task : Task
    """

    best: Design
    history: tuple[Evaluation, ...]
    pareto: tuple[Evaluation, ...]
    n_evaluations: int
    seconds: float
    message: str
    base: Element
    task: Task

    @property
    def evaluations_per_second(self) -> float:
        return self.n_evaluations / max(self.seconds, 1e-12)


def _pareto(history: tuple[Evaluation, ...], workspace: bool) -> tuple[Evaluation, ...]:
    ok = [e for e in history if e.feasible]
    seen, unique = set(), []
    for e in ok:
        key = tuple(sorted(e.variables.items()))
        if key not in seen:
            seen.add(key)
            unique.append(e)
    pts = np.array(
        [[np.nanmean(e.errors_mm), e.max_force] + ([-(e.voxels or 0)] if workspace else []) for e in unique]
    )
    keep = []
    for i, p in enumerate(pts):
        dominated = np.any(np.all(pts <= p, axis=1) & np.any(pts < p, axis=1))
        if not dominated:
            keep.append(i)
    return tuple(sorted((unique[i] for i in keep), key=lambda e: float(np.nanmean(e.errors_mm))))


def _check_shapes(task: Task, base: Element, space: _Space) -> None:
    """Shape targets need a fixed segment count equal to their number of points."""
    n = None if "segments" in space.names else int(space.fixed.get("segments", base.n_segments))
    for i, t in enumerate(task.targets):
        if t.shape is not None and (n is None or t.shape.shape != (n, 3)):
            raise InputError(
                f"target {i + 1}: a shape of {len(t.shape)} points needs the segment count fixed at "
                f"{len(t.shape)}, got {'a searched range' if n is None else n} (fix segments in [space])"
            )


class _Abort(BaseException):
    """Carries an error of the objective through differential evolution unchanged (internal)."""


class _Reached(BaseException):
    """Ends the search from inside the objective: the best design so far reaches every target."""


def _run_de(
    search: _Search,
    space: _Space,
    size: tuple[int, int],
    budget: int,
    seed: int,
    callback: Callable[[Any], None] | None = None,
) -> Any:
    from scipy.optimize import differential_evolution

    return differential_evolution(
        search,
        list(zip(space.lower, space.upper, strict=True)),
        popsize=size[0],
        maxiter=budget // size[1] - 1,  # generations after the first population
        rng=np.random.default_rng(seed),
        callback=callback,
        polish=False,
        integrality=space.integer,
        vectorized=True,
        updating="deferred",
    )


class _Search:
    """The vectorised objective DE calls: scores a generation (in tasks), caches, records history."""

    def __init__(
        self,
        task: Task,
        base: Element,
        space: _Space,
        client: Any,
        budget: int,
        progress: Any,
        stop_early: bool = False,
    ) -> None:
        self.task, self.base, self.space, self.client = task, base, space, client
        self.budget, self.progress, self.stop_early = budget, progress, stop_early
        self.cache: dict[bytes, Evaluation] = {}
        self.history: list[Evaluation] = []
        self.keys: list[bytes] = []  # of the history's designs
        #: Index in the history of the first of its least objectives (kept as it grows, not
        #: rescanned; :attr:`best`).
        self.i_best = -1
        #: The plans of the designs scored in this process (by key), for the result.
        self.plans: dict[bytes, list[Plan] | None] = {}

    @property
    def best(self) -> Evaluation | None:
        """The first of the least objectives scored so far (None before any)."""
        return None if self.i_best < 0 else self.history[self.i_best]

    def __call__(self, X: NDArray[np.float64]) -> NDArray[np.float64]:
        try:
            return self._score(X)
        except Exception as exc:  # DE would turn a ValueError into its own RuntimeError
            raise _Abort(exc) from exc

    def _score(self, X: NDArray[np.float64]) -> NDArray[np.float64]:
        xs = np.atleast_2d(X.T)  # DE passes (n_vars, S)
        xs = np.where(self.space.integer, np.round(xs), xs)
        keys = [x.tobytes() for x in xs]
        new = list(dict.fromkeys(k for k in keys if k not in self.cache))
        done = [len(self.history)]

        def tick(_: int) -> None:
            done[0] += 1
            if self.progress is not None:
                self.progress(min(done[0], self.budget), self.budget)

        def task(k: bytes) -> tuple[Task, Element, _Space, NDArray[np.float64]]:
            return (self.task, self.base, self.space, np.frombuffer(k))

        if self.client is not None:
            # one design per task: each plans every target (about 0.04 s of CPU per one-step target)
            results = run_tasks(_evaluate, [task(k) for k in new], self.client, on_done=tick)
            self.cache.update(zip(new, results, strict=True))
        for k in keys:
            if k not in self.cache:  # in process: one design at a time, its plans kept
                self.cache[k], self.plans[k] = _evaluate_with_plans(*task(k))
                tick(0)
            scored = self.cache[k]
            self.history.append(scored)
            self.keys.append(k)
            if self.best is None or scored.objective < self.best.objective:
                self.i_best = len(self.history) - 1
            best = self.history[self.i_best]
            # As soon as the best design scored reaches every target (the same design, and the same
            # history, with or without a client: the history stops at it in generation order).
            if self.stop_early and best.feasible and best.reached.all():
                raise _Reached
        if self.progress is not None:
            self.progress(min(len(self.history), self.budget), self.budget)
        return np.array([self.cache[k].objective for k in keys])


def _population(n_vars: int, budget: int) -> tuple[int, int]:
    """DE's ``popsize`` multiplier and the population it makes: about 8 per variable, 8 to 40, at
    most half the budget, at least 5 (SciPy's smallest); InputError if one population exceeds
    the budget."""
    wanted = min(40, max(8, 8 * n_vars), max(5, budget // 2))
    multiplier = max(1, wanted // n_vars)
    total = max(5, multiplier * n_vars)
    if total > budget:
        raise InputError(
            f"budget must be at least {total} designs (one population for {n_vars} variables), got {budget}"
        )
    return multiplier, total


def design_element(
    task: Task | str | Path,
    base: Element | None = None,
    *,
    budget: int = 200,
    seed: int = 0,
    client: Any = None,
    progress: Callable[[int, int], None] | None = None,
) -> DesignResult:
    """Search the design space of ``task`` for the element that best reaches its targets.

    Parameters
    ----------
    task : Task or path of a task TOML file
    base : Element, optional
        Values of the variables not searched, stiffness and width (default: the paper's element).
    budget : int
        Most designs scored (differential evolution's population times its generations).
    seed : int
        Seed of the search; the same seed gives the same result, with or without a client.
    client : dask.distributed.Client, optional
        Score each generation's designs as tasks on its workers (one design per task).
    progress : callable, optional
        ``progress(done, total)`` in designs scored.

    Returns
    -------
    DesignResult
        ``best.element``, ``best.variables``, ``best.errors_mm``, ``best.plans``; ``history``;
        ``pareto``.

    Notes
    -----
    The objective of a design is

    .. math:: J = \\frac{\\sum_t w_t e_t}{\\sum_t w_t} + c_F \\max_t F_t - c_W \\frac{V}{1000}

    with e_t the planner's error for target t (mm, plus 20 mm/rad of orientation error and the
    shape error where asked), F_t the total force of its plan (N), V the selective workspace in
    2 mm voxels and c_F, c_W the task's ``[objectives]`` weights. The search stops at the budget,
    when DE converges, or as soon as every target is within tolerance when no other objective is
    weighed.
    """
    if isinstance(task, (str, Path)):
        task = Task.from_toml(task)
    if not isinstance(task, Task):
        raise InputError(f"task must be a Task or a task file name, got {type(task).__name__}")
    base = Element.default() if base is None else base
    _check_element(base, "base")
    budget = positive_integer("budget", budget)
    seed = seed_value("seed", seed)
    check_client(client)
    space = _Space.of(task)
    if not space.names:
        raise InputError(
            "the task's [space] names no design variable to search; "
            "give at least one [lo, hi] range with lo < hi"
        )
    _check_shapes(task, base, space)
    size = _population(len(space.names), budget)
    stop_early = task.force_weight == 0 and task.workspace_weight == 0
    search = _Search(task, base, space, client, budget, progress, stop_early)

    start = time.perf_counter()
    stopped = "every target within tolerance"
    try:
        stopped = str(_run_de(search, space, size, budget, seed).message)
    except _Abort as abort:
        raise abort.args[0] from None
    except _Reached:
        pass
    seconds = time.perf_counter() - start
    history = tuple(search.history)
    i_best = search.i_best  # the first of the least objectives, kept by the search as it grew
    best_eval = history[i_best]
    if not best_eval.feasible:
        raise InputError("no design in [space] is feasible: every diagonal leaves its segment")
    element = _build(base, best_eval.variables)
    # Its plans were kept by the search, or are planned anew (deterministic: the same plans the
    # search scored); its score is the search's, not computed a second time.
    plans = search.plans.get(search.keys[i_best]) or _plans(task, element)
    best = Design(
        element=element,
        variables=best_eval.variables,
        errors_mm=best_eval.errors_mm,
        plans=tuple(plans),
        objective=best_eval.objective,
        reached=best_eval.reached,
    )
    message = "every target within tolerance" if best.all_reached and stop_early else stopped
    return DesignResult(
        best=best,
        history=history,
        pareto=_pareto(history, task.workspace_weight > 0),
        n_evaluations=len(set(search.keys)),  # designs in the history (a client may score more)
        seconds=seconds,
        message=message,
        base=base,
        task=task,
    )


# ------------------------------------------------------------------------------ the figure
def design_figure(result: DesignResult, *, compare_base: bool = True) -> Figure:
    """Two panels: the objective over the search, and the best design's tip against each target.

    Left: every design's objective in the order scored (infeasible ones left out) and the best so
    far. Right: each target (cross) and the tip its plan reaches on the best design (circle), seen
    from the side (x, z), labelled with the error; with ``compare_base`` also the nearest tip the
    base element's plan reaches (grey square), planned here.
    """
    import matplotlib.pyplot as plt

    if not isinstance(result, DesignResult):
        raise InputError(f"result must be a DesignResult, got {type(result).__name__}")
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(10, 4.2))
    obj = np.array([e.objective if e.feasible else np.nan for e in result.history])
    k = np.arange(1, len(obj) + 1)
    ax0.plot(k, obj, ".", color="tab:grey", ms=4, label="design scored")
    ax0.plot(
        k, np.fmin.accumulate(np.where(np.isnan(obj), np.inf, obj)), color="tab:blue", label="best so far"
    )
    ax0.axhline(result.task.tolerance_mm, ls="--", color="tab:red", lw=1, label="tolerance")
    if np.nanmin(obj) > 0:
        ax0.set_yscale("log")
    else:  # a workspace term can make the objective negative
        ax0.set_yscale("symlog", linthresh=result.task.tolerance_mm / 10)
    ax0.set_xlabel("evaluation (in search order, repeats included)")
    ax0.set_ylabel("objective (mm)")
    ax0.set_title("differential evolution: objective over the search")
    ax0.legend(frameon=False)
    best = result.best
    if compare_base:
        base_plans = _plans(result.task, result.base)
        for p in base_plans:
            ax1.plot([p.target[0], p.tip_position[0]], [p.target[2], p.tip_position[2]], ":", color="0.6")
            ax1.plot(*p.tip_position[[0, 2]], "s", color="0.6", mfc="none", ms=7)
        errors = ", ".join(f"{p.cost_mm:.2f}" for p in base_plans)
        label = f"base element ({_short(result.base)}): {errors} mm"
        ax1.plot([], [], "s", color="0.6", mfc="none", label=label)
    for i, p in enumerate(best.plans):
        c = f"C{i % 10}"
        ax1.plot(*p.target[[0, 2]], "x", color=c, ms=9, mew=2)
        ax1.plot(*p.tip_position[[0, 2]], "o", color=c, mfc="none", ms=9)
        ax1.annotate(
            f"target {i + 1}: {best.errors_mm[i]:.2f} mm",
            p.tip_position[[0, 2]],
            xytext=(6, 6),
            textcoords="offset points",
            fontsize=8,
            color=c,
        )
    ax1.set_xlabel("x (mm)")
    ax1.set_ylabel("z (mm)")
    ax1.set_aspect("equal", adjustable="datalim")
    values = ", ".join(f"{n} = {v:.4g}" for n, v in best.variables.items())
    ax1.set_title(f"best design: {values}", fontsize=9)
    ax1.plot([], [], "kx", label="target")
    ax1.plot([], [], "ko", mfc="none", label="tip reached, best design")
    ax1.legend(frameon=False, fontsize=8)
    fig.tight_layout()
    return fig


def _short(element: Element) -> str:
    return f"diagonal {math.degrees(_diagonal_angle(element)):.4g} deg"
