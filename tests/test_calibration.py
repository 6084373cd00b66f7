"""Calibration: CSV measurements, weighted least squares, identifiability, TOML output."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import selaxis as sx
from selaxis._parameters import parameter_set
from selaxis.calibration import _lower_scale
from selaxis.cli import main

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "measurements.csv"
#: Stiffnesses of the synthetic "device": diagonal +45, diagonal -45, transverse, solid (N·mm/rad).
TRUE = np.array([25.0, 29.0, 20.0, 100.0])


def _synthetic(rng, n_meas=24, sigma_deg=0.5, element=None):
    """Measurements of a device with stiffnesses TRUE plus normal noise of sigma_deg."""
    el = element or sx.Element.default()
    device = parameter_set(el, geometry=False).apply(TRUE)
    axes = rng.integers(0, 4, size=(n_meas, 3))
    forces = np.zeros((n_meas, 2))
    forces[np.arange(n_meas), rng.integers(0, 2, n_meas)] = rng.uniform(0.5, 4.0, n_meas)
    eq = sx.forward_statics(device, axes, forces)
    sigma = math.radians(sigma_deg)
    theta = eq.theta + rng.normal(size=eq.theta.shape) * sigma
    return sx.Measurements.from_arrays(el, axes, forces, theta=theta, sigma_theta=sigma)


def test_recovery_within_reported_uncertainty_coverage():
    """Over repeated seeds the true stiffnesses lie within 1.96 reported std about 95 % of the time,
    and the standardised errors have unit variance (the std means what it says)."""
    el = sx.Element.default()
    z = []
    for seed in range(10):
        cal = sx.calibrate(el, _synthetic(np.random.default_rng(seed)))
        assert cal.converged and all(cal.identifiable.values())
        est = np.array([cal.parameters[n] for n in cal.names])
        std = np.array([cal.std[n] for n in cal.names])
        z.append((est - TRUE) / std)
    z = np.concatenate(z)
    coverage = np.mean(np.abs(z) < 1.96)
    assert coverage >= 0.85, z
    assert 0.4 < np.mean(z**2) < 1.8, z


def test_fit_names_and_unidentifiable_parameter():
    el = sx.Element.default()
    m = _synthetic(np.random.default_rng(3))
    keep = ~(m.axes == 2).any(1)  # no measurement melts diagonal -45
    m2 = sx.Measurements.from_arrays(
        el, m.axes[keep], m.forces[keep], theta=m.theta[keep], sigma_theta=m.sigma_theta[keep]
    )
    cal = sx.calibrate(el, m2)
    assert cal.names == ("diagonal +45", "diagonal -45", "transverse", "solid")
    assert cal.identifiable["diagonal -45"] is False and cal.std["diagonal -45"] == math.inf
    assert cal.parameters["diagonal -45"] == 27.0  # left at its start
    assert (
        cal.element.candidates[0][1].stiffness == 27.0 and cal.element.candidates[0][1].stiffness_std == 1.0
    )
    assert all(cal.identifiable[n] for n in ("diagonal +45", "transverse", "solid"))
    # the calibrated element carries the fitted values and their stds
    assert cal.element.candidates[1][2].stiffness == pytest.approx(cal.parameters["transverse"])
    assert cal.element.candidates[1][2].stiffness_std == pytest.approx(cal.std["transverse"])
    assert cal.element.solid_stiffness_std[0] == pytest.approx(cal.std["solid"])
    sub = sx.calibrate(el, m2, fit=["transverse", "solid"])
    assert sub.names == ("transverse", "solid")
    with pytest.raises(sx.InputError, match="unknown parameter 'stiff'"):
        sx.calibrate(el, m2, fit="stiff")


def test_geometry_from_tip_readings():
    """Tip-only readings determine the tendon offset together with the transverse stiffness."""
    rng = np.random.default_rng(5)
    el = sx.Element.default()
    params = parameter_set(el)
    device = params.subset(["transverse", "tendon offset"]).apply(np.array([20.0, 2.8]))
    axes = np.tile([3, 3, 3], (12, 1))
    forces = np.zeros((12, 2))
    forces[:6, 0] = np.linspace(0.5, 3.0, 6)
    forces[6:, 1] = np.linspace(0.5, 3.0, 6)
    tip = sx.forward_statics(device, axes, forces).tip_position + rng.normal(size=(12, 3)) * 0.05
    m = sx.Measurements.from_arrays(el, axes, forces, tip=tip, sigma_tip=0.05)
    cal = sx.calibrate(el, m, fit=["transverse", "tendon offset"])
    assert abs(cal.parameters["tendon offset"] - 2.8) < 4 * cal.std["tendon offset"]
    assert abs(cal.parameters["transverse"] - 20.0) < 4 * cal.std["transverse"]
    assert cal.rms_residual_deg is None and cal.rms_residual_mm < 0.1
    assert cal.element.tendons[0].z == pytest.approx(cal.parameters["tendon offset"])


def test_relative_sigma_scales_covariance():
    m = _synthetic(np.random.default_rng(7))
    el = sx.Element.default()
    absolute = sx.calibrate(el, m)
    rel = sx.calibrate(el, sx.Measurements.from_arrays(el, m.axes, m.forces, theta=m.theta))
    assert absolute.absolute_sigma and not rel.absolute_sigma
    for n in absolute.names:  # the same weights give the same estimate
        assert rel.parameters[n] == pytest.approx(absolute.parameters[n], rel=1e-6)
    dof = absolute.n_readings - len(absolute.names)
    factor = math.sqrt(absolute.chi2 / dof)
    for n in absolute.names:
        assert rel.std[n] == pytest.approx(absolute.std[n] * factor, rel=1e-3)


def test_example_file_reads_and_calibrates():
    el = sx.Element.default()
    m = sx.read_measurements(EXAMPLE, el)
    assert m.n_measurements == 14 and m.sigma_given
    assert m.lines[0] == 8  # seven comment/header lines before the first row
    assert np.isnan(m.theta[2, 0]) and np.isnan(m.tip[1]).all()
    cal = sx.calibrate(el, EXAMPLE)
    # the file was made from diagonal +45 28.6, transverse 19.6, solid 104 with noise
    for name, true in (("diagonal +45", 28.6), ("transverse", 19.6), ("solid", 104.0)):
        assert abs(cal.parameters[name] - true) < 4 * cal.std[name], name
    assert not cal.identifiable["diagonal -45"]
    assert cal.residuals.shape == (14, 6)
    assert np.isnan(cal.residuals[2, 0]) and np.isfinite(cal.residuals[2, 1])


@pytest.mark.parametrize(
    "row, message",
    [
        ("1 0 5,4,0,10,5,90,,,,,", "line 3: axes: segment 3 has no axis 5"),
        ("1 0,4,0,10,5,90,,,,,", "line 3: axes must have shape"),
        ("1 0 3,four,0,10,5,90,,,,,", "line 3: f1: 'four' is not a number"),
        ("1 0 3,-1,0,10,5,90,,,,,", "line 3: f1: a tension >= 0 N is required"),
        ("1 0 3,4,0,,,,,,,,", "line 3: no reading"),
        ("1 0 3,4,0,10,5", "line 3: 5 cells for 11 columns"),
        ("1 0 3,4,0,10,5,90,,,,0,", "line 3: sigma_deg must be positive"),
        ("1 0 3,4,0,10,nan,90,,,,,", "line 3: theta2_deg: 'nan' is not finite"),
    ],
)
def test_bad_rows_are_named_and_nothing_is_read(tmp_path, row, message):
    header = "axes,f1,f2,theta1_deg,theta2_deg,theta3_deg,tip_x_mm,tip_y_mm,tip_z_mm,sigma_deg,sigma_mm"
    good = "3 0 0,2,0,28.4,3.1,2.5,,,,0.3,"
    p = tmp_path / "m.csv"
    p.write_text(f"{header}\n{good}\n{row}\n{good}\n")
    with pytest.raises(sx.MeasurementFileError) as err:
        sx.read_measurements(p, sx.Element.default())
    assert message in str(err.value) and "nothing was read" in str(err.value)


def test_every_bad_row_is_listed(tmp_path):
    p = tmp_path / "m.csv"
    p.write_text("# comment\naxes,f1,f2,theta1_deg\n1 0 3,4,0,x\n1 0 3,4,0,1\n9 0 0,1,0,2\n")
    with pytest.raises(sx.MeasurementFileError, match=r"line 3: .*; line 5: "):
        sx.read_measurements(p, sx.Element.default())


@pytest.mark.parametrize(
    "text, message",
    [
        ("axes,f1,f2,theta1_deg,bogus\n", "unknown column 'bogus'"),
        ("axes,f1,theta1_deg\n", "missing column 'f2'"),
        ("axes,f1,f2,sigma_deg\n1 0 0,1,0,1\n", "no theta"),
        ("axes,f1,f2,theta1_deg\n", "no measurements"),
        ("# only a comment\n", "no header"),
    ],
)
def test_bad_headers(tmp_path, text, message):
    p = tmp_path / "m.csv"
    p.write_text(text)
    with pytest.raises(sx.MeasurementFileError, match=message):
        sx.read_measurements(p, sx.Element.default())


def test_too_few_readings():
    el = sx.Element.default()
    m = sx.Measurements.from_arrays(el, [[3, 3, 3]], [[1.0, 0.0]], theta=[[0.1, np.nan, np.nan]])
    with pytest.raises(sx.InputError, match="need more readings than parameters"):
        sx.calibrate(el, m, fit=["transverse", "tendon offset"])


def test_cli_calibrate_json_and_toml_output(tmp_path):
    out = tmp_path / "cal.toml"
    r = CliRunner().invoke(main, ["calibrate", str(EXAMPLE), "--json", "-o", str(out)])
    assert r.exit_code == 0, r.output
    data = json.loads(r.output)
    assert set(data["parameters"]) == {"diagonal +45", "diagonal -45", "transverse", "solid"}
    assert data["parameters"]["diagonal -45"]["std"] is None
    assert data["n_measurements"] == 14 and data["rms_residual_deg"] > 0
    cal = sx.calibrate(sx.Element.default(), EXAMPLE)
    assert data["parameters"]["transverse"]["value"] == pytest.approx(cal.parameters["transverse"])
    assert data["parameters"]["transverse"]["std"] == pytest.approx(cal.std["transverse"])
    loaded = sx.Element.from_toml(out)
    np.testing.assert_allclose(loaded.stiffness_table, cal.element.stiffness_table, rtol=1e-15)
    np.testing.assert_allclose(loaded.fold_angles, cal.element.fold_angles, rtol=1e-14, equal_nan=True)
    assert loaded.candidates[2][2].stiffness_std == pytest.approx(cal.std["transverse"])
    f = CliRunner().invoke(
        main, ["forward", "--axes", "3,0,0", "--forces", "2,0", "--element", str(out), "--json"]
    )
    expect = sx.forward_statics(cal.element, (3, 0, 0), (2.0, 0.0))
    np.testing.assert_allclose(json.loads(f.output)["theta_rad"], expect.theta, atol=1e-12)
    text = CliRunner().invoke(main, ["calibrate", str(EXAMPLE), "--fit", "transverse,solid"])
    assert text.exit_code == 0 and "transverse" in text.output and "diagonal" not in text.output


def test_cli_calibrate_bad_file(tmp_path):
    p = tmp_path / "m.csv"
    p.write_text("axes,f1,f2,theta1_deg\n1 0 3,4,0,x\n")
    r = CliRunner().invoke(main, ["calibrate", str(p)])
    assert r.exit_code == 2
    assert r.output.strip().startswith("selaxis: error:") and "line 2" in r.output
    assert "Traceback" not in r.output
    r = CliRunner().invoke(main, ["calibrate", str(EXAMPLE), "--fit", "nope"])
    assert r.exit_code == 2 and "unknown parameter 'nope'" in r.output


def test_toml_std_keys(tmp_path):
    p = tmp_path / "e.toml"
    p.write_text(
        "solid_stiffness = 100.0\nsolid_stiffness_std = 5.0\n[[axis]]\nangle_deg = 90.0\n"
        'stiffness = 20.0\nstiffness_std = 0.5\nname = "transverse"\n'
    )
    el = sx.Element.from_toml(p)
    assert el.solid_stiffness_std == (5.0, 5.0, 5.0) and el.candidates[0][0].stiffness_std == 0.5
    p.write_text("[[axis]]\nangle_deg = 90.0\nstiffness = 20.0\nstiffness_std = -1.0\n")
    with pytest.raises(sx.ElementFileError, match="stiffness_std must be a finite number >= 0"):
        sx.Element.from_toml(p)
    d = sx.Element.default()
    assert d.solid_stiffness_std == (11.0,) * 3
    assert [c.stiffness_std for c in d.candidates[0]] == [1.0, 1.0, 1.4]
    assert d.scaled_stiffness(2.0).candidates[0][2].stiffness_std == pytest.approx(2.8)


def test_segment_length_stays_valid():
    """The fitted length is bounded so the corner-to-corner diagonals stay inside their segment."""
    rng = np.random.default_rng(11)
    el = sx.Element.uniform(3, length=30.0)  # corner-to-corner diagonals: length >= 30 mm
    assert _lower_scale(el, ["transverse", "segment length"]) == pytest.approx([1e-3, 1.0])
    device = parameter_set(el).subset(["segment length"]).apply(np.array([33.0]))
    axes = np.tile([3, 0, 3], (8, 1))
    forces = np.zeros((8, 2))
    forces[:, 0] = np.linspace(0.5, 3.0, 8)
    tip = sx.forward_statics(device, axes, forces).tip_position + rng.normal(size=(8, 3)) * 0.05
    cal = sx.calibrate(
        el, sx.Measurements.from_arrays(el, axes, forces, tip=tip, sigma_tip=0.05), fit="segment length"
    )
    assert abs(cal.parameters["segment length"] - 33.0) < 4 * cal.std["segment length"]
    assert cal.element.segment_lengths == (cal.parameters["segment length"],) * 3


def test_example_file_is_what_its_script_writes(capsys):
    # run as ``python examples/make_measurements.py`` would (``__name__ == "__main__"``), in this
    # process: without an interpreter and imports of its own (tests/test_examples.py does the same)
    import runpy

    capsys.readouterr()
    runpy.run_path(str(EXAMPLE.parent / "make_measurements.py"), run_name="__main__")
    assert capsys.readouterr().out == EXAMPLE.read_text()


def test_convex_is_passed_to_the_statics():
    el = sx.Element.default()
    axes = np.tile([3, 0, 3], (6, 1))
    forces = np.stack([np.linspace(2.0, 5.0, 6), np.full(6, 1.0)], -1)  # both tendons pulled
    theta = sx.forward_statics(el, axes, forces).theta
    m = sx.Measurements.from_arrays(el, axes, forces, theta=theta)
    arc, chord = sx.calibrate(el, m, fit="transverse"), sx.calibrate(el, m, fit="transverse", convex="chord")
    assert arc.parameters["transverse"] == pytest.approx(21.7, rel=1e-6)  # the data's own model
    assert abs(chord.parameters["transverse"] - 21.7) > 0.1


def _contact_measurements():
    """Twelve measurements of the TRUE device, three of whose shapes are contact-limited (their
    bodies would interpenetrate in the paper's model), with 0.5 deg noise."""
    el = sx.Element.default()
    device = parameter_set(el, geometry=False).apply(TRUE)
    rng = np.random.default_rng(21)
    axes = np.vstack([[[3, 2, 2], [2, 2, 3], [1, 1, 3]], rng.integers(0, 4, size=(9, 3))])
    forces = np.zeros((12, 2))
    forces[:3] = [[5.6, 0.0], [5.9, 0.0], [0.0, 5.6]]
    forces[np.arange(3, 12), rng.integers(0, 2, 9)] = rng.uniform(0.5, 3.0, 9)
    eq = sx.forward_statics(device, axes, forces)
    paper = sx.forward_statics(device, axes, forces, self_contact=False)
    limited = np.abs(eq.theta - paper.theta).max(-1) > 1e-6
    theta = eq.theta + rng.normal(size=eq.theta.shape) * math.radians(0.5)
    meas = sx.Measurements.from_arrays(el, axes, forces, theta=theta, sigma_theta=math.radians(0.5))
    return el, meas, limited


@pytest.fixture(scope="module")
def contact_fit():
    """The fit of :func:`_contact_measurements` on transverse and solid, as a caller makes it (no
    backend named), and the backend every forward-statics call of the fit asked for (a spy that
    passes each call on unchanged): one fit for the two tests below, which only read it."""
    from selaxis import calibration

    asked = []
    solve = calibration.forward_statics

    def spy(*args, **kwargs):
        asked.append(kwargs.get("backend", "not given"))
        return solve(*args, **kwargs)

    el, meas, limited = _contact_measurements()
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(calibration, "forward_statics", spy)
        default = sx.calibrate(el, meas, fit=["transverse", "solid"])
    return el, meas, limited, default, tuple(asked)


def test_fit_runs_on_the_sweeps_backend(contact_fit):
    """A fit is a sweep of repeated small solves: every evaluation asks for the sweeps' backend
    (compiled wherever Numba is installed, whatever the batch size), the one rule of
    :func:`selaxis.workspace._sweep_backend`."""
    from selaxis import workspace

    asked = contact_fit[-1]
    assert asked and set(asked) == {workspace._sweep_backend()}


def test_fit_with_contact_limited_shapes_agrees_across_backends(contact_fit, monkeypatch):
    """Measurements with contact-limited shapes: the fit on the sweeps' backend (compiled where
    Numba is installed) and on NumPy alone give the same parameters, well within their std, and
    recover the device's stiffnesses."""
    el, meas, limited, default, _ = contact_fit
    assert limited.sum() >= 2  # the fit re-solves contact-limited cases at every evaluation
    fit = ["transverse", "solid"]
    monkeypatch.setenv("SELAXIS_BACKEND", "numpy")
    numpy_only = sx.calibrate(el, meas, fit=fit)
    assert default.converged and numpy_only.converged
    for name, true in zip(fit, TRUE[2:], strict=True):
        a, b, std = default.parameters[name], numpy_only.parameters[name], default.std[name]
        assert abs(a - b) <= 1e-3 * std, (name, a, b, std)
        assert abs(a - true) < 4 * std, (name, a, true, std)
    assert default.chi2 == pytest.approx(numpy_only.chi2, rel=1e-6)


def test_no_element_is_named():
    for call in (lambda: sx.calibrate(None, EXAMPLE), lambda: sx.read_measurements(EXAMPLE, None)):
        with pytest.raises(sx.InputError, match="^element must be an Element, got NoneType$"):
            call()  # type: ignore[arg-type]


@pytest.mark.parametrize("measurements", [None, 5])
def test_measurements_that_are_no_file_name_are_named(measurements):
    with pytest.raises(
        sx.InputError, match=f"^measurements must be a Measurements or a file name, got {measurements}$"
    ):
        sx.calibrate(sx.Element.default(), measurements)  # type: ignore[arg-type]


def test_a_file_that_cannot_be_read_is_a_measurement_file_error(tmp_path):
    el = sx.Element.default()
    with pytest.raises(sx.MeasurementFileError, match="m.csv: no such file$"):
        sx.read_measurements(tmp_path / "m.csv", el)
    (tmp_path / "m.csv").write_bytes(b"axes,f1,f2,theta1_deg\n1 0 3,4,0,\xff\n")
    with pytest.raises(sx.MeasurementFileError, match=r"m.csv: not UTF-8 text \(byte 32\)"):
        sx.read_measurements(tmp_path / "m.csv", el)
    with pytest.raises(sx.MeasurementFileError, match="cannot be read"):
        sx.read_measurements(tmp_path, el)  # a folder


def test_measured_readings_are_refused_by_name_as_forces_are():
    el = sx.Element.default()
    with pytest.raises(sx.InputError, match="^theta must hold real numbers, got complex values"):
        sx.Measurements.from_arrays(el, [[1, 0, 3]], [[4.0, 0.0]], theta=[[0.38j, 0.1, 1.68]])
    with pytest.raises(sx.InputError, match="^tip must be an array of numbers"):
        sx.Measurements.from_arrays(el, [[1, 0, 3]], [[4.0, 0.0]], tip=[["a", 0.0, 1.0]])
    m = sx.Measurements.from_arrays(el, [[1, 0, 3]], [[4.0, 0.0]], theta=[[0.38, np.nan, 1.68]])
    assert np.isnan(m.theta[0, 1])  # NaN: not measured
    m = sx.Measurements.from_arrays(
        el, [[1, 0, 3]] * 2, [[4.0, 0.0]] * 2, theta=[[0.38, None, None], [0.1, 0.2, 1.0]]
    )
    assert np.isnan(m.theta[0, 1:]).all() and m.theta[1, 2] == 1.0  # None, as before the check: not measured


def test_fit_names_are_checked_as_propagates_parameters_are():
    el = sx.Element.default()
    with pytest.raises(sx.InputError, match=r"^fit names a parameter twice \('solid'\)"):
        sx.calibrate(el, EXAMPLE, fit=["solid", "solid"])
    with pytest.raises(sx.InputError, match="^fit must name at least one parameter$"):
        sx.calibrate(el, EXAMPLE, fit=[])


def test_the_identified_spread_leaves_out_what_the_data_do_not_determine():
    cal = sx.calibrate(sx.Element.default(), EXAMPLE)
    assert cal.identified_names == ("diagonal +45", "transverse", "solid")
    keep = [cal.names.index(n) for n in cal.identified_names]
    np.testing.assert_array_equal(cal.identified_covariance, cal.covariance[np.ix_(keep, keep)])
    assert np.all(np.isfinite(cal.identified_covariance)) and not cal.identified_covariance.flags.writeable
    assert not np.all(np.isfinite(cal.covariance))  # the full one keeps diagonal -45's inf
