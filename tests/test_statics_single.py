"""The default single calls (self-contact on) take a lean path: the fused row code, one check of
the shape (compiled where it is loaded, NumPy otherwise), the contact solve only for a shape that
interpenetrates; the inverse checks its target once and does not solve its replay again. Each
must give the bits the batched machinery gives for the same case."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import selaxis as sx
from conftest import random_elements
from selaxis import contact
from selaxis._kernel import compiled_available

pytestmark = pytest.mark.skipif(not compiled_available(), reason="numba is not importable")


def _quiet(fn, *args, **kwargs):
    """``fn(*args, **kwargs)`` without the compile notices (a fresh clone compiles once)."""
    from selaxis._kernel_jit import CompileWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CompileWarning)
        return fn(*args, **kwargs)


def _cases(element: sx.Element, m: int, seed: int):
    """Axes and forces up to 12 N on one or both tendons: a fifth or so interpenetrate."""
    rng = np.random.default_rng(seed)
    axes = rng.integers(0, element.n_candidates + 1, size=(m, element.n_segments))
    forces = rng.uniform(0.0, 12.0, (m, element.n_tendons)) * (rng.random((m, element.n_tendons)) < 0.7)
    return axes, forces


def _assert_same_bits(one, batch, i: int | None) -> None:
    """Every field of the result ``one`` equals case i of ``batch`` (or ``batch`` itself), bits
    and dtype, None where None."""
    for fl in dataclasses.fields(one):
        a, b = getattr(one, fl.name), getattr(batch, fl.name)
        if isinstance(a, str) or a is None:
            assert a == b, fl.name
            continue
        b = b if i is None else b[i]
        a, b = np.asarray(a), np.asarray(b)
        assert a.dtype == b.dtype and a.shape == b.shape, fl.name
        assert np.array_equal(a, b), (fl.name, i)


@pytest.mark.parametrize("self_contact", [True, False])
def test_single_forward_calls_give_the_batch_bits(element, self_contact, monkeypatch):
    """One call per case (plain Python or the compiled serial kernel, the check compiled or
    NumPy) against the compiled batch, which checks all cases at once; and against the batch
    machinery run on one case. A case that interpenetrates goes to the contact solve from the
    fused path's equilibrium (not solved again), alone or in a batch: bit for bit against the
    batch of one, and against the compiled batch to the solve's tolerance with its flags (the
    NumPy backend's too: it starts from the row code's bits)."""
    axes, forces = _cases(element, 90, 3)
    batch = _quiet(
        sx.forward_statics, element, axes, forces, strict=False, self_contact=self_contact, backend="compiled"
    )
    if self_contact:
        touching = batch.self_contact
        assert 5 <= touching.sum() <= 60  # both kinds of case
        ref = sx.forward_statics(element, axes, forces, strict=False, backend="numpy")
        for name in ("converged", "stable", "touching"):
            np.testing.assert_array_equal(getattr(batch, name), getattr(ref, name), err_msg=name)
        np.testing.assert_allclose(batch.theta, ref.theta, rtol=0, atol=1e-9)
        assert (
            batch.converged[touching].mean() > 0.9
            and (batch.residual[touching & batch.converged] < 1e-3).all()
        )
    for warm in (True, False):  # the check compiled (loaded by the batch) or NumPy's
        if not warm:
            monkeypatch.setattr(contact, "_check_warm", lambda: False)
        for i in range(len(axes)):
            if not warm and self_contact and not touching[i] and i % 3:
                continue  # NumPy's check on a third of the free cases (the contact ones all)
            one = sx.forward_statics(element, axes[i], forces[i], strict=False, self_contact=self_contact)
            solved_with_contact = self_contact and touching[i]
            if solved_with_contact:
                np.testing.assert_allclose(one.theta, batch.theta[i], rtol=0, atol=1e-7)
                np.testing.assert_array_equal(one.touching, batch.touching[i])
                assert (one.converged, one.stable) == (batch.converged[i], batch.stable[i])
            else:
                _assert_same_bits(one, batch, i)
            if i % 5 == 0 or solved_with_contact:
                of_one = sx.forward_statics(
                    element, axes[i][None], forces[i][None], strict=False, self_contact=self_contact
                )
                _assert_same_bits(one, of_one, 0)


def test_touching_pairs_are_those_of_the_exact_separation():
    """Which pairs touch does not depend on the check's kind: wherever either gives |phi| within
    the touching tolerance it is the separating-axis value, so ``touching`` is what the exact
    separation says. Shapes of the paper's model, where a bound of the compiled check (from the
    flat strip and the bounding spheres, returned where above 0) came within the tolerance for
    pairs a millimetre apart, and contact-limited shapes, whose pairs touch."""
    from selaxis import _contact_jit

    el = sx.Element.default()
    rng = np.random.default_rng(5)  # benchmarks/statics.py's cases, seed 5
    n = 20_000
    axes = rng.integers(0, el.n_candidates + 1, size=(n, el.n_segments))
    forces = np.zeros((n, el.n_tendons))
    forces[np.arange(n), rng.integers(0, el.n_tendons, n)] = rng.uniform(0.0, 6.0, n)
    rows = np.r_[2608, 2616, 3363, 5601, 14488, 15223, 16194, 17283, 17788, 18645, 0:200]
    paper = _quiet(sx.forward_statics, el, axes[rows], forces[rows], backend="compiled", self_contact=False)
    ax2, f2 = _cases(el, 60, 3)
    limited = _quiet(sx.forward_statics, el, ax2, f2, strict=False)
    ax = np.concatenate([axes[rows], ax2])
    theta = np.concatenate([paper.theta, limited.theta])
    tol = contact.touching_tol(el)
    exact = contact.pair_separations(el, ax, theta, None, exact=True, kind="numpy")
    want = np.abs(exact) <= tol
    assert want.any() and not want.all()
    # the bounds alone (no separating-axis test above 0 mm) call far pairs touching here
    bound = _contact_jit.check(ax, theta, None, contact._check_tables(el), 0.0, 1e-3, np.inf, False)[0]
    assert ((np.abs(bound) <= tol) & (exact > 100 * tol)).sum() >= 5
    for kind in ("compiled", "numpy"):
        sep = _quiet(contact.pair_separations, el, ax, theta, None, kind=kind)
        np.testing.assert_array_equal(np.abs(sep) <= tol, want, err_msg=kind)
        np.testing.assert_array_equal(
            sep < -contact.CONTACT_TOL * el.length, exact < -contact.CONTACT_TOL * el.length
        )


def _inverse_targets(element: sx.Element):
    """Reachable targets (equilibria of the paper's model), some of which interpenetrate, and a
    few unreachable ones (pushed off)."""
    axes, forces = _cases(element, 60, 11)
    theta = _quiet(sx.forward_statics, element, axes, forces, strict=False, self_contact=False).theta.copy()
    theta[-3:] += np.random.default_rng(2).normal(0.0, 0.4, (3, element.n_segments))
    return axes, theta


def test_single_inverse_calls_check_the_target_as_the_batched_path(element):
    """The default single inverse (self-contact): the paper model's answer, the target checked
    once, and for one that interpenetrates but is held, the contact-limited shape of its forces
    from the replay already solved: every field the bits of the paper's answer with the batched
    hand-off (forward statics with contact of those forces, a batch of one)."""
    axes, theta = _inverse_targets(element)
    checked = sx.inverse_statics(element, axes, theta)  # the batched path, every target at once
    inter = checked.interpenetrating
    assert (inter & checked.forces_unique).sum() == 0
    held = inter & _quiet(sx.inverse_statics, element, axes, theta, self_contact=False).reachable
    assert held.sum() >= 3 and (~inter).sum() >= 10
    for i in range(len(axes)):
        one = sx.inverse_statics(element, axes[i], theta[i])
        paper = sx.inverse_statics(element, axes[i], theta[i], self_contact=False)
        assert one.interpenetrating == inter[i]
        if not inter[i]:
            _assert_same_bits(one, dataclasses.replace(paper, interpenetrating=np.bool_(False)), None)
            continue
        if held[i]:  # the batched hand-off: forward statics with contact, the same forces
            eq = sx.forward_statics(element, axes[i][None], paper.forces_nonneg[None], strict=False)
            assert eq.self_contact[0]
            near_t, near_f = eq.theta[0], paper.forces_nonneg
        else:
            near_t, near_f = paper.theta_nearest, paper.forces_nearest
        want = dataclasses.replace(
            paper,
            reachable=np.bool_(False),
            forces_unique=np.bool_(False),
            from_reference=np.bool_(False),
            theta_nearest=near_t,
            forces_nearest=near_f,
            distance=np.linalg.norm(near_t - paper.theta, axis=-1),
            interpenetrating=np.bool_(True),
        )
        _assert_same_bits(one, want, None)
        # and, to round-off, the target's answer inside the batch
        np.testing.assert_allclose(one.theta_nearest, checked.theta_nearest[i], rtol=0, atol=1e-9)


def test_a_long_element_is_refused_before_any_inverse_work():
    el = sx.Element.uniform(contact.MAX_CONTACT_SEGMENTS + 1)
    with pytest.raises(sx.InputError, match="self_contact"):
        sx.inverse_statics(el, np.zeros(el.n_segments, dtype=int), "not angles")


def test_the_verdict_kind_takes_the_loaded_check_only_under_auto(monkeypatch):
    """A few cases take the compiled check only where it is already loaded and the backend is
    "auto"; an explicit backend is obeyed, and from 64 cases "auto" compiles as check_kind."""
    monkeypatch.delenv("SELAXIS_BACKEND", raising=False)
    for warm in (False, True):
        monkeypatch.setattr(contact, "_check_warm", lambda warm=warm: warm)
        assert contact.verdict_kind(None, 1) == ("compiled" if warm else "numpy")
        assert contact.verdict_kind("auto", 63) == ("compiled" if warm else "numpy")
        assert contact.verdict_kind("numpy", 1) == "numpy"
        assert contact.verdict_kind("numpy", 10_000) == "numpy"
        assert contact.verdict_kind("compiled", 1) == "compiled"
        assert contact.verdict_kind(None, contact.AUTO_COMPILED_CASES) == "compiled"
        monkeypatch.setenv("SELAXIS_BACKEND", "numpy")
        assert contact.verdict_kind(None, 1) == "numpy"
        monkeypatch.delenv("SELAXIS_BACKEND")


def test_a_single_case_of_other_input_types_is_checked_before_the_hand_off(element):
    """One case whose inputs the plain path does not take (an object array of forces) goes
    through the fused batch code; it too is checked before the contact solve takes it unchecked:
    the plain call's bits whether or not it meets contact."""
    axes, forces = _cases(element, 40, 3)
    touching = sx.forward_statics(element, axes, forces, strict=False).self_contact
    assert touching.any() and not touching.all()
    for i in range(len(axes)):
        plain = sx.forward_statics(element, axes[i], forces[i], strict=False)
        other = sx.forward_statics(element, axes[i], np.array(forces[i], dtype=object), strict=False)
        _assert_same_bits(other, plain, None)


def _near_touching(element: sx.Element):
    """Contact-limited equilibria (bodies touching: |phi| within the touching tolerance) and the
    same shapes turned by relative steps of 1e-9 to 1e-3 either way: pairs just inside, on and
    just outside the tolerance, and some interpenetrating."""
    axes, forces = _cases(element, 60, 3)
    eq = _quiet(sx.forward_statics, element, axes, forces, strict=False)
    held = eq.self_contact
    ax, th = axes[held], eq.theta[held]
    steps = np.array([0.0, 1e-9, -1e-9, 1e-6, -1e-6, 1e-4, -1e-4, 1e-3, -1e-3])
    return np.repeat(ax, len(steps), axis=0), (th[:, None, :] * (1.0 + steps[:, None])).reshape(
        -1, th.shape[-1]
    )


def _touching_reference(element: sx.Element, ax, th):
    """The NumPy separating-axis test, exact phi of every pair: which bodies touch (|phi| within
    the touching tolerance), None where a pair interpenetrates."""
    exact = contact.pair_separations(element, ax[None], th[None], None, exact=True, kind="numpy")
    if (exact < -contact.CONTACT_TOL * element.length).any():
        return None
    return contact.touching_matrix(element, exact)[0]


def _assert_single_check(element: sx.Element, axes, theta) -> tuple[int, int]:
    """The single compiled check (touching_apart, compiled) against the NumPy reference, case by
    case; the counts of cases that interpenetrate and that touch."""
    inter = touch = 0
    for ax, th in zip(axes, theta, strict=True):
        want = _touching_reference(element, ax, th)
        got = _quiet(contact.touching_apart, element, ax, th, "compiled")
        numpy_kind = contact.touching_apart(element, ax, th, "numpy")
        for t in (got, numpy_kind):
            assert (t is None) == (want is None)
            if want is not None:
                assert t.dtype == bool and t.shape == want.shape
                np.testing.assert_array_equal(t, want)
        inter += want is None
        touch += want is not None and bool(want.any())
    return inter, touch


def test_the_single_compiled_check_names_the_separating_axis_pairs(element):
    """One case checked by the compiled kernel with the operands kept with the element gives the
    verdict and the touching pairs of the NumPy separating-axis test's exact phi: on shapes at,
    just inside and just outside contact, on random shapes that pass through themselves, and on
    inputs the check copies (a read-only view, another dtype)."""
    axes, theta = _near_touching(element)
    inter, touch = _assert_single_check(element, axes, theta)
    assert inter >= 5 and touch >= 5 and len(axes) - inter - touch >= 5  # every kind of answer
    ax_r, f_r = _cases(element, 60, 11)  # the paper's model: 12 of them pass through themselves
    th_r = _quiet(sx.forward_statics, element, ax_r, f_r, strict=False, self_contact=False).theta
    inter, _ = _assert_single_check(element, ax_r, th_r)
    assert 5 <= inter <= 55
    ro = theta[0].copy()
    ro.setflags(write=False)
    for ax, th in ((axes[0].astype(np.int32), theta[0]), (axes[0], ro), (axes[0], theta[0][::1])):
        got = contact.touching_apart(element, ax, th, "compiled")
        want = _touching_reference(element, axes[0], theta[0])
        assert (got is None) == (want is None) and (want is None or np.array_equal(got, want))


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_elements(), st.integers(0, 2**31))
def test_the_single_compiled_check_on_random_elements(el, seed):
    rng = np.random.default_rng(seed)
    axes = rng.integers(0, el.n_candidates + 1, size=(12, el.n_segments))
    theta = rng.uniform(-2.0, 2.0, (12, el.n_segments))
    _assert_single_check(el, axes, theta)


def test_the_backend_is_read_at_every_single_call(element, monkeypatch):
    """$SELAXIS_BACKEND changed between two calls is obeyed by the next: the compiled kernel and
    check under "auto" (loaded), neither under "numpy", the compiled check under "compiled"
    where "auto" would take NumPy's; the same answer each time."""
    from selaxis import _kernel

    _quiet(sx.forward_statics, element, [1, 2, 3], [4.0, 0.0], backend="compiled")  # loads both
    _quiet(contact.touching_apart, element, np.array([1, 2, 3]), np.zeros(3), "compiled")
    calls: list[str] = []
    solve_one, one_check = _kernel.solve_one, contact._one_check
    monkeypatch.setattr(_kernel, "solve_one", lambda *a: calls.append("kernel") or solve_one(*a))
    monkeypatch.setattr(contact, "_one_check", lambda el: calls.append("check") or one_check(el))
    monkeypatch.delenv("SELAXIS_BACKEND", raising=False)
    ax, f = [1, 2, 3], [4.0, 0.0]
    auto = sx.forward_statics(element, ax, f)
    assert calls == ["kernel", "check"]
    monkeypatch.setenv("SELAXIS_BACKEND", "numpy")
    numpy_run = sx.forward_statics(element, ax, f)
    assert calls == ["kernel", "check"]  # neither ran
    np.testing.assert_allclose(numpy_run.theta, auto.theta, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(numpy_run.touching, auto.touching)
    monkeypatch.setenv("SELAXIS_BACKEND", "compiled")
    monkeypatch.setattr(contact, "_check_warm", lambda: False)  # "auto" would check with NumPy now
    compiled = sx.forward_statics(element, ax, f)
    assert calls == ["kernel", "check"] * 2
    _assert_same_bits(compiled, auto, None)
    monkeypatch.setenv("SELAXIS_BACKEND", "fast")
    with pytest.raises(sx.InputError, match="SELAXIS_BACKEND"):
        sx.forward_statics(element, ax, f)


def test_a_single_result_is_a_whole_frozen_equilibrium(element):
    """The single path builds its Equilibrium without the dataclass's __init__: every field is
    there, it stays frozen, and the dataclass's own machinery (replace, equality of fields)
    sees the same result."""
    # (the single path skips __init__, so a __post_init__ added later would never run there)
    assert not hasattr(sx.Equilibrium, "__post_init__")
    one = sx.forward_statics(element, [1, 2, 3], [4.0, 0.0])
    assert set(vars(one)) == {fl.name for fl in dataclasses.fields(sx.Equilibrium)}
    with pytest.raises(dataclasses.FrozenInstanceError):
        one.theta = np.zeros(3)  # type: ignore[misc]
    _assert_same_bits(dataclasses.replace(one), one, None)
    _assert_same_bits(one, sx.forward_statics(element, [[1, 2, 3]], [[4.0, 0.0]]), 0)


def test_a_single_output_row_is_tested_for_non_finite_values(element, monkeypatch):
    """The single path tests the kernel's row by its sum: a NaN or an inf anywhere raises, finite
    values whose sum overflows do not."""
    from selaxis import _kernel

    _quiet(sx.forward_statics, element, [1, 2, 3], [4.0, 0.0], backend="compiled")
    good = _kernel.solve_one(element, "wrap", np.array([1, 2, 3]), np.array([4.0, 0.0]), 1e-10, 200)
    n = element.n_segments
    for where, value, raises in ((0, np.nan, True), (7 * n + 4, np.inf, True), (7 * n + 4, 1e308, False)):
        row = good.copy()
        row[where] = value
        if not raises:
            row[7 * n + 2] = 1e308  # (residual and energy: a sum beyond float64)
        monkeypatch.setattr(_kernel, "solve_one", lambda *a, row=row: row.copy())
        call = lambda: sx.forward_statics(element, [1, 2, 3], [4.0, 0.0], backend="compiled", strict=False)  # noqa: E731
        if raises:
            with pytest.raises(sx.ConvergenceError, match="non-finite"):
                call()
        else:
            assert call().energy == 1e308


def test_the_single_check_keeps_its_tables_off_the_element():
    """The single compiled check keeps its operands beside the element, not in it: an element's
    pickle (what a worker process is sent) does not carry the check's tables, whose flat-strip
    gaps alone grow with the (N - 1) N / 2 pairs."""
    import pickle

    el = sx.Element.uniform(30)
    _quiet(sx.forward_statics, el, np.ones(30, dtype=int), [2.0, 0.0], backend="compiled")
    one = contact._one_check(el)
    assert contact._last_tables[0] is el and contact._last_tables[2] is one
    assert len(pickle.dumps(el)) < contact._check_tables(el).flat_gap.nbytes


def test_contact_cases_finish_by_numpy_under_the_numpy_backend_and_compiled_otherwise(element, monkeypatch):
    """A contact-limited case's energy and tip: under the default the compiled finish
    (selaxis._finish_jit: inside the single case's one compiled call, _contact_loop_jit.single,
    and once per batch for the cases solved with contact), the same bits alone and in a batch,
    and within 1e-12 of NumPy's expressions (the joint diagnosis' energy, the kinematic chain);
    under backend "numpy" those expressions, bit for bit, alone and in a batch, the compiled
    finish never called."""
    from selaxis import _contact_loop_jit, _finish_jit
    from selaxis._joint import diagnose
    from selaxis.kinematics import _chain
    from selaxis.statics import _problem

    calls = []
    finish = _finish_jit.finish

    def counted(*args, **kwargs):
        calls.append(args[1].shape[0])
        return finish(*args, **kwargs)

    monkeypatch.setattr(_finish_jit, "finish", counted)
    singles = []
    single = _contact_loop_jit.single
    monkeypatch.setattr(_contact_loop_jit, "single", lambda *args: singles.append(1) or single(*args))
    axes, forces = _cases(element, 60, 5)
    batch = _quiet(sx.forward_statics, element, axes, forces, strict=False, backend="compiled")
    idx = np.flatnonzero(batch.self_contact)[:8]
    assert idx.size == 8
    resolved = []  # the cases whose paper-model shape interpenetrates (re-solved with contact)
    for backend in (None, "numpy"):
        calls.clear()
        both = sx.forward_statics(element, axes[idx], forces[idx], strict=False, backend=backend)
        if backend is None:
            assert len(calls) == 1 and calls[0] >= 4
            in_batch = calls[0]
        else:
            assert calls == []
        for j, i in enumerate(idx):
            calls.clear()
            singles.clear()
            one = sx.forward_statics(element, axes[i], forces[i], strict=False, backend=backend)
            if backend is None:
                # (a case the paper model leaves only touching: neither; one re-solved with
                # contact: the single case's one compiled call, the batched finish never)
                assert (calls, singles) in (([], []), ([], [1]))
                if singles:
                    resolved.append(j)
            else:
                assert calls == [] and singles == []
            if j not in resolved:  # (a shape that only touches: the paper model's, not at issue)
                continue
            _assert_same_bits(one, both, j)
            prob = _problem(element, axes[i], forces[i], None, "wrap").joints
            energy = diagnose(prob, one.theta, 1e-10).energy.sum(-1)
            tip = _chain(element, axes[i], one.theta, None, keep_bodies=False)[1]
            if backend == "numpy":
                assert np.array_equal(one.energy, energy) and np.array_equal(one.tip, tip)
            else:
                assert abs(one.energy - energy) <= 1e-12 * abs(energy)
                np.testing.assert_allclose(one.tip, tip, rtol=0, atol=1e-12 * element.length)
        if backend is None:
            assert len(resolved) == in_batch
    assert len(_finish_jit._finish.signatures) == 1  # one compile serves both paths
