"""Every CLI failure is one line ``selaxis: error: ...`` with a documented exit status."""

from __future__ import annotations

import subprocess
import sys

import pytest
from click.testing import CliRunner

from selaxis.cli import EXIT_INPUT, EXIT_NOT_CONVERGED, main


def _run(*args: str):
    return CliRunner().invoke(main, list(args))


def _one_error_line(res) -> str:
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1, res.output
    assert lines[0].startswith("selaxis: error: "), res.output
    assert "Usage:" not in res.output and "Traceback" not in res.output
    return lines[0]


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (("forward", "--axes", "1,0,3", "--forces", "4,0", "--method", "bogus"), "--method"),
        (("workspace", "--mode", "bogus"), "--mode"),
        (("plot", "--axes", "1,0,3", "--forces", "4,0", "-o", "x.png", "--dpi", "0"), "--dpi"),
        (("forward", "--axes", "1,0,3", "--forces", "4,0", "--element", "."), "--element"),
        (("sequence", "."), "STEPS_FILE"),
        (("sequence",), "Missing argument"),
        (("forward", "--axes", "1,0,3"), "--forces"),
        (("forward", "--axes", "1,0,3", "--forces", "4,0", "--bogus"), "--bogus"),
        (("no-such-command",), "no-such-command"),
        ((), "give a command, one of: angle-force, animate"),
        (("angle-force", "--axes", "1,0,3", "--uncertainty", "--seed", "-1", "--json"), "'--seed'"),
        (("plan", "--target", "30,-20,25", "--seed", "-1"), "'--seed'"),
        (("workspace", "--seed", "-1"), "'--seed'"),
        (("design", "examples/task.toml", "--seed", "-1"), "'--seed'"),
        (
            ("forward", "--axes", "1,0,3", "--forces", "4,0", "--uncertainty", "--samples", "10000000000000"),
            "'--samples': 10000000000000 is not in the range 2<=x<=1000000",
        ),
        (("simulate", "--axes", "1,0,3", "--forces", "4,0", "--timestep", "0"), "'--timestep'"),
        (("simulate", "--axes", "1,0,3", "--forces", "4,0", "--timestep", "nan"), "'--timestep'"),
        (("simulate", "--axes", "1,0,3", "--forces", "4,0", "--frames", "501", "-o", "x.gif"), "2<=x<=500"),
        (("animate", "--axes", "1,0,3", "--forces", "4,0", "--frames", "501", "-o", "x.gif"), "2<=x<=500"),
        (("explore", "--port", "70000", "--no-browser"), "'--port'"),
    ],
)
def test_click_usage_errors_are_one_line_with_exit_2(args, words):
    res = _run(*args)
    assert res.exit_code == EXIT_INPUT == 2
    line = _one_error_line(res)
    assert words in line
    assert "--help" in line  # where to look next


def test_demo_out_must_be_a_directory(tmp_path):
    f = tmp_path / "file.txt"
    f.write_text("x")
    res = _run("demo", "--out", str(f))
    assert res.exit_code == EXIT_INPUT
    assert "--out" in _one_error_line(res)


def test_library_input_error_is_one_line_with_exit_2():
    res = _run("forward", "--axes", "1,0,9", "--forces", "4,0")
    assert res.exit_code == EXIT_INPUT
    _one_error_line(res)


def test_solver_that_does_not_converge_has_its_own_exit_status_and_cli_words():
    # The paper's fixed-point iteration leaves the joint limits on a tight curl: not converged.
    res = _run("forward", "--axes", "3,3,3", "--forces", "30,0", "--method", "fixed-point")
    assert res.exit_code == EXIT_NOT_CONVERGED == 3
    line = _one_error_line(res)
    assert "did not converge" in line
    assert "strict=False" not in line and "method=" not in line  # no Python parameters


def test_help_and_version_exit_0():
    assert _run("--help").exit_code == 0
    assert _run("forward", "--help").exit_code == 0
    res = _run("--version")
    assert res.exit_code == 0 and "selaxis" in res.output


def test_python_dash_m_selaxis_runs_the_same_cli():
    ok = subprocess.run(
        [sys.executable, "-m", "selaxis", "forward", "--axes", "1,0,3", "--forces", "4,0"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert ok.returncode == 0, ok.stderr
    assert "theta (deg)" in ok.stdout
    bad = subprocess.run(
        [sys.executable, "-m", "selaxis", "forward", "--method", "bogus"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert bad.returncode == 2
    assert bad.stderr.startswith("selaxis: error: ") and len(bad.stderr.strip().splitlines()) == 1


def test_a_reader_that_goes_away_is_not_an_error():
    # ``selaxis ... | head``: the pipe closes before the output is written.
    proc = subprocess.Popen(
        [sys.executable, "-m", "selaxis", "fk", "--axes", "1,0,3", "--theta", "20,5,90", "--json"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait() == 0
    assert err == ""


@pytest.mark.parametrize(
    "command", [("simulate", "--axes", "1,0,3", "--profile"), ("follow", "--axes", "1,0,3", "--path")]
)
def test_a_csv_that_is_not_utf8_or_missing_is_one_line(tmp_path, command):
    bad = tmp_path / "bin.csv"
    bad.write_bytes(b"t,f1,f2\n0,\xff\xfe,1\n")
    for path, words in ((bad, "not UTF-8 text"), (tmp_path / "none.csv", "no such file")):
        res = _run(*command, str(path))
        assert res.exit_code == EXIT_INPUT and words in _one_error_line(res)


def test_a_followed_path_point_no_tension_holds_is_named_by_its_row_in_degrees(tmp_path):
    path = tmp_path / "path.csv"
    path.write_text("# joint angles, deg\n0,0,0\n10,2,20\n")
    res = _run("follow", "--axes", "1,0,3", "--path", str(path))
    line = _one_error_line(res)
    assert res.exit_code == EXIT_INPUT
    assert f"{path}: row 3: 10,2,20 deg is not held by non-negative tensions" in line
    tips = tmp_path / "tips.csv"
    tips.write_text("# tip, mm\n60,0,0\n50,0,10\n")  # the flat tip, then one no single tendon reaches
    line = _one_error_line(_run("follow", "--axes", "1,0,3", "--tip", "--path", str(tips)))
    assert f"{tips}: row 3: 50,0,10 mm is 7.6 mm from every tip one tendon reaches" in line


def test_json_has_no_infinity_or_nan(capsys):
    import json
    import math

    import numpy as np

    from selaxis.cli._common import echo_json

    echo_json({"error_mm": math.inf, "theta_deg": np.array([1.0, np.nan]), "nested": {"d_mm": -math.inf}})
    out = capsys.readouterr().out
    data = json.loads(out, parse_constant=lambda name: pytest.fail(f"{name} in the JSON"))
    assert data["error_mm"] is None and data["theta_deg"] == [1.0, None] and data["nested"]["d_mm"] is None


def test_fk_flags_a_solid_joint_beyond_its_validity_as_forward_does():
    import json

    res = CliRunner().invoke(main, ["fk", "--axes", "1,0,3", "--theta", "10,30,20", "--json"])
    assert res.exit_code == 0
    assert "solid joint(s) 2 bent beyond the solid validity angle (10 deg)" in res.stderr
    assert json.loads(res.stdout)["solid_beyond_validity"] == [False, True, False]
    res = CliRunner().invoke(main, ["fk", "--axes", "1,0,3", "--theta", "10,5,20"])
    assert res.exit_code == 0 and "validity" not in res.output


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (("simulate", "--axes", "1,0,3", "--forces", "4,0", "--ramp", "5", "--duration", "1"),
         "ramp (5 s) is longer than duration (1 s)"),
        (("explore", "--host", "", "--no-browser"), "--host must name an address"),
    ],
)  # fmt: skip
def test_meaningless_dynamics_and_explorer_settings_are_one_line(args, words):
    res = _run(*args)
    assert res.exit_code == EXIT_INPUT and words in _one_error_line(res)


@pytest.mark.parametrize(
    "args",
    [
        ("design", "examples/task.toml", "-o", "FILE/best.toml"),
        ("animate", "--axes", "1,0,3", "--forces", "4,0", "-o", "FILE/ramp.gif"),
        ("plot", "--axes", "1,0,3", "--forces", "4,0", "-o", "FILE/sub/shape.png"),
    ],
)
def test_an_output_under_a_file_is_refused_before_the_work(tmp_path, args):
    # (design searched for seconds, then failed to write; animate left a matplotlib warning)
    blocker = tmp_path / "afile"
    blocker.write_text("")
    res = _run(*(a.replace("FILE", str(blocker)) for a in args))
    assert res.exit_code == EXIT_INPUT
    assert f"--output: '{blocker}' is a file, not a folder" in _one_error_line(res)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]


def test_an_output_that_is_a_folder_is_refused_before_the_work(tmp_path):
    folder = tmp_path / "out.png"
    folder.mkdir()
    res = _run("angle-force", "--axes", "1,0,3", "-o", str(folder))
    assert res.exit_code == EXIT_INPUT and f"--output: '{folder}' is a folder, not a file" in _one_error_line(
        res
    )


def test_an_empty_element_path_is_named():
    res = _run("forward", "--axes", "1,0,3", "--forces", "4,0", "--element", "")
    assert res.exit_code == EXIT_INPUT and "--element must name a file" in _one_error_line(res)
