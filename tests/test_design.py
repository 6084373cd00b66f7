"""Design search: targets made by a 62 deg element are reached by the designed element, not by the
paper's; reproducible for a seed; the task file, the TOML written back, the CLI and the figure."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

import selaxis as sx
from conftest import SOLVED
from selaxis._config import element_from_toml
from selaxis.cli import main
from selaxis.design import (
    Design,
    DesignResult,
    Target,
    Task,
    _build,
    _pareto,
    _Space,
    design_element,
    design_figure,
)
from selaxis.geometry import K_DIAGONAL_MELTED, K_TRANSVERSE_MELTED, FoldLine
from selaxis.io import element_to_toml

#: One pytest-xdist worker runs every design test (and the cluster's): they share the searches.
pytestmark = pytest.mark.xdist_group("design")

TRUE_ANGLE_DEG = 62.0
#: (axes, forces) of the one-step targets, made on the 62 deg element.
CASES = [((1, 0, 0), (6.0, 0.0)), ((2, 0, 3), (5.0, 0.0)), ((0, 1, 2), (0.0, 8.0)), ((1, 2, 0), (7.0, 0.0))]


def element_at(angle_deg: float) -> sx.Element:
    group = (
        FoldLine.from_degrees(angle_deg, K_DIAGONAL_MELTED),
        FoldLine.from_degrees(-angle_deg, K_DIAGONAL_MELTED),
        FoldLine.from_degrees(90.0, K_TRANSVERSE_MELTED),
    )
    return sx.Element.uniform(3, candidates=group)


def targets_of(element: sx.Element, cases=CASES) -> tuple[Target, ...]:
    return tuple(Target(sx.forward_statics(element, a, f).tip_position) for a, f in cases)


@pytest.fixture(scope="module")
def angle_task() -> Task:
    return Task(targets=targets_of(element_at(TRUE_ANGLE_DEG)), space={"diagonal_angle_deg": (45.0, 80.0)})


@pytest.fixture(scope="module")
def angle_result(angle_task) -> DesignResult:
    return design_element(angle_task, budget=60, seed=0)


#: The budget of the small search (population 5, half the budget, and one more generation).
SMALL_BUDGET = 10


def small_task() -> Task:
    """One target, two variables: a search that runs its whole budget (no early stop: the force
    is weighed too)."""
    cases = [((0, 1, 2), (0.0, 8.0))]
    return Task(
        targets=targets_of(element_at(TRUE_ANGLE_DEG), cases),
        space={"diagonal_angle_deg": (45.0, 80.0), "tendon_offset": (2.0, 3.0)},
        force_weight=0.01,
    )


def test_designed_element_reaches_targets_the_paper_element_misses(angle_task, angle_result):
    best = angle_result.best
    assert best.all_reached
    assert np.all(best.errors_mm <= angle_task.tolerance_mm)
    assert abs(best.variables["diagonal_angle_deg"] - TRUE_ANGLE_DEG) < 1.0
    # independent check: replay every plan on the designed element through MeltState
    for t, p, err in zip(angle_task.targets, best.plans, best.errors_mm, strict=True):
        tip = p.replay(best.element).steps[-1].poses.tip[:3, 3]  # under the last step's load
        assert np.linalg.norm(tip - t.position) == pytest.approx(err, abs=SOLVED)
    # the paper's element (45 deg diagonals) misses every target
    paper = [
        sx.plan(sx.Element.default(), t.position, tol=angle_task.tolerance_mm).error_mm
        for t in angle_task.targets
    ]
    assert min(paper) > angle_task.tolerance_mm


def test_history_and_budget(angle_result):
    assert 0 < angle_result.n_evaluations <= len(angle_result.history) <= 60
    best = min(angle_result.history, key=lambda e: e.objective)
    assert best.variables == angle_result.best.variables
    np.testing.assert_array_equal(best.errors_mm, angle_result.best.errors_mm)
    # recomposed from the plans themselves: no force or workspace term, equal target weights
    plans = angle_result.best.plans
    np.testing.assert_array_equal(angle_result.best.errors_mm, [p.error_mm for p in plans])
    assert angle_result.best.objective == pytest.approx(np.mean([p.error_mm for p in plans]), rel=1e-12)
    assert angle_result.evaluations_per_second > 0


def test_reproducible_for_a_seed(small_result):
    a, b = small_result, design_element(small_task(), budget=SMALL_BUDGET, seed=3)
    c = design_element(small_task(), budget=SMALL_BUDGET, seed=4)
    assert [e.variables for e in a.history] == [e.variables for e in b.history]
    assert [e.objective for e in a.history] == [e.objective for e in b.history]
    assert a.best.variables == b.best.variables
    assert [e.variables for e in a.history] != [e.variables for e in c.history]
    assert len(a.history) == SMALL_BUDGET  # population 5 (half the budget) and one more generation


def test_pareto_is_the_non_dominated_set(small_result):
    res = small_result
    pts = {
        tuple(sorted(e.variables.items())): (float(np.mean(e.errors_mm)), e.max_force)
        for e in res.history
        if e.feasible
    }
    front = {tuple(sorted(e.variables.items())) for e in res.pareto}
    for key, (err, force) in pts.items():
        beaten = any(e2 <= err and f2 <= force and (e2 < err or f2 < force) for e2, f2 in pts.values())
        assert (key in front) == (not beaten)
    assert _pareto(res.history, False) == res.pareto


def test_space_integer_and_fixed_variables():
    task = Task(
        targets=(Target(np.array([50.0, 0.0, 10.0])),),
        space={"segments": (2.0, 5.0), "diagonal_angle_deg": (60.0, 60.0), "segment_length": (15.0, 25.0)},
    )
    space = _Space.of(task)
    assert space.names == ("segments", "segment_length")
    assert space.integer.tolist() == [True, False]
    v = space.values(np.array([3.6, 17.5]))
    assert v == {"diagonal_angle_deg": 60.0, "segments": 4, "segment_length": 17.5}
    el = _build(sx.Element.default(), v)
    assert el.n_segments == 4 and el.segment_lengths == (17.5,) * 4
    assert math.degrees(el.candidates[0][0].angle) == pytest.approx(60.0)
    assert math.degrees(el.candidates[0][1].angle) == pytest.approx(120.0)


def test_per_segment_lengths_and_tendon_offset():
    task = Task(
        targets=(Target(np.array([50.0, 0.0, 10.0])),),
        space={"segment_length": ((15.0, 25.0), (18.0, 22.0)), "tendon_offset": (1.5, 3.0)},
    )
    space = _Space.of(task)
    assert space.names == ("segment_length_1", "segment_length_2", "tendon_offset")
    el = _build(sx.Element.default(), space.values(np.array([24.0, 21.0, 2.0])))
    assert el.segment_lengths == (24.0, 21.0)
    assert [t.z for t in el.tendons] == [2.0, -2.0]
    np.testing.assert_array_equal(el.fixation_points[0, :, 0], [0.0, 24.0, 45.0])
    # a 45 deg diagonal leaves a 19 mm segment of the 20 mm wide strip: infeasible, not planned
    from selaxis.design import _evaluate

    e = _evaluate(task, sx.Element.default(), space, np.array([24.0, 19.0, 2.0]))
    assert not e.feasible and e.objective > 1e4 and np.isnan(e.errors_mm).all()


def test_infeasible_space_is_an_error():
    # a 60 deg diagonal leaves a 10 mm segment of a 20 mm wide strip (needs >= 63.4 deg)
    task = Task(
        targets=(Target(np.array([20.0, 0.0, 5.0])),),
        space={"diagonal_angle_deg": (50.0, 60.0), "segment_length": (10.0, 10.0)},
    )
    with pytest.raises(sx.InputError, match="feasible"):
        design_element(task, budget=8)


def test_element_toml_round_trip(tmp_path, angle_result):
    el = angle_result.best.element
    path = tmp_path / "best.toml"
    path.write_text(element_to_toml(el))
    back = element_from_toml(path)
    assert back.segment_lengths == el.segment_lengths and back.tendons == el.tendons
    np.testing.assert_allclose(back.fold_angles, el.fold_angles, rtol=0, atol=1e-14)
    np.testing.assert_array_equal(back.stiffness_table, el.stiffness_table)
    eq1 = sx.forward_statics(el, (1, 2, 3), (5.0, 0.0))
    eq2 = sx.forward_statics(back, (1, 2, 3), (5.0, 0.0))
    np.testing.assert_allclose(eq1.tip_position, eq2.tip_position, atol=SOLVED)
    # Everything physical survives the file: density, solid validity and the stiffness spread.
    import dataclasses

    heavy = dataclasses.replace(
        el, density=1500.0, solid_validity=0.3, solid_stiffness_std=(11.0,) * el.n_segments
    )
    path.write_text(element_to_toml(heavy))
    back = element_from_toml(path)
    assert back.density == 1500.0 and back.solid_validity == pytest.approx(0.3)
    assert back.solid_stiffness_std == heavy.solid_stiffness_std


def test_task_file_example_and_errors(tmp_path):
    task = Task.from_toml("examples/task.toml")
    assert task.steps == 1 and task.tolerance_mm == 0.5 and len(task.targets) == 4
    assert task.space == {"diagonal_angle_deg": (45.0, 80.0)}
    bad = tmp_path / "bad.toml"
    bad.write_text("[[target]]\nposition = [1, 2, 3]\n[space]\nangle = [1, 2]\n")
    with pytest.raises(sx.ElementFileError, match="angle"):
        Task.from_toml(bad)
    bad.write_text("[[target]]\nposition = [1, 2]\n[space]\ndiagonal_angle_deg = [50, 60]\n")
    with pytest.raises(sx.ElementFileError, match="position"):
        Task.from_toml(bad)
    bad.write_text("[[target]]\nposition = [1, 2, 3]\n[space]\ndiagonal_angle_deg = [60, 50]\n")
    with pytest.raises(sx.ElementFileError, match="lo <= hi"):
        Task.from_toml(bad)
    bad.write_text("[space]\ndiagonal_angle_deg = [50, 60]\n")
    with pytest.raises(sx.ElementFileError, match="target"):
        Task.from_toml(bad)
    bad.write_text(
        "[[target]]\nposition = [1, 2, 3]\n[space]\nsegments = [2, 4]\n"
        "segment_length = [[10, 20], [10, 20]]\n"
    )
    with pytest.raises(sx.ElementFileError, match="fixed at 2"):
        Task.from_toml(bad)


def test_bad_arguments(angle_task):
    with pytest.raises(sx.InputError, match="unknown variable 'angle'"):
        Task(targets=angle_task.targets, space={"angle": (45.0, 80.0)})
    with pytest.raises(sx.InputError, match="targets"):
        Task(targets=(), space={"diagonal_angle_deg": (45.0, 80.0)})
    with pytest.raises(sx.InputError, match="budget"):
        design_element(angle_task, budget=0)
    with pytest.raises(sx.InputError, match="budget must be at least 5"):
        design_element(angle_task, budget=4)
    with pytest.raises(sx.InputError, match="seed"):
        design_element(angle_task, seed=-1)
    with pytest.raises(sx.InputError, match="base"):
        design_element(angle_task, base="paper")
    with pytest.raises(sx.InputError, match="client"):
        design_element(angle_task, client=object())


def test_figure_draws_every_target(angle_result):
    fig = design_figure(angle_result)
    ax0, ax1 = fig.axes
    assert len(ax0.lines[0].get_xdata()) == len(angle_result.history)
    crosses = [ln for ln in ax1.lines if ln.get_marker() == "x" and len(ln.get_xdata())]
    assert len(crosses) == len(angle_result.best.plans)
    for ln, p in zip(crosses, angle_result.best.plans, strict=True):
        assert (ln.get_xdata()[0], ln.get_ydata()[0]) == (p.target[0], p.target[2])
    import matplotlib.pyplot as plt

    plt.close(fig)


def write_small_task(path) -> None:
    tips = [t.position for t in targets_of(element_at(TRUE_ANGLE_DEG), CASES[:2])]
    text = "[task]\nsteps = 1\n" + "".join(
        f"[[target]]\nposition = [{', '.join(repr(float(v)) for v in p)}]\n" for p in tips
    )
    path.write_text(text + "[space]\ndiagonal_angle_deg = [55.0, 70.0]\n")


def test_cli_design_json_and_element_file(tmp_path):
    task = tmp_path / "task.toml"
    write_small_task(task)
    out = tmp_path / "best.toml"
    r = CliRunner().invoke(main, ["design", str(task), "--budget", "24", "--json", "-o", str(out)])
    assert r.exit_code == 0, r.output
    data = json.loads(r.stdout)
    assert data["all_reached"] is True
    assert len(data["targets"]) == 2 and all(t["reached"] for t in data["targets"])
    assert all(t["plan"]["steps"] for t in data["targets"])
    angle = data["variables"]["diagonal_angle_deg"]
    assert abs(angle - TRUE_ANGLE_DEG) < 2.0
    # the units scheme of every command: a unit suffix (wall_s as simulate's and demo's) or listed
    assert data["wall_s"] > 0 and data["units"]["wall_s"] == "s" and "seconds" not in data
    assert all("max_force_N" in e for e in data["pareto"]) and data["units"]["tolerance_mm"] == "mm"
    # the written element loads with --element and reaches the first target's plan
    step = data["targets"][0]["plan"]["steps"][0]
    r2 = CliRunner().invoke(
        main,
        [
            "forward",
            "--element",
            str(out),
            "--axes",
            ",".join(str(a) for a in step["axes"]),
            "--forces",
            ",".join(repr(f) for f in step["forces"]),
            "--json",
        ],
    )
    assert r2.exit_code == 0, r2.output
    tip = np.array(json.loads(r2.stdout)["tip"]["position"])
    np.testing.assert_allclose(tip, data["targets"][0]["plan"]["tip"]["position"], atol=SOLVED)


def test_cli_design_errors(tmp_path):
    r = CliRunner().invoke(main, ["design", str(tmp_path / "none.toml")])
    assert r.exit_code == 2 and r.output.startswith("selaxis: error:") and "Traceback" not in r.output
    task = tmp_path / "task.toml"
    write_small_task(task)
    r = CliRunner().invoke(main, ["design", str(task), "--workers", "2", "--scheduler", "tcp://x:1"])
    assert r.exit_code == 2 and "not both" in r.output
    r = CliRunner().invoke(main, ["design", str(task), "-o", "best.txt"])
    assert r.exit_code == 2 and ".toml" in r.output


def test_design_result_types(angle_result):
    assert isinstance(angle_result.best, Design)
    assert angle_result.best.reached.dtype == bool


def test_integer_segment_count_is_searched_as_an_integer():
    two = sx.Element.uniform(2)
    target = Target(sx.forward_statics(two, (3, 3), (5.0, 0.0)).tip_position)
    task = Task(targets=(target,), space={"segments": (2.0, 4.0)})
    calls = []
    res = design_element(task, budget=8, seed=1, progress=lambda d, t: calls.append((d, t)))
    counts = {e.variables["segments"] for e in res.history}
    assert counts <= {2, 3, 4} and all(isinstance(c, int) for c in counts)
    assert res.best.element.n_segments == res.best.variables["segments"]
    assert res.best.all_reached
    assert calls and calls[-1][1] == 8 and all(d <= 8 for d, _ in calls)
    assert len(res.history) <= 8


def test_force_and_workspace_terms_of_the_objective():
    from selaxis.design import _evaluate
    from selaxis.workspace import sweep_workspace

    task = Task(
        targets=targets_of(element_at(TRUE_ANGLE_DEG), CASES[:2]),
        space={"diagonal_angle_deg": (45.0, 80.0)},
        force_weight=0.1,
        workspace_weight=0.5,
    )
    space = _Space.of(task)
    e = _evaluate(task, sx.Element.default(), space, np.array([TRUE_ANGLE_DEG]))
    el = element_at(TRUE_ANGLE_DEG)
    plans = [sx.plan(el, t.position) for t in task.targets]
    voxels = sweep_workspace(el, "selective").figure_of_merit
    assert e.voxels == voxels
    assert e.max_force == pytest.approx(max(p.total_force for p in plans), abs=1e-12)
    expected = np.mean([p.error_mm for p in plans]) + 0.1 * e.max_force - 0.5 * voxels / 1000
    assert e.objective == pytest.approx(expected, abs=1e-12)


def segment_ends(element: sx.Element, axes, forces) -> np.ndarray:
    """Mid-line points at X_1 .. X_N: body k carries the reference point (X_k, 0, 0)."""
    eq = sx.forward_statics(element, axes, forces)
    bodies = sx.forward_kinematics(element, axes, eq.theta).bodies
    x = element.boundaries[1:]
    return np.array([bodies[k + 1] @ np.array([x[k], 0.0, 0.0, 1.0]) for k in range(len(x))])[:, :3]


def test_shape_target_is_designed_and_checked():
    shape = segment_ends(element_at(TRUE_ANGLE_DEG), (1, 0, 3), (5.0, 0.0))
    task = Task(targets=(Target(shape[-1], shape=shape),), space={"diagonal_angle_deg": (50.0, 75.0)})
    res = design_element(task, budget=16, seed=0)
    assert res.best.all_reached
    assert res.best.plans[0].shape_error_mm <= task.tolerance_mm
    assert abs(res.best.variables["diagonal_angle_deg"] - TRUE_ANGLE_DEG) < 2.0
    searched = Task(targets=task.targets, space={"segments": (2.0, 4.0)})
    with pytest.raises(sx.InputError, match="segment count fixed"):
        design_element(searched, budget=8)


def test_pose_target_reached_with_its_orientation():
    eq = sx.forward_statics(element_at(TRUE_ANGLE_DEG), (2, 0, 3), (5.0, 0.0))
    task = Task(
        targets=(Target(eq.tip_position, rotation=eq.tip[:3, :3]),),
        space={"diagonal_angle_deg": (50.0, 75.0)},
    )
    res = design_element(task, budget=16, seed=0)
    p = res.best.plans[0]
    assert res.best.all_reached and p.orientation_error_rad <= task.angle_tolerance
    # the orientation error measured independently: the angle of R_tip^T R_target
    R = p.tip[:3, :3].T @ eq.tip[:3, :3]
    angle = np.arccos(np.clip((np.trace(R) - 1) / 2, -1.0, 1.0))
    assert angle == pytest.approx(p.orientation_error_rad, abs=1e-6)
    assert res.best.errors_mm[0] == pytest.approx(p.error_mm + 20.0 * p.orientation_error_rad, abs=1e-12)


def test_task_physics_reaches_the_planner(tmp_path):
    """[task] convex and gravity are the model every plan of the search is made with."""
    f = tmp_path / "task.toml"
    f.write_text(
        '[task]\nconvex = "arc"\ngravity = [0, 0, -9.81]\n[[target]]\nposition = [30.0, 0.0, 30.0]\n'
    )
    task = sx.Task.from_toml(f)
    assert task.convex == "arc" and task.gravity == (0.0, 0.0, -9.81)
    from selaxis.design import _plans

    (p,) = _plans(task, sx.Element.default())
    assert p.convex == "arc" and p.gravity == (0.0, 0.0, -9.81)
    f.write_text('[task]\nconvex = "bogus"\n[[target]]\nposition = [30.0, 0.0, 30.0]\n')
    with pytest.raises(sx.ElementFileError, match="convex"):
        sx.Task.from_toml(f)


def _task(**kwargs) -> Task:
    return Task(targets=(Target(np.array([50.0, 0.0, 10.0])),), **kwargs)


#: (what a Python caller passes, the same in a task file, the message both get)
_SAME_CHECKS = [
    (lambda: Target(np.zeros(3), weight=np.nan), "[[target]]\nposition = [50, 0, 10]\nweight = nan\n",
     "weight must be a finite positive number, got nan"),
    (lambda: Target(np.zeros(3), weight=-1), "[[target]]\nposition = [50, 0, 10]\nweight = -1\n",
     "weight must be a finite positive number, got -1"),
    (lambda: _task(force_weight=np.nan), "[objectives]\nforce = nan\n",
     r"force_weight \(\[objectives\] force\) must be a finite number >= 0 \(mm/N\), got nan"),
    (lambda: _task(workspace_weight=-1), "[objectives]\nworkspace = -1\n",
     r"workspace_weight \(\[objectives\] workspace\) must be a finite number >= 0 \(mm\), got -1"),
    (lambda: _task(space={"diagonal_angle_deg": [80, 45]}), "[space]\ndiagonal_angle_deg = [80, 45]\n",
     r"space: diagonal_angle_deg must be \[lo, hi\] with lo <= hi \(numbers\), got \[80, 45\]"),
    (lambda: _task(space={"diagonal_angle_deg": [np.nan, 45]}), "[space]\ndiagonal_angle_deg = [nan, 45]\n",
     r"space: diagonal_angle_deg must be \[lo, hi\] with lo <= hi \(numbers\), got \[nan, 45\]"),
    (lambda: _task(space={"segments": [2.5, 4]}), "[space]\nsegments = [2.5, 4]\n",
     r"space: segments must be \[lo, hi\] with lo <= hi \(whole numbers\), got \[2.5, 4\]"),
    (lambda: _task(space={"segments": [0, 4]}), "[space]\nsegments = [0, 4]\n",
     r"space: segments must be at least 1, got \[0, 4\]"),
    (lambda: _task(force_max=1e9), "[task]\nforce_max = 1e9\n", r"force_max must be at most 1e\+06 N"),
    (lambda: _task(steps=0), "[task]\nsteps = 0\n", "steps must be a whole number >= 1, got 0"),
]  # fmt: skip


#: How a task file names the constructor's arguments (its table and key), in the regex of a message.
_FILE_WORDS = (
    (r"force_weight \(\[objectives\] force\)", r"\[objectives\] force"),
    (r"workspace_weight \(\[objectives\] workspace\)", r"\[objectives\] workspace"),
    ("space: ", r"\[space\] "),
    ("force_max", r"\[task\] force_max"),
    ("steps", r"\[task\] steps"),
)


@pytest.mark.parametrize(("make", "toml", "message"), _SAME_CHECKS)
def test_a_task_built_in_python_is_checked_as_its_file_is(tmp_path, make, toml, message):
    with pytest.raises(sx.InputError, match=f"^{message}"):
        make()
    text = toml if "[[target]]" in toml else "[[target]]\nposition = [50, 0, 10]\n" + toml
    path = tmp_path / "task.toml"
    path.write_text(text + ("" if "[space]" in toml else "[space]\ndiagonal_angle_deg = [50, 60]\n"))
    # the same check and words, the argument named as the file writes it ([task] steps, ...)
    in_file = next(
        (key + message[len(name) :] for name, key in _FILE_WORDS if message.startswith(name)), message
    )
    with pytest.raises(sx.ElementFileError, match=f"^{path}: (target\\[0\\]: )?{in_file}"):
        Task.from_toml(path)


def test_a_tasks_bounds_are_kept_not_swapped():
    assert _task(space={"segments": (2.0, 4.0)}).space == {"segments": (2.0, 4.0)}
    per_segment = _task(space={"segment_length": ((15, 25), (18, 22))}).space
    assert per_segment == {"segments": (2.0, 2.0), "segment_length": ((15.0, 25.0), (18.0, 22.0))}
