"""The figure commands: plot, angle-force, animate, demo (Agg backend, files checked by content)."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import pytest  # noqa: E402
from click.testing import CliRunner  # noqa: E402
from PIL import Image  # noqa: E402

from selaxis.cli import main  # noqa: E402

STEPS = """
[[step]]
axes = [3, 0, 0]
forces = [4.0, 0.0]

[[step]]
melt = [[3, 3]]
forces = [0.0, 4.0]
"""


def _run(*args):
    return CliRunner().invoke(main, list(args))


@pytest.fixture
def steps_file(tmp_path):
    path = tmp_path / "steps.toml"
    path.write_text(STEPS)
    return str(path)


@pytest.mark.parametrize("ext, magic", [("png", b"\x89PNG"), ("svg", b"<?xml"), ("pdf", b"%PDF")])
def test_plot_writes_the_format_of_the_extension(tmp_path, ext, magic):
    out = tmp_path / f"shape.{ext}"
    res = _run("plot", "--axes", "1,0,3", "--forces", "4,0", "-o", str(out), "--dpi", "40")
    assert res.exit_code == 0, res.output
    assert out.read_bytes()[:5].startswith(magic)
    assert f"wrote {out}" in res.output


def test_plot_options_and_sequence_panels(tmp_path, steps_file):
    out = tmp_path / "pen.png"
    res = _run(
        "plot",
        "--axes",
        "1,1,1",
        "--forces",
        "14,0",
        "--pen",
        "--tip-frame",
        "--no-angles",
        "--view",
        "20,-60",
        "-o",
        str(out),
        "--dpi",
        "40",
    )
    assert res.exit_code == 0, res.output
    seq, single = tmp_path / "seq.png", tmp_path / "one.png"
    assert _run("plot", "--sequence", steps_file, "-o", str(seq), "--dpi", "40").exit_code == 0
    assert _run("plot", "--axes", "3,0,0", "--forces", "4,0", "-o", str(single), "--dpi", "40").exit_code == 0
    with Image.open(seq) as a, Image.open(single) as b:
        # Two steps and the combined shape side by side: a row of three panels.
        assert a.width / a.height > 2.0 * b.width / b.height


@pytest.mark.parametrize(
    "args, message",
    [
        (("plot", "--axes", "1,0,3", "--forces", "4,0", "-o", "shape.jpg"), "--output"),
        (("plot", "--axes", "1,0,9", "--forces", "4,0", "-o", "s.png"), "--axes"),
        (("plot", "--axes", "1,0,3", "--forces", "4", "-o", "s.png"), "--forces"),
        (("plot", "--axes", "1,0,3", "-o", "s.png"), "--forces"),
        (("plot", "--axes", "1,0,3", "--forces", "4,0", "--view", "1", "-o", "s.png"), "--view"),
        (("animate", "--axes", "1,0,3", "--forces", "4,0", "-o", "ramp.png"), "--output"),
        (("angle-force", "--axes", "1,0,3", "--tendon", "3", "-o", "c.png"), "--tendon"),
    ],
)
def test_bad_options_give_one_line_and_exit_2(tmp_path, monkeypatch, args, message):
    monkeypatch.chdir(tmp_path)
    res = _run(*args)
    assert res.exit_code == 2
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("selaxis: error:") and message in lines[0]
    assert "Traceback" not in res.output


def test_plot_refuses_both_a_case_and_a_sequence(tmp_path, steps_file):
    res = _run(
        "plot", "--axes", "1,0,3", "--forces", "4,0", "--sequence", steps_file, "-o", str(tmp_path / "x.png")
    )
    assert res.exit_code == 2 and "not both" in res.output


def test_angle_force_and_animations(tmp_path, steps_file):
    curves = tmp_path / "curves.svg"
    res = _run("angle-force", "--axes", "1,0,3", "--force-max", "10", "--points", "6", "-o", str(curves))
    assert res.exit_code == 0, res.output
    text = curves.read_text()
    assert "joint angle (deg)" in text and "limit" in text
    ramp = tmp_path / "ramp.gif"
    res = _run(
        "animate", "--axes", "1,0,3", "--forces", "4,0", "--frames", "3", "--dpi", "30", "-o", str(ramp)
    )
    assert res.exit_code == 0, res.output
    with Image.open(ramp) as im:
        assert im.n_frames == 3
    seq = tmp_path / "seq.gif"
    res = _run("animate", "--sequence", steps_file, "--frames", "2", "--dpi", "30", "-o", str(seq))
    assert res.exit_code == 0, res.output
    with Image.open(seq) as im:
        assert im.n_frames == 4


def test_run_demo_without_progress_prints_nothing(tmp_path, monkeypatch, capsys):
    # progress=False runs every figure's job and writes nothing to either stream; with progress
    # the bar and the figures' names go to standard error only (never into --json's output).
    from selaxis.cli import _figures

    ran: list[str] = []

    def tasks(el, out, dpi, rows):
        return [(name, lambda name=name: ran.append(name)) for name in ("a.png", "b.gif")]

    monkeypatch.setattr(_figures, "_demo_tasks", tasks)
    assert _figures.run_demo(tmp_path, progress=False) == [] and ran == ["a.png", "b.gif"]
    quiet = capsys.readouterr()
    assert quiet.out == "" and quiet.err == ""
    _figures.run_demo(tmp_path)
    loud = capsys.readouterr()
    assert ran == ["a.png", "b.gif"] * 2 and loud.out == "" and "selaxis demo" in loud.err


def test_demo_writes_every_figure_and_the_table(tmp_path, monkeypatch):
    # A quick setting: 300 instead of 4000 random second steps in the successive workspace and a
    # 4-frame force ramp (the demo's own sizes take about 5 s more); every figure, every line of
    # the table and the workspace ordering below are the same kind of result.
    import functools

    from selaxis import animation
    from selaxis import workspace as sweeps

    monkeypatch.setattr(
        sweeps, "sweep_workspace", functools.partial(sweeps.sweep_workspace, samples_per_step=300)
    )
    ramp = animation.animate_force_ramp
    monkeypatch.setattr(animation, "animate_force_ramp", lambda *a, **k: ramp(*a, **{**k, "n_frames": 4}))
    out = tmp_path / "demo"
    res = _run("demo", "--out", str(out), "--dpi", "40", "--json")
    assert res.exit_code == 0, res.output
    report = json.loads(res.stdout)
    names = {p.name for p in out.iterdir()}
    assert {Path(f).name for f in report["files"]} == names
    assert report["dpi"] == 40 and report["wall_s"] > 0 and report["units"]["wall_s"] == "s"
    assert names == {
        "fig5_configurations.png",
        "fig6_pen_wrap.png",
        "fig6_grasp_simulated.png",
        "fig7_successive_melting.png",
        "ball_and_arm.png",
        "angle_force.png",
        "ramp.gif",
        "workspace.png",
    }
    for name in names - {"ramp.gif"}:
        with Image.open(out / name) as im:
            assert im.width > 100 and im.height > 100
    text = "\n".join(report["table"])
    # The paper's worked example and its inverse check: 4 N on the upper tendon comes back.
    assert "(a)    1,0,3" in text and "21.70" in text and "96.28" in text
    assert "forces 4.000 0.000 N" in text and "reachable yes" in text
    assert "Fig. 6" in text and "pen" in text
    assert "Fig. 6 simulated (MuJoCo)" in text and "contact force" in text
    assert "combined S-shape" in text
    assert "tight ball" in text and "rigid arm" in text
    # The workspace comparison: selective covers more than simultaneous.
    counts = {
        m: int(line.split()[1])
        for line in text.splitlines()
        for m in ("simultaneous", "selective")
        if line.strip().startswith(m)
    }
    assert counts["selective"] > counts["simultaneous"] > 0
