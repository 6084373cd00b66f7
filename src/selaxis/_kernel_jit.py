"""The row solver of :mod:`selaxis._rows` compiled by Numba, parallel over blocks of rows.

Imported only when the compiled backend first runs (importing Numba takes a few tenths of a
second; compiling, about 10-20 s once). Compiled code is cached on disk (``cache=True``): in the
package's ``__pycache__`` when that is writable, else in Numba's per-user cache directory, or
wherever ``NUMBA_CACHE_DIR`` points; a read-only install therefore works.
"""

from __future__ import annotations

import math
import os
import warnings
from typing import Any, NamedTuple

import numba
import numpy as np
from numba.extending import register_jitable

from . import _rows

for _fn in (
    _rows._div,
    _rows._max,
    _rows._min,
    _rows._sign,
    _rows.finish_row,
    _rows._eval,
    _rows._descend,
    _rows._bracket,
    _rows._step,
    _rows.solve_row,
    _rows.solve_from,
    _rows._sides,
    _rows.one_row,
    _rows.row_size,
    _rows.block_size,
    _rows.out_width,
    _rows.flat_case,
    _rows._begin_case,
    _rows._end_case,
    _rows.lockstep_cases,
    _rows._steps_in_lockstep,
):
    # Without NRT: the row code allocates nothing, and Numba's reference counting put an atomic
    # increment and decrement of every array argument around each call (13 % of the kernel).
    register_jitable(_nrt=False)(_fn)
# Inlined where it is called (Numba's IR inlining): about 8 % off the fused kernel, bitwise the
# same results, no longer compile. Inlining _eval as well saved 3 % more but tripled the compile.
register_jitable(inline="always")(_rows._span)
# The steps around a joint's solve, called once or twice each: inlined, 10 % off the batched
# kernel (the calls passed each array as seven values), for about 3 s more of a first compile.
for _step_fn in (_rows._setup_joint, _rows._finish_joint, _rows._settle, _rows.diagnose_row):
    register_jitable(inline="always", _nrt=False)(_step_fn)

#: The first 16 hex digits of the sha256 of ``_rows.py``. Numba's disk cache is keyed by this
#: file's time stamp alone, so a change of the row code must change this file too, or a stale
#: kernel would load: tests/test_backends.py checks that the digest is current.
ROWS_DIGEST = "91f150ba356d3174"

one_row = _rows.one_row
flat_case = _rows.flat_case
lockstep_cases = _rows.lockstep_cases
row_size = _rows.row_size
out_width = _rows.out_width

#: Rows per block: one block's scratch arrays are allocated once.
BLOCK = 256
#: Joints per block of the batched kernel (:func:`run_fields_serial`): its scratch (about 0.4 kB a
#: joint for two tendons) stays in the core's cache, and its allocation is paid once per some
#: hundred cases.
LOCKSTEP_JOINTS = 768


def _rows_block(b, arrays, tol, max_iter, n_grid, model, out):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Rows ``b * BLOCK`` to ``(b + 1) * BLOCK`` of :func:`run` with their scratch."""
    m_rows = arrays[0].shape[0]
    rb = np.empty(row_size(arrays[1].shape[1]))
    res = np.empty(9)
    for r in range(b * BLOCK, min(m_rows, (b + 1) * BLOCK)):
        one_row(r, arrays, tol, max_iter, n_grid, model, rb, res)
        for q in range(9):
            out[r, q] = res[q]


register_jitable(_rows_block)


@numba.njit(parallel=True, cache=True, error_model="numpy")
def run(arrays, tol, max_iter, n_grid, model, out):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Every row of ``arrays`` (see :func:`selaxis._rows.one_row`) into ``out`` (M, 9), on threads
    over blocks of rows."""
    for b in numba.prange((arrays[0].shape[0] + BLOCK - 1) // BLOCK):
        _rows_block(b, arrays, tol, max_iter, n_grid, model, out)


@numba.njit(cache=True, error_model="numpy")
def run_serial(arrays, tol, max_iter, n_grid, model, out):  # type: ignore[no-untyped-def]  # pragma: no cover
    """:func:`run` on the calling thread (a function of its own: see :func:`run_fields_parallel`),
    for batches below ``PARALLEL_ROWS`` rows, where starting the threads costs more than they
    save (a sweep's many small batches: a planner's force refinement, an onset bisection)."""
    for b in range((arrays[0].shape[0] + BLOCK - 1) // BLOCK):
        _rows_block(b, arrays, tol, max_iter, n_grid, model, out)


def _flat_block(b, block, tab, n, m, c1, axes, forces, tol, max_iter, n_grid, model, out):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Cases ``b * block`` to ``(b + 1) * block`` of :func:`run_flat_serial` with their scratch."""
    m_cases = axes.shape[0] // max(n, 1)
    rb = np.empty(row_size(m))
    ev = np.empty(8)
    res = np.empty(9)
    sc = np.empty(30)
    for j in range(b * block, min(m_cases, (b + 1) * block)):
        flat_case(j, tab, n, m, c1, axes, forces, tol, max_iter, n_grid, model, rb, ev, res, sc, out)


register_jitable(_flat_block)


@numba.njit(cache=True, error_model="numpy")
def run_flat_serial(tab, n, m, c1, axes, forces, tol, max_iter, n_grid, model, out):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Every case of the flat ``axes`` (M * n,), ``forces`` (M * m,) from the flat reference into
    the flat ``out`` (see :func:`selaxis._rows.flat_case`), on the calling thread."""
    block = max(BLOCK // max(n, 1), 1)
    n_blocks = (axes.shape[0] // max(n, 1) + block - 1) // block
    for b in range(n_blocks):
        _flat_block(b, block, tab, n, m, c1, axes, forces, tol, max_iter, n_grid, model, out)


class Fields(NamedTuple):
    """The fused kernel's output as the Equilibrium's fields, per case (M, ...) or (M, n)."""

    theta: np.ndarray
    at_limit: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    limit_margin: np.ndarray
    chord_through_fold: np.ndarray
    solid_beyond_validity: np.ndarray
    iterations: np.ndarray
    converged: np.ndarray
    residual: np.ndarray
    stable: np.ndarray
    energy: np.ndarray
    tip: np.ndarray


def _fields_block(b, block, tab, n, m, c1, axes, forces, tol, max_iter, n_grid, model, fields):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Cases ``b * block`` to ``(b + 1) * block`` by :func:`selaxis._rows.lockstep_cases` into a
    block's scratch, then scattered into ``fields`` (:class:`Fields`); the number of cases with
    a non-finite value (only absurd inputs have one: the caller raises)."""
    width = out_width(n)
    m_cases = axes.shape[0] // max(n, 1)
    j0 = b * block
    j1 = min(m_cases, j0 + block)
    n_joints = (j1 - j0) * n
    rbs = np.empty((n_joints, row_size(m)))
    pres = np.empty((n_joints, 9))
    ds = np.empty(2 * n_joints * _rows._DESCENT)
    jobs = np.empty(2 * n_joints, dtype=np.int64)
    done = np.empty(2 * n_joints, dtype=np.bool_)
    ev = np.empty(8)
    res = np.empty(9)
    sc = np.empty(30)
    out = np.empty((j1 - j0) * width)
    lockstep_cases(
        j0,
        j1,
        tab,
        n,
        m,
        c1,
        axes,
        forces,
        tol,
        max_iter,
        n_grid,
        model,
        rbs,
        pres,
        ds,
        jobs,
        done,
        ev,
        res,
        sc,
        out,
    )
    bad = 0
    for jj in range(j1 - j0):
        o = jj * width
        j = j0 + jj
        nan_check = 0.0
        for v in range(width):
            nan_check += out[o + v] * 0.0  # NaN if any value is inf or NaN
        bad += 0 if nan_check == 0.0 else 1
        for i in range(n):
            fields.theta[j, i] = out[o + i]
            fields.at_limit[j, i] = out[o + n + i] != 0.0
            fields.lower[j, i] = out[o + 2 * n + i]
            fields.upper[j, i] = out[o + 3 * n + i]
            fields.limit_margin[j, i] = out[o + 4 * n + i]
            fields.chord_through_fold[j, i] = out[o + 5 * n + i] != 0.0
            fields.solid_beyond_validity[j, i] = out[o + 6 * n + i] != 0.0
        c = o + 7 * n
        fields.iterations[j] = np.int64(out[c])
        fields.converged[j] = out[c + 1] != 0.0
        fields.residual[j] = out[c + 2]
        fields.stable[j] = out[c + 3] != 0.0
        fields.energy[j] = out[c + 4]
        for r in range(4):
            for q in range(4):
                fields.tip[j, r, q] = out[c + 5 + 4 * r + q]
    return bad


register_jitable(_fields_block)


@numba.njit(cache=True, error_model="numpy")
def run_fields_serial(tab, n, m, c1, axes, forces, tol, max_iter, n_grid, model, fields):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Every case of the flat ``axes`` (M * n,), ``forces`` (M * m,) from the flat reference
    straight into the Equilibrium's arrays ``fields`` (:class:`Fields`), on the calling thread;
    returns the number of cases with a non-finite value."""
    block = max(LOCKSTEP_JOINTS // max(n, 1), 1)
    n_blocks = (axes.shape[0] // max(n, 1) + block - 1) // block
    bad = 0
    for b in range(n_blocks):
        bad += _fields_block(b, block, tab, n, m, c1, axes, forces, tol, max_iter, n_grid, model, fields)
    return bad


@numba.njit(parallel=True, cache=True, error_model="numpy")
def run_fields_parallel(tab, n, m, c1, axes, forces, tol, max_iter, n_grid, model, fields):  # type: ignore[no-untyped-def]  # pragma: no cover
    """:func:`run_fields_serial` on threads, over blocks of cases. A function of its own, not the
    serial one compiled twice: Numba's disk cache names an entry by the function's name and
    line, not by ``parallel``, so one source compiled both ways made each load the other's code
    at random (a small batch on threads: milliseconds)."""
    block = max(LOCKSTEP_JOINTS // max(n, 1), 1)
    n_blocks = (axes.shape[0] // max(n, 1) + block - 1) // block
    bad = 0
    for b in numba.prange(n_blocks):
        bad += _fields_block(b, block, tab, n, m, c1, axes, forces, tol, max_iter, n_grid, model, fields)
    return bad


#: Cases from which the fused kernel runs on threads; below, thread start-up costs more than it
#: saves (a single case: about 1 ms on threads, microseconds serial).
PARALLEL_CASES = 2000
#: Rows (joints, over all cases) from which the rows kernel (:func:`run`) runs on threads: as many
#: as ``PARALLEL_CASES`` cases of three joints.
PARALLEL_ROWS = 3 * PARALLEL_CASES


class CompileWarning(UserWarning):
    """The statics kernel is being compiled (once per install; then loaded from the cache)."""


#: Kernels known to be loaded in this process (checking ``signatures`` costs microseconds).
_loaded: set[int] = set()


def announce(fn: Any, stacklevel: int = 2, what: str = "the statics kernel") -> None:
    """Warn before ``fn`` compiles: not loaded in this process and nothing in its disk cache.
    ``what`` names it in the message (the statics kernel, the workspace cell count, the contact
    check)."""
    if id(fn) in _loaded:
        return
    if fn.signatures:
        _loaded.add(id(fn))
        return
    try:
        index = fn._cache._cache_file._index_path
        where = fn._cache.cache_path
    except AttributeError:  # another Numba's internals: say nothing rather than fail
        return
    if not os.path.exists(index):
        warnings.warn(
            f"selaxis: compiling {what} (once, several seconds); cached in {where} "
            "(NUMBA_CACHE_DIR to move it, SELAXIS_BACKEND=numpy to avoid it)",
            CompileWarning,
            stacklevel=stacklevel,
        )


def run_rows(
    arrays: tuple[np.ndarray, ...], tol: float, max_iter: int, n_grid: int, model: int, out: np.ndarray
) -> None:
    """:func:`run` (from ``PARALLEL_ROWS`` rows on) or :func:`run_serial`, announcing a first
    compile; the two give the same bits (each row is solved alone)."""
    fn = run if arrays[0].shape[0] >= PARALLEL_ROWS else run_serial
    announce(fn, 5)  # the caller of forward_statics
    fn(arrays, tol, max_iter, n_grid, model, out)


def run_flat(
    tab: np.ndarray,
    n: int,
    m: int,
    c1: int,
    axes: np.ndarray,
    forces: np.ndarray,
    tol: float,
    max_iter: int,
    n_grid: int,
    model: int,
    out: np.ndarray,
) -> None:
    """:func:`run_flat_serial` (the single calls' kernel: a case or a few, never worth threads;
    batches take :func:`run_fields`)."""
    announce(run_flat_serial, 6)  # the caller of forward_statics
    run_flat_serial(tab, n, m, c1, axes, forces, tol, max_iter, n_grid, model, out)


def run_fields(
    tab: np.ndarray,
    n: int,
    m: int,
    c1: int,
    axes: np.ndarray,
    forces: np.ndarray,
    tol: float,
    max_iter: int,
    n_grid: int,
    model: int,
    fields: Fields,
) -> int:
    """:func:`run_fields_serial`, or :func:`run_fields_parallel` for at least ``PARALLEL_CASES``
    cases; the number of cases with a non-finite value."""
    fn = run_fields_parallel if axes.shape[0] >= PARALLEL_CASES * n else run_fields_serial
    announce(fn, 6)  # the caller of forward_statics
    return fn(tab, n, m, c1, axes, forces, tol, max_iter, n_grid, model, fields)  # type: ignore[no-any-return]


@numba.njit(cache=True, error_model="numpy")
def path_cells(chain, ok, spacing, resolution, angle, max_sub):  # type: ignore[no-untyped-def]  # pragma: no cover
    """The voxel cells (K, 3) and tip-direction cells (L, 2) that the polylines ``chain`` (P, F + 1,
    6: position and x-axis direction) pass through, as ``workspace._densify`` then
    ``workspace._count_cells`` find them: every segment with both ends ``ok`` split into
    ``clip(ceil(length / spacing), 1, max_sub)`` steps, plus every ``ok`` point. A cell repeated
    by the next point is written once (the count of distinct cells is the same)."""
    n_paths, n_pts = ok.shape
    total = 0
    for p in range(n_paths):
        for s in range(n_pts):
            if ok[p, s]:
                total += 1
                if s + 1 < n_pts and ok[p, s + 1]:
                    dx = chain[p, s + 1, 0] - chain[p, s, 0]
                    dy = chain[p, s + 1, 1] - chain[p, s, 1]
                    dz = chain[p, s + 1, 2] - chain[p, s, 2]
                    k = math.ceil(math.sqrt(dx * dx + dy * dy + dz * dz) / spacing)
                    total += min(max(k, 1), max_sub)
    cells = np.empty((total, 3), dtype=np.int64)
    dirs = np.empty((total, 2), dtype=np.int64)
    n_c = 0
    n_d = 0
    point = np.empty(6)
    for p in range(n_paths):
        for s in range(n_pts):
            if not ok[p, s]:
                continue
            k = 0
            if s + 1 < n_pts and ok[p, s + 1]:
                dx = chain[p, s + 1, 0] - chain[p, s, 0]
                dy = chain[p, s + 1, 1] - chain[p, s, 1]
                dz = chain[p, s + 1, 2] - chain[p, s, 2]
                k = min(max(math.ceil(math.sqrt(dx * dx + dy * dy + dz * dz) / spacing), 1), max_sub)
            for t in range(k + 1):  # the k steps of the segment, then (t = k) the point itself
                if t < k:
                    frac = t / k
                    for c in range(6):
                        a = chain[p, s, c]
                        point[c] = a + frac * (chain[p, s + 1, c] - a)
                else:
                    for c in range(6):
                        point[c] = chain[p, s, c]
                x = math.floor(point[0] / resolution)
                y = math.floor(point[1] / resolution)
                z = math.floor(point[2] / resolution)
                if n_c == 0 or x != cells[n_c - 1, 0] or y != cells[n_c - 1, 1] or z != cells[n_c - 1, 2]:
                    cells[n_c, 0] = x
                    cells[n_c, 1] = y
                    cells[n_c, 2] = z
                    n_c += 1
                norm = math.sqrt(point[3] * point[3] + point[4] * point[4] + point[5] * point[5])
                u0, u1, u2 = point[3] / norm, point[4] / norm, point[5] / norm
                az = math.floor((math.atan2(u1, u0) + math.pi) / angle)
                el = math.floor((math.asin(min(max(u2, -1.0), 1.0)) + math.pi / 2) / angle)
                if n_d == 0 or az != dirs[n_d - 1, 0] or el != dirs[n_d - 1, 1]:
                    dirs[n_d, 0] = az
                    dirs[n_d, 1] = el
                    n_d += 1
    return cells[:n_c], dirs[:n_d]
