import numpy as np
import pytest

import selaxis as sx
from conftest import ANGLE_TOL, ROUNDOFF, SOLVED
from selaxis.io import read_sequence
from selaxis.sequences import MeltState, run_sequence


def test_one_step_equals_forward_statics(element):
    s = MeltState(element).step((1, 0, 3), (4.0, 0.0))
    eq = sx.forward_statics(element, (1, 0, 3), (4.0, 0.0))
    # Under load the step is forward statics; after cooling and release only the melted joints
    # keep their angle, the solid segment 2 springs back flat.
    np.testing.assert_allclose(s.steps[0].poses.tip, eq.tip, atol=ROUNDOFF)
    assert eq.theta[1] > 0.01
    np.testing.assert_allclose(s.bend, [eq.theta[0], 0.0, eq.theta[2]], atol=ROUNDOFF)
    released = sx.forward_kinematics(element, (1, 0, 3), [eq.theta[0], 0.0, eq.theta[2]])
    np.testing.assert_allclose(s.tip, released.tip, atol=ROUNDOFF)


def test_freezing_then_zero_force_keeps_the_shape(element):
    s1 = MeltState(element).step((1, 2, 3), (6.0, 0.0))
    s2 = s1.step((3, 3, 3), (0.0, 0.0))
    np.testing.assert_allclose(s2.steps[-1].theta, 0.0, atol=0)
    np.testing.assert_allclose(s2.tip, s1.tip, atol=ROUNDOFF)
    np.testing.assert_allclose(s2.bend, s1.bend, atol=ROUNDOFF)


def test_the_s_shape_needs_both_tendons(element):
    # Fig. 7: melt one joint, pull the upper tendon, cool; melt another, pull the lower one.
    s = run_sequence(element, [((3, 0, 0), (4.0, 0.0)), ((0, 0, 3), (0.0, 4.0))])
    assert s.bend[0] > 0.5 and s.bend[2] < -0.5
    # No single loading from the flat strip reaches that shape. Equal tensions do hold it (each
    # transverse joint is bistable beyond its buckling tension), but applied from the flat strip
    # they buckle both joints the same way.
    inv = sx.inverse_statics(element, (3, 0, 3), s.bend)
    assert inv.reachable and not inv.from_reference
    np.testing.assert_allclose(inv.forces_nonneg[0], inv.forces_nonneg[1], rtol=1e-9)
    replay = sx.forward_statics(element, (3, 0, 3), inv.forces_nonneg).theta
    assert np.sign(replay[0]) == np.sign(replay[2])
    # Each tendon alone bends both melted joints the same way.
    for f in ((4.0, 0.0), (0.0, 4.0)):
        th = sx.forward_statics(element, (3, 0, 3), f).theta
        assert np.sign(th[0]) == np.sign(th[2])


def test_solid_joints_flex_about_their_frozen_shape(element):
    s1 = MeltState(element).step((3, 0, 0), (4.0, 0.0))
    s2 = s1.step((0, 0, 0), (4.0, 0.0))
    extra = s2.steps[-1].theta
    melted = s1.step((3, 3, 3), (4.0, 0.0)).steps[-1].theta
    # Solid joints give way far less than melted ones would; the frozen joint most of the three,
    # since its frozen bend has lengthened the tendon's moment arm.
    assert np.all(extra > 0) and np.all(extra < 0.5 * melted)
    assert extra[0] > extra[1] == pytest.approx(extra[2])
    # The flex is elastic: released, every solid joint springs back to its frozen shape.
    np.testing.assert_array_equal(s2.bend, s1.bend)
    np.testing.assert_allclose(s2.tip, s1.tip, atol=ROUNDOFF)


def test_re_bending_the_same_axis_continues_from_the_frozen_bend(element):
    s1 = MeltState(element).step((3, 3, 3), (2.0, 0.0))
    s2 = s1.step((3, 3, 3), (2.0, 0.0))
    # The second step starts from the frozen shape: the moment arm is larger there, and the
    # joint limit in the step's angle is the fold minus the frozen bend.
    assert np.all(s2.steps[-1].theta > 0)
    np.testing.assert_allclose(
        s2.steps[-1].equilibrium.upper, np.pi - 2 * np.arctan(0.25) - s1.bend, atol=ROUNDOFF
    )


def test_batched_states(element, rng):
    axes = rng.integers(0, 4, size=(5, 3))
    f = np.zeros((5, 2))
    f[:, 0] = rng.uniform(1, 6, 5)
    s = MeltState(element).step(axes, f).step(axes[::-1], f[:, ::-1])
    assert s.bend.shape == (5, 3) and s.tip.shape == (5, 4, 4)
    for i in range(5):
        one = MeltState(element).step(axes[i], f[i]).step(axes[::-1][i], f[i, ::-1])
        np.testing.assert_allclose(s.tip[i], one.tip, atol=ROUNDOFF)


def test_sequence_file(tmp_path):
    seq = read_sequence("examples/steps.toml")
    steps = seq.steps
    assert len(steps) == 2 and seq.convex == "wrap" and seq.memory == "reference"
    np.testing.assert_array_equal(steps[0][0], [3, 0, 0])
    bad = tmp_path / "bad.toml"
    bad.write_text("[[step]]\nmelt = [[1, 1], [1, 3]]\nforces = [1.0, 0.0]\n")
    with pytest.raises(sx.ElementFileError, match="two axes"):
        read_sequence(bad)
    bad.write_text("[[step]]\naxes = [1, 0, 3]\n")
    with pytest.raises(sx.ElementFileError, match="forces"):
        read_sequence(bad)


def test_errors(element):
    with pytest.raises(sx.InputError, match="non-negative"):
        MeltState(element).step((1, 0, 3), (-1.0, 0.0))
    with pytest.raises(sx.InputError, match="element"):
        MeltState("paper")
    with pytest.raises(sx.InputError, match="pair"):
        run_sequence(element, [(1, 0, 3)])


# ---------------------------------------------------------------- issue 7, reproductions 1 and 2
def test_solid_flex_springs_back_and_only_melted_joints_freeze(element):
    loaded = MeltState(element).step((3, 0, 0), (10.0, 0.0))
    s = loaded.step((0, 0, 0), (0.0, 0.0))
    # Under 10 N the solid joints 2 and 3 flex by about 21.6 deg; released, they spring back.
    assert np.all(np.degrees(loaded.steps[0].theta[1:]) > 20.0)
    np.testing.assert_array_equal(s.bend[1:], 0.0)
    np.testing.assert_array_equal(s.bend[0], loaded.steps[0].theta[0])
    np.testing.assert_allclose(s.tip, sx.forward_kinematics(element, (3, 0, 0), s.bend).tip, atol=ROUNDOFF)


@pytest.mark.parametrize(("axis", "k_melt"), [(3, 21.7), (1, 27.0)])
def test_cast_memory_springs_back_by_k_melt_over_k_solid(element, axis, k_melt):
    s = MeltState(element, memory="cast").step((axis, 0, 0), (6.0, 0.0))
    theta = s.steps[0].theta[0]
    # 19 % for a transverse line, 23 % for a diagonal (Table I: 21.7, 27.0 and 115 N·mm/rad).
    np.testing.assert_allclose(s.bend[0], (1.0 - k_melt / 115.0) * theta, rtol=ROUNDOFF)
    assert round(100 * k_melt / 115.0) == {3: 19, 1: 23}[axis]
    np.testing.assert_array_equal(s.bend[1:], 0.0)


def test_cast_memory_remelting_remembers_only_the_cast(element):
    # The lattice melts again, so the silicone alone acts, at rest flat: the same force gives the
    # same summed bend as a single step from the flat strip, whatever was frozen before.
    s = MeltState(element, memory="cast").step((3, 0, 0), (10.0, 0.0)).step((3, 0, 0), (4.0, 0.0))
    first = s.steps[0].theta[0] * (1.0 - 21.7 / 115.0)
    once = sx.forward_statics(element, (3, 0, 0), (4.0, 0.0)).theta
    np.testing.assert_allclose(first + s.steps[1].theta[0], once[0], atol=SOLVED)
    # With no force a re-melted joint relaxes to flat; a solid one keeps its shape.
    flat = MeltState(element, memory="cast").step((3, 0, 3), (8.0, 0.0)).step((3, 0, 0), (0.0, 0.0))
    np.testing.assert_allclose(flat.bend[0], 0.0, atol=ROUNDOFF)
    assert flat.bend[2] > 1.0
    # The reference memory keeps it.
    kept = MeltState(element).step((3, 0, 3), (8.0, 0.0)).step((3, 0, 0), (0.0, 0.0))
    np.testing.assert_array_equal(kept.bend, kept.steps[0].bend)


def test_cast_memory_needs_a_lattice_stiffer_than_nothing():
    soft = sx.Element.uniform(2, solid_stiffness=20.0)  # below the melted 21.7 and 27.0
    MeltState(soft)  # the reference memory does not care
    with pytest.raises(sx.InputError, match="k_lattice"):
        MeltState(soft, memory="cast")
    with pytest.raises(sx.InputError, match="memory"):
        MeltState(sx.Element.default(), memory="plastic")


def test_a_reference_on_its_fold_is_at_the_limit_not_a_residual(element):
    # With self-contact, step 2's fold is contact-limited (bodies touch; joint 3 still ends on
    # its fold, to the constrained solve's last bit); the paper's model is tested through.
    touched = MeltState(element).step((0, 0, 3), (0.0, 0.004)).step((0, 0, 3), (100.0, 100.0))
    eq2 = touched.steps[1].equilibrium
    assert eq2.touching.any() and eq2.at_limit[2] and abs(eq2.theta[2] - eq2.lower[2]) < 1e-12
    paper = MeltState(element, self_contact=False)
    s = paper.step((0, 0, 3), (0.0, 0.004)).step((0, 0, 3), (100.0, 100.0))
    # Step 2 folds joint 3 onto its lower fold, where the lower tendon's chord vanishes.
    eq2 = s.steps[1].equilibrium
    assert eq2.at_limit[2] and eq2.theta[2] == eq2.lower[2]
    s = s.step((0, 0, 3), (20.0, 20.0))
    eq = s.steps[-1].equilibrium
    # The lower tendon (20 N on an arm of sqrt(10^2 + 2.5^2) mm at the fold) pushes harder into
    # the fold than the upper one (20 N on the 2.5 mm arc) pulls out: it stays there, held.
    assert eq.at_limit[2] and eq.theta[2] == 0.0 and eq.lower[2] == 0.0
    assert eq.converged and eq.stable and eq.residual < 1e-9
    # The upper tendon alone pulls it off the fold, continuously from zero force.
    folded = paper.step((0, 0, 3), (0.0, 0.004)).step((0, 0, 3), (100.0, 100.0))
    pulled = [folded.step((0, 0, 3), (f, 0.0)).steps[-1].equilibrium for f in (0.0, 1e-9, 5.0)]
    assert pulled[0].theta[2] == 0.0 and 0.0 <= pulled[1].theta[2] < 1e-9 < pulled[2].theta[2]
    assert all(e.converged and e.stable for e in pulled) and not pulled[2].at_limit[2]


def test_a_reference_beyond_a_new_limit_never_jumps(element):
    # A transverse joint frozen past its own fold (only a changed line can do that in practice):
    # it is held at its reference, whatever the force, vanishing or not.
    fz = sx.FrozenShape.flat(element).frozen_with(element, np.array([3, 0, 0]), np.array([2.8, 0.0, 0.0]))
    lo, hi = sx.joint_limits(element, (3, 0, 0), frozen=fz)
    assert hi[0] < 0.0
    for f in ((0.0, 0.0), (1e-15, 0.0), (0.0, 1e-15), (1.0, 0.0), (0.0, 1.0), (20.0, 20.0)):
        eq = sx.forward_statics(element, (3, 0, 0), f, frozen=fz)
        assert eq.theta[0] == 0.0 and eq.at_limit[0] and eq.converged and eq.stable
        assert eq.lower[0] == eq.upper[0] == 0.0


def test_flags_on_the_cli(tmp_path):
    from click.testing import CliRunner

    from selaxis.cli import main

    seq = tmp_path / "s.toml"
    seq.write_text('memory = "cast"\n[[step]]\naxes = [3, 0, 0]\nforces = [4.0, 0.0]\n')
    r = CliRunner().invoke(main, ["sequence", str(seq), "--json"])
    assert r.exit_code == 0, r.output
    import json

    out = json.loads(r.output)
    assert out["memory"] == "cast"
    theta = out["steps"][0]["theta_deg"][0]
    np.testing.assert_allclose(out["bend_deg"][0], theta * (1 - 21.7 / 115), rtol=1e-9)
    r = CliRunner().invoke(main, ["sequence", str(seq), "--memory", "reference", "--json"])
    assert json.loads(r.output)["bend_deg"][0] == theta
    seq.write_text('memory = "wax"\n[[step]]\naxes = [3, 0, 0]\nforces = [4.0, 0.0]\n')
    r = CliRunner().invoke(main, ["sequence", str(seq)])
    assert r.exit_code != 0 and "memory" in r.output and "Traceback" not in r.output


@pytest.mark.parametrize("shape", [(), (1,), (3, 2)])
def test_cast_memory_and_rest_take_batch_shapes(element, rng, shape):
    axes = rng.integers(0, 4, size=shape + (3,))
    f = np.zeros(shape + (2,))
    f[..., 0] = rng.uniform(1.0, 8.0, shape)
    s = MeltState(element, memory="cast").step(axes, f).step(axes[..., ::-1], f[..., ::-1])
    assert s.bend.shape == shape + (3,)
    r = sx.springback_fraction(element, axes)
    assert r.shape == shape + (3,)
    flat_axes, flat_f = axes.reshape(-1, 3), f.reshape(-1, 2)
    for i, (a, fi) in enumerate(zip(flat_axes, flat_f, strict=True)):
        one = MeltState(element, memory="cast").step(a, fi).step(a[::-1], fi[::-1])
        np.testing.assert_allclose(s.bend.reshape(-1, 3)[i], one.bend, atol=ROUNDOFF)
    # rest broadcasts like the other inputs: a joint at rest at 0.1 rad with no force sits there.
    rest = np.full(shape + (3,), 0.1)
    eq = sx.forward_statics(element, axes, np.zeros(shape + (2,)), rest=rest)
    np.testing.assert_allclose(eq.theta, rest, atol=ANGLE_TOL)
    V = sx.potential_energy(element, axes, eq.theta, np.zeros(2), rest=rest)
    np.testing.assert_allclose(V, 0.0, atol=ROUNDOFF)


def test_sequence_animation_follows_the_memory_model(element):
    from selaxis.animation import _sequence_frames

    steps = [((3, 0, 0), (4.0, 0.0)), ((3, 0, 3), (0.0, 4.0))]
    for memory in ("reference", "cast"):
        frames = _sequence_frames(element, steps, 2, "arc", memory)
        state = MeltState(element, memory=memory).step(*steps[0]).step(*steps[1])
        np.testing.assert_allclose(frames[-1]["poses"].bodies, state.steps[-1].poses.bodies, atol=SOLVED)
    # In the cast memory the re-melted joint 1 is pulled toward flat, so the shapes differ.
    ref = _sequence_frames(element, steps, 2, "arc", "reference")[-1]["poses"].tip
    cast = _sequence_frames(element, steps, 2, "arc", "cast")[-1]["poses"].tip
    assert np.abs(ref - cast).max() > 1.0


def test_steps_are_contact_limited_by_default(element):
    """A step whose equilibrium would pass bodies through each other is its contact-limited
    equilibrium (the bodies apart by the pair separations, from the step's own frozen reference);
    ``self_contact=False`` keeps the paper's interpenetrating shape."""
    from selaxis.contact import CONTACT_TOL, body_separation

    first = MeltState(element).step((3, 0, 0), (5.0, 0.0))
    real = first.step((0, 3, 3), (20.0, 0.0))
    paper = MeltState(element, self_contact=False).step((3, 0, 0), (5.0, 0.0)).step((0, 3, 3), (20.0, 0.0))
    assert real.self_contact and not paper.self_contact
    limit = -CONTACT_TOL * element.length
    phi = body_separation(element, (0, 3, 3), real.steps[-1].theta, frozen=first.frozen)
    assert phi.min() >= limit and real.steps[-1].equilibrium.self_contact
    phi_paper = body_separation(element, (0, 3, 3), paper.steps[-1].theta, frozen=first.frozen)
    assert phi_paper.min() < -1.0 and paper.steps[-1].equilibrium.touching is None  # mm
    # the step is forward statics with contact from that reference
    eq = sx.forward_statics(element, (0, 3, 3), (20.0, 0.0), frozen=first.frozen, self_contact=True)
    np.testing.assert_allclose(real.steps[-1].theta, eq.theta, atol=1e-12)
    assert run_sequence(element, [((3, 0, 0), (5.0, 0.0)), ((0, 3, 3), (20.0, 0.0))]).self_contact


@pytest.mark.parametrize("steps", [None, 5, "steps"])
def test_steps_that_are_no_sequence_are_named(element, steps):
    with pytest.raises(
        sx.InputError, match=f"^steps must be a sequence of \\(axes, forces\\) pairs, got {steps!r}$"
    ):
        run_sequence(element, steps)


def test_a_generator_of_steps_is_still_a_sequence(element):
    steps = [((3, 0, 0), (4.0, 0.0)), ((0, 0, 3), (0.0, 4.0))]
    np.testing.assert_array_equal(run_sequence(element, iter(steps)).bend, run_sequence(element, steps).bend)


def test_a_states_solver_and_gravity_are_checked_when_it_is_made_and_named(element):
    with pytest.raises(sx.InputError, match="^method must be 'energy' or 'fixed-point', got 'bogus'$"):
        MeltState(element, method="bogus")  # type: ignore[arg-type]
    with pytest.raises(sx.InputError, match=r"^gravity must have 3 components"):
        run_sequence(element, [((3, 0, 0), (4.0, 0.0))], gravity=np.nan)  # type: ignore[arg-type]
    assert MeltState(element, method="fixed-point").method == "fixed-point"
