"""Path following: the feed-forward is the inverse statics in the simulated model (weight, cast
memory, convex-side spans of the state)."""

from __future__ import annotations

import numpy as np
import pytest

import selaxis as sx
from selaxis.workspace import interpenetrating

pytest.importorskip("mujoco")

EL = sx.Element.default()


def _path(axes, forces, **kw):
    return sx.forward_statics(EL, axes, forces, **kw).theta


def _at(tr, t):
    return int(np.argmin(np.abs(tr.time - t)))


def test_feedforward_carries_the_weight():
    g = (0.0, 0.0, -9.81)
    f = np.linspace(0.0, 3.0, 4)[:, None] * [1.0, 0.0]
    path = _path((3, 3, 3), f, gravity=g)
    tr = sx.follow(EL, (3, 3, 3), path, duration=0.3, hold=0.05, gravity=g, feedback=False)
    k = _at(tr, 0.3)  # the last path point (held from there)
    inv = sx.inverse_statics(EL, (3, 3, 3), path[-1], gravity=g)
    np.testing.assert_allclose(tr.feedforward[k], inv.forces_nonneg, atol=1e-6)
    # The weightless inverse asks for different tensions: the weight is in the feed-forward.
    plain = sx.inverse_statics(EL, (3, 3, 3), path[-1], nearest=False)
    assert np.abs(plain.forces_nonneg - tr.feedforward[k]).max() > 1e-3
    np.testing.assert_allclose(inv.forces_nonneg, f[-1], atol=1e-6)  # and it is the applied one


def test_feedforward_in_the_states_model():
    # Joint 1 (a diagonal) bent and cooled, then re-melted: its spring pulls toward the cast.
    state = sx.MeltState(EL, memory="cast", convex="arc").step((1, 0, 0), (3.0, 0.0))
    ax = (1, 3, 3)
    rest = state.rest(np.array(ax))
    f = np.linspace(0.0, 2.0, 3)[:, None] * [0.0, 1.0]
    path = _path(ax, f, frozen=state.frozen, convex="arc", rest=rest)
    tr = sx.follow(EL, ax, path, duration=0.2, hold=0.05, state=state, feedback=False)
    inv = sx.inverse_statics(EL, ax, path[-1], frozen=state.frozen, convex="arc", rest=rest)
    np.testing.assert_allclose(tr.feedforward[_at(tr, 0.2)], inv.forces_nonneg, atol=1e-6)
    np.testing.assert_allclose(inv.forces_nonneg, f[-1], atol=1e-6)
    # In the reference memory and the wrap model the same angles need other tensions.
    other = sx.inverse_statics(EL, ax, path[-1], frozen=state.frozen, nearest=False)
    assert np.abs(other.forces_nonneg - inv.forces_nonneg).max() > 1e-3


def test_feedforward_honours_the_states_self_contact():
    """A path of the paper's model whose last shape passes bodies through each other: refused
    under the default self-contact, followed with the applied tensions as feed-forward in a state
    with ``self_contact=False`` (the inverse statics there is the paper's model too)."""
    ax = (3, 2, 2)
    f = np.linspace(0.0, 5.6, 3)[:, None] * [1.0, 0.0]
    path = _path(ax, f, self_contact=False)
    assert interpenetrating(EL, ax, path[-1])
    with pytest.raises(sx.UnreachableError, match="passes bodies through each other"):
        sx.follow(EL, ax, path, duration=0.2, hold=0.05, feedback=False)
    state = sx.MeltState(EL, self_contact=False)
    tr = sx.follow(EL, ax, path, duration=0.2, hold=0.05, state=state, feedback=False)
    np.testing.assert_allclose(tr.feedforward[_at(tr, 0.2)], f[-1], atol=1e-6)


@pytest.mark.parametrize("convex", ["wrap", "arc", "chord"])
def test_the_controllers_tensions_are_the_public_coupling_matrices_nnls(convex, rng):
    """The control step's tensions from the state's span model made once (its derivatives at the
    desired and the measured angles at once): the same bits as coupling_matrix at each and
    SciPy's nnls, on a flat and on a frozen reference."""
    from scipy.optimize import nnls

    from selaxis.tendons import span_model
    from selaxis.tracking import _command

    frozen = sx.MeltState(EL).step((3, 0, 0), (4.0, 0.0)).frozen
    for fz in (None, frozen):
        for _ in range(5):
            axes = rng.integers(0, EL.n_candidates + 1, EL.n_segments)
            theta, th_d, omega = rng.uniform(-1.0, 1.0, (3, EL.n_segments))
            f_ff, k = rng.uniform(0.0, 5.0, 2), np.diag(sx.stiffness_matrix(EL, axes))
            got = _command(span_model(EL, axes, fz, convex), theta, omega, th_d, f_ff, k, (2.0, 0.05))
            P_d = sx.coupling_matrix(EL, axes, th_d, frozen=fz, convex=convex)
            P = sx.coupling_matrix(EL, axes, theta, frozen=fz, convex=convex)
            tau = P_d @ f_ff + 2.0 * k * (th_d - theta) - 0.05 * k * omega
            np.testing.assert_array_equal(got, nnls(P, tau)[0])
