"""The example scripts run and print what they claim."""

import runpy
import sys
from pathlib import Path

import matplotlib.pyplot as plt
import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


@pytest.fixture
def _run(monkeypatch, capsys):
    """Run a script as ``python examples/<name> <args>`` would (``__name__ == "__main__"``, its
    ``sys.argv``), in this process: without an interpreter and imports of its own per script."""

    def run(name, *args):
        monkeypatch.setattr(sys, "argv", [str(EXAMPLES / name), *map(str, args)])
        capsys.readouterr()
        try:
            runpy.run_path(str(EXAMPLES / name), run_name="__main__")
        finally:
            plt.close("all")
        return capsys.readouterr().out

    return run


def test_paper_example(_run, tmp_path):
    out = _run("paper_example.py", str(tmp_path / "shape.png"))
    assert "forces (N) [4. 0.]" in out and "reachable True" in out
    assert (tmp_path / "shape.png").stat().st_size > 10_000


def test_successive_example(_run):
    out = _run("successive_s_shape.py")
    assert "one loading from the flat strip reaches it: False" in out
    assert "reachable True" in out
    # The cast memory gives back k_melt / k_solid = 21.7 / 115 of each cooled transverse bend.
    bends = [line.split("[")[1].split("]")[0].split() for line in out.splitlines()[:2]]
    ref, cast = (float(b[0]) for b in bends)
    assert abs(cast / ref - (1 - 21.7 / 115)) < 1e-4  # printed to 3 decimals


def test_follow_example(_run, tmp_path):
    out = _run("follow_trajectory.py", str(tmp_path / "follow.png"))
    ff, fb = (float(line.split("rms error")[1].split()[0]) for line in out.splitlines()[:2])
    assert fb < 0.5 * ff
    assert (tmp_path / "follow.png").stat().st_size > 10_000


def test_pen_grasp_example(_run, tmp_path):
    out = _run("pen_grasp.py", str(tmp_path / "grasp.png"), str(tmp_path / "element.xml"))
    force = float(out.split("contact force on the pen")[1].split()[0])
    assert force > 0.2 and "settled True" in out
    assert "<mujoco" in (tmp_path / "element.xml").read_text()
