"""Self-contact: slab separations against independent distance computations, constrained shapes."""

import copy
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq, minimize

import selaxis as sx
from conftest import BATCH_SHAPES, fuzz_element, random_axes, random_elements
from selaxis import contact
from selaxis.contact import body_separation, contact_pairs, pair_separations
from selaxis.outlines import body_outlines

FOLD = math.pi - 2 * math.atan(2.5 / 10.0)


def _slab_points(el, axes, theta, b):
    """Vertices of body b's slab in the base frame, from the outlines and the kinematics."""
    poly = body_outlines(el, axes)[b]
    h = el.thickness / 2
    pts = np.vstack([np.column_stack([poly, np.full(len(poly), z)]) for z in (h, -h)])
    T = sx.forward_kinematics(el, axes, theta).bodies[b]
    return pts @ T[:3, :3].T + T[:3, 3]


def _hull_distance(A, B):
    """Euclidean distance between two convex hulls: min |sum w_i a_i - sum v_j b_j| (a QP)."""
    na, nb = len(A), len(B)

    def f(x):
        d = x[:na] @ A - x[na:] @ B
        return d @ d, np.concatenate([2 * A @ d, -2 * B @ d])

    cons = [
        {"type": "eq", "fun": lambda x: x[:na].sum() - 1, "jac": lambda x: np.r_[np.ones(na), np.zeros(nb)]},
        {"type": "eq", "fun": lambda x: x[na:].sum() - 1, "jac": lambda x: np.r_[np.zeros(na), np.ones(nb)]},
    ]
    x0 = np.r_[np.full(na, 1 / na), np.full(nb, 1 / nb)]
    res = minimize(
        f,
        x0,
        jac=True,
        bounds=[(0, 1)] * (na + nb),
        constraints=cons,
        method="SLSQP",
        options={"ftol": 1e-16, "maxiter": 500},
    )
    return math.sqrt(max(res.fun, 0.0))


def _shrunk(P, delta):
    c = P.mean(axis=0)
    return c + (P - c) * (1 - delta)


def test_separation_against_the_distance_of_the_hulls(element, rng):
    checked = 0
    for _ in range(40):
        axes = random_axes(rng, element, ())
        theta = rng.uniform(-2.6, 2.6, 3)
        lo, hi = sx.joint_limits(element, axes)
        theta = np.clip(theta, lo, hi)
        sep = body_separation(element, axes, theta)
        for a, b in contact_pairs(element, axes):
            A, B = _slab_points(element, axes, theta, a), _slab_points(element, axes, theta, b)
            dist = _hull_distance(A, B)
            phi = sep[a, b]
            assert sep[b, a] == phi
            if phi > 1e-6:  # apart: the separating-axis gap is a lower bound of the distance
                assert dist >= phi - 1e-6
            elif phi < -1e-3:  # overlapping: the hulls meet, and still do a little shrunk
                assert dist < 1e-6
                assert _hull_distance(_shrunk(A, 1e-5), _shrunk(B, 1e-5)) < 1e-6
            checked += 1
    assert checked > 30


@pytest.mark.parametrize("shape", BATCH_SHAPES)
def test_separation_batch_shapes(element, rng, shape):
    axes = random_axes(rng, element, shape)
    theta = rng.uniform(-1.0, 1.0, size=tuple(shape) + (3,))
    sep = body_separation(element, axes, theta)
    assert sep.shape == tuple(shape) + (4, 4)
    flat = sep.reshape(-1, 4, 4)
    for i, (ax, th) in enumerate(
        zip(np.broadcast_to(axes, tuple(shape) + (3,)).reshape(-1, 3), theta.reshape(-1, 3), strict=True)
    ):
        np.testing.assert_array_equal(flat[i], body_separation(element, ax, th))


@pytest.mark.parametrize("block", [5, 40])
def test_separations_in_blocks_of_cases_and_pairs_are_the_whole_batch_bit_for_bit(rng, monkeypatch, block):
    """The separating-axis test takes its cases, and a long element's pairs, in blocks (block 5:
    one case, a 6-segment element's pairs in three blocks; 40: two cases at once): each pair's
    phi does not depend on the block it was computed in."""

    el = sx.Element.uniform(6)
    axes = random_axes(rng, el, (12,))
    forces = rng.uniform(0.0, 25.0, (12, el.n_tendons))  # (the paper's model: many curl through)
    theta = sx.forward_statics(el, axes, forces, strict=False, self_contact=False).theta
    whole = [pair_separations(el, axes, theta, None, exact=e) for e in (False, True)]
    assert (whole[1] < 0.0).any() and (whole[1] > 0.0).any()  # touching and apart pairs both
    monkeypatch.setattr(contact, "_SEPARATION_BLOCK", block)
    for exact, ref in zip((False, True), whole, strict=True):
        assert pair_separations(el, axes, theta, None, exact=exact).tobytes() == ref.tobytes()


@pytest.mark.parametrize("n_segments", [3, 6])
def test_a_batch_of_many_axis_selections_is_each_case_alone_bit_for_bit(rng, n_segments):
    """Cases of several axis selections go through one separating-axis test (each selection's
    slabs padded to the element's largest, its checked pairs kept); one case alone takes its own
    selection's slabs: phi is the same, bit for bit, exact or not, with a frozen reference too,
    and +inf on exactly the pairs a selection does not check."""
    from selaxis.contact import _all_pairs, pair_separations

    el = sx.Element.default() if n_segments == 3 else sx.Element.uniform(n_segments)
    axes = random_axes(rng, el, (40,))
    forces = rng.uniform(0.0, 25.0, (40, el.n_tendons))
    theta = sx.forward_statics(el, axes, forces, strict=False, self_contact=False).theta
    assert len(contact._axis_groups(el, axes)) > 5
    fz = sx.FrozenShape(sx.kinematics._joint_rotations(el, axes, 0.3 * theta), 0.3 * theta)
    pairs = [tuple(p) for p in _all_pairs(n_segments + 1)]
    for frozen in (None, fz):
        for exact in (False, True):
            whole = pair_separations(el, axes, theta, frozen, exact=exact)
            assert (whole < 0.0).any() and np.isfinite(whole).any()
            for i in range(axes.shape[0]):
                fz_i = None if frozen is None else frozen.take(np.array([i]))
                one = pair_separations(el, axes[i : i + 1], theta[i : i + 1], fz_i, exact=exact)
                assert one.tobytes() == whole[i : i + 1].tobytes()
                checked = contact_pairs(el, axes[i])
                assert [p in checked for p in pairs] == np.isfinite(whole[i]).tolist()


def test_the_slsqp_start_is_the_bisection_one_step_at_a_time(element, rng):
    """The SLSQP fallback's start: the onset bisection that asks three steps ahead at once takes
    the same midpoints and decisions as a plain bisection, 50 steps of one phi call each."""
    from selaxis._contact_solver import _bisected_onset
    from selaxis.contact import pair_separations

    axes, forces = _contact_batch(element, rng, 40)
    theta = sx.forward_statics(element, axes, forces, strict=False, self_contact=False).theta
    calls = []
    for r in np.flatnonzero(_interpenetrating_rows(element, axes, forces))[:6]:

        def many(ts, r=r):
            calls.append(len(ts))
            return pair_separations(element, np.repeat(axes[r : r + 1], len(ts), 0), np.array(ts), None)

        lo, hi = 0.0, 1.0
        for _ in range(50):
            mid = 0.5 * (lo + hi)
            one = pair_separations(element, axes[r : r + 1], mid * theta[r : r + 1], None)
            lo, hi = (mid, hi) if one.min() >= 0.0 else (lo, mid)
        assert 0.0 < lo < 1.0
        for depth in (1, 3, 4):
            assert _bisected_onset(theta[r], many, depth=depth) == lo
    # Depth 1: 50 calls of one point; 3: 16 of seven, one of three (the last two steps); 4: 12
    # of fifteen, one of three.
    assert calls.count(1) == 6 * 50 and calls.count(7) == 6 * 16 and calls.count(15) == 6 * 12
    assert calls.count(3) == 6 * 2 and len(calls) == 6 * (50 + 17 + 13)


def test_pairs_skip_adjacent_bodies_and_bodies_joined_at_a_corner(element):
    assert contact_pairs(element, (3, 3, 3)) == ((0, 2), (0, 3), (1, 3))
    # Diagonals +45 then -45 meet at a corner of segment boundary 1: bodies 0 and 2 share it.
    assert (0, 2) not in contact_pairs(element, (1, 2, 3))


def _side_view_gap(theta, t=5.0):
    """Distance between bodies 0 and 3 of an all-transverse curl drawn in the x-z plane: two
    rectangles (length x thickness) placed by hand, their distance by segment-segment distances."""

    def rect(start, angle, length):
        d = np.array([math.cos(angle), math.sin(angle)])
        nrm = np.array([-d[1], d[0]]) * t / 2
        return [start + nrm, start + d * length + nrm, start + d * length - nrm, start - nrm]

    ang = np.cumsum(np.r_[0.0, theta])
    joints = [np.array([10.0, 0.0])]
    for i, length in ((1, 20.0), (2, 20.0)):
        joints.append(joints[-1] + length * np.array([math.cos(ang[i]), math.sin(ang[i])]))
    r0 = rect(np.array([0.0, 0.0]), 0.0, 10.0)
    r3 = rect(joints[2], ang[3], 10.0)

    def seg_dist(p, q, r, s):
        def pt(p, a, b):
            u = np.clip((p - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
            return np.linalg.norm(p - (a + u * (b - a)))

        return min(pt(p, r, s), pt(q, r, s), pt(r, p, q), pt(s, p, q))

    def inside(p, poly):
        def cross2(u, v):
            return u[0] * v[1] - u[1] * v[0]

        sgn = [cross2(poly[(k + 1) % 4] - poly[k], p - poly[k]) for k in range(4)]
        return all(s <= 0 for s in sgn) or all(s >= 0 for s in sgn)

    if any(inside(p, r3) for p in r0) or any(inside(p, r0) for p in r3):
        return -1.0
    return min(seg_dist(r0[i], r0[(i + 1) % 4], r3[j], r3[(j + 1) % 4]) for i in range(4) for j in range(4))


def test_tight_ball_is_contact_limited(element):
    eq = sx.forward_statics(element, (3, 3, 3), (20.0, 0.0), self_contact=True)
    assert eq.self_contact and eq.converged and eq.stable
    np.testing.assert_array_equal(np.argwhere(np.triu(eq.touching)), [[0, 3]])
    # The end joints fold to their limit; the middle one is held where the end bodies meet,
    # found independently from the side view.
    np.testing.assert_allclose(eq.theta[[0, 2]], FOLD, atol=1e-9)
    mid = brentq(lambda m: _side_view_gap([FOLD, m, FOLD]) - 1e-12, 1.5, 2.6, xtol=1e-13)
    assert eq.theta[1] == pytest.approx(mid, abs=1e-7)
    # The paper's model passes the bodies through each other.
    free = sx.forward_statics(element, (3, 3, 3), (20.0, 0.0), self_contact=False)
    assert free.touching is None and free.self_contact is None
    assert body_separation(element, (3, 3, 3), free.theta).min() < -2.0


def test_contact_onset_and_constrained_minimum(element, rng):
    below = sx.forward_statics(element, (3, 3, 3), (4.0, 0.0), self_contact=True)
    assert not below.self_contact and body_separation(element, (3, 3, 3), below.theta).min() > 1.0
    eq = sx.forward_statics(element, (3, 3, 3), (5.0, 0.0), self_contact=True)
    assert eq.self_contact and eq.converged and eq.residual < 1e-5
    assert abs(body_separation(element, (3, 3, 3), eq.theta)[0, 3]) < 1e-9
    # No small contact-free move lowers the energy.
    energy = lambda t: float(sx.potential_energy(element, (3, 3, 3), t, (5.0, 0.0)))  # noqa: E731
    e0 = energy(eq.theta)
    tried = 0
    for _ in range(200):
        t = np.clip(eq.theta + rng.normal(size=3) * 1e-3, eq.lower, eq.upper)
        if body_separation(element, (3, 3, 3), t).min() >= 0.0:
            assert energy(t) >= e0 - 1e-9
            tried += 1
    assert tried > 20


def test_batches_mix_free_and_contact_cases(element):
    forces = np.array([[2.0, 0.0], [20.0, 0.0], [0.0, 20.0]])
    eq = sx.forward_statics(element, (3, 3, 3), forces, self_contact=True)
    np.testing.assert_array_equal(eq.self_contact, [False, True, True])
    one = sx.forward_statics(element, (3, 3, 3), forces[1], self_contact=True)
    np.testing.assert_allclose(eq.theta[1], one.theta, atol=1e-12)
    np.testing.assert_allclose(eq.theta[2], -one.theta, atol=1e-7)  # mirror image
    assert (body_separation(element, (3, 3, 3), eq.theta) >= -1e-9).all()


def test_melt_state_freezes_the_contact_shape(element):
    s = sx.MeltState(element, self_contact=True).step((3, 3, 3), (20.0, 0.0))
    assert s.steps[0].equilibrium.self_contact
    assert body_separation(element, (0, 0, 0), np.zeros(3), frozen=s.frozen).min() >= -1e-9


# -- the compiled check and the batched constrained solve -----------------------------------------
def _contact_batch(el, rng, m):
    axes = random_axes(rng, el, (m,))
    forces = rng.uniform(0.0, 20.0, (m, el.n_tendons))
    return axes, forces


def test_compiled_check_equals_the_numpy_check(element, rng):
    from selaxis.contact import pair_separations

    axes, forces = _contact_batch(element, rng, 400)
    theta = sx.forward_statics(element, axes, forces, strict=False, self_contact=False).theta
    # A frozen reference too: the check poses the bodies itself in the compiled kernel.
    fz = sx.FrozenShape(sx.kinematics._joint_rotations(element, axes, 0.3 * theta), 0.3 * theta)
    for frozen in (None, fz):
        for exact in (False, True):
            a = pair_separations(element, axes, theta, frozen, exact=exact, kind="compiled")
            b = pair_separations(element, axes, theta, frozen, exact=exact, kind="numpy")
            np.testing.assert_array_equal(np.isinf(a), np.isinf(b))
            fin = np.isfinite(a)
            if exact:
                np.testing.assert_allclose(a[fin], b[fin], atol=1e-12)
            # Where either is below 1e-3 mm both are the separating-axis value.
            near = fin & ((a <= 0.0) | (b <= 0.0))
            assert near.sum() > 20
            np.testing.assert_allclose(a[near], b[near], atol=1e-12)


def test_batched_contact_solve_against_slsqp(element):
    from selaxis._contact_solver import _kkt_residual, constrained_equilibrium
    from selaxis.contact import pair_separations

    # 13.33 N and 5 N on the all-transverse strip, and 20 N on both tendons' sides.
    forces = np.array([[13.33, 0.0], [5.0, 0.0], [20.0, 0.0], [0.0, 20.0]])
    eq = sx.forward_statics(element, (3, 3, 3), forces, self_contact=True)
    assert eq.converged.all() and eq.stable.all() and eq.self_contact.all()
    free = sx.forward_statics(element, (3, 3, 3), forces, self_contact=False)
    n = element.n_segments
    for r in range(len(forces)):
        prob = sx.statics._problem(element, (3, 3, 3), forces[r], None, "wrap").joints

        def energy(_r, t, side=None, prob=prob):
            return float(prob.energy(t).sum()), prob.gradient(t, side)

        def phi(t):
            return pair_separations(element, np.array([[3, 3, 3]]), t[None], None, exact=True)[0]

        ref = constrained_equilibrium(
            element, np.array([[3, 3, 3]]), free.theta[r][None], prob.lower[None], prob.upper[None],
            None, energy, 1e-10,
        )  # fmt: skip
        if ref.converged[0]:  # (SLSQP can fail on 13.33 N: it stops short of the fold limit)
            # The same minimum, or its mirror image (the strip is symmetric end to end: at 5 N
            # the symmetric touching shape is a saddle between two mirror-image minima).
            gap = min(
                np.abs(eq.theta[r] - ref.theta[0]).max(), np.abs(eq.theta[r] - ref.theta[0][::-1]).max()
            )
            assert gap < 2e-6
            # As low as SLSQP's up to the contact force times the separation tolerance (1e-8 mm),
            # and below it by at most the contact force (of the order of the tendons' 20 N) times
            # the 1e-5 mm within which SLSQP's check counts a pair as touching, which its shape
            # may stand off (1.13e-6 mm, 1.45e-5 N·mm above the batched solve's, where OpenBLAS
            # runs one thread: SLSQP's last bits, and so its path, depend on it).
            e_batched, e_slsqp = energy(0, eq.theta[r])[0], energy(0, ref.theta[0])[0]
            assert e_slsqp - 20.0 * 1e-5 <= e_batched <= e_slsqp + 1e-6
        # No contact-free shape nearby has lower energy.
        rng = np.random.default_rng(r)
        e0 = energy(0, eq.theta[r])[0]
        for _ in range(100):
            t = np.clip(eq.theta[r] + rng.normal(size=n) * 1e-3, prob.lower, prob.upper)
            if phi(t).min() >= 0.0:
                assert energy(0, t)[0] >= e0 - 1e-9
        # KKT with non-negative multipliers (NNLS on finite differences of phi), independently.
        kkt = _kkt_residual(eq.theta[r], phi, prob.gradient, prob.lower, prob.upper, n)
        assert kkt < 1e-4 * (np.abs(prob.gradient(eq.theta[r])).max() + 1.0)
        assert phi(eq.theta[r]).min() >= -1e-9


def test_five_newton_curl_is_the_asymmetric_minimum(element):
    # The symmetric touching shape is a saddle on the contact surface; the solver steps off it.
    eq = sx.forward_statics(element, (3, 3, 3), (5.0, 0.0), self_contact=True)
    sym = np.radians([134.41258044, 117.95755213, 134.41258044])
    e_sym = float(sx.potential_energy(element, (3, 3, 3), sym, (5.0, 0.0)))
    assert abs(body_separation(element, (3, 3, 3), sym)[0, 3]) < 1e-6
    assert eq.energy < e_sym - 1e-3
    assert abs(eq.theta[0] - eq.theta[2]) > 1e-2


def test_random_batch_never_returns_interpenetrating_shapes(element, rng):
    axes, forces = _contact_batch(element, rng, 300)
    eq = sx.forward_statics(element, axes, forces, self_contact=True, strict=False)
    sep = body_separation(element, axes, eq.theta)
    assert eq.self_contact.sum() > 50
    # Converged cases never interpenetrate beyond the contact tolerance.
    ok = eq.converged
    assert ok.mean() > 0.9
    assert (sep[ok] >= -sx.contact.CONTACT_TOL * element.length).all()


def test_contact_after_the_compiled_kernel_equals_the_numpy_path(element, rng):
    axes, forces = _contact_batch(element, rng, 40)
    a = sx.forward_statics(element, axes, forces, self_contact=True, strict=False, backend="compiled")
    b = sx.forward_statics(element, axes, forces, self_contact=True, strict=False, backend="numpy")
    assert a.self_contact.sum() > 5
    np.testing.assert_array_equal(a.touching, b.touching)
    np.testing.assert_array_equal(a.converged, b.converged)
    np.testing.assert_allclose(a.theta, b.theta, atol=1e-9)
    np.testing.assert_allclose(a.tip, b.tip, atol=1e-7)


def test_cli_self_contact_flag_pair():
    from click.testing import CliRunner

    from selaxis.cli import main

    on = CliRunner().invoke(
        main, ["forward", "--axes", "3,3,3", "--forces", "20,0", "--self-contact", "--json"]
    )
    off = CliRunner().invoke(
        main, ["forward", "--axes", "3,3,3", "--forces", "20,0", "--no-self-contact", "--json"]
    )
    default = CliRunner().invoke(main, ["forward", "--axes", "3,3,3", "--forces", "20,0", "--json"])
    import json

    a, b, c = (json.loads(r.stdout) for r in (on, off, default))
    assert a["self_contact"] is True and b["self_contact"] is None and c == a  # on by default
    np.testing.assert_allclose(np.array(a["theta_rad"])[[0, 2]], FOLD, atol=1e-9)
    assert a["touching"] == [[0, 3]]


def test_cli_warns_when_the_paper_model_passes_bodies_through_each_other():
    from click.testing import CliRunner

    from selaxis.cli import main

    def run(*args: str):
        return CliRunner().invoke(main, ["forward", *args])

    curl = run("--axes", "3,3,3", "--forces", "20,0", "--no-self-contact")
    assert curl.exit_code == 0
    # an independent check of the warning's pairs: the separating-axis values of that shape
    el = sx.Element.default()
    phi = body_separation(el, (3, 3, 3), sx.forward_statics(el, (3, 3, 3), (20, 0), self_contact=False).theta)
    crossing = [f"{a}-{b}" for a, b in np.argwhere(np.triu(phi < 0))]
    assert crossing == ["0-2", "0-3", "1-3"]
    assert f"bodies {', '.join(crossing)} pass through each other" in curl.stderr
    assert "pass through" not in run("--axes", "3,3,3", "--forces", "20,0", "--self-contact").stderr
    assert "pass through" not in run("--axes", "3,3,3", "--forces", "20,0").stderr  # the default
    assert "pass through" not in run("--axes", "1,0,3", "--forces", "4,0").stderr


def test_a_single_contact_case_reports_what_its_batch_reports():
    # The single-case path returns numpy scalars (iterations, residual); the contact re-solve
    # used to leave them at the unconstrained solve's 0 iterations and zero residual.
    el = sx.Element.default()
    one = sx.forward_statics(el, (3, 3, 3), (20.0, 0.0), self_contact=True)
    batch = sx.forward_statics(el, [(3, 3, 3)] * 2, [(20.0, 0.0)] * 2, self_contact=True)
    assert bool(one.self_contact) and int(one.iterations) > 0
    assert int(one.iterations) == int(batch.iterations[0])
    assert float(one.residual) == pytest.approx(float(batch.residual[0]), rel=1e-9, abs=1e-15)
    np.testing.assert_array_equal(one.touching, batch.touching[0])
    np.testing.assert_allclose(one.theta, batch.theta[0], atol=1e-12)


def _kinked_contact_case():
    """The fuzz's false flag (benchmarks/fuzz.py, 120 elements, seed 0): a random 3-segment
    element and cast-memory melt sequence whose last step pulls all three +diagonals with 0.15 N.
    The contact holds joint 2; joints 1 and 3 start on kinks of the tendon term (summed bend 0)."""
    el = fuzz_element(
        3, 22.79228069248823, 19.4030819881771, 4.648428711298129, 146.29714331993625,
        (83.27898142539229, 12.088663114667499, 48.59163071109589),
    )  # fmt: skip
    state = sx.MeltState(el, memory="cast", self_contact=True)
    for axes, forces in (((3, 0, 2), (24.38028473536297, 0.0)), ((2, 1, 0), (0.0, 79.57441776445455)),
                         ((2, 0, 1), (0.0, 0.0))):  # fmt: skip
        state = state.step(axes, forces)
    axes, forces = np.array([1, 1, 1]), np.array([0.1503976688634165, 0.0])
    rest = np.where(axes != 0, -state.frozen.bend, 0.0)  # the cast memory's springs
    return el, state, axes, forces, rest


def _lower_contact_free_neighbour(
    el, axes, forces, frozen, rest, theta, lower, upper, rng, size, gravity=None
):
    """Whether a random contact-free shape within about ``size`` rad of theta has lower energy."""

    def energy(t):
        return sx.potential_energy(el, axes, t, forces, frozen=frozen, rest=rest, gravity=gravity)

    t = np.clip(theta + size * rng.normal(size=(400, theta.shape[-1])), lower, upper)
    free = (body_separation(el, axes, t, frozen=frozen) >= 0.0).all((-2, -1))
    assert free.sum() > 50
    return bool((energy(t)[free] < energy(theta) - 1e-9 * (abs(energy(theta)) + 1.0)).any())


def test_a_contact_shape_on_tendon_kinks_is_a_constrained_minimum(rng):
    from selaxis._contact_solver import _kkt_residual
    from selaxis.contact import pair_separations

    el, state, axes, forces, rest = _kinked_contact_case()
    eq = state.step(axes, forces).steps[-1].equilibrium
    assert eq.converged and eq.self_contact and eq.stable
    fz = state.frozen
    args = (el, axes, forces, fz, rest)
    # Independently: no contact-free shape nearby has lower energy.
    for size in (1e-4, 1e-3):
        assert not _lower_contact_free_neighbour(*args, eq.theta, eq.lower, eq.upper, rng, size)
    # The shape the solver used to return (its own check held each kinked joint by the slopes of
    # its two sides one joint at a time), both kinked joints flat, is not a minimum: a
    # contact-free shape 1e-4 rad away has lower energy, and the KKT check over every piece (each
    # side of each kink) sees it.
    old = np.array([0.0, 0.6541696399837448, 0.0])
    assert _lower_contact_free_neighbour(*args, old, eq.lower, eq.upper, rng, 1e-4)
    prob = sx.statics._problem(el, axes, forces, fz, "wrap", rest=rest).joints
    kink = -prob.model.bend0[:, 0]
    assert np.count_nonzero(old == kink) == 2

    def phi(t):
        return pair_separations(el, axes[None], t[None], fz, exact=True)[0]

    scale = np.abs(prob.gradient(old)).max() + 1.0
    assert _kkt_residual(old, phi, prob.gradient, prob.lower, prob.upper, 3, kink) > 1e-3 * scale
    assert _kkt_residual(eq.theta, phi, prob.gradient, prob.lower, prob.upper, 3, kink) < 1e-5 * scale


def _pinned_slsqp(mp, x):
    """SciPy's SLSQP returning the shape ``x`` (its own run kept, its end replaced); the list of
    the ends it reached itself. Its last bits depend on OpenBLAS's thread count and CPU kernel
    (one thread against two or more; AVX2's kernels against AVX-512's), and from them its path:
    a test of what the solve does with SLSQP's shape pins the shape it returns here (two
    threads, AVX-512)."""
    import scipy.optimize

    ends = []

    def pinned(fun, x0, **kw):
        res = minimize(fun, x0, **kw)
        ends.append(res.x)
        res.x = np.array(x, dtype=float)
        return res

    mp.setattr(scipy.optimize, "minimize", pinned)
    return ends


def test_a_slsqp_shape_a_contact_free_move_lowers_is_not_called_converged():
    """A 4-segment element folded hard (222 N): the SLSQP fallback's shape passes the batched
    solve's KKT check, whose multipliers are the step QP's and sit on contact points a QP step
    (1e-5 rad) away, but not SLSQP's own: a contact-free move of 1e-6 rad of joint 2 lowers the
    energy at about the torques' rate. Both checks must pass, so the case is flagged (a review
    found that accepting the batched check alone called it converged and stable). SLSQP's shape
    is pinned (:func:`_pinned_slsqp`: on one thread, or on AVX2's kernels, SLSQP ends elsewhere,
    flagged too): what this test asks is that the checks after SLSQP flag that shape."""
    el = sx.Element.uniform(
        4, length=35.19815020838836, width=14.634471890890158, offset=2.5009885244361905,
        solid_stiffness=187.4624519585635,
        candidates=[
            sx.FoldLine(0.3940301709453736, 158.92785155829503),
            sx.FoldLine(2.7475624826444194, 109.75316450850646),
            sx.FoldLine(np.pi / 2, 58.13995078956697),
        ],
    )  # fmt: skip
    axes, forces = np.array([0, 0, 3, 3]), np.array([222.25230980503167, 2.6395124986172958])
    # SLSQP's shape on two BLAS threads (it ends on "Positive directional derivative for linesearch")
    slsqp = [2.8592648838979606, 1.5377668436881151, 2.651206937596479, 2.8592648838979606]
    with pytest.MonkeyPatch.context() as mp:
        ends = _pinned_slsqp(mp, slsqp)
        eq = sx.forward_statics(el, axes, forces, strict=False)
    assert len(ends) == 1  # the case went to SLSQP, and its pinned shape was taken
    assert not eq.converged and eq.residual > 100.0
    moved = eq.theta + np.array([0.0, 1e-6, 0.0, 0.0])
    assert (body_separation(el, axes, moved) >= 0.0).all()
    drop = sx.potential_energy(el, axes, eq.theta, forces) - sx.potential_energy(el, axes, moved, forces)
    assert drop > 1e-3


@pytest.mark.parametrize(
    "bend, forces",
    [
        ((-0.0002040310062343812, -0.0004651870819639797, -0.0003054494243922352),
         (73.82386241122238, 0.05565062126206273)),
        # a review's: the point 7.9e-6 mm short of touching
        ((-4.012267696642238e-05, -0.00010439757152707634, -6.565788341046231e-05),
         (69.09716368925865, 1.5718480030192332)),
    ],
)  # fmt: skip
def test_a_shape_held_by_a_force_on_a_point_short_of_touching_is_not_called_converged(
    monkeypatch, bend, forces
):
    """The fuzz's false flag (benchmarks/fuzz.py, seed 3): the step QP's multipliers put 36 N on
    a contact point 2.2e-5 mm short of touching, and that force alone holds joint 1 on its limit
    against 594 N·mm/rad; the loops stopped there on a step below tol and called the shape
    converged and stable, though a contact-free move of 1e-7 rad lowers the energy. Fitted afresh
    to the pairs that touch, the multipliers leave the torque unbalanced: the compiled loop hands
    the case back, the NumPy loop stops it unconverged, and what forward statics reports on
    either backend is no claimed minimum that a contact-free move lowers."""
    import selaxis._contact_solver as S
    from selaxis import _contact_loop_jit as L
    from selaxis.kinematics import FrozenShape

    assert L._SHORT_OF_TOUCHING == S._SHORT_OF_TOUCHING
    el = fuzz_element(
        3, 27.190922968442635, 21.103386115394095, 1.3714321028645406, 201.8033237402262,
        (70.06651171025389, 159.62594261372107, 174.06225637629058),
    )  # fmt: skip
    fz = FrozenShape.flat(el).frozen_with(el, np.array([2, 1, 3]), np.array(bend))
    axes, forces = np.zeros(3, dtype=int), np.array(forces)
    args, solution = _captured_contact_solve(el, monkeypatch, axes, forces, frozen=fz)
    a, b = _both_kinds(args, solution)
    assert not a.converged[0] and not b.converged[0]
    el_, ax, _, lo, hi, fz_c, prob, *_ = args
    onset = S._onset(el, ax, args[2], fz_c, "compiled")[:, None] * args[2]
    assert S._compiled_loop(el, ax, onset, lo, hi, fz_c, prob, args[9], 60)[5][0] == L.HANDED_BACK
    rng = np.random.default_rng(0)
    for backend in ("numpy", "auto"):
        eq = sx.forward_statics(el, axes, forces, frozen=fz, strict=False, backend=backend)
        if not eq.converged:
            continue
        # claimed: then no contact-free move lowers the energy
        v0 = sx.potential_energy(el, axes, eq.theta, forces, frozen=fz)
        for h in (1e-7, 1e-6, 1e-5):
            for _ in range(50):
                d = rng.normal(size=3)
                moved = np.clip(eq.theta + h * d / np.linalg.norm(d), eq.lower, eq.upper)
                if (pair_separations(el, ax, moved[None], fz, exact=True) >= 0.0).all():
                    assert sx.potential_energy(el, axes, moved, forces, frozen=fz) >= v0 - 1e-9


def test_a_slsqp_shape_is_seated_on_contact_by_the_batched_solve(monkeypatch):
    """The fuzz's false flag (benchmarks/fuzz.py, seed 4): a 4-segment element folded by 391 N
    that the batched solve leaves to SLSQP, whose shape, pulled back a hair to the contact-free
    side, passed both checks while a contact-free move lowered the energy by 3e-9 of itself. The
    batched solve started from SLSQP's shape seats it: what forward statics reports, on either
    backend, no contact-free move of 1e-7 to 1e-4 rad lowers. SLSQP's shape is pinned
    (:func:`_pinned_slsqp`: on AVX2's kernels SLSQP ends 1.3e-3 rad away, and the case is
    flagged)."""
    import selaxis._contact_solver as S

    el = fuzz_element(
        4, 36.599399432149156, 16.553339758010736, 4.514428303616253, 125.65886933103691,
        (45.39186879847855, 52.78765393124349, 111.0519566108612),
    )  # fmt: skip
    axes, forces = np.array([2, 0, 1, 2]), np.array([390.73821912348706, 9.940364093960948])
    slsqp = []
    real = S.constrained_equilibrium
    monkeypatch.setattr(S, "constrained_equilibrium", lambda *a, **k: slsqp.append(1) or real(*a, **k))
    _pinned_slsqp(
        monkeypatch, [0.8405704376818363, 2.6578629858269744, 2.062763303792825, 1.9214266785864254]
    )
    rng = np.random.default_rng(0)
    for backend in ("numpy", "auto"):
        eq = sx.forward_statics(el, axes, forces, strict=False, backend=backend)
        assert eq.converged and eq.stable
        v0 = sx.potential_energy(el, axes, eq.theta, forces)
        for size in np.repeat([1e-7, 1e-6, 1e-5, 1e-4], 40):
            moved = np.clip(eq.theta + size * rng.normal(size=4), eq.lower, eq.upper)
            if (body_separation(el, axes, moved) >= 0.0).all():
                assert sx.potential_energy(el, axes, moved, forces) >= v0 - 1e-9 * (abs(v0) + 1.0)
    assert len(slsqp) == 2  # (the case went to SLSQP on each backend)


def _tied_axes_case():
    """The fuzz's false flag (benchmarks/fuzz.py, 120 elements, 30 sequences, seed 0, element 58):
    a random 3-segment element under gravity, reference memory; after a first step the second
    pulls the lower tendon with 0.036 N on axes (3, 1, 3). Bodies 1 and 3 touch there."""
    el = fuzz_element(
        3, 25.733265180100815, 26.894680911165356, 2.3628368357260423, 79.02780552275681,
        (54.518047025988345, 20.623716444032887, 61.6119850239844),
    )  # fmt: skip
    gravity = (-4.746105870925027, 6.54423603522951, 5.5572973446788465)
    state = sx.MeltState(el, memory="reference", gravity=gravity, self_contact=True)
    state = state.step((2, 0, 3), (0.003831183334747296, 104.51512636199332))
    return el, gravity, state, np.array([3, 1, 3]), np.array([0.0, 0.036079078733906714])


def test_a_contact_shape_where_separating_axes_tie_is_a_constrained_minimum():
    from selaxis._contact_solver import _NEAR, _certified, _contact_features
    from selaxis.contact import pair_separations
    from selaxis.gravity import GravityModel, as_gravity

    el, gravity, state, axes, forces = _tied_axes_case()
    eq = state.step(axes, forces).steps[-1].equilibrium
    assert eq.converged and eq.self_contact and eq.stable
    fz = state.frozen
    args = (el, axes, forces, fz, None)
    # Independently: no contact-free shape nearby has lower energy.
    for size, seed in ((1e-4, 1), (1e-3, 2)):
        rng = np.random.default_rng(seed)
        assert not _lower_contact_free_neighbour(*args, eq.theta, eq.lower, eq.upper, rng, size, gravity)
    # The shape the solver used to return is not a minimum: a contact-free shape 1e-4 rad away
    # has lower energy. There several separating axes of bodies 1 and 3 tie (the pair is apart
    # when any of them separates); the solver took the contact points of one, which blocks the
    # descent that another allows, and its check asked the same one.
    old = np.array([-0.0107728359759355, 0.0, 0.0])
    rng = np.random.default_rng(3)
    assert _lower_contact_free_neighbour(*args, old, eq.lower, eq.upper, rng, 1e-4, gravity)
    fz1 = fz.flattened((1,))  # the internal functions take flat rows
    sep = pair_separations(el, axes[None], old[None], fz1, exact=True)
    feat = _contact_features(el, axes[None], old[None], fz1, sep)
    touching = sep[0] <= _NEAR * el.length
    assert touching.sum() == 1 and feat.ties[0][touching][0] >= 2
    # The check over every choice of tied axis refuses the old shape and accepts the new one.
    prob = sx.statics._problem(el, axes, forces, fz, "wrap").joints
    grav = GravityModel.build(el, axes, as_gravity(gravity), fz1, (1,))
    lower, upper = eq.lower[None], eq.upper[None]
    for theta, minimum in ((old, False), (eq.theta, True)):
        ok = _certified(el, axes[None], theta[None], lower, upper, fz1, prob, grav, "numpy")[1]
        assert bool(ok[0]) is minimum


def test_axis_choices_are_every_combination_of_tied_axes():
    import itertools

    from selaxis._contact_solver import _axis_choices

    ties = np.array([[1, 3, 1, 2], [1, 1, 1, 1], [4, 1, 5, 2]])
    ch = _axis_choices(ties, cap=32)
    assert ch.complete.tolist() == [True, True, False]
    for c in range(2):
        rows = ch.rank[ch.case == c]
        want = sorted(itertools.product(*(range(t) for t in ties[c])))
        assert sorted(map(tuple, rows.tolist())) == want
    assert (ch.case == 2).sum() == 32 and len(set(map(tuple, ch.rank[ch.case == 2].tolist()))) == 32
    assert ch.start.tolist() == [0, 6, 7]


def test_inverse_calls_a_shape_whose_bodies_interpenetrate_unreachable(element):
    """The paper's forces hold the 20 N curl of the model without contact, but forward statics
    never returns it: under self-contact (the default) it is not reachable, and the nearest
    configuration is the contact-limited shape those forces give."""
    import json

    from click.testing import CliRunner

    from selaxis.cli import main

    free = sx.forward_statics(element, (3, 3, 3), (20.0, 0.0), self_contact=False)
    assert body_separation(element, (3, 3, 3), free.theta).min() < -0.1  # independently: through
    paper = sx.inverse_statics(element, (3, 3, 3), free.theta, self_contact=False)
    assert paper.reachable and paper.interpenetrating is None
    inv = sx.inverse_statics(element, (3, 3, 3), free.theta)
    assert inv.interpenetrating and not inv.reachable and not inv.forces_unique
    np.testing.assert_allclose(inv.forces_nonneg, paper.forces_nonneg)
    eq = sx.forward_statics(element, (3, 3, 3), inv.forces_nonneg)  # the default model
    assert eq.converged and eq.touching.any()
    np.testing.assert_allclose(inv.theta_nearest, eq.theta, atol=1e-9)
    assert body_separation(element, (3, 3, 3), inv.theta_nearest).min() > -1e-5
    assert inv.distance > 0.1
    # A contact-free target keeps its answer, in a batch with the other.
    ok = sx.forward_statics(element, (1, 0, 3), (4.0, 0.0))
    both = sx.inverse_statics(element, [(3, 3, 3), (1, 0, 3)], np.stack([free.theta, ok.theta]))
    assert both.reachable.tolist() == [False, True] and both.interpenetrating.tolist() == [True, False]
    np.testing.assert_allclose(both.forces_nonneg[1], (4.0, 0.0), atol=1e-9)
    # The CLI says why, and --no-self-contact is the paper's answer.
    theta = ",".join(f"{d:.6f}" for d in np.degrees(free.theta))
    run = CliRunner().invoke(main, ["inverse", "--axes", "3,3,3", "--theta", theta])
    assert run.exit_code == 1 and "bodies pass through each other" in run.output
    run = CliRunner().invoke(main, ["inverse", "--axes", "3,3,3", "--theta", theta, "--json"])
    assert run.exit_code == 1 and json.loads(run.output)["interpenetrating"] is True
    run = CliRunner().invoke(main, ["inverse", "--axes", "3,3,3", "--theta", theta, "--no-self-contact"])
    assert run.exit_code == 0 and "reachable: yes" in run.output


# -- the compiled pieces of the constrained solve against the NumPy ones --------------------------
def test_compiled_step_qp_equals_the_numpy_interior_point(rng):
    from selaxis import _contact_solve_jit
    from selaxis._contact_solver import _step_qp

    r, n, s = 60, 4, 10
    M = rng.normal(size=(r, n, n))
    H = M @ np.swapaxes(M, -1, -2) + 0.1 * np.eye(n)
    grad = rng.normal(size=(r, n)) * 10.0
    jac = rng.normal(size=(r, s, n))
    valid = rng.random((r, s)) < 0.4
    valid[0] = False  # no contact point at all
    d_lo, d_hi = -rng.uniform(0.0, 0.25, (r, n)), rng.uniform(0.0, 0.25, (r, n))
    held = rng.random((r, n)) < 0.15
    held[1] = True  # every joint held
    # Feasible: a point d0 within the bounds (still on the held joints) meets every contact.
    d0 = np.where(held, 0.0, rng.uniform(d_lo, d_hi))
    b = np.einsum("rsn,rn->rs", jac, d0) - rng.uniform(0.0, 0.05, (r, s))
    ref = _step_qp(H, grad, jac, b, valid, d_lo, d_hi, held)
    *out, ok = _contact_solve_jit.step_qp(H, grad, jac, b, valid, d_lo, d_hi, held, 50)
    assert ok.all()
    for a, e in zip(out, ref, strict=True):
        np.testing.assert_allclose(a, e, atol=1e-8 * (np.abs(e).max() + 1.0))
    d = out[0]
    assert (d[held] == 0.0).all() and (out[1][~valid] == 0.0).all()
    # The step is feasible for the linearised contacts and the bounds, independently.
    lin = np.einsum("rsn,rn->rs", jac, np.where(held, 0.0, d))
    assert (lin[valid] >= b[valid] - 1e-9).all() or (~valid).all()
    assert (d >= d_lo - 1e-12).all() and (d <= d_hi + 1e-12).all()


def test_compiled_contact_features_equal_the_numpy_ones(element, rng):
    from dataclasses import fields

    import selaxis._contact_solver as S

    axes, forces = _contact_batch(element, rng, 120)
    el, ax, theta0, *_ = _captured_default_cases(axes, forces)[0]
    r, n = theta0.shape
    # Shapes near contact: the onset along s * theta0, a little past it (bodies overlapping),
    # and a frozen reference (the poses then include it).
    s = S._onset(el, ax, theta0, None, "numpy")[:, None]
    fz = sx.FrozenShape(sx.kinematics._joint_rotations(el, ax, 0.1 * theta0), 0.1 * theta0).flattened((r,))
    checked = 0
    for theta, frozen in ((s * theta0, None), ((s + 0.02) * theta0, None), (s * theta0, fz)):
        sep = S.pair_separations(el, ax, theta, frozen, exact=True)
        near = np.isfinite(sep) & (sep <= 1e-2 * el.length)
        assert near.any(-1).mean() > 0.9
        for rank in (None, rng.integers(0, 4, sep.shape)):
            a = S._contact_features(el, ax, theta, frozen, sep, rank, "numpy")
            b = S._contact_features(el, ax, theta, frozen, sep, rank, "compiled")
            for f in fields(a):
                np.testing.assert_array_equal(getattr(b, f.name), getattr(a, f.name), err_msg=f.name)
            checked += int(near.sum())
            assert a.valid[near].any(-1).all() and not a.valid[~near].any()
    assert checked > 200
    # Tied separating axes: the case of the tie test, every choice of its tied axis.
    el, _, state, axes1, _ = _tied_axes_case()
    fz1 = state.frozen.flattened((1,))
    old = np.array([[-0.0107728359759355, 0.0, 0.0]])
    sep = S.pair_separations(el, axes1[None], old, fz1, exact=True)
    base = S._contact_features(el, axes1[None], old, fz1, sep)
    assert base.ties.max() >= 2
    keys = set()
    for k in range(int(base.ties.max())):
        rank = np.full(sep.shape, k)
        a = S._contact_features(el, axes1[None], old, fz1, sep, rank, "numpy")
        b = S._contact_features(el, axes1[None], old, fz1, sep, rank, "compiled")
        for f in fields(a):
            np.testing.assert_array_equal(getattr(b, f.name), getattr(a, f.name), err_msg=f.name)
        keys.add(tuple(a.key[a.valid]))
    assert len(keys) == int(base.ties.max())  # each choice its own contact points


def _both_kinds(args, solution):
    """The contact solves of captured cases ``args`` by the compiled kind and by NumPy, where one
    of them is ``solution``, what the captured call returned (its own solve of these very
    arguments, of the kind ``args`` names), not made again."""
    import selaxis._contact_solver as S

    el, ax, theta0, lo, hi, fz, prob, grav, kind, tol = args
    common = (el, ax, theta0, lo, hi, fz, prob, grav)
    a = solution if kind == "compiled" else S.solve_contact(*common, "compiled", tol)
    b = solution if kind == "numpy" else S.solve_contact(*common, "numpy", tol)
    return a, b


def _captured_contact_solve(el, monkeypatch, axes, forces, **statics):
    """The arguments forward statics hands the constrained solve (the interpenetrating cases),
    and the solution that call returned, copied as it returned (forward statics then writes the
    SLSQP re-solves of its unconverged cases into its arrays); ``statics`` more arguments of
    forward statics (``frozen``, ``convex``, ``rest``, ...)."""
    import selaxis._contact_solver as S

    captured = []
    solve = S.solve_contact

    def grab(*args, **kw):
        out = solve(*args, **kw)
        if kw.get("start") is None:  # (not the polish of SLSQP's results that follows)
            captured.append((args, copy.deepcopy(out)))
        return out

    monkeypatch.setattr(S, "solve_contact", grab)
    sx.forward_statics(el, axes, forces, strict=False, backend="numpy", **statics)
    monkeypatch.setattr(S, "solve_contact", solve)
    assert len(captured) == 1
    return captured[0]


#: _captured_contact_solve of default-element batches, by batch (:func:`_captured_default_cases`).
_DEFAULT_CAPTURES: dict = {}


def _captured_default_cases(axes, forces):
    """:func:`_captured_contact_solve` of the default element's batch ``axes``, ``forces`` (no
    more arguments of forward statics), made once per process: several tests here and in
    tests/test_contact_solve.py capture the same batches of the conftest rng (60 and 120 cases).
    Each call returns its own deep copy of every argument but the element and of the solution
    (same dtypes, layouts and bits), so that no test sees what another wrote into them."""
    key = (axes.shape, axes.dtype.str, axes.tobytes(), forces.shape, forces.dtype.str, forces.tobytes())
    if key not in _DEFAULT_CAPTURES:
        with pytest.MonkeyPatch.context() as mp:
            _DEFAULT_CAPTURES[key] = _captured_contact_solve(
                sx.Element.default(), mp, axes.copy(), forces.copy()
            )
    args, solution = _DEFAULT_CAPTURES[key]
    return (args[0], *copy.deepcopy(args[1:])), copy.deepcopy(solution)


def test_compiled_contact_solve_equals_the_numpy_solve(element, rng):
    import selaxis._contact_solver as S
    from selaxis import _contact_solve_jit

    axes, forces = _contact_batch(element, rng, 120)
    args, solution = _captured_default_cases(axes, forces)
    el, ax, theta0, lo, hi, fz, prob, grav, kind, tol = args
    assert ax.shape[0] > 15
    # The onset of contact along s * theta0: the compiled bisection and the NumPy one.
    s_c = _contact_solve_jit.onset(ax, theta0, None, sx.contact._check_tables(el), 40)
    np.testing.assert_allclose(s_c, S._onset(el, ax, theta0, None, "numpy"), atol=1e-10)
    a, b = _both_kinds(args, solution)
    np.testing.assert_array_equal(a.converged, b.converged)
    assert a.converged.mean() > 0.9
    energy = prob.energy(a.theta.reshape(-1)).reshape(-1, 3).sum(-1)
    energy_b = prob.energy(b.theta.reshape(-1)).reshape(-1, 3).sum(-1)
    np.testing.assert_allclose(energy, energy_b, rtol=1e-9, atol=1e-9)
    # The same shape, or its mirror image where the case is symmetric end to end (a saddle
    # between two mirror-image minima, which round-off decides).
    same = np.abs(a.theta - b.theta).max(-1) <= 1e-7
    mirror = np.abs(a.theta - b.theta[:, ::-1]).max(-1) <= 1e-7
    assert (same | mirror).all() and same.mean() > 0.8
    # No interpenetration, and no lower-energy contact-free shape nearby (independently).
    sep = body_separation(el, ax, a.theta)
    assert (sep[a.converged] >= -sx.contact.CONTACT_TOL * el.length).all()
    rows = np.flatnonzero(_interpenetrating_rows(el, axes, forces))  # (the batch rows of the cases)
    for r in np.flatnonzero(a.converged)[:6]:
        assert not _lower_contact_free_neighbour(
            el, ax[r], forces[rows[r]], None, None, a.theta[r], lo[r], hi[r], rng, 1e-4
        )


def _interpenetrating_rows(el, axes, forces):
    theta = sx.forward_statics(el, axes, forces, strict=False, self_contact=False).theta
    return (body_separation(el, axes, theta) < -sx.contact.CONTACT_TOL * el.length).any((-2, -1))


def test_a_contact_step_problem_that_breaks_down_leaves_the_case_unconverged(element, monkeypatch):
    # The fuzz found a random element (a held joint, gravity) whose step QP diverges to NaN; the
    # case's KKT residual was NaN and forward statics raised instead of flagging it.
    import selaxis._contact_solver as S

    def diverged(hess, grad, jac, b, valid, d_lo, d_hi, held):
        r, n = grad.shape
        nan = np.full((r, n), np.nan)
        return nan, np.full(valid.shape, np.nan), nan, nan

    monkeypatch.setattr(S, "_step_qp", diverged)
    monkeypatch.setattr(S, "_compiled_step_qp", diverged)
    # (the NumPy loop's QP: the compiled loop has its own, and hands such rows to this one,
    # tests/test_contact_solve.py)
    monkeypatch.setenv("SELAXIS_BACKEND", "numpy")
    forces = np.array([[20.0, 0.0], [0.0, 0.0]])  # the tight ball, and the flat strip
    eq = sx.forward_statics(element, (3, 3, 3), forces, strict=False)
    assert eq.converged.tolist() == [False, True]
    assert np.isfinite(eq.residual).all() and np.isfinite(eq.theta).all()
    # The residual stated is the largest torque at the shape returned (no contact force counted),
    # by central differences of the public energy.
    h, theta = 1e-6, eq.theta[0]
    grad = [
        (sx.potential_energy(element, (3, 3, 3), theta + e, forces[0])
         - sx.potential_energy(element, (3, 3, 3), theta - e, forces[0])) / (2 * h)
        for e in h * np.eye(3)
    ]  # fmt: skip
    assert eq.residual[0] == pytest.approx(np.full(3, np.abs(grad).max()), rel=1e-5)
    with pytest.raises(sx.ConvergenceError):
        sx.forward_statics(element, (3, 3, 3), forces[0])


def test_the_contact_solve_runs_compiled_only_where_its_pieces_need_no_compile(monkeypatch):
    import selaxis._contact_solver as S
    from selaxis import _contact_solve_jit

    monkeypatch.delenv("SELAXIS_BACKEND", raising=False)
    monkeypatch.setattr(_contact_solve_jit, "ready", lambda: True)
    assert S.solve_kind(None, 1) == "compiled"  # Numba is imported in this process
    assert S.solve_kind("numpy", 1) == "compiled"  # (forward statics re-solves on "numpy")
    monkeypatch.setattr(_contact_solve_jit, "ready", lambda: False)  # nothing cached: no compile
    assert S.solve_kind(None, 1) == "numpy"
    assert S.solve_kind(None, 10_000) == "compiled"  # a large batch compiles, as the check does
    monkeypatch.setattr(_contact_solve_jit, "ready", lambda: True)
    monkeypatch.setenv("SELAXIS_BACKEND", "numpy")
    assert S.solve_kind(None, 1) == "numpy"


def _finish_angles(el, prob, rng, r):
    """Angles (R, N) within the limits of ``prob`` where the finish's branches change: random ones,
    exactly on each limit and a hair (LIMIT_TOL's size) inside or outside it (a transverse joint's
    limit is its fold, where the chord vanishes), zero and a hair either side (the kink of the
    tendon term, where the spans switch side), and, for the chord model, a hair either side of
    the bend where a tendon's chord passes through the fold line."""
    from selaxis._joint import LIMIT_TOL

    n = el.n_segments
    lo, hi = prob.lower.reshape(r, n), prob.upper.reshape(r, n)
    cross = prob.model.cross[:, 0].reshape(r, n)
    th = lo + (hi - lo) * rng.random((r, n))
    kind = rng.integers(0, 9, (r, n))
    kind[:8] = np.arange(8)[:, None]  # each kind on every joint at least once
    hair = LIMIT_TOL * rng.choice([-2.0, -0.5, 0.5, 2.0], (r, n))
    side = rng.choice([-1.0, 1.0], (r, n))
    picks = (th, lo, hi, lo + hair, hi + hair, np.zeros((r, n)), 1e-12 * side,
             side * (cross + 1e-12 * rng.choice([-1.0, 1.0], (r, n))), th)  # fmt: skip
    th = np.choose(kind, picks)
    return np.clip(th, lo - 4 * LIMIT_TOL, hi + 4 * LIMIT_TOL)


@pytest.mark.parametrize("convex", ["wrap", "arc", "chord"])
@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(el=random_elements(), seed=st.integers(0, 2**31))
def test_the_compiled_finish_equals_numpys_energy_tip_and_flags(convex, el, seed):
    """The compiled finish of contact-limited cases (selaxis._finish_jit) against NumPy's
    expressions: the energy of the joint diagnosis (SpanModel.spans from the +1 side at a zero
    bend) to 1e-12 relative, the tip of forward_kinematics to 1e-12 (rotation) and 1e-12 of the
    length (position), the flags and margins exactly, the touching pairs as touching_matrix's."""
    from selaxis._contact_solver import compiled_finish
    from selaxis._joint import diagnose
    from selaxis.contact import _all_pairs, touching_matrix, touching_tol
    from selaxis.statics import _problem

    rng = np.random.default_rng(seed)
    r, n = 24, el.n_segments
    axes = rng.integers(0, el.n_candidates + 1, size=(r, n))
    forces = rng.uniform(0.0, 12.0, (r, el.n_tendons)) * (rng.random((r, el.n_tendons)) < 0.7)
    prob = _problem(el, axes, forces, None, convex).joints
    th = _finish_angles(el, prob, rng, r)
    tol = touching_tol(el)
    sep = tol * rng.choice([-2.0, -1.0, -0.5, 0.0, 0.5, 1.0, 2.0], (r, _all_pairs(n + 1).shape[0]))
    got = compiled_finish(el, axes, th, prob, sep)
    diag = diagnose(prob, th.reshape(-1), 1e-10)
    energy = diag.energy.reshape(r, n).sum(-1)
    assert (np.abs(got.energy - energy) <= 1e-12 * np.abs(energy) + 1e-300).all()
    tip = sx.forward_kinematics(el, axes, th).tip
    np.testing.assert_allclose(got.tip[:, :3, :3], tip[:, :3, :3], rtol=0, atol=1e-12)
    np.testing.assert_allclose(got.tip[:, :3, 3], tip[:, :3, 3], rtol=0, atol=1e-12 * el.length)
    np.testing.assert_array_equal(got.tip[:, 3], tip[:, 3])
    np.testing.assert_array_equal(got.at_limit, diag.at_limit.reshape(r, n))
    through = (prob.model.through_fold(th.reshape(-1)) & (prob.f > 0)).any(-1).reshape(r, n)
    np.testing.assert_array_equal(got.through, through)
    lo, hi = prob.lower.reshape(r, n), prob.upper.reshape(r, n)
    np.testing.assert_array_equal(got.margin, np.minimum(hi - th, th - lo))
    np.testing.assert_array_equal(got.solid, (axes == 0) & (np.abs(th) > el.solid_validity))
    np.testing.assert_array_equal(got.touching, touching_matrix(el, sep))
