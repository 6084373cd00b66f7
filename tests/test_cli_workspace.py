"""The ``selaxis workspace`` and ``selaxis plan`` commands."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

import selaxis as sx
from selaxis.cli import main


def run(*args: str):
    return CliRunner().invoke(main, list(args))


def test_workspace_json_has_the_promised_keys():
    r = run("workspace", "--mode", "selective", "--n-forces", "6", "--json")
    assert r.exit_code == 0, r.output
    out = json.loads(r.output)
    assert out["mode"] == "selective"
    assert {"metric", "figure_of_merit", "n_configurations"} <= out.keys()
    assert "2 mm" in out["metric"] and out["figure_of_merit"] > 0


def test_workspace_compares_modes_and_writes_the_figure(tmp_path):
    png = tmp_path / "ws.png"
    r = run(
        "workspace",
        "--mode",
        "simultaneous",
        "--mode",
        "selective",
        "--mode",
        "successive",
        "--n-forces",
        "4",
        "--paths",
        "200",
        "-o",
        str(png),
        "--dpi",
        "40",  # the test reads the counts and the PNG signature, not the pixels
        "--json",
    )
    assert r.exit_code == 0, r.output
    out = json.loads(r.output)
    fom = {m["mode"]: m["figure_of_merit"] for m in out["modes"]}
    assert fom["simultaneous"] <= fom["selective"] <= fom["successive"]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_workspace_text_output():
    r = run("workspace", "--mode", "simultaneous", "--n-forces", "4")
    assert r.exit_code == 0, r.output
    assert "voxels" in r.output and "simultaneous" in r.output


def test_plan_json_reaches_a_known_target():
    r = run("plan", "--target", "43.31712682,4.44223095,20.90148136", "--json")
    assert r.exit_code == 0, r.output
    out = json.loads(r.output)
    assert out["reachable"] is True and out["error_mm"] < 0.5
    assert len(out["tip"]["position"]) == 3
    assert out["steps"][0]["axes"] == [1, 0, 3]
    assert out["steps"][0]["forces"] == pytest.approx([4.0, 0.0], abs=1e-6)


def test_plan_reports_an_unreachable_target_plainly():
    # Out of reach: the nearest plan is printed and the exit status is 1 (2 is for bad input).
    r = run("plan", "--target", "200,0,0")
    assert r.exit_code == 1, r.output
    assert "reachable: no" in r.output and "nearest reachable" in r.output
    r = run("plan", "--target", "200,0,0", "--json")
    assert r.exit_code == 1
    out = json.loads(r.output)
    assert out["reachable"] is False and out["nearest"]["position"] == pytest.approx([60.0, 0.0, 0.0])
    r = run("plan", "--target", "200,0,0", "--strict")
    assert r.exit_code == 2 and "out of reach" in r.output


def test_plan_text_names_the_axes_and_tendon():
    r = run("plan", "--target", "43.31712682,4.44223095,20.90148136")
    assert r.exit_code == 0, r.output
    assert "diagonal +45" in r.output and "tendon 1" in r.output and "reachable: yes" in r.output


@pytest.mark.parametrize(
    ("args", "word"),
    [
        (("--target", "1,2"), "target"),
        (("--target", "1,2,nan"), "target"),
        (("--target", "1,2,3", "--steps", "0"), "steps"),
        (("--target", "1,2,3", "--target-rpy", "1,2"), "target-rpy"),
        (("--target-shape", "1,2,3"), "target-shape"),
        ((), "target"),
    ],
)
def test_plan_bad_input_is_one_line_and_exit_2(args, word):
    r = run("plan", *args)
    assert r.exit_code == 2
    assert word in r.output and "Traceback" not in r.output


def test_one_rule_says_whether_a_sweep_solves_contact(monkeypatch):
    """``solves_contact`` is the library's and the CLI's test: only self-contact with
    ``contact_limited="solve"`` solves; the size check measures that rate (on 128 cases) and
    names ``--contact-limited drop`` only then, and without self-contact a solve request is the
    paper's sweep (no estimate under a million equilibria)."""
    from selaxis.cli import _workspace as cli_ws
    from selaxis.workspace import solves_contact

    assert solves_contact(True, "solve") and not solves_contact(True, "drop")
    assert not solves_contact(False, "solve") and not solves_contact(False, "drop")
    measured = []

    def rate(el, physics, solve):
        measured.append(solve)
        return 1.0  # one equilibrium per second: every sweep here would take far too long

    monkeypatch.setattr(cli_ws, "_equilibria_per_second", rate)
    el = sx.Element.default()
    physics = {"self_contact": True, "contact_limited": "solve", "convex": "wrap", "gravity": None}
    with pytest.raises(sx.InputError, match="--contact-limited drop"):
        cli_ws._check_size(el, ["selective"], 1, 0, 20, physics)
    assert measured == [True]
    cli_ws._check_size(el, ["selective"], 1, 0, 20, {**physics, "self_contact": False})
    assert measured == [True]  # 2,560 equilibria of the paper's model: not estimated
