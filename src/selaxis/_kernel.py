"""Backends of the separable statics solve: NumPy (the reference, :mod:`selaxis._joint`), the
scalar row solver of :mod:`selaxis._rows` run by plain Python (a single small case: no batch
machinery, no compiler), and the same row solver compiled by Numba (:mod:`selaxis._kernel_jit`,
imported only when first used) for large batches.

The row backends cover forward statics with ``method="energy"`` on any reference (flat or
frozen), every convex model, co-contraction and ``rest``; self-weight (``gravity``) couples the
joints, and its Newton solve runs compiled where this module's :func:`choose` picks the compiled
kernel (:mod:`selaxis._coupled_jit`), on NumPy otherwise; self-contact is solved afterwards, on
the shapes of any backend, and ``method="fixed-point"`` always runs on NumPy. From the flat
reference they run fused, case
by case, from one packed table per element (:func:`flat_table`, :func:`solve_flat`; compiled
batches through :func:`solve_flat_fields`, which runs blocks of cases with their Newton steps in
lockstep and writes the Equilibrium's arrays); otherwise row by row over a built joint problem
(:func:`solve`).
"""

from __future__ import annotations

import os
import sys
import threading
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._arrays import FORCE_LIMIT_N, frozen
from ._errors import InputError
from ._geometry_cache import kept
from ._joint import JointDiagnosis, JointProblem, JointSolution
from ._lazy import module
from ._rows import MODEL_CODES, flat_case, one_row, out_width, row_size, tendon_constants
from .geometry import Element

BACKENDS = ("auto", "numpy", "compiled")
#: Under "auto", batches of at least this many rows (joints x cases) use the compiled kernel.
AUTO_COMPILED_ROWS = 20_000
#: Under "auto", batches of at most this many rows take the plain-Python row solver.
AUTO_PYTHON_ROWS = 12

_jit: Any = None


def check_backend(backend: str | None) -> str:
    """The backend asked for: the argument, else ``$SELAXIS_BACKEND`` (read at every call,
    :func:`environ_backend`), else "auto"."""
    name = "backend"
    if backend is None:
        backend, name = environ_backend(), "SELAXIS_BACKEND"
    if backend not in BACKENDS:
        raise InputError(f"{name} must be one of {', '.join(map(repr, BACKENDS))}, got {backend!r}")
    return backend


def _environ_storage(name: str) -> tuple[dict[Any, Any] | None, Any]:
    """``os.environ``'s own storage (a dict of encoded names to encoded values: CPython's
    os._Environ since Python 3.2) and ``name`` encoded as its key; (None, None) where
    os.environ is another kind of mapping (then :func:`environ_backend` asks it alone)."""
    data, encode = getattr(os.environ, "_data", None), getattr(os.environ, "encodekey", None)
    if type(data) is not dict or not callable(encode):
        return None, None
    return data, encode(name)


#: ``os.environ`` as this module found it, its storage and the variable's key there.
_ENVIRON = os.environ
_ENVIRON_DATA, _BACKEND_KEY = _environ_storage("SELAXIS_BACKEND")


def environ_backend() -> str:
    """``$SELAXIS_BACKEND``, else "auto", read afresh at every call (a change between two calls,
    by ``os.environ[...] = ...`` or a test's ``monkeypatch.setenv``, is obeyed by the next).
    Where the variable is not set, ``os.environ.get`` raises and catches two KeyErrors, 0.7 us,
    a twentieth of a default single call; so whether it is set is asked of os.environ's own
    storage (one dict lookup, where ``os.environ`` is still the mapping found at import), and a
    set variable is read through ``os.environ`` itself: the same value either way."""
    if _ENVIRON_DATA is not None and os.environ is _ENVIRON and _BACKEND_KEY not in _ENVIRON_DATA:
        return "auto"
    return os.environ.get("SELAXIS_BACKEND", "auto")


def compiled_available() -> bool:
    """Whether Numba can be imported (the compiled backend can run)."""
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def choose(backend: str, rows: int) -> str:
    """The backend for a batch of ``rows`` joints: "numpy", "python" (the row solver,
    uncompiled) or "compiled". Under "auto" the batch size picks NumPy or the row code, never
    what ran before in the process, so the same call gives the same bits in every process (a
    worker of a cluster, a fresh interpreter); :func:`choose_single` then picks how the row code
    of a single case runs, which does not show in the bits either."""
    if backend == "compiled":
        if not compiled_available():
            raise InputError("backend='compiled' needs numba (pip install numba), which is not importable")
        return "compiled"
    if backend == "numpy":
        return "numpy"
    if rows <= AUTO_PYTHON_ROWS:
        return "python"
    if rows >= AUTO_COMPILED_ROWS and compiled_available():
        return "compiled"
    return "numpy"


#: Under "auto", a process's single cases run in plain Python until it has made this many
#: (a loop: a controller, the explorer); then the compiled serial kernel is loaded from Numba's
#: disk cache in a background thread, never compiled there, and takes the later single cases.
AUTO_LOAD_CALLS = 500

_single_calls = 0
_serial_loaded = False


def choose_single(backend: str, n: int) -> str:
    """The backend for one case of ``n`` joints from the flat reference (the fused row code of
    :func:`solve_flat`): as :func:`choose`, except that under "auto" a case of at most
    :data:`AUTO_PYTHON_ROWS` joints takes the compiled serial kernel where it is already loaded
    in this process (a batch ran on it, or the load after :data:`AUTO_LOAD_CALLS` single
    calls), and plain Python otherwise: no import of Numba for a one-off call (the CLI), no
    compile ever, and 4-5x less time per call in a loop. The two run the same float operations
    in the same order and give the same bits (tests/test_single_calls.py), so which one ran
    never shows in a result."""
    global _single_calls
    if backend != "auto" or n > AUTO_PYTHON_ROWS:
        return choose(backend, n)
    if _serial_ready():
        return "compiled"
    _single_calls += 1
    if _single_calls == AUTO_LOAD_CALLS:
        threading.Thread(target=_load_serial, name="selaxis-load-kernel", daemon=True).start()
    return "python"


def _serial_ready() -> bool:
    """The compiled serial kernel is loaded in this process (then it stays loaded): by itself, or
    inside the single call's solve-and-check (:mod:`selaxis._single_jit`, which links its code;
    loaded from the disk cache the kernel's own dispatcher stays empty, and its cache is there:
    the solve-and-check's compile wrote it)."""
    global _serial_loaded
    if not _serial_loaded and _jit is not None:
        fused = sys.modules.get(f"{__package__}._single_jit")
        if _jit.run_flat_serial.signatures or (fused is not None and fused.solve_checked.signatures):
            _serial_loaded = True
    return _serial_loaded


def _load_serial() -> None:
    """Load the compiled serial kernel from Numba's disk cache (:func:`_load_from_cache`)."""

    def run() -> None:
        el = Element.uniform(1)
        solve_flat(el, "wrap", np.ones((1, 1), np.int64), np.zeros((1, el.n_tendons)), 1e-10, 200, "compiled")

    _load_from_cache(lambda: _load_jit().run_flat_serial, run)


def _load_from_cache(dispatcher: Any, run: Any) -> None:
    """Load the compiled function ``dispatcher()`` from Numba's disk cache by running one case on
    it (``run()``); nothing where there is no fresh cache (no compile unasked:
    ``backend="compiled"`` or a large batch compiles it, announced) or no Numba. For a
    background thread: the calls meanwhile go on without it."""
    try:
        if not compiled_available():
            return
        # Numba's own index of the cache: empty when missing or stale (its source changed).
        if not dispatcher()._cache._cache_file._load_index():
            return
        run()
    except Exception:  # another Numba's internals, an unreadable cache: go on without it
        return


def _arrays(prob: JointProblem) -> tuple[NDArray[Any], ...]:
    md = prob.model
    m_rows = prob.k.shape[0]

    def c(a: NDArray[Any]) -> NDArray[np.float64]:
        return np.ascontiguousarray(a, dtype=np.float64)

    rest = np.zeros(m_rows) if prob.rest is None else c(prob.rest)
    return (
        c(prob.k),
        c(prob.f),
        c(md.d2min),
        c(md.rho),
        c(md.delta),
        c(md.chord_flat),
        c(md.wrap_p),
        c(md.wrap_q),
        c(md.z),
        c(md.bend0[:, 0]),
        rest,
        c(prob.lower),
        c(prob.upper),
        np.ascontiguousarray(prob.smooth, dtype=np.bool_),
    )


def solve(
    prob: JointProblem, tol: float, max_iter: int, kind: str, n_grid: int = 8
) -> tuple[JointSolution, JointDiagnosis] | None:
    """Solve and diagnose every row: (JointSolution, JointDiagnosis), as
    ``_joint.solve_energy`` then ``_joint.diagnose`` would; None where plain Python's math
    raised on absurd values (the caller then takes the NumPy path)."""
    arrays = _arrays(prob)
    m_rows = prob.k.shape[0]
    model = MODEL_CODES[prob.model.convex]
    if kind == "compiled":
        out = np.empty((m_rows, 9))
        _load_jit().run_rows(arrays, float(tol), int(max_iter), int(n_grid), model, out)
    else:
        # Python floats and lists: element access on them is several times quicker than on arrays.
        lists = [a.tolist() for a in arrays]
        rb, res = [0.0] * row_size(prob.f.shape[1]), [0.0] * 9
        rows = []
        try:
            for r in range(m_rows):
                one_row(r, lists, tol, max_iter, n_grid, model, rb, res)
                rows.append(res[:])
        except (ArithmeticError, ValueError):  # Python's math raises where NumPy gives inf / NaN
            return None
        out = np.array(rows, dtype=np.float64).reshape(m_rows, 9)
    sol = JointSolution(out[:, 0].copy(), out[:, 1].astype(np.int64), out[:, 2] != 0.0)
    diag = JointDiagnosis(
        at_limit=out[:, 3] != 0.0,
        stable=out[:, 4] != 0.0,
        residual=out[:, 5].copy(),
        balanced=out[:, 6] != 0.0,
        within=out[:, 7] != 0.0,
        energy=out[:, 8].copy(),
    )
    return sol, diag


def _load_jit() -> Any:
    global _jit
    if _jit is None:
        from . import _kernel_jit

        _jit = _kernel_jit
    return _jit


def flat_table(element: Element, convex: str) -> NDArray[np.float64]:
    """The element's per-(segment, axis) constants packed into one read-only float64 array, the
    layout of :func:`selaxis._rows.flat_case`: N (C+1) blocks of stiffness, limits, per tendon
    the span constants and the convexity of its slope on either side, hat(u) and hat(u)^2; then
    the joint points, the tendons' z, the tip length and the solid validity angle. One array,
    so the compiled kernel has one signature for every element (no recompiling per layout).
    Kept with the element, as its cached properties are (a dictionary lookup, not the hash of
    an lru_cache key)."""
    return kept(element, "_flat_tables", convex, lambda: _pack(element, convex))


def _pack(element: Element, convex: str) -> NDArray[np.float64]:
    from .tendons import _reference_table

    ref = _reference_table(element, convex)
    md = ref.model
    n, c1 = element.stiffness_table.shape
    W, W2 = element.axis_hat_tables
    per = np.stack(
        [md.d2min, md.rho, md.delta, md.chord_flat, md.wrap_p, md.wrap_q, md.cross]
        + [ref.slope_convex[0].astype(np.float64), ref.slope_convex[1].astype(np.float64)],
        axis=-1,
    )  # (N, C+1, m, 9)
    m = md.z.shape[-1]
    model = MODEL_CODES[convex]
    z = np.broadcast_to(md.z, (n, c1, m)).tolist()
    lower, upper, spans = ref.lower.tolist(), ref.upper.tolist(), per[..., :6].tolist()
    memo: dict[tuple[float, ...], list[float]] = {}  # equal segments share their constants

    def constants(sp: list[float], z_q: float, lo: float, hi: float) -> list[float]:
        key = (*sp, z_q, lo, hi)
        if key not in memo:
            memo[key] = tendon_constants(sp[0], sp[1], sp[2], sp[3], sp[4], sp[5], z_q, lo, hi, model)
        return memo[key]

    fixed = [
        [
            [v for q in range(m) for v in constants(spans[i][a][q], z[i][a][q], lower[i][a], upper[i][a])]
            for a in range(c1)
        ]
        for i in range(n)
    ]  # (N, C+1, 7 m): the row code's values at theta = 0 and at the limits
    blocks = np.concatenate(
        [
            element.stiffness_table[..., None],
            ref.lower[..., None],
            ref.upper[..., None],
            per.reshape(n, c1, -1),
            np.reshape(W, (n, c1, 9)),
            np.reshape(W2, (n, c1, 9)),
            np.array(fixed, dtype=np.float64).reshape(n, c1, -1),
        ],
        axis=-1,
    )
    tail = [
        np.asarray(element.joint_points, dtype=np.float64).reshape(-1),
        np.asarray(md.z, dtype=np.float64),
    ]
    tab = np.concatenate([blocks.reshape(-1), *tail, [float(element.length), float(element.solid_validity)]])
    tab = np.ascontiguousarray(tab, dtype=np.float64)
    tab.setflags(write=False)
    return tab


def _flat_list(element: Element, convex: str) -> list[float]:
    return kept(element, "_flat_lists", convex, lambda: flat_table(element, convex).tolist())


def solve_flat(
    element: Element,
    convex: str,
    axes: Any,
    forces: Any,
    tol: float,
    max_iter: int,
    kind: str,
    n_grid: int = 8,
) -> NDArray[np.float64] | None:
    """Forward statics from the flat reference by the fused row code of
    :func:`selaxis._rows.flat_case`, for validated axes (M, N) and forces (M, m) (arrays, or
    flat lists of one case for ``kind="python"``). Returns the (M, out_width(N)) output, or
    None where plain Python's math raised on absurd values (the caller takes the NumPy path)."""
    n, m = element.n_segments, element.n_tendons
    c1 = element.stiffness_table.shape[1]
    model = MODEL_CODES[convex]
    width = out_width(n)
    if kind == "python":
        tab = _flat_list(element, convex)
        m_cases = len(axes) // n
        out = [0.0] * (width * m_cases)
        rb, ev, res, sc = [0.0] * row_size(m), [0.0] * 8, [0.0] * 9, [0.0] * 30
        try:
            for j in range(m_cases):
                flat_case(j, tab, n, m, c1, axes, forces, tol, max_iter, n_grid, model, rb, ev, res, sc, out)
        except (ArithmeticError, ValueError):  # Python's math raises where NumPy gives inf / NaN
            return None
        return np.array(out).reshape(m_cases, width)
    m_cases = axes.shape[0]
    result = np.empty((m_cases, width))
    ax = np.ascontiguousarray(axes, dtype=np.int64).reshape(-1)
    f = np.ascontiguousarray(forces, dtype=np.float64).reshape(-1)
    _load_jit().run_flat(
        flat_table(element, convex),
        n,
        m,
        c1,
        ax,
        f,
        float(tol),
        int(max_iter),
        int(n_grid),
        model,
        result.reshape(-1),
    )
    return result


def solve_one(
    element: Element,
    convex: str,
    axes: NDArray[np.int64],
    forces: NDArray[np.float64],
    tol: float,
    max_iter: int,
    check: str | None = None,
) -> NDArray[np.float64]:
    """:func:`solve_flat` compiled for one validated case: axes (N,) int64 and forces (m,) float64,
    C-contiguous and writeable (the single call's own arrays); the output row (out_width(N),).
    The serial kernel is called with the operands :func:`_one_operands` keeps with the element.

    ``check``: the backend ("auto" or "compiled") under which the caller found the compiled
    self-contact check to be the one to run. Where the compiled solve-and-check
    (:func:`selaxis._single_jit.solve_checked`) is loaded (or for "compiled", compiled,
    announced), the case is solved and checked in that one call, and the row is followed by its
    verdict and the pairs' phi (:func:`selaxis._single_jit.extra_width` values); otherwise (and
    without ``check``) the row alone, and the caller checks the shape itself."""
    # (the compiled entry points below take these types unchecked: anything else, the dispatcher)
    plain = axes.dtype is _INT64 and forces.dtype is _FLOAT64
    if check is not None:
        fused = _checked_kernel(check)
        if fused is not None:
            if not plain:
                fused = module(_SINGLE_JIT).solve_checked
            return _run_checked(fused, element, convex, axes, forces, tol, max_iter, True)
    tab, n, m, c1, model, width, high = _one_operands(element, convex)
    out = np.empty(width)
    serial = _serial_entry if plain else None
    if serial is None:
        serial = _serial_kernel()
    serial(tab, n, m, c1, axes, forces, tol, max_iter, 8, model, out)
    return out


def solve_fused(
    element: Element,
    convex: str,
    axes: NDArray[np.int64],
    forces: NDArray[np.float64],
    tol: float,
    max_iter: int,
    check: str | None,
) -> NDArray[np.float64] | None:
    """One case whose values are not checked yet (axes (N,) int64 and forces (m,) float64,
    C-contiguous, the single call's own copies) by the compiled solve-and-check alone: its
    output row, then the verdict (``selaxis._single_jit.REFUSED`` where a value is one the
    plain checks refuse: nothing solved) and with ``check`` the pairs' phi, as
    :func:`solve_one`. ``check``: the backend under which the shape is to be checked too (as
    :func:`solve_one`'s, through :func:`_checked_kernel`); None: solved only, and only where
    the solve-and-check is loaded already. None where it is not (nothing ran)."""
    fused = _checked_kernel(check) if check is not None else _checked
    if fused is None:
        return None
    return _run_checked(fused, element, convex, axes, forces, tol, max_iter, check is not None)


#: The check's operands of a call that does not check (the compiled call's types: no tables).
_NO_FLOATS, _NO_INTS = np.zeros(0), np.zeros(0, dtype=np.int64)


def _run_checked(
    fused: Any,
    element: Element,
    convex: str,
    axes: NDArray[np.int64],
    forces: NDArray[np.float64],
    tol: float,
    max_iter: int,
    check: bool,
) -> NDArray[np.float64]:
    """The compiled solve-and-check ``fused`` (an entry point or the dispatcher) of one case, with
    the operands kept with the element (:func:`_one_operands`) and, with ``check``, its check's
    (:func:`selaxis.contact._one_check`); the row, the verdict and the pairs' phi."""
    tab, n, m, c1, model, width, high = _one_operands(element, convex)
    if check:
        one = module(_CONTACT)._one_check(element)
        floats, ints, pairs = one.floats, one.ints, one.pairs
    else:
        floats, ints, pairs = _NO_FLOATS, _NO_INTS, 0
    out = np.empty(width + 1 + pairs)
    fused(tab, n, m, c1, high, FORCE_LIMIT_N, axes, forces, tol, max_iter, 8, model, int(check), floats, ints,
          out)  # fmt: skip
    return out


def entry(fn: Any) -> Any:
    """The compiled entry point of the Numba dispatcher ``fn`` where it has exactly one signature
    (a call then skips the dispatcher's type resolution: some 0.3 us of the 0.5 us it costs for
    the single calls' arguments), else ``fn``. Only for callers that pass that signature's types
    every time (it unboxes its arguments unchecked)."""
    try:
        sigs = fn.signatures
        if len(sigs) == 1 and _plain_signature(sigs[0]):
            return fn.overloads[sigs[0]].entry_point
    except (AttributeError, KeyError):  # another Numba's internals: the dispatcher
        pass
    return fn


def _plain_signature(sig: tuple[Any, ...]) -> bool:
    """Whether every array of the compiled signature ``sig`` is C-contiguous and of dtype int64
    or float64, as the callers of :func:`entry` pass theirs (their arguments' dtypes checked):
    where an earlier call compiled another signature first (int32 axes, a strided array), its
    entry point would unbox a plain call's arrays wrongly, so those calls keep the dispatcher.
    (Read-only or not is a flag of the type only: the same memory is unboxed either way.) Arrays
    inside tuples are looked at too."""
    from numba.core import types

    for t in sig:
        if isinstance(t, types.BaseTuple):
            if not _plain_signature(tuple(getattr(t, "types", ()))):  # (Tuple, UniTuple)
                return False
        elif isinstance(t, types.Array):
            if t.layout != "C" or t.dtype not in (types.int64, types.float64):
                return False
    return True


_INT64, _FLOAT64 = np.dtype(np.int64), np.dtype(np.float64)
#: The serial kernel's compiled entry point once it is loaded (:func:`_serial_kernel`).
_serial_entry: Any = None


def _serial_kernel() -> Any:
    """The serial kernel's dispatcher (announcing a first compile); once it is loaded, its entry
    point is kept for :func:`solve_one` (:func:`entry`)."""
    global _serial_entry
    jit = _load_jit()
    fn = jit.run_flat_serial
    if fn.signatures:
        _serial_entry = entry(fn)
    jit.announce(fn, 7)  # the caller of forward_statics
    return fn


#: :mod:`selaxis.contact` (which imports this module) and the compiled solve-and-check, imported
#: where a single call first needs them (:func:`selaxis._lazy.module`).
_CONTACT, _SINGLE_JIT = f"{__package__}.contact", f"{__package__}._single_jit"


#: The compiled solve-and-check of one case once loaded in this process (its entry point,
#: :func:`entry`), and whether its load from the disk cache has started.
_checked: Any = None
_checked_loading = False


def _checked_kernel(backend: str) -> Any:
    """The compiled solve-and-check of one case (:func:`solve_one`'s ``check``): where loaded, its
    entry point; not loaded, under "compiled" the dispatcher (which compiles, announced, or loads
    from the disk cache), under "auto" None (no compile unasked) and its load from the disk cache
    started in a background thread, once, for the later calls (nothing where there is no fresh
    cache). Loaded or not, the same bits: the call runs the serial kernel's and the check's own
    compiled code."""
    global _checked, _checked_loading
    if _checked is not None:
        return _checked
    fn = module(_SINGLE_JIT).solve_checked
    if fn.signatures:
        _checked = entry(fn)
        return _checked
    if backend == "compiled":
        _load_jit().announce(fn, 7, "the single call's solve and check")  # the caller of forward_statics
        return fn
    if not _checked_loading:
        _checked_loading = True
        threading.Thread(target=_load_checked, name="selaxis-load-check", daemon=True).start()
    return None


def _load_checked() -> None:
    """Load the compiled solve-and-check from Numba's disk cache (:func:`_load_from_cache`)."""

    def run() -> None:
        el = Element.uniform(1)
        solve_one(el, "wrap", np.ones(1, np.int64), np.zeros(el.n_tendons), 1e-10, 200, "compiled")

    _load_from_cache(lambda: module(_SINGLE_JIT).solve_checked, run)


def _one_operands(element: Element, convex: str) -> tuple[NDArray[np.float64], int, int, int, int, int, Any]:
    """The element's packed table (:func:`flat_table`), N, m, C + 1, the convex model's code, the
    output row's width (:func:`selaxis._rows.out_width`) and the candidate counts (N,) int64
    (read-only, as the table: the compiled calls' one signature), kept with the element per
    convex model (as :func:`flat_table`)."""

    def make() -> tuple[NDArray[np.float64], int, int, int, int, int, Any]:
        n, c1 = element.stiffness_table.shape
        high = frozen(np.array(element.n_candidates, dtype=np.int64))
        return (flat_table(element, convex), n, element.n_tendons, c1, MODEL_CODES[convex],
                out_width(n), high)  # fmt: skip

    return kept(element, "_one_operands", convex, make)


def solve_flat_fields(
    element: Element,
    convex: str,
    axes: NDArray[np.int64],
    forces: NDArray[np.float64],
    tol: float,
    max_iter: int,
    n_grid: int = 8,
) -> Any:
    """:func:`solve_flat` compiled, for validated C-contiguous axes (M, N) int64 and forces
    (M, m) float64, written straight into the Equilibrium's arrays: a
    :class:`selaxis._kernel_jit.Fields` of (M, N), (M,) and (M, 4, 4) arrays, or None where a
    value came out non-finite (only absurd inputs; the caller raises)."""
    jit = _load_jit()
    n, m = element.n_segments, element.n_tendons
    m_cases = axes.shape[0]
    e = np.empty
    fields = jit.Fields(
        theta=e((m_cases, n)),
        at_limit=e((m_cases, n), dtype=np.bool_),
        lower=e((m_cases, n)),
        upper=e((m_cases, n)),
        limit_margin=e((m_cases, n)),
        chord_through_fold=e((m_cases, n), dtype=np.bool_),
        solid_beyond_validity=e((m_cases, n), dtype=np.bool_),
        iterations=e(m_cases, dtype=np.int64),
        converged=e(m_cases, dtype=np.bool_),
        residual=e(m_cases),
        stable=e(m_cases, dtype=np.bool_),
        energy=e(m_cases),
        tip=e((m_cases, 4, 4)),
    )
    bad = jit.run_fields(
        flat_table(element, convex),
        n,
        m,
        element.stiffness_table.shape[1],
        axes.reshape(-1),
        forces.reshape(-1),
        float(tol),
        int(max_iter),
        int(n_grid),
        MODEL_CODES[convex],
        fields,
    )
    return None if bad else fields


def path_cells(
    chain: NDArray[np.float64],
    ok: NDArray[np.bool_],
    spacing: float,
    resolution: float,
    angle: float,
    max_sub: int,
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """The compiled fused densify-and-floor of the workspace's tip paths
    (:func:`selaxis._kernel_jit.path_cells`)."""
    jit = _load_jit()
    jit.announce(jit.path_cells, 4, "the workspace cell count")
    return jit.path_cells(chain, ok, float(spacing), float(resolution), float(angle), int(max_sub))  # type: ignore[no-any-return]
