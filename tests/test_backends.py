"""The statics backends agree: NumPy (the reference), the plain-Python row solver and the
compiled (Numba) kernel; what the kernel does not cover falls back to NumPy."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import selaxis as sx
from conftest import random_elements
from selaxis import FrozenShape, InputError, forward_statics
from selaxis._kernel import AUTO_PYTHON_ROWS, compiled_available
from selaxis.tendons import CONVEX_MODELS

#: Backends agree on angles to this (rad), per the issue.
AGREE = 1e-12

FIELDS_EQUAL = (
    "converged",
    "iterations",
    "stable",
    "at_limit",
    "chord_through_fold",
    "solid_beyond_validity",
)


def _same(a: sx.Equilibrium, b: sx.Equilibrium) -> None:
    for fl in dataclasses.fields(b):
        x, y = getattr(a, fl.name), getattr(b, fl.name)
        assert type(x) is type(y) and np.shape(x) == np.shape(y), fl.name
        assert getattr(x, "dtype", None) == getattr(y, "dtype", None), fl.name
    np.testing.assert_allclose(a.theta, b.theta, rtol=0, atol=AGREE)
    for name in FIELDS_EQUAL:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    scale = 1.0 + np.abs(b.energy)
    np.testing.assert_allclose(a.residual, b.residual, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.energy / scale, b.energy / scale, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.tip, b.tip, rtol=0, atol=1e-9)


def _cases(element: sx.Element, rng: np.random.Generator, c: int, frozen: bool, rest: bool):
    n, m = element.n_segments, element.n_tendons
    n_cand = element.axis_table.shape[1]
    axes = rng.integers(0, n_cand, size=(c, n))
    # one tendon, co-contraction and slack cases mixed
    forces = rng.uniform(0.0, 25.0, size=(c, m)) * (rng.random((c, m)) < 0.7)
    kw = {}
    if frozen:
        ax0 = rng.integers(1, n_cand, size=(c, n))
        kw["frozen"] = FrozenShape.flat(element).frozen_with(element, ax0, rng.uniform(-1.0, 1.0, (c, n)))
    if rest:
        kw["rest"] = rng.uniform(-0.3, 0.3, (c, n))
    return axes, forces, kw


def _compare(element, rng, c, backend, convex, frozen, rest):
    axes, forces, kw = _cases(element, rng, c, frozen, rest)
    kw["self_contact"] = False  # the separable kernel (the paper's model), the contact step apart
    ref = forward_statics(element, axes, forces, convex=convex, strict=False, backend="numpy", **kw)
    got = forward_statics(element, axes, forces, convex=convex, strict=False, backend=backend, **kw)
    _same(got, ref)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_elements(), st.integers(0, 2**31), st.sampled_from(CONVEX_MODELS), st.booleans(), st.booleans())
def test_python_rows_agree_with_numpy(element, seed, convex, frozen, rest):
    """The plain-Python row solver (run on single small cases) on random elements."""
    rng = np.random.default_rng(seed)
    for _ in range(3):
        axes, forces, kw = _cases(element, rng, 1, frozen, rest)
        kw = {k: (v.take(np.array([0])) if isinstance(v, FrozenShape) else v[0]) for k, v in kw.items()}
        kw["self_contact"] = False  # the row solver (the paper's model), the contact step apart
        ref = forward_statics(element, axes[0], forces[0], convex=convex, strict=False, backend="numpy", **kw)
        # a single case of at most AUTO_PYTHON_ROWS joints takes the row solver under "auto"
        got = forward_statics(element, axes[0], forces[0], convex=convex, strict=False, **kw)
        _same(got, ref)


def test_single_case_shapes_are_those_of_the_batched_path(element):
    ref = forward_statics(element, [1, 2, 3], [4.0, 0.0], backend="numpy")
    for backend in ["auto", "numpy"] + (["compiled"] if compiled_available() else []):
        eq = forward_statics(element, [1, 2, 3], [4.0, 0.0], backend=backend)
        _same(eq, ref)
        assert eq.theta.shape == (3,) and eq.converged.shape == () and eq.tip.shape == (4, 4)
    assert element.n_segments <= AUTO_PYTHON_ROWS


needs_numba = pytest.mark.skipif(not compiled_available(), reason="numba is not importable")


@pytest.fixture(scope="module")
def compiled():
    """Compile (or load from the cache) once for the module."""
    import warnings

    from selaxis._kernel_jit import CompileWarning

    el = sx.Element.uniform(2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CompileWarning)  # a fresh clone compiles here, once
        forward_statics(el, [[1, 2]], [[1.0, 0.0]], backend="compiled")
        forward_statics(el, [[1, 2]] * 2000, [[1.0, 0.0]] * 2000, backend="compiled")  # threads
        fz = FrozenShape.flat(el).frozen_with(el, np.array([1, 1]), np.array([0.1, 0.2]))
        forward_statics(el, [1, 2], [1.0, 0.0], frozen=fz, backend="compiled")  # the row kernel
    return "compiled"


@needs_numba
@pytest.mark.parametrize("convex", CONVEX_MODELS)
@pytest.mark.parametrize("frozen", [False, True])
def test_compiled_agrees_with_numpy(compiled, element, convex, frozen):
    _compare(element, np.random.default_rng(7), 3000, compiled, convex, frozen, rest=False)


@needs_numba
@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_elements(), st.integers(0, 2**31), st.sampled_from(CONVEX_MODELS), st.booleans(), st.booleans())
def test_compiled_agrees_on_random_elements(compiled, element, seed, convex, frozen, rest):
    _compare(element, np.random.default_rng(seed), 400, "compiled", convex, frozen, rest)


@needs_numba
def test_compiled_co_contraction_and_equal_pulls(compiled, element):
    """Equal co-contraction makes transverse joints buckle (both ways downhill): the same
    branch is taken by the kernel."""
    rng = np.random.default_rng(3)
    axes = rng.integers(0, element.axis_table.shape[1], size=(500, 3))
    f = rng.uniform(0.5, 20.0, size=(500, 1))
    forces = np.concatenate([f, f * rng.choice([1.0, 0.5, 2.0], size=(500, 1))], axis=1)
    ref = forward_statics(element, axes, forces, strict=False, backend="numpy", self_contact=False)
    _same(forward_statics(element, axes, forces, strict=False, backend="compiled", self_contact=False), ref)


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_elements(), st.integers(0, 2**31), st.sampled_from(CONVEX_MODELS))
def test_the_lockstep_order_gives_the_bits_of_the_case_by_case_order(element, seed, convex):
    """The batched kernel runs the Newton steps of many joints in lockstep
    (``_rows.lockstep_cases``); run uncompiled on blocks of cases, it gives exactly the output
    of ``_rows.flat_case`` case by case (the same arithmetic, in another order)."""
    from selaxis import _kernel, _rows

    rng = np.random.default_rng(seed)
    n, m, c1 = element.n_segments, element.n_tendons, element.stiffness_table.shape[1]
    axes, forces, _ = _cases(element, rng, 40, frozen=False, rest=False)
    ax, f = axes.reshape(-1).tolist(), forces.reshape(-1).tolist()
    ref = _kernel.solve_flat(element, convex, ax, f, 1e-10, 200, "python")
    tab = _kernel.flat_table(element, convex).tolist()
    width, model = _rows.out_width(n), _rows.MODEL_CODES[convex]
    got = []
    for j0 in range(0, 40, 15):  # blocks of 15, 15, 10 cases
        j1 = min(40, j0 + 15)
        joints = (j1 - j0) * n
        out = [0.0] * ((j1 - j0) * width)
        _rows.lockstep_cases(
            j0, j1, tab, n, m, c1, ax, f, 1e-10, 200, 8, model,
            [[0.0] * _rows.row_size(m) for _ in range(joints)], [[0.0] * 9 for _ in range(joints)],
            [0.0] * (2 * _rows._DESCENT * joints), [0] * (2 * joints), [False] * (2 * joints),
            [0.0] * 8, [0.0] * 9, [0.0] * 30, out,
        )  # fmt: skip
        got += out
    np.testing.assert_array_equal(np.array(got).reshape(40, width), ref)


@needs_numba
@pytest.mark.parametrize(
    "shapes", [((1, 3), (1, 2)), ((3, 2, 3), (3, 2, 2)), ((3,), (4, 2)), ((5, 1, 3), (4, 2))]
)
def test_compiled_batches_of_every_shape(compiled, element, shapes):
    """The batched kernel's arrays become the Equilibrium's fields at the batch shape, broadcast
    inputs included, as the NumPy path makes them. (The kernels' own rows: a contact-limited
    shape is a minimisation to a tolerance whose kind follows the backend asked for, and
    tests/test_contact_solve.py compares the two kinds.)"""
    rng = np.random.default_rng(11)
    axes = rng.integers(0, element.axis_table.shape[1], size=shapes[0])
    forces = rng.uniform(0.0, 10.0, size=shapes[1])
    kw = {"strict": False, "self_contact": False}
    ref = forward_statics(element, axes, forces, backend="numpy", **kw)
    got = forward_statics(element, axes, forces, backend="compiled", **kw)
    _same(got, ref)
    np.testing.assert_array_equal(got.axes, ref.axes)
    np.testing.assert_array_equal(got.forces, ref.forces)
    assert not np.shares_memory(got.forces, forces) and not np.shares_memory(got.axes, axes)


@needs_numba
@pytest.mark.parametrize("max_iter", [1, 3])
def test_compiled_agrees_where_the_steps_run_out(compiled, element, max_iter):
    """With a few Newton steps allowed most descents stop unconverged: the lockstep kernel stops
    each where the NumPy reference does, with the same angle, count and flags."""
    axes, forces, _ = _cases(element, np.random.default_rng(max_iter), 2000, frozen=False, rest=False)
    kw = {"max_iter": max_iter, "strict": False, "self_contact": False}  # the kernels' own steps
    ref = forward_statics(element, axes, forces, backend="numpy", **kw)
    _same(forward_statics(element, axes, forces, backend="compiled", **kw), ref)
    assert (~ref.converged).sum() > 500 and ref.converged.any()


@needs_numba
def test_the_batched_kernel_reports_non_finite_values(compiled, element, monkeypatch):
    """The kernel checks its own output: forces far past the model's range (the public
    functions refuse them first) overflow, and it says so instead of passing on inf or NaN;
    forward statics turns that into a ConvergenceError."""
    from selaxis import ConvergenceError, _kernel

    axes = np.tile(np.array([1, 0, 3], dtype=np.int64), (4, 1))
    fine = _kernel.solve_flat_fields(element, "wrap", axes, np.full((4, 2), 3.0), 1e-10, 200)
    assert fine is not None and np.isfinite(fine.theta).all() and np.isfinite(fine.tip).all()
    assert _kernel.solve_flat_fields(element, "wrap", axes, np.full((4, 2), 1e308), 1e-10, 200) is None
    monkeypatch.setattr(_kernel, "solve_flat_fields", lambda *args, **kw: None)
    with pytest.raises(ConvergenceError, match="non-finite"):
        forward_statics(element, axes, np.full((4, 2), 3.0), backend="compiled")


@needs_numba
@pytest.mark.parametrize(
    "kw",
    [{"self_contact": True}, {"method": "fixed-point"}],
    ids=["self_contact", "fixed-point"],
)
def test_what_the_kernel_does_not_cover_falls_back_to_numpy(element, kw):
    axes, forces = np.array([[1, 2, 3], [3, 3, 3]]), np.array([[3.0, 0.0], [0.0, 2.0]])
    ref = forward_statics(element, axes, forces, strict=False, backend="numpy", **kw)
    got = forward_statics(element, axes, forces, strict=False, backend="compiled", **kw)
    np.testing.assert_array_equal(got.theta, ref.theta)  # the very same NumPy path
    np.testing.assert_array_equal(got.converged, ref.converged)


@needs_numba
def test_gravity_runs_compiled_where_the_row_solver_would(element, monkeypatch):
    """Self-weight's coupled solve has no row form: "compiled", and "auto" from
    AUTO_COMPILED_ROWS joints on, run it compiled (selaxis._coupled_jit); "numpy" and a smaller
    "auto" batch on NumPy. The two agree to the solve's tolerance (tests/test_gravity.py)."""
    from selaxis import _kernel, gravity

    compiled = []
    real = gravity._compiled_coupled
    monkeypatch.setattr(
        gravity, "_compiled_coupled", lambda prob, *a: compiled.append(prob.k.size) or real(prob, *a)
    )
    axes, forces = np.array([[1, 2, 3], [3, 3, 3]]), np.array([[3.0, 0.0], [0.0, 2.0]])
    kw = dict(gravity=(0.0, 0.0, -9.81), strict=False, self_contact=False)
    got = {b: forward_statics(element, axes, forces, backend=b, **kw) for b in ("numpy", "auto", "compiled")}
    assert compiled == [6]
    np.testing.assert_array_equal(got["auto"].theta, got["numpy"].theta)
    np.testing.assert_allclose(got["compiled"].theta, got["numpy"].theta, rtol=0, atol=1e-7)
    many = -(-_kernel.AUTO_COMPILED_ROWS // 3)
    big = forward_statics(element, np.tile(axes, (many, 1)), np.tile(forces, (many, 1)), backend="auto", **kw)
    assert compiled == [6, 6 * many]
    np.testing.assert_array_equal(big.theta[:2], got["compiled"].theta)


def test_backend_is_checked_and_read_from_the_environment(element, monkeypatch):
    with pytest.raises(InputError, match="backend"):
        forward_statics(element, [1, 2, 3], [1.0, 0.0], backend="fortran")
    monkeypatch.setenv("SELAXIS_BACKEND", "gpu")
    with pytest.raises(InputError, match="SELAXIS_BACKEND"):
        forward_statics(element, [1, 2, 3], [1.0, 0.0])
    monkeypatch.setenv("SELAXIS_BACKEND", "numpy")
    ref = forward_statics(element, [1, 2, 3], [1.0, 0.0], backend="numpy")
    np.testing.assert_array_equal(forward_statics(element, [1, 2, 3], [1.0, 0.0]).theta, ref.theta)


def test_the_environment_variable_is_read_afresh_at_every_call(monkeypatch):
    """``$SELAXIS_BACKEND`` as os.environ has it at each call: set, changed, removed, set to the
    empty string; and where os.environ is replaced by another mapping, that mapping's value."""
    import os

    from selaxis._kernel import environ_backend

    monkeypatch.delenv("SELAXIS_BACKEND", raising=False)
    assert environ_backend() == "auto"
    for value in ("numpy", "compiled", "", "gpu"):
        monkeypatch.setenv("SELAXIS_BACKEND", value)
        assert environ_backend() == value == os.environ.get("SELAXIS_BACKEND")
    os.environ["SELAXIS_BACKEND"] = "numpy"  # (monkeypatch restores the variable afterwards)
    assert environ_backend() == "numpy"
    del os.environ["SELAXIS_BACKEND"]
    assert environ_backend() == "auto"
    monkeypatch.setattr(os, "environ", {"SELAXIS_BACKEND": "compiled"})
    assert environ_backend() == "compiled"
    monkeypatch.setattr(os, "environ", {})
    assert environ_backend() == "auto"


def test_small_cases_and_the_cli_never_import_the_compiler():
    code = (
        "import sys, selaxis; el = selaxis.Element.uniform(3);"
        "selaxis.forward_statics(el, [1, 2, 3], [4.0, 0.0]);"
        "selaxis.forward_statics(el, [[1, 2, 3]] * 50, [[4.0, 0.0]] * 50);"
        "from click.testing import CliRunner; from selaxis.cli import main;"
        "r = CliRunner().invoke(main, ['forward', '--axes', '1,2,3', '--forces', '4,0']);"
        "print(r.exit_code, 'numba' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["0", "False"], out


@pytest.mark.parametrize("backend", ["auto", "numpy", pytest.param("compiled", marks=needs_numba)])
@pytest.mark.parametrize("batch", [(), (3,)])
def test_absurd_forces_raise_on_every_backend(element, backend, batch):
    # Forces past what the model serves (1e6 N) are refused at the boundary, before any backend.
    from selaxis import InputError

    axes = np.broadcast_to([1, 0, 3], batch + (3,))
    with pytest.raises(InputError, match="forces"):
        forward_statics(element, axes, np.full(batch + (2,), 1e308), backend=backend)


@needs_numba
def test_a_first_compile_is_announced(tmp_path):
    from types import SimpleNamespace

    from selaxis._kernel_jit import CompileWarning, announce

    index = tmp_path / "kernel.nbi"
    fake = SimpleNamespace(
        signatures=[],
        _cache=SimpleNamespace(_cache_file=SimpleNamespace(_index_path=str(index)), cache_path="."),
    )
    with pytest.warns(CompileWarning, match="compiling the statics kernel"):
        announce(fake)
    index.write_text("")
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        announce(fake)  # cached on disk: loads in a fraction of a second, nothing to say
        fake.signatures = ["compiled"]
        index.unlink()
        announce(fake)  # already compiled in this process


def test_a_reachable_single_inverse_target_skips_the_nearest_search(element, monkeypatch):
    from selaxis import _inverse, inverse_statics

    target = forward_statics(element, [1, 2, 3], [4.0, 0.0]).theta

    def forbidden(*args, **kwargs):
        raise AssertionError("the nearest-point search ran for a reachable target")

    monkeypatch.setattr(_inverse, "_nearest_in_chunks", forbidden)
    inv = inverse_statics(element, [1, 2, 3], target)
    assert inv.reachable and np.array_equal(inv.theta_nearest, target)
    with pytest.raises(AssertionError, match="nearest-point search"):  # and it would run where needed
        inverse_statics(element, [1, 2, 3], [3.0, 3.0, 3.0])


def test_a_single_inverse_target_on_the_scalar_path_is_the_batched_answer(element):
    """One reachable target takes the scalar path (free smooth joints, unique forces); a kink, a
    limit or co-contraction's null direction take the batched one. Either way a single call gives
    what the same target gives inside a batch."""
    from selaxis import _inverse, inverse_statics

    rng = np.random.default_rng(11)
    c = 120
    axes = rng.integers(0, element.axis_table.shape[1], size=(c, 3))
    forces = np.zeros((c, 2))
    forces[np.arange(c), rng.integers(0, 2, c)] = rng.uniform(0.0, 15.0, c)
    theta = forward_statics(element, axes, forces, self_contact=False).theta  # inverse's own model
    theta[:10] += rng.normal(0.0, 0.3, (10, 3))  # some unreachable
    batch = inverse_statics(element, axes, theta, self_contact=False)
    lean = 0
    for i in range(c):
        one = inverse_statics(element, axes[i], theta[i], self_contact=False)
        lean += _inverse._lean_one(element, axes[i].tolist(), theta[i].tolist(), "wrap", 1e-6) is not None
        for fl in dataclasses.fields(one):
            if getattr(batch, fl.name) is None:  # interpenetrating: not checked in this model
                assert getattr(one, fl.name) is None, fl.name
                continue
            a, b = getattr(one, fl.name), getattr(batch, fl.name)[i]
            assert np.shape(a) == np.shape(b) and np.asarray(a).dtype == np.asarray(b).dtype, fl.name
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-9, err_msg=f"{fl.name} of target {i}")
    assert 0.25 * c < lean < c  # both paths were taken
    # equal moment-arm ratios on every joint: a null direction (co-contraction); joints pulled
    # onto their limits (one-sided conditions); all on the scalar path
    for axes_1, f_1 in (([3, 3, 3], 3.0), ([1, 1, 1], 3.0), ([3, 0, 3], 20.0), ([3, 3, 3], 20.0)):
        th1 = forward_statics(element, axes_1, [f_1, 0.0], self_contact=False).theta
        lean = _inverse._lean_one(element, axes_1, th1.tolist(), "wrap", 1e-6)
        lean_1 = None if lean is None else lean[0]
        ref_1 = inverse_statics(element, [axes_1], th1[None], self_contact=False)
        assert lean_1 is not None and lean_1.forces_unique == ref_1.forces_unique[0]
        np.testing.assert_allclose(lean_1.forces_nonneg, ref_1.forces_nonneg[0], atol=1e-9)


def test_scalar_nonnegative_least_squares_agrees_with_the_batched_one():
    from selaxis._nnls import nonnegative_least_squares, nonnegative_least_squares_one

    rng = np.random.default_rng(2)
    for m in (1, 2, 3):
        P = rng.normal(size=(200, 4, m))
        b = rng.normal(size=(200, 4)) * 5.0
        ref = nonnegative_least_squares(P, b)
        got = np.array(
            [nonnegative_least_squares_one(p.tolist(), y.tolist()) for p, y in zip(P, b, strict=True)]
        )
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-10)
        assert np.all(got >= 0.0) and np.any(got == 0.0) and np.any(got > 0.0)
    # rank deficient: skipped for two tendons (what the batched path finds), refused for three
    np.testing.assert_allclose(
        nonnegative_least_squares_one([[1.0, 2.0], [2.0, 4.0]], [1.0, 1.0]),
        nonnegative_least_squares(np.array([[1.0, 2.0], [2.0, 4.0]]), np.array([1.0, 1.0])),
        atol=1e-12,
    )
    assert nonnegative_least_squares_one([[1.0, 2.0, 3.0], [2.0, 4.0, 6.0]], [1.0, 1.0]) is None


@needs_numba
def test_the_kernel_module_names_the_row_code_it_was_compiled_from():
    """Numba's cache is keyed by the time stamp of _kernel_jit.py, not of the row code it
    inlines: changing _rows.py must come with a new ROWS_DIGEST in _kernel_jit.py."""
    import hashlib
    from pathlib import Path

    from selaxis import _kernel_jit, _rows

    digest = hashlib.sha256(Path(_rows.__file__).read_bytes()).hexdigest()[:16]
    assert _kernel_jit.ROWS_DIGEST == digest, f"set ROWS_DIGEST = {digest!r} in _kernel_jit.py"


@needs_numba
def test_the_serial_and_threaded_kernels_have_their_own_cache_entries():
    """Numba names a disk-cache entry by the function's name and line, not by ``parallel``: one
    function compiled both ways made the serial kernel load the threaded one now and then (a
    single case then took milliseconds). Each must be its own function."""
    from selaxis import _kernel_jit as kj

    serial, threaded = kj.run_fields_serial, kj.run_fields_parallel
    assert serial.py_func is not threaded.py_func
    assert serial._cache._cache_file._index_path != threaded._cache._cache_file._index_path
    assert serial.targetoptions.get("parallel") is not True and threaded.targetoptions["parallel"]


def test_the_rows_kernel_gives_the_same_bits_on_threads_and_serially(compiled, element, monkeypatch):
    # A frozen reference takes the rows kernel; from PARALLEL_ROWS rows it runs on threads, below
    # serially: the same row gives the same bits either way (each row is solved alone). The
    # kernels' own rows, the contact step apart (as the other kernel tests here): under the
    # self-contact default ~20 of these random frozen shapes took the contact solve's SLSQP
    # fallback, 11 of the test's 12 s of CPU, none of it the rows kernel.
    from selaxis import _kernel_jit

    calls = []
    announce = _kernel_jit.announce
    monkeypatch.setattr(  # which kernel run_rows takes: it announces the one it calls
        _kernel_jit,
        "announce",
        lambda fn, *a, **k: (calls.append(fn.py_func.__name__), announce(fn, *a, **k)),
    )
    c = _kernel_jit.PARALLEL_ROWS // element.n_segments + 50
    axes, forces, kw = _cases(element, np.random.default_rng(3), c, frozen=True, rest=False)
    big = forward_statics(element, axes, forces, backend="compiled", strict=False, self_contact=False, **kw)
    small_kw = {"frozen": FrozenShape(kw["frozen"].rotations[:300], kw["frozen"].bend[:300])}
    small = forward_statics(
        element, axes[:300], forces[:300], backend="compiled", strict=False, self_contact=False, **small_kw
    )
    assert [c for c in calls if c.startswith("run")] == ["run", "run_serial"]
    for name in ("theta", "tip", "energy", "residual", "converged", "stable", "at_limit"):
        np.testing.assert_array_equal(getattr(big, name)[:300], getattr(small, name), err_msg=name)


def test_sweeps_take_the_compiled_kernel_by_the_install_and_the_environment_only(
    compiled, element, monkeypatch
):
    from selaxis import workspace

    monkeypatch.delenv("SELAXIS_BACKEND", raising=False)
    assert workspace._sweep_backend() == "compiled"
    monkeypatch.setenv("SELAXIS_BACKEND", "numpy")
    assert workspace._sweep_backend() is None
    # a sweep's small batch under "auto" is the compiled kernel's answer, bit for bit, not NumPy's
    monkeypatch.delenv("SELAXIS_BACKEND")
    axes, forces, _ = _cases(element, np.random.default_rng(5), 40, frozen=False, rest=False)
    eq, usable, _ = workspace.sweep_statics(element, axes, forces, None, self_contact=False)
    ref = forward_statics(element, axes, forces, backend="compiled", strict=False, self_contact=False)
    np.testing.assert_array_equal(eq.theta, ref.theta)
    np.testing.assert_array_equal(usable, ref.converged & ref.stable)
    monkeypatch.setenv("SELAXIS_BACKEND", "numpy")
    eq_n, _, _ = workspace.sweep_statics(element, axes, forces, None, self_contact=False)
    ref_n = forward_statics(element, axes, forces, backend="numpy", strict=False, self_contact=False)
    np.testing.assert_array_equal(eq_n.theta, ref_n.theta)
