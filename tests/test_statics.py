"""Statics both ways: closed forms, energy minima, round trips, symmetry, limits and errors."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq, minimize_scalar

import selaxis as sx
from conftest import ANGLE_TOL, BATCH_SHAPES, RECOVERED, ROUNDOFF, SOLVED, random_axes, random_elements

ROUND_TRIP_RTOL = 1e-8


def _random_one_tendon_forces(rng, shape, f_max=12.0):
    f = np.zeros(tuple(shape) + (2,))
    j = rng.integers(0, 2, size=shape)
    np.put_along_axis(f, np.asarray(j)[..., None], rng.uniform(0.5, f_max, size=tuple(shape) + (1,)), -1)
    return f


def test_paper_worked_example(element):
    eq = sx.forward_statics(element, (1, 0, 3), (4.0, 0.0))
    assert eq.converged and eq.stable and not eq.at_limit.any()
    assert eq.residual < 1e-10
    # Every joint bends up; the solid joint only a little.
    assert np.all(eq.theta > 0) and eq.theta[1] < eq.theta[0] < eq.theta[2]
    inv = sx.inverse_statics(element, (1, 0, 3), eq.theta)
    np.testing.assert_allclose(inv.forces, [4.0, 0.0], atol=RECOVERED)
    np.testing.assert_allclose(inv.forces_nonneg, [4.0, 0.0], atol=RECOVERED)
    assert inv.reachable and inv.from_reference and inv.residual < 1e-9


@pytest.mark.parametrize("shape", BATCH_SHAPES)
def test_forward_then_inverse_returns_the_forces(element, rng, shape):
    axes = random_axes(rng, element, shape)
    forces = _random_one_tendon_forces(rng, shape)
    # the paper's model both ways (inverse statics knows no contact)
    eq = sx.forward_statics(element, axes, forces, self_contact=False)
    assert eq.theta.shape == tuple(shape) + (3,)
    assert eq.converged.shape == tuple(shape) and eq.tip.shape == tuple(shape) + (4, 4)
    free = ~eq.at_limit.any(-1)
    inv = sx.inverse_statics(element, axes, eq.theta, self_contact=False)
    np.testing.assert_allclose(inv.forces_nonneg[free], forces[free], rtol=ROUND_TRIP_RTOL, atol=SOLVED)
    assert np.all(inv.reachable[free])


def test_round_trip_many_cases(element, rng):
    axes = random_axes(rng, element, (400,))
    forces = _random_one_tendon_forces(rng, (400,), f_max=6.0)
    eq = sx.forward_statics(element, axes, forces, self_contact=False)  # the paper's model both ways
    free = ~eq.at_limit.any(-1)
    assert free.mean() > 0.9
    inv = sx.inverse_statics(element, axes[free], eq.theta[free], self_contact=False)
    np.testing.assert_allclose(inv.forces_nonneg, forces[free], rtol=ROUND_TRIP_RTOL, atol=SOLVED)
    assert inv.reachable.all() and inv.from_reference.all()
    # The paper's P^+ K theta is the same where P has full rank; where the two columns are parallel
    # (e.g. every joint alike and bent alike) it is the minimum-norm co-contraction instead.
    P = sx.coupling_matrix(element, axes[free], eq.theta[free])
    full = np.linalg.matrix_rank(P, tol=1e-6) == 2
    assert full.mean() > 0.5
    np.testing.assert_allclose(inv.forces[full], forces[free][full], rtol=ROUND_TRIP_RTOL, atol=RECOVERED)
    np.testing.assert_allclose(inv.residual_ls, 0.0, atol=RECOVERED)


def test_single_transverse_joint_closed_form():
    # One joint: k theta = f r cos((theta_fold - theta) / 2), r = |(s, a)| (a scalar equation).
    el = sx.Element.uniform(1)
    k, s, a = 21.7, 10.0, 2.5
    r, fold = math.hypot(s, a), math.pi - 2 * math.atan(a / s)
    for f in (0.5, 2.0, 4.0, 5.0):
        ref = brentq(lambda t, f=f: k * t - f * r * math.cos((fold - t) / 2), 0.0, fold)
        eq = sx.forward_statics(el, [3], [f, 0.0])
        assert eq.theta[0] == pytest.approx(ref, abs=ANGLE_TOL)
        # The lower tendon pulls the other way, around the arc: k theta = -f a.
        eq = sx.forward_statics(el, [3], [0.0, f])
        ref = brentq(lambda t, f=f: k * t + f * r * math.cos((fold + t) / 2), -fold, 0.0)
        assert eq.theta[0] == pytest.approx(ref, abs=ANGLE_TOL)


def test_transverse_joint_hits_its_fold(element):
    fold = math.pi - 2 * math.atan(0.25)
    # the paper's model (with self-contact the end bodies meet first: tests/test_contact.py)
    eq = sx.forward_statics(element, (3, 3, 3), (30.0, 0.0), self_contact=False)
    assert eq.at_limit.all() and eq.stable and eq.converged
    np.testing.assert_allclose(eq.theta, fold, atol=ROUNDOFF)
    assert eq.residual == 0.0


def test_diagonal_joint_stays_below_its_chord_minimum(element):
    theta_star = math.pi - 2 * math.atan(2.5 * math.sqrt(2) / 10)
    prev = 0.0
    for f in (5.0, 20.0, 100.0, 1000.0):
        eq = sx.forward_statics(element, (1, 1, 1), (f, 0.0))
        assert np.all(eq.theta < theta_star) and np.all(eq.theta > prev)
        prev = eq.theta[0]
    assert theta_star - prev < 0.05


@pytest.mark.parametrize("axes", [(1, 0, 3), (3, 3, 3), (2, 1, 0), (0, 0, 0)])
@pytest.mark.parametrize("forces", [(4.0, 0.0), (0.0, 7.0), (3.0, 1.0), (14.0, 0.0)])
def test_equilibrium_is_an_energy_minimum(element, axes, forces):
    # unconstrained minimality: the paper's model (a contact-limited shape is a constrained minimum)
    eq = sx.forward_statics(element, axes, forces, self_contact=False)
    lo, hi = eq.lower, eq.upper
    V0 = sx.potential_energy(element, axes, eq.theta, forces)
    assert V0 == pytest.approx(float(eq.energy), abs=ROUNDOFF)
    for i in range(3):
        for h in (1e-4, -1e-4, 1e-2, -1e-2):
            t = eq.theta.copy()
            t[i] = np.clip(t[i] + h, lo[i], hi[i])
            assert sx.potential_energy(element, axes, t, forces) >= V0 - 1e-12

        # ...and the minimum of the joint's own energy between the reference and its limit.
        def V(x, i=i):
            t = eq.theta.copy()
            t[i] = x
            return float(sx.potential_energy(element, axes, t, forces))

        side = (0.0, hi[i]) if eq.theta[i] >= 0 else (lo[i], 0.0)
        ref = minimize_scalar(V, bounds=side, method="bounded", options={"xatol": 1e-10})
        assert V(eq.theta[i]) <= ref.fun + 1e-9


def test_fixed_point_agrees_where_it_converges(element, rng):
    axes = random_axes(rng, element, (200,))
    forces = _random_one_tendon_forces(rng, (200,), f_max=3.0)
    fp = sx.forward_statics(element, axes, forces, method="fixed-point", strict=False)
    en = sx.forward_statics(element, axes, forces)
    assert fp.converged.mean() > 0.5
    np.testing.assert_allclose(fp.theta[fp.converged], en.theta[fp.converged], atol=RECOVERED)


def test_fixed_point_fails_near_the_fold(element):
    with pytest.raises(sx.ConvergenceError, match="did not converge"):
        sx.forward_statics(element, (3, 3, 3), (30.0, 0.0), method="fixed-point")
    eq = sx.forward_statics(element, (3, 3, 3), (30.0, 0.0), method="fixed-point", strict=False)
    assert not eq.converged


def test_diagonals_are_mirror_images(element, rng):
    for _ in range(10):
        f = _random_one_tendon_forces(rng, ())
        a = sx.forward_statics(element, (1, 1, 2), f)
        b = sx.forward_statics(element, (2, 2, 1), f)
        np.testing.assert_allclose(a.theta, b.theta, atol=ROUNDOFF)
        mirror = np.diag([1.0, -1.0, 1.0])
        np.testing.assert_allclose(b.tip_position, mirror @ a.tip_position, atol=SOLVED)
        np.testing.assert_allclose(b.tip_rotation, mirror @ a.tip_rotation @ mirror, atol=SOLVED)


def test_upper_and_lower_tendons_are_mirror_images(element):
    a = sx.forward_statics(element, (1, 0, 3), (4.0, 0.0))
    b = sx.forward_statics(element, (1, 0, 3), (0.0, 4.0))
    # The convex side wraps (arc) while the concave side is a chord: mirrored in z, same angles
    # up to sign.
    np.testing.assert_allclose(b.theta, -a.theta, atol=ROUNDOFF)


def test_nothing_melted_gives_small_angles_set_by_solid_stiffness(element):
    eq = sx.forward_statics(element, (0, 0, 0), (4.0, 0.0))
    assert np.all(eq.theta > 0) and np.all(eq.theta < math.radians(10))
    # Small loads: k theta = f m(theta) with the moment arm m = a + (s / 2) theta to first order,
    # so theta ~ f a / (k_solid - f s / 2).
    f = 0.1
    eq = sx.forward_statics(element, (0, 0, 0), (f, 0.0))
    np.testing.assert_allclose(eq.theta, f * 2.5 / (115.0 - f * 10.0 / 2), rtol=1e-5)


def test_zero_force_keeps_the_strip_flat(element):
    eq = sx.forward_statics(element, (1, 2, 3), (0.0, 0.0))
    np.testing.assert_array_equal(eq.theta, 0.0)
    assert eq.converged and eq.stable


def test_equal_co_contraction_of_a_diagonal_is_held_at_the_kink(element):
    # With the paper's arc model the convex moment arm (a) exceeds the concave one (a / sqrt 2),
    # so equal tensions hold a diagonal joint flat at a kink of V.
    eq = sx.forward_statics(element, (1, 1, 1), (5.0, 5.0), convex="arc")
    np.testing.assert_allclose(eq.theta, 0.0, atol=ROUNDOFF)
    assert eq.stable


def test_co_contraction_buckles_a_transverse_joint(element):
    # Equal large tensions on a transverse joint: theta = 0 balances but V has negative curvature.
    inv = sx.inverse_statics(element, (3, 3, 3), (0.0, 0.0, 0.0))
    assert inv.reachable  # zero forces hold it
    np.testing.assert_allclose(inv.forces_nonneg, 0.0, atol=1e-12)  # not a co-contraction
    # Equal large tensions make the flat shape a maximum of V on every joint, so forces that
    # held it by co-contraction would not be stable: forward statics leaves it, stably.
    h = 1e-3
    probe = [[0.0, 0.0, 0.0], [h, h, h], [-h, -h, -h]]
    v = sx.potential_energy(element, (3, 3, 3), probe, [40.0, 40.0], convex="arc")
    assert v[1] < v[0] and v[2] < v[0]
    eq = sx.forward_statics(element, (3, 3, 3), [40.0, 40.0], convex="arc", self_contact=False)
    assert eq.converged and eq.stable and np.all(np.abs(eq.theta) > 0.1)
    # the buckled shape it reports is downhill of the flat one, in the public energy
    v_eq = sx.potential_energy(element, (3, 3, 3), eq.theta, [40.0, 40.0], convex="arc")
    assert v_eq < v[0] - 1.0


def test_unreachable_target_and_nearest(element):
    inv = sx.inverse_statics(element, (3, 0, 3), np.radians([30.0, 10.0, 30.0]))
    assert not inv.reachable
    assert inv.residual > 1.0
    assert inv.distance < math.radians(10.0)
    eq = sx.forward_statics(element, (3, 0, 3), inv.forces_nearest)
    np.testing.assert_allclose(eq.theta, inv.theta_nearest, atol=SOLVED)
    beyond = sx.inverse_statics(element, (3, 3, 3), np.radians([160.0, 0.0, 0.0]))
    assert not beyond.reachable and not beyond.within_limits
    assert np.all(np.isfinite(beyond.theta_nearest))


def test_stiffness_matrix(element):
    K = sx.stiffness_matrix(element, [[1, 0, 3], [2, 2, 0]])
    np.testing.assert_allclose(K[0], np.diag([27.0, 115.0, 21.7]))
    np.testing.assert_allclose(K[1], np.diag([27.0, 27.0, 115.0]))


def test_batched_forward_statics_matches_one_by_one(element, rng):
    axes = random_axes(rng, element, (3, 2))
    forces = _random_one_tendon_forces(rng, (3, 2), f_max=25.0)
    for contact in (False, True):
        eq = sx.forward_statics(element, axes, forces, self_contact=contact)
        for idx in np.ndindex(3, 2):
            one = sx.forward_statics(element, axes[idx], forces[idx], self_contact=contact)
            # A contact-limited case is solved to the constrained solve's tolerance, in a batch
            # as alone (its iterations depend on the batch's other cases); the rest to roundoff.
            touching = contact and bool(one.touching.any())
            np.testing.assert_allclose(eq.theta[idx], one.theta, atol=1e-6 if touching else ROUNDOFF)
            np.testing.assert_array_equal(eq.at_limit[idx], one.at_limit)
            assert eq.converged[idx] and one.converged


def test_broadcasting_axes_against_forces(element):
    eq = sx.forward_statics(element, (1, 0, 3), np.array([[1.0, 0.0], [2.0, 0.0], [4.0, 0.0]]))
    assert eq.theta.shape == (3, 3)
    assert np.all(np.diff(eq.theta[:, 2]) > 0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"forces": (-1.0, 0.0)}, "non-negative"),
        ({"forces": (np.nan, 0.0)}, "finite"),
        ({"forces": (1.0, 0.0, 0.0)}, "forces must have shape"),
        ({"axes": (1, 0, 9)}, "no axis 9"),
        ({"axes": (1, 0)}, "axes must have shape"),
        ({"method": "newton"}, "method"),
        ({"tol": -1.0}, "tol"),
        ({"convex": "spiral"}, "convex"),
    ],
)
def test_forward_errors(element, kwargs, match):
    args = {"axes": (1, 0, 3), "forces": (4.0, 0.0)} | kwargs
    with pytest.raises(sx.InputError, match=match):
        sx.forward_statics(element, **args)


def test_inverse_errors(element):
    with pytest.raises(sx.InputError, match="theta"):
        sx.inverse_statics(element, (1, 0, 3), (0.1, np.inf, 0.0))
    with pytest.raises(sx.InputError, match="force_max"):
        sx.inverse_statics(element, (1, 0, 3), (0.1, 0.0, 0.0), force_max=-1)
    with pytest.raises(sx.InputError, match="theta_tol"):
        sx.inverse_statics(element, (1, 0, 3), (0.1, 0.0, 0.0), theta_tol=0)


def test_convergence_error_is_raised_not_returned(element):
    with pytest.raises(sx.ConvergenceError):
        sx.forward_statics(element, (1, 0, 3), (4.0, 0.0), method="fixed-point", max_iter=2)


@pytest.mark.parametrize("backend", [None, "numpy", "compiled"])
@pytest.mark.parametrize("gravity", [None, (0.0, 0.0, -9.81)])
def test_an_unconverged_case_is_never_called_stable(element, backend, gravity):
    # One iteration leaves the default case 3.6 N·mm short of balance: a point that is no
    # equilibrium is not a stable one, alone or in a batch, on every path (fused single call,
    # the batched kernel, NumPy, the coupled gravity solve); the converged case of the batch is.
    kw = {"strict": False, "backend": backend, "gravity": gravity}
    one = sx.forward_statics(element, (1, 0, 3), (4.0, 0.0), max_iter=1, **kw)
    assert not one.converged and not one.stable and one.residual > 1.0
    both = sx.forward_statics(element, (1, 0, 3), [(4.0, 0.0), (0.0, 0.0)], max_iter=1, **kw)
    assert not both.converged[0] and not both.stable[0]
    assert np.all(both.stable <= both.converged)
    if gravity is None:  # (the flat strip unloaded is balanced at once; under its weight it sags)
        assert both.converged[1] and both.stable[1]


def test_an_unconverged_contact_case_is_reported_at_its_own_batch_index(element):
    # Axes (0, 3, 0) at 20 N fold the strip onto itself; the contact solve ends short of its
    # tolerance. The error names that case's index in the caller's batch, not in the re-solved rows.
    with pytest.raises(sx.ConvergenceError, match=r"for 1 of 3 cases \(first at batch index \(2,\)\)"):
        sx.forward_statics(element, (0, 3, 0), [(1.0, 0.0), (2.0, 0.0), (20.0, 0.0)])
    with pytest.raises(sx.ConvergenceError, match=r"did not converge; raise max_iter if it stopped"):
        sx.forward_statics(element, (0, 3, 0), (20.0, 0.0))  # (one case: no batch index)
    eq = sx.forward_statics(element, (0, 3, 0), [(1.0, 0.0), (20.0, 0.0)], strict=False)
    np.testing.assert_array_equal(eq.converged, [True, False])
    np.testing.assert_array_equal(eq.stable, [True, False])


@pytest.mark.parametrize("convex", ["arc", "wrap"])
def test_coarse_bracket_grid_finds_the_same_first_minimum_as_a_fine_one(element, rng, convex):
    # The solver brackets the first minimum on a coarse grid; a 50x finer grid must agree on
    # random axes, co-contraction and frozen references whose joints are re-bent about the line
    # they were frozen about (where the arc model is exact, see docs/model.md). The wrap's
    # convex-side slope is concave in theta, so its co-contracted diagonals use the grid.
    from selaxis._joint import solve_energy
    from selaxis.kinematics import FrozenShape
    from selaxis.statics import _problem

    n = 2000
    axes = random_axes(rng, element, (n,))
    forces = rng.uniform(0.0, 25.0, size=(n, 2)) * (rng.random((n, 2)) < 0.7)
    frozen = FrozenShape.flat(element).frozen_with(element, axes, rng.uniform(-1.2, 1.2, (n, 3)))
    for fz in (None, frozen):
        prob = _problem(element, axes, forces, fz, convex).joints
        coarse = solve_energy(prob)
        fine = solve_energy(prob, n_grid=400)
        assert coarse.converged.all() and fine.converged.all()
        np.testing.assert_allclose(coarse.theta, fine.theta, atol=SOLVED)


@pytest.mark.parametrize("shape", BATCH_SHAPES)
def test_other_public_functions_take_batch_shapes(element, rng, shape):
    axes = random_axes(rng, element, shape)
    theta = rng.uniform(-1.0, 1.0, size=tuple(shape) + (3,))
    forces = _random_one_tendon_forces(rng, shape)
    assert sx.stiffness_matrix(element, axes).shape == tuple(shape) + (3, 3)
    lo, hi = sx.joint_limits(element, axes)
    assert lo.shape == hi.shape == tuple(shape) + (3,)
    V = sx.potential_energy(element, axes, theta, forces)
    assert V.shape == tuple(shape)
    for idx in np.ndindex(*shape):
        assert V[idx] == pytest.approx(
            float(sx.potential_energy(element, axes[idx], theta[idx], forces[idx]))
        )
    state = sx.MeltState(element).step(axes, forces)
    assert state.bend.shape == tuple(shape) + (3,) and state.tip.shape == tuple(shape) + (4, 4)


def test_frozen_kink_minima_are_exact_and_stable(element, rng):
    # After a freeze V has a kink where a joint's summed bend is zero; a minimum there must be
    # found exactly (theta = -bend), reported stable, with no residual.
    n = 5000
    a1, a2 = random_axes(rng, element, (n,)), random_axes(rng, element, (n,))
    f1, f2 = rng.uniform(0.0, 15.0, (n, 2)), rng.uniform(0.0, 15.0, (n, 2))
    s = sx.MeltState(element, self_contact=False).step(a1, f1).step(a2, f2)  # the paper's kinks
    eq = s.steps[-1].equilibrium
    assert eq.converged.all() and eq.stable.all()
    assert eq.residual.max() < 1e-8
    on_kink = s.bend == 0.0
    assert on_kink.any()


def test_limit_margin_shows_the_diagonal_approaching_its_chord_minimum(element):
    eq = sx.forward_statics(element, (1, 1, 1), (1e6, 0.0))
    assert not eq.at_limit.any()
    assert np.all((eq.limit_margin > 0) & (eq.limit_margin < 1e-3))
    eq = sx.forward_statics(element, (3, 3, 3), (30.0, 0.0), self_contact=False)  # the paper's model
    assert eq.at_limit.all() and np.all(eq.limit_margin == 0.0)


def test_non_element_and_bad_flags_are_input_errors():
    with pytest.raises(sx.InputError, match="element must be an Element"):
        sx.forward_statics(None, (1, 0, 3), (4.0, 0.0))
    with pytest.raises(sx.InputError, match="element must be an Element"):
        sx.coupling_matrix("paper", (1, 0, 3), (0.0, 0.0, 0.0))
    with pytest.raises(sx.InputError, match="nearest"):
        sx.inverse_statics(sx.Element.default(), (1, 0, 3), (0.1, 0.0, 0.0), nearest="yes")


@settings(max_examples=30, deadline=None)
@given(random_elements(), st.integers(0, 2**31 - 1), st.integers(0, 1), st.floats(0.2, 8.0))
def test_properties_on_random_elements(el, seed, tendon, force):
    # Round trip, energy minimality and the mirror symmetry of the two tendons, on any element.
    rng = np.random.default_rng(seed)
    axes = random_axes(rng, el, ())
    f = np.zeros(2)
    f[tendon] = force
    eq = sx.forward_statics(el, axes, f, self_contact=False)  # the paper's model both ways
    assert eq.converged and eq.stable
    free = ~eq.at_limit
    if free.all():
        inv = sx.inverse_statics(el, axes, eq.theta, nearest=False, self_contact=False)
        np.testing.assert_allclose(inv.forces_nonneg, f, rtol=ROUND_TRIP_RTOL, atol=RECOVERED)
        assert inv.reachable
    V0 = sx.potential_energy(el, axes, eq.theta, f)
    for i in range(el.n_segments):
        for h in (1e-3, -1e-3):
            t = eq.theta.copy()
            t[i] = np.clip(t[i] + h, eq.lower[i], eq.upper[i])
            assert sx.potential_energy(el, axes, t, f) >= V0 - SOLVED


# ---------------------------------------------------------------- issue 7, reproduction 3
def test_inverse_reaches_a_diagonal_held_flat_by_co_contraction(element):
    # The paper's arc gives the diagonal a kink at zero bend (concave arm a / sqrt 2, convex arm
    # a); the geodesic wrap (the default) has none, so the kink is a property of convex="arc".
    eq = sx.forward_statics(element, (1, 0, 3), (4.0, 3.0), convex="arc")
    np.testing.assert_allclose(eq.theta, [0.0, 0.0263, 0.786], atol=5e-4)
    assert eq.theta[0] == 0.0 and eq.stable and eq.converged and not eq.at_limit.any()
    inv = sx.inverse_statics(element, (1, 0, 3), eq.theta, convex="arc")
    # Joint 1 sits on the kink of V (concave arm a / sqrt 2, convex arm a): it only needs its
    # one-sided slopes to point inward, and joints 2 and 3 fix the two forces.
    assert inv.reachable and inv.forces_unique and inv.from_reference
    np.testing.assert_allclose(inv.forces_nonneg, [4.0, 3.0], atol=RECOVERED)
    back = sx.forward_statics(element, (1, 0, 3), inv.forces_nonneg, convex="arc")
    np.testing.assert_allclose(back.theta, eq.theta, atol=SOLVED)


def test_inverse_says_when_forces_are_not_unique(element):
    # A flat transverse joint held by equal tensions below its buckling tension: any equal pair
    # holds it, so the forces are not unique; one tendon alone is unique.
    one = sx.Element.uniform(1)
    inv = sx.inverse_statics(one, (3,), (0.0,))
    assert inv.reachable and not inv.forces_unique
    eq = sx.forward_statics(element, (1, 0, 3), (4.0, 0.0))
    inv = sx.inverse_statics(element, (1, 0, 3), eq.theta)
    assert inv.reachable and inv.forces_unique
    # Every joint alike and bent alike: one equation for two tensions, a co-contraction range.
    eq = sx.forward_statics(element, (3, 3, 3), (2.0, 0.0))
    inv = sx.inverse_statics(element, (3, 3, 3), eq.theta, self_contact=False)
    assert inv.reachable and not inv.forces_unique
    # A target nothing reaches is not reachable, hence not "unique" either.
    inv = sx.inverse_statics(element, (3, 0, 3), (0.0, 0.5, 0.0), nearest=False)
    assert not inv.reachable and not inv.forces_unique


def test_inverse_prefers_forces_that_hold_stably():
    # One joint, two tendons: many force pairs balance the torque, and the least-squares pair
    # need not be stable; the inverse looks among the others (here the original forces work).
    one = sx.Element.uniform(1)
    for f in ((0.0, 12.0), (3.0, 9.0), (7.0, 1.0)):
        eq = sx.forward_statics(one, (1,), f)
        inv = sx.inverse_statics(one, (1,), eq.theta)
        assert inv.reachable and inv.stable and not inv.forces_unique
        back = sx.forward_statics(one, (1,), inv.forces_nonneg)
        np.testing.assert_allclose(back.theta, eq.theta, atol=SOLVED)


def test_inverse_on_a_limit_needs_only_the_push(element):
    eq = sx.forward_statics(element, (3, 3, 3), (20.0, 0.0), self_contact=False)  # every joint at its fold
    assert eq.at_limit.all() and eq.stable
    inv = sx.inverse_statics(element, (3, 3, 3), eq.theta, self_contact=False)
    assert inv.reachable and not inv.forces_unique and inv.residual <= 1e-12  # round-off of the push
    back = sx.forward_statics(element, (3, 3, 3), inv.forces_nonneg, self_contact=False)
    np.testing.assert_allclose(back.theta, eq.theta, atol=SOLVED)


def test_rest_is_checked_at_the_boundary(element):
    for bad, word in (((0.1, 0.2), "rest"), ((np.nan, 0.0, 0.0), "rest"), ("flat", "rest")):
        with pytest.raises(sx.InputError, match=word):
            sx.forward_statics(element, (1, 0, 3), (4.0, 0.0), rest=bad)
        with pytest.raises(sx.InputError, match=word):
            sx.inverse_statics(element, (1, 0, 3), (0.1, 0.0, 0.1), rest=bad)
    with pytest.raises(sx.InputError, match="do not broadcast"):
        sx.forward_statics(element, np.zeros((2, 3), int), (4.0, 0.0), rest=np.zeros((3, 3)))


@pytest.mark.parametrize("backend", [None, "numpy", "compiled"])
@pytest.mark.parametrize("shape", [(0,), (2, 0)])
def test_an_empty_batch_gives_empty_results_on_every_path(element, backend, shape):
    # (the contact check grouped no case into one group of none, and the merge of the contact
    # solve could not reshape nothing)
    ax, f = np.ones(shape + (3,), dtype=int), np.ones(shape + (2,))
    for kw in ({}, {"gravity": (0.0, 0.0, -9.81)}, {"self_contact": False}):
        eq = sx.forward_statics(element, ax, f, backend=backend, **kw)
        assert (
            eq.theta.shape == shape + (3,) and eq.converged.shape == shape and eq.tip.shape == shape + (4, 4)
        )
    assert eq.touching is None
    assert sx.forward_statics(element, ax, f, backend=backend).touching.shape == shape + (4, 4)
    assert sx.inverse_statics(element, ax, np.full(shape + (3,), 0.1)).theta.shape == shape + (3,)
    assert sx.propagate(element, ax, f, samples=20).theta_std.shape == shape + (3,)
