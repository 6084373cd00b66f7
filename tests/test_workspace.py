"""Workspace sweeps: the three melting modes and their figure of merit (docs/workspace.md)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from selaxis import Element, InputError, forward_statics
from selaxis._kernel import compiled_available
from selaxis.workspace import WorkspaceResult, melt_options, sweep_workspace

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
    assert res.n_configurations == 1 + 128 * N_FORCES - res.n_dropped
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
    assert res.n_configurations == 1 + 4**n * 2 * 4 - res.n_dropped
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
