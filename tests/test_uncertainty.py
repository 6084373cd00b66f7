"""Uncertainty propagation: Monte Carlo against independent solves, the linearised estimate
against finite differences on separately built elements, batch shapes, the CLI keys."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import selaxis as sx
import selaxis.uncertainty as unc
from conftest import BATCH_SHAPES, SOLVED
from selaxis._parameters import parameter_set
from selaxis.cli import main


def _independent_linear_std(el, axes, forces, rel=1e-5):
    """sqrt(diag(J Sigma J^T)) with J from central differences, one element per perturbation."""
    ps = parameter_set(el, geometry=False)
    names = [n for n in ps.names if ps.stds[ps.index(n)] > 0]
    ps = ps.subset(names)
    cols = []
    for j in range(len(names)):
        h = rel * ps.values[j]
        up, down = ps.values.copy(), ps.values.copy()
        up[j] += h
        down[j] -= h
        a = sx.forward_statics(ps.apply(up), axes, forces).theta
        b = sx.forward_statics(ps.apply(down), axes, forces).theta
        cols.append((a - b) / (2 * h))
    J = np.stack(cols, -1)
    return np.sqrt(np.einsum("...ip,p,...ip->...i", J, ps.stds**2, J))


def test_monte_carlo_equals_independent_solves():
    """The batched shortcut gives, sample by sample, what a separately built element gives."""
    el = sx.Element.default()
    params, cov = unc.stiffness_spread(el)
    values = unc._draw(params, cov, 40, seed=1)
    steps, _ = unc._steps(el, [((1, 0, 3), (4.0, 0.0))])
    (res,), _ = unc._evaluate(params, values, steps, {})
    for s in range(0, 40, 7):
        eq = sx.forward_statics(params.apply(values[s]), (1, 0, 3), (4.0, 0.0))
        np.testing.assert_allclose(res[0][s], eq.theta, atol=SOLVED)
        np.testing.assert_allclose(res[1][s], eq.tip_position, atol=SOLVED)


def test_fallback_when_the_shortcut_disagrees(monkeypatch):
    el = sx.Element.default()
    fast = sx.propagate(el, (1, 0, 3), (4.0, 0.0), samples=30)
    monkeypatch.setattr(unc, "_CHECK_TOL", -1.0)  # no shortcut passes: one element per sample
    slow = sx.propagate(el, (1, 0, 3), (4.0, 0.0), samples=30)
    np.testing.assert_allclose(slow.theta_samples, fast.theta_samples, atol=SOLVED)
    np.testing.assert_allclose(slow.theta_std_linear, fast.theta_std_linear, rtol=1e-6)


def test_linear_agrees_with_monte_carlo_where_nearly_linear():
    """Small forces keep every joint far from its limits: both spreads agree, and the linearised
    one matches finite differences on separately built elements."""
    el = sx.Element.default()
    u = sx.propagate(el, (1, 0, 3), (1.5, 0.0), samples=4000, seed=2)
    ref = _independent_linear_std(el, (1, 0, 3), (1.5, 0.0))
    np.testing.assert_allclose(u.theta_std_linear, ref, rtol=1e-4)
    np.testing.assert_allclose(u.theta_std, ref, rtol=0.06)  # MC error ~ 1/sqrt(2 * 4000) = 1.1 %
    assert u.linear_accurate and u.linear_difference < unc.LINEAR_TOLERANCE
    lin = sx.propagate(el, (1, 0, 3), (1.5, 0.0), method="linear")
    np.testing.assert_allclose(lin.theta_std, ref, rtol=1e-4)
    assert lin.samples == 0 and lin.theta_samples.shape[0] == 0 and lin.linear_difference is None
    # normal percentiles about the nominal for the linearised method
    np.testing.assert_allclose(lin.theta_percentiles[1], lin.theta, atol=1e-15)


def test_a_joint_at_its_limit_does_not_spread():
    # every joint at its fold: the paper's model (with self-contact the middle joint is held by
    # the end bodies meeting, also independent of the stiffness; tests/test_contact.py)
    u = sx.propagate(sx.Element.default(), (3, 3, 3), (20.0, 0.0), samples=200, self_contact=False)
    np.testing.assert_allclose(u.theta_std, 0.0, atol=1e-12)
    np.testing.assert_allclose(u.tip_std, 0.0, atol=1e-9)


@pytest.fixture(scope="module")
def paper_spread() -> unc.Uncertainty:
    """Fig. 5a's spread at the defaults (2000 samples, seed 0): one propagation for the two tests
    that read it (the issue's number, and the reference of the CLI's --uncertainty)."""
    return sx.propagate(sx.Element.default(), (1, 0, 3), (4.0, 0.0))


def test_paper_example_spread(paper_spread):
    """The issue's number: Table I's spread moves the third joint of Fig. 5a by about 11 deg."""
    u = paper_spread
    assert 9.5 < np.degrees(u.theta_std[2]) < 12.5
    assert u.theta_percentiles.shape == (3, 3) and u.percentiles.tolist() == [5.0, 50.0, 95.0]
    lo, mid, hi = u.theta_percentiles
    assert np.all(lo < mid) and np.all(mid < hi)


@pytest.mark.parametrize("shape", BATCH_SHAPES)
def test_batch_shapes(shape):
    el = sx.Element.default()
    axes = np.broadcast_to([1, 0, 3], shape + (3,))
    forces = np.broadcast_to([2.0, 0.0], shape + (2,))
    u = sx.propagate(el, axes, forces, samples=50)
    assert u.theta_std.shape == shape + (3,) and u.tip_std.shape == shape + (3,)
    assert u.theta_percentiles.shape == (3,) + shape + (3,)
    assert u.theta_samples.shape == (50,) + shape + (3,)
    single = sx.propagate(el, (1, 0, 3), (2.0, 0.0), samples=50)
    np.testing.assert_allclose(u.theta_std, np.broadcast_to(single.theta_std, shape + (3,)), atol=1e-14)


def test_sequence_spread_first_step_is_the_forward_spread():
    el = sx.Element.default()
    steps = [((3, 0, 0), (4.0, 0.0)), ((0, 0, 3), (0.0, 4.0))]
    seq = sx.propagate_sequence(el, steps, samples=300)
    one = sx.propagate(el, (3, 0, 0), (4.0, 0.0), samples=300)
    assert len(seq) == 2
    np.testing.assert_allclose(seq[0].theta_samples, one.theta_samples, atol=SOLVED)
    state = sx.run_sequence(el, steps)
    np.testing.assert_allclose(seq[1].tip, state.tip_position, atol=SOLVED)
    assert np.all(seq[1].tip_std[[0, 2]] > 0.1)


def test_no_spread_and_bad_input():
    el = sx.Element.default()
    exact = sx.Element.uniform(3, candidates=el.candidates[0], solid_stiffness_std=0.0)
    exact = parameter_set(exact, geometry=False).apply(np.array([27.0, 27.0, 21.7, 115.0]), np.zeros(4))
    u = sx.propagate(exact, (1, 0, 3), (4.0, 0.0), samples=20)
    assert u.parameters == ()
    np.testing.assert_allclose(u.theta_std, 0.0, atol=1e-12)
    np.testing.assert_allclose(u.theta_percentiles, np.broadcast_to(u.theta, (3, 3)))
    with pytest.raises(sx.InputError, match="method"):
        sx.propagate(el, (1, 0, 3), (4.0, 0.0), method="exact")
    with pytest.raises(sx.InputError, match="percentiles"):
        sx.propagate(el, (1, 0, 3), (4.0, 0.0), percentiles=(0.0, 50.0))
    with pytest.raises(sx.InputError, match="samples"):
        sx.propagate(el, (1, 0, 3), (4.0, 0.0), samples=0)
    wide = parameter_set(el, geometry=False).apply(
        np.array([27.0, 27.0, 21.7, 115.0]), np.array([1, 1, 15, 11.0])
    )
    with pytest.raises(sx.InputError, match="non-positive stiffnesses"):
        sx.propagate(wide, (1, 0, 3), (4.0, 0.0))
    with pytest.raises(sx.InputError, match="unknown parameter 'x'"):
        sx.propagate(el, (1, 0, 3), (4.0, 0.0), covariance=np.eye(2), parameters=("transverse", "x"))
    with pytest.raises(sx.InputError, match=r"covariance must be a \(2, 2\) matrix"):
        sx.propagate(el, (1, 0, 3), (4.0, 0.0), covariance=np.eye(3), parameters=("transverse", "solid"))
    with pytest.raises(sx.InputError, match="needs the parameter names"):
        sx.propagate(el, (1, 0, 3), (4.0, 0.0), covariance=np.eye(2))


def test_calibrated_covariance_propagates():
    el = sx.Element.default()
    cov = np.array([[1.0, 0.5], [0.5, 4.0]])
    u = sx.propagate(el, (3, 0, 0), (2.0, 0.0), covariance=cov, parameters=("transverse", "solid"))
    assert u.parameters == ("transverse", "solid")
    np.testing.assert_allclose(u.covariance, cov)
    assert u.linear_accurate


def test_angle_force_bands(tmp_path):
    ax = sx.plot_angle_force_spread(sx.Element.default(), (1, 0, 3), force_max=4.0, n_points=9, samples=400)
    bands = {c.get_gid(): c for c in ax.collections if c.get_gid()}
    assert {"band-1", "band-2", "band-3"} <= set(bands)
    # half the band's width at 2 N is close to the linearised std from separately built elements
    verts = bands["band-3"].get_paths()[0].vertices
    at2 = verts[np.isclose(verts[:, 0], 2.0)][:, 1]
    ref = np.degrees(_independent_linear_std(sx.Element.default(), (1, 0, 3), (2.0, 0.0))[2])
    assert (at2.max() - at2.min()) / 2 == pytest.approx(ref, rel=0.15)
    r = CliRunner().invoke(
        main,
        [
            "angle-force",
            "--axes",
            "1,0,3",
            "--uncertainty",
            "--samples",
            "200",
            "-o",
            str(tmp_path / "a.png"),
            "--dpi",
            "40",  # the bands are checked on the Axes above; here that the command writes them
        ],
    )
    assert r.exit_code == 0, r.output
    assert (tmp_path / "a.png").stat().st_size > 1000


def test_angle_force_json_carries_the_bands_the_figure_draws():
    # (--json --uncertainty printed the nominal curve alone, and --samples changed nothing)
    el = sx.Element.default()
    args = ["angle-force", "--axes", "1,0,3", "--uncertainty", "--samples", "300", "--points", "9"]
    r = CliRunner().invoke(main, [*args, "--force-max", "4", "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.output)
    f, u = sx.angle_force_spread(el, (1, 0, 3), force_max=4.0, n_points=9, samples=300)
    np.testing.assert_allclose(out["forces_N"], f)
    np.testing.assert_allclose(out["theta_std_deg"], np.degrees(u.theta_std))
    band = out["theta_band_deg"]
    np.testing.assert_allclose(band["lower"], np.degrees(u.theta_percentiles[0]))
    np.testing.assert_allclose(band["upper"], np.degrees(u.theta_percentiles[-1]))
    assert out["samples"] == 300 and out["units"]["theta_band_deg"] == "deg"
    assert np.all(np.asarray(band["lower"]) <= np.asarray(band["upper"]))
    ax = sx.plot_angle_force_spread(el, (1, 0, 3), force_max=4.0, n_points=9, samples=300)
    verts = {c.get_gid(): c.get_paths()[0].vertices for c in ax.collections if c.get_gid()}["band-2"]
    at4 = verts[np.isclose(verts[:, 0], 4.0)][:, 1]
    np.testing.assert_allclose(
        [at4.min(), at4.max()], [band["lower"][-1][1], band["upper"][-1][1]], rtol=1e-12
    )
    plain = json.loads(CliRunner().invoke(main, ["angle-force", "--axes", "1,0,3", "--json"]).output)
    assert "theta_band_deg" not in plain and "samples" not in plain


def test_cli_forward_and_sequence_uncertainty(tmp_path, paper_spread):
    r = CliRunner().invoke(main, ["forward", "--axes", "1,0,3", "--forces", "4,0", "--uncertainty", "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.output)
    u = paper_spread  # sx.propagate(sx.Element.default(), (1, 0, 3), (4.0, 0.0)), computed once
    np.testing.assert_allclose(out["theta_std_deg"], np.degrees(u.theta_std))
    np.testing.assert_allclose(out["tip_std_mm"], u.tip_std)
    assert set(out["theta_percentiles_deg"]) == {"5", "50", "95"}
    assert out["uncertainty"]["method"] == "monte-carlo" and out["uncertainty"]["samples"] == 2000
    text = CliRunner().invoke(main, ["forward", "--axes", "1,0,3", "--forces", "4,0", "--uncertainty"])
    assert "Monte Carlo, 2000 samples (seed 0)" in text.output and "theta std" in text.output
    steps = tmp_path / "s.toml"
    steps.write_text(
        "[[step]]\naxes = [3, 0, 0]\nforces = [4.0, 0.0]\n[[step]]\naxes = [0, 0, 3]\nforces = [0.0, 4.0]\n"
    )
    r = CliRunner().invoke(main, ["sequence", str(steps), "--uncertainty", "--samples", "300", "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.output)
    assert len(out["steps"]) == 2 and "theta_std_deg" in out["steps"][1] and len(out["tip_std_mm"]) == 3
    r = CliRunner().invoke(
        main, ["forward", "--axes", "1,0,3", "--forces", "4,0", "--uncertainty", "--samples", "0"]
    )
    assert r.exit_code == 2 and "samples" in r.output


def test_geometry_covariance_is_solved_per_element():
    """A calibration's tendon offset spreads too; the samples are solved one element each."""
    el = sx.Element.default()
    names = ("transverse", "tendon offset")
    cov = np.diag([1.4**2, 0.05**2])
    u = sx.propagate(el, (3, 0, 0), (2.0, 0.0), samples=40, covariance=cov, parameters=names)
    params, _ = unc.stiffness_spread(el, cov, names)
    draws = unc._draw(params, cov, 40, seed=0)
    for s in (0, 17, 39):
        eq = sx.forward_statics(params.apply(draws[s]), (3, 0, 0), (2.0, 0.0))
        np.testing.assert_allclose(u.theta_samples[s], eq.theta, atol=SOLVED)
    assert u.linear_accurate


def test_convex_is_passed_to_the_statics():
    el = sx.Element.default()
    # both tendons pulled: the one on the convex side follows the span model
    u = sx.propagate(el, (3, 0, 3), (4.0, 1.0), samples=20, convex="chord")
    eq = sx.forward_statics(el, (3, 0, 3), (4.0, 1.0), convex="chord")
    np.testing.assert_allclose(u.theta, eq.theta, atol=SOLVED)
    assert np.abs(u.theta - sx.forward_statics(el, (3, 0, 3), (4.0, 1.0)).theta).max() > 1e-3


@pytest.mark.parametrize("gravity", [None, (0.0, 0.0, -9.81)])
def test_a_sequence_with_solid_segments_is_one_batch_equal_to_independent_replays(monkeypatch, gravity):
    """A solid segment (whose stiffness spreads) stands in the one element as a line of solid
    stiffness, released back to its reference as a solid segment is: a later step that melts it
    starts from the right shape, so every sample of a multi-step sequence is one batch (no element
    is built per sample) and equals its own element's replay."""
    el = sx.Element.default()
    params, cov = unc.stiffness_spread(el)
    assert "solid" in params.names
    values = unc._draw(params, cov, 12, seed=2)
    # segment 2 solid under 6 N, then melted; segments 1 and 3 solid in the second step
    steps, _ = unc._steps(el, [((1, 0, 3), (6.0, 0.0)), ((0, 2, 0), (0.0, 5.0)), ((3, 3, 1), (4.0, 0.0))])
    physics = unc._physics(None, "reference", gravity, True)
    apply = type(params).apply
    with monkeypatch.context() as m:
        m.setattr(type(params), "apply", lambda *a: pytest.fail("an element was built per sample"))
        batched, nominal = unc._evaluate(params, values, steps, physics)
    alone = [unc._replay(apply(params, v), steps, physics) for v in values]
    for k in range(len(steps)):
        for q in range(3):  # angles, loaded tip, tip after the step
            np.testing.assert_allclose(batched[k][q], np.stack([a[k][q] for a in alone]), atol=SOLVED)
    # the samples spread: a solid segment's flex differs from sample to sample
    assert np.ptp(batched[0][0][:, 1]) > 1e-4


@pytest.mark.parametrize(
    "steps",
    [
        [((3, 0, 0), (4.0, 0.0)), ((0, 0, 3), (0.0, 4.0))],
        # every segment melted at every step: no line stands for a solid segment in the one
        # element, whose nominal solid stiffness the springback would still read
        [((3, 3, 3), (4.0, 0.0)), ((1, 2, 3), (0.0, 4.0))],
    ],
)
def test_cast_memory_sequences_propagate_and_match_independent_replays(monkeypatch, steps):
    # Under the cast memory a melted joint springs back by k_melt / k_solid of the sample's own
    # solid stiffness, which the one batched element does not hold: one element per sample.
    el = sx.Element.default()
    params, cov = unc.stiffness_spread(el)
    # every sample's solid stiffness below the nominal one (so one element could hold them all)
    values = np.repeat(params.values[None], 4, axis=0)
    values[:, params.index("solid")] *= np.linspace(0.8, 0.95, 4)
    built = []
    apply = type(params).apply
    physics = unc._physics(None, "cast", None, True)
    cast_steps = unc._steps(el, steps)[0]
    with monkeypatch.context() as m:
        m.setattr(type(params), "apply", lambda self, v: built.append(1) or apply(self, v))
        batched, _ = unc._evaluate(params, values, cast_steps, physics)
    assert len(built) == len(values)
    for v, after in zip(values, batched[-1][2], strict=True):
        alone = sx.run_sequence(apply(params, v), steps, memory="cast")
        np.testing.assert_allclose(after, alone.tip_position, atol=SOLVED)
    # the solid stiffness alone spreads the cast shape (it sets the springback)
    only = sx.propagate_sequence(
        el, steps, samples=50, seed=0, memory="cast", covariance=[[11.0**2]], parameters=("solid",)
    )
    assert only[-1].tip_std.max() > 0.1
    u = sx.propagate_sequence(el, steps, samples=12, seed=3, memory="cast")
    assert np.all(np.isfinite(u[-1].theta_std)) and u[-1].tip_samples.shape[0] == 12
    nominal = sx.run_sequence(el, steps, memory="cast")
    np.testing.assert_allclose(u[-1].tip, nominal.tip_position, atol=1e-9)
    assert np.abs(nominal.tip_position - sx.run_sequence(el, steps).tip_position).max() > 0.1


def test_spread_with_self_contact_is_contact_limited():
    """Every sample of the curl at 12 N is its own contact-limited equilibrium (checked sample by
    sample against a separately built element), and none interpenetrates."""
    from selaxis.contact import body_separation

    el = sx.Element.default()
    u = sx.propagate(el, (3, 3, 3), (12.0, 0.0), samples=30, seed=2, self_contact=True)
    free = sx.propagate(el, (3, 3, 3), (12.0, 0.0), samples=30, seed=2, self_contact=False)
    eq = sx.forward_statics(el, (3, 3, 3), (12.0, 0.0), self_contact=True)
    np.testing.assert_allclose(u.theta, eq.theta, atol=SOLVED)
    assert body_separation(el, (3, 3, 3), free.theta_samples).min() < -1.0  # the paper's model
    assert body_separation(el, (3, 3, 3), u.theta_samples).min() >= -1e-8
    params, cov = unc.stiffness_spread(el)
    values = unc._draw(params, cov, 30, seed=2)
    for s in range(0, 30, 6):
        one = sx.forward_statics(params.apply(values[s]), (3, 3, 3), (12.0, 0.0), self_contact=True)
        np.testing.assert_allclose(u.theta_samples[s], one.theta, atol=1e-7)
    with pytest.raises(sx.InputError, match="self_contact"):
        sx.propagate(el, (3, 3, 3), (12.0, 0.0), samples=3, self_contact="yes")


def test_covariance_and_parameters_are_checked_by_name():
    el = sx.Element.default()
    case = (el, (1, 0, 3), (4.0, 0.0))
    with pytest.raises(sx.InputError, match="^covariance must be an array of numbers, got 'abc'$"):
        sx.propagate(*case, covariance="abc", parameters=("solid",))
    with pytest.raises(sx.InputError, match="^covariance must hold real numbers, got complex values"):
        sx.propagate(*case, covariance=[[1e-2 + 1j]], parameters=("solid",))  # not cast to real
    u = sx.propagate(*case, covariance=np.zeros((0, 0)), parameters=(), samples=10)  # nothing spreads
    assert np.all(u.theta_std < 1e-12)  # (the same case ten times: round-off)
    with pytest.raises(sx.InputError, match="^covariance must be symmetric$"):
        sx.propagate(*case, covariance=[[1.0, 0.5], [0.0, 1.0]], parameters=("solid", "transverse"))
    with pytest.raises(sx.InputError, match=r"^parameters names a parameter twice \('solid'\)"):
        sx.propagate(*case, covariance=np.eye(2), parameters=("solid", "solid"))
    with pytest.raises(
        sx.InputError, match="^parameters must be a parameter name or a sequence of names, got 5$"
    ):
        sx.propagate(*case, covariance=np.eye(1), parameters=5)  # type: ignore[arg-type]
    # one name is one parameter, not its letters
    one = sx.propagate(*case, samples=50, covariance=[[4.0]], parameters="solid")
    listed = sx.propagate(*case, samples=50, covariance=[[4.0]], parameters=("solid",))
    assert one.parameters == ("solid",)
    np.testing.assert_array_equal(one.theta_std, listed.theta_std)


def test_gravity_and_geometry_spreads_are_named_in_their_own_words():
    el = sx.Element.default()
    with pytest.raises(sx.InputError, match=r"^gravity must have 3 components \(gx, gy, gz\)"):
        sx.propagate(el, (1, 0, 3), (4.0, 0.0), samples=20, gravity=np.nan)
    for name, std, words in (
        ("tendon offset", 2.0, "tendon offsets"),
        ("segment length", 10.0, "segment lengths"),
    ):
        with pytest.raises(
            sx.InputError, match=f"^the spread of '{name}' .* mm\\) draws non-positive {words};"
        ):
            sx.propagate(el, (1, 0, 3), (4.0, 0.0), samples=200, covariance=[[std**2]], parameters=(name,))


def test_an_unidentified_calibration_parameter_is_named_and_the_identified_spread_propagates():
    """The README's recipe: a calibration that cannot determine a parameter (no measurement melts
    diagonal -45) gives it an infinite variance; propagate names it and says what to pass instead,
    and the calibration's identified spread propagates in one call."""
    el = sx.Element.default()
    cal = sx.calibrate(el, Path(__file__).resolve().parents[1] / "examples" / "measurements.csv")
    assert not cal.identifiable["diagonal -45"]
    with pytest.raises(
        sx.InputError, match="^covariance: the variance of 'diagonal -45' is not finite"
    ) as err:
        sx.propagate(el, (1, 0, 3), (4.0, 0.0), covariance=cal.covariance, parameters=cal.names)
    assert "cal.identified_covariance" in str(err.value) and "cal.identified_names" in str(err.value)
    u = sx.propagate(
        cal.element, (1, 0, 3), (4.0, 0.0), samples=200,
        covariance=cal.identified_covariance, parameters=cal.identified_names,
    )  # fmt: skip
    assert u.parameters == ("diagonal +45", "transverse", "solid")
    assert np.all(np.isfinite(u.theta_std)) and u.theta_std[2] > 0
