"""Robust planning: ranking candidate plans by expected tip error under the stiffness spread."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

import selaxis as sx
from selaxis.cli import main

TARGET = (25.0, 10.0, 30.0)
#: A quarter of the default beam: the nominal search still prefers another plan than the robust one.
QUICK = {"budget": 50_000}
#: Monte Carlo samples of the robust ranking (half the default): the robust choice is the same plan
#: as with 200 (1.22 against 2.16 mm expected error on fresh samples, either way).
SAMPLES = 100


def _expected(el, p, seed, samples=1000):
    steps = [(s.axes, s.forces) for s in p.steps]
    last = sx.propagate_sequence(el, steps, samples=samples, seed=seed, tip="loaded")[-1]
    return float(last.expected_error(TARGET))


@pytest.fixture(scope="module")
def plans():
    el = sx.Element.default()
    return (
        el,
        sx.plan(el, TARGET, steps=2, tol=1.0, **QUICK),
        sx.plan(el, TARGET, steps=2, tol=1.0, robust=True, samples=SAMPLES, **QUICK),
    )


def test_robust_plan_has_lower_expected_error_on_fresh_samples(plans):
    """Chosen with seed 0 and 100 samples, checked on 200 other samples (seed 123)."""
    el, nominal, robust = plans
    assert [s.axes.tolist() for s in robust.steps] != [s.axes.tolist() for s in nominal.steps]
    assert robust.reachable and nominal.reachable  # both within the nominal tolerance
    e_robust, e_nominal = _expected(el, robust, 123, 200), _expected(el, nominal, 123, 200)
    # 1.22 against 2.16 mm (wrap model, springback); the Monte Carlo error of each mean is ~0.04 mm
    assert e_robust < 0.9 * e_nominal, (e_robust, e_nominal)
    # both numbers the robust plan reports, against a replay of the two plans
    assert robust.expected_error_mm == pytest.approx(_expected(el, robust, 0, SAMPLES), rel=1e-9)
    assert robust.nominal_expected_error_mm == pytest.approx(_expected(el, nominal, 0, SAMPLES), rel=1e-9)
    assert robust.error_mm <= robust.tol_mm and nominal.expected_error_mm is None


def test_robust_equals_nominal_when_one_plan_dominates():
    el = sx.Element.default()
    target = sx.forward_statics(el, (1, 0, 3), (4.0, 0.0)).tip_position
    p = sx.plan(el, target, robust=True, samples=100)
    assert p.steps[0].axes.tolist() == [1, 0, 3]
    assert p.expected_error_mm == pytest.approx(p.nominal_expected_error_mm)
    assert p.expected_error_mm > p.error_mm  # the spread moves the tip off a nominally exact plan
    with pytest.raises(sx.InputError, match="robust"):
        sx.plan(el, target, robust="yes")


def test_cli_plan_robust_json():
    r = CliRunner().invoke(
        main,
        [
            "plan",
            "--target",
            "43.317,4.442,20.901",
            "--robust",
            "--uncertainty",
            "--samples",
            "200",
            "--json",
        ],
    )
    assert r.exit_code == 0, r.output
    out = json.loads(r.output)
    assert out["expected_error_mm"] > out["error_mm"] and "nominal_expected_error_mm" in out
    assert len(out["tip_std_mm"]) == 3 and out["uncertainty"]["samples"] == 200
    text = CliRunner().invoke(
        main, ["plan", "--target", "43.317,4.442,20.901", "--robust", "--samples", "200"]
    )
    assert "robust: expected error" in text.output and "nominally best plan" in text.output
