"""Workspace sweeps: the three melting modes and their figure of merit (docs/workspace.md)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from selaxis import Element, InputError, forward_statics, plan
from selaxis._kernel import compiled_available
from selaxis.contact import CONTACT_TOL, body_separation
from selaxis.sequences import MeltState
from selaxis.workspace import WorkspaceResult, melt_options, solve_paths, sweep_workspace

N_FORCES = 8


@pytest.fixture(scope="module")
def el() -> Element:
    return Element.default()


@pytest.fixture(scope="module")
def sweeps(el) -> dict[str, WorkspaceResult]:
    kw = {"n_forces": N_FORCES}
    return {
        "simultaneous": sweep_workspace(el, "simultaneous", **kw),
        "selective": sweep_workspace(el, "selective", **kw),
        "successive": sweep_workspace(el, "successive", steps=2, samples_per_step=500, **kw),
    }


def test_options_count_every_selection_and_tendon(el):
    axes, tendon = melt_options(el)
    assert axes.shape == (4**3 * 2, 3) and tendon.shape == (128,)
    assert len({(tuple(a), t) for a, t in zip(axes.tolist(), tendon.tolist(), strict=True)}) == 128
    axes_s, _ = melt_options(el, simultaneous=True)
    assert axes_s.shape == (3**3 * 2, 3) and np.all(axes_s > 0)


def test_selective_cloud_is_the_flat_strip_and_every_option_at_every_level(el, sweeps):
    res = sweeps["selective"]
    # with self-contact (default) the shapes whose bodies would interpenetrate are dropped too
    assert res.n_configurations == 1 + 128 * N_FORCES - res.n_dropped - res.n_contact
    assert res.tip.shape == (res.n_configurations, 4, 4)
    np.testing.assert_allclose(res.tip_position[0], [el.length, 0, 0], atol=1e-12)
    # spot check against a direct solve: option (1, 0, 3), tendon 1, at the top force
    eq = forward_statics(el, [1, 0, 3], [20.0, 0.0])
    assert np.min(np.linalg.norm(res.tip_position - eq.tip_position, axis=1)) < 1e-9


def test_successive_with_one_step_equals_selective(el, sweeps):
    one = sweep_workspace(el, "successive", steps=1, n_forces=N_FORCES)
    sel = sweeps["selective"]
    np.testing.assert_array_equal(one.tip, sel.tip)
    assert one.figure_of_merit == sel.figure_of_merit
    assert one.orientation_cells == sel.orientation_cells


@pytest.mark.parametrize("resolution", [1.0, 2.0, 5.0])
def test_selective_covers_at_least_simultaneous_on_the_same_grid(el, resolution):
    kw = {"n_forces": N_FORCES, "resolution": resolution}
    sim, sel = sweep_workspace(el, "simultaneous", **kw), sweep_workspace(el, "selective", **kw)
    # The simultaneous options are a subset of the selective ones, so ">=" would hold by
    # construction; the paper's claim is that leaving segments solid adds a lot: at every
    # resolution the selective cloud is well over half as large again (1.9 to 2.2 times).
    assert sel.figure_of_merit > 1.5 * sim.figure_of_merit
    assert sel.orientation_cells > sim.orientation_cells
    # A witness: only the first segment melted (diagonal), 20 N on the upper tendon. Its tip, solved
    # on its own, is in the selective cloud and far (16.5 mm) from every simultaneous tip.
    tip = forward_statics(el, [1, 0, 0], [20.0, 0.0]).tip_position
    assert np.min(np.linalg.norm(sel.tip_position - tip, axis=1)) < 1e-9
    assert np.min(np.linalg.norm(sim.tip_position - tip, axis=1)) > 10.0


def test_successive_covers_at_least_selective(sweeps):
    # Its first step is the selective sweep (">=" by construction): a second step must add to it,
    # over three times the selective voxels at 500 samples a step.
    assert sweeps["successive"].figure_of_merit > 2 * sweeps["selective"].figure_of_merit
    assert set(np.unique(sweeps["successive"].n_steps)) == {0, 1, 2}


def test_figure_of_merit_does_not_depend_on_force_sampling(el):
    # the paths are densified, so the count measures the region, not the number of samples
    coarse, fine = (sweep_workspace(el, "selective", n_forces=n).figure_of_merit for n in (10, 40))
    assert abs(coarse - fine) <= 0.05 * fine


def test_successive_sampling_is_seeded(el):
    a, b = (sweep_workspace(el, "successive", n_forces=4, samples_per_step=200, seed=s) for s in (3, 3))
    np.testing.assert_array_equal(a.tip, b.tip)
    c = sweep_workspace(el, "successive", n_forces=4, samples_per_step=200, seed=4)
    assert not np.array_equal(a.tip, c.tip)


def test_progress_reports_every_equilibrium(el):
    calls = []
    sweep_workspace(
        el,
        "successive",
        n_forces=4,
        samples_per_step=100,
        steps=3,
        progress=lambda d, t: calls.append((d, t)),
    )
    done, total = zip(*calls, strict=False)
    assert list(done) == sorted(done) and done[-1] == total[0] == (128 + 2 * 100) * 4


@pytest.mark.parametrize("n", [1, 4])
def test_other_segment_counts(n):
    res = sweep_workspace(Element.uniform(n), "selective", n_forces=4)
    assert res.n_configurations == 1 + 4**n * 2 * 4 - res.n_dropped - res.n_contact
    assert res.figure_of_merit > 0


def test_result_is_frozen_and_summarised(sweeps):
    res = sweeps["selective"]
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.mode = "x"  # type: ignore[misc]
    s = res.summary()
    assert {"mode", "metric", "figure_of_merit", "n_configurations"} <= s.keys()
    assert "2 mm voxels" in s["metric"]
    assert res.tip_rotation.shape == (res.n_configurations, 3, 3)
    np.testing.assert_allclose(np.linalg.det(res.tip_rotation), 1.0, atol=1e-9)


@pytest.mark.parametrize(
    ("kw", "word"),
    [
        ({"mode": "everything"}, "mode"),
        ({"force_max": 0.0}, "force_max"),
        ({"force_max": float("nan")}, "force_max"),
        ({"n_forces": 0}, "n_forces"),
        ({"n_forces": 2.5}, "n_forces"),
        ({"resolution": -1.0}, "resolution"),
        ({"mode": "successive", "steps": 0}, "steps"),
        ({"mode": "successive", "samples_per_step": 0}, "samples_per_step"),
        ({"self_contact": "yes"}, "self_contact"),
        ({"contact_limited": "ignore"}, "contact_limited"),
    ],
)
def test_bad_arguments_name_themselves(el, kw, word):
    with pytest.raises(InputError, match=word):
        sweep_workspace(el, **kw)


@pytest.mark.parametrize("d", [1, 2, 3])
def test_cell_counting_with_1d_keys_matches_row_unique(d):
    from selaxis.workspace import _count_distinct_rows

    rng = np.random.default_rng(d)
    for spread in (1, 3, 50, 10**6):
        cells = rng.integers(-spread, spread + 1, size=(2000, d))
        assert _count_distinct_rows(cells) == len(np.unique(cells, axis=0))
    assert _count_distinct_rows(np.zeros((0, d), dtype=np.int64)) == 0
    # ranges too large for one int64 key take the row sort, with the same count
    huge = np.array([[-(2**40), 2**40, 0], [2**40, -(2**40), 1], [-(2**40), 2**40, 0]])[:, :d]
    assert _count_distinct_rows(huge) == len(np.unique(huge, axis=0))


@pytest.mark.skipif(not compiled_available(), reason="numba is not importable")
def test_compiled_path_cells_count_what_densify_counts():
    """The fused compiled densify-and-floor counts the same voxels and direction cells as the
    NumPy reference (_densify then _count_cells), with invalid points breaking the polylines."""
    from selaxis.workspace import _count_paths

    rng = np.random.default_rng(5)
    starts, points, valid = [], [], []
    for p, f in ((40, 7), (25, 3)):
        s = np.concatenate([rng.normal(0, 20, (p, 3)), rng.normal(0, 1, (p, 3))], axis=1)
        walk = np.cumsum(rng.normal(0, 3, (p, f, 6)), axis=1) + s[:, None]
        starts.append(s)
        points.append(walk)
        valid.append(rng.random((p, f)) < 0.8)
    for resolution in (0.7, 2.0, 5.0):
        ref = _count_paths(starts, points, valid, resolution, np.radians(10.0), backend="numpy")
        got = _count_paths(starts, points, valid, resolution, np.radians(10.0), backend="compiled")
        assert got == ref and ref[0] > 10


@pytest.mark.skipif(not compiled_available(), reason="numba is not importable")
def test_workspace_is_the_same_on_either_backend(el, monkeypatch):
    kw = {"n_forces": 4, "steps": 2, "samples_per_step": 100}
    monkeypatch.setenv("SELAXIS_BACKEND", "numpy")
    ref = sweep_workspace(el, "successive", **kw)
    monkeypatch.setenv("SELAXIS_BACKEND", "compiled")
    got = sweep_workspace(el, "successive", **kw)
    assert (got.figure_of_merit, got.orientation_cells) == (ref.figure_of_merit, ref.orientation_cells)
    np.testing.assert_allclose(got.tip, ref.tip, rtol=0, atol=1e-9)


# ------------------------------------------------------------------------------ self-contact
def _every_option(el, levels):
    """Forward statics of every selective option at ``levels`` in the paper's model (P, F, ...)."""
    axes, tendon = melt_options(el)
    f = np.zeros((len(axes), len(levels), el.n_tendons))
    f[np.arange(len(axes)), :, tendon] = levels
    return axes, forward_statics(el, axes[:, None], f, self_contact=False)


def test_the_sweep_drops_exactly_the_interpenetrating_shapes(el):
    """Default sweep = the paper's sweep less the shapes whose bodies interpenetrate (counted here
    from the pair separations of the paper's equilibria), each such path ending at its contact
    onset: a shape whose bodies just touch, in place of its first dropped level."""
    n_forces = 4
    levels = 20.0 * np.arange(1, n_forces + 1) / n_forces
    paper = sweep_workspace(el, "selective", n_forces=n_forces, self_contact=False)
    drop = sweep_workspace(el, "selective", n_forces=n_forces)
    axes, eq = _every_option(el, levels)
    phi = body_separation(el, np.broadcast_to(axes[:, None], eq.theta.shape), eq.theta)
    through = (phi < -CONTACT_TOL * el.length).any(axis=(-2, -1))
    hit = np.flatnonzero(through.any(axis=1))
    assert 0 < through.sum() < through.size and paper.n_contact == 0 and eq.stable.all()
    assert drop.n_contact == int(through.sum()) - hit.size  # the first of each path: its onset
    assert (
        drop.self_contact and drop.contact_limited == "drop" and drop.summary()["n_contact"] == drop.n_contact
    )
    assert drop.n_configurations == paper.n_configurations - drop.n_contact
    # every contact-free equilibrium of the paper's sweep is in the cloud
    free = eq.tip_position[~through]
    gap = np.linalg.norm(free[:, None] - drop.tip_position[None], axis=-1).min(axis=1)
    assert gap.max() < 1e-9
    # the onsets: contact-free, the bodies within 0.05 mm of touching, between the two levels
    tendon = melt_options(el)[1]
    paths = solve_paths(el, axes[hit], tendon[hit], levels, onset=True)
    first = through[hit].argmax(axis=1)
    onset = paths.theta[np.arange(hit.size), first]
    gap = body_separation(el, axes[hit], onset).min(axis=(-2, -1))
    assert np.all(gap >= -CONTACT_TOL * el.length) and np.all(gap < 0.05)
    assert paths.valid[np.arange(hit.size), first].all()
    assert drop.figure_of_merit < paper.figure_of_merit  # the curls through itself are gone


def test_solved_paths_are_the_contact_limited_equilibria(el):
    """With contact_limited="solve" every point of a path is forward statics with self-contact:
    the same angles, bodies apart or touching (never through each other), contact where they touch."""
    axes = np.array([[3, 3, 3], [3, 3, 0], [1, 0, 3]])
    tendon = np.array([0, 0, 1])
    levels = np.array([2.0, 20.0])
    paths = solve_paths(el, axes, tendon, levels, contact_limited="solve")
    f = np.zeros((3, 2, 2))
    f[np.arange(3), :, tendon] = levels
    ref = forward_statics(el, axes[:, None], f, self_contact=True, strict=False)
    np.testing.assert_allclose(paths.theta, ref.theta, atol=1e-12)
    assert paths.valid.all()
    phi = body_separation(el, np.broadcast_to(axes[:, None], ref.theta.shape), paths.theta)
    assert phi.min() >= -CONTACT_TOL * el.length
    np.testing.assert_array_equal(paths.contact, ref.self_contact)
    assert paths.contact[0, 1] and not paths.contact[0, 0]  # the curl touches at 20 N, not at 2 N


def test_a_solved_sweep_keeps_every_shape(el):
    kw = {"n_forces": 2, "force_max": 20.0}
    solved = sweep_workspace(el, "simultaneous", contact_limited="solve", **kw)
    drop = sweep_workspace(el, "simultaneous", **kw)
    assert solved.n_configurations == 1 + 54 * 2 - solved.n_dropped
    assert solved.n_contact > 0 and drop.n_contact > 0
    assert drop.n_configurations == 1 + 54 * 2 - drop.n_dropped - drop.n_contact


def test_a_plan_never_returns_an_interpenetrating_shape(el):
    """Aimed at the tip of the paper's 20 N curl (bodies through each other): without self-contact
    the plan reaches it; with it (default) the replayed plan keeps its bodies apart."""
    target = forward_statics(el, (3, 3, 3), (20.0, 0.0), self_contact=False).tip_position
    paper = plan(el, target, self_contact=False)
    assert paper.reachable and paper.touching is None and not paper.self_contact
    real = plan(el, target)
    assert real.self_contact and real.touching is not None
    state = MeltState(el, self_contact=False)
    for st in real.steps:
        before, state = state.frozen, state.step(st.axes, st.forces)
    phi = body_separation(el, state.steps[-1].axes, state.steps[-1].theta, frozen=before)
    assert phi.min() >= -CONTACT_TOL * el.length
    np.testing.assert_allclose(real.tip, state.steps[-1].poses.tip, atol=1e-9)


def test_a_design_task_takes_self_contact(tmp_path):
    from selaxis._errors import ElementFileError
    from selaxis.design import Task

    body = "\n[[target]]\nposition = [40.0, 0.0, 20.0]\n"
    f = tmp_path / "task.toml"
    f.write_text("[task]\nsteps = 1\n" + body)
    assert Task.from_toml(f).self_contact is True
    f.write_text("[task]\nself_contact = false\n" + body)
    assert Task.from_toml(f).self_contact is False
    f.write_text('[task]\nself_contact = "no"\n' + body)
    with pytest.raises(ElementFileError, match="self_contact"):
        Task.from_toml(f)


@pytest.mark.parametrize(
    ("gravity", "convexes", "cases"),
    [(None, ("wrap", "arc", "chord"), 24), ((0.0, 0.0, -9.81), ("wrap",), 6)],
)
def test_checked_sweep_gives_the_public_statics_bits(el, gravity, convexes, cases):
    """The planner's sweep of its own checked arrays (no checks of them again) is the public
    forward statics, field by field and bit for bit, from one frozen reference and from a batch
    (with gravity fewer cases: its coupled solve runs on NumPy)."""
    from selaxis.workspace import sweep_statics

    rng = np.random.default_rng(11)
    state = MeltState(el).step((1, 2, 0), (5.0, 2.0))
    batch = state.frozen.flattened((cases,))
    axes = np.ascontiguousarray(rng.integers(0, 4, (cases, 3)), dtype=np.int64)
    forces = rng.uniform(0.0, 12.0, (cases, 2)) * (rng.random((cases, 2)) < 0.7)
    for frozen in (state.frozen, batch):
        for convex in convexes:
            statics = {"convex": convex, "gravity": gravity}
            lean = sweep_statics(el, axes, forces, frozen, **statics, checked=True)
            public = sweep_statics(el, axes, forces, frozen, **statics)
            for a, b in zip(lean[1:], public[1:], strict=True):
                assert a.tobytes() == b.tobytes()
            for f in dataclasses.fields(lean[0]):
                a, b = getattr(lean[0], f.name), getattr(public[0], f.name)
                assert type(a) is type(b) and np.asarray(a).tobytes() == np.asarray(b).tobytes(), f.name


def test_melt_options_and_the_sweep_name_their_arguments():
    with pytest.raises(InputError, match="^element must be an Element, got NoneType$"):
        melt_options(None)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="^simultaneous must be True or False, got 'no'$"):
        melt_options(Element.default(), simultaneous="no")  # type: ignore[arg-type]
    # the bound of the swept tensions is named, not the forces it would make
    with pytest.raises(InputError, match=r"^force_max must be at most 1e\+06 N"):
        sweep_workspace(Element.default(), force_max=1e7)
    # a voxel larger than the strip (1e300 mm overflowed the volume) and a cell beyond a half turn
    with pytest.raises(InputError, match=r"^resolution must be at most the element's length \(60 mm\)"):
        sweep_workspace(Element.default(), resolution=1e300)
    with pytest.raises(InputError, match=r"^angle_resolution must be at most pi rad"):
        sweep_workspace(Element.default(), angle_resolution=4.0)
