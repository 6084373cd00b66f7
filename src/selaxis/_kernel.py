"""Backends of the separable statics solve: NumPy (the reference, :mod:`selaxis._joint`), the
scalar row solver of :mod:`selaxis._rows` run by plain Python (a single small case: no batch
machinery, no compiler), and the same row solver compiled by Numba (:mod:`selaxis._kernel_jit`,
imported only when first used) for large batches.

The row backends cover forward statics with ``method="energy"`` on any reference (flat or
frozen), every convex model, co-contraction and ``rest``; self-weight (``gravity``), self-contact
and ``method="fixed-point"`` always run on NumPy.
"""

from __future__ import annotations

import os

import numpy as np

from ._errors import InputError
from ._joint import JointDiagnosis, JointProblem, JointSolution
from ._rows import MODEL_CODES, one_row

BACKENDS = ("auto", "numpy", "compiled")
#: Under "auto", batches of at least this many rows (joints x cases) use the compiled kernel.
AUTO_COMPILED_ROWS = 20_000
#: Under "auto", batches of at most this many rows take the plain-Python row solver.
AUTO_PYTHON_ROWS = 12

_jit = None


def check_backend(backend: str | None) -> str:
    """The backend asked for: the argument, else ``$SELAXIS_BACKEND``, else "auto"."""
    name = "backend"
    if backend is None:
        backend, name = os.environ.get("SELAXIS_BACKEND", "auto"), "SELAXIS_BACKEND"
    if backend not in BACKENDS:
        raise InputError(f"{name} must be one of {', '.join(map(repr, BACKENDS))}, got {backend!r}")
    return backend


def compiled_available() -> bool:
    """Whether Numba can be imported (the compiled backend can run)."""
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def choose(backend: str, rows: int) -> str:
    """The backend for a batch of ``rows`` joints: "numpy", "python" (the row solver,
    uncompiled) or "compiled". Under "auto" it depends on the batch size alone, never on what
    ran before in the process, so the same call gives the same bits in every process (a
    worker of a cluster, a fresh interpreter)."""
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


def _arrays(prob: JointProblem):
    md = prob.model
    m_rows = prob.k.shape[0]

    def c(a):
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


def solve(prob: JointProblem, tol: float, max_iter: int, kind: str, n_grid: int = 8):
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
        tmp, ev, res = [0.0] * 3, [0.0] * 5, [0.0] * 9
        rows = []
        try:
            for r in range(m_rows):
                one_row(r, lists, tol, max_iter, n_grid, model, tmp, ev, res)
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


def _load_jit():
    global _jit
    if _jit is None:
        from . import _kernel_jit

        _jit = _kernel_jit
    return _jit


def solve_flat(element, convex: str, ax, f, tol: float, max_iter: int, n_grid: int = 8) -> dict:
    """Forward statics from the flat reference with the compiled fused kernel: validated axes
    (M, N) and forces (M, m). Returns the arrays of an Equilibrium over the flat batch."""
    from .tendons import _reference_table

    ref = _reference_table(element, convex)
    md = ref.model
    W, W2 = element.axis_hat_tables
    tab = (
        element.stiffness_table,
        md.d2min,
        md.rho,
        md.delta,
        md.chord_flat,
        md.wrap_p,
        md.wrap_q,
        md.cross,
        np.ascontiguousarray(md.z, dtype=np.float64),
        ref.lower,
        ref.upper,
        ref.slope_convex,
        W,
        W2,
        element.joint_points,
        float(element.length),
    )
    m_cases, n = ax.shape
    out = (
        np.empty((m_cases, n)),
        np.empty((m_cases, n), dtype=np.bool_),
        np.empty((m_cases, n)),
        np.empty((m_cases, n)),
        np.empty((m_cases, n), dtype=np.bool_),
        np.empty(m_cases),
        np.empty(m_cases, dtype=np.bool_),
        np.empty(m_cases),
        np.empty(m_cases, dtype=np.bool_),
        np.empty(m_cases),
        np.empty((m_cases, 4, 4)),
    )
    axes = np.ascontiguousarray(ax, dtype=np.int64)
    forces = np.ascontiguousarray(f, dtype=np.float64)
    _load_jit().run_flat(tab, axes, forces, float(tol), int(max_iter), int(n_grid), MODEL_CODES[convex], out)
    names = (
        "theta",
        "at_limit",
        "lower",
        "upper",
        "chord_through_fold",
        "iterations",
        "converged",
        "residual",
        "stable",
        "energy",
        "tip",
    )
    result = dict(zip(names, out, strict=True))
    result["iterations"] = result["iterations"].astype(np.int64)
    return result
