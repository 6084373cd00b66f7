"""Honest flags on random elements and melt sequences (issue 7): property tests and a short fuzz.

The checks do not use the solver's own derivatives or diagnosis: residuals and minimality come
from one-sided finite differences of the public ``potential_energy`` (benchmarks/fuzz.py), limits
from the public ``joint_limits``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from hypothesis import example, given, settings
from hypothesis import strategies as st

import selaxis as sx
from conftest import random_elements
from selaxis.sequences import MeltState

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
import fuzz  # noqa: E402

#: Angle agreement of an inverse round trip (the inverse's own theta_tol), rad.
ROUND_TRIP = 1e-6


def test_short_fuzz_finds_no_false_flags():
    c = fuzz.run(n_elements=8, n_sequences=24, seed=7)
    assert c.steps > 500 and c.round_trips > 300 and c.zero_force_steps > 50
    assert c.false_converged == 0 and c.false_stable == 0 and c.outside_limits == 0, c.examples
    assert c.zero_force_moved == 0
    assert c.unreachable == 0 and c.not_returned == 0, c.examples
    assert c.bad_inputs_refused == c.bad_inputs > 0
    # Gravity and self-contact elements: nothing converged interpenetrates, contact is a minimum.
    assert c.gravity_steps > 0 and c.contact_steps > 0 and c.contact_cases > 0
    assert c.interpenetrating == 0 and c.contact_not_minimum == 0, c.examples


def test_the_fuzz_check_catches_a_wrong_answer(element):
    # The independent residual must see an equilibrium moved by a milliradian.
    eq = sx.forward_statics(element, (1, 0, 3), (4.0, 0.0))
    axes, f = np.array([[1, 0, 3]]), np.array([[4.0, 0.0]])
    limits = (eq.lower[None], eq.upper[None])
    res, tol, minimum = fuzz.fd_residual(element, axes, eq.theta[None], f, None, None, *limits)
    assert np.all(res <= tol) and minimum.all()
    res, tol, minimum = fuzz.fd_residual(element, axes, eq.theta[None] + 1e-3, f, None, None, *limits)
    assert np.all(res > tol) and not minimum.all()


forces = st.one_of(
    st.just((0.0, 0.0)),
    st.tuples(st.floats(0.0, 1000.0), st.just(0.0)),
    st.tuples(st.just(0.0), st.floats(0.0, 1000.0)),
    st.tuples(st.floats(0.0, 1000.0), st.floats(0.0, 1000.0)),
)


@settings(max_examples=40, deadline=None)
@given(
    random_elements(),
    st.lists(st.tuples(st.integers(0, 2**31 - 1), forces), min_size=2, max_size=4),
    st.sampled_from(["reference", "cast"]),
)
@example(  # found by hypothesis: 311 N folds a joint to 1.6e-7 rad, its moment arm to 6e-9 mm
    sx.Element(
        (10.0, 10.0), 10.0,
        ((sx.FoldLine.from_degrees(85.0, 10.0), sx.FoldLine.from_degrees(97.0, 11.0)),) * 2,
        (115.0,) * 2, (sx.Tendon(0.0, 1.0), sx.Tendon(0.0, -1.0)), thickness=2.0,
    ),
    [(0, (26.0, 0.0)), (0, (307.0, 0.0)), (0, (313.0, 0.0)), (0, (311.0, 0.0))],
    "reference",
)  # fmt: skip
def test_melt_sequences_on_random_elements(el, steps, memory):
    # the unconstrained residual and limits are the paper's model's (contact: the fuzz's own check)
    state = MeltState(el, memory=memory, self_contact=False)
    n = el.n_segments
    for seed, f in steps:
        axes = np.random.default_rng(seed).integers(0, el.n_candidates + 1, n)
        before = state.frozen
        rest = np.where(axes != 0, -before.bend, 0.0) if memory == "cast" else None
        state = state.step(axes, f, strict=False)
        eq = state.steps[-1].equilibrium
        f = np.asarray(f)
        if eq.converged and eq.stable:
            # Converged and stable imply a small residual (independently) and theta in its limits.
            res, tol, minimum = fuzz.fd_residual(
                el, axes[None], eq.theta[None], f[None], before, None if rest is None else rest[None],
                eq.lower[None], eq.upper[None],
            )  # fmt: skip
            assert np.all(res <= tol) and minimum.all()
            lo, hi = sx.joint_limits(el, axes, frozen=before)
            assert np.all(eq.theta >= np.minimum(lo, 0.0) - 1e-12)
            assert np.all(eq.theta <= np.maximum(hi, 0.0) + 1e-12)
        if not f.any():
            # A zero-force step keeps the frozen shape (cast: the melted joints relax to flat,
            # or spring back where a reference beyond a new limit clamps them).
            keep = before.bend
            if memory == "cast":
                lo, hi = sx.joint_limits(el, axes, frozen=before)
                beyond = (lo > 1e-13) | (hi < -1e-13)
                back = np.where(beyond, (1.0 - sx.springback_fraction(el, axes)) * before.bend, 0.0)
                keep = np.where(axes != 0, back, before.bend)
            np.testing.assert_allclose(state.bend, keep, atol=1e-12)
        if eq.converged and eq.stable and not eq.at_limit.any():
            inv = sx.inverse_statics(
                el, axes, eq.theta, frozen=before, rest=rest, nearest=False, self_contact=False
            )
            assert inv.reachable
            back = sx.forward_statics(
                el, axes, inv.forces_nonneg, frozen=before, rest=rest, self_contact=False
            )
            np.testing.assert_allclose(back.theta, eq.theta, atol=ROUND_TRIP)
            if inv.forces_unique:
                # The angles fix the forces only to their residuals over the moment arms: near a
                # full fold (arms of 1e-9 mm at 300 N) a 1e-12 N·mm residual leaves 1e-3 N open.
                arms = np.linalg.svd(sx.coupling_matrix(el, axes, eq.theta, frozen=before), compute_uv=False)
                open_n = 10.0 * (eq.residual + inv.residual) / arms.min()
                np.testing.assert_allclose(inv.forces_nonneg, f, rtol=1e-6, atol=1e-6 + open_n)
