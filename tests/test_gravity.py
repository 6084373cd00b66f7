"""Self-weight: body masses, the gravity energy's exact derivatives and the coupled solver."""

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import brentq

import selaxis as sx
from conftest import (
    BATCH_SHAPES,
    FD_ATOL,
    FD_RTOL,
    SOLVED,
    central_difference,
    fuzz_element,
    random_axes,
    random_theta,
)
from selaxis.gravity import GravityModel, coupled_state, gravity_energy, mass_properties
from selaxis.kinematics import FrozenShape
from selaxis.outlines import body_outlines
from selaxis.statics import _problem

G = np.array([0.0, 0.0, -9.81])


def _fan_area_centroid(poly):
    """Area and centroid of a convex polygon as a fan of triangles from its first vertex."""
    area, moment = 0.0, np.zeros(2)
    for j in range(1, len(poly) - 1):
        a, b, c = poly[0], poly[j], poly[j + 1]
        t = 0.5 * abs((b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]))
        area += t
        moment += t * (a + b + c) / 3.0
    return area, moment / area


def test_masses_and_centroids_match_the_body_outlines(element, rng):
    for _ in range(10):
        axes = random_axes(rng, element, ())
        mass, centroid = mass_properties(element, axes)
        volume = element.length * element.width * element.thickness * 1e-9  # m^3
        assert mass.sum() == pytest.approx(element.density * volume, rel=1e-12)
        for b, poly in enumerate(body_outlines(element, axes)):
            area, c = _fan_area_centroid(poly)
            assert mass[b] == pytest.approx(element.density * area * element.thickness * 1e-9, rel=1e-12)
            np.testing.assert_allclose(centroid[b, :2], c, atol=1e-12)
    # The number: the default strip weighs about 65 mN.
    assert mass_properties(element, (0, 0, 0))[0].sum() * 9.81 * 1e3 == pytest.approx(64.7, abs=0.1)


def _gravity_terms(element, axes, theta, g, fz, batch):
    model = GravityModel.build(element, np.asarray(axes), g, fz, batch)
    terms = model.terms(np.broadcast_to(theta, batch + (3,)).reshape(-1, 3))
    return terms.gradient.reshape(batch + (3,)), terms.hessian.reshape(batch + (3, 3))


@pytest.mark.parametrize("shape", BATCH_SHAPES)
def test_gravity_gradient_and_hessian_against_finite_differences(element, rng, shape):
    axes = random_axes(rng, element, shape)
    theta = random_theta(rng, shape, 3)
    g = rng.normal(size=tuple(shape) + (3,)) * 9.81
    bent = FrozenShape.flat(element).frozen_with(element, np.array([1, 3, 2]), np.array([0.5, -0.4, 0.3]))
    for fz in (None, bent):
        V = gravity_energy(element, axes, theta, g, frozen=fz)
        assert V.shape == tuple(shape)
        grad, hess = _gravity_terms(element, axes, theta, g, fz, V.shape)
        fd = central_difference(
            lambda t, f=fz: gravity_energy(element, axes, t, g, frozen=f)[..., None], theta
        )
        np.testing.assert_allclose(grad, fd[..., 0, :], rtol=FD_RTOL, atol=FD_ATOL)
        fd2 = central_difference(
            lambda t, f=fz, b=V.shape: _gravity_terms(element, axes, t, g, f, b)[0], theta
        )
        np.testing.assert_allclose(hess, fd2, rtol=FD_RTOL, atol=FD_ATOL)
        np.testing.assert_allclose(hess, np.swapaxes(hess, -1, -2), atol=1e-12)


def test_full_energy_gradient_against_finite_differences(element, rng):
    axes = random_axes(rng, element, (6,))
    theta = random_theta(rng, (6,), 3)
    forces = rng.uniform(0.0, 10.0, size=(6, 2))
    prob = _problem(element, axes, forces, None, "wrap").joints
    model = GravityModel.build(element, axes, G, None, (6,))
    state = coupled_state(prob, model, theta)
    energy = lambda t: sx.potential_energy(element, axes, t, forces, gravity=G)  # noqa: E731
    np.testing.assert_allclose(state.energy, energy(theta), rtol=1e-12)
    fd = central_difference(lambda t: energy(t)[..., None], theta)[..., 0, :]
    np.testing.assert_allclose(state.gradient, fd, rtol=FD_RTOL, atol=FD_ATOL)


def test_coupled_solver_equals_the_separable_one_without_gravity(element, rng):
    n = 300
    axes = random_axes(rng, element, (n,))
    forces = np.zeros((n, 2))
    forces[np.arange(n), rng.integers(0, 2, n)] = rng.uniform(0.0, 8.0, n)
    frozen = FrozenShape.flat(element).frozen_with(element, axes, rng.uniform(-0.8, 0.8, (n, 3)))
    for fz in (None, frozen):
        # the two solvers of the paper's energy (contact apart: it re-solves either the same way)
        sep = sx.forward_statics(element, axes, forces, frozen=fz, self_contact=False)
        cpl = sx.forward_statics(
            element, axes, forces, frozen=fz, gravity=(0.0, 0.0, 0.0), self_contact=False
        )
        assert cpl.converged.all() and cpl.stable.all()
        np.testing.assert_allclose(cpl.theta, sep.theta, atol=SOLVED)
        np.testing.assert_allclose(cpl.energy, sep.energy, atol=SOLVED)


def test_gravity_none_is_the_paper_model_bit_for_bit(element, rng):
    axes = random_axes(rng, element, (50,))
    forces = rng.uniform(0.0, 10.0, size=(50, 2))
    a = sx.forward_statics(element, axes, forces)
    b = sx.forward_statics(element, axes, forces, gravity=None)
    for name in ("theta", "tip", "energy", "residual", "stable", "at_limit"):
        assert np.array_equal(getattr(a, name), getattr(b, name))


def test_single_joint_cantilever_closed_form():
    # One transverse segment held horizontal, no tendon force: the distal half (mass m, centroid
    # l/4 beyond the joint) sags until k theta = -m g (l/4) cos theta.
    el = sx.Element(
        (20.0,),
        20.0,
        ((sx.FoldLine.from_degrees(90.0, 2.0),),),
        (115.0,),
        (sx.Tendon(0, 2.5), sx.Tendon(0, -2.5)),
    )
    m = el.density * 10.0 * 20.0 * el.thickness * 1e-9
    eq = sx.forward_statics(el, [1], [0.0, 0.0], gravity=G)
    ref = brentq(lambda t: 2.0 * t + m * 9.81 * 5.0 * math.cos(t), -1.5, 0.0, xtol=1e-15)
    assert eq.theta[0] == pytest.approx(ref, abs=1e-9)
    assert eq.converged and eq.stable


def test_the_default_strip_sags_about_4_mm(element):
    eq = sx.forward_statics(element, (3, 3, 3), (0.0, 0.0), gravity=G)
    assert eq.tip_position[2] == pytest.approx(-3.79, abs=0.01)
    assert np.all(eq.theta < 0)
    # Gravity along y (the strip on its edge): transverse hinges only turn in the x-z plane, so
    # the weight has no moment about them.
    side = sx.forward_statics(element, (3, 3, 3), (0.0, 0.0), gravity=(0.0, -9.81, 0.0))
    np.testing.assert_allclose(side.theta, 0.0, atol=1e-12)


@pytest.mark.parametrize("shape", BATCH_SHAPES)
def test_equilibrium_with_gravity_is_a_constrained_minimum(element, rng, shape):
    axes = random_axes(rng, element, shape)
    forces = rng.uniform(0.0, 6.0, size=tuple(shape) + (2,)) * (rng.random(tuple(shape) + (2,)) < 0.6)
    g = rng.normal(size=3) * 9.81
    eq = sx.forward_statics(element, axes, forces, gravity=g)
    assert eq.theta.shape == tuple(shape) + (3,) and eq.converged.all()
    energy = lambda t: sx.potential_energy(element, axes, t, forces, gravity=g)  # noqa: E731
    fd = central_difference(lambda t: energy(t)[..., None], eq.theta)[..., 0, :]
    free = ~eq.at_limit
    assert np.all(np.abs(np.where(free, fd, 0.0)) < 1e-5)
    # No small feasible move lowers the energy.
    for _ in range(20):
        d = rng.normal(size=eq.theta.shape) * 1e-3
        moved = np.clip(eq.theta + d, eq.lower, eq.upper)
        assert np.all(energy(moved) >= energy(eq.theta) - 1e-9)


def test_melt_state_with_gravity(element):
    s = sx.MeltState(element, gravity=(0.0, 0.0, -9.81)).step((3, 0, 0), (4.0, 0.0))
    flat = sx.MeltState(element).step((3, 0, 0), (4.0, 0.0))
    assert s.gravity == (0.0, 0.0, -9.81)
    direct = sx.forward_statics(element, (3, 0, 0), (4.0, 0.0), gravity=G)
    np.testing.assert_allclose(s.steps[0].theta, direct.theta, atol=1e-12)
    assert not np.allclose(s.bend, flat.bend)
    s2 = s.step((0, 0, 3), (0.0, 4.0))
    direct2 = sx.forward_statics(element, (0, 0, 3), (0.0, 4.0), frozen=s.frozen, gravity=G)
    np.testing.assert_allclose(s2.steps[1].theta, direct2.theta, atol=1e-12)


def test_gravity_errors(element):
    with pytest.raises(sx.InputError, match="gravity"):
        sx.forward_statics(element, (3, 3, 3), (1.0, 0.0), gravity=(0.0, -9.81))
    with pytest.raises(sx.InputError, match="gravity"):
        sx.forward_statics(element, (3, 3, 3), (1.0, 0.0), gravity=(0.0, np.nan, 1.0))
    with pytest.raises(sx.InputError, match="gravity"):
        sx.forward_statics(element, (3, 3, 3), (1.0, 0.0), gravity=G, method="fixed-point")
    with pytest.raises(sx.InputError, match="gravity"):
        sx.MeltState(element, gravity=np.zeros((2, 3)))
    with pytest.raises(sx.InputError, match="density"):
        sx.Element((20.0,), 20.0, ((),), (115.0,), (sx.Tendon(0, 2.5),), density=-1.0)
    # Beyond 1e6 m/s^2 the weight's energy nears the end of the float range and its round-off
    # allowance with it (1e300 m/s^2 passed a 1e283 N·mm residual as converged): refused, on
    # every path that takes gravity, its size named without overflowing.
    too_much = r"gravity must be at most 1e\+06 m/s\^2 in size, got 1\.73205e\+308 m/s\^2"
    for call in (
        lambda g: sx.forward_statics(element, (1, 0, 3), (4.0, 0.0), gravity=g),
        lambda g: sx.inverse_statics(element, (1, 0, 3), (0.1, 0.0, 0.1), gravity=g),
        lambda g: sx.MeltState(element, gravity=g),
        lambda g: sx.gravity_energy(element, (1, 0, 3), (0.1, 0.0, 0.1), g),
    ):
        with pytest.raises(sx.InputError, match=too_much):
            call((1e308, 1e308, 1e308))
    batch = [(0.0, 0.0, -9.81), (0.0, 0.0, -1e6)]  # the largest allowed, in a batch
    assert sx.forward_statics(element, (1, 0, 3), (4.0, 0.0), gravity=batch).converged.all()
    with pytest.raises(sx.InputError, match="got 1e\\+07 m/s"):
        sx.forward_statics(element, (1, 0, 3), (4.0, 0.0), gravity=[(0.0, 0.0, -9.81), (0.0, 0.0, -1e7)])


def test_solid_validity_flag(element, rng):
    axes = random_axes(rng, element, (200,))
    forces = rng.uniform(0.0, 30.0, size=(200, 2))
    eq = sx.forward_statics(element, axes, forces, self_contact=False)  # the flag on the paper's shapes
    expected = (axes == 0) & (np.degrees(np.abs(eq.theta)) > 10.0)
    np.testing.assert_array_equal(eq.solid_beyond_validity, expected)
    assert expected.any() and (~expected).any()
    loose = sx.Element(
        element.segment_lengths,
        element.width,
        element.candidates,
        element.solid_stiffness,
        element.tendons,
        solid_validity=math.radians(160.0),
    )
    assert not sx.forward_statics(loose, (1, 0, 3), (30.0, 0.0)).solid_beyond_validity[1]
    assert sx.forward_statics(element, (1, 0, 3), (30.0, 0.0)).solid_beyond_validity[1]


def test_plan_and_workspace_take_gravity(element):
    weightless = sx.sweep_workspace(element)
    heavy = sx.sweep_workspace(element, gravity=G)
    assert heavy.gravity == (0.0, 0.0, -9.81) and weightless.gravity is None
    assert not np.allclose(heavy.tip_position[:50], weightless.tip_position[:50])
    p = sx.plan(element, (43.3, 3.9, 19.9), gravity=G)
    assert p.reachable and p.gravity == (0.0, 0.0, -9.81)
    # The plan's tip is the tip under the last step's load.
    np.testing.assert_allclose(p.replay(element).steps[-1].poses.tip[:3, 3], p.tip_position, atol=1e-9)


# -- inverse statics with the weight --------------------------------------------------------------
@pytest.mark.parametrize("g", [(0.0, 0.0, -9.81), (0.0, -9.81, 0.0), (0.0, 0.0, 9.81)])
def test_inverse_statics_with_gravity_round_trips(element, g):
    axes = np.array([[3, 3, 3], [1, 0, 3], [2, 3, 1]])
    forces = np.array([[3.0, 0.0], [0.0, 4.0], [2.0, 0.5]])
    eq = sx.forward_statics(element, axes, forces, gravity=g)
    inv = sx.inverse_statics(element, axes, eq.theta, gravity=g)
    assert inv.reachable.all() and inv.from_reference.all()
    # The forces back, and forward statics with them (and the weight) returns the angles.
    back = sx.forward_statics(element, axes, inv.forces_nonneg, gravity=g)
    np.testing.assert_allclose(back.theta, eq.theta, atol=1e-7)
    unique = inv.forces_unique
    np.testing.assert_allclose(inv.forces_nonneg[unique], forces[unique], atol=1e-6)
    # Without the weight the same angles need other forces (or none hold them).
    plain = sx.inverse_statics(element, axes, eq.theta, nearest=False)
    assert np.abs(plain.forces_nonneg - inv.forces_nonneg).max() > 1e-3 or not plain.reachable.all()


def test_gravity_torque_against_finite_differences_of_the_energy(element, rng):
    from selaxis.gravity import gravity_torque

    axes = random_axes(rng, element, (4,))
    theta = rng.uniform(-1.0, 1.0, (4, 3))
    g = (1.0, -3.0, -9.0)
    fd = central_difference(lambda t: gravity_energy(element, axes, t, g)[..., None], theta)[..., 0, :]
    np.testing.assert_allclose(gravity_torque(element, axes, theta, g), fd, rtol=1e-6, atol=1e-8)


def test_inverse_statics_gravity_is_checked(element):
    with pytest.raises(sx.InputError, match="gravity"):
        sx.inverse_statics(element, (3, 3, 3), (0.1, 0.1, 0.1), gravity=(0.0, 9.81))


def test_a_weight_no_tension_of_the_model_holds_is_named_by_its_gravity(element):
    # The holding forces it would take are the solver's, not the caller's: name the gravity (in
    # range, 1e5 m/s^2, on a strip as dense as no material: 1e9 kg/m^3).
    dense = replace(element, density=1e9)
    theta = sx.forward_statics(dense, (1, 0, 3), (2.0, 0.0), self_contact=False).theta
    with pytest.raises(sx.InputError, match=r"^gravity \(0\.0, 0\.0, -100000\.0\) m/s\^2 on the element's"):
        sx.inverse_statics(dense, (1, 0, 3), theta, gravity=(0.0, 0.0, -1e5))


@pytest.fixture(params=["numpy", "compiled"])
def coupled(request, monkeypatch):
    """Each hard case on both coupled solves: NumPy's, and the compiled one
    (:mod:`selaxis._coupled_jit`, what sweeps and ``backend="compiled"`` run). A melt state's
    steps take the backend from the environment."""
    monkeypatch.setenv("SELAXIS_BACKEND", request.param)
    return request.param


def _cast_step(el, steps):
    """A cast-memory sequence under gravity G: the state before its last step, the last step's
    equilibrium, and the energy (N·mm) of that step's angles (its reference, the springs relaxed
    at the cast where it melts)."""
    state = sx.MeltState(el, memory="cast", gravity=G)
    for axes, forces in steps[:-1]:
        state = state.step(axes, forces, strict=False)
    axes, forces = steps[-1]
    before = state.frozen
    rest = np.where(np.asarray(axes) != 0, -before.bend, 0.0)
    eq = state.step(axes, forces, strict=False).steps[-1].equilibrium

    def energy(t):
        return sx.potential_energy(el, axes, t, forces, frozen=before, gravity=G, rest=rest)

    return before, eq, energy


KINKED = fuzz_element(1, 38.5, 11.6, 3.5, 216.0, (138.0, 16.0, 33.0))


@pytest.mark.parametrize(
    "steps",
    [
        [((2,), (10.0, 0.0)), ((3,), (0.05, 0.0))],
        [((2,), (40.0, 0.0)), ((1,), (0.2, 0.0))],
        [((2,), (0.0, 10.0)), ((3,), (0.0, 0.7))],
    ],
)
def test_a_joint_melted_again_returns_flat_under_its_weight_onto_the_kink(steps, coupled):
    """Cast memory pulls a joint melted again back toward flat, where the summed bend is zero and
    the tendon term has a kink; under a little force and the strip's weight the minimum is the
    kink itself. The coupled solver stops there exactly and holds it (before, it ran its 200
    iterations round it and flagged every such step unconverged)."""
    before, eq, energy = _cast_step(KINKED, steps)
    assert eq.converged and eq.stable and eq.residual == 0.0
    assert eq.theta[0] == -before.bend[0]  # the summed bend exactly zero
    assert eq.iterations < 20
    # The scalar energy's minimum, independently: no point of a fine grid over the joint's range
    # lies lower, and both one-sided slopes point inward.
    grid = np.linspace(eq.lower[0], eq.upper[0], 50_001)[:, None]
    v0 = energy(eq.theta)
    assert energy(grid).min() >= v0 - 1e-12 * abs(v0)
    h = 1e-7
    assert (energy(eq.theta + h) - v0) / h > 1e-3 and (v0 - energy(eq.theta - h)) / h < -1e-3


def test_a_joint_pressed_near_its_limit_under_its_weight_converges_where_the_curvature_is_steep(coupled):
    """1000 N close the fold to within a micro-radian of its limit, where the concave chord's
    curvature is about 1e9 N·mm/rad: one ulp of the angle moves the torque by more than the
    round-off of the torques, so stationarity is judged within what the angles' tolerance
    accounts for (the separable solver's rule); before, the step was flagged unconverged."""
    before, eq, energy = _cast_step(KINKED, [((1,), (0.1, 0.0)), ((3,), (1000.0, 0.0))])
    assert eq.converged and eq.stable
    assert 0.0 < eq.upper[0] - eq.theta[0] < 1e-6 and not eq.at_limit[0]
    # the minimum, independently: lower than the limit and than any point just inside it
    v0 = energy(eq.theta)
    near = np.linspace(eq.upper[0] - 1e-5, eq.upper[0], 100_001)[:, None]
    assert energy(near).min() >= v0 - 1e-12 * abs(v0)


def test_a_joint_held_on_its_kink_does_not_count_against_the_others_curvature(coupled):
    """Two joints under weight, the first (solid in this step, frozen a hair off flat) pulled
    back onto its kink: the point is a minimum (no nearby shape within the limits lies lower),
    so it is stable, although the Hessian with the held joint's smooth curvature is not positive
    definite; the held joint is left out of the curvature test as a joint on a limit is (before,
    the step was flagged unconverged, and with the kink handled but not this, unstable)."""
    el = fuzz_element(2, 28.4, 23.3, 2.1, 62.0, (42.0, 35.0, 34.0))
    steps = [((2, 0), (371.986, 0.0)), ((3, 2), (0.0, 0.008)), ((0, 1), (15.626, 0.0))]
    before, eq, energy = _cast_step(el, steps)
    assert eq.converged and eq.stable
    assert eq.theta[0] == -before.bend[0]  # joint 1 on its kink
    rng = np.random.default_rng(0)
    v0 = energy(eq.theta)
    for r in (1e-6, 1e-4):
        d = rng.normal(size=(5000, 2))
        moved = np.clip(eq.theta + r * d / np.linalg.norm(d, axis=1, keepdims=True), eq.lower, eq.upper)
        assert energy(moved).min() >= v0 - 1e-12 * abs(v0)


def test_a_strip_hanging_folded_converges_where_its_energies_cancel(coupled):
    """The fuzz's last unconverged step without contact (benchmarks/fuzz.py, 120 elements, 30
    sequences, seed 0): a 5-segment element whose first two steps freeze two joints folded by 180
    degrees, then a zero-force step under the weight. The springs' and the weight's energies
    nearly cancel (0.0088 N·mm of some 0.14), so the energy's round-off (1e-15 N·mm) is far
    above that of the sum's size, which the line search had allowed: it refused every trial, the
    Newton step of 1e-9 rad that removes the last 1e-8 N·mm/rad of gradient among them, for 200
    iterations. It measures round-off on the energies that cancel."""
    el = fuzz_element(
        5, 37.13109835085466, 14.890024755959573, 1.425801949221631, 54.20381970892668,
        (33.99748808532776, 40.747215630045886, 14.46690707689475),
    )  # fmt: skip
    g = (-5.258732851238898, -2.786583363708814, -7.79851152184839)
    state = sx.MeltState(el, memory="reference", gravity=g, self_contact=False)
    state = state.step((2, 0, 2, 2, 3), (0.0, 69.69515183966446))
    state = state.step((1, 2, 0, 1, 2), (0.0, 53.738437025823885))
    frozen = state.frozen
    np.testing.assert_allclose(np.abs(frozen.bend[[0, 3]]), np.pi, rtol=1e-12)
    axes, forces = (1, 0, 3, 1, 0), (0.0, 0.0)
    eq = state.step(axes, forces).steps[-1].equilibrium  # strict: it raised ConvergenceError before
    assert eq.converged and eq.stable and eq.iterations < 20
    # a minimum within the limits, independently
    rng = np.random.default_rng(0)
    v0 = sx.potential_energy(el, axes, eq.theta, forces, frozen=frozen, gravity=g)
    d = rng.normal(size=(4000, 5))
    for r in (1e-6, 1e-4):
        moved = np.clip(eq.theta + r * d / np.linalg.norm(d, axis=1, keepdims=True), eq.lower, eq.upper)
        v = sx.potential_energy(el, axes, moved, forces, frozen=frozen, gravity=g)
        assert v.min() >= v0 - 1e-13


def _random_case(rng, n, cases):
    """A fuzz-drawn element of ``n`` segments, and random axes, forces (some zero, some one
    tendon only, up to 30 N) and gravity directions (9.81 m/s^2) of ``cases`` cases."""
    length, width = rng.uniform(10.0, 40.0), rng.uniform(8.0, 25.0)
    el = fuzz_element(n, length, width, rng.uniform(0.5, 3.5), rng.uniform(50.0, 300.0),
                      tuple(rng.uniform(10.0, 150.0, 3)))  # fmt: skip
    axes = random_axes(rng, el, (cases,))
    forces = rng.uniform(0.0, 30.0, (cases, 2)) * (rng.random((cases, 2)) < 0.7)
    g = rng.normal(size=(cases, 3))
    g *= 9.81 / np.linalg.norm(g, axis=-1, keepdims=True)
    return el, axes, forces, g


@pytest.mark.parametrize("convex", ["wrap", "chord", "arc"])
def test_the_compiled_coupled_solve_takes_the_numpy_solves_steps(convex):
    """The compiled coupled solve (:mod:`selaxis._coupled_jit`) runs NumPy's iteration case by
    case: on fuzz-drawn elements of 1 to 5 segments, random axes, forces and gravity, from the
    flat strip and from frozen references with rest angles (cast memory), the same angles to
    the iteration's tolerance, the same iterations within one, the same flags and energies."""
    rng = np.random.default_rng(11)
    compared = 0
    for n in (1, 2, 3, 5):
        el, axes, forces, g = _random_case(rng, n, 60)
        bend = rng.uniform(-1.5, 1.5, (60, n))
        frozen = FrozenShape.flat(el).frozen_with(el, random_axes(rng, el, (60,)), bend)
        for fz, rest in ((None, None), (frozen, np.where(axes != 0, -frozen.bend, 0.0))):
            kw = dict(frozen=fz, rest=rest, gravity=g, convex=convex, strict=False, self_contact=False)
            ref = sx.forward_statics(el, axes, forces, backend="numpy", **kw)
            got = sx.forward_statics(el, axes, forces, backend="compiled", **kw)
            assert ref.converged.mean() > 0.9
            np.testing.assert_array_equal(got.converged, ref.converged)
            np.testing.assert_array_equal(got.stable, ref.stable)
            np.testing.assert_array_equal(got.at_limit, ref.at_limit)
            np.testing.assert_allclose(got.theta, ref.theta, rtol=0, atol=1e-7)
            np.testing.assert_allclose(got.energy, ref.energy, rtol=1e-9, atol=1e-9)
            assert np.abs(got.iterations - ref.iterations).max() <= 1
            compared += ref.converged.sum()
    assert compared > 400


def test_the_compiled_coupled_solve_is_the_same_serial_and_parallel(monkeypatch):
    """A batch runs in parallel from PARALLEL_CASES cases on, each case alone: the same bits
    as on the calling thread, and each case's bits are those it has alone."""
    from selaxis import _coupled_jit

    rng = np.random.default_rng(5)
    el, axes, forces, g = _random_case(rng, 4, 2 * _coupled_jit.PARALLEL_CASES)
    kw = dict(gravity=g, strict=False, self_contact=False, backend="compiled")
    par = sx.forward_statics(el, axes, forces, **kw)
    monkeypatch.setattr(_coupled_jit, "PARALLEL_CASES", 10**9)
    ser = sx.forward_statics(el, axes, forces, **kw)
    np.testing.assert_array_equal(par.theta, ser.theta)
    np.testing.assert_array_equal(par.iterations, ser.iterations)
    for i in (0, 17):
        one = sx.forward_statics(el, axes[i], forces[i], **{**kw, "gravity": g[i]})
        np.testing.assert_array_equal(one.theta, par.theta[i])


def test_the_compiled_coupled_solve_stops_a_case_that_is_not_finite():
    """Absurd inputs (forces far past the public functions' range) overflow the energy: the
    compiled solve stops that case with NaN angles, unconverged, as NumPy's loop ends, and the
    other cases are solved."""
    from selaxis._joint_jit import operands

    el = fuzz_element(3, 20.0, 15.0, 2.0, 115.0, (40.0, 40.0, 20.0))
    axes, forces = np.array([[1, 2, 3], [3, 3, 3]]), np.array([[3.0, 0.0], [1.0, 1.0]])
    p = _problem(el, axes, forces, None, "wrap", (2,))
    grav = GravityModel.build(el, p.axes, G, None, p.batch)
    absurd = replace(p.joints, f=np.where(np.arange(6)[:, None] >= 3, 1e308, p.joints.f))  # case 2
    from selaxis.gravity import solve_coupled

    with np.errstate(all="ignore"):
        sol = solve_coupled(absurd, grav, kind="compiled")
    theta, conv = sol.theta.reshape(2, 3), sol.converged.reshape(2, 3)
    assert np.isnan(theta[1]).all() and not conv[1].any()
    assert np.isfinite(theta[0]).all() and conv[0].all()
    assert operands(p.joints)[-1] == 1  # (the wrap model's code)
    ref = sx.forward_statics(el, axes[0], forces[0], gravity=G, self_contact=False, backend="numpy")
    np.testing.assert_allclose(theta[0], ref.theta, rtol=0, atol=1e-7)


def test_the_compiled_solves_eigen_decomposition_is_accurate_to_round_off():
    """The compiled solve's Jacobi eigen-decomposition (its Newton step's) against LAPACK's
    eigenvalues, on random symmetric matrices of 1 to 12 joints whose rows span 12 orders of
    magnitude, some nearly singular: eigenvalues, the reconstruction and orthogonality within a
    few ulps of the matrix's norm."""
    from selaxis._coupled_jit import _eigh

    rng = np.random.default_rng(2)
    for n in (1, 2, 3, 5, 8, 12):
        for _ in range(200):
            B = rng.normal(size=(n, n)) * 10.0 ** rng.uniform(-3.0, 9.0, size=(n, 1))
            A = B + B.T
            if rng.random() < 0.3:  # a nearly singular one
                k = rng.integers(n)
                A[k, :] *= 1e-12
                A[:, k] *= 1e-12
            lam, V = np.empty(n), np.empty((n, n))
            _eigh(A.copy(), lam, V)
            norm = np.linalg.norm(A)
            assert np.abs(np.sort(lam) - np.linalg.eigvalsh(A)).max() <= 1e-13 * norm
            assert np.abs(V @ np.diag(lam) @ V.T - A).max() <= 1e-13 * norm
            assert np.abs(V.T @ V - np.eye(n)).max() <= 1e-13
    # Any magnitude: scaled by a power of two first, its convergence test neither overflows nor
    # underflows (unscaled, 1e160 * A passed it at once, undiagonalised).
    A = np.array([[2.0, 1.0, 0.0], [1.0, 3.0, 1.0], [0.0, 1.0, 4.0]])
    for scale in (1e-300, 1e-160, 1.0, 1e160, 1e300):
        lam, V = np.empty(3), np.empty((3, 3))
        _eigh(scale * A, lam, V)
        np.testing.assert_allclose(np.sort(lam) / scale, np.linalg.eigvalsh(A), rtol=1e-14)


def test_a_strip_folded_flat_on_itself_converges_on_both_coupled_solves():
    """A review's case (6 segments, frozen folded by almost pi at five joints, no force, the chord
    model): the bodies' weight terms nearly cancel, and the energy's round-off (1.5e-15 N·mm)
    was above what the line search allowed for it (64 ulps of the joints' energies and of the
    weight's sum), so NumPy's refused the last steps and flagged the shape unconverged where the
    compiled one, summing in another order, converged. The allowance now counts every product the
    weight's energy sums: both converge, at a minimum within the limits."""
    el = fuzz_element(6, 27.66678848246309, 11.720203375150351, 1.1434583875980342, 57.293107099198195,
                      (27.3499321427852, 53.78978332299291, 83.40510996956534))  # fmt: skip
    bend = (-3.1415886129690724, -3.1415916349240733, -3.119688499197797, 2.9045660094894186,
            -3.1406317378957493, -3.008686967526483)  # fmt: skip
    fz = FrozenShape.flat(el).frozen_with(el, np.array([3, 1, 3, 3, 3, 3]), np.array(bend))
    g = (-3.716690590277419, -8.843150159278535, -2.054508777444212)
    axes, forces = (3, 1, 2, 0, 1, 0), (0.0, 0.0)
    kw = dict(gravity=g, frozen=fz, convex="chord", strict=False, self_contact=False)
    got = {b: sx.forward_statics(el, axes, forces, backend=b, **kw) for b in ("numpy", "compiled")}
    for eq in got.values():
        assert eq.converged and eq.stable and eq.iterations < 10
    np.testing.assert_allclose(got["compiled"].theta, got["numpy"].theta, rtol=0, atol=1e-9)
    eq = got["numpy"]
    v0 = sx.potential_energy(el, axes, eq.theta, forces, frozen=fz, gravity=g, convex="chord")
    d = np.random.default_rng(0).normal(size=(4000, 6))
    for r in (1e-6, 1e-4):
        moved = np.clip(eq.theta + r * d / np.linalg.norm(d, axis=1, keepdims=True), eq.lower, eq.upper)
        v = sx.potential_energy(el, axes, moved, forces, frozen=fz, gravity=g, convex="chord")
        assert v.min() >= v0 - 1e-13
