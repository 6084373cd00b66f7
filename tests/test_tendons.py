"""Tendon lengths and the coupling matrix against geometry, finite differences and SymPy."""

import functools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import selaxis as sx
from conftest import (
    BATCH_SHAPES,
    EXACT,
    FD_ATOL,
    FD_RTOL,
    RECOVERED,
    ROUNDOFF,
    central_difference,
    random_axes,
    random_elements,
    random_theta,
)
from selaxis.kinematics import FrozenShape


def _chord_lengths_from_poses(el, axes, theta, frozen=None):
    """Sum of straight spans between fixation points placed by forward kinematics."""
    bodies = sx.forward_kinematics(el, axes, theta, frozen=frozen).bodies
    pts = np.concatenate([el.fixation_points, np.ones(el.fixation_points.shape[:-1] + (1,))], -1)
    placed = np.einsum("...bij,mbj->...mbi", bodies, pts)[..., :3]
    return np.linalg.norm(np.diff(placed, axis=-2), axis=-1).sum(-1)


@pytest.mark.parametrize("shape", BATCH_SHAPES)
def test_chord_model_equals_distance_of_placed_points(element, rng, shape):
    axes = random_axes(rng, element, shape)
    theta = random_theta(rng, shape, 3)
    L = sx.tendon_lengths(element, axes, theta, convex="chord")
    assert L.shape == tuple(shape) + (2,)
    np.testing.assert_allclose(L, _chord_lengths_from_poses(element, axes, theta), atol=EXACT)


def test_concave_side_is_the_chord_and_convex_side_the_arc(element, rng):
    for _ in range(20):
        axes = random_axes(rng, element, ())
        theta = random_theta(rng, (), 3)
        arc = sx.tendon_lengths(element, axes, theta, convex="arc")
        pos = np.clip(theta, 0, None)
        neg = np.clip(theta, None, 0)
        # Upper tendon: chord where theta > 0, 20 + 2.5 |theta| where theta < 0; lower mirrored.
        chord_up = _chord_lengths_from_poses(element, axes, pos)[0] - 20.0 * np.sum(theta < 0)
        chord_lo = _chord_lengths_from_poses(element, axes, neg)[1] - 20.0 * np.sum(theta > 0)
        wrap_up = np.sum(np.where(theta < 0, 20.0 + 2.5 * np.abs(theta), 0.0))
        wrap_lo = np.sum(np.where(theta > 0, 20.0 + 2.5 * np.abs(theta), 0.0))
        np.testing.assert_allclose(arc[0], chord_up + wrap_up, atol=EXACT)
        np.testing.assert_allclose(arc[1], chord_lo + wrap_lo, atol=EXACT)


def test_lengths_in_a_frozen_reference_match_the_placed_points(element, rng):
    # The closed-form chord with a frozen rotation F (R(u, theta) F v - w) equals the distance of
    # the fixation points placed by the frozen-reference kinematics, and a rigid motion of the
    # whole strip leaves every span unchanged.
    frozen = FrozenShape.flat(element).frozen_with(element, np.array([1, 3, 2]), np.array([0.8, -0.5, 0.3]))
    for _ in range(10):
        axes = random_axes(rng, element, ())
        theta = random_theta(rng, (), 3)
        L = sx.tendon_lengths(element, axes, theta, frozen=frozen, convex="chord")
        np.testing.assert_allclose(L, _chord_lengths_from_poses(element, axes, theta, frozen), atol=EXACT)
        bodies = sx.forward_kinematics(element, axes, theta, frozen=frozen).bodies
        omega = rng.normal(size=3)
        G = sx.twist_exp(np.r_[rng.normal(size=3), omega / np.linalg.norm(omega)], 0.7)  # a rigid motion
        pts = np.concatenate([element.fixation_points, np.ones((2, 4, 1))], -1)
        moved = np.einsum("ij,bjk,mbk->mbi", G, bodies, pts)[..., :3]
        np.testing.assert_allclose(np.linalg.norm(np.diff(moved, axis=-2), axis=-1).sum(-1), L, atol=EXACT)


def test_coupling_matrix_equals_the_twist_form(element, rng):
    # docs/model.md, "Tendon spans, coupling matrix and limits": dp/dtheta_i = xi_i'^ p for a point
    # beyond joint i, with xi_i' the twist carried to the current configuration; on the concave
    # side P_ij = -(p_i - p_{i-1}) . (w' x (p_i - q')) / d.
    for _ in range(20):
        axes = random_axes(rng, element, ())
        theta = np.abs(random_theta(rng, (), 3))  # upper tendon on its concave side everywhere
        bodies = sx.forward_kinematics(element, axes, theta).bodies
        P = sx.coupling_matrix(element, axes, theta)
        pts = element.fixation_points[0]
        for i in range(3):
            T_prev = bodies[i]  # the joint's axis is carried by its proximal body
            w_now = T_prev[:3, :3] @ element.axis_table[i, axes[i]]
            q_now = T_prev[:3, :3] @ element.joint_points[i] + T_prev[:3, 3]
            p_i = bodies[i + 1][:3, :3] @ pts[i + 1] + bodies[i + 1][:3, 3]
            p_prev = T_prev[:3, :3] @ pts[i] + T_prev[:3, 3]
            chord = p_i - p_prev
            twist_form = -chord @ np.cross(w_now, p_i - q_now) / np.linalg.norm(chord)
            assert P[i, 0] == pytest.approx(twist_form, abs=ROUNDOFF)


def test_limits_match_spec(element):
    lo, hi = sx.joint_limits(element, [1, 2, 3])
    fold = math.pi - 2 * math.atan(2.5 / 10.0)
    theta_star = math.pi - 2 * math.atan(2.5 * math.sqrt(2) / 10.0)
    np.testing.assert_allclose(hi, [theta_star, theta_star, fold], atol=EXACT)
    np.testing.assert_allclose(lo, -hi, atol=EXACT)
    assert math.degrees(theta_star) == pytest.approx(141.06, abs=0.01)
    # The upper chord is shortest at theta*: zero across the transverse fold.
    L = lambda t, a: sx.tendon_lengths(element, [a, 0, 0], [t, 0, 0])[0]  # noqa: E731
    assert L(fold, 3) - 40.0 == pytest.approx(0.0, abs=1e-6)
    assert L(theta_star, 1) < min(L(theta_star - 1e-3, 1), L(theta_star + 1e-3, 1))


@pytest.mark.parametrize("convex", ["wrap", "arc", "chord"])
@pytest.mark.parametrize("shape", BATCH_SHAPES)
def test_coupling_matrix_against_finite_differences(element, rng, shape, convex):
    axes = random_axes(rng, element, shape)
    theta = random_theta(rng, shape, 3)
    P = sx.coupling_matrix(element, axes, theta, convex=convex)
    assert P.shape == tuple(shape) + (3, 2)
    dL = central_difference(lambda t: sx.tendon_lengths(element, axes, t, convex=convex), theta)
    np.testing.assert_allclose(P, -np.swapaxes(dL, -1, -2), rtol=FD_RTOL, atol=FD_ATOL)


def test_every_sign_pattern(element, rng):
    signs = np.array(np.meshgrid(*[[-1, 1]] * 3)).reshape(3, -1).T  # the 8 patterns
    axes = random_axes(rng, element, (8,))
    theta = signs * rng.uniform(0.1, 1.2, size=(8, 3))
    P = sx.coupling_matrix(element, axes, theta)
    dL = central_difference(lambda t: sx.tendon_lengths(element, axes, t), theta)
    np.testing.assert_allclose(P, -np.swapaxes(dL, -1, -2), rtol=FD_RTOL, atol=FD_ATOL)
    # Sign convention: tension in the upper tendon gives positive torques, the lower negative.
    assert np.all(P[..., 0] > 0) and np.all(P[..., 1] < 0)


# -- SymPy derivation -----------------------------------------------------------------------------
# Derived on first use, not at import: every pytest-xdist worker imports this module to collect it,
# and only the one running these tests needs SymPy.
@functools.cache
def _sympy_derivatives():
    """(d chord / d theta, d wrap span / d theta) as NumPy functions, derived symbolically.

    The chord: d/dtheta ||R(u, theta) v - w|| from Rodrigues' matrix, called (theta, u, v, w).
    The wrap: d/dtheta of the unrolled geodesic sqrt((p + |z| |bend0 + theta|)^2 + q^2) on one
    side, called (theta, p, q, |z|, bend0, side).
    """
    import sympy as sp

    t = sp.Symbol("theta", real=True)
    us, vs, ws = (sp.symbols(f"{c}0:3", real=True) for c in "uvw")
    u = sp.Matrix(us)
    U = sp.Matrix([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])
    R = sp.eye(3) + sp.sin(t) * U + (1 - sp.cos(t)) * U * U
    diff = R * sp.Matrix(vs) - sp.Matrix(ws)
    chord = sp.sqrt(diff.dot(diff))
    d_chord = sp.lambdify((t, us, vs, ws), sp.diff(chord, t), "numpy")
    p, q, a, b0, side = sp.symbols("p q a b0 side", real=True)
    span = sp.sqrt((p + a * side * (b0 + t)) ** 2 + q**2)  # |bend| = side * bend on that side
    d_wrap = sp.lambdify((t, p, q, a, b0, side), sp.diff(span, t), "numpy")
    return d_chord, d_wrap


def _rodrigues(u, t):
    U = np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])
    return np.eye(3) + np.sin(t) * U + (1 - np.cos(t)) * U @ U


def _wrap_constants(u, v, w, bend0):
    """p (unrolled width across the fold at zero bend) and q (separation along the fold line)."""
    q = abs(u @ (v - w))
    flat = _rodrigues(u, -bend0) @ v - w  # the span where the summed bend is zero
    return math.sqrt(max(flat @ flat - q * q, 0.0)), q


def _sympy_P(el, axes, theta, frozen=None, convex="wrap"):
    """P from the symbolic chord on the concave side and, on the convex side, the symbolic
    geodesic (wrap) or the arc |z| sign(theta)."""
    n, m = el.n_segments, el.n_tendons
    d_chord, d_wrap = _sympy_derivatives()
    P = np.zeros((n, m))
    for i in range(n):
        u = el.axis_table[i, axes[i]]
        q = el.joint_points[i]
        bend = theta[i] + (0.0 if frozen is None else frozen.bend[i])
        for j in range(m):
            z = el.tendon_z[j]
            v = el.fixation_points[j, i + 1] - q
            if frozen is not None:
                v = frozen.rotations[i] @ v
            w = el.fixation_points[j, i] - q
            if np.sign(bend) == np.sign(z):
                P[i, j] = -d_chord(theta[i], u, v, w)
            elif convex == "wrap":
                b0 = bend - theta[i]
                across, along = _wrap_constants(u, v, w, b0)
                P[i, j] = -d_wrap(theta[i], across, along, abs(z), b0, np.sign(bend))
            else:
                P[i, j] = -abs(z) * np.sign(bend)
    return P


@pytest.mark.parametrize("convex", ["wrap", "arc"])
def test_coupling_matrix_against_sympy(element, rng, convex):
    for _ in range(30):
        axes = random_axes(rng, element, ())
        theta = random_theta(rng, (), 3)
        np.testing.assert_allclose(
            sx.coupling_matrix(element, axes, theta, convex=convex),
            _sympy_P(element, axes, theta, convex=convex),
            atol=ROUNDOFF,
        )


@pytest.mark.parametrize("convex", ["wrap", "arc"])
def test_coupling_matrix_against_sympy_in_a_frozen_reference(element, rng, convex):
    frozen = FrozenShape.flat(element).frozen_with(element, np.array([1, 3, 2]), np.array([0.5, -0.4, 0.3]))
    for _ in range(10):
        axes = random_axes(rng, element, ())
        theta = random_theta(rng, (), 3, low=0.6, high=1.0)
        np.testing.assert_allclose(
            sx.coupling_matrix(element, axes, theta, frozen=frozen, convex=convex),
            _sympy_P(element, axes, theta, frozen, convex),
            atol=ROUNDOFF,
        )
    # Finite differences of the lengths in the frozen reference, every model.
    axes = random_axes(rng, element, (4,))
    theta = random_theta(rng, (4,), 3, low=0.6, high=1.0)
    P = sx.coupling_matrix(element, axes, theta, frozen=frozen, convex=convex)
    dL = central_difference(
        lambda t: sx.tendon_lengths(element, axes, t, frozen=frozen, convex=convex), theta
    )
    np.testing.assert_allclose(P, -np.swapaxes(dL, -1, -2), rtol=FD_RTOL, atol=FD_ATOL)


@settings(max_examples=25, deadline=None)
@given(random_elements(), st.integers(0, 2**31 - 1))
def test_coupling_matrix_on_random_elements(el, seed):
    rng = np.random.default_rng(seed)
    axes = random_axes(rng, el, ())
    lo, hi = sx.joint_limits(el, axes)
    theta = random_theta(rng, (), el.n_segments, low=0.05, high=0.9) * np.minimum(hi, -lo) / np.pi
    for convex in ("wrap", "arc"):
        P = sx.coupling_matrix(el, axes, theta, convex=convex)
        np.testing.assert_allclose(P, _sympy_P(el, axes, theta, convex=convex), atol=1e-11)
        dL = central_difference(lambda t, c=convex: sx.tendon_lengths(el, axes, t, convex=c), theta)
        np.testing.assert_allclose(P, -dL.T, rtol=FD_RTOL, atol=FD_ATOL)


def test_zero_and_tiny_angles(element):
    # At a zero bend each column is the one-sided derivative toward the side its tendon pulls.
    P0 = sx.coupling_matrix(element, [1, 0, 3], [0.0, 0.0, 0.0])
    Ptiny_up = sx.coupling_matrix(element, [1, 0, 3], [1e-9, 1e-9, 1e-9])
    Ptiny_dn = sx.coupling_matrix(element, [1, 0, 3], [-1e-9, -1e-9, -1e-9])
    np.testing.assert_allclose(P0[:, 0], Ptiny_up[:, 0], atol=RECOVERED)
    np.testing.assert_allclose(P0[:, 1], Ptiny_dn[:, 1], atol=RECOVERED)
    # Moment arms at the flat strip: a / sqrt(2) across a diagonal, a across a transverse line.
    np.testing.assert_allclose(P0[:, 0], [2.5 / math.sqrt(2), 2.5, 2.5], atol=ROUNDOFF)
    # The geodesic's convex arm is the same |z| sin(gamma) (no kink at the flat strip); the
    # paper's arc gives a on every line.
    np.testing.assert_allclose(Ptiny_dn[:, 0], P0[:, 0], atol=RECOVERED)
    P_arc = sx.coupling_matrix(element, [1, 0, 3], [-1e-9, -1e-9, -1e-9], convex="arc")
    np.testing.assert_allclose(P_arc[:, 0], [2.5, 2.5, 2.5], atol=ROUNDOFF)


def test_coupling_at_the_transverse_fold_is_finite(element):
    fold = math.pi - 2 * math.atan(0.25)
    P = sx.coupling_matrix(element, [3, 3, 3], [fold, fold - 1e-9, fold - 1e-3])
    assert np.all(np.isfinite(P))
    np.testing.assert_allclose(P[:, 0], math.hypot(10, 2.5), rtol=1e-6)


def test_errors(element):
    with pytest.raises(sx.InputError, match="convex"):
        sx.tendon_lengths(element, [1, 0, 3], [0, 0, 0], convex="spiral")
    with pytest.raises(sx.InputError, match="theta"):
        sx.coupling_matrix(element, [1, 0, 3], [[0, 0]])


# -- geodesic wrap (convex="wrap") -----------------------------------------------------------
def _one_joint_element(rng):
    """A one-segment element with a random fold-line angle, fixation points and tendon offsets."""
    length = rng.uniform(10.0, 40.0)
    width = rng.uniform(0.5, 1.0) * length
    half = math.degrees(math.atan(width / length))  # fold lines steeper than this stay inside
    angle = rng.uniform(half, 180.0 - half)
    y = rng.uniform(-0.4, 0.4) * width
    # Fixation points on each side of every candidate: within the ends' margin the lines leave.
    margin = 0.5 * width / math.tan(math.radians(half)) * 0.99
    xs = (rng.uniform(0.0, length / 2 - margin + 1e-9), rng.uniform(length / 2 + margin, length))
    z_up, z_dn = rng.uniform(0.3, 4.0), -rng.uniform(0.3, 4.0)
    tendons = (sx.Tendon(y, z_up, xs), sx.Tendon(y, z_dn, xs))
    cand = (sx.FoldLine.from_degrees(angle, 20.0),)
    thickness = 2 * max(z_up, -z_dn)  # tendons on the faces
    return sx.Element((length,), width, (cand,), (115.0,), tendons, thickness=thickness), math.radians(angle)


def _geodesic_by_minimisation(a_pt, b_pt, q, d, z, bend):
    """Shortest path on the convex face: straight on body A's face to the fold edge (at t_e along
    the fold line), a helix of radius |z| over the fold to t_x, straight on body B's face. Body B
    is taken in its own (unbent) coordinates, so its straight piece is a plain distance."""
    from scipy.optimize import minimize

    edge = lambda t: q + t * d + np.array([0.0, 0.0, z])  # noqa: E731

    def length(t):
        t_e, t_x = t
        helix = math.hypot(abs(z) * abs(bend), t_x - t_e)  # the cylinder's geodesic
        return np.linalg.norm(edge(t_e) - a_pt) + helix + np.linalg.norm(b_pt - edge(t_x))

    t0 = np.array([(a_pt - q) @ d, (b_pt - q) @ d])
    res = minimize(
        length, t0, method="Nelder-Mead", options={"xatol": 1e-11, "fatol": 1e-13, "maxiter": 4000}
    )
    return res.fun


def test_geodesic_spans_against_the_closed_form_and_a_shortest_path(rng):
    for _ in range(12):
        el, angle = _one_joint_element(rng)
        d = np.array([math.cos(angle), math.sin(angle), 0.0])
        n = np.array([math.sin(angle), -math.cos(angle), 0.0])
        q = el.joint_points[0]
        for j, sign in ((0, -1.0), (1, 1.0)):  # each tendon on its convex side
            bend = sign * rng.uniform(0.05, 2.5)
            a_pt, b_pt = el.fixation_points[j, 0], el.fixation_points[j, 1]
            p_a, p_b = abs((a_pt - q) @ n), abs((b_pt - q) @ n)
            along = abs((b_pt - a_pt) @ d)
            z = el.tendon_z[j]
            closed = math.hypot(p_a + p_b + abs(z) * abs(bend), along)
            span = sx.tendon_lengths(el, [1], [bend])[j]
            assert span == pytest.approx(closed, abs=EXACT)
            assert span == pytest.approx(_geodesic_by_minimisation(a_pt, b_pt, q, d, z, bend), abs=1e-7)


def test_wrap_is_the_arc_on_transverse_lines_and_shorter_on_diagonals(element, rng):
    theta = random_theta(rng, (20,), 3)
    transverse = np.full((20, 3), 3)
    np.testing.assert_allclose(
        sx.tendon_lengths(element, transverse, theta),
        sx.tendon_lengths(element, transverse, theta, convex="arc"),
        atol=EXACT,
    )
    diagonal = rng.integers(1, 3, size=(20, 3))
    wrap = sx.tendon_lengths(element, diagonal, theta)
    arc = sx.tendon_lengths(element, diagonal, theta, convex="arc")
    # Shorter wherever the tendon is on the convex side of some joint, equal elsewhere.
    convex_somewhere = np.stack([(theta < 0).any(-1), (theta > 0).any(-1)], -1)
    assert np.all(np.where(convex_somewhere, wrap < arc, np.abs(wrap - arc) <= EXACT))


def test_false_kink_gone_with_the_geodesic(element):
    # The example: with the arc, f2/f1 = 5/6 holds the diagonal joint exactly flat; the
    # geodesic has no kink, so the joint bends toward the stronger tendon.
    arc = sx.forward_statics(element, (1, 0, 3), (6, 5), convex="arc")
    wrap = sx.forward_statics(element, (1, 0, 3), (6, 5))
    assert arc.theta[0] == 0.0
    assert math.degrees(wrap.theta[0]) == pytest.approx(7.2, abs=0.1)
    # Independent check: a scalar root of k theta = P(theta) f on joint 1 alone.
    from scipy.optimize import brentq

    k = element.stiffness_table[0, 1]
    torque = lambda t: k * t - sx.coupling_matrix(element, (1, 0, 3), [t, 0, 0])[0] @ [6, 5]  # noqa: E731
    assert wrap.theta[0] == pytest.approx(brentq(torque, 1e-6, 1.0, xtol=1e-14), abs=1e-9)


def _chord_crosses_the_fold_line(el, axes, theta, i, j):
    """Whether the straight chord across joint i of tendon j (on its convex side) has passed the
    fold line: in the plane normal to the rotation axis it lies on the other side of the axis
    than it did at a small bend."""

    def side(t):
        th = np.zeros(el.n_segments)
        th[i] = t
        bodies = sx.forward_kinematics(el, axes, th).bodies
        a = bodies[i][:3, :3] @ el.fixation_points[j, i] + bodies[i][:3, 3]
        b = bodies[i + 1][:3, :3] @ el.fixation_points[j, i + 1] + bodies[i + 1][:3, 3]
        u = el.axis_table[i, axes[i]]
        return np.sign(np.cross(b - a, el.joint_points[i] - a) @ u)

    return side(theta) != side(np.sign(theta) * 1e-3)


def test_chord_flag_where_it_passes_through_the_fold(element):
    cross_t = math.degrees(2 * math.atan(2.5 / 10.0))  # transverse: 28.07 deg
    cross_d = math.degrees(2 * math.atan(2.5 / (10.0 / math.sqrt(2))))  # diagonal: 38.94 deg
    for axis, cross in ((3, cross_t), (1, cross_d), (2, cross_d)):
        model = sx.tendons.span_model(element, np.array([axis, 0, 0]), None, "chord")
        for deg in (cross - 0.5, cross + 0.5, 60.0, 120.0):
            for sign, j in ((1.0, 1), (-1.0, 0)):  # the convex tendon: lower for theta > 0
                theta = np.array([sign * math.radians(deg), 0.0, 0.0])
                flag = bool(model.through_fold(theta)[0, j])
                assert flag == _chord_crosses_the_fold_line(element, [axis, 0, 0], theta[0], 0, j)
                assert flag == (deg > cross)
                assert not model.through_fold(theta)[0, 1 - j]  # the concave tendon never


def test_convexity_table_deduplicated_in_chunks_equals_the_full_grid(monkeypatch):
    """The per-row convexity check, computed once per distinct row and in chunks, equals the
    check on the full (N, C+1, 2048, m) grid."""
    from dataclasses import replace

    from selaxis import tendons as tn

    rng = np.random.default_rng(5)
    lengths = tuple(float(x) for x in rng.uniform(18.0, 30.0, 4)) + (20.0,) * 3
    el = replace(sx.Element.uniform(7), segment_lengths=lengths)  # 4 distinct segments, 3 equal
    monkeypatch.setattr(tn, "_CONVEX_CHUNK", 3)
    for convex in tn.CONVEX_MODELS:
        tn._reference_table.cache_clear()
        ref = tn._reference_table(el, convex)
        model, lo, hi = ref.model, ref.lower, ref.upper
        grid = replace(
            model,
            **{f: getattr(model, f)[..., None, :] for f in tn.SpanModel.PER_TENDON},
            bend0=model.bend0[..., None, :],
        )
        t = np.linspace(0.0, 1.0, 2049)[1:]
        full = []
        for side, bound in ((1.0, hi), (-1.0, lo)):
            slope = grid.slopes(bound[..., None] * t, side)
            second = slope[..., 2:, :] - 2 * slope[..., 1:-1, :] + slope[..., :-2, :]
            scale = np.abs(slope).max(axis=-2, keepdims=True) + 1.0
            full.append(np.all(side * second >= -1e-9 * scale, axis=-2))
        np.testing.assert_array_equal(ref.slope_convex, np.stack(full))
    tn._reference_table.cache_clear()


def test_long_elements_build_in_bounded_time_and_memory():
    """A 5,000-segment element: its tables are built from the distinct segments (this used to
    take 6 GB and a minute)."""
    import tracemalloc

    el = sx.Element.uniform(5000)
    tracemalloc.start()
    eq = sx.forward_statics(el, np.ones(5000, dtype=int), [0.5, 0.0], self_contact=False)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert eq.converged and peak < 300e6, peak
    # The self-contact check visits every pair of bodies: such an element is refused by name.
    with pytest.raises(sx.InputError, match="at most 200 segments.*self_contact=False"):
        sx.forward_statics(el, np.ones(5000, dtype=int), [0.5, 0.0])
    # At the limit it is served: checked, contact-free (a loose coil).
    el = sx.Element.uniform(200)
    eq = sx.forward_statics(el, np.ones(200, dtype=int), [0.5, 0.0])
    assert eq.converged and eq.touching is not None and not eq.touching.any()
