"""The interpenetration check's fast paths give the answer of the full separating-axis values.

The compiled yes/no check (:func:`selaxis.contact.interpenetrating`, compiled) stops at a case's
first interpenetrating pair, at a pair's first separating axis and tries the top faces' normals
unplaced: each answer is checked here against the NumPy separating-axis test's phi (an independent
implementation) and the compiled phi at the same threshold, on random shapes that often pass
through themselves, with frozen references, single cases and threaded batches.
"""

import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import selaxis as sx
from conftest import random_axes, random_elements
from selaxis import _contact_jit, contact
from selaxis.contact import CONTACT_TOL, _all_pairs, _pair_column, interpenetrating, pair_separations
from selaxis.kinematics import _joint_rotations
from selaxis.workspace import _ONSET_STEPS, _contact_onset, melt_options, solve_paths, sweep_statics


def _shapes(el, rng, m, force_max=20.0):
    """m random equilibria of the paper's model (forces up to force_max N: many curl through
    themselves) and a frozen reference (30 % of each shape)."""
    axes = random_axes(rng, el, (m,))
    forces = rng.uniform(0.0, force_max, (m, el.n_tendons))
    theta = sx.forward_statics(el, axes, forces, strict=False, self_contact=False).theta
    fz = sx.FrozenShape(_joint_rotations(el, axes, 0.3 * theta), 0.3 * theta)
    return axes, theta, fz


def _numpy_verdict(el, axes, theta, frozen):
    fz = None if frozen is None else frozen.flattened((len(axes),))
    sep = pair_separations(el, axes, theta, fz, kind="numpy")
    return (sep < -CONTACT_TOL * el.length).any(-1)


@pytest.mark.parametrize("n_segments", [3, 6])
def test_compiled_verdict_equals_the_separating_axis_values(n_segments, rng):
    el = sx.Element.uniform(n_segments)
    axes, theta, fz = _shapes(el, rng, 600)
    for frozen in (None, fz):
        flat = None if frozen is None else frozen.flattened((len(axes),))
        fast = interpenetrating(el, axes, theta, flat, "compiled")
        ref = _numpy_verdict(el, axes, theta, frozen)
        np.testing.assert_array_equal(fast, ref)
        phi = pair_separations(el, axes, theta, flat, kind="compiled")
        np.testing.assert_array_equal(fast, (phi < -CONTACT_TOL * el.length).any(-1))
        assert 0.05 < ref.mean() < 0.95  # both answers are well represented


def test_threaded_and_single_calls_give_the_batch_verdict(rng):
    el = sx.Element.uniform(4)
    m = _contact_jit.PARALLEL_CASES + 37  # the threaded kernel, a block left over
    axes, theta, _ = _shapes(el, rng, m)
    batch = interpenetrating(el, axes, theta, None, "compiled")
    np.testing.assert_array_equal(batch, _numpy_verdict(el, axes, theta, None))
    assert batch.any() and not batch.all()
    # one case at a time, through the default kind (the compiled check is loaded by now)
    assert contact._check_warm()
    some = np.flatnonzero(batch)[:5].tolist() + np.flatnonzero(~batch)[:5].tolist()
    for i in some:
        one = interpenetrating(el, axes[i : i + 1], theta[i : i + 1], None)
        assert one.shape == (1,) and one[0] == batch[i]


@settings(max_examples=15, deadline=None)
@given(random_elements(), st.integers(0, 2**31))
def test_verdicts_agree_on_random_elements(el, seed):
    rng = np.random.default_rng(seed)
    axes, theta, fz = _shapes(el, rng, 40)
    for frozen in (None, fz):
        flat = None if frozen is None else frozen.flattened((len(axes),))
        np.testing.assert_array_equal(
            interpenetrating(el, axes, theta, flat, "compiled"), _numpy_verdict(el, axes, theta, frozen)
        )


def test_pair_columns_follow_the_pair_order():
    for n_bodies in range(2, 13):
        pairs = _all_pairs(n_bodies)
        expected = [(a, b) for a in range(n_bodies) for b in range(a + 2, n_bodies)]
        assert [tuple(p) for p in pairs.tolist()] == expected
        np.testing.assert_array_equal(_pair_column(pairs[:, 0], pairs[:, 1], n_bodies), np.arange(len(pairs)))


def test_onset_is_the_bisection_solved_at_its_last_contact_free_force():
    """The onset kept from the bisection (no second solve of its lower end) is the shape a fresh
    solve gives at the bracket's lower end, found here by an independent bisection."""
    el = sx.Element.default()
    axes, tendon = melt_options(el)
    levels = np.array([5.0, 10.0, 15.0, 20.0])
    statics = {"convex": "wrap", "gravity": None, "self_contact": True, "contact_limited": "drop"}
    paths = solve_paths(el, axes, tendon, levels, onset=True)
    plain = solve_paths(el, axes, tendon, levels)
    rows = np.flatnonzero(plain.contact.any(axis=1))
    assert rows.size > 10
    first = plain.contact[rows].argmax(axis=1)
    lo = np.where(first > 0, levels[np.maximum(first - 1, 0)], 0.0)
    hi = levels[first]

    def through(r, f):
        force = np.zeros((len(r), 1, el.n_tendons))
        force[np.arange(len(r)), 0, tendon[r]] = f
        eq, ok, contact_ = sweep_statics(el, axes[r, None], force, None, **statics)
        return eq, ok, contact_

    for _ in range(_ONSET_STEPS):
        mid = 0.5 * (lo + hi)
        hit = through(rows, mid)[2][:, 0]
        lo, hi = np.where(hit, lo, mid), np.where(hit, mid, hi)
    eq, ok, hit = through(rows, lo)
    np.testing.assert_allclose(paths.theta[rows, first], eq.theta[:, 0], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(paths.valid[rows, first], ok[:, 0] & ~hit[:, 0])
    assert not paths.contact[rows, first].any()
    # elsewhere the paths are the sweep's own levels
    keep = np.ones(paths.valid.shape, bool)
    keep[rows, first] = False
    np.testing.assert_array_equal(paths.theta[keep], plain.theta[keep])


def test_onset_of_a_path_in_contact_from_its_first_level():
    """A bracket from force 0 that never moves (contact at every force tried) ends at the shape
    solved at force 0: the flat strip."""
    el = sx.Element.default()
    calls = []

    def solve(rows, f):
        calls.append(f.copy())
        eq = sx.forward_statics(el, np.zeros((len(rows), 1, 3), np.int64), np.zeros((len(rows), 1, 2)))
        through = np.asarray(f)[:, None] > 0  # contact at any force above 0
        return eq, np.ones_like(through), through

    force = np.array([[1.0, 2.0]])
    eq = sx.forward_statics(el, np.ones((1, 2, 3), np.int64), np.array([[[1.0, 0], [2.0, 0]]]))
    contact_ = np.array([[True, True]])
    tip, theta, usable, hit = _contact_onset(solve, force, eq, np.ones((1, 2), bool), contact_)
    assert len(calls) == _ONSET_STEPS + 1 and calls[-1][0] == 0.0
    np.testing.assert_array_equal(theta[0, 0], np.zeros(3))
    assert not hit[0, 0] and hit[0, 1] and usable[0, 0]


def test_threaded_and_serial_check_have_their_own_cache_entries():
    """One body compiled two ways under two names: Numba's disk cache names an index file by the
    function's module, qualified name and first line (not by ``parallel``), so each variant has
    a file of its own and a small batch can never load the threaded code from the cache."""
    serial, threaded = _contact_jit.run_serial, _contact_jit.run_parallel
    assert serial.py_func.__code__ is threaded.py_func.__code__  # the same body, not a copy
    assert threaded.targetoptions.get("parallel") is True and not serial.targetoptions.get("parallel")
    index = [fn._cache._cache_file._index_path for fn in (serial, threaded)]
    assert index[0] != index[1]
    assert os.path.dirname(index[0]) == os.path.dirname(index[1])
    assert "_run_serial-" in os.path.basename(index[0]) and "_run_parallel-" in os.path.basename(index[1])


def test_a_small_batch_runs_no_threaded_code():
    """A fresh process that checks a few cases runs the serial code: Numba's threading layer is
    never started (the threaded variant's code, compiled or loaded from the cache, would start
    it)."""
    code = (
        "import numpy as np, numba, selaxis as sx\n"
        "from selaxis import contact, _contact_jit\n"
        "el = sx.Element.default()\n"
        "ax = np.array([[3, 2, 2], [1, 1, 3]]); th = np.array([[1.5, 1.2, 1.4], [0.1, 0.2, 0.3]])\n"
        "contact.interpenetrating(el, ax, th, None, 'compiled')\n"
        "assert _contact_jit.run_serial.signatures and not _contact_jit.run_parallel.signatures\n"
        "try:\n"
        "    print(numba.threading_layer())\n"
        "except ValueError:\n"
        "    print('no threads')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "no threads", out.stdout + out.stderr
