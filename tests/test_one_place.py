"""Issue 12's "one place" rules: one replay loop (``sequences._states``, which ``run_sequence``
keeps the last of), one set of validators (``_arrays``), and the library's internal pieces that
should say what they carry (named steps and small dataclasses instead of tuples)."""

from __future__ import annotations

import ast
import functools
import types
from pathlib import Path

import numpy as np
import pytest

import selaxis as sx
from selaxis import uncertainty
from selaxis.animation import _sequence_frames

SRC = Path(sx.__file__).parent
EL = sx.Element.default()
STEPS = [((3, 0, 0), (4.0, 0.0)), ((0, 0, 3), (0.0, 4.0)), ((0, 2, 0), (2.0, 2.0))]


@functools.cache
def _modules():
    """(name, syntax tree) of every module, parsed once for the module's tests (they only read them)."""
    return tuple(
        (path.relative_to(SRC).as_posix(), ast.parse(path.read_text(encoding="utf-8")))
        for path in sorted(SRC.rglob("*.py"))
    )


#: Nodes that repeat their body: a MeltState built anywhere inside one is built in a loop.
LOOPS = (ast.For, ast.While, ast.ListComp, ast.SetComp, ast.DictComp, ast.GeneratorExp)


def test_no_module_but_sequences_steps_a_melt_state_by_hand():
    found = []
    for name, tree in _modules():
        if name == "sequences.py":
            continue
        # One walk of each tree, carrying whether a loop encloses the node (walking every loop's
        # subtree again, nested loops many times over, found the same calls at twice the cost).
        todo = [(tree, False)]
        while todo:
            node, in_loop = todo.pop()
            in_loop = in_loop or isinstance(node, LOOPS)
            if isinstance(node, ast.Call):
                if getattr(node.func, "attr", None) == "step":
                    found.append(f"{name}:{node.lineno} calls .step(...)")
                if in_loop and getattr(node.func, "id", None) == "MeltState":
                    found.append(f"{name}:{node.lineno} builds a MeltState in a loop")
            todo.extend((child, in_loop) for child in ast.iter_child_nodes(node))
    assert found == []


@pytest.mark.parametrize("memory", ["reference", "cast"])
def test_the_uncertainty_replay_is_run_sequence_step_by_step(memory):
    physics = uncertainty._physics(None, memory, None, True)
    checked, _ = uncertainty._steps(EL, STEPS)
    rows = uncertainty._replay(EL, checked, physics)
    assert len(rows) == len(STEPS)
    for k, (theta, loaded_tip, tip_after) in enumerate(rows):
        state = sx.run_sequence(EL, STEPS[: k + 1], memory=memory)
        np.testing.assert_array_equal(theta, state.steps[-1].theta)
        np.testing.assert_array_equal(loaded_tip, state.steps[-1].poses.tip_position)
        np.testing.assert_array_equal(tip_after, state.tip_position)


@pytest.mark.parametrize("memory", ["reference", "cast"])
def test_sequence_frames_ramp_each_step_to_run_sequences_shape(memory):
    frames = _sequence_frames(EL, STEPS, 3, "wrap", memory)
    assert len(frames) == 3 * len(STEPS)
    for k in range(len(STEPS)):
        state = sx.run_sequence(EL, STEPS[: k + 1], memory=memory)
        first, last = frames[3 * k], frames[3 * k + 2]
        before = sx.run_sequence(EL, STEPS[:k], memory=memory)
        # each step's ramp starts unloaded from the shape frozen before it (which, with the
        # reference memory, is where the unloaded strip rests) ...
        np.testing.assert_allclose(first["forces"], 0.0)
        if memory == "reference":
            np.testing.assert_allclose(first["poses"].tip, before.tip, atol=1e-9)
        # ... and ends at the step's equilibrium under its full load
        np.testing.assert_allclose(last["forces"], STEPS[k][1])
        np.testing.assert_allclose(last["poses"].tip, state.steps[-1].poses.tip, atol=1e-9)
        np.testing.assert_allclose(last["angles"], before.bend + state.steps[-1].theta, atol=1e-9)


# ------------------------------------------------------------------ one set of validators
def test_the_true_or_false_check_is_written_once():
    where = [
        name for name, _ in _modules() if "must be True or False" in (SRC / name).read_text(encoding="utf-8")
    ]
    assert where == ["_arrays.py"]


def _target():
    return sx.forward_statics(EL, (1, 0, 3), (2.0, 0.0), self_contact=False)


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda v: sx.inverse_statics(EL, (1, 0, 3), _target().theta, nearest=v), "nearest"),
        (lambda v: sx.forward_statics(EL, (1, 0, 3), (2.0, 0.0), self_contact=v), "self_contact"),
        (lambda v: sx.forward_statics(EL, (1, 0, 3), (2.0, 0.0), strict=v), "strict"),
        (lambda v: sx.propagate(EL, (1, 0, 3), (2.0, 0.0), samples=8, self_contact=v), "self_contact"),
        (lambda v: sx.propagate_sequence(EL, STEPS[:1], samples=8, self_contact=v), "self_contact"),
        (lambda v: sx.sweep_workspace(EL, "simultaneous", n_forces=2, self_contact=v), "self_contact"),
        (lambda v: sx.plan(EL, (60.0, 0.0, 20.0), self_contact=v), "self_contact"),
        (lambda v: sx.plan(EL, (60.0, 0.0, 20.0), robust=v), "robust"),
        (lambda v: sx.plan(EL, (60.0, 0.0, 20.0), strict=v), "strict"),
        (lambda v: sx.inverse_statics(EL, (1, 0, 3), _target().theta, self_contact=v), "self_contact"),
        (lambda v: sx.MeltState(EL, self_contact=v), "self_contact"),
        (lambda v: sx.MeltState(EL).step(*STEPS[0], strict=v), "strict"),
        (lambda v: sx.run_sequence(EL, STEPS[:1], self_contact=v), "self_contact"),
        (lambda v: sx.melt_options(EL, simultaneous=v), "simultaneous"),
        (lambda v: sx.to_mjcf(EL, (1, 0, 3), check=v), "check"),
        (
            lambda v: sx.tracking.tip_path_to_theta(EL, (1, 0, 3), [(50.0, 0.0, 10.0)], self_contact=v),
            "self_contact",
        ),
        (lambda v: sx.plot_configuration(EL, (1, 0, 3), (0.1, 0.0, 0.2), show_angles=v), "show_angles"),
        (lambda v: sx.plot_configuration(EL, (1, 0, 3), (0.1, 0.0, 0.2), show_tip_frame=v), "show_tip_frame"),
        (lambda v: sx.plot_configuration(EL, (1, 0, 3), (0.1, 0.0, 0.2), thickness=v), "thickness"),
        (lambda v: sx.plot_state(sx.run_sequence(EL, STEPS[:1]), show_previous=v), "show_previous"),
        (lambda v: sx.plot_state(sx.run_sequence(EL, STEPS[:1]), frozen_only=v), "frozen_only"),
        (lambda v: sx.plot_sequence(sx.run_sequence(EL, STEPS[:1]), final=v), "final"),
    ],
)
@pytest.mark.parametrize("value", [1, 0, "yes", "no", None])
def test_every_flag_refuses_what_is_not_true_or_false(call, name, value):
    with pytest.raises(sx.InputError, match=f"{name} must be True or False, got {value!r}"):
        call(value)


def test_the_element_check_is_written_once():
    where = [
        name for name, _ in _modules() if "must be an Element" in (SRC / name).read_text(encoding="utf-8")
    ]
    assert where == ["geometry.py"]


def test_the_design_task_flag_uses_the_same_check():
    from selaxis.design import Target, Task

    with pytest.raises(sx.InputError, match="self_contact must be True or False"):
        Task(targets=(Target(np.array([60.0, 0.0, 20.0])),), self_contact=1)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "call, match",
    [
        (
            lambda: sx.animate_force_ramp(EL, (1, 0, 3), (4.0, 0.0), n_frames=2.5),
            "n_frames must be a whole number >= 2",
        ),
        (
            lambda: sx.animate_force_ramp(EL, (1, 0, 3), (4.0, 0.0), n_frames=True),
            "n_frames must be a whole number",
        ),
        (lambda: _sequence_frames(EL, STEPS, 1, "wrap"), "frames_per_step must be a whole number >= 2"),
        (
            lambda: _sequence_frames(EL, [((3, 0, 0), [[1.0, 0.0]] * 2)], 2, "wrap"),
            r"steps\[0\] forces must have shape \(2,\)",
        ),
        (lambda: sx.animate_force_ramp(EL, (1, 0, 3), [[4.0, 0.0]] * 2), r"forces must have shape \(2,\)"),
        (
            lambda: sx.plotting.angle_force_curve(EL, (1, 0, 3), tendon=1.0),
            "tendon must be a whole number >= 0",
        ),
        (lambda: sx.plotting.angle_force_curve(EL, (1, 0, 3), tendon=2), r"tendon must be in 0 \.\. 1"),
        (
            lambda: sx.plotting.angle_force_curve(EL, (1, 0, 3), force_max="5"),
            "force_max must be a finite positive",
        ),
        (
            lambda: sx.plotting.angle_force_curve(EL, (1, 0, 3), force_max=np.nan),
            "force_max must be a finite positive",
        ),
        (
            lambda: sx.plotting.angle_force_curve(EL, (1, 0, 3), n_points=1),
            "n_points must be a whole number >= 2",
        ),
        (lambda: sx.Element.uniform(n_segments=2.0), "n_segments must be a whole number >= 1"),
        (lambda: sx.Element.uniform(3, length="5"), "length must be a finite positive number"),
        (lambda: sx.Element.uniform(3, length=-1.0), "length must be a finite positive number"),
        (
            lambda: sx.FoldLine(np.pi / 2, 10.0, stiffness_std=-1.0),
            "stiffness_std must be a finite number >= 0",
        ),
        (lambda: sx.FoldLine(np.inf, 10.0), "angle must be a finite number"),
    ],
)
def test_figures_and_geometry_check_their_numbers_with_the_shared_validators(call, match):
    with pytest.raises(sx.InputError, match=match):
        call()


@pytest.mark.parametrize("value, ok", [(0, True), (0.5, True), (-1.0, False), ("x", False), (np.nan, False)])
def test_the_hold_of_a_tracked_path_is_a_duration_at_least_zero(value, ok):
    from selaxis import _arrays

    if ok:
        assert _arrays.nonnegative_number("hold", value, "s") == float(value)
    else:
        with pytest.raises(sx.InputError, match=r"hold must be a finite number >= 0 \(s\)"):
            _arrays.nonnegative_number("hold", value, "s")


# ------------------------------------------------------------------ NNLS: enumeration and SciPy
@pytest.mark.parametrize("m", [2, 3, 4, 5, 6])
@pytest.mark.parametrize("batch", [(), (4,), (3, 2)])
def test_the_enumeration_and_scipys_nnls_agree(monkeypatch, batch, m):
    from selaxis import _nnls

    rng = np.random.default_rng(10 * m + len(batch))
    P = rng.normal(size=batch + (7, m))
    b = rng.normal(size=batch + (7,)) * 3.0
    shared = P[(0,) * len(batch)] if batch else P  # one matrix for every right-hand side
    default = _nnls.nonnegative_least_squares(P, b)
    default_shared = _nnls.nonnegative_least_squares(shared, b)
    monkeypatch.setattr(_nnls, "ENUMERATE_MAX", 99)
    enumerated = _nnls.nonnegative_least_squares(P, b)
    enumerated_shared = _nnls.nonnegative_least_squares(shared, b)
    monkeypatch.setattr(_nnls, "ENUMERATE_MAX", 0)
    scipy = _nnls.nonnegative_least_squares(P, b)
    scipy_shared = _nnls.nonnegative_least_squares(shared, b)
    for got in (default, enumerated, scipy, default_shared, enumerated_shared, scipy_shared):
        assert got.shape == batch + (m,)
        assert np.all(got >= 0.0)
    np.testing.assert_allclose(enumerated, scipy, rtol=0, atol=1e-9)
    np.testing.assert_allclose(enumerated_shared, scipy_shared, rtol=0, atol=1e-9)
    # the default takes the enumeration up to three tendons and SciPy above, bit for bit
    np.testing.assert_array_equal(default, enumerated if m <= 3 else scipy)
    np.testing.assert_array_equal(default_shared, enumerated_shared if m <= 3 else scipy_shared)
    # and each is a minimum: no f >= 0 nearby has a smaller residual (KKT: P^T (P f - b) >= 0,
    # zero where f > 0)
    grad = np.einsum("...nm,...n->...m", P, np.einsum("...nm,...m->...n", P, scipy) - b)
    assert np.all(grad >= -1e-8)
    np.testing.assert_allclose(np.where(scipy > 1e-9, grad, 0.0), 0.0, atol=1e-8)


# ------------------------------------------------------------------ the planner's ranking
def test_the_planner_ranks_named_keys_reaching_plans_first():
    from selaxis import planning
    from selaxis.workspace import melt_options

    opt_axes, opt_tendon = melt_options(EL)
    pull = np.zeros(EL.n_tendons)
    pull[opt_tendon[0]] = 6.0
    reached = sx.forward_statics(EL, opt_axes[0], pull).tip[:3, 3]  # one candidate hits it
    goal = planning._goal(EL, reached, None, None, 20.0, 0.5, np.radians(2.0), {})
    forces = np.array([0.0, 2.0, 6.0, 12.0])
    seqs = planning._Sequences(
        np.repeat(opt_axes[:, None], len(forces), 0),
        np.repeat(opt_tendon[:, None], len(forces), 0),
        np.tile(forces, len(opt_axes))[:, None],
    )
    ranking = planning._ranked(EL, goal, [], seqs)
    assert len(ranking) == len(seqs.tendon)
    assert all(isinstance(r, planning._Ranked) and isinstance(r.key, planning._Key) for r in ranking)
    for r in ranking:
        assert r.key.misses == (0 if r.choice.reaches else 1)
        assert r.key.steps == max(int((r.choice.force > 0).sum()), 1)
        assert r.key.total_force == float(r.choice.force.sum())
    hits = [r for r in ranking if r.choice.reaches]
    misses = [r for r in ranking if not r.choice.reaches]
    assert hits and misses and [id(r) for r in ranking] == [id(r) for r in hits + misses]  # reaching first
    # those that reach by fewest steps, then least force; the others nearest first
    order = [(r.key.steps, r.key.total_force) for r in hits]
    assert order == sorted(order)
    near = [r.key.distance for r in misses]
    assert near == sorted(near)


# ------------------------------------------------------------------ named steps and objects
def _function(module: str, name: str) -> ast.FunctionDef:
    tree = ast.parse((SRC / module).read_text(encoding="utf-8"))
    return next(n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef) and n.name == name)


def test_the_joint_descent_is_a_sequence_of_named_steps():
    fn = _function("_joint.py", "_descend")
    called = {n.func.id for n in ast.walk(fn) if isinstance(n, ast.Call) and isinstance(n.func, ast.Name)}
    steps = {"_open_bracket", "_leave_balanced_maximum", "_grid_bracket", "_kink_bracket", "_close_bracket"}
    assert steps <= called
    assert fn.end_lineno - fn.lineno < 45  # was 130 lines of five phases
    for step in steps:
        one = _function("_joint.py", step)
        assert ast.get_docstring(one), step


def test_the_statics_problem_is_a_named_object():
    from dataclasses import fields, is_dataclass

    from selaxis import statics

    built = statics._problem(EL, (1, 0, 3), [[2.0, 0.0], [0.0, 3.0]], None, "wrap")
    assert is_dataclass(built) and not isinstance(built, tuple)
    assert [f.name for f in fields(built)] == ["axes", "forces", "frozen", "batch", "joints"]
    assert built.batch == (2,) and built.forces.shape == (2, 2) and built.frozen is None
    assert built.joints.k.shape[0] == 2 * EL.n_segments  # one row per joint and case


def test_no_test_compares_an_expression_with_itself():
    """A result compared with itself passes whatever the code does (issue 12's tautologies)."""
    found = []
    for path in sorted((SRC.parents[1] / "tests").glob("test_*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            pairs = []
            if isinstance(node, ast.Call) and len(node.args) >= 2:
                name = ast.unparse(node.func)
                if any(
                    k in name for k in ("assert_allclose", "assert_array_equal", "assert_equal", "isclose")
                ):
                    pairs.append((node.args[0], node.args[1]))
            if isinstance(node, ast.Compare):
                pairs += list(zip([node.left, *node.comparators[:-1]], node.comparators, strict=True))
            for a, b in pairs:
                if ast.unparse(a) == ast.unparse(b):
                    found.append(f"{path.name}:{node.lineno}")
    assert found == []


# ------------------------------------------------------------------ work done once
def test_gravitys_diagnosis_evaluates_its_terms_once(monkeypatch):
    from selaxis import gravity, statics

    g = np.array([0.0, 0.0, -9.81])
    eq = sx.forward_statics(EL, (1, 0, 3), [[2.0, 0.0], [0.0, 3.0]], gravity=g, self_contact=False)
    p = statics._problem(EL, eq.axes, eq.forces, None, "wrap", eq.theta.shape[:-1])
    grav = gravity.GravityModel.build(EL, eq.axes, g, None, p.batch)
    flat = eq.theta.reshape(-1)
    calls = []
    terms = gravity.GravityModel.terms
    monkeypatch.setattr(
        gravity.GravityModel, "terms", lambda self, *a, **k: calls.append(k) or terms(self, *a, **k)
    )
    diag = gravity.coupled_diagnosis(p.joints, grav, flat, 1e-10)
    assert len(calls) == 1
    # the diagnosis is forward statics' own: the equilibrium it reported stable and balanced
    assert diag.stable.all() and diag.balanced.all() and eq.stable.all()
    # the slopes carry gravity's torque, summed with the joints' (one-sided at theta)
    g_l, g_r, *_ = p.joints.one_sided(flat)
    torque = terms(grav, eq.theta).gradient.reshape(-1)
    np.testing.assert_allclose(
        gravity.coupled_one_sided(p.joints, grav, flat, p.joints.one_sided(flat))[0][0], g_l + torque
    )


def test_designs_early_stop_keeps_its_best_instead_of_rescanning(monkeypatch):
    design = sx.design

    # canned scores: objective = the design's first variable; it reaches every target below 1
    def fake(task, base, space, x):
        obj = float(x[0])
        e = design.Evaluation({"v": obj}, obj, np.array([obj]), 1.0, None, True, np.array([obj < 1.0]))
        return e, None

    monkeypatch.setattr(design, "_evaluate_with_plans", fake)
    space = types.SimpleNamespace(integer=np.array([False, False]))
    search = design._Search(None, None, space, None, 100, None, stop_early=True)  # type: ignore[arg-type]
    # DE passes (n_vars, S); designs 2 and 3 differ (second variable) but score the same 3.0
    search(np.array([[5.0, 3.0, 3.0, 4.0], [0.0, 1.0, 2.0, 0.0]]))
    assert search.history[1] is not search.history[2]
    assert search.best is search.history[1]  # the first of the two least
    assert search.best is min(search.history, key=lambda e: e.objective)
    with pytest.raises(design._Reached):
        search(np.array([[2.0, 0.5, 0.2], [0.0, 0.0, 0.0]]))
    assert [e.objective for e in search.history] == [5.0, 3.0, 3.0, 4.0, 2.0, 0.5]  # stops at 0.5
    assert search.best is search.history[-1]
    # without the early stop every design is scored
    search = design._Search(None, None, space, None, 100, None)  # type: ignore[arg-type]
    out = search(np.array([[2.0, 0.5, 0.2], [0.0, 0.0, 0.0]]))
    np.testing.assert_array_equal(out, [2.0, 0.5, 0.2])
    assert search.best is search.history[2]
