"""One tool: the same option means the same thing on every command, every JSON carries its units."""

from __future__ import annotations

import json
from pathlib import Path

import click
import numpy as np
import pytest
from click.testing import CliRunner

import selaxis
from selaxis.cli import main
from selaxis.cli._common import DEFAULT_DPI, FORCE_MAX_N, unit_of

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _run(*args: str) -> click.testing.Result:
    return CliRunner().invoke(main, list(args))


def _params(name: str) -> dict[str, click.Parameter]:
    return {p.name: p for p in main.commands[name].params if p.name is not None}


#: Commands that only draw or write files (their output is the file) or start a server.
_NO_JSON = {"plot", "animate", "mjcf", "explore"}


def test_every_computing_command_has_json():
    missing = [n for n in main.commands if n not in _NO_JSON and "as_json" not in _params(n)]
    assert missing == []


@pytest.mark.parametrize("option", ["force_max", "dpi", "convex"])
def test_an_option_has_one_default_and_one_type_everywhere(option):
    seen = {n: _params(n)[option] for n in main.commands if option in _params(n)}
    assert len(seen) >= 3
    # --convex may default to a file's value (None: the sequence's 'convex' key), else it is wrap.
    defaults = {p.default for p in seen.values()} - ({None} if option == "convex" else set())
    assert len(defaults) == 1, {n: p.default for n, p in seen.items()}
    assert len({repr(p.type) for p in seen.values()}) == 1, {n: repr(p.type) for n, p in seen.items()}
    expected = {"force_max": FORCE_MAX_N, "dpi": DEFAULT_DPI, "convex": "wrap"}[option]
    assert defaults == {expected}


def test_dpi_default_is_for_print_and_the_model_has_convex_everywhere():
    assert DEFAULT_DPI >= 150
    uses_model = [
        "forward", "inverse", "sequence", "plan", "workspace", "calibrate", "angle-force", "plot",
        "animate", "mjcf",
    ]  # fmt: skip
    assert [n for n in uses_model if "convex" not in _params(n)] == []


def test_samples_means_monte_carlo_samples_on_every_command():
    opts = [p for n in main.commands for p in main.commands[n].params if "--samples" in p.opts]
    assert len(opts) >= 4
    assert {p.help for p in opts} == {"Monte Carlo samples."}
    assert "--paths" in _params("workspace")["samples"].opts  # workspace's random paths: its own name


def _leaves(obj, key=""):
    """(key, value) of every leaf; a leaf inside a unit-named group (``limits_deg.upper``) takes the
    group's key, whose unit covers it."""
    if isinstance(obj, dict):
        if "unit" in obj:  # a fitted parameter: value, std, initial in its stated unit
            return
        for k, v in obj.items():
            yield from _leaves(v, key if unit_of(key) else k)
    elif isinstance(obj, list):
        for v in obj:
            yield from _leaves(v, key)
    else:
        yield key, obj


#: Keys of plain counts, indices, flags and ratios (no unit), as the scheme documents.
_DIMENSIONLESS = {
    "axes", "converged", "iterations", "stable", "at_limit", "chord_through_fold", "self_contact",
    "solid_beyond_validity", "beyond_limits", "rotation", "within_limits", "reachable", "from_reference",
    "interpenetrating",
    "forces_unique", "n_evaluated", "tendon", "touching", "samples", "seed", "linear_difference",
    "cells", "figure_of_merit", "n_configurations", "n_dropped", "n_contact", "n_forces", "n_paths",
    "samples_per_step", "steps", "line", "chi2", "n_measurements", "n_readings",
}  # fmt: skip


@pytest.mark.parametrize(
    "args",
    [
        ("forward", "--axes", "1,0,3", "--forces", "4,0", "--json"),
        ("inverse", "--axes", "1,0,3", "--theta", "20,5,40", "--json"),
        ("inverse", "--axes", "1,0,3", "--theta", "20,5,140", "--json"),  # unreachable: 'nearest'
        ("fk", "--axes", "1,0,3", "--theta", "20,5,40", "--json"),
        ("sequence", str(EXAMPLES / "steps.toml"), "--json"),
        ("angle-force", "--axes", "1,0,3", "--points", "5", "--json"),
        ("plan", "--target", "25,10,30", "--json"),
        ("workspace", "--json"),
        ("calibrate", str(EXAMPLES / "measurements.csv"), "--json"),
    ],
)
def test_every_number_in_the_json_has_a_unit_or_is_dimensionless(args):
    r = _run(*args)
    assert r.exit_code in (0, 1), r.output
    out = json.loads(r.stdout)
    units = out.pop("units")
    numeric = {k for k, v in _leaves(out) if isinstance(v, (int, float)) and not isinstance(v, bool)}
    without = {k for k in numeric if unit_of(k) is None} - _DIMENSIONLESS
    assert without == set(), f"numbers without a unit: {sorted(without)}"
    # The block names exactly the keys with a unit, and agrees with the suffixes.
    assert {k for k in numeric if unit_of(k)} <= set(units)
    assert all(units[k] == "deg" for k in units if k.endswith("_deg"))
    assert all(units[k] == "mm" for k in units if k.endswith("_mm"))


def test_forward_json_units_name_newtons_and_newton_millimetres():
    out = json.loads(_run("forward", "--axes", "1,0,3", "--forces", "4,0", "--json").stdout)
    assert out["units"]["forces"] == "N"
    assert out["units"]["residual"] == "N·mm"
    assert out["units"]["position"] == "mm"
    assert out["units"]["theta_deg"] == "deg"


def test_angle_force_json_is_the_forward_statics_with_the_solved_saturation_force():
    r = _run("angle-force", "--axes", "1,0,3", "--force-max", "30", "--points", "7", "--json")
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    f = np.array(out["forces_N"])
    np.testing.assert_allclose(f, np.linspace(0, 30, 7))
    el = selaxis.Element.default()
    eq = selaxis.forward_statics(el, (1, 0, 3), np.column_stack([f, np.zeros_like(f)]))
    np.testing.assert_allclose(out["theta_deg"], np.degrees(eq.theta), atol=1e-9)
    fs = out["saturation_forces_N"][2]  # the transverse joint saturates; the grid is 5 N coarse
    tol = out["saturation_tol_N"]
    assert tol < 0.01
    probe = selaxis.forward_statics(el, (1, 0, 3), np.array([[fs, 0.0], [fs - 2 * tol, 0.0]]))
    assert probe.at_limit[0, 2] and not probe.at_limit[1, 2]
    assert out["saturation_forces_N"][0] is None  # the diagonal stays off its limit up to 30 N


def test_angle_force_needs_an_output_or_json():
    r = _run("angle-force", "--axes", "1,0,3")
    assert r.exit_code == 2
    assert "-o/--output" in r.stderr and "--json" in r.stderr


def test_inverse_angle_tolerance_is_named_in_degrees():
    r = _run("inverse", "--axes", "1,0,3", "--theta", "20,5,40", "--angle-tol", "-1")
    assert r.exit_code == 2
    assert "--angle-tol" in r.stderr and "deg" in r.stderr
    assert "rad" not in r.stderr and "theta_tol" not in r.stderr


@pytest.mark.parametrize(
    ("args", "option"),
    [
        (("plan", "--target", "25,10,30", "--angle-tol", "-1", "--target-rpy", "0,0,0"), "--angle-tol"),
        (("plan", "--target", "25,10,30", "--tol", "nan"), "--tol"),
        (("plan", "--target", "25,10,30", "--force-max", "inf"), "--force-max"),
        (("workspace", "--paths", "0"), "--paths"),
        (("workspace", "--steps", "0"), "--steps"),
        (("workspace", "--n-forces", "0"), "--n-forces"),
        (("workspace", "--resolution", "0"), "--resolution"),
        (("forward", "--axes", "1,0,3", "--forces", "4,0", "--uncertainty", "--samples", "1"), "--samples"),
    ],
)
def test_messages_name_the_cli_option_not_the_python_parameter(args, option):
    r = _run(*args)
    assert r.exit_code == 2
    line = r.stderr.strip()
    assert line.startswith("selaxis: error:") and "\n" not in line
    assert option in line
    assert not any(p in line for p in ("angle_tol", "force_max", "n_forces", "samples_per_step"))


def test_sequence_convex_overrides_the_file(tmp_path):
    base = json.loads(_run("sequence", str(EXAMPLES / "steps.toml"), "--json").stdout)
    chord = json.loads(_run("sequence", str(EXAMPLES / "steps.toml"), "--convex", "chord", "--json").stdout)
    assert base["convex"] == "wrap" and chord["convex"] == "chord"
    el = selaxis.Element.default()
    steps = [(s["axes"], s["forces"]) for s in base["steps"]]
    ref = selaxis.run_sequence(el, steps, convex="chord")
    np.testing.assert_allclose(chord["bend_deg"], np.degrees(ref.bend), atol=1e-9)


def test_dpi_is_one_range_everywhere():
    for name in ("plot", "angle-force", "animate", "demo", "workspace", "design", "follow", "simulate"):
        r = _run(name, "--dpi", "0")
        assert r.exit_code == 2, name
        assert "--dpi" in r.stderr, name


def test_an_animation_at_the_default_dpi_is_readable(tmp_path):
    from PIL import Image

    gif = tmp_path / "ramp.gif"
    r = _run("animate", "--axes", "1,0,3", "--forces", "4,0", "--frames", "2", "-o", str(gif))
    assert r.exit_code == 0, r.output
    with Image.open(gif) as im:
        assert im.width >= 640


@pytest.mark.parametrize(
    "args",
    [
        ("plot", "--axes", "1,0,3", "--forces", "4,0", "-o", "{d}/x.png", "--dpi", "30"),
        ("animate", "--axes", "1,0,3", "--forces", "4,0", "-o", "{d}/x.gif", "--frames", "2", "--dpi", "30"),
        ("angle-force", "--axes", "1,0,3", "--samples", "3", "-o", "{d}/a.png", "--dpi", "30"),
        ("mjcf", "--axes", "1,0,3", "-o", "{d}/m.xml"),
    ],
    ids=lambda a: a[0],
)
def test_every_command_that_writes_a_file_creates_its_folder(tmp_path, args):
    folder = tmp_path / "new" / "folder"
    r = _run(*(a.format(d=folder) for a in args))
    assert r.exit_code == 0, r.output
    written = list(folder.iterdir())
    assert len(written) == 1 and written[0].stat().st_size > 0
