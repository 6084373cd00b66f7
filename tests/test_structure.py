"""The package's shape and the smaller consistency rules of issue 12: a sorted public API without
internal helpers, the help of the command line in a pipe, what the sequence reader keeps, and what
``selaxis fk`` calls a body's position."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import selaxis as sx
from selaxis import dynamics, io, mjcf, planning
from selaxis.cli import main


def test_public_names_are_sorted_and_exist():
    assert sx.__all__ == sorted(sx.__all__) and len(set(sx.__all__)) == len(sx.__all__)
    assert all(hasattr(sx, name) for name in sx.__all__)
    for module in (dynamics, io, mjcf, planning):
        assert module.__all__ == sorted(module.__all__), module.__name__


def test_no_function_shadows_its_module():
    # every concept module stays reachable as ``selaxis.<module>`` (the sweep used to be named
    # after its module and hid it)
    import importlib
    import pkgutil
    import types

    public = [m.name for m in pkgutil.iter_modules(sx.__path__) if not m.name.startswith("_")]
    assert {"geometry", "statics", "workspace", "design"} <= set(public)
    for name in public:
        importlib.import_module(f"selaxis.{name}")
        assert isinstance(getattr(sx, name), types.ModuleType), name
    assert sx.workspace.sweep_workspace is sx.sweep_workspace
    assert sx.design.design_element is sx.design_element


def test_internal_helpers_are_private():
    # helpers of the MuJoCo export, the dynamics and the reader, not part of the API
    for module, name in [
        (mjcf, "prism_inertia"),
        (mjcf, "cut_axes"),
        (mjcf, "_cut_axes"),
        (dynamics, "numeric_rows"),
        (dynamics, "settling"),
        (io, "sequence_from_toml"),
    ]:
        assert not hasattr(module, name), f"{module.__name__}.{name}"
        assert name not in sx.__all__
    assert "prism_inertia" not in sx.__all__


@pytest.mark.parametrize("args", [["--help"], ["forward", "--help"], ["--version"]])
def test_help_into_a_closed_pipe_exits_quietly(args):
    """``selaxis --help | head``: the reader has gone before the help is written (EPIPE)."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "selaxis", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    proc.stdout.close()  # the reader is gone long before the interpreter has imported selaxis
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 0, err
    assert err == ""


def test_the_sequence_reader_keeps_the_memory_and_the_model(tmp_path):
    f = tmp_path / "steps.toml"
    f.write_text('memory = "cast"\nconvex = "arc"\n[[step]]\naxes = [3, 0, 0]\nforces = [4.0, 0.0]\n')
    seq = io.read_sequence(f)
    assert seq.memory == "cast" and seq.convex == "arc" and len(seq.steps) == 1
    # the file's memory reaches the replay: the cast memory gives back part of the cooled bend
    cast = sx.run_sequence(seq.element, seq.steps, memory=seq.memory, convex=seq.convex)
    ref = sx.run_sequence(seq.element, seq.steps, convex=seq.convex)
    assert 0 < cast.bend[0] < ref.bend[0]


def test_fk_prints_points_of_the_bodies_not_the_map_of_the_origin():
    """One transverse fold of 90 deg in the last segment (fold line at x = 50 mm): the pieces before
    it lie flat and the tip piece stands up, so its point at X_3 = 60 mm is at (50, 0, 10) mm, while
    the pose's translation (where the map carries the base origin) is (50, 0, -50) mm."""
    r = CliRunner().invoke(main, ["fk", "--axes", "0,0,3", "--theta", "0,0,90", "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    points = np.array([b["point_mm"] for b in out["bodies"]])
    np.testing.assert_allclose(points, [[0, 0, 0], [20, 0, 0], [40, 0, 0], [50, 0, 10]], atol=1e-12)
    np.testing.assert_allclose([b["x_mm"] for b in out["bodies"]], [0, 20, 40, 60])
    np.testing.assert_allclose(out["bodies"][3]["translation_mm"], [50, 0, -50], atol=1e-12)
    np.testing.assert_allclose(out["tip"]["position"], [50, 0, 10], atol=1e-12)
    assert out["units"]["point_mm"] == "mm" and out["units"]["translation_mm"] == "mm"
    text = CliRunner().invoke(main, ["fk", "--axes", "0,0,3", "--theta", "0,0,90"]).output
    assert "origin" not in text
    assert text.splitlines()[3].split()[-3:] == ["50.000", "0.000", "10.000"]


def test_comments_cite_the_documentation_not_a_file_the_repository_lacks():
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    files = [*root.glob("src/selaxis/**/*.py"), *root.glob("tests/*.py"), *root.glob("benchmarks/*.py")]
    cited = [f"{f.name}:{n}" for f in files for n, line in enumerate(f.read_text().splitlines(), 1)
             if re.search(r"\bSPEC \d", line)]  # fmt: skip
    assert not cited, cited


def test_lazy_names_are_the_ones_type_checkers_see():
    """``selaxis/__init__.py`` lists each lazily loaded name twice: in the ``if TYPE_CHECKING:``
    imports (what mypy and editors see) and in ``_LAZY_MODULES`` (what ``__getattr__`` loads). The
    two lists must agree, and every public name must be its defining module's own object."""
    import ast
    import importlib

    tree = ast.parse(Path(sx.__file__).read_text())
    block = next(n for n in tree.body if isinstance(n, ast.If) and ast.unparse(n.test) == "TYPE_CHECKING")
    seen = {
        (node.module, a.name) for node in block.body if isinstance(node, ast.ImportFrom) for a in node.names
    }
    assert seen == {(m, n) for m, names in sx._LAZY_MODULES.items() for n in names}
    eager = {n for n in sx.__all__ if n not in sx._LAZY}
    assert eager == {"ClusterError", "ConvergenceError", "ElementFileError", "InputError",
                     "MissingDependencyError", "SelaxisError", "UnreachableError"}  # fmt: skip
    for name in sx.__all__:
        home = importlib.import_module(sx._LAZY.get(name, "selaxis._errors"))
        assert getattr(sx, name) is getattr(home, name), name
    assert set(sx.__all__) <= set(dir(sx))


def test_the_package_loads_names_and_submodules_on_first_use():
    code = (
        "import sys, selaxis as sx\n"
        "assert 'selaxis.workspace' not in sys.modules and 'workspace' in dir(sx)\n"
        "assert sx.workspace.sweep_workspace is sx.sweep_workspace\n"  # a submodule, not imported
        "from selaxis import plot_state, Element\n"
        "assert plot_state.__module__.startswith('selaxis.plotting') and 'plot_state' in vars(sx)\n"
        "for bad in ('no_such_name', '__wrapped__'):\n"
        "    try:\n"
        "        getattr(sx, bad)\n"
        "    except AttributeError as exc:\n"
        "        assert repr(bad) in str(exc)\n"
        "    else:\n"
        "        raise AssertionError(bad)\n"
        "from selaxis import *\n"
        "assert sorted(n for n in sx.__all__ if n not in globals()) == []\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
