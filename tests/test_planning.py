"""Planning (docs/workspace.md, "Planning: which axes to melt"): targets from known plans are reached,
out-of-reach targets are reported."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from selaxis import Element, InputError, UnreachableError
from selaxis.planning import Plan, plan
from selaxis.sequences import MeltState

TOL_MM = 0.5
#: A quick multi-step search (a tenth of the default beam, a quarter of the refined sequences): the
#: plans of these targets are found with it just as with the defaults, in a third of the time.
QUICK = {"budget": 20_000, "n_refine": 8}


@pytest.fixture(scope="module")
def el() -> Element:
    return Element.default()


def _random_sequence(el: Element, rng: np.random.Generator, k: int):
    """k random steps whose shapes keep every body apart: the planner searches contact-free
    shapes (docs/workspace.md, "Self-contact"), so a contact-limited target is not one it must
    reach; sequences whose bodies touch are drawn again."""
    while True:
        seq = []
        for _ in range(k):
            forces = np.zeros(el.n_tendons)
            forces[rng.integers(el.n_tendons)] = rng.uniform(1.0, 20.0)
            seq.append((rng.integers(0, 4, el.n_segments), forces))
        state = MeltState(el)
        for axes, f in seq:
            state = state.step(axes, f)
        if not any(st.equilibrium.self_contact for st in state.steps):
            return seq


def _replay(el: Element, p: Plan) -> MeltState:
    state = MeltState(el)
    for s in p.steps:
        state = state.step(s.axes, s.forces)
    return state


def _check_executable(el: Element, p: Plan) -> None:
    """Replaying the plan through MeltState gives the reported tip (under the last step's load),
    and forces are in range."""
    np.testing.assert_allclose(_replay(el, p).steps[-1].poses.tip, p.tip, atol=1e-12)
    np.testing.assert_allclose(p.replay(el).steps[-1].poses.tip, p.tip, atol=1e-12)
    for s in p.steps:
        assert s.axes.shape == (el.n_segments,) and s.forces.shape == (el.n_tendons,)
        assert np.all(s.forces >= 0) and np.all(s.forces <= 20.0) and np.count_nonzero(s.forces) <= 1
    assert np.isclose(np.linalg.norm(p.tip_position - p.target), p.error_mm)


@pytest.mark.parametrize("seed", range(6))
def test_targets_from_random_one_step_plans_are_reached(el, seed):
    seq = _random_sequence(el, np.random.default_rng(seed), 1)
    target = MeltState(el).step(*seq[0]).steps[-1].poses.tip_position
    p = plan(el, target, tol=TOL_MM)
    assert p.reachable and p.error_mm <= TOL_MM and p.nearest is None
    assert len(p.steps) == 1
    # cheapest: never more force than the plan the target came from (to the refinement's accuracy)
    assert p.total_force <= seq[0][1].sum() + 1e-6
    _check_executable(el, p)


@pytest.mark.parametrize("seed", [10, 11, 12])
def test_targets_from_random_two_step_plans_are_reached(el, seed):
    seq = _random_sequence(el, np.random.default_rng(seed), 2)
    state = MeltState(el)
    for axes, forces in seq:
        state = state.step(axes, forces)
    p = plan(el, state.steps[-1].poses.tip_position, steps=2, tol=TOL_MM, **QUICK)
    assert p.reachable and p.error_mm <= TOL_MM
    assert 1 <= len(p.steps) <= 2
    _check_executable(el, p)


@pytest.fixture(scope="module")
def far(el) -> tuple[Plan, list[tuple[int, int]]]:
    """The two-step search for a target out of reach, and its progress calls: one search for the
    two tests that read it (the search does not depend on whether progress is reported)."""
    calls: list[tuple[int, int]] = []
    return plan(el, (200.0, 0.0, 0.0), steps=2, progress=lambda d, t: calls.append((d, t)), **QUICK), calls


def test_out_of_reach_target_is_reported_with_the_nearest_point(el, far):
    p = far[0]
    assert not p.reachable
    assert p.nearest is not None
    # the strip is 60 mm long: nothing is nearer than its straight tip
    np.testing.assert_allclose(p.nearest, [el.length, 0.0, 0.0], atol=1e-9)
    assert p.error_mm == pytest.approx(140.0)
    _check_executable(el, p)
    with pytest.raises(UnreachableError, match="out of reach"):
        plan(el, (200.0, 0.0, 0.0), strict=True)


def test_inside_the_hull_but_not_on_a_path_is_unreachable_in_one_step(el):
    # a point off the one-step paths: the nearest found is still reported
    p = plan(el, (30.0, 30.0, 30.0), tol=0.1)
    assert not p.reachable and p.error_mm > 0.1
    assert p.nearest is not None
    np.testing.assert_allclose(p.nearest, p.tip_position)


def test_flat_target_needs_no_force(el):
    p = plan(el, (el.length, 0.0, 0.0))
    assert p.reachable and p.total_force == 0.0 and len(p.steps) == 1
    np.testing.assert_array_equal(p.steps[0].axes, 0)


def test_orientation_and_shape_targets(el):
    loaded = MeltState(el).step((1, 0, 3), (4.0, 0.0)).steps[-1].poses
    p = plan(el, loaded.tip_position, target_rotation=loaded.tip[:3, :3])
    assert p.reachable and p.orientation_error_rad is not None and p.orientation_error_rad < np.radians(2.0)
    bodies = loaded.bodies[1:]
    shape = bodies[:, :3, 0] * el.boundaries[1:, None] + bodies[:, :3, 3]
    q = plan(el, target_shape=shape)
    assert q.reachable and q.shape_error_mm is not None and q.shape_error_mm < TOL_MM
    np.testing.assert_array_equal(q.steps[0].axes, (1, 0, 3))
    _check_executable(el, q)


def test_plan_is_frozen(el):
    p = plan(el, (el.length, 0.0, 0.0))
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.reachable = False  # type: ignore[misc]


@pytest.mark.parametrize(
    ("kw", "word"),
    [
        ({"target": (1.0, 2.0)}, "target"),
        ({"target": (1.0, 2.0, 3.0, 4.0)}, "target"),
        ({"target": (1.0, float("nan"), 3.0)}, "target"),
        ({"target": None}, "target"),
        ({"target": (1.0, 2.0, 3.0), "steps": 0}, "steps"),
        ({"target": (1.0, 2.0, 3.0), "steps": 1.5}, "steps"),
        ({"target": (1.0, 2.0, 3.0), "tol": 0.0}, "tol"),
        ({"target": (1.0, 2.0, 3.0), "force_max": -1.0}, "force_max"),
        ({"target": (1.0, 2.0, 3.0), "force_max": 1e9}, r"^force_max must be at most 1e\+06 N"),
        ({"target": (1.0, 2.0, 3.0), "strict": "yes"}, "^strict must be True or False, got 'yes'$"),
        ({"target": (1.0, 2.0, 3.0), "target_rotation": np.ones((3, 3))}, "target_rotation"),
        ({"target_shape": np.zeros((2, 3))}, "target_shape"),
    ],
)
def test_malformed_input_names_the_argument(el, kw, word):
    with pytest.raises(InputError, match=word):
        plan(el, **kw)


def test_progress_reports_each_search_stage_once(el, far):
    far_plan, far_calls = far
    assert far_calls == [(0, 2), (1, 2), (2, 2)] and not far_plan.reachable
    calls: list[tuple[int, int]] = []
    # reached in one step: the two-step stage is skipped, the end still reported
    near = plan(el, (el.length, 0.0, 0.0), steps=3, progress=lambda d, t: calls.append((d, t)))
    assert calls == [(0, 3), (1, 3), (3, 3)] and near.reachable
    with pytest.raises(InputError, match="progress"):
        plan(el, (el.length, 0.0, 0.0), progress="yes")


#: Reached (the paper's worked example), near misses (targets of a 62 deg element), a pose target
#: and one far out of reach.
SKIPPED_OPTION_TARGETS = [
    {"target": (43.317, 4.442, 20.901)},
    {"target": (27.831, 16.616, 43.163)},
    {"target": (18.369, 10.282, -23.857)},
    {"target": (30.0, -20.0, 25.0), "target_rotation": np.eye(3)},
    {"target": (200.0, 0.0, 0.0)},
]


@pytest.mark.parametrize("kwargs", SKIPPED_OPTION_TARGETS, ids=lambda k: str(k["target"]))
def test_options_not_refined_would_not_change_the_plan(el, kwargs, monkeypatch):
    from selaxis import planning

    quick = plan(el, **kwargs)
    monkeypatch.setattr(planning, "_worth_refining", lambda goal, tip, cost: np.ones(len(cost), bool))
    every = plan(el, **kwargs)  # every option refined
    far = kwargs["target"][0] == 200.0  # every option is as far: none is skipped
    assert quick.n_evaluated == every.n_evaluated if far else quick.n_evaluated <= every.n_evaluated
    if kwargs is SKIPPED_OPTION_TARGETS[0]:  # the paper's example: options are skipped
        assert quick.n_evaluated < every.n_evaluated
    assert quick.reachable == every.reachable and len(quick.steps) == len(every.steps)
    for a, b in zip(quick.steps, every.steps, strict=True):
        np.testing.assert_array_equal(a.axes, b.axes)
        np.testing.assert_array_equal(a.forces, b.forces)
    np.testing.assert_array_equal(quick.tip, every.tip)


def test_plan_cost_is_the_searched_objective_with_its_weight(el):
    from scipy.spatial.transform import Rotation

    target_rotation = Rotation.from_euler("xyz", [10.0, -20.0, 5.0], degrees=True).as_matrix()
    p = plan(el, (30.0, -20.0, 25.0), target_rotation=target_rotation, orientation_weight=5.0)
    # independently: the rotation angle between the replayed tip and the target orientation
    angle = Rotation.from_matrix(target_rotation.T @ p.tip[:3, :3]).magnitude()
    assert p.orientation_error_rad == pytest.approx(angle, abs=1e-9)
    assert p.orientation_weight == 5.0
    assert p.cost_mm == pytest.approx(p.error_mm + 5.0 * angle, abs=1e-9)
    position_only = plan(el, (43.317, 4.442, 20.901))
    assert position_only.cost_mm == position_only.error_mm


def test_reused_references_give_the_same_bits(el):
    """The golden-section trials' memo (statics.reusing_references): forward statics from frozen
    references inside it, alternating between two (axes, reference) pairs and changing the forces,
    equals the statics outside it field by field (the same axes from two references: two entries,
    forces on other tendon columns: other joint problems); a new reference is still checked."""
    from selaxis import statics
    from selaxis.kinematics import FrozenShape

    rng = np.random.default_rng(7)
    axes = rng.integers(1, 4, (6, el.n_segments))
    flat = FrozenShape.flat(el).flattened((6,))
    refs = [flat, flat.frozen_with(el, axes, statics.forward_statics(el, axes, [6.0, 0.0]).theta)]
    both = rng.uniform(1.0, 20.0, (6, el.n_tendons))
    one = both * [0.0, 1.0]  # the second tendon's column only; none pulled: the first's
    forces = [both, one, 0.5 * both, np.zeros_like(one), 2.0 * both, 2.0 * one]
    calls = [(i % 2, f) for i, f in enumerate(forces)]

    def solve(i, f):
        return statics.forward_statics(el, axes, f, frozen=refs[i], strict=False, self_contact=False)

    outside = [solve(i, f) for i, f in calls]
    assert statics._REFERENCES.get() is None
    with statics.reusing_references():
        inside = [solve(i, f) for i, f in calls]
        memo = statics._REFERENCES.get()
        assert len(memo) == 2  # one entry per (axes, reference) pair
        assert sorted(len(r.problems) for r in memo.values()) == [1, 2]  # one per tendon columns
        bad = FrozenShape(np.broadcast_to(2.0 * np.eye(3), (el.n_segments, 3, 3)), np.zeros(el.n_segments))
        with pytest.raises(InputError, match="rotation"):
            statics.forward_statics(el, axes[0], [1.0, 0.0], frozen=bad)
    assert statics._REFERENCES.get() is None
    for a, b in zip(outside, inside, strict=True):
        for name in (f.name for f in dataclasses.fields(a)):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def _same_plan(a: Plan, b: Plan) -> None:
    """Two plans alike in every field, arrays bit for bit."""
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if f.name == "steps":
            assert len(x) == len(y)
            for s, t in zip(x, y, strict=True):
                np.testing.assert_array_equal(s.axes, t.axes)
                np.testing.assert_array_equal(s.forces, t.forces)
        elif isinstance(x, np.ndarray):
            np.testing.assert_array_equal(x, y, err_msg=f.name)
        else:
            assert x == y, f.name


def test_the_targets_of_one_element_planned_together_are_the_plans_made_alone(monkeypatch):
    """planning._plan_each (a design's trial element, every target of its task): the one-step
    sweep from the flat strip is solved once for every target, the one-step refinements of alike
    targets run as one batch, and every plan is the one plan() makes of its target alone, field
    for field, arrays bit for bit: positions, orientations, targets of either kind together (each
    refined alone), second steps' beams, another span model, the NumPy backend. (A two-segment
    element: the same code as three, a tenth of the options.)"""
    import inspect

    from scipy.spatial.transform import Rotation

    from selaxis import planning

    el = Element.uniform(2)
    rot = Rotation.from_euler("xyz", [10.0, -20.0, 5.0], degrees=True).as_matrix()
    a, b, c, far = (20.0, 0.0, 15.0), (25.0, 5.0, -8.0), (24.0, -6.0, 10.0), (200.0, 0.0, 0.0)
    d = (36.416, -8.319, 18.354)  # its second step depends on the beam's random half
    shape_1, shape_2 = [[19.0, 0.0, 5.0], [36.0, 0.0, 14.0]], [[19.5, 2.0, -4.0], [37.0, 3.0, -11.0]]
    cases = [  # targets (position, rotation, shape), plan's settings, sweeps and refinements together
        ([(a, None, None), (b, None, None), (far, None, None)], {}, 1, 1),
        ([(c, rot, None), (b, rot, None)], {"convex": "chord"}, 1, 1),
        ([(None, None, shape_1), (None, None, shape_2)], {}, 1, 1),
        # none reached in one step: a beam and its refinement each, and each its own random draws;
        # the one-step refinements of targets of two kinds apart
        (
            [(c, rot, None), (d, rot, None), (d, None, None)],
            {"steps": 2, "budget": 5_000, "n_refine": 4},
            4,
            6,
        ),
    ]
    calls: dict[str, list[int]] = {"solve_paths": [], "_refine": []}
    for name, log in calls.items():
        real = getattr(planning, name)
        monkeypatch.setattr(
            planning, name, lambda *a, _r=real, _log=log, **k: (_log.append(1), _r(*a, **k))[1]
        )
    for backend, some in (("auto", cases), ("numpy", cases[:3])):
        monkeypatch.setenv("SELAXIS_BACKEND", backend)
        for targets, kw, sweeps, refines in some:
            alone = [plan(el, t, target_rotation=r, target_shape=sh, **kw) for t, r, sh in targets]
            for log in calls.values():
                log.clear()
            together = planning._plan_each(el, targets, **kw)
            assert (len(calls["solve_paths"]), len(calls["_refine"])) == (sweeps, refines)
            for x, y in zip(alone, together, strict=True):
                _same_plan(x, y)
    # the same settings and defaults as plan()
    mine = inspect.signature(planning._plan_each).parameters
    theirs = inspect.signature(plan).parameters
    settings = [k for k in theirs if k not in ("element", "target", "target_rotation", "target_shape")]
    assert [k for k in mine if k not in ("element", "targets")] == settings
    assert all(mine[k].default == theirs[k].default for k in settings)
    # progress follows one search: with several targets it is refused, not ignored
    with pytest.raises(InputError, match="one target.s search"):
        planning._plan_each(el, cases[0][0], progress=lambda done, total: None)
