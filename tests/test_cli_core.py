import json

import numpy as np
import pytest
from click.testing import CliRunner

import selaxis as sx
from selaxis.cli import main


def run(*args):
    result = CliRunner().invoke(main, list(args))
    return result


def test_forward_json_contract():
    r = run("forward", "--axes", "1,0,3", "--forces", "4,0", "--json")
    assert r.exit_code == 0, r.output
    out = json.loads(r.output)
    for key in ("theta_deg", "theta_rad", "converged", "iterations", "residual", "stable", "at_limit", "tip"):
        assert key in out
    eq = sx.forward_statics(sx.Element.default(), (1, 0, 3), (4.0, 0.0))
    np.testing.assert_allclose(out["theta_rad"], eq.theta)
    np.testing.assert_allclose(out["theta_deg"], eq.theta_deg)
    np.testing.assert_allclose(out["tip"]["position"], eq.tip_position)
    assert np.array(out["tip"]["rotation"]).shape == (3, 3)


def test_inverse_json_contract():
    eq = sx.forward_statics(sx.Element.default(), (1, 0, 3), (4.0, 0.0))
    theta = ",".join(f"{t:.9f}" for t in eq.theta_deg)
    out = json.loads(run("inverse", "--axes", "1,0,3", "--theta", theta, "--json").output)
    np.testing.assert_allclose(out["forces"], [4.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(out["forces_nonneg"], [4.0, 0.0], atol=1e-6)
    assert out["reachable"] is True and out["residual"] < 1e-5
    r = run("inverse", "--axes", "3,0,3", "--theta", "30,10,30", "--json")
    assert r.exit_code == 1  # not reachable: result printed, status 1 (2 is for bad input)
    out = json.loads(r.output)
    assert out["reachable"] is False
    assert len(out["nearest"]["theta_deg"]) == 3 and len(out["nearest"]["forces"]) == 2


def test_fk_and_sequence():
    out = json.loads(run("fk", "--axes", "1,0,3", "--theta", "0,0,0", "--json").output)
    np.testing.assert_allclose(out["tip"]["position"], [60, 0, 0], atol=1e-12)
    assert len(out["bodies"]) == 4
    r = run("sequence", "examples/steps.toml", "--json")
    assert r.exit_code == 0, r.output
    out = json.loads(r.output)
    assert len(out["steps"]) == 2 and out["bend_deg"][0] > 0 > out["bend_deg"][2]
    r = run("sequence", "examples/steps.toml")
    assert "step 2" in r.output


def test_human_output():
    r = run("forward", "--axes", "1,0,3", "--forces", "4,0")
    assert r.exit_code == 0 and "theta (deg)" in r.output and "converged True" in r.output


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (("forward", "--axes", "1,0,5", "--forces", "4,0"), "no axis 5"),
        (("forward", "--axes", "1,0,3", "--forces", "-4,0"), "non-negative"),
        (("forward", "--axes", "1,0,3", "--forces", "4,nan"), "not finite"),
        (("forward", "--axes", "1,x,3", "--forces", "4,0"), "not a whole number"),
        (("forward", "--axes", "1,0,3", "--forces", "4,0", "--element", "nope.toml"), "no such file"),
        (("inverse", "--axes", "1,0,3", "--theta", "20,5"), "needs 3 angles"),
        (("inverse", "--axes", "1,0,3", "--theta", "20,5,9", "--tol", "-1"), "--tol"),
        (("forward", "--axes", "1,0,3", "--forces", "4"), "--forces needs 2 tensions"),
        (("sequence", "nope.toml"), "no such file"),
        (("plan", "--target", "30,-20"), "--target needs 3 numbers"),
        (("plan", "--target", "30,-20,25", "--target-rpy", "1,2"), "--target-rpy needs 3 angles"),
        (("forward", "--axes", "1,0,3", "--forces", "4,0", "--gravity", "0,0"), "--gravity needs 3"),
        (("plot", "--axes", "1,0,3", "--forces", "4,0", "--view", "10", "-o", "x.png"), "--view needs 2"),
    ],
)
def test_errors_are_one_line_and_exit_2(args, match):
    r = run(*args)
    assert r.exit_code == 2
    assert match in r.output
    assert "Traceback" not in r.output
    assert len([line for line in r.output.splitlines() if line.strip()]) == 1
