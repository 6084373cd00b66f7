"""Workspace of the tip under simultaneous, selective and successive melting (docs/workspace.md).

The paper claims selective melting "drastically improves the work space" over simultaneous
melting. This module makes the claim measurable with one batched sweep per mode:

- ``"simultaneous"``: every segment melted at once, any candidate per segment (no solid segment),
  one tendon at a time, forces in (0, force_max];
- ``"selective"``: any axis selection (0 solid included, 4^N for the default candidates), one
  tendon at a time, forces in (0, force_max], plus the flat strip;
- ``"successive"``: sequences of up to ``steps`` selective steps, each frozen before the next
  (docs/model.md, "Successive melting"). Step 1 is the full selective sweep; every later step
  draws ``samples_per_step`` (frozen state, axes, tendon) triples at random (seeded) and sweeps
  each over the force levels.

A *path* is one (reference, axes, tendon) triple swept over the force levels; its tip moves along a
curve that starts at the reference's tip. The figure of merit counts the voxels of side
``resolution`` (mm) that these curves pass through, each polyline densified to steps of at most
``resolution / 2`` so that the count measures the region covered rather than how densely the force
was sampled. Points whose equilibrium did not converge or is unstable are dropped and break the
polyline. The same count is made for the tip's x-axis direction on a latitude-longitude grid.

Self-contact (``self_contact=True``, the default): bodies are slabs that must not interpenetrate.
Every equilibrium of the sweep is checked (compiled, microseconds per case); with
``contact_limited="drop"`` (default) one whose bodies would interpenetrate is no shape of the
real strip and is dropped like an unconverged point, the path ending at its contact onset (the
count is the region reached without self-contact, a lower bound); with ``"solve"`` it is
replaced by its contact-limited equilibrium
(the constrained solve of :mod:`selaxis.contact`, exact but far slower: docs/workspace.md).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _kernel
from ._arrays import as_float_array, boolean, force_bound, positive_integer, positive_number, seed_value
from ._distributed import run_tasks
from ._errors import InputError
from .geometry import Element, _check_element, as_axes
from .gravity import as_gravity
from .kinematics import FrozenShape, _check_frozen, broadcast_cases, cases_shape
from .statics import Equilibrium, forward_checked, forward_statics, reusing_references
from .tendons import ConvexModel

__all__ = ["WorkspaceResult", "interpenetrating", "melt_options", "sweep_workspace"]

Mode = Literal["selective", "simultaneous", "successive"]
MODES: tuple[Mode, ...] = ("simultaneous", "selective", "successive")

#: What a sweep does with an equilibrium whose bodies would interpenetrate (module docstring).
ContactLimited = Literal["drop", "solve"]
CONTACT_LIMITED: tuple[ContactLimited, ...] = ("drop", "solve")

#: Called as ``progress(done, total)`` with numbers of equilibria solved.
Progress = Callable[[int, int], None]

#: Equilibria per batched ``forward_statics`` call, and per task on a Dask cluster: 0.1 to 0.3 s
#: of work (well above Dask's overhead of about a millisecond per task) and about 12 MB of
#: intermediate arrays; the in-process sweep is as fast as with 40,000.
CHUNK = 10_000

#: Most sub-steps one polyline segment is split into when densifying (caps memory on long jumps).
_MAX_SUBDIVISIONS = 256


# ------------------------------------------------------------------------------- the options
def melt_options(
    element: Element, *, simultaneous: bool = False
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Every (axis selection, tendon) pair of one melt step, one tendon pulled at a time.

    Parameters
    ----------
    element : Element
    simultaneous : bool
        Only selections with every segment melted (no 0).

    Returns
    -------
    axes : ndarray of int, shape (Q, N)
    tendon : ndarray of int, shape (Q,)
        0-based index of the tendon pulled.
    """
    _check_element(element)
    first = 1 if boolean("simultaneous", simultaneous) else 0
    sel = np.array(list(itertools.product(*(range(first, int(c) + 1) for c in element.n_candidates))))
    sel = sel.reshape(-1, element.n_segments).astype(np.int64)
    m = element.n_tendons
    return np.repeat(sel, m, axis=0), np.tile(np.arange(m, dtype=np.int64), len(sel))


def interpenetrating(
    element: Element, axes: ArrayLike, theta: ArrayLike, frozen: FrozenShape | None = None
) -> NDArray[np.bool_]:
    """Cases whose bodies (slabs of ``element.thickness``) interpenetrate, shape (...): some pair's
    separation (:func:`selaxis.contact.body_separation`) below ``-CONTACT_TOL * length``, the
    criterion by which forward statics re-solves a case with contact."""
    ax = as_axes(element, axes)
    th = as_float_array(theta, "theta", element.n_segments, "rad")
    return _interpenetrating(element, ax, th, _check_frozen(element, frozen))


def _interpenetrating(
    element: Element, ax: NDArray[np.int64], th: NDArray[np.float64], frozen: FrozenShape | None
) -> NDArray[np.bool_]:
    """:func:`interpenetrating` of checked arguments: ``frozen`` is not checked again (its
    rotations' orthonormality: half the time of this check of a 64-case batch), as where forward
    statics has just solved ``th`` from it."""
    from . import contact

    batch = cases_shape(ax.shape[:-1], th.shape[:-1], frozen=frozen)
    n = element.n_segments
    ax_f = np.ascontiguousarray(broadcast_cases(ax, batch + (n,)).reshape(-1, n))
    th_f = np.ascontiguousarray(broadcast_cases(th, batch + (n,)).reshape(-1, n))
    kind = contact.check_kind(_sweep_backend(), ax_f.shape[0])
    fz_f = None if frozen is None else frozen.flattened(batch)
    return contact.interpenetrating(element, ax_f, th_f, fz_f, kind).reshape(batch)


def _sweep_backend() -> str | None:
    """The statics backend of a sweep's batches: compiled where Numba is installed, unless the
    environment asks for another. A sweep solves many small batches in turn (an onset
    bisection's re-solves, the planner's force refinement, a design's plans), where NumPy's
    per-call cost (about 2 ms) dominates; a rule of the install and the environment only, not
    of the batch size or of what ran before, so every process of a cluster makes the same choice
    (the kernel compiles once per install, announced, or loads from its cache)."""
    compiled = _kernel.check_backend(None) == "auto" and _kernel.compiled_available()
    return "compiled" if compiled else None


def solves_contact(self_contact: bool, contact_limited: str) -> bool:
    """Whether a sweep with these options solves its contact-limited cases (a constrained
    minimisation each, ``contact_limited="solve"`` under self-contact) instead of checking every
    shape and dropping the ones that interpenetrate, or not checking at all (the paper's model)."""
    return bool(self_contact) and contact_limited == "solve"


def sweep_statics(
    element: Element,
    axes: ArrayLike,
    forces: ArrayLike,
    frozen: FrozenShape | None,
    *,
    convex: ConvexModel = "wrap",
    gravity: ArrayLike | None = None,
    self_contact: bool = True,
    contact_limited: ContactLimited = "drop",
    checked: bool = False,
) -> tuple[Equilibrium, NDArray[np.bool_], NDArray[np.bool_]]:
    """Forward statics of a sweep's batch (``strict=False``) and its treatment of self-contact.

    The statics run on the sweeps' backend (:func:`_sweep_backend`): the compiled kernel wherever
    Numba is installed, whatever the batch's size, unless ``$SELAXIS_BACKEND`` asks for another.

    Returns the equilibria, ``usable`` (converged, stable and, with ``contact_limited="drop"``,
    not interpenetrating) and ``contact``: the cases dropped as interpenetrating ("drop") or
    whose bodies touch in the contact-limited equilibrium ("solve"); all False without
    ``self_contact``. ``checked``: the axes and forces are the caller's own checked arrays, as
    :func:`selaxis.statics.forward_checked` takes them, from a frozen reference (not None), and
    the contact-limited cases are dropped: the same statics without checking them again.
    """
    if contact_limited not in CONTACT_LIMITED:
        raise InputError(f"contact_limited must be 'drop' or 'solve', got {contact_limited!r}")
    solve = solves_contact(self_contact, contact_limited)
    backend = _sweep_backend()
    if checked and frozen is not None and not solve:
        eq = forward_checked(element, axes, forces, frozen, convex, gravity, backend)  # type: ignore[arg-type]
    else:
        eq = forward_statics(
            element, axes, forces, frozen=frozen, convex=convex, gravity=gravity, strict=False,
            self_contact=solve, backend=backend,
        )  # fmt: skip
    usable = eq.converged & eq.stable
    if not self_contact:
        return eq, usable, np.zeros(usable.shape, dtype=bool)
    if solve:
        assert eq.self_contact is not None
        return eq, usable, eq.self_contact
    # (frozen, the axes and theta: checked and built by forward_statics above)
    contact = _interpenetrating(element, eq.axes, eq.theta, frozen)
    return eq, usable & ~contact, contact


@dataclass(frozen=True)
class _Paths:
    """Equilibria of P paths at F force levels each (internal)."""

    tip: NDArray[np.float64]  # (P, F, 4, 4)
    theta: NDArray[np.float64]  # (P, F, N)
    valid: NDArray[np.bool_]  # (P, F): usable (:func:`sweep_statics`)
    contact: NDArray[np.bool_]  # (P, F): dropped as interpenetrating, or touching when solved


#: Bisection steps of a path's contact onset: the force bracket shrinks to 2^-12 of a level's spacing
#: (on the default element the onset's bodies end within 0.05 mm of touching).
_ONSET_STEPS = 12


def _pulled(element: Element, tendon: NDArray[np.int64], force: NDArray[np.float64]) -> NDArray[np.float64]:
    """Tensions (P, F, m): tendon ``tendon[p]`` pulled with ``force[p, :]``, the others slack."""
    f = np.zeros((*force.shape, element.n_tendons))
    np.put_along_axis(f, tendon[:, None, None], force[:, :, None], axis=-1)
    return f


#: ``solve(rows, force)``: a sweep's statics (:func:`sweep_statics`) of paths ``rows`` of a chunk
#: at one force each (R,), results of batch shape (R, 1).
_RowSolve = Callable[
    [NDArray[np.intp], NDArray[np.float64]], tuple[Equilibrium, NDArray[np.bool_], NDArray[np.bool_]]
]


def _contact_onset(
    solve: _RowSolve,
    force: NDArray[np.float64],
    eq: Equilibrium,
    usable: NDArray[np.bool_],
    contact: NDArray[np.bool_],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_]]:
    """With interpenetrating shapes dropped: each path's first interpenetrating level replaced by
    its contact onset, the shape at the largest contact-free force below it (bisected between
    that level and the one before, or 0), where the path's curve then ends. So the count does not
    depend on where the force levels fall relative to the onset. The onset's shape is the one
    solved where the bisection last moved ``lo`` (the level before, as the sweep solved it, where
    it never moved); only paths whose bracket starts at force 0 and never moves are solved again,
    at 0."""
    tip, theta = eq.tip.copy(), eq.theta.copy()
    usable, contact = usable.copy(), contact.copy()
    rows = np.flatnonzero(contact.any(axis=1))
    if not rows.size:
        return tip, theta, usable, contact
    first = contact[rows].argmax(axis=1)
    before = np.maximum(first - 1, 0)
    lo = np.where(first > 0, force[rows, before], 0.0)
    hi = force[rows, first]
    # the shape at lo: the sweep's own at the level before (row -1 where lo is 0 and unsolved)
    at_tip, at_theta = tip[rows, before], theta[rows, before]
    at_ok, at_through = usable[rows, before], contact[rows, before]
    moved = first > 0
    for _ in range(_ONSET_STEPS):  # lo contact-free, hi interpenetrating
        mid = 0.5 * (lo + hi)
        at, ok, through = solve(rows, mid)
        up = ~through[:, 0]
        lo, hi = np.where(up, mid, lo), np.where(up, hi, mid)
        at_tip[up], at_theta[up] = at.tip[up, 0], at.theta[up, 0]
        at_ok[up], at_through[up] = ok[up, 0], through[up, 0]
        moved |= up
    if not moved.all():  # brackets from force 0 that never moved: the shape at 0
        again = np.flatnonzero(~moved)
        at, ok, through = solve(rows[again], lo[again])
        at_tip[again], at_theta[again] = at.tip[:, 0], at.theta[:, 0]
        at_ok[again], at_through[again] = ok[:, 0], through[:, 0]
    tip[rows, first], theta[rows, first] = at_tip, at_theta
    usable[rows, first], contact[rows, first] = at_ok, at_through
    return tip, theta, usable, contact


def _solve_chunk(
    element: Element,
    axes: NDArray[np.int64],
    tendon: NDArray[np.int64],
    force: NDArray[np.float64],
    frozen: FrozenShape | None,
    statics: dict[str, Any],
    onset: bool = False,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_]]:
    """One task of :func:`solve_paths`: forward statics of a chunk of paths (module level, so that
    Dask workers can import it); ``statics`` are :func:`sweep_statics`'s keywords, ``onset``
    whether dropped paths end at their contact onset (:func:`_contact_onset`)."""
    eq, usable, contact = sweep_statics(
        element, axes[:, None, :], _pulled(element, tendon, force), frozen, **statics
    )
    if not (onset and statics["self_contact"] and statics["contact_limited"] == "drop"):
        return eq.tip, eq.theta, usable, contact

    def solve(
        rows: NDArray[np.intp], f: NDArray[np.float64]
    ) -> tuple[Equilibrium, NDArray[np.bool_], NDArray[np.bool_]]:
        fz = frozen
        if frozen is not None and frozen.batch_shape != ():
            fz = frozen.take(rows)
        return sweep_statics(
            element, axes[rows, None, :], _pulled(element, tendon[rows], f[:, None]), fz, **statics
        )

    # The bisection re-solves the same paths (axes and references) at other forces only: their
    # statics reuse each reference's check, span model and problem (the same bits).
    with reusing_references():
        return _contact_onset(solve, force, eq, usable, contact)


def solve_paths(
    element: Element,
    axes: NDArray[np.int64],
    tendon: NDArray[np.int64],
    force: NDArray[np.float64],
    frozen: FrozenShape | None = None,
    *,
    progress: Progress | None = None,
    done: int = 0,
    total: int | None = None,
    client: Any = None,
    chunk: int = CHUNK,
    convex: ConvexModel = "wrap",
    gravity: ArrayLike | None = None,
    self_contact: bool = True,
    contact_limited: ContactLimited = "drop",
    onset: bool = False,
) -> _Paths:
    """Forward statics of P (axes, tendon) paths at force magnitudes ``force``, in tasks.

    Parameters
    ----------
    axes : ndarray of int, shape (P, N)
    tendon : ndarray of int, shape (P,)
    force : ndarray, shape (P, F) or (F,)
        Tension of the pulled tendon, N; the other tendons are slack.
    frozen : FrozenShape, optional
        Batch shape (P,) (or unbatched): the reference each path starts from.
    client : dask.distributed.Client, optional
        Run the tasks on its workers; None runs them here. The tasks are the same either way, so
        the result is identical.
    chunk : int
        Equilibria per task (whole paths; at least one path per task).
    convex, gravity, self_contact, contact_limited
        Passed to :func:`sweep_statics` (convex-side span model; gravity, m/s^2; the treatment of
        equilibria whose bodies would interpenetrate).
    onset : bool
        With interpenetrating shapes dropped, end each such path at its contact onset (the
        shape at the largest contact-free force, bisected) in place of its first dropped level;
        that point is at a force between the levels.
    """
    n = element.n_segments
    P = len(axes)
    force = np.broadcast_to(np.asarray(force, dtype=np.float64), (P, np.shape(force)[-1]))
    F = force.shape[1]
    batched = frozen is not None and frozen.batch_shape != ()
    step = max(1, positive_integer("chunk", chunk) // max(F, 1))
    total = P * F if total is None else total
    slices = [slice(start, min(P, start + step)) for start in range(0, P, step)]
    statics = {
        "convex": convex, "gravity": gravity, "self_contact": self_contact, "contact_limited": contact_limited
    }  # fmt: skip
    args = []
    for s in slices:
        fz = frozen
        if batched:
            assert frozen is not None
            fz = FrozenShape._of_checked(frozen.rotations[s, None], frozen.bend[s, None])
        args.append((element, axes[s], tendon[s], force[s], fz, statics, onset))
    finished = [done]

    def report(i: int) -> None:
        if progress is not None:
            finished[0] += (slices[i].stop - slices[i].start) * F
            progress(finished[0], total)

    parts = run_tasks(_solve_chunk, args, client, on_done=report)
    if not parts:
        none = np.empty((0, F), dtype=bool)
        return _Paths(np.empty((0, F, 4, 4)), np.empty((0, F, n)), none, none)
    tip, theta, valid, contact = (np.concatenate(a) for a in zip(*parts, strict=True))
    return _Paths(tip, theta, valid, contact)


# ------------------------------------------------------------------------ the figure of merit
def _densify(
    start: NDArray[np.float64], points: NDArray[np.float64], valid: NDArray[np.bool_], spacing: float
) -> NDArray[np.float64]:
    """Points along the polylines ``start -> points[:, 0] -> points[:, 1] ...``, at most ``spacing`` apart.

    start (P, d), points (P, F, d), valid (P, F); a segment with an invalid end is skipped.
    Returns (M, d).
    """
    chain = np.concatenate([start[:, None], points], axis=1)
    ok = np.concatenate([np.ones((len(start), 1), bool), valid], axis=1)
    a, b = chain[:, :-1].reshape(-1, chain.shape[-1]), chain[:, 1:].reshape(-1, chain.shape[-1])
    keep = (ok[:, :-1] & ok[:, 1:]).reshape(-1)
    a, b = a[keep], b[keep]
    length = np.linalg.norm(b[:, :3] - a[:, :3], axis=-1)
    k = np.clip(np.ceil(length / spacing).astype(np.int64), 1, _MAX_SUBDIVISIONS)
    # fraction along each segment: 0, 1/k, ..., (k-1)/k; the far end is the next segment's start
    # (np.repeat rather than gathering by segment index: the same values, a third faster)
    frac = (np.arange(int(k.sum())) - np.repeat(np.cumsum(k) - k, k)) / np.repeat(k.astype(np.float64), k)
    dense = np.repeat(a, k, axis=0)
    dense += frac[:, None] * np.repeat(b - a, k, axis=0)
    return np.concatenate([dense, chain.reshape(-1, chain.shape[-1])[ok.reshape(-1)]])


def _count_distinct_rows(cells: NDArray[np.int64]) -> int:
    """Number of distinct rows of integer cell indices (P, d).

    Each row is packed into one int64 key (mixed radix over the index ranges, offset by the
    minimum), and the 1-D keys are counted: the same count as ``np.unique(cells, axis=0)``, about
    ten times faster, since sorting scalars beats sorting rows. Ranges too large for one int64
    fall back to the row sort.
    """
    if cells.shape[0] == 0:
        return 0
    low = cells.min(axis=0)
    size = cells.max(axis=0) - low + 1
    if float(np.prod(size.astype(np.float64))) >= 2.0**62:
        return len(np.unique(cells, axis=0))
    key = np.zeros(cells.shape[0], dtype=np.int64)
    for col in range(cells.shape[1]):
        key = key * size[col] + (cells[:, col] - low[col])
    key.sort()
    return int(np.count_nonzero(np.diff(key))) + 1


def _count_cells(
    position: NDArray[np.float64], direction: NDArray[np.float64], resolution: float, angle: float
) -> tuple[int, int]:
    voxels = _count_distinct_rows(np.floor(position / resolution).astype(np.int64))
    d = direction / np.linalg.norm(direction, axis=-1, keepdims=True)
    az = np.floor((np.arctan2(d[:, 1], d[:, 0]) + np.pi) / angle)
    el = np.floor((np.arcsin(np.clip(d[:, 2], -1.0, 1.0)) + np.pi / 2) / angle)
    return voxels, _count_distinct_rows(np.stack([az, el], axis=-1).astype(np.int64))


def _count_paths(
    starts: list[NDArray[np.float64]],
    points: list[NDArray[np.float64]],
    valid: list[NDArray[np.bool_]],
    resolution: float,
    angle: float,
    backend: str | None = None,
) -> tuple[int, int]:
    """Voxels and direction cells crossed by the polylines ``starts[r] -> points[r][:, 0] -> ...``
    (start (P, 6), points (P, F, 6), valid (P, F) per run r): :func:`_densify` then
    :func:`_count_cells` in NumPy, or both fused in one compiled pass (no dense array) for as many
    points as the batched kernel would take (``_kernel.choose``; the counts are the same)."""
    n_points = sum(v.size for v in valid)
    if _kernel.choose(_kernel.check_backend(backend), n_points) != "compiled":
        dense = np.concatenate(
            [_densify(s, r, v, resolution / 2) for s, r, v in zip(starts, points, valid, strict=True)]
        )
        return _count_cells(dense[:, :3], dense[:, 3:], resolution, angle)
    cells, dirs = [], []
    for s, r, v in zip(starts, points, valid, strict=True):
        chain = np.ascontiguousarray(np.concatenate([s[:, None], r], axis=1))
        ok = np.ascontiguousarray(np.concatenate([np.ones((len(s), 1), bool), v], axis=1))
        c, d = _kernel.path_cells(chain, ok, resolution / 2, resolution, angle, _MAX_SUBDIVISIONS)
        cells.append(c)
        dirs.append(d)
    return _count_distinct_rows(np.concatenate(cells)), _count_distinct_rows(np.concatenate(dirs))


# ---------------------------------------------------------------------------- the result
@dataclass(frozen=True)
class WorkspaceResult:
    """Tip poses reached in one melting mode and the figure of merit.

    Attributes
    ----------
    mode : str
        ``"simultaneous"``, ``"selective"`` or ``"successive"``.
    tip : ndarray, shape (M, 4, 4)
        Tip poses ``T_s_tip`` of the M configurations (converged, stable), mm.
    n_steps : ndarray of int, shape (M,)
        Melt steps behind each configuration (0 for the flat strip).
    figure_of_merit : int
        Voxels of side ``resolution`` (mm) crossed by the tip paths.
    orientation_cells : int
        Cells of ``angle_resolution`` (rad) in azimuth and elevation crossed by the tip x-axis.
    resolution : float
        Voxel side, mm.
    angle_resolution : float
        Direction cell size, rad.
    force_max : float
        Largest tension swept, N.
    n_forces : int
        Force levels per path in (0, force_max].
    steps : int
        Most melt steps per configuration (1 unless successive).
    samples_per_step : int
        Paths drawn per step after the first (successive only; 0 otherwise).
    n_paths : int
        (reference, axes, tendon) paths swept.
    n_dropped : int
        Equilibria dropped as unconverged or unstable.
    convex : str
        Convex-side span model used.
    gravity : tuple of float or None
        Gravity used, m/s^2 (None: weightless, the paper's model).
    self_contact : bool
        Bodies were slabs that must not interpenetrate (False: the paper's model).
    contact_limited : str
        ``"drop"`` or ``"solve"``: the treatment of equilibria whose bodies would interpenetrate.
    n_contact : int
        With "drop": equilibria dropped because their bodies would interpenetrate (not in
        ``n_dropped``); with "solve": contact-limited configurations (bodies touching) among
        those swept; 0 without self-contact.
    """

    mode: str
    tip: NDArray[np.float64]
    n_steps: NDArray[np.int64]
    figure_of_merit: int
    orientation_cells: int
    resolution: float
    angle_resolution: float
    force_max: float
    n_forces: int
    steps: int
    samples_per_step: int
    n_paths: int
    n_dropped: int
    convex: str = "wrap"
    gravity: tuple[float, ...] | None = None
    self_contact: bool = True
    contact_limited: str = "drop"
    n_contact: int = 0

    @property
    def tip_position(self) -> NDArray[np.float64]:
        """Tip positions, mm, shape (M, 3)."""
        return self.tip[:, :3, 3]

    @property
    def tip_rotation(self) -> NDArray[np.float64]:
        """Tip orientations, shape (M, 3, 3)."""
        return self.tip[:, :3, :3]

    @property
    def n_configurations(self) -> int:
        """Number of configurations M (tip poses) in the cloud."""
        return len(self.tip)

    @property
    def metric(self) -> str:
        """What :attr:`figure_of_merit` measures, with its resolution."""
        return (
            f"occupied {self.resolution:g} mm voxels of the tip paths (force 0 to {self.force_max:g} N, "
            f"polylines densified to {self.resolution / 2:g} mm)"
        )

    @property
    def volume_mm3(self) -> float:
        """Volume of the occupied voxels, mm^3."""
        return self.figure_of_merit * self.resolution**3

    def summary(self) -> dict:
        """Plain-number summary (what the CLI prints with ``--json``)."""
        return {
            "mode": self.mode,
            "metric": self.metric,
            "resolution_mm": self.resolution,
            "figure_of_merit": self.figure_of_merit,
            "volume_mm3": self.volume_mm3,
            "orientation": {
                "metric": f"occupied {np.degrees(self.angle_resolution):g} deg azimuth-elevation cells "
                "of the tip x-axis",
                "cells": self.orientation_cells,
            },
            "n_configurations": self.n_configurations,
            "n_paths": self.n_paths,
            "n_dropped": self.n_dropped,
            "force_max": self.force_max,
            "n_forces": self.n_forces,
            "steps": self.steps,
            "samples_per_step": self.samples_per_step,
            "bounds_mm": {"min": self.tip_position.min(0), "max": self.tip_position.max(0)},
            "convex": self.convex,
            "gravity_m_s2": self.gravity,
            "self_contact": self.self_contact,
            "contact_limited": self.contact_limited,
            "n_contact": self.n_contact,
        }


def sweep_workspace(
    element: Element,
    mode: Mode = "selective",
    *,
    force_max: float = 20.0,
    n_forces: int = 20,
    steps: int = 2,
    samples_per_step: int = 4000,
    resolution: float = 2.0,
    angle_resolution: float = np.radians(10.0),
    seed: int = 0,
    progress: Progress | None = None,
    client: Any = None,
    chunk: int = CHUNK,
    convex: ConvexModel = "wrap",
    gravity: ArrayLike | None = None,
    self_contact: bool = True,
    contact_limited: ContactLimited = "drop",
) -> WorkspaceResult:
    """Sweep the tip poses reachable in one melting mode and measure the covered region.

    Parameters
    ----------
    element : Element
    mode : {"selective", "simultaneous", "successive"}
    force_max : float
        Largest tendon tension, N; levels ``force_max * k / n_forces``, k = 1 .. n_forces.
    n_forces : int
        Force levels per path.
    steps : int
        Most melt steps per sequence (successive only).
    samples_per_step : int
        Random (frozen state, axes, tendon) paths per step after the first (successive only).
    resolution : float
        Voxel side of the figure of merit, mm.
    angle_resolution : float
        Cell size of the orientation count, rad.
    seed : int
        Seed of the sampling of successive steps.
    progress : callable, optional
        ``progress(done, total)``, numbers of equilibria, after each batched chunk.
    client : dask.distributed.Client, optional
        Solve the chunks as tasks on its workers (None: here, one after the other). The chunks,
        the random draws and therefore the result are the same with or without a client.
    chunk : int
        Equilibria per chunk (task), ``CHUNK`` by default (10,000).
    convex : {"wrap", "arc", "chord"}
        Convex-side span model of every equilibrium.
    gravity : array_like, shape (3,), optional
        Gravity in the base frame, m/s^2 (None: the paper's weightless model).
    self_contact : bool
        True (default): bodies are slabs that must not interpenetrate; every equilibrium is
        checked. False: the paper's model (bodies may pass through each other).
    contact_limited : {"drop", "solve"}
        With self-contact, what becomes of an equilibrium whose bodies would interpenetrate:
        ``"drop"`` (default) leaves it out like an unconverged point and ends the path at its
        contact onset (the shape at the largest contact-free force, bisected), so the figure of
        merit counts the region reached without self-contact (a lower bound of the real strip's);
        ``"solve"`` replaces it by its contact-limited equilibrium (exact; each such case costs
        a constrained minimisation, far more than the sweep's other cases, docs/workspace.md).

    Returns
    -------
    WorkspaceResult

    Notes
    -----
    Every configuration is one batched :func:`~selaxis.forward_statics` call (in chunks of
    ``CHUNK``): ``Q * n_forces`` equilibria for the Q (axes, tendon) options of one step, plus
    ``samples_per_step * n_forces`` per later successive step.
    """
    if mode not in MODES:
        raise InputError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    _check_element(element)
    force_max = force_bound("force_max", force_max)
    n_forces = positive_integer("n_forces", n_forces, "")
    resolution = positive_number("resolution", resolution, "mm")
    if resolution > element.length:  # (1e300 mm overflowed the volume)
        raise InputError(
            f"resolution must be at most the element's length ({element.length:g} mm): a voxel larger "
            f"than the strip resolves nothing, got {resolution:g} mm"
        )
    angle_resolution = positive_number("angle_resolution", angle_resolution, "rad")
    if angle_resolution > np.pi:
        raise InputError(f"angle_resolution must be at most pi rad (180 deg), got {angle_resolution:g} rad")
    n_later = 0
    if mode == "successive":
        n_later = positive_integer("steps", steps, "") - 1
        samples_per_step = positive_integer("samples_per_step", samples_per_step, "")
    axes, tendon = melt_options(element, simultaneous=mode == "simultaneous")
    levels = force_max * np.arange(1, n_forces + 1) / n_forces
    total = (len(axes) + n_later * samples_per_step) * n_forces
    rng = np.random.default_rng(seed_value("seed", seed))
    g_vec = as_gravity(gravity)
    self_contact = boolean("self_contact", self_contact)
    if contact_limited not in CONTACT_LIMITED:
        raise InputError(f"contact_limited must be 'drop' or 'solve', got {contact_limited!r}")
    physics: dict[str, Any] = {
        "convex": convex,
        "gravity": g_vec,
        "self_contact": self_contact,
        "contact_limited": contact_limited,
    }

    flat = FrozenShape.flat(element)
    flat_tip = forward_statics(
        element,
        np.zeros(element.n_segments, np.int64),
        np.zeros(element.n_tendons),
        convex=convex,
        gravity=g_vec,
        self_contact=False,  # the flat strip: no two bodies meet
    ).tip
    starts = [np.broadcast_to(flat_tip, (len(axes), 4, 4))]
    runs = [
        solve_paths(
            element,
            axes,
            tendon,
            levels,
            progress=progress,
            total=total,
            client=client,
            chunk=chunk,
            onset=True,
            **physics,
        )
    ]
    run_axes = [axes]
    state = flat.flattened((len(axes),))
    for k in range(n_later):
        prev = runs[-1]
        # the frozen states of the previous step, one per valid equilibrium
        where = np.argwhere(prev.valid)
        fz = state.take(where[:, 0]).frozen_with(
            element, run_axes[-1][where[:, 0]], prev.theta[where[:, 0], where[:, 1]]
        )
        pick = rng.integers(len(where), size=samples_per_step)
        opt = rng.integers(len(axes), size=samples_per_step)
        state = fz.take(pick)
        starts.append(prev.tip[where[pick, 0], where[pick, 1]])
        run_axes.append(axes[opt])
        done = (len(axes) + k * samples_per_step) * n_forces
        runs.append(
            solve_paths(
                element,
                axes[opt],
                tendon[opt],
                levels,
                state,
                progress=progress,
                done=done,
                total=total,
                client=client,
                chunk=chunk,
                onset=True,
                **physics,
            )
        )

    tips = [flat_tip[None]] + [r.tip[r.valid] for r in runs]
    n_steps = [np.zeros(1, np.int64)] + [np.full(int(r.valid.sum()), i + 1) for i, r in enumerate(runs)]
    # positions and x-axis directions side by side, densified together along the paths
    pose6 = [
        np.concatenate([T[..., :3, 3], T[..., :3, 0]], axis=-1) for T in (*starts, *(r.tip for r in runs))
    ]
    fom, cells = _count_paths(
        pose6[: len(runs)], pose6[len(runs) :], [r.valid for r in runs], resolution, angle_resolution
    )
    return WorkspaceResult(
        mode=mode,
        tip=np.concatenate(tips),
        n_steps=np.concatenate(n_steps),
        figure_of_merit=fom,
        orientation_cells=cells,
        resolution=resolution,
        angle_resolution=angle_resolution,
        force_max=force_max,
        n_forces=n_forces,
        steps=n_later + 1,
        samples_per_step=samples_per_step if n_later else 0,
        n_paths=sum(len(r.valid) for r in runs),
        # (equilibria dropped as interpenetrating are n_contact's, not n_dropped's)
        n_dropped=int(sum((~r.valid & ~(r.contact & (contact_limited == "drop"))).sum() for r in runs)),
        convex=convex,
        gravity=None if g_vec is None else tuple(float(x) for x in g_vec.reshape(-1)),
        self_contact=self_contact,
        contact_limited=contact_limited,
        n_contact=int(sum(r.contact.sum() for r in runs)),
    )
