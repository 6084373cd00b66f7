"""Single calls: under ``backend="auto"`` one case runs the fused row code in plain Python or on
the compiled serial kernel (once it is loaded in the process, :func:`selaxis._kernel.choose_single`).
Both must give the same bits, so that which one ran never shows; a one-off call (the CLI) never
imports Numba and nothing is ever compiled unasked."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import selaxis as sx
from conftest import random_elements
from selaxis import _kernel, forward_statics
from selaxis._kernel import AUTO_LOAD_CALLS, AUTO_PYTHON_ROWS, compiled_available, solve_flat
from selaxis.tendons import CONVEX_MODELS

pytestmark = pytest.mark.skipif(not compiled_available(), reason="numba is not importable")


@pytest.fixture(scope="module")
def loaded():
    """The serial kernel compiled (a fresh clone) or loaded from its cache, once for the module."""
    from selaxis._kernel_jit import CompileWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CompileWarning)
        forward_statics(sx.Element.uniform(2), [[1, 2]], [[1.0, 0.0]], backend="compiled")
    return True


def _random_cases(element: sx.Element, rng: np.random.Generator, c: int):
    """Axes and forces: one tendon, co-contraction, slack, and forces up to 60 N (joints on
    their limits)."""
    n, m = element.n_segments, element.n_tendons
    axes = rng.integers(0, element.axis_table.shape[1], size=(c, n))
    scale = rng.choice([3.0, 25.0, 60.0], size=(c, 1))
    forces = rng.uniform(0.0, 1.0, size=(c, m)) * scale * (rng.random((c, m)) < 0.7)
    return axes, forces


def _same_bits(element: sx.Element, convex: str, axes: np.ndarray, forces: np.ndarray) -> None:
    for ax, f in zip(axes, forces, strict=True):
        plain = solve_flat(element, convex, ax.tolist(), f.tolist(), 1e-10, 200, "python")
        comp = solve_flat(element, convex, ax[None], f[None], 1e-10, 200, "compiled")
        assert plain is not None
        # every output: angles, flags, limits, residual, energy, tip pose; bit for bit
        assert np.array_equal(plain, comp), (ax, f, np.abs(plain - comp).max())


@pytest.mark.parametrize("convex", CONVEX_MODELS)
@pytest.mark.parametrize("n", [1, 3, 6])
def test_plain_python_and_the_compiled_kernel_give_the_same_bits(loaded, convex, n):
    element = sx.Element.default() if n == 3 else sx.Element.uniform(n)
    axes, forces = _random_cases(element, np.random.default_rng(n), 400)
    _same_bits(element, convex, axes, forces)


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_elements(), st.integers(0, 2**31), st.sampled_from(CONVEX_MODELS))
def test_the_same_bits_on_random_elements(loaded, element, seed, convex):
    axes, forces = _random_cases(element, np.random.default_rng(seed), 40)
    _same_bits(element, convex, axes, forces)


def test_a_single_call_is_the_same_result_on_either_path(loaded, element, monkeypatch):
    """Through the public call: the Equilibrium of the plain-Python path is the compiled one's,
    field by field and bit for bit, and both match the NumPy reference."""
    from selaxis import _contact_solve_jit

    # (the kernel's paths compared: a contact-limited case's constrained solve takes the compiled
    # kind in all three calls, as where the cache holds its pieces, whatever this process's cache
    # holds; on a cold one "auto" and "numpy" would take the NumPy pieces, whose round-off differs)
    monkeypatch.setattr(_contact_solve_jit, "ready", lambda: True)
    axes, forces = _random_cases(element, np.random.default_rng(7), 60)
    for ax, f in zip(axes, forces, strict=True):
        comp = forward_statics(element, ax, f, backend="compiled", strict=False)
        with monkeypatch.context() as mp:
            mp.setattr(_kernel, "_serial_ready", lambda: False)
            assert _kernel.choose_single("auto", element.n_segments) == "python"
            plain = forward_statics(element, ax, f, strict=False)
        for fl in dataclasses.fields(comp):
            a, b = getattr(plain, fl.name), getattr(comp, fl.name)
            assert type(a) is type(b) and np.array_equal(a, b), fl.name
        ref = forward_statics(element, ax, f, backend="numpy", strict=False)
        np.testing.assert_allclose(comp.theta, ref.theta, rtol=0, atol=1e-12)


def test_one_case_of_any_plain_container_is_the_same_result_and_the_same_errors(loaded, element):
    """A single case given as a list, a tuple, an array of any integer (axes) or real (forces)
    dtype, a strided or read-only view, or a masked array: the same Equilibrium, bit for bit, with
    arrays of its own (int64 axes, float64 forces, not the caller's); bad values in any of them
    raise the full checks' InputError naming the argument."""
    ax, f = [1, 2, 3], [4.0, 0.5]
    strided = np.zeros(6)
    strided[::2] = [4.0, 0.5, 0.0]
    read_only = np.array(f)
    read_only.setflags(write=False)
    axes_forms = [tuple(ax), np.array(ax, dtype=np.int32), np.array(ax, dtype=np.uint8),
                  np.array(ax)[::-1][::-1], np.ma.array(ax), [np.int16(a) for a in ax]]  # fmt: skip
    force_forms = [tuple(f), np.array(f, dtype=np.float32), np.array([4, 0]), strided[:4:2], read_only,
                   np.ma.array(f), [np.float32(x) for x in f]]  # fmt: skip
    for a_in in [ax, *axes_forms]:
        for f_in in [f, *force_forms]:
            one = forward_statics(element, a_in, f_in, strict=False)
            want = forward_statics(element, ax, [float(x) for x in f_in], strict=False)
            for fl in dataclasses.fields(one):
                a, b = getattr(one, fl.name), getattr(want, fl.name)
                assert type(a) is type(b) and np.array_equal(a, b), fl.name
            assert one.axes.dtype == np.int64 and one.forces.dtype == np.float64
            assert not np.shares_memory(one.axes, a_in) and not np.shares_memory(one.forces, f_in)
            assert one.axes.flags.c_contiguous and one.forces.flags.c_contiguous
    bad_axes = [[1, 2, 4], [-1, 2, 3], [1, 2], [1, 2, 3, 1], np.array([1, 2, 4])]
    bad_axes += [np.array([1, 2, 4], np.int8), np.array([1.5, 2, 3]), np.array([-1, 2, 3], np.int16)]
    for bad in bad_axes:
        with pytest.raises(sx.InputError, match="axes"):
            forward_statics(element, bad, f)
    bad_forces = [[-1.0, 0.0], [np.nan, 0.0], [np.inf, 0.0], [2e6, 0.0], [1.0], np.array([np.nan, 0.0]),
                  np.array([-1.0, 0.0], np.float32), np.array([2e6, 0.0]), np.array([True, False]),
                  np.array([1j, 0])]  # fmt: skip
    for bad in bad_forces:
        with pytest.raises(sx.InputError, match="forces"):
            forward_statics(element, ax, bad)


def test_the_single_case_rule(loaded, monkeypatch):
    assert _kernel.choose_single("auto", 3) == "compiled"  # loaded by the fixture
    assert _kernel.choose_single("numpy", 3) == "numpy"
    assert _kernel.choose_single("compiled", 3) == "compiled"
    assert _kernel.choose_single("auto", AUTO_PYTHON_ROWS + 1) == "numpy"  # as a batch of that size
    monkeypatch.setattr(_kernel, "_serial_ready", lambda: False)
    monkeypatch.setattr(_kernel, "_single_calls", 0)
    assert _kernel.choose_single("auto", 3) == "python"
    assert _kernel._single_calls == 1  # counted toward the load in a loop


def _run(code: str, env: dict[str, str] | None = None) -> list[str]:
    full = {**os.environ, **(env or {})}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=full)
    assert out.returncode == 0, out.stderr
    return out.stdout.split()


#: A fresh process: one call, then a loop of single calls, then the same case again.
_LOOP = f"""
import sys, threading, warnings
warnings.simplefilter("error")  # a compile warning would fail the run
import selaxis
from selaxis import _kernel
el = selaxis.Element.default()
first = selaxis.forward_statics(el, [1, 2, 3], [4.0, 0.0])
print('numba' in sys.modules)
for i in range({AUTO_LOAD_CALLS}):
    selaxis.forward_statics(el, [1, 2, 3], [1.0 + i / 100, 0.5])
for t in threading.enumerate():
    if t.name == "selaxis-load-kernel":
        t.join()
print(_kernel.choose_single("auto", 3))
again = selaxis.forward_statics(el, [1, 2, 3], [4.0, 0.0])
print(bool((first.theta == again.theta).all() and (first.tip == again.tip).all()))
print(bool(_kernel._jit is not None and _kernel._jit.run_flat_serial.stats.cache_misses))
"""


def test_a_loop_of_single_calls_loads_the_cached_kernel_in_the_background(loaded):
    # a one-off call does not import Numba; after the loop the cached kernel takes the calls
    # (loaded, not compiled), with the same answer as before
    assert _run(_LOOP) == ["False", "compiled", "True", "False"]


def test_without_a_cache_single_calls_stay_in_plain_python(tmp_path):
    # an empty cache directory: the background load finds nothing and compiles nothing
    out = _run(_LOOP, {"NUMBA_CACHE_DIR": str(tmp_path)})
    assert out[:3] == ["False", "python", "True"], out
    assert not list(tmp_path.rglob("*.nbi"))


def test_the_cli_forward_command_does_not_import_numba():
    cmd = [
        sys.executable,
        "-X",
        "importtime",
        "-m",
        "selaxis",
        "forward",
        "--axes",
        "1,0,3",
        "--forces",
        "4,0",
    ]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True)
    assert "theta" in out.stdout.lower() or out.stdout.strip(), out.stdout
    imported = {line.split("|")[-1].strip().split(".")[0] for line in out.stderr.splitlines() if "|" in line}
    assert "selaxis" in imported and "numba" not in imported


def _inverse_cases(element: sx.Element, rng: np.random.Generator):
    """Targets of every kind: co-contraction (both tendons: kinks where a diagonal stays flat),
    joints pulled onto their limits, a joint exactly flat, unreachable perturbations."""
    c, n = 48, element.n_segments
    axes = rng.integers(0, element.axis_table.shape[1], size=(c, n))
    forces = rng.uniform(0.0, 1.0, (c, 2)) * rng.choice([4.0, 15.0, 60.0], (c, 1))
    forces[: c // 3] = forces[: c // 3, :1]  # equal pulls: co-contraction
    theta = forward_statics(element, axes, forces, strict=False).theta
    theta[-8:-4, 0] = 0.0  # a joint exactly flat, the others as solved
    theta[-4:] += rng.normal(0.0, 0.4, (4, n))  # unreachable
    return axes, theta


def test_single_inverse_calls_are_the_batched_answer_for_every_kind_of_target(element):
    """Kinks, limits, co-contraction and unreachable targets: one call gives what the target gives
    inside a batch, whichever path (scalar, or the batched code for one) it takes."""
    from selaxis import _inverse, inverse_statics

    axes, theta = _inverse_cases(element, np.random.default_rng(5))
    batch = inverse_statics(element, axes, theta)
    assert batch.reachable.any() and not batch.reachable.all()
    assert (~batch.forces_unique & batch.reachable).any()  # some co-contraction
    scalar = [
        _inverse._lean_one(element, a.tolist(), t.tolist(), "wrap", 1e-6) is not None
        for a, t in zip(axes, theta, strict=True)
    ]
    assert any(scalar) and not all(scalar)  # both paths taken
    singles = [inverse_statics(element, a, t) for a, t in zip(axes, theta, strict=True)]
    for fl in dataclasses.fields(batch):
        got = np.array([getattr(one, fl.name) for one in singles])
        assert got.dtype == getattr(batch, fl.name).dtype, fl.name
        np.testing.assert_allclose(got, getattr(batch, fl.name), rtol=0, atol=1e-9, err_msg=fl.name)


def test_least_squares_is_the_pseudo_inverse_bit_for_bit():
    from selaxis._nnls import least_squares

    rng = np.random.default_rng(4)
    for shape in [(3, 2), (5, 3, 2), (4, 2, 3), (2, 1), (1, 3)]:
        P, b = rng.normal(size=shape), rng.normal(size=shape[:-1])
        assert np.array_equal(least_squares(P, b), (np.linalg.pinv(P) @ b[..., None])[..., 0])
    P = np.array([[1.0, 2.0], [2.0, 4.0], [0.0, 0.0]])  # rank one: the minimum-norm solution
    np.testing.assert_allclose(least_squares(P, np.array([1.0, 1.0, 1.0])), [0.12, 0.24], atol=1e-15)


# -- the default single call: its solve and its self-contact check in one compiled call --------


@pytest.fixture(scope="module")
def fused():
    """The compiled solve-and-check (selaxis._single_jit) compiled or loaded, once for the module."""
    from selaxis._kernel_jit import CompileWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CompileWarning)
        forward_statics(sx.Element.default(), [1, 2, 3], [4.0, 0.0], backend="compiled")
    from selaxis import _single_jit

    assert _single_jit.solve_checked.signatures
    return True


def test_the_solve_and_check_module_digest_names_the_compiled_code_it_links():
    """Numba's cache is keyed by the time stamp of a function's own file, not of the compiled
    functions it calls from other modules: a change of _kernel_jit.py or _contact_jit.py must
    come with a new DEPENDS_DIGEST in _single_jit.py (which invalidates its cache)."""
    import hashlib
    from pathlib import Path

    from selaxis import _contact_jit, _kernel_jit, _single_jit

    h = hashlib.sha256()
    for mod in (_kernel_jit, _contact_jit):
        h.update(Path(mod.__file__).read_bytes())
    digest = h.hexdigest()[:16]
    assert _single_jit.DEPENDS_DIGEST == digest, f"set DEPENDS_DIGEST = {digest!r} in _single_jit.py"


def _separate(element: sx.Element, convex: str, ax: np.ndarray, f: np.ndarray):
    """The row of the serial kernel alone and the verdict of the single compiled check alone
    (the two calls the fused one replaces): (row, touching or None)."""
    row = _kernel.solve_one(element, convex, ax, f, 1e-10, 200)
    return row, sx.contact.touching_apart(element, ax, row[: element.n_segments], "compiled")


def _fused_call(element: sx.Element, convex: str, ax: np.ndarray, f: np.ndarray):
    """The fused call's row, verdict and phi."""
    out = _kernel.solve_one(element, convex, ax, f, 1e-10, 200, "compiled")
    width = _kernel.out_width(element.n_segments)
    assert out.shape == (width + 1 + (element.n_segments - 1) * element.n_segments // 2,)
    return out[:width], out[width], out[width + 1 :]


def _assert_fused_is_separate(element: sx.Element, convex: str, axes, forces) -> dict[float, int]:
    """Case by case: the fused call's row is the serial kernel's, bit for bit, and its verdict
    that of the separate check (and of the NumPy check); the counts of each verdict."""
    counts = {sx.contact.APART: 0, sx.contact.TOUCHING: 0, sx.contact.INTERPENETRATING: 0}
    for ax, f in zip(axes, forces, strict=True):
        ax, f = np.array(ax, dtype=np.int64), np.array(f, dtype=np.float64)
        row, verdict, sep = _fused_call(element, convex, ax, f)
        want_row, want = _separate(element, convex, ax, f)
        assert np.array_equal(row, want_row), (ax, f)
        numpy_kind = sx.contact.touching_apart(element, ax, row[: element.n_segments], "numpy")
        assert (numpy_kind is None) == (want is None) and (want is None or np.array_equal(numpy_kind, want))
        if want is None:
            assert verdict == sx.contact.INTERPENETRATING
        elif want.any():
            assert verdict == sx.contact.TOUCHING
            np.testing.assert_array_equal(sx.contact.touching_matrix(element, sep[None])[0], want)
        else:
            assert verdict == sx.contact.APART
        counts[float(verdict)] += 1
    return counts


def _near_touching_forces(element: sx.Element, axes, forces, steps=(0.0, 1e-7, -1e-7, 3e-2, -3e-2)):
    """For each case whose equilibrium interpenetrates, its forces scaled to the onset of
    contact (bisection on the scale, 30 halvings, the NumPy exact separations) and by the
    relative ``steps`` about it: shapes just apart, touching and just interpenetrating."""
    limit = -sx.contact.CONTACT_TOL * element.length
    out_ax, out_f = [], []

    def inter(ax, f):
        th = forward_statics(element, ax, f, strict=False, self_contact=False).theta
        sep = sx.contact.pair_separations(element, ax[None], th[None], None, exact=True)
        return bool((sep < limit).any())

    for ax, f in zip(axes, forces, strict=True):
        if not inter(ax, f):
            continue
        lo, hi = 0.0, 1.0
        for _ in range(30):
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if inter(ax, mid * f) else (mid, hi)
        for s in steps:
            out_ax.append(ax)
            out_f.append(lo * (1.0 + s) * f)
    return np.array(out_ax), np.array(out_f)


@pytest.fixture(scope="module")
def default_cases(fused):
    """The default element's random cases (seed 3) and the cases at their onset of contact, made
    once for the three convex-side models of the test below: the onset is found on the default
    model whatever the model tested, so it is the same for the three, and the tests only read
    them (read-only arrays); ``fused`` first, as where each test made its own."""
    element = sx.Element.default()
    rng = np.random.default_rng(3)
    axes = rng.integers(0, element.n_candidates + 1, size=(60, element.n_segments))
    forces = rng.uniform(0.0, 12.0, (60, 2)) * (rng.random((60, 2)) < 0.7)
    near_ax, near_f = _near_touching_forces(element, axes[:30], forces[:30])
    for a in (axes, forces, near_ax, near_f):
        a.setflags(write=False)
    return axes, forces, near_ax, near_f


@pytest.mark.parametrize("convex", CONVEX_MODELS)
def test_the_fused_solve_and_check_is_the_two_calls(default_cases, element, convex):
    """The default element: random cases (a fifth interpenetrate) and cases at the onset of
    contact (touching, just apart, just interpenetrating): the same bits and the same verdict
    as the serial kernel and the compiled check called one after the other."""
    axes, forces, near_ax, near_f = default_cases
    counts = _assert_fused_is_separate(element, convex, axes, forces)
    assert counts[sx.contact.APART] >= 10 and counts[sx.contact.INTERPENETRATING] >= 5
    counts = _assert_fused_is_separate(element, convex, near_ax, near_f)
    assert min(counts.values()) >= 2, counts  # every verdict met


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_elements(), st.integers(0, 2**31), st.sampled_from(CONVEX_MODELS))
def test_the_fused_solve_and_check_on_random_elements(fused, element, seed, convex):
    if element.n_segments > AUTO_PYTHON_ROWS:
        return  # (single calls of longer elements take the batched path)
    axes, forces = _random_cases(element, np.random.default_rng(seed), 12)
    _assert_fused_is_separate(element, convex, axes, forces)
    near_ax, near_f = _near_touching_forces(element, axes[:4], forces[:4], (0.0, 3e-2, -3e-2))
    _assert_fused_is_separate(element, convex, near_ax, near_f)


def test_a_default_single_call_is_the_same_result_with_or_without_the_fused_call(fused, element, monkeypatch):
    """Through the public call, field by field and bit for bit: the fused call (loaded) and the
    two calls (the fused one unavailable: not loaded yet under "auto"), contact solved or not."""
    rng = np.random.default_rng(11)
    axes = rng.integers(0, element.n_candidates + 1, size=(40, element.n_segments))
    forces = rng.uniform(0.0, 12.0, (40, 2)) * (rng.random((40, 2)) < 0.7)
    near_ax, near_f = _near_touching_forces(element, axes[:10], forces[:10])
    calls = []
    real = _kernel._checked_kernel
    monkeypatch.setattr(_kernel, "_checked_kernel", lambda b: calls.append(b) or real(b))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sx.forward_statics(element, axes, forces, strict=False)  # (loads the compiled check)
    for ax, f in zip(np.concatenate([axes, near_ax]), np.concatenate([forces, near_f]), strict=True):
        calls.clear()
        one = forward_statics(element, ax, f, strict=False)
        assert calls == ["auto"]  # (the check compiled and loaded: the fused call was asked for)
        with monkeypatch.context() as mp:
            mp.setattr(_kernel, "_checked_kernel", lambda b: None)
            two = forward_statics(element, ax, f, strict=False)
        for fl in dataclasses.fields(one):
            a, b = getattr(one, fl.name), getattr(two, fl.name)
            assert type(a) is type(b), fl.name
            if a is not None and not isinstance(a, str):
                assert a.dtype == b.dtype and a.shape == b.shape, fl.name
            assert np.array_equal(a, b) if a is not None else b is None, fl.name


def test_a_non_finite_row_of_the_fused_call_raises(fused, element, monkeypatch):
    """A value of the fused call's row not finite (only absurd inputs give one; here set by
    hand, with the NaN verdict the kernel then writes): the single call raises, as on the two
    calls' path."""
    real = _kernel._checked_kernel("compiled")
    width = _kernel.out_width(element.n_segments)

    def broken(*args):
        real(*args)
        args[-1][[4, width]] = np.inf, np.nan

    monkeypatch.setattr(_kernel, "_checked_kernel", lambda b: broken)
    with pytest.raises(sx.ConvergenceError, match="non-finite"):
        forward_statics(element, [1, 2, 3], [4.0, 0.0], backend="compiled", strict=False)


_FUSED_LOOP = """
import threading, warnings
warnings.simplefilter("error")  # a compile warning would fail the run
import numpy as np
import selaxis
from selaxis import _kernel, _single_jit
el = selaxis.Element.default()
rng = np.random.default_rng(0)
axes = rng.integers(0, 4, (100, 3))
selaxis.forward_statics(el, axes, np.full((100, 2), 2.0), backend="compiled")  # the check, loaded
selaxis.forward_statics(el, [1, 2, 3], [4.0, 0.0], backend="compiled", self_contact=False)  # the kernel
first = selaxis.forward_statics(el, [1, 2, 3], [4.0, 0.0])  # (the fused call not loaded: two calls)
for t in threading.enumerate():
    if t.name == "selaxis-load-check":
        t.join()
again = selaxis.forward_statics(el, [1, 2, 3], [4.0, 0.0])
print(_kernel._checked is not None, bool(_single_jit.solve_checked.stats.cache_misses))
print(all(np.array_equal(getattr(first, k), getattr(again, k)) for k in ("theta", "tip", "touching")))
"""


def test_under_auto_the_fused_call_loads_from_its_cache_in_the_background(fused):
    """Under "auto" a loop of default single calls with both compiled pieces loaded takes the two
    calls until the fused one has loaded from the disk cache (in a background thread, never
    compiled: no compile warning), then the fused one, with the same answer."""
    assert _run(_FUSED_LOOP) == ["True", "False", "True"]


_LOOP_WITHOUT_A_BATCH = """
import threading, warnings
warnings.simplefilter("error")  # a compile warning would fail the run
import numpy as np
import selaxis
from selaxis import _kernel, contact, statics
el = selaxis.Element.default()
selaxis.forward_statics(el, [1, 2, 3], [4.0, 0.0], backend="compiled", self_contact=False)  # the kernel
checks = []
real = statics.touching_apart
statics.touching_apart = lambda *a: checks.append(1) or real(*a)
first = selaxis.forward_statics(el, [1, 2, 3], [4.0, 0.0])  # (the fused call not loaded yet)
for t in threading.enumerate():
    if t.name == "selaxis-load-check":
        t.join()
n_first = len(checks)
again = [selaxis.forward_statics(el, [1, 2, 3], [4.0, 0.0]) for _ in range(3)]
print(contact._check_warm(), _kernel._checked is not None, n_first, len(checks))
print(all(np.array_equal(getattr(first, k), getattr(a, k))
          for a in again for k in ("theta", "tip", "touching")))
"""


def test_a_loop_of_single_calls_alone_gets_the_fused_call(fused):
    """A process that only makes single calls (a controller's loop: no batch ever loads the
    compiled check by itself) still gets the fused solve-and-check once its kernel is loaded:
    the first call checks the shape on its own (the NumPy check) and starts the fused call's load
    from the disk cache, the later ones are solved and checked in that one call (no separate
    check any more), with the same answer."""
    assert _run(_LOOP_WITHOUT_A_BATCH) == ["False", "True", "1", "1", "True"]


def test_the_kernel_inside_the_loaded_solve_and_check_counts_as_loaded(fused):
    """The solve-and-check loaded from its cache links the serial kernel's code while the
    kernel's own dispatcher stays empty: under "auto" single cases then take the compiled path
    (the default's fused call, and the paper's model on the kernel, loaded from its cache, which
    the fused call's compile wrote: no compile warning), with the plain-Python bits."""
    code = """
import warnings
warnings.simplefilter("error")  # a compile warning would fail the run
import numpy as np
import selaxis
from selaxis import _kernel, _kernel_jit, _single_jit
el = selaxis.Element.default()
one = selaxis.forward_statics(el, [1, 2, 3], [4.0, 0.0], backend="compiled")
print(bool(_single_jit.solve_checked.signatures), bool(_kernel_jit.run_flat_serial.signatures))
print(_kernel.choose_single("auto", 3))
paper = selaxis.forward_statics(el, [1, 2, 3], [4.0, 0.0], self_contact=False)
print(bool(_kernel_jit.run_flat_serial.stats.cache_misses))
print(np.array_equal(paper.theta, one.theta) and np.array_equal(paper.tip, one.tip))
"""
    assert _run(code) == ["True", "False", "compiled", "False", "True"]


def test_a_compiled_entry_point_is_kept_only_for_the_plain_signature():
    """``_kernel.entry`` skips Numba's dispatcher only where the one compiled signature is the
    plain one its callers pass (C-contiguous int64/float64 arrays): compiled first for int32 or
    a strided array, the dispatcher stays, which unboxes each call's own
    types (an entry point for int32 would read int64 axes wrongly)."""
    import numba

    def twice(a, out):
        for i in range(a.shape[0]):
            out[i] = 2 * a[i]

    plain = np.arange(3, dtype=np.int64)
    for first in (plain.astype(np.int32), np.arange(6, dtype=np.int64)[::2]):
        fn = numba.njit(twice)
        fn(first, np.empty(3))
        assert _kernel.entry(fn) is fn
        out = np.empty(3)
        _kernel.entry(fn)(plain, out)
        assert out.tolist() == [0.0, 2.0, 4.0]
    fn = numba.njit(twice)
    fn(plain, np.empty(3))
    point = _kernel.entry(fn)
    assert point is not fn
    out = np.empty(3)
    point(np.array([1, 2, 5], dtype=np.int64), out)
    assert out.tolist() == [2.0, 4.0, 10.0]


def test_the_fused_calls_own_verdict_codes_are_contacts():
    """The solve-and-check compiles its own copy of the verdict codes (Numba's cache of its file
    would keep old values of another module's): the copy is contact's."""
    from selaxis import _single_jit, contact

    for name in ("APART", "TOUCHING", "INTERPENETRATING", "UNCHECKED"):
        assert getattr(_single_jit, name) == getattr(contact, name), name
    from selaxis import _contact_loop_jit, _contact_points

    # (the same for the range within which the compiled loop's separations are exact)
    assert _contact_loop_jit._RANGE == _contact_points._RANGE
    from selaxis import statics

    assert (_single_jit.SOLVED, _single_jit.REFUSED) == (statics._SOLVED, statics._REFUSED)
    assert len({_single_jit.APART, _single_jit.TOUCHING, _single_jit.INTERPENETRATING, _single_jit.UNCHECKED,
                _single_jit.SOLVED, _single_jit.REFUSED}) == 6  # fmt: skip


def test_the_fused_call_refuses_exactly_the_values_the_plain_checks_refuse(fused):
    """1-D int64 axes and float64 forces go to the compiled solve-and-check unchecked: it refuses
    (verdict REFUSED, nothing solved) exactly the cases whose values ``_one_case`` refuses (axes
    outside 0 to the segment's candidates, forces negative, above the limit or not finite; the
    bounds themselves and -0.0 taken), and a refused case raises the full checks' InputError."""
    from selaxis import _single_jit, statics
    from selaxis._arrays import FORCE_LIMIT_N

    el = sx.Element.uniform(4)
    el = dataclasses.replace(el, candidates=el.candidates[:2] + (el.candidates[2][:1],) + el.candidates[3:])
    high = el.n_candidates.tolist()
    rng = np.random.default_rng(2)
    specials = [0.0, -0.0, 3.0, FORCE_LIMIT_N, np.nextafter(FORCE_LIMIT_N, np.inf), -1e-300, np.nan, np.inf]
    refused = taken = 0
    for _ in range(300):
        axes = rng.integers(0, np.array(high) + 1)
        if rng.random() < 0.2:
            i = rng.integers(el.n_segments)
            axes[i] = rng.choice([-1, high[i] + 1])
        m = el.n_tendons
        forces = rng.choice(specials, m) if rng.random() < 0.5 else rng.uniform(0, 30, m)
        for check in ("auto", None):
            row = _kernel.solve_fused(el, "wrap", axes.copy(), forces.copy(), 1e-10, 200, check)
            verdict = row[_kernel.out_width(el.n_segments)]
            plain = statics._one_case(el, axes, forces)
            assert (verdict == _single_jit.REFUSED) == (plain is None), (axes, forces)
        if plain is None:
            refused += 1
            with pytest.raises(sx.InputError, match="axes|forces"):
                forward_statics(el, axes, forces)
        else:
            taken += 1
            assert verdict == _single_jit.SOLVED
            one = forward_statics(el, axes, forces, strict=False, self_contact=False)
            ref = forward_statics(el, axes.tolist(), forces.tolist(), strict=False, self_contact=False)
            for fl in dataclasses.fields(one):
                a, b = getattr(one, fl.name), getattr(ref, fl.name)
                assert type(a) is type(b) and np.array_equal(a, b), fl.name
    assert refused >= 50 and taken >= 50
