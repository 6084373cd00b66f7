"""Planning: which axes to melt, which tendon to pull, how hard and in which order
(docs/workspace.md, "Planning: which axes to melt").

The paper leaves as future work "an intelligent method of determining which axes need to be
melted" for a desired result. :func:`plan` searches the discrete space of melt steps (axis
selection x tendon, one tendon pulled per step) with coarse batched sweeps and refines the forces
continuously:

1. **one step**: every (axes, tendon) option at ``n_coarse`` force levels in [0, force_max]; the
   best level of each option that could still make the plan (:func:`_worth_refining`) is refined
   by a batched golden-section search on the force.
2. **k steps** (only if fewer steps did not reach the target): ``n_branch`` force levels per step
   from a beam of frozen states of the previous step, as many states as ``budget`` equilibria
   allow, half the ones whose tips are nearest the target and half drawn at random (seeded);
   the best ``n_refine`` sequences are refined by coordinate-wise golden-section searches on
   every step's force.

Plans that reach the target within tolerance are ranked by the number of steps, then by the total
force (the physically cheaper plan); otherwise the nearest plan found is returned with
``reachable`` False. Every plan is replayed through :class:`~selaxis.sequences.MeltState` before it
is returned, and the tip reported is the replayed one. Unstable or unconverged equilibria are
never part of a plan.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._arrays import (
    as_float_array,
    as_vector,
    boolean,
    force_bound,
    positive_integer,
    positive_number,
    seed_value,
)
from ._errors import InputError, UnreachableError
from .geometry import Element, _check_element
from .gravity import one_gravity
from .kinematics import FrozenShape, TipPose, _poses
from .sequences import MeltState, _states, run_sequence
from .statics import Equilibrium, reusing_references
from .tendons import ConvexModel, _check_convex
from .workspace import _Paths, melt_options, solve_paths, sweep_statics

__all__ = ["Plan", "PlanStep", "plan"]

_GOLDEN = (np.sqrt(5.0) - 1.0) / 2.0
#: Golden-section iterations per coordinate: the bracket shrinks by 0.618**40 ~ 4e-9.
_GOLDEN_ITERATIONS = 40


#: mm of tip error per rad of orientation error in a plan's cost (:attr:`Plan.cost_mm`).
ORIENTATION_WEIGHT = 20.0


@dataclass(frozen=True)
class PlanStep:
    """One melt step of a plan.

    Attributes
    ----------
    axes : ndarray of int, shape (N,)
        Axis melted per segment (0: solid).
    forces : ndarray, shape (m,)
        Tendon tensions, N (one tendon pulled).
    """

    axes: NDArray[np.int64]
    forces: NDArray[np.float64]


@dataclass(frozen=True)
class Plan(TipPose):
    """A melt plan and the tip it achieves when replayed from the flat strip.

    Attributes
    ----------
    steps : tuple of PlanStep
        In order; replay with :meth:`replay` (``run_sequence``).
    tip : ndarray, shape (4, 4)
        Tip pose ``T_s_tip`` after the replay with the last step's forces held, mm.
    target : ndarray, shape (3,)
        Target tip position, mm.
    error_mm : float
        Distance of the tip from the target position, mm.
    orientation_error_rad : float or None
        Rotation angle between tip and target orientation, rad (None without a target rotation).
    shape_error_mm : float or None
        RMS distance of the segment boundaries from the target shape, mm (None without one).
    reachable : bool
        Every requested error is within tolerance.
    nearest : ndarray, shape (3,), or None
        When not reachable: the nearest tip position found (the plan's own tip).
    tol_mm : float
    angle_tol_rad : float
    n_evaluated : int
        Equilibria solved during the search.
    expected_error_mm : float or None
        With ``robust=True``: mean distance of the tip from the target over the stiffness spread
        (Monte Carlo over the element's stiffness standard deviations), mm; ``error_mm`` stays the
        nominal distance.
    nominal_expected_error_mm : float or None
        With ``robust=True``: the same for the plan the nominal ranking would have chosen.
    convex : str
        Convex-side span model the plan was computed (and is replayed) with.
    gravity : tuple of float or None
        Gravity, m/s^2, the plan was computed with (None: weightless).
    orientation_weight : float
        Weight of the orientation error in the search's cost, mm/rad (:attr:`cost_mm`).
    self_contact : bool
        Bodies were slabs that must not interpenetrate: the search left out shapes whose bodies
        would, and the replay is contact-limited (False: the paper's model).
    touching : ndarray of bool, shape (N + 1, N + 1), or None
        Which bodies touch in the replayed shape under the last load (None without self-contact).
    """

    steps: tuple[PlanStep, ...]
    tip: NDArray[np.float64]
    target: NDArray[np.float64]
    error_mm: float
    orientation_error_rad: float | None
    shape_error_mm: float | None
    reachable: bool
    nearest: NDArray[np.float64] | None
    tol_mm: float
    angle_tol_rad: float
    n_evaluated: int
    expected_error_mm: float | None = None
    nominal_expected_error_mm: float | None = None
    convex: str = "wrap"
    gravity: tuple[float, ...] | None = None
    self_contact: bool = True
    touching: NDArray[np.bool_] | None = None
    orientation_weight: float = ORIENTATION_WEIGHT

    @property
    def cost_mm(self) -> float:
        """The search's cost of the plan, mm: ``error_mm + orientation_weight *
        orientation_error_rad + shape_error_mm`` (the terms of the target asked for)."""

        def arr(x: float | None) -> NDArray[np.float64] | None:
            return None if x is None else np.array(x)

        errors = _Errors(np.array(self.error_mm), arr(self.orientation_error_rad), arr(self.shape_error_mm))
        return float(_cost(errors, self.orientation_weight))

    @property
    def total_force(self) -> float:
        """Sum of the tensions over all steps, N."""
        return float(sum(s.forces.sum() for s in self.steps))

    def replay(self, element: Element) -> MeltState:
        """Run the plan through :class:`MeltState` from the flat strip (with the plan's model)."""
        return run_sequence(
            element,
            [(s.axes, s.forces) for s in self.steps],
            convex=self.convex,  # type: ignore[arg-type]
            gravity=self.gravity,  # type: ignore[arg-type]
            self_contact=self.self_contact,
        )


# --------------------------------------------------------------------------- the objective
@dataclass(frozen=True)
class _Errors:
    """Errors of a batch of tip poses from the goal, each (B,); None where not requested."""

    position: NDArray[np.float64]  # mm
    orientation: NDArray[np.float64] | None  # rad
    shape: NDArray[np.float64] | None  # RMS of the segment ends, mm


def _cost(e: _Errors, weight: float) -> NDArray[np.float64]:
    """The search's objective: position error + ``weight`` (mm/rad) x orientation error + shape
    error, mm (of a batch during the search, of a plan's errors in :attr:`Plan.cost_mm`)."""
    c = e.position.copy()
    if e.orientation is not None:
        c = c + weight * e.orientation
    if e.shape is not None:
        c = c + e.shape
    return c


@dataclass(frozen=True)
class _Goal:
    position: NDArray[np.float64]  # (3,)
    rotation: NDArray[np.float64] | None  # (3, 3)
    shape: NDArray[np.float64] | None  # (N, 3)
    weight: float  # mm/rad
    tol: float
    angle_tol: float
    #: Keyword arguments of every equilibrium: the convex-side model and gravity.
    statics: dict[str, Any] = field(default_factory=dict)

    def errors(
        self,
        element: Element,
        axes: NDArray[np.int64],
        theta: NDArray[np.float64],
        frozen: FrozenShape | None,
        tip: NDArray[np.float64],
    ) -> _Errors:
        """Position, orientation and shape errors of the batch of tip poses ``tip`` (..., 4, 4)."""
        pos = np.linalg.norm(tip[..., :3, 3] - self.position, axis=-1)
        ang = None
        if self.rotation is not None:
            # ||R - R_t||_F = 2 sqrt(2) sin(angle / 2): accurate near 0, unlike arccos of the trace
            chord = np.linalg.norm(tip[..., :3, :3] - self.rotation, axis=(-2, -1)) / (2 * np.sqrt(2.0))
            ang = 2.0 * np.arcsin(np.clip(chord, 0.0, 1.0))
        shp = None
        if self.shape is not None:
            # (the search's own axes, equilibria and references: their kinematics without the
            # public function's checks of them again, the rotations' orthonormality the dearest)
            bodies = _poses(element, axes, theta, frozen).bodies
            bodies = bodies[..., 1:, :, :]
            x = element.boundaries[1:]
            pts = bodies[..., :3, 0] * x[:, None] + bodies[..., :3, 3]
            shp = np.sqrt((np.linalg.norm(pts - self.shape, axis=-1) ** 2).mean(-1))
        return _Errors(pos, ang, shp)

    def cost(self, e: _Errors) -> NDArray[np.float64]:
        """The search's objective (:func:`_cost`), mm."""
        return _cost(e, self.weight)

    def take(self, index: NDArray[np.intp]) -> _Goal:
        """The rows ``index`` of a goal of one target per candidate (:func:`_stacked`); a goal of
        one target serves every candidate as it is."""
        if self.position.ndim == 1:
            return self
        return replace(
            self,
            position=self.position[index],
            rotation=None if self.rotation is None else self.rotation[index],
            shape=None if self.shape is None else self.shape[index],
        )

    def within(self, e: _Errors) -> NDArray[np.bool_]:
        """Every requested error within its tolerance."""
        ok = e.position <= self.tol
        if e.orientation is not None:
            ok = ok & (e.orientation <= self.angle_tol)
        if e.shape is not None:
            ok = ok & (e.shape <= self.tol)
        return ok


@dataclass(frozen=True)
class _Sequences:
    """A batch of B candidate melt sequences of k steps, one tendon pulled per step."""

    axes: NDArray[np.int64]  # (B, k, N)
    tendon: NDArray[np.int64]  # (B, k)
    force: NDArray[np.float64]  # (B, k), N

    def rows(self, index: slice | NDArray[np.intp]) -> _Sequences:
        """The sequences ``index``."""
        return _Sequences(self.axes[index], self.tendon[index], self.force[index])


@dataclass(frozen=True)
class _Choice:
    """One candidate sequence of k steps and whether it reaches the goal."""

    axes: NDArray[np.int64]  # (k, N)
    tendon: NDArray[np.int64]  # (k,)
    force: NDArray[np.float64]  # (k,), N
    reaches: bool


@dataclass(frozen=True)
class _Prefix:
    """The state of a batch of sequences after their first ``steps`` steps (internal)."""

    steps: int
    frozen: FrozenShape  # (B,): the reference after those steps
    ok: NDArray[np.bool_]  # (B,): every one of those steps usable

    def take(self, index: NDArray[np.intp]) -> _Prefix:
        return _Prefix(self.steps, self.frozen.take(index), self.ok[index])


def _prefix(
    element: Element, goal: _Goal, seqs: _Sequences, steps: int, start: _Prefix | None = None
) -> _Prefix:
    """The state after the first ``steps`` steps of ``seqs``, from ``start`` (None: the flat
    strip). Each case is solved alone, so it is the same state in any batch."""
    B = seqs.tendon.shape[0]
    if start is None:
        start = _Prefix(0, FrozenShape.flat(element).flattened((B,)), np.ones(B, dtype=bool))
    frozen, ok = start.frozen, start.ok.copy()
    for j in range(start.steps, steps):
        eq, usable = _step(element, goal, seqs, j, frozen)
        ok &= usable
        frozen = frozen.frozen_with(element, seqs.axes[:, j], eq.theta)
    return _Prefix(steps, frozen, ok)


def _step(
    element: Element, goal: _Goal, seqs: _Sequences, j: int, frozen: FrozenShape
) -> tuple[Equilibrium, NDArray[np.bool_]]:
    """Step ``j`` of every sequence from the references ``frozen``: its equilibria and usable."""
    B = seqs.tendon.shape[0]
    f = np.zeros((B, element.n_tendons))
    f[np.arange(B), seqs.tendon[:, j]] = seqs.force[:, j]
    # shapes whose bodies would interpenetrate are unusable (docs/workspace.md, self-contact)
    # (the options' axes and the force levels of the search: checked where they were made)
    ax = np.ascontiguousarray(seqs.axes[:, j], dtype=np.int64)
    eq, usable, _ = sweep_statics(element, ax, f, frozen, **goal.statics, checked=True)
    return eq, usable


def _sequence_errors(
    element: Element, goal: _Goal, seqs: _Sequences, start: _Prefix | None = None
) -> tuple[_Errors, NDArray[np.bool_]]:
    """Errors of batched sequences and whether each is usable (B,): False where any step's
    equilibrium is unconverged or unstable. ``start``: the state after their first steps, which
    are then not solved again (fewer steps than the sequences have)."""
    k = seqs.tendon.shape[1]
    before = _prefix(element, goal, seqs, k - 1, start)
    eq, usable = _step(element, goal, seqs, k - 1, before.frozen)
    return goal.errors(element, seqs.axes[:, -1], eq.theta, before.frozen, eq.tip), before.ok & usable


def _sequence_cost(
    element: Element, goal: _Goal, seqs: _Sequences, start: _Prefix | None = None
) -> NDArray[np.float64]:
    """Cost of batched sequences, shape (B,); inf where a step is unstable or unconverged
    (``start``: :func:`_sequence_errors`)."""
    err, ok = _sequence_errors(element, goal, seqs, start)
    return np.where(ok, goal.cost(err), np.inf)


@reusing_references()
def _refine(
    element: Element,
    goal: _Goal,
    seqs: _Sequences,
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    force_max: float,
    rounds: int,
) -> _Sequences:
    """Coordinate-wise batched golden-section search of every step's force.

    ``seqs.force`` (B, k) is the start; ``lo``, ``hi`` (B, k) the first brackets. Returns the
    sequences with the refined forces, never worse than the start. While step j's force is
    searched the steps before it are fixed: their state is solved once, not at every trial, and
    carried on from the state before the step searched last. The trials change only forces:
    their statics reuse each (axes, reference) pair's span model (:func:`reusing_references`).
    """
    axes, tendon, force = seqs.axes, seqs.tendon, seqs.force.copy()
    best = _sequence_cost(element, goal, seqs)
    twice = _Sequences(np.concatenate([axes, axes]), np.concatenate([tendon, tendon]), force)
    B = len(tendon)
    both = np.tile(np.arange(B), 2)
    goal_twice = goal.take(both)
    width = hi - lo
    for r in range(rounds):
        before = None
        for j in range(force.shape[1]):
            # steps 0..j-1: the state before step j-1 carried on (their forces, refined earlier
            # this round, stay fixed while step j-1's changed), not solved again from the flat strip
            before = _prefix(element, goal, _Sequences(axes, tendon, force), j, before) if j else None
            before_twice = before.take(both) if before else None
            a = np.clip(force[:, j] - width[:, j] / 2 ** (2 * r), 0.0, force_max) if r else lo[:, j]
            b = np.clip(force[:, j] + width[:, j] / 2 ** (2 * r), 0.0, force_max) if r else hi[:, j]
            for _ in range(_GOLDEN_ITERATIONS):
                c, d = b - _GOLDEN * (b - a), a + _GOLDEN * (b - a)
                trial = np.concatenate([force, force])
                trial[:, j] = np.concatenate([c, d])
                cost = _sequence_cost(element, goal_twice, replace(twice, force=trial), before_twice)
                fc, fd = cost[:B], cost[B:]  # (np.split's halves, without its cost)
                left = fc < fd
                b, a = np.where(left, d, b), np.where(left, a, c)
            x = force.copy()
            x[:, j] = (a + b) / 2
            fx = _sequence_cost(element, goal, _Sequences(axes, tendon, x), before)
            better = fx < best
            force[better], best[better] = x[better], fx[better]
    return _Sequences(axes, tendon, force)


# ------------------------------------------------------------------------------ the search
@dataclass(frozen=True)
class _Pool:
    """Sequences of k steps from the coarse sweeps, flat over entries E (internal)."""

    axes: NDArray[np.int64]  # (E, k, N)
    tendon: NDArray[np.int64]  # (E, k)
    force: NDArray[np.float64]  # (E, k)
    theta: NDArray[np.float64]  # (E, N): angles of the last step
    tip: NDArray[np.float64]  # (E, 3): tip position after the last step, mm
    parents: FrozenShape  # (S,): references the last steps started from
    parent: NDArray[np.intp]  # (E,): index into parents
    cost: NDArray[np.float64]  # (E,)

    def take(self, index: NDArray[np.intp]) -> _Pool:
        """The entries ``index`` (the parents kept whole)."""
        return _Pool(
            self.axes[index],
            self.tendon[index],
            self.force[index],
            self.theta[index],
            self.tip[index],
            self.parents,
            self.parent[index],
            self.cost[index],
        )

    def sequences(self, index: NDArray[np.intp]) -> _Sequences:
        return _Sequences(self.axes, self.tendon, self.force).rows(index)


def _solve_sweep(
    element: Element,
    goal: _Goal,
    opt_axes: NDArray[np.int64],
    opt_tendon: NDArray[np.int64],
    levels: NDArray[np.float64],
    fz: FrozenShape,
    client: Any,
) -> _Paths:
    """Every option at every level from every parent state, ordered (parent, option, level):
    ``fz`` (S * Q,) holds each parent once per option. Only the goal's statics options count:
    the equilibria do not depend on the target."""
    S = fz.batch_shape[0] // len(opt_axes)
    return solve_paths(
        element,
        np.tile(opt_axes, (S, 1)),
        np.tile(opt_tendon, S),
        levels,
        fz,
        client=client,
        **goal.statics,
    )


def _sweep(
    element: Element,
    goal: _Goal,
    opt_axes: NDArray[np.int64],
    opt_tendon: NDArray[np.int64],
    levels: NDArray[np.float64],
    prefix: _Pool | None,
    parents: FrozenShape,
    client: Any = None,
    paths: _Paths | None = None,
) -> _Pool:
    """Every option at every level from every parent state: a pool ordered (parent, option, level).

    ``prefix`` holds the earlier steps of each parent (None for the first step); ``paths`` their
    equilibria where they are solved already (:func:`_solve_sweep`).
    """
    Q, L, S = len(opt_axes), len(levels), parents.batch_shape[0]
    fz = parents.take(np.repeat(np.arange(S), Q))
    if paths is None:
        paths = _solve_sweep(element, goal, opt_axes, opt_tendon, levels, fz, client)
    ax_b = np.broadcast_to(np.tile(opt_axes, (S, 1))[:, None], (S * Q, L, element.n_segments))
    fz_b = FrozenShape._of_checked(fz.rotations[:, None], fz.bend[:, None])
    cost = np.where(paths.valid, goal.cost(goal.errors(element, ax_b, paths.theta, fz_b, paths.tip)), np.inf)
    e = np.arange(S * Q * L)
    ib, q, lv = e // (Q * L), (e // L) % Q, e % L
    head_axes = prefix.axes[ib] if prefix else np.empty((len(e), 0, element.n_segments), np.int64)
    head_tendon = prefix.tendon[ib] if prefix else np.empty((len(e), 0), np.int64)
    head_force = prefix.force[ib] if prefix else np.empty((len(e), 0))
    return _Pool(
        axes=np.concatenate([head_axes, opt_axes[q][:, None]], axis=1),
        tendon=np.concatenate([head_tendon, opt_tendon[q][:, None]], axis=1),
        force=np.concatenate([head_force, levels[lv][:, None]], axis=1),
        theta=paths.theta.reshape(-1, element.n_segments),
        tip=paths.tip[..., :3, 3].reshape(-1, 3),
        parents=parents,
        parent=ib,
        cost=cost.reshape(-1),
    )


def _stacked(goals: Sequence[_Goal], counts: Sequence[int]) -> _Goal | None:
    """One goal whose target rows follow a batch of candidates, ``counts[g]`` of them for goal g
    in turn (every error is row by row: each candidate's the same bits as under its own goal);
    None where the goals are not alike (one with an orientation or a shape, another without).
    One goal serves as it is."""
    if len(goals) == 1:
        return goals[0]
    kinds = {(g.rotation is None, g.shape is None, g.weight, g.tol, g.angle_tol) for g in goals}
    if len(kinds) != 1:
        return None

    def rows(values: list[NDArray[np.float64]]) -> NDArray[np.float64]:
        return np.repeat(np.stack(values), counts, axis=0)

    g0 = goals[0]
    return replace(
        g0,
        position=rows([g.position for g in goals]),
        rotation=None if g0.rotation is None else rows([g.rotation for g in goals if g.rotation is not None]),
        shape=None if g0.shape is None else rows([g.shape for g in goals if g.shape is not None]),
    )


def _worth_refining(goal: _Goal, tip: NDArray[np.float64], cost: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Options (Q,) whose refined force could make the plan: of the one-step sweep's tips ``tip``
    (Q, L, 3) and costs ``cost`` (Q, L), those whose bracket around their cheapest level can bring
    the tip within ``max(tol, cheapest cost of any option)`` of the target.

    Over the bracket the tip stays within twice its distance to either neighbouring level (the
    path between levels is near straight; measured on random targets it stays within 0.44 of that
    distance), so the position error, a lower bound of the cost, is at least the distance at the
    cheapest level minus that. An option above the bar can neither reach the target nor be the
    nearest plan: refining it would not change the plan.
    """
    Q, L = cost.shape
    q, i = np.arange(Q), np.argmin(cost, axis=1)
    here = tip[q, i]
    step = np.maximum(
        np.linalg.norm(tip[q, np.maximum(i - 1, 0)] - here, axis=-1),
        np.linalg.norm(tip[q, np.minimum(i + 1, L - 1)] - here, axis=-1),
    )
    lowest = np.linalg.norm(here - goal.position, axis=-1) - 2.0 * step
    usable = np.isfinite(cost[q, i])
    if not usable.any():  # nothing usable: every option stays (the nearest of none)
        return np.ones(Q, dtype=bool)
    return usable & (lowest <= max(goal.tol, float(cost[q, i].min())))


def _beam(pool: _Pool, size: int, rng: np.random.Generator) -> NDArray[np.intp]:
    """Entries to expand: the ``size // 2`` (rounded up) cheapest, the rest drawn at random."""
    usable = np.flatnonzero(np.isfinite(pool.cost))
    size = max(1, min(len(usable), size))
    near = usable[np.argsort(pool.cost[usable], kind="stable")[: size - size // 2]]
    rest = np.setdiff1d(usable, near)
    return np.concatenate([near, rng.choice(rest, min(len(rest), size // 2), replace=False)])


@dataclass(frozen=True, order=True)
class _Key:
    """Sort key of a candidate, preferred first (compared field by field, in this order): one that
    reaches the goal by (steps, total force, cost), then the others by cost (to 1e-9 mm; inf:
    unusable), equally near ones by steps and total force."""

    misses: int  # 0: reaches the goal, 1: does not
    distance: float  # the cost rounded to 1e-9 mm where it misses, else 0
    steps: int  # steps with force
    total_force: float  # N
    cost: float  # the cost where it reaches, else 0


@dataclass(frozen=True)
class _Ranked:
    """A candidate and its sort key."""

    key: _Key
    choice: _Choice


#: Candidates with their sort keys, preferred first (:func:`_ranked`).
_Ranking = list[_Ranked]


def _ranked(element: Element, goal: _Goal, ranking: _Ranking, seqs: _Sequences) -> _Ranking:
    """``ranking`` with the candidates ``seqs`` added by their sort keys (:class:`_Key`), preferred
    first. Each batch of candidates is replayed once, when it is added (the sort is stable: equal
    keys keep the order the candidates were found in)."""
    err, ok = _sequence_errors(element, goal, seqs)
    cost = np.where(ok, goal.cost(err), np.inf)
    reach = ok & goal.within(err)
    n_eff = np.maximum((seqs.force > 0).sum(1), 1)
    rows = list(ranking)
    for b in range(len(seqs.tendon)):
        total = float(seqs.force[b].sum())
        if reach[b]:
            key = _Key(0, 0.0, int(n_eff[b]), total, float(cost[b]))
        else:
            key = _Key(1, round(float(cost[b]), 9), int(n_eff[b]), total, 0.0)
        rows.append(_Ranked(key, _Choice(seqs.axes[b], seqs.tendon[b], seqs.force[b], bool(reach[b]))))
    rows.sort(key=lambda r: r.key)
    return rows


def _plan_steps(element: Element, choice: _Choice) -> list[PlanStep]:
    """The melt steps a candidate is replayed as: steps without force dropped (at least one)."""
    axes, tendon, force = choice.axes, choice.tendon, choice.force
    keep = force > 0
    if not keep.any():
        axes, tendon, force, keep = np.zeros_like(axes[:1]), tendon[:1], np.zeros(1), np.ones(1, bool)
    steps = []
    for a, t, f in zip(axes[keep], tendon[keep], force[keep], strict=True):
        forces = np.zeros(element.n_tendons)
        forces[t] = f
        steps.append(PlanStep(np.array(a, dtype=np.int64), forces))
    return steps


def _expected_errors(
    element: Element, goal: _Goal, plans: list[list[PlanStep]], samples: int, seed: int
) -> NDArray[np.float64]:
    """Mean tip distance from the target over the stiffness spread for each list of PlanSteps,
    plans of equal length batched into one Monte Carlo run."""
    from .uncertainty import propagate_sequence

    out = np.empty(len(plans))
    by_length: dict[int, list[int]] = {}
    for i, p in enumerate(plans):
        by_length.setdefault(len(p), []).append(i)
    for k, idx in by_length.items():
        steps = [
            (np.stack([plans[i][j].axes for i in idx]), np.stack([plans[i][j].forces for i in idx]))
            for j in range(k)
        ]
        # the plan's error is measured under the last step's load, so the spread is too
        last = propagate_sequence(element, steps, samples=samples, seed=seed, tip="loaded", **goal.statics)[
            -1
        ]
        out[idx] = last.expected_error(goal.position)
    return out


@dataclass(frozen=True)
class _RobustChoice:
    """The robust ranking's choice and the expected tip errors (mm) of it and of the nominal one
    (None when nothing usable was compared)."""

    choice: _Choice
    expected_mm: float | None
    nominal_expected_mm: float | None


def _robust_select(
    element: Element, goal: _Goal, ranked: _Ranking, n_robust: int, samples: int, seed: int
) -> _RobustChoice:
    """Among the ``n_robust`` nominally preferred candidates of ``ranked`` (those within tolerance
    if there are any, else every usable one), the one with the lowest expected tip error under the
    stiffness spread; also the expected error of the nominal choice."""
    rows = [r for r in ranked if r.key.misses == 0] or [r for r in ranked if np.isfinite(r.key.distance)]
    rows = rows[:n_robust]
    if not rows:  # nothing usable to compare: the nominal choice stands
        return _RobustChoice(ranked[0].choice, None, None)
    plans = [_plan_steps(element, r.choice) for r in rows]
    expected = _expected_errors(element, goal, plans, samples, seed)
    i = int(np.argmin(expected))  # the first of equals: nominal order breaks ties
    return _RobustChoice(rows[i].choice, float(expected[i]), float(expected[0]))


def _finish(element: Element, goal: _Goal, choice: _Choice, evaluated: int) -> Plan:
    """Drop steps without force, replay through MeltState and report the replayed tip."""
    steps = _plan_steps(element, choice)
    *_, before, state = _states(MeltState(element, **goal.statics), [(s.axes, s.forces) for s in steps])
    last = state.steps[-1]
    # The plan is the shape under the last step's load (solid joints flexed; they spring back
    # once it is released), which is what the search optimised.
    tip = last.poses.tip
    err = goal.errors(element, last.axes, last.theta, before.frozen, tip)
    reachable = bool(goal.within(err))
    return Plan(
        steps=tuple(steps),
        tip=tip,
        target=goal.position,
        error_mm=float(err.position),
        orientation_error_rad=None if err.orientation is None else float(err.orientation),
        shape_error_mm=None if err.shape is None else float(err.shape),
        reachable=reachable,
        nearest=None if reachable else tip[:3, 3].copy(),
        tol_mm=goal.tol,
        angle_tol_rad=goal.angle_tol,
        n_evaluated=int(evaluated),
        convex=goal.statics.get("convex", "wrap"),
        gravity=goal.statics.get("gravity"),
        orientation_weight=goal.weight,
        self_contact=goal.statics.get("self_contact", True),
        touching=last.equilibrium.touching,
    )


def _goal(
    element: Element,
    target: ArrayLike | None,
    target_rotation: ArrayLike | None,
    target_shape: ArrayLike | None,
    weight: float,
    tol: float,
    angle_tol: float,
    statics: dict[str, Any],
) -> _Goal:
    """The checked goal of a plan: the target position (or the last point of the shape), rotation
    and shape."""
    n = element.n_segments
    shape = None
    if target_shape is not None:
        shape = as_float_array(target_shape, "target_shape", 3, "mm")
        if shape.shape != (n, 3):
            raise InputError(
                f"target_shape must have shape ({n}, 3) (segment ends X_1 .. X_N, mm), got {shape.shape}"
            )
    if target is None:
        if shape is None:
            raise InputError("target must be a tip position (x, y, z) in mm, got None")
        position = shape[-1]
    else:
        position = _tip_position(target, "target")
    rotation = None if target_rotation is None else _tip_rotation(target_rotation, "target_rotation")
    return _Goal(position, rotation, shape, weight, tol, angle_tol, statics)


def _tip_position(value: ArrayLike, name: str) -> NDArray[np.float64]:
    """A target's tip position, (3,) mm (a plan's ``target``, a design's ``Target.position``)."""
    return as_vector(value, f"{name} (x, y, z)", 3, "mm")


def _tip_rotation(value: ArrayLike, name: str) -> NDArray[np.float64]:
    """A target's tip orientation ``R_s_tip``, a (3, 3) rotation matrix (orthonormal, to 1e-6)."""
    rotation = as_float_array(value, name, 3)
    if rotation.shape != (3, 3) or not np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-6):
        raise InputError(f"{name} must be a 3 x 3 rotation matrix (orthonormal)")
    return rotation


def plan(
    element: Element,
    target: ArrayLike | None = None,
    *,
    steps: int = 1,
    target_rotation: ArrayLike | None = None,
    target_shape: ArrayLike | None = None,
    tol: float = 0.5,
    angle_tol: float = np.radians(2.0),
    orientation_weight: float = ORIENTATION_WEIGHT,
    force_max: float = 20.0,
    n_coarse: int = 24,
    n_branch: int = 4,
    budget: int = 200_000,
    n_refine: int = 32,
    seed: int = 0,
    strict: bool = False,
    robust: bool = False,
    samples: int = 200,
    n_robust: int = 16,
    client: Any = None,
    convex: ConvexModel = "wrap",
    gravity: ArrayLike | None = None,
    self_contact: bool = True,
    progress: Callable[[int, int], None] | None = None,
) -> Plan:
    """Find melt steps that bring the tip to ``target`` (and optionally an orientation or shape).

    Parameters
    ----------
    element : Element
    target : array_like, shape (3,)
        Tip position, mm, in the base frame S. May be omitted when ``target_shape`` is given
        (its last point is the tip).
    steps : int
        Most melt steps (each melted, loaded and frozen before the next; docs/model.md,
        "Successive melting"); fewer are tried
        first.
    target_rotation : array_like, shape (3, 3), optional
        Tip orientation ``R_s_tip``; weighted by ``orientation_weight`` (mm/rad) in the search.
    target_shape : array_like, shape (N, 3), optional
        Points on the mid-line at the segment ends x = X_1 .. X_N, mm; error is their RMS distance.
    tol : float
        Position (and shape) tolerance, mm.
    angle_tol : float
        Orientation tolerance, rad.
    force_max : float
        Largest tension of any step, N.
    n_coarse : int
        Intervals of the one-step sweep: levels ``force_max * k / n_coarse``, k = 0 .. n_coarse.
    n_branch : int
        Force levels per step in the multi-step sweeps.
    budget : int
        Equilibria per multi-step sweep level (sets the beam of frozen states).
    n_refine : int
        Best multi-step sequences refined continuously.
    seed : int
        Seed of the random half of the beam.
    strict : bool
        Raise :class:`UnreachableError` instead of returning an unreachable plan.
    robust : bool
        Rank the ``n_robust`` nominally best candidate plans by their expected tip error under the
        element's stiffness spread (Monte Carlo, ``samples`` draws, ``seed``;
        :func:`~selaxis.propagate_sequence`) and return the lowest, with ``expected_error_mm``
        and ``nominal_expected_error_mm`` (the nominal choice's) set.
    samples : int
        Monte Carlo samples of the robust ranking.
    n_robust : int
        Candidates the robust ranking compares.
    client : dask.distributed.Client, optional
        Solve the candidate sweeps as tasks on its workers (the same tasks as without it, so the
        same plan).
    convex : {"wrap", "arc", "chord"}
        Convex-side span model of every equilibrium.
    gravity : array_like, shape (3,), optional
        Gravity in the base frame, m/s^2 (None: the paper's weightless model).
    self_contact : bool
        True (default): bodies are slabs that must not interpenetrate; the search leaves out
        every candidate shape whose bodies would (as the workspace sweep does,
        ``contact_limited="drop"``), and the plan's replay is contact-limited. False: the
        paper's model.
    progress : callable, optional
        ``progress(done, total)`` in search stages: called with (0, steps) at the start, (k, steps)
        when the k-step search is done, and (steps, steps) at the end (the search stops early
        once a target is reached, so a stage can be skipped).

    Returns
    -------
    Plan

    Raises
    ------
    InputError
        Malformed target (wrong length, NaN), ``steps`` < 1, non-positive tolerances or forces.
    UnreachableError
        With ``strict=True``, when no plan found reaches the target.

    Examples
    --------
    >>> p = plan(Element.default(), (43.317, 4.442, 20.901))
    >>> p.reachable, p.steps[0].axes.tolist(), p.steps[0].forces.round(2).tolist()
    (True, [1, 0, 3], [4.0, 0.0])
    """
    return _plan_each(
        element,
        [(target, target_rotation, target_shape)],
        steps=steps,
        tol=tol,
        angle_tol=angle_tol,
        orientation_weight=orientation_weight,
        force_max=force_max,
        n_coarse=n_coarse,
        n_branch=n_branch,
        budget=budget,
        n_refine=n_refine,
        seed=seed,
        strict=strict,
        robust=robust,
        samples=samples,
        n_robust=n_robust,
        client=client,
        convex=convex,
        gravity=gravity,
        self_contact=self_contact,
        progress=progress,
    )[0]


#: A target of :func:`_plan_each`: the tip position, rotation and shape :func:`plan` takes.
_Target = tuple[ArrayLike | None, ArrayLike | None, ArrayLike | None]


def _plan_each(
    element: Element,
    targets: Sequence[_Target],
    *,
    steps: int = 1,
    tol: float = 0.5,
    angle_tol: float = np.radians(2.0),
    orientation_weight: float = ORIENTATION_WEIGHT,
    force_max: float = 20.0,
    n_coarse: int = 24,
    n_branch: int = 4,
    budget: int = 200_000,
    n_refine: int = 32,
    seed: int = 0,
    strict: bool = False,
    robust: bool = False,
    samples: int = 200,
    n_robust: int = 16,
    client: Any = None,
    convex: ConvexModel = "wrap",
    gravity: ArrayLike | None = None,
    self_contact: bool = True,
    progress: Callable[[int, int], None] | None = None,
) -> list[Plan]:
    """:func:`plan` of each target (position, rotation, shape) on one element with the same
    settings (a design scores every target of its task on each trial element): the plans
    :func:`plan` makes of them one by one, bit for bit, with the work that does not depend on the
    target done once. The one-step sweep from the flat strip is solved once, and the one-step
    force refinements of every target run as one batch (where the targets are alike: all
    positions, or all with an orientation or a shape). The settings and their defaults are
    :func:`plan`'s; ``progress``: for one target only."""
    _check_element(element)
    n_steps = positive_integer("steps", steps, "")
    tol = positive_number("tol", tol, "mm")
    angle_tol = positive_number("angle_tol", angle_tol, "rad")
    force_max = force_bound("force_max", force_max)
    n_coarse = positive_integer("n_coarse", n_coarse, "")
    n_branch = positive_integer("n_branch", n_branch, "")
    budget = positive_integer("budget", budget, "")
    n_refine = positive_integer("n_refine", n_refine, "")
    weight = positive_number("orientation_weight", orientation_weight, "mm/rad")
    robust = boolean("robust", robust)
    strict = boolean("strict", strict)
    samples = positive_integer("samples", samples, "")
    if progress is not None and not callable(progress):
        raise InputError(f"progress must be a callable progress(done, total), got {progress!r}")
    if progress is not None and len(targets) != 1:
        raise InputError(
            f"progress reports the stages of one target's search, got {len(targets)} targets: plan them "
            "one at a time to follow each"
        )
    goals = [_goal(element, t, r, sh, weight, tol, angle_tol, {}) for t, r, sh in targets]
    _check_convex(convex)
    self_contact = boolean("self_contact", self_contact)
    statics = {"convex": convex, "gravity": one_gravity(gravity), "self_contact": self_contact}
    goals = [replace(goal, statics=statics) for goal in goals]
    seed = seed_value("seed", seed)
    opt_axes, opt_tendon = melt_options(element)
    Q = len(opt_axes)
    reported = -1

    def report(done: int) -> None:
        """``progress(done, n_steps)``, once per stage."""
        nonlocal reported
        if progress is not None and done > reported:
            reported = done
            progress(done, n_steps)

    report(0)

    # ---- one step: every option over the coarse grid, each option's best level refined
    grid = force_max * np.arange(n_coarse + 1) / n_coarse
    flat = FrozenShape.flat(element).flattened((1,))
    first = _solve_sweep(
        element, goals[0], opt_axes, opt_tendon, grid, flat.take(np.zeros(Q, np.intp)), client
    )
    pools = [_sweep(element, goal, opt_axes, opt_tendon, grid, None, flat, client, first) for goal in goals]
    rankings = _one_step(element, goals, pools, opt_axes, opt_tendon, grid, force_max, robust)
    report(1)

    # ---- more steps, only while a target is not reached; the beam's first pool is the one-step
    # sweep at the n_branch levels nearest force_max * (1 .. n_branch) / n_branch
    levels = force_max * np.arange(1, n_branch + 1) / n_branch
    on_grid = np.flatnonzero(
        np.tile(np.isin(np.arange(len(grid)), np.searchsorted(grid, levels - 1e-9 * force_max)), Q)
    )
    spacing = force_max / n_branch
    plans = []
    for goal, pool, (ranked, n_refined) in zip(goals, pools, rankings, strict=True):
        # (each refined option: 2 trials per golden-section iteration, its start and its end)
        evaluated = pool.cost.size + (2 * _GOLDEN_ITERATIONS + 2) * n_refined
        best = ranked[0].choice
        rng = np.random.default_rng(seed)  # (the beam's random half: each target's own draws)
        pool = pool.take(on_grid)
        for k in range(2, n_steps + 1):
            if best.reaches:
                break
            b = _beam(pool, budget // (Q * n_branch), rng)
            parents = pool.parents.take(pool.parent[b]).frozen_with(element, pool.axes[b, -1], pool.theta[b])
            pool = _sweep(element, goal, opt_axes, opt_tendon, levels, pool.take(b), parents, client)
            evaluated += pool.cost.size
            top = np.argsort(pool.cost, kind="stable")[:n_refine]
            start = pool.force[top]
            refined = _refine(
                element,
                goal,
                pool.sequences(top),
                np.clip(start - spacing, 0.0, force_max),
                np.clip(start + spacing, 0.0, force_max),
                force_max,
                3,
            )
            evaluated += 3 * start.shape[1] * (2 * _GOLDEN_ITERATIONS + 1) * len(top)
            ranked = _ranked(element, goal, ranked, refined)
            best = ranked[0].choice
            report(k)
        robust_choice = None
        if robust:
            robust_choice = _robust_select(
                element, goal, ranked, positive_integer("n_robust", n_robust), samples, seed
            )
            best = robust_choice.choice
        result = _finish(element, goal, best, evaluated)
        if robust_choice is not None:
            result = replace(
                result,
                expected_error_mm=robust_choice.expected_mm,
                nominal_expected_error_mm=robust_choice.nominal_expected_mm,
            )
        report(n_steps)
        if strict and not result.reachable:
            raise UnreachableError(
                f"target {goal.position.tolist()} mm is out of reach within {n_steps} step(s) and "
                f"{force_max:g} N: nearest tip found {np.round(result.tip_position, 3).tolist()} mm, "
                f"{result.error_mm:.3f} mm away"
            )
        plans.append(result)
    return plans


def _one_step(
    element: Element,
    goals: Sequence[_Goal],
    pools: Sequence[_Pool],
    opt_axes: NDArray[np.int64],
    opt_tendon: NDArray[np.int64],
    grid: NDArray[np.float64],
    force_max: float,
    robust: bool,
) -> list[tuple[_Ranking, int]]:
    """The one-step candidates of each goal, ranked, and how many were refined: from its sweep
    ``pools[g]``, the best level of each option that could make the plan (every option for the
    robust ranking, which compares the nearest usable plans too), refined by golden section
    around it. The refinements of alike goals run as one batch (:func:`_stacked`)."""
    Q, n_coarse = len(opt_axes), len(grid) - 1
    chosen = []
    for goal, pool in zip(goals, pools, strict=True):
        cost = pool.cost.reshape(Q, -1)
        q = np.flatnonzero(
            np.ones(Q, bool) if robust else _worth_refining(goal, pool.tip.reshape(Q, -1, 3), cost)
        )
        chosen.append((q, np.argmin(cost[q], axis=1)))
    q = np.concatenate([c[0] for c in chosen])
    i = np.concatenate([c[1] for c in chosen])
    lo, hi = grid[np.maximum(i - 1, 0)], grid[np.minimum(i + 1, n_coarse)]
    one = _Sequences(opt_axes[q, None], opt_tendon[q, None], grid[i][:, None])
    counts = [len(c[0]) for c in chosen]
    ends = np.cumsum([0, *counts])
    parts = [slice(ends[g], ends[g + 1]) for g in range(len(goals))]
    stacked = _stacked(goals, counts)
    if stacked is not None:
        refined = _refine(element, stacked, one, lo[:, None], hi[:, None], force_max, 1)
        mine = [refined.rows(rows) for rows in parts]
    else:  # (goals not alike: each refined alone)
        mine = [
            _refine(element, goal, one.rows(rows), lo[rows, None], hi[rows, None], force_max, 1)
            for goal, rows in zip(goals, parts, strict=True)
        ]
    return [(_ranked(element, goal, [], m), c) for goal, m, c in zip(goals, mine, counts, strict=True)]
