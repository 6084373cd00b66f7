"""Scale-out on dask.distributed: a 2-worker local cluster (started and stopped here) gives the
same workspace, plans and designs as the in-process run; the helper's errors."""

from __future__ import annotations

import importlib.util
import json
import sys

import numpy as np
import pytest
from click.testing import CliRunner

import selaxis as sx
from selaxis._distributed import cluster_client, require_distributed, run_tasks
from selaxis.cli import main
from selaxis.design import design_element
from selaxis.workspace import _sweep_backend, solve_paths, sweep_workspace

#: With the design tests on one pytest-xdist worker: the cluster test reuses their search.
pytestmark = pytest.mark.xdist_group("design")

# The test extra installs dask.distributed (selaxis[cluster]); it is imported where a cluster starts,
# not here: every pytest-xdist worker imports this module to collect it.
if importlib.util.find_spec("distributed") is None:
    pytest.skip("dask.distributed is not installed (selaxis[cluster])", allow_module_level=True)


@pytest.fixture(scope="module")
def client():
    import distributed

    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=False, dashboard_address=":0"
    )
    c = distributed.Client(cluster)
    yield c
    c.close()
    cluster.close()


def _square(x):
    return x * x


def test_run_tasks_keeps_the_order_and_reports_each_task(client):
    seen = []
    out = run_tasks(_square, [(i,) for i in range(7)], client, on_done=seen.append)
    assert out == [i * i for i in range(7)]
    assert sorted(seen) == list(range(7))
    assert run_tasks(_square, [(i,) for i in range(7)], None) == out


def test_the_tasks_run_on_both_workers(client):
    from distributed import get_worker

    def where(_):
        return get_worker().address

    futures = client.map(where, range(20), pure=False)
    assert len(set(client.gather(futures))) == 2  # the cluster really has two workers


@pytest.mark.parametrize("mode", ["selective", "successive"])
def test_workspace_is_identical_on_the_cluster(client, mode):
    el = sx.Element.default()
    kw = dict(n_forces=8, steps=2, samples_per_step=300, chunk=200, seed=5)
    here, there = sweep_workspace(el, mode, **kw), sweep_workspace(el, mode, client=client, **kw)
    np.testing.assert_array_equal(here.tip, there.tip)
    np.testing.assert_array_equal(here.n_steps, there.n_steps)
    assert here.figure_of_merit == there.figure_of_merit
    assert here.orientation_cells == there.orientation_cells
    # and the chunked in-process sweep agrees with one batch to round-off
    one = sweep_workspace(el, mode, **{**kw, "chunk": 10**6})
    np.testing.assert_allclose(one.tip, here.tip, rtol=0, atol=1e-9)


def test_workspace_passes_the_convex_model_to_the_statics(client):
    el = sx.Element.default()
    kw = dict(n_forces=6, chunk=300, self_contact=False)  # the paper's sweep: each point a plain solve
    chord = sweep_workspace(el, "selective", convex="chord", client=client, **kw)
    axes, tendon = sx.melt_options(el)
    forces = np.zeros((len(axes), 6, 2))
    forces[np.arange(len(axes)), :, tendon] = 20.0 * np.arange(1, 7) / 6
    eq = sx.forward_statics(  # on the sweeps' backend (compiled where Numba is installed)
        el, axes[:, None], forces, convex="chord", strict=False, self_contact=False,
        backend=_sweep_backend(),
    )  # fmt: skip
    ok = eq.converged & eq.stable
    np.testing.assert_array_equal(chord.tip[1:], eq.tip[ok])  # the flat strip comes first
    # One tendon pulled from the flat strip stays on its concave side, where every model takes the
    # chord; the convex-side model matters once a frozen bend puts a pulled tendon on its convex
    # side, as in successive melting.
    kw2 = dict(n_forces=4, steps=2, samples_per_step=100, chunk=300)
    wrap_s = sweep_workspace(el, "successive", client=client, **kw2)
    chord_s = sweep_workspace(el, "successive", convex="chord", client=client, **kw2)
    assert wrap_s.convex == "wrap" and chord_s.convex == "chord"
    assert wrap_s.figure_of_merit != chord_s.figure_of_merit


def test_solve_paths_splits_into_tasks(client):
    el = sx.Element.default()
    axes, tendon = sx.melt_options(el)
    calls = []
    paths = solve_paths(
        el,
        axes,
        tendon,
        np.linspace(1, 10, 5),
        client=client,
        chunk=100,
        progress=lambda d, t: calls.append(d),
    )
    assert len(calls) == -(-len(axes) // 20)  # 20 paths of 5 forces per task
    assert calls[-1] == len(axes) * 5
    ref = solve_paths(el, axes, tendon, np.linspace(1, 10, 5), chunk=100)
    np.testing.assert_array_equal(paths.tip, ref.tip)


def test_plan_is_identical_on_the_cluster(client):
    el = sx.Element.default()
    quick = {"budget": 20_000, "n_refine": 8}  # the beam's size does not change what is compared
    here = sx.plan(el, (30.0, -20.0, 25.0), steps=2, **quick)
    there = sx.plan(el, (30.0, -20.0, 25.0), steps=2, client=client, **quick)
    assert here.error_mm == there.error_mm
    for a, b in zip(here.steps, there.steps, strict=True):
        np.testing.assert_array_equal(a.axes, b.axes)
        np.testing.assert_array_equal(a.forces, b.forces)


def test_design_is_identical_on_the_cluster(client, small_result):
    from test_design import SMALL_BUDGET, small_task

    here = small_result  # design_element(small_task(), budget=SMALL_BUDGET, seed=3), shared with test_design
    there = design_element(small_task(), budget=SMALL_BUDGET, seed=3, client=client)
    assert [e.variables for e in here.history] == [e.variables for e in there.history]
    assert [e.objective for e in here.history] == [e.objective for e in there.history]
    assert here.best.variables == there.best.variables
    np.testing.assert_array_equal(here.best.errors_mm, there.best.errors_mm)


def test_design_stops_at_the_same_design_on_the_cluster(client):
    """The early stop (every target reached) ends the history at the same design with or without
    a client, although the cluster scores the whole generation at once."""
    from test_design import TRUE_ANGLE_DEG, element_at, targets_of

    task = sx.Task(
        targets=targets_of(element_at(TRUE_ANGLE_DEG), [((1, 0, 0), (6.0, 0.0))]),
        space={"diagonal_angle_deg": (45.0, 80.0)},
    )
    here = design_element(task, budget=40, seed=1)
    there = design_element(task, budget=40, seed=1, client=client)
    assert here.best.all_reached and here.message == "every target within tolerance"
    assert len(here.history) < 40  # it stopped early
    assert [e.variables for e in here.history] == [e.variables for e in there.history]
    assert (
        here.n_evaluations == there.n_evaluations == len({tuple(e.variables.items()) for e in here.history})
    )
    assert here.best.variables == there.best.variables


def test_cli_workspace_with_local_workers_matches_in_process():
    args = ["workspace", "--mode", "selective", "--n-forces", "6", "--json"]
    r1 = CliRunner().invoke(main, args)
    r2 = CliRunner().invoke(main, [*args, "--workers", "2"])
    assert r1.exit_code == 0 and r2.exit_code == 0, r2.output
    assert json.loads(r1.stdout) == json.loads(r2.stdout)


def test_missing_distributed_is_a_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed now fails
    with pytest.raises(sx.MissingDependencyError, match=r"selaxis\[cluster\]"):
        require_distributed()
    with pytest.raises(sx.MissingDependencyError):
        with cluster_client(workers=2):
            pass
    with cluster_client() as c:  # no flag: in-process, nothing imported
        assert c is None


def test_bad_cluster_arguments():
    with pytest.raises(sx.InputError, match="not both"):
        with cluster_client(workers=2, scheduler="tcp://127.0.0.1:1"):
            pass
    with pytest.raises(sx.InputError, match="workers"):
        with cluster_client(workers=0):
            pass
    with pytest.raises(sx.InputError, match="client"):
        sweep_workspace(sx.Element.default(), client="tcp://127.0.0.1:1")


def test_cli_scheduler_address_matches_in_process(client):
    args = ["workspace", "--mode", "simultaneous", "--n-forces", "6", "--json"]
    r1 = CliRunner().invoke(main, args)
    r2 = CliRunner().invoke(main, [*args, "--scheduler", client.scheduler.address])
    assert r1.exit_code == 0 and r2.exit_code == 0, r2.output
    assert json.loads(r1.stdout) == json.loads(r2.stdout)


def test_unreachable_scheduler_is_a_clear_error():
    # Nothing listens on port 1: the client retries until the timeout and gives the same error
    # after 0.25 s as after 1 s (the test's worker sat idle for the rest of the second).
    with pytest.raises(sx.ClusterError, match="cannot connect"):
        with cluster_client(scheduler="tcp://127.0.0.1:1", timeout=0.25):
            pass


@pytest.mark.parametrize("timeout", [float("nan"), -1.0, 0.0, "10"])
def test_a_bad_timeout_is_an_input_error_not_a_cluster_error(timeout):
    # (InputError is a ValueError, which the connection would otherwise turn into a ClusterError)
    for where in ({"scheduler": "tcp://127.0.0.1:1"}, {}):
        with pytest.raises(sx.InputError, match=r"^timeout must be a finite positive number \(s\)"):
            with cluster_client(**where, timeout=timeout):
                pass
