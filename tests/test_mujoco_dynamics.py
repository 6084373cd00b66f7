"""simulate's force profiles and settling, trajectory following, and the dynamics CLI commands."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import matplotlib
import numpy as np
import pytest
from click.testing import CliRunner

import selaxis
from selaxis import Element, ForceProfile, InputError, UnreachableError
from selaxis.cli import main
from selaxis.dynamics import _settling

matplotlib.use("Agg")

EL = Element.default()


# ----------------------------------------------------------------------------- profiles
def test_constant_ramp_and_series_profiles():
    p = ForceProfile.constant((4.0, 0.0), ramp=0.5)
    np.testing.assert_allclose(p.at([0.0, 0.25, 0.5, 2.0]), [[0, 0], [2, 0], [4, 0], [4, 0]])
    q = ForceProfile.constant((1.0, 2.0))
    np.testing.assert_allclose(q.at(3.0), [1.0, 2.0])
    with pytest.raises(InputError, match="increase strictly"):
        ForceProfile([0.0, 0.0], [[1, 0], [2, 0]])
    with pytest.raises(InputError, match="non-negative"):
        ForceProfile([0.0, 1.0], [[1, 0], [-2, 0]])
    with pytest.raises(ValueError):
        p.time[0] = 1.0  # read-only


def test_simulated_forces_follow_the_ramp():
    sim = selaxis.simulate(EL, (3, 0, 3), (4.0, 0.0), duration=0.4, ramp=0.2)
    mid = np.argmin(np.abs(sim.time - 0.1))
    assert sim.forces[mid, 0] == pytest.approx(2.0, abs=0.01)
    assert sim.forces[-1, 0] == 4.0
    assert sim.settle_time is None or sim.settle_time >= 0.2  # not before the ramp ends


@pytest.mark.parametrize(
    "text, message",
    [
        ("t,f1,f2\n0,0,0\n0.5,x,0\n", "row 3"),
        ("0,0,0\n0.5,1\n", "row 2 has 2 columns; expected 3"),
        ("0,0,0\n0.5,-1,0\n", "tensions must be >= 0"),
        ("0,0,0\n0.5,1,0\n0.4,1,0\n", "does not increase"),
        ("t,f1,f2\n", "no rows"),
        ("0,nan,0\n", "finite"),
    ],
)
def test_bad_profile_rows_are_one_clear_error(tmp_path, text, message):
    path = tmp_path / "forces.csv"
    path.write_text(text)
    with pytest.raises(InputError, match=message):
        selaxis.read_profile(path, 2)


def test_profile_from_csv_drives_the_simulation(tmp_path):
    path = tmp_path / "forces.csv"
    path.write_text("t,f1,f2\n0,0,0\n0.2,3,0\n0.4,3,0\n0.5,0,2\n")
    prof = selaxis.read_profile(path, 2)
    sim = selaxis.simulate(EL, (3, 0, 3), prof, duration=1.0)
    eq = selaxis.forward_statics(EL, (3, 0, 3), (0.0, 2.0))
    assert sim.settled
    np.testing.assert_allclose(sim.theta[-1], eq.theta, atol=1e-3)
    assert sim.theta[np.argmin(np.abs(sim.time - 0.4)), 0] > 0.3  # the upper tendon first


def test_settling_rule():
    t = np.linspace(0, 1, 101)
    theta = np.exp(-t / 0.05)[:, None] * np.ones((1, 2))
    ok, when = _settling(t, theta, after=0.0, tol=1e-3, window=0.1)
    assert ok and when == pytest.approx(t[np.argmax(np.exp(-t / 0.05) - np.exp(-1 / 0.05) <= 1e-3)])
    still_moving = np.sin(20 * t)[:, None]
    assert _settling(t, still_moving, 0.0, 1e-3, 0.1) == (False, None)


def test_unstable_or_bad_arguments_are_refused():
    with pytest.raises(InputError, match="forces must have shape"):
        selaxis.simulate(EL, (3, 0, 3), [(1.0, 0.0), (2.0, 0.0)])
    with pytest.raises(InputError, match="duration"):
        selaxis.simulate(EL, (3, 0, 3), (1.0, 0.0), duration=-1)
    with pytest.raises(InputError, match="non-negative"):
        selaxis.simulate(EL, (3, 0, 3), (-1.0, 0.0))
    with pytest.raises(InputError, match="not both"):
        selaxis.simulate(EL, (3, 0, 3), ForceProfile.constant((1.0, 0.0)), ramp=1.0)
    with pytest.raises(InputError, match="element must be an Element, got NoneType"):
        selaxis.simulate(None, (3, 0, 3), (1.0, 0.0))
    with pytest.raises(InputError, match=r"initial_theta must have shape \(3,\), got \(1, 3\)"):
        selaxis.simulate(EL, (1, 0, 3), (2.0, 0.0), duration=0.01, initial_theta=[[0.1, 0.0, 9.0]])
    with pytest.raises(
        InputError, match=r"duration \(1e\+09 s\) is 1e\+13 timesteps of 0.0001 s, more than 1e\+08"
    ):
        selaxis.simulate(EL, (1, 0, 3), (2.0, 0.0), duration=1e9)
    # the statics' bound on gravity, in the model MuJoCo runs too (it was written into the file)
    for call in (selaxis.to_mjcf, lambda *a, **k: selaxis.simulate(*a, (1.0, 0.0), duration=0.01, **k)):
        with pytest.raises(InputError, match=r"gravity must be at most 1e\+06 m/s\^2"):
            call(EL, (1, 0, 3), gravity=(0.0, 0.0, -1e7))


def test_simulation_gif_is_drawn_with_the_obstacles(tmp_path):
    from matplotlib.animation import PillowWriter

    axes, forces = (1, 1, 1), (14.0, 0.0)
    pen = selaxis.grasp_pen(EL, axes, selaxis.forward_statics(EL, axes, forces).theta)
    sim = selaxis.simulate(EL, axes, forces, duration=0.3, ramp=0.2, obstacles=[pen])
    anim = selaxis.animate_simulation(EL, sim, n_frames=3)
    out = tmp_path / "m.gif"
    anim.save(out, writer=PillowWriter(fps=5), dpi=40)
    from PIL import Image

    with Image.open(out) as im:
        assert im.n_frames == 3


# ----------------------------------------------------------------------------- following
def _sweep_path(n=9, fmax=4.0):
    f = np.linspace(0, fmax, n)[:, None] * [1.0, 0.0]
    f = np.concatenate([f, f[::-1][1:]])
    return selaxis.forward_statics(EL, (1, 0, 3), f).theta


def test_feedback_improves_on_feedforward_and_reaches_the_end():
    path = _sweep_path()
    ff = selaxis.follow(EL, (1, 0, 3), path, duration=1.0, feedback=False)
    fb = selaxis.follow(EL, (1, 0, 3), path, duration=1.0)
    assert fb.rms_error < 0.5 * ff.rms_error
    assert fb.error[-1] < 1e-3 and ff.error[-1] < 1e-3  # the statics end point is held
    np.testing.assert_allclose(fb.desired[0], 0.0)
    # The feed-forward is the inverse statics of the path, independent of the feedback.
    inv = selaxis.inverse_statics(EL, (1, 0, 3), path[4]).forces_nonneg
    k = np.argmin(np.abs(fb.time - 0.25))
    np.testing.assert_allclose(fb.feedforward[k], inv, atol=1e-6)


def test_follow_a_tip_path():
    tips = selaxis.forward_statics(EL, (3, 0, 3), np.linspace(0, 3, 5)[:, None] * [1.0, 0.0]).tip_position
    tr = selaxis.follow(EL, (3, 0, 3), tips, target="tip", duration=0.6)
    np.testing.assert_allclose(tr.desired_tip[-1], tips[-1], atol=1e-3)
    assert tr.tip_error[-1] < 0.1


def test_unreachable_paths_are_refused():
    # Solid middle bent more than the ends allow: no non-negative tensions hold it.
    path = np.array([[0.0, 0.0, 0.0], [0.5, 0.3, 0.1]])
    with pytest.raises(UnreachableError, match=r"path\[1\]"):
        selaxis.follow(EL, (3, 0, 3), path)
    with pytest.raises(UnreachableError, match=r"path\[0\]"):
        selaxis.follow(EL, (3, 0, 3), [[0.0, 0.0, 200.0], [0.0, 0.0, 100.0]], target="tip")
    with pytest.raises(InputError, match="target must be"):
        selaxis.follow(EL, (3, 0, 3), path, target="pose")


def test_tracking_figure(tmp_path):
    tr = selaxis.follow(EL, (1, 0, 3), _sweep_path(5), duration=0.4, hold=0.1)
    fig = selaxis.plot_tracking(tr)
    top = fig.axes[0]
    assert len(top.lines) == 6  # simulated and desired for each joint
    np.testing.assert_allclose(top.lines[1].get_ydata(), np.degrees(tr.desired[:, 0]))


# ----------------------------------------------------------------------------- CLI
def test_cli_mjcf_writes_a_model(tmp_path):
    out = tmp_path / "element.xml"
    r = CliRunner().invoke(main, ["mjcf", "--axes", "1,1,1", "--forces", "14,0", "--pen", "-o", str(out)])
    assert r.exit_code == 0, r.output
    root = ET.parse(out).getroot()
    assert [j.get("name") for j in root.iter("joint") if j.get("name")] == ["joint1", "joint2", "joint3"]
    assert [g.get("name") for g in root.iter("geom") if (g.get("name") or "").startswith("obstacle")] == [
        "obstacle1"
    ]


def test_cli_mjcf_from_a_sequence(tmp_path):
    seq = tmp_path / "steps.toml"
    seq.write_text("[[step]]\naxes = [3, 0, 0]\nforces = [4.0, 0.0]\n")
    out = tmp_path / "state.xml"
    r = CliRunner().invoke(main, ["mjcf", "--sequence", str(seq), "-o", str(out)])
    assert r.exit_code == 0, r.output
    body1 = [b for b in ET.parse(out).getroot().iter("body") if b.get("name") == "body1"][0]
    assert body1.get("quat") != "1 0 0 0"


def test_cli_mjcf_sequence_takes_the_file_convex_key_unless_convex_is_given(tmp_path):
    """As in ``selaxis sequence``: the file's ``convex`` wins over the default, --convex over both,
    and one model makes the frozen shape and the exported tendons."""
    from selaxis import run_sequence, to_mjcf
    from selaxis.io import read_sequence

    seq = tmp_path / "steps.toml"
    seq.write_text('convex = "chord"\n[[step]]\naxes = [3, 0, 0]\nforces = [4.0, 0.0]\n')
    steps, el = read_sequence(seq).steps, selaxis.Element.default()
    ax = np.zeros(3, dtype=np.int64)

    def cli(*extra):
        out = tmp_path / "state.xml"
        r = CliRunner().invoke(main, ["mjcf", "--sequence", str(seq), *extra, "-o", str(out)])
        assert r.exit_code == 0, r.output
        return out.read_text()

    chord = to_mjcf(el, ax, state=run_sequence(el, steps, convex="chord"), convex="chord")
    wrap = to_mjcf(el, ax, state=run_sequence(el, steps, convex="wrap"), convex="wrap")
    assert chord != wrap  # the two models differ in the file, so the test can tell them apart
    assert cli() == chord
    assert cli("--convex", "wrap") == wrap
    r = CliRunner().invoke(main, ["sequence", str(seq), "--json"])
    assert json.loads(r.stdout)["convex"] == "chord"


def test_a_run_the_integrator_lost_is_refused_and_a_smaller_timestep_holds_it():
    # 1000 N on the default timestep: joint 3 ends some 28 rad past its 2.65 rad limit, finite.
    with pytest.raises(
        InputError, match=r"became unstable: joint 3 reached .* beyond its limit .* smaller timestep"
    ):
        selaxis.simulate(EL, (1, 0, 3), (1000.0, 0.0), duration=0.05)
    # 100 N: lost on the default timestep (some 2 rad past), held by one ten times smaller
    with pytest.raises(InputError, match="became unstable"):
        selaxis.simulate(EL, (1, 0, 3), (100.0, 0.0), duration=0.05)
    sim = selaxis.simulate(EL, (1, 0, 3), (100.0, 0.0), duration=0.05, timestep=1e-5)
    upper = selaxis.forward_statics(EL, (1, 0, 3), (1.0, 0.0)).upper
    assert np.all(np.abs(sim.theta) <= upper + sim.limit_excess + 1e-12)
    assert sim.limit_excess.max() < 0.2  # (a step load of 100 N: 0.09 rad; the lost run went 2 rad)


def test_a_joint_pressed_on_its_soft_limit_reports_how_far_past_it_went():
    sim = selaxis.simulate(EL, (3, 3, 3), (20.0, 0.0), duration=0.3, ramp=0.2)
    upper = selaxis.forward_statics(EL, (3, 3, 3), (1.0, 0.0)).upper
    past = np.maximum(np.abs(sim.theta) - upper, 0.0).max(axis=0)
    np.testing.assert_allclose(sim.limit_excess, past, rtol=0, atol=1e-12)
    assert 0.01 < sim.limit_excess.max() < 0.5 and not sim.limit_excess.flags.writeable
    within = selaxis.simulate(EL, (3, 0, 3), (3.0, 0.0), duration=0.1)
    assert np.all(within.limit_excess == 0.0)


def test_a_run_that_would_simulate_nothing_or_start_past_a_limit_is_refused():
    with pytest.raises(InputError, match=r"duration \(0.1 s\) is shorter than one timestep \(1 s\)"):
        selaxis.simulate(EL, (1, 0, 3), (4.0, 0.0), duration=0.1, timestep=1.0)
    with pytest.raises(InputError, match=r"initial_theta of joint 1 is 3.1 rad, outside its limits"):
        selaxis.simulate(EL, (3, 3, 3), (4.0, 0.0), duration=0.01, initial_theta=(3.1, 0.0, 0.0))
    th = selaxis.forward_statics(EL, (1, 0, 3), (4.0, 0.0)).theta
    with pytest.raises(InputError, match=r"control_dt \(1 s\) is longer than duration \+ hold \(0.2 s\)"):
        selaxis.follow(EL, (1, 0, 3), [0 * th, th], duration=0.2, hold=0.0, control_dt=1.0)
    with pytest.raises(InputError, match=r"duration \+ hold \(0.0001 s\) is shorter than one timestep"):
        selaxis.follow(EL, (1, 0, 3), [0 * th, th], duration=1e-4, hold=0.0, timestep=1e-3)


def test_cli_simulate_json_and_gif(tmp_path):
    gif = tmp_path / "motion.gif"
    r = CliRunner().invoke(
        main,
        [
            "simulate",
            "--axes",
            "3,0,3",
            "--forces",
            "3,0",
            "--duration",
            "0.5",
            "--json",
            "-o",
            str(gif),
            "--frames",
            "3",
            "--dpi",
            "40",  # the test reads the JSON and that the GIF is written, not its pixels
        ],
    )
    assert r.exit_code == 0, r.output
    data = json.loads(r.output)
    eq = selaxis.forward_statics(EL, (3, 0, 3), (3.0, 0.0))
    np.testing.assert_allclose(data["theta_deg"], np.degrees(eq.theta), atol=0.06)
    assert data["settled"] is True and gif.exists()


def test_cli_timestep_reaches_the_model_and_a_joint_past_its_limit_is_shown(tmp_path):
    run = CliRunner().invoke
    r = run(main, ["simulate", "--axes", "3,3,3", "--forces", "20,0", "--duration", "0.3", "--ramp", "0.2"])
    assert r.exit_code == 0, r.output
    assert "past limits (deg)" in r.output and "soft joint limits" in r.output
    r = run(
        main,
        ["simulate", "--axes", "3,3,3", "--forces", "20,0", "--duration", "0.3", "--ramp", "0.2", "--json"],
    )
    data = json.loads(r.output)
    sim = selaxis.simulate(EL, (3, 3, 3), (20.0, 0.0), duration=0.3, ramp=0.2)
    np.testing.assert_allclose(data["limit_excess_deg"], np.degrees(sim.limit_excess), rtol=1e-12)
    assert data["units"]["limit_excess_deg"] == "deg"
    r = run(main, ["simulate", "--axes", "3,0,3", "--forces", "3,0", "--duration", "0.1"])
    assert r.exit_code == 0 and "past limits" not in r.output
    r = run(main, ["mjcf", "--axes", "1,0,3", "--timestep", "2e-4", "-o", str(tmp_path / "m.xml")])
    assert r.exit_code == 0, r.output
    assert float(ET.parse(tmp_path / "m.xml").getroot().find("option").get("timestep")) == 2e-4
    r = run(main, ["simulate", "--axes", "1,0,3", "--forces", "1000,0", "--duration", "0.05"])
    assert r.exit_code == 2 and r.output.startswith("selaxis: error: the simulation became unstable")


def test_cli_simulate_pen_text():
    r = CliRunner().invoke(
        main,
        ["simulate", "--axes", "1,1,1", "--forces", "14,0", "--ramp", "0.3", "--duration", "0.6", "--pen"],
    )
    assert r.exit_code == 0, r.output
    assert "contact force (N)" in r.output and "settled             yes" in r.output


@pytest.mark.parametrize(
    "args, message",
    [
        (["simulate", "--axes", "1,0,3"], "give --forces"),
        (["simulate", "--axes", "1,0,3", "--forces", "1,0", "--gravity", "0,1"], "--gravity needs 3"),
        (["mjcf", "--axes", "1,0,3", "--convex", "arc", "-o", "OUT.xml"], "convex='arc' cannot be modelled"),
        (["mjcf", "--axes", "1,1,1", "--pen", "-o", "OUT.xml"], "--pen places the pen"),
        (["mjcf", "--axes", "1,0,3", "-o", "OUT.mjcf"], "must end in .xml"),
    ],
)
def test_cli_errors_are_one_line_and_write_nothing(tmp_path, args, message):
    args = [a.replace("OUT", str(tmp_path / "out")) for a in args]
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 2
    lines = [ln for ln in r.output.splitlines() if ln]
    assert len(lines) == 1 and lines[0].startswith("selaxis: error:") and message in lines[0]
    assert list(tmp_path.iterdir()) == []


def test_cli_follow_with_figure(tmp_path):
    path = tmp_path / "path.csv"
    theta = np.degrees(_sweep_path(5))
    path.write_text("theta1,theta2,theta3\n" + "\n".join(",".join(f"{v:.6f}" for v in row) for row in theta))
    fig = tmp_path / "follow.png"
    r = CliRunner().invoke(
        main,
        [
            "follow",
            "--axes",
            "1,0,3",
            "--path",
            str(path),
            "--duration",
            "0.5",
            "--hold",
            "0.2",
            "--json",
            "-o",
            str(fig),
            "--dpi",
            "40",  # the test reads the JSON and that the figure is written, not its pixels
        ],
    )
    assert r.exit_code == 0, r.output
    data = json.loads(r.output)
    assert data["final_error_deg"] < 0.1 and fig.exists()
    bad = tmp_path / "bad.csv"
    bad.write_text("1,2\n3,4\n")
    r = CliRunner().invoke(main, ["follow", "--axes", "1,0,3", "--path", str(bad)])
    assert r.exit_code == 2 and "must hold 3 finite numbers" in r.output


def test_cli_simulate_from_a_sequence_and_a_profile(tmp_path):
    seq = tmp_path / "steps.toml"
    seq.write_text("[[step]]\naxes = [3, 0, 0]\nforces = [4.0, 0.0]\n")
    prof = tmp_path / "forces.csv"
    prof.write_text("t,f1,f2\n0,0,0\n0.1,0,4\n")
    r = CliRunner().invoke(
        main,
        [
            "simulate",
            "--sequence",
            str(seq),
            "--axes",
            "0,0,3",
            "--profile",
            str(prof),
            "--duration",
            "0.6",
            "--json",
        ],
    )
    assert r.exit_code == 0, r.output
    state = selaxis.MeltState(EL).step((3, 0, 0), (4.0, 0.0))
    eq = selaxis.forward_statics(EL, (0, 0, 3), (0.0, 4.0), frozen=state.frozen)
    np.testing.assert_allclose(json.loads(r.output)["theta_deg"], np.degrees(eq.theta), atol=0.06)


def test_cli_simulate_with_gravity_compares_with_the_gravity_statics():
    r = CliRunner().invoke(
        main,
        [
            "simulate",
            "--axes",
            "3,3,3",
            "--forces",
            "2,0",
            "--duration",
            "1.5",
            "--gravity",
            "0,0,-9.81",
            "--json",
        ],
    )
    assert r.exit_code == 0, r.output
    out = json.loads(r.output)
    heavy = selaxis.forward_statics(Element.default(), (3, 3, 3), (2.0, 0.0), gravity=(0, 0, -9.81))
    np.testing.assert_allclose(out["statics_theta_deg"], np.degrees(heavy.theta), atol=1e-9)
    # MuJoCo's rest state with self-weight settles onto the same shape.
    np.testing.assert_allclose(out["theta_deg"], out["statics_theta_deg"], atol=0.06)
