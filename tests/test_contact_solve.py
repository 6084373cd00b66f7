"""The compiled SQP loop of the contact-limited solve (selaxis._contact_loop_jit) against the NumPy
loop it repeats: random elements, every convex-side span model, relaxed springs away from the
reference, frozen references, and the iterations it hands back to NumPy."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import selaxis as sx
from conftest import fuzz_element
from test_contact import (
    _both_kinds,
    _captured_contact_solve,
    _captured_default_cases,
    _contact_batch,
    _kinked_contact_case,
)

pytest.importorskip("numba")

#: Shapes of the two loops agree to this (rad): both stop on a step below tol = 1e-10 or a KKT
#: residual of round-off, and their eigen-decompositions come from different LAPACK calls.
SAME_SHAPE = 1e-7


def _solve_both(args, solution):
    """The contact solve of captured cases by the compiled kind (the compiled loop) and by NumPy,
    and the compiled loop's statuses from the onset. ``solution`` is what the captured call
    returned (:func:`test_contact._captured_contact_solve`): where that call was of one of the two
    kinds (forward statics on "numpy" takes the compiled solve once its pieces are loaded), it is
    that kind's solve of these very arguments, not made again."""
    import selaxis._contact_solver as S

    el, ax, theta0, lo, hi, fz, prob, grav, _, tol = args
    a, b = _both_kinds(args, solution)
    start = S._onset(el, ax, theta0, fz, "compiled")[:, None] * theta0
    status = S._compiled_loop(el, ax, start, lo, hi, fz, prob, tol, 60)[5]
    return a, b, status


def _assert_same(args, a, b, status):
    """The compiled kind's solve ``a`` against the NumPy one ``b``: the same flags on at least
    90 % of the cases, the same shape (or its mirror image) where both converge, and a shape
    converged in only one of the two checked independently (a constrained minimum by the KKT
    test over every piece, nothing interpenetrating). The two loops' derivatives differ by
    round-off amplified by the central differences (1e-10 relative), so a hard case's path can
    part from the reference's."""
    import selaxis._contact_solver as S
    from selaxis import _contact_loop_jit as L

    el, ax, _, lo, hi, fz, prob, grav, _, _ = args
    n = el.n_segments
    loop = status == L.CONVERGED
    assert a.converged[loop].all()
    both = a.converged & b.converged
    energy = prob.energy(a.theta.reshape(-1)).reshape(-1, n).sum(-1)
    energy_b = prob.energy(b.theta.reshape(-1)).reshape(-1, n).sum(-1)
    np.testing.assert_allclose(energy[both], energy_b[both], rtol=1e-9, atol=1e-9)
    # The same shape, or its mirror image where the case is symmetric end to end (a saddle
    # between two mirror-image minima, which round-off decides).
    diff = np.minimum(np.abs(a.theta - b.theta).max(-1), np.abs(a.theta - b.theta[:, ::-1]).max(-1))
    assert (diff[loop & both] <= SAME_SHAPE).all() and (diff[both] <= 10 * SAME_SHAPE).all()
    assert (a.converged == b.converged).mean() >= 0.9
    for sol in (a, b):
        one = np.flatnonzero(sol.converged & ~both)
        if one.size:
            fz_o = None if fz is None else fz.take(one)
            sub, sub_g = S.take_cases(prob, grav, one, n)
            _, ok = S._certified(el, ax[one], sol.theta[one], lo[one], hi[one], fz_o, sub, sub_g, "numpy")
            assert ok.all()
    sep = S.pair_separations(el, ax, a.theta, fz, exact=True)
    assert (sep[a.converged] >= -sx.contact.CONTACT_TOL * el.length).all()
    return diff <= SAME_SHAPE


@pytest.mark.parametrize("convex", ["wrap", "arc", "chord"])
def test_compiled_loop_equals_the_numpy_loop_for_every_span_model(element, rng, monkeypatch, convex):
    from selaxis import _contact_loop_jit as L

    axes, forces = _contact_batch(element, rng, 100)
    # Springs relaxed a little away from the reference: the energy's rest angles count too.
    rest = rng.uniform(-0.05, 0.05, axes.shape)
    args, solution = _captured_contact_solve(element, monkeypatch, axes, forces, convex=convex, rest=rest)
    assert args[6].model.convex == convex and args[6].rest is not None
    a, b, status = _solve_both(args, solution)
    same = _assert_same(args, a, b, status)
    # (the rest go to SLSQP in forward statics; the chord model's convex spans are the hardest)
    assert a.converged.mean() > 0.7 and a.converged.sum() >= b.converged.sum() - 0.1 * a.converged.size
    assert same[a.converged & b.converged].mean() > 0.8
    # Cases run to their end in the compiled loop; others are handed back (kinks, ties: this
    # batch of 0-20 N on both tendons has many).
    assert (status == L.CONVERGED).sum() >= 5
    assert set(np.unique(status)) <= {L.CONVERGED, L.UNCONVERGED, L.HANDED_BACK}


def test_compiled_loop_equals_the_numpy_loop_on_random_elements_and_frozen_references(rng, monkeypatch):
    from selaxis.kinematics import _joint_rotations

    checked = 0
    for _ in range(3):
        el = fuzz_element(
            3, rng.uniform(15.0, 30.0), rng.uniform(12.0, 30.0), rng.uniform(1.0, 5.0),
            rng.uniform(60.0, 150.0), tuple(rng.uniform(10.0, 90.0, 3)),
        )  # fmt: skip
        axes, forces = _contact_batch(el, rng, 80)
        for frozen in (None, "frozen"):
            fz = None
            if frozen:
                prev = sx.forward_statics(el, axes, 0.1 * forces, strict=False, self_contact=False).theta
                fz = sx.FrozenShape(_joint_rotations(el, axes, prev), prev)
            try:
                args, solution = _captured_contact_solve(el, monkeypatch, axes, forces, frozen=fz)
            except AssertionError:  # no case of this batch interpenetrates
                continue
            a, b, status = _solve_both(args, solution)
            _assert_same(args, a, b, status)
            checked += a.converged.size
    assert checked > 30


def test_compiled_loop_takes_the_pieces_of_kinked_joints(monkeypatch):
    from selaxis import _contact_loop_jit as L

    el, state, axes, forces, rest = _kinked_contact_case()
    args, solution = _captured_contact_solve(
        el, monkeypatch, axes[None], forces[None], frozen=state.frozen, rest=rest[None]
    )
    # The case's joints 1 and 3 start on kinks of the tendon term: four pieces (each side of each).
    el, ax, theta0, *_ = args
    kink = -args[6].model.bend0[:, 0].reshape(1, 3)
    import selaxis._contact_solver as S

    start = S._onset(el, ax, theta0, args[5], "compiled")[:, None] * theta0
    assert (start == kink).sum() == 2
    a, b, status = _solve_both(args, solution)
    assert status.tolist() == [L.CONVERGED]
    _assert_same(args, a, b, status)


def test_compiled_loop_hands_non_finite_cases_back_and_they_end_unconverged(element, rng):
    import selaxis._contact_solver as S
    from selaxis import _contact_loop_jit as L

    axes, forces = _contact_batch(element, rng, 60)
    args, solution = _captured_default_cases(axes, forces)
    el, ax, theta0, lo, hi, fz, prob, grav, kind, tol = args
    # Case 0's first joint infinitely stiff: its torque is not finite.
    k = prob.k.copy()
    k[0] = np.inf
    bad = replace(prob, k=k)
    start = S._onset(el, ax, theta0, fz, "compiled")[:, None] * theta0
    theta, _, _, its, _, status = S._compiled_loop(el, ax, start, lo, hi, fz, bad, tol, 60)
    assert status[0] == L.HANDED_BACK and its[0] == 0 and (theta[0] == start[0]).all()
    ref = S._compiled_loop(el, ax, start, lo, hi, fz, prob, tol, 60)
    np.testing.assert_array_equal(theta[1:], ref[0][1:])  # the other cases as without it
    with np.errstate(invalid="ignore", over="ignore"):
        a = S.solve_contact(el, ax, theta0, lo, hi, fz, bad, grav, "compiled", tol)
        b = S.solve_contact(el, ax, theta0, lo, hi, fz, bad, grav, "numpy", tol)
    assert not a.converged[0] and not b.converged[0]
    keep = np.arange(1, ax.shape[0])  # the others as without it (the captured call's own solve
    # where it was compiled: these very arguments)
    if kind != "compiled":
        solution = S.solve_contact(el, ax, theta0, lo, hi, fz, prob, grav, "compiled", tol)
    np.testing.assert_array_equal(a.theta[keep], solution.theta[keep])


def test_a_single_contact_call_agrees_with_the_numpy_backend(element, monkeypatch):
    # The statics benchmark's mix: one tendon, 0-6 N; single calls of its interpenetrating cases.
    rng = np.random.default_rng(1)
    m = 600
    axes = rng.integers(0, element.n_candidates + 1, size=(m, element.n_segments))
    forces = np.zeros((m, element.n_tendons))
    forces[np.arange(m), rng.integers(0, element.n_tendons, m)] = rng.uniform(0.0, 6.0, m)
    theta = sx.forward_statics(element, axes, forces, strict=False, self_contact=False).theta
    sep = sx.contact.body_separation(element, axes, theta)
    bad = np.flatnonzero((sep < -sx.contact.CONTACT_TOL * element.length).any((-2, -1)))[:8]
    assert bad.size >= 4
    compiled = [sx.forward_statics(element, axes[i], forces[i], strict=False) for i in bad]
    monkeypatch.setenv("SELAXIS_BACKEND", "numpy")
    reference = [sx.forward_statics(element, axes[i], forces[i], strict=False) for i in bad]
    for x, y in zip(compiled, reference, strict=True):
        assert bool(x.converged) == bool(y.converged) and bool(x.stable) == bool(y.stable)
        d = min(np.abs(x.theta - y.theta).max(), np.abs(x.theta - y.theta[::-1]).max())
        assert d <= SAME_SHAPE
        np.testing.assert_array_equal(x.touching, y.touching)


def test_touching_is_decided_on_exact_separations(rng):
    # A batch large enough for the compiled check: its bounds (the flat strip's gap less the
    # joints' reach) must not call bodies touching that are apart (a long loose coil, where
    # those bounds come within the touching distance of 1e-4 of the length).
    from selaxis.contact import CONTACT_TOL, _pair_matrix, pair_separations

    el = sx.Element.uniform(40)
    axes = np.ones((64, 40), dtype=int)
    forces = np.stack([rng.uniform(0.1, 0.6, 64), np.zeros(64)], -1)
    eq = sx.forward_statics(el, axes, forces, strict=False)
    sep = pair_separations(el, axes, eq.theta, None, exact=True, kind="numpy")
    expected = np.abs(_pair_matrix(el, sep)) <= 1e3 * CONTACT_TOL * el.length
    np.testing.assert_array_equal(eq.touching, expected)


@pytest.mark.parametrize(
    ("module", "sources"),
    [
        ("_contact_solve_jit", ("_contact_jit", "_onset_rule")),
        ("_contact_loop_jit", ("_contact_jit", "_contact_solve_jit", "_finish_jit", "_joint_jit")),
        ("_coupled_jit", ("_contact_jit", "_joint_jit")),
    ],
)
def test_compiled_modules_name_the_compiled_code_they_link(module, sources):
    """Numba's cache is keyed by the time stamp of a function's own file, not of the compiled
    functions it calls from other modules: a change of those must come with a new
    DEPENDS_DIGEST in the caller's file (which invalidates its cache)."""
    import hashlib
    import importlib
    from pathlib import Path

    h = hashlib.sha256()
    for name in sources:
        h.update(Path(importlib.import_module(f"selaxis.{name}").__file__).read_bytes())
    digest = h.hexdigest()[:16]
    mod = importlib.import_module(f"selaxis.{module}")
    assert mod.DEPENDS_DIGEST == digest, f"set DEPENDS_DIGEST = {digest!r} in {module}.py"


def test_a_compiled_batch_solves_its_contact_cases_compiled(monkeypatch):
    """``backend="compiled"`` (what sweeps and a calibration fit ask for) reaches the contact
    solve of the cases that interpenetrate, whatever the batch size and whatever this process
    loaded before: the constrained solve runs compiled (before, the re-solve passed "numpy" on,
    and a fit on a fresh install ran every evaluation's contact cases on NumPy pieces)."""
    import selaxis._contact_solve_jit as J
    import selaxis._contact_solver as S

    el = sx.Element.default()
    rng = np.random.default_rng(4)
    axes, forces = _contact_batch(el, rng, 40)
    kinds = []
    real = S.solve_contact

    def spy(*args, **kw):
        kinds.append(args[8])
        return real(*args, **kw)

    monkeypatch.setattr(S, "solve_contact", spy)
    monkeypatch.setattr(J, "ready", lambda: False)  # as on a fresh install: nothing in the cache
    eq = sx.forward_statics(el, axes, forces, strict=False, backend="compiled")
    assert eq.touching.any() and kinds and set(kinds) == {"compiled"}
    kinds.clear()
    sx.forward_statics(el, axes, forces, strict=False, backend="numpy")
    assert kinds and set(kinds) == {"numpy"}


def _same_fields(a, b):
    """Every field of two Equilibrium results the same: type, dtype, shape and bits (signed zeros
    and NaNs too)."""
    from dataclasses import fields

    for fl in fields(a):
        x, y = getattr(a, fl.name), getattr(b, fl.name)
        assert type(x) is type(y), fl.name
        if isinstance(x, np.ndarray):
            assert (x.dtype, x.shape) == (y.dtype, y.shape), fl.name
            assert np.array_equal(x.reshape(-1).view(np.uint8), y.reshape(-1).view(np.uint8)), fl.name
        else:
            assert x == y, fl.name


@pytest.mark.parametrize("convex", ["wrap", "chord"])
def test_a_single_contact_call_is_the_batched_contact_solve_bit_for_bit(monkeypatch, convex):
    """One interpenetrating case from the flat reference takes the compiled solve straight from
    the element's tables (_contact_solver.single_contact): the same bits in every field as the
    batched path it skips (the joint problem, statics_contact, the diagnosis, the merge), and the
    same angles as the case in a batch. Where the compiled loop does not finish the case alone
    (handed back to the NumPy loop, or unconverged for SLSQP), the single call takes that path."""
    import selaxis._contact_solver as S
    from selaxis import _contact_loop_jit as L

    el = sx.Element.default()
    rng = np.random.default_rng(0)
    axes = rng.integers(0, el.n_candidates + 1, size=(200, el.n_segments))
    forces = rng.uniform(0.0, 20.0, (200, el.n_tendons)) * (rng.random((200, el.n_tendons)) < 0.7)
    batch = sx.forward_statics(el, axes, forces, convex=convex, strict=False)
    lean_fn = S.single_contact
    outcome = []

    def spy(*args, **kw):
        out = lean_fn(*args, **kw)
        outcome.append(out is not None)
        return out

    statuses = []
    loop = S._compiled_loop

    def loop_spy(*args, **kw):
        out = loop(*args, **kw)
        statuses.append(int(out[5][0]))
        return out

    lean = fallback = 0
    for i in np.flatnonzero(batch.self_contact):
        free = sx.forward_statics(el, axes[i], forces[i], convex=convex, strict=False, self_contact=False)
        if not sx.contact.interpenetrating(el, free.axes[None], free.theta[None], None)[0]:
            continue  # touching at its own equilibrium: nothing to solve
        outcome.clear()
        with monkeypatch.context() as mp:
            mp.setattr(S, "single_contact", spy)
            new = sx.forward_statics(el, axes[i], forces[i], convex=convex, strict=False)
        with monkeypatch.context() as mp:
            mp.setattr(S, "single_contact", lambda *a, **k: None)
            statuses.clear()
            mp.setattr(S, "_compiled_loop", loop_spy)
            old = sx.forward_statics(el, axes[i], forces[i], convex=convex, strict=False)
        _same_fields(new, old)
        assert outcome == [statuses == [L.CONVERGED]]  # the lean path exactly where the loop finishes
        if outcome[0]:  # (a case the NumPy loop takes on is solved with the batch's other such
            # cases, whose batched linear algebra may differ from one case's in the last bits)
            np.testing.assert_array_equal(new.theta, batch.theta[i])
            np.testing.assert_array_equal(new.touching, batch.touching[i])
        lean += outcome[0]
        fallback += not outcome[0]
    assert lean >= 10 and fallback >= 1


def test_compiled_loop_gives_the_exact_separations_of_its_converged_cases(element, rng, monkeypatch):
    # (the single contact call's touching pairs come from them, not from another check): exact
    # within 1 % of the length of contact, where every touching pair is, and a lower bound above
    # that elsewhere (a pair far apart need not test its edge-edge axes)
    import selaxis._contact_solver as S
    from selaxis import _contact_loop_jit as L
    from selaxis.contact import pair_separations

    axes, forces = _contact_batch(element, rng, 60)
    el, ax, theta0, lo, hi, fz, prob, grav, _, tol = _captured_default_cases(axes, forces)[0]
    start = S._onset(el, ax, theta0, fz, "compiled")[:, None] * theta0
    captured = []
    real = L.solve
    monkeypatch.setattr(L, "solve", lambda *a, **k: captured.append(a) or real(*a, **k))
    S._compiled_loop(el, ax, start, lo, hi, fz, prob, tol, 60)
    sep = np.full((ax.shape[0], el.n_segments * (el.n_segments + 1) // 2 - el.n_segments), np.nan)
    theta, *_, status = real(*captured[0], sep)
    done = status == L.CONVERGED
    assert done.sum() >= 5
    expected = pair_separations(el, ax[done], theta[done], None, exact=True, kind="compiled")
    near = expected <= L._RANGE * el.length
    assert near.any() and (~near).any()
    np.testing.assert_array_equal(sep[done][near], expected[near])
    far = sep[done][~near]
    assert (far > L._RANGE * el.length).all() and (far <= expected[~near]).all()
    assert (far < expected[~near]).any()  # (some pairs skipped their edge-edge axes)


def test_the_onset_is_the_bisection_result_in_a_quarter_of_its_evaluations(element, rng):
    """The contact onset along ``s * theta0`` (selaxis._onset_rule): contact-free at s, in contact
    at s + 2**-40, s on that grid; the compiled and the NumPy root finder give the same s, and so
    does a plain bisection of 40 halvings (written out here), in a fraction of the evaluations."""
    import selaxis._contact_solver as S
    from selaxis import _contact_solve_jit

    axes, forces = _contact_batch(element, rng, 120)
    el, ax, theta0, *_ = _captured_default_cases(axes, forces)[0]
    assert ax.shape[0] > 15
    tables = sx.contact._check_tables(el)
    evals = np.zeros(ax.shape[0], dtype=np.int64)
    s = _contact_solve_jit.onset(ax, theta0, None, tables, 40, evals)
    np.testing.assert_array_equal(S._onset(el, ax, theta0, None, "numpy"), s)
    step = 2.0**-40
    np.testing.assert_array_equal(np.floor(s / step) * step, s)

    def smallest(t):
        return S.pair_separations(el, ax, t[:, None] * theta0, None, exact=True).min(-1)

    assert (smallest(s) >= 0.0).all() and (smallest(s + step) < 0.0).all()
    lo, hi = np.zeros(s.shape), np.ones(s.shape)
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        free = smallest(mid) >= 0.0
        lo, hi = np.where(free, mid, lo), np.where(free, hi, mid)
    np.testing.assert_array_equal(s, lo)
    assert evals.max() <= 20 and evals.mean() < 14


def test_ready_asks_for_every_compiled_piece_a_contact_limited_call_runs(monkeypatch, tmp_path):
    """``_contact_solve_jit.ready`` (which lets "auto" take the compiled solve, never compiling
    unasked) answers yes only where the finish of a contact-limited case is loaded or cached too,
    as the loop, the onset and the other pieces: the finish not cached, no; cached, yes."""
    from types import SimpleNamespace

    from selaxis import _contact_jit, _contact_loop_jit, _contact_solve_jit, _finish_jit

    loaded = SimpleNamespace(signatures=["compiled"])
    index = SimpleNamespace(_index_path=str(tmp_path / "x.nbi"))  # (no such file)
    missing = SimpleNamespace(signatures=[], _cache=SimpleNamespace(_cache_file=index))
    for mod, name in ((_contact_loop_jit, "_single"), (_contact_loop_jit, "_solve"),
                      (_contact_solve_jit, "run_serial"), (_contact_jit, "_feature_gaps"),
                      (_contact_jit, "_flat_pairs"), (_contact_solve_jit, "_onset"),
                      (_contact_solve_jit, "_step_qp"), (_contact_solve_jit, "_features")):  # fmt: skip
        monkeypatch.setattr(mod, name, loaded)
    monkeypatch.setattr(_contact_solve_jit, "_loaded", False)
    monkeypatch.setattr(_finish_jit, "_finish", missing)
    assert not _contact_solve_jit.ready()
    monkeypatch.setattr(_finish_jit, "_finish", loaded)
    assert _contact_solve_jit.ready()


def test_a_compiled_batch_compiles_every_piece_the_single_calls_ask_for(monkeypatch):
    """A compiled contact batch compiles, with its own pieces, those a later process's "auto"
    calls need to find in the cache before they take the compiled solve (``ready``) and that the
    batch may not run itself: the single call's entry, the step QP and contact features a
    handed-back case runs, the finish a frozen reference's batch never reaches. Before, a fresh
    install's batch left the step QP and the features uncompiled, and a frozen one the finish
    and the single entry too, so every later process's contact solves ran on NumPy pieces
    (about 100 times slower). Each is compiled for the types its real calls have: the pieces
    run by real calls first, the preparation forced after them adds no signature; and a frozen
    reference's compiled batch asks for the preparation."""
    import selaxis._contact_solve_jit as J
    import selaxis._contact_solver as S
    from selaxis import _contact_loop_jit as L
    from selaxis import _finish_jit as F
    from selaxis.kinematics import _joint_rotations

    el = sx.Element.default()
    axes, forces = _contact_batch(el, np.random.default_rng(5), 20)
    with monkeypatch.context() as mp:
        mp.setattr(S, "_loop_fits", lambda tables: False)  # (the NumPy loop, compiled pieces)
        mp.setattr(S, "_last_single", (None, "", None))  # (its tables are not kept past this)
        eq = sx.forward_statics(el, axes, forces, strict=False, backend="compiled")
    monkeypatch.setattr(S, "_last_single", (None, "", None))
    assert eq.touching.any()
    i = np.flatnonzero(eq.touching.any((-2, -1)))[0]
    one = sx.forward_statics(el, axes[i], forces[i], strict=False, backend="compiled")
    pieces = (J._step_qp, J._features, F._finish, L._single)
    assert one.touching.any() and all(fn.signatures for fn in pieces)
    counts = [len(fn.signatures) for fn in pieces]
    asked = []
    monkeypatch.setattr(S, "_in_hand", lambda fn: asked.append(fn) or False)  # (as on a fresh install)
    monkeypatch.setattr(S, "_prepared", False)
    S._prepare_single(el, "wrap")
    assert set(map(id, asked)) == set(map(id, pieces))
    assert [len(fn.signatures) for fn in pieces] == counts
    # A frozen reference's compiled batch (no single call, no compiled finish) prepares them too.
    prepared = []
    monkeypatch.setattr(S, "_prepare_single", lambda element, convex: prepared.append(convex))
    prev = sx.forward_statics(el, axes, 0.1 * forces, strict=False, self_contact=False).theta
    fz = sx.FrozenShape(_joint_rotations(el, axes, prev), prev)
    frozen = sx.forward_statics(el, axes, forces, frozen=fz, strict=False, backend="compiled")
    assert frozen.touching.any() and prepared
