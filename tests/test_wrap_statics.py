"""Statics with the geodesic wrap (the default convex-side model)."""

import math

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

import selaxis as sx
from selaxis.tendons import slope_convex


def test_smooth_flag_only_for_one_pulled_tendon_or_transverse(element):
    # One pulled tendon only ever descends to its concave side (the chord, whose slope is convex);
    # pulling both, a diagonal's convex-side geodesic slope is concave, so the grid is needed.
    axes = np.array([1, 2, 3])
    assert slope_convex(element, axes, np.array([4.0, 0.0])).all()
    assert slope_convex(element, axes, np.array([0.0, 4.0])).all()
    np.testing.assert_array_equal(slope_convex(element, axes, np.array([4.0, 3.0])), [False, False, True])
    np.testing.assert_array_equal(
        slope_convex(element, axes, np.array([4.0, 3.0]), "arc"), [True, True, True]
    )


@pytest.mark.parametrize("forces", [(6.0, 5.0), (5.0, 6.0), (10.0, 3.0), (4.0, 0.0), (20.0, 20.0)])
def test_single_joint_equilibrium_minimises_the_scalar_energy(element, forces):
    # The energy of joint 1 alone (others solid and unloaded contribute separately): the solver's
    # angle is the minimiser of V found by a bounded scalar search on the first downhill basin.
    eq = sx.forward_statics(element, (2, 0, 0), forces)
    lo, hi = sx.joint_limits(element, (2, 0, 0))

    def energy(t):
        return float(sx.potential_energy(element, (2, 0, 0), [t, eq.theta[1], eq.theta[2]], forces))

    side = 1.0 if eq.theta[0] >= 0 else -1.0
    bound = hi[0] if side > 0 else lo[0]
    res = minimize_scalar(
        energy, bounds=sorted((0.0, 0.999 * bound)), method="bounded", options={"xatol": 1e-12}
    )
    assert eq.theta[0] == pytest.approx(res.x, abs=1e-6)
    if forces == (20.0, 20.0):
        # Balanced at the flat strip by symmetry (no kink: equal arms), but the concave chord's
        # negative curvature outweighs k: the joint buckles, ties to the positive side.
        assert eq.theta[0] > 0.5 and energy(eq.theta[0]) < energy(0.0)
    assert eq.stable


def test_remelted_diagonal_no_longer_overshoots(element):
    # Bend a diagonal with the upper tendon, cool, re-melt it and pull the lower tendon with the
    # same force: the wrap's convex arm equals the concave one at the flat strip, so the joint
    # returns by about as much as the arc model's larger arm would exaggerate.
    for convex in ("wrap", "arc"):
        state = sx.MeltState(element, convex=convex).step((1, 0, 0), (4.0, 0.0))
        back = state.step((1, 0, 0), (0.0, 4.0))
        assert back.steps[-1].equilibrium.converged
        if convex == "wrap":
            wrap_bend = math.degrees(back.bend[0])
        else:
            arc_bend = math.degrees(back.bend[0])
    assert arc_bend < wrap_bend  # the arc pulls the joint further back (its arm a > a / sqrt 2)
