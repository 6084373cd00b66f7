"""The physics options of issue 8 through the CLI, with --json."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

import selaxis as sx
from selaxis.cli import main


def run(*args):
    return CliRunner().invoke(main, list(args))


@pytest.mark.parametrize("convex", ["wrap", "arc", "chord"])
def test_forward_convex_models(convex):
    r = run("forward", "--axes", "1,0,3", "--forces", "6,5", "--convex", convex, "--json")
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    eq = sx.forward_statics(sx.Element.default(), (1, 0, 3), (6.0, 5.0), convex=convex)
    np.testing.assert_allclose(out["theta_rad"], eq.theta)
    assert out["convex"] == convex
    assert out["chord_through_fold"] == eq.chord_through_fold.tolist()


def test_default_is_the_geodesic_wrap():
    out = json.loads(run("forward", "--axes", "1,0,3", "--forces", "6,5", "--json").stdout)
    assert out["convex"] == "wrap" and out["theta_deg"][0] == pytest.approx(7.15, abs=0.01)


def test_chord_through_the_fold_warns_in_one_line():
    r = run("forward", "--axes", "3,1,0", "--forces", "4,3", "--convex", "chord", "--json")
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["chord_through_fold"] == [True, False, False]
    lines = [x for x in r.stderr.strip().splitlines() if "chord" in x]  # (bodies 0-2 also cross)
    assert len(lines) == 1 and lines[0].startswith("selaxis: warning:") and "joint(s) 1" in lines[0]
    quiet = run("forward", "--axes", "3,1,0", "--forces", "4,3", "--json")
    assert quiet.stderr == "" and json.loads(quiet.stdout)["chord_through_fold"] == [False] * 3


def test_sequence_file_convex(tmp_path):
    path = tmp_path / "steps.toml"
    path.write_text('convex = "arc"\n[[step]]\nmelt = [[1, 1]]\nforces = [6.0, 5.0]\n')
    out = json.loads(run("sequence", str(path), "--json").stdout)
    assert out["convex"] == "arc" and out["steps"][0]["theta_deg"][0] == 0.0  # the arc's false kink
    path.write_text("[[step]]\nmelt = [[1, 1]]\nforces = [6.0, 5.0]\n")
    out = json.loads(run("sequence", str(path), "--json").stdout)
    assert out["convex"] == "wrap" and out["steps"][0]["theta_deg"][0] == pytest.approx(7.15, abs=0.01)
    path.write_text('convex = "helix"\n[[step]]\nmelt = [[1, 1]]\nforces = [6.0, 5.0]\n')
    r = run("sequence", str(path))
    assert r.exit_code != 0 and "wrap" in r.output and "Traceback" not in r.output


def test_forward_gravity_json():
    r = run("forward", "--axes", "3,3,3", "--forces", "0,0", "--gravity", "0,0,-9.81", "--json")
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    eq = sx.forward_statics(sx.Element.default(), (3, 3, 3), (0.0, 0.0), gravity=(0, 0, -9.81))
    np.testing.assert_allclose(out["theta_rad"], eq.theta)
    assert out["gravity_m_s2"] == [0.0, 0.0, -9.81] and out["tip"]["position"][2] < -3.5
    assert (
        json.loads(run("forward", "--axes", "3,3,3", "--forces", "0,0", "--json").stdout)["gravity_m_s2"]
        is None
    )


@pytest.mark.parametrize("bad", ["0,-9.81", "0,0,x", "0,0,nan"])
def test_bad_gravity_is_one_line(bad):
    r = run("forward", "--axes", "3,3,3", "--forces", "0,0", "--gravity", bad)
    assert (
        r.exit_code == 2 and r.output.startswith("selaxis: error: --gravity") and "Traceback" not in r.output
    )


def test_sequence_plan_and_workspace_with_gravity():
    out = json.loads(run("sequence", "examples/steps.toml", "--gravity", "0,0,-9.81", "--json").stdout)
    state = sx.run_sequence(
        sx.Element.default(), [((3, 0, 0), (4.0, 0.0)), ((0, 0, 3), (0.0, 4.0))], gravity=(0, 0, -9.81)
    )
    np.testing.assert_allclose(out["tip"]["position"], state.tip_position)
    assert out["gravity_m_s2"] == [0.0, 0.0, -9.81]
    r = run("plan", "--target", "43.3,3.9,19.9", "--gravity", "0,0,-9.81", "--json")
    assert r.exit_code == 0, r.output
    p = json.loads(r.stdout)
    assert p["gravity_m_s2"] == [0.0, 0.0, -9.81] and p["convex"] == "wrap"
    # The replayed plan (with gravity) lands where the plan says: the tip under the last load.
    replay = sx.MeltState(sx.Element.default(), gravity=(0, 0, -9.81))
    for s in p["steps"]:
        replay = replay.step(s["axes"], s["forces"])
    np.testing.assert_allclose(replay.steps[-1].poses.tip[:3, 3], p["tip"]["position"], atol=1e-9)
    w = json.loads(run("workspace", "--gravity", "0,0,-9.81", "--convex", "arc", "--json").stdout)
    assert w["gravity_m_s2"] == [0.0, 0.0, -9.81] and w["convex"] == "arc" and w["figure_of_merit"] > 0


def test_solid_beyond_validity_warns():
    r = run("forward", "--axes", "1,0,3", "--forces", "30,0", "--json")
    out = json.loads(r.stdout)
    assert out["solid_beyond_validity"] == [False, True, False]
    solid = [x for x in r.stderr.strip().splitlines() if "solid" in x]  # (the fold also crosses bodies)
    assert len(solid) == 1 and "solid joint(s) 2" in solid[0]
    r = run("forward", "--axes", "1,0,3", "--forces", "4,0", "--json")
    assert json.loads(r.stdout)["solid_beyond_validity"] == [False] * 3 and r.stderr == ""


def test_self_contact_through_the_cli():
    r = run("forward", "--axes", "3,3,3", "--forces", "20,0", "--self-contact", "--json")
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    eq = sx.forward_statics(sx.Element.default(), (3, 3, 3), (20.0, 0.0), self_contact=True)
    np.testing.assert_allclose(out["theta_rad"], eq.theta)
    assert out["self_contact"] is True and out["touching"] == [[0, 3]]
    plain = json.loads(
        run("forward", "--axes", "3,3,3", "--forces", "20,0", "--no-self-contact", "--json").stdout
    )
    assert plain["self_contact"] is None and plain["touching"] is None
    seq = json.loads(run("sequence", "examples/steps.toml", "--self-contact", "--json").stdout)
    assert [s["self_contact"] for s in seq["steps"]] == [False, False]
    human = run("forward", "--axes", "3,3,3", "--forces", "20,0", "--self-contact").output
    assert "contact       bodies 0 and 3" in human


def test_self_contact_is_the_cli_default_and_the_paper_model_warns():
    """Without a flag the 20 N curl is contact-limited (the library's default, bodies apart by an
    independent separation check) and silent; --no-self-contact gives the paper's interpenetrating
    shape and the one-line warning."""
    from selaxis.contact import CONTACT_TOL, body_separation

    el = sx.Element.default()
    r = run("forward", "--axes", "3,3,3", "--forces", "20,0", "--json")
    assert r.exit_code == 0 and "pass through" not in r.stderr
    out = json.loads(r.stdout)
    assert out["self_contact"] is True and out["touching"] == [[0, 3]]
    phi = body_separation(el, (3, 3, 3), out["theta_rad"])
    assert phi.min() >= -CONTACT_TOL * el.length and phi.min() <= 1e-6
    paper = run("forward", "--axes", "3,3,3", "--forces", "20,0", "--no-self-contact", "--json")
    theta = json.loads(paper.stdout)["theta_rad"]
    assert body_separation(el, (3, 3, 3), theta).min() < -1.0  # mm: through each other
    assert paper.stderr.count("pass through each other") == 1


def test_sequence_warns_per_step_only_under_no_self_contact(tmp_path):
    """A sequence whose second step (from the frozen first) curls through itself: warned from that
    step's own reference with --no-self-contact, contact-limited by default."""
    f = tmp_path / "curl.toml"
    one, two = "axes = [3, 0, 0]\nforces = [5.0, 0.0]", "axes = [0, 3, 3]\nforces = [20.0, 0.0]"
    f.write_text(f"[[step]]\n{one}\n\n[[step]]\n{two}\n")
    paper = run("sequence", str(f), "--no-self-contact", "--json")
    assert paper.exit_code == 0, paper.output
    assert paper.stderr.count("pass through each other") == 1
    plain = run("sequence", str(f), "--json")
    assert "pass through" not in plain.stderr
    steps = json.loads(plain.stdout)["steps"]
    assert [s["self_contact"] for s in steps] == [False, True] and steps[1]["touching"]


def test_workspace_and_plan_json_say_how_contact_was_treated():
    ws = json.loads(run("workspace", "--n-forces", "2", "--json").stdout)
    assert ws["self_contact"] is True and ws["contact_limited"] == "drop" and ws["n_contact"] > 0
    off = json.loads(run("workspace", "--n-forces", "2", "--no-self-contact", "--json").stdout)
    assert off["self_contact"] is False and off["n_contact"] == 0
    # every option at both levels, plus the flat strip: the dropped shapes are what is missing
    assert ws["n_configurations"] + ws["n_contact"] == off["n_configurations"] == 128 * 2 + 1
    r = run("plan", "--target", "43.317,4.442,20.901", "--json")
    p = json.loads(r.stdout)
    assert r.exit_code == 0 and p["self_contact"] is False and p["touching"] == []
    p = json.loads(run("plan", "--target", "43.317,4.442,20.901", "--no-self-contact", "--json").stdout)
    assert p["self_contact"] is None and p["touching"] is None
