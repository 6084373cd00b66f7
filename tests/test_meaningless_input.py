"""Physically meaningless input is rejected or flagged, in the library and on the command line."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

import selaxis
from selaxis.cli import main

EL = selaxis.Element.default()


def _run(*args: str):
    return CliRunner().invoke(main, list(args))


@pytest.mark.parametrize("thickness", [4.0, 1.0])
def test_a_tendon_outside_the_thickness_is_refused(thickness):
    # The default tendons run at z = +-2.5 mm, on the faces of a 5 mm strip.
    with pytest.raises(selaxis.InputError, match=r"tendon z must lie within the strip's thickness"):
        dataclasses.replace(EL, thickness=thickness)
    assert dataclasses.replace(EL, thickness=5.0).thickness == 5.0  # on the face is fine


def test_a_tendon_outside_the_thickness_in_a_file_is_one_cli_line(tmp_path):
    text = selaxis.io.element_to_toml(EL).replace("thickness = 5.0", "thickness = 3.0")
    assert "thickness = 3.0" in text
    f = tmp_path / "thin.toml"
    f.write_text(text, encoding="utf-8")
    r = _run("forward", "--axes", "1,0,3", "--forces", "4,0", "--element", str(f))
    assert r.exit_code == 2
    assert r.stderr.count("\n") == 1 and "tendon z" in r.stderr


@pytest.mark.parametrize("value", ["555", None, 5.0, b"55"])
def test_segment_lengths_must_be_a_sequence_of_numbers(value):
    with pytest.raises(selaxis.InputError, match="segment_lengths"):
        dataclasses.replace(EL, segment_lengths=value)


def test_numbers_given_as_strings_are_refused():
    with pytest.raises(selaxis.InputError, match=r"segment_lengths\[1\]"):
        dataclasses.replace(EL, segment_lengths=(20.0, "20", 20.0))
    with pytest.raises(selaxis.InputError, match="solid_stiffness"):
        dataclasses.replace(EL, solid_stiffness="111")


def test_forces_so_large_the_energy_overflows_are_refused():
    # Just below the limit the energy is still a finite number; far above it would be inf.
    eq = selaxis.forward_statics(EL, (1, 0, 3), (1e6, 0.0))
    assert np.isfinite(eq.energy) and np.all(np.isfinite(eq.theta))
    for f in (1e7, 1e300):
        with pytest.raises(selaxis.InputError, match=r"forces must be at most 1e\+06 N"):
            selaxis.forward_statics(EL, (1, 0, 3), (f, 0.0))
    r = _run("forward", "--axes", "1,0,3", "--forces", "1e300,0")
    assert r.exit_code == 2 and r.stderr.startswith("selaxis: error: --forces must be at most")


def test_fk_flags_angles_beyond_the_joint_limits():
    lower, upper = selaxis.joint_limits(EL, (1, 0, 3))
    beyond = math.degrees(upper[2]) + 5.0
    r = _run("fk", "--axes", "1,0,3", "--theta", f"20,5,{beyond}", "--json")
    assert r.exit_code == 0
    out = json.loads(r.stdout)
    assert out["beyond_limits"] == [False, False, True]
    np.testing.assert_allclose(out["limits_deg"]["upper"], np.degrees(upper))
    np.testing.assert_allclose(out["limits_deg"]["lower"], np.degrees(lower))
    assert "selaxis: warning: joint(s) 3 beyond their limits" in r.stderr
    within = _run("fk", "--axes", "1,0,3", "--theta", "20,5,90", "--json")
    assert json.loads(within.stdout)["beyond_limits"] == [False, False, False]
    assert "warning" not in within.stderr


def test_a_workspace_of_hours_asks_for_yes():
    # (hours at any rate this machine measures: 4e10 equilibria; 4e8 took under 10 minutes at the
    # compiled kernel's rate, so the sweep ran, and filled the memory, instead of being refused)
    r = _run("workspace", "--mode", "successive", "--steps", "3", "--paths", "1000000000")
    assert r.exit_code == 2
    line = r.stderr.strip()
    assert "40,000,002,560 equilibria" in line and " h here" in line and "--yes" in line


def test_the_workspace_estimate_is_the_count_it_solves():
    from selaxis.cli._workspace import _equilibria_estimate

    r = _run(
        "workspace", "--mode", "successive", "--steps", "2", "--paths", "50", "--n-forces", "4", "--json"
    )
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    est = _equilibria_estimate(EL, "successive", 2, 50, 4)
    assert est == 128 * 4 + 50 * 4
    # the flat strip is counted once more; the shapes dropped as interpenetrating (self-contact)
    # or unconverged were solved too
    assert abs(out["n_configurations"] + out["n_contact"] + out["n_dropped"] - est) <= 1
