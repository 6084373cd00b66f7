import numpy as np
import pytest

import selaxis as sx
from conftest import ROUNDOFF
from selaxis._config import sequence_from_toml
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
    el, steps, convex = sequence_from_toml("examples/steps.toml")
    assert len(steps) == 2 and convex == "arc"
    np.testing.assert_array_equal(steps[0][0], [3, 0, 0])
    bad = tmp_path / "bad.toml"
    bad.write_text("[[step]]\nmelt = [[1, 1], [1, 3]]\nforces = [1.0, 0.0]\n")
    with pytest.raises(sx.ElementFileError, match="two axes"):
        sequence_from_toml(bad)
    bad.write_text("[[step]]\naxes = [1, 0, 3]\n")
    with pytest.raises(sx.ElementFileError, match="forces"):
        sequence_from_toml(bad)


def test_errors(element):
    with pytest.raises(sx.InputError, match="non-negative"):
        MeltState(element).step((1, 0, 3), (-1.0, 0.0))
    with pytest.raises(sx.InputError, match="element"):
        MeltState("paper")
    with pytest.raises(sx.InputError, match="pair"):
        run_sequence(element, [(1, 0, 3)])
