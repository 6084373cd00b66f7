"""The figures are the last layer, with one Axes convention; every figure command honours --dpi."""

from __future__ import annotations

import ast
import functools
import inspect
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import pytest  # noqa: E402
from click.testing import CliRunner  # noqa: E402
from PIL import Image  # noqa: E402

import selaxis  # noqa: E402
from selaxis.cli import main  # noqa: E402

SRC = Path(selaxis.__file__).parent
EXAMPLES = Path(__file__).parent.parent / "examples"


def _module_imports(path: Path, package: str) -> set[str]:
    """Modules of selaxis that ``path`` imports when it is imported (module level, outside
    ``if TYPE_CHECKING``), as dotted names relative to the package."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found: set[str] = set()

    def visit(nodes: list[ast.stmt]) -> None:
        for node in nodes:
            if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
                continue
            if isinstance(node, ast.ImportFrom) and node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join([*base, node.module] if node.module else base)
                if node.module:  # ``from . import x`` imports x, not the package's __init__ anew
                    found.add(target)
                for alias in node.names:
                    found.add(f"{target}.{alias.name}")
            elif isinstance(node, (ast.If, ast.Try)):
                visit(node.body)
                visit(getattr(node, "orelse", []))

    visit(tree.body)
    return found


@functools.cache
def _graph() -> dict[str, set[str]]:
    """The package's import graph, parsed once for the module's tests (they only read it)."""
    graph: dict[str, set[str]] = {}
    for path in SRC.rglob("*.py"):
        rel = path.relative_to(SRC.parent).with_suffix("")
        parts = list(rel.parts)
        is_pkg = parts[-1] == "__init__"
        if is_pkg:
            parts = parts[:-1]
        name = ".".join(parts)
        package = name if is_pkg else ".".join(parts[:-1])
        graph[name] = _module_imports(path, package)
    return {k: {m for m in v if m in graph} for k, v in graph.items()}


def _reachable(graph: dict[str, set[str]], start: str) -> set[str]:
    seen, todo = set(), [start]
    while todo:
        for m in graph.get(todo.pop(), ()):
            if m not in seen:
                seen.add(m)
                todo.append(m)
    return seen


@pytest.mark.parametrize(
    "core", ["obstacles", "outlines", "_scene", "workspace", "geometry", "kinematics", "statics", "sequences"]
)
def test_core_modules_never_import_the_figures(core):
    graph = _graph()
    assert "selaxis.plotting" in graph and "selaxis.plotting._draw" in graph
    reach = _reachable(graph, f"selaxis.{core}")
    assert not {m for m in reach if m.startswith(("selaxis.plotting", "selaxis.animation"))}
    # Not even lazily, inside a function: the figures depend on the core, never the reverse.
    text = (SRC / f"{core}.py").read_text(encoding="utf-8")
    assert "plotting" not in text.replace("selaxis.plotting", "").replace(":mod:`", "") or core == "_scene"


def test_no_import_cycle_through_the_figures():
    graph = _graph()
    for name in graph:
        if name.startswith(("selaxis.plotting", "selaxis.obstacles", "selaxis.animation")):
            assert name not in _reachable(graph, name), name


def test_workspace_plots_moved_to_the_figures_side():
    import selaxis.workspace as ws

    assert not hasattr(ws, "plot_workspace") and not hasattr(ws, "workspace_figure")
    assert selaxis.plot_workspace is selaxis.plotting.plot_workspace
    assert selaxis.workspace_figure.__module__ == "selaxis.plotting._workspace"


PLOT_FUNCTIONS = sorted(n for n in selaxis.__all__ if n.startswith("plot_"))
#: Functions that lay out a Figure of several panels of their own (they take ``fig``, not ``ax``).
FIGURE_FUNCTIONS = {"plot_grasp", "plot_tracking"}


@pytest.mark.parametrize("name", PLOT_FUNCTIONS)
def test_every_plot_function_takes_ax_as_keyword_only_none(name):
    params = inspect.signature(getattr(selaxis, name)).parameters
    if name in FIGURE_FUNCTIONS:
        assert "fig" in params and "ax" not in params
        return
    key = "axs" if name == "plot_sequence" else "ax"
    assert params[key].kind is inspect.Parameter.KEYWORD_ONLY and params[key].default is None


def test_the_convention_covers_the_figure_functions():
    assert {"plot_configuration", "plot_state", "plot_angle_force", "plot_workspace"} <= set(PLOT_FUNCTIONS)


def _size(path: Path) -> tuple[int, int]:
    with Image.open(path) as im:
        return im.size


@pytest.mark.parametrize(
    "args",
    [
        ["plot", "--axes", "1,0,3", "--forces", "4,0"],
        ["plot", "--sequence", str(EXAMPLES / "steps.toml")],
        ["angle-force", "--axes", "1,0,3", "--points", "9"],
        ["animate", "--axes", "1,0,3", "--forces", "4,0", "--frames", "2"],
    ],
    ids=["plot", "plot-sequence", "angle-force", "animate"],
)
def test_figure_commands_honour_dpi(tmp_path, args):
    suffix = ".gif" if args[0] == "animate" else ".png"
    sizes = {}
    for dpi in (40, 80):
        out = tmp_path / f"f{dpi}{suffix}"
        res = CliRunner().invoke(main, [*args, "-o", str(out), "--dpi", str(dpi)])
        assert res.exit_code == 0, res.output
        sizes[dpi] = _size(out)
    assert sizes[80][0] == pytest.approx(2 * sizes[40][0], rel=0.04)
    assert sizes[80][1] == pytest.approx(2 * sizes[40][1], rel=0.04)


def test_default_dpi_is_one_a_paper_can_use(tmp_path):
    out = tmp_path / "a.png"
    res = CliRunner().invoke(main, ["angle-force", "--axes", "1,0,3", "--points", "5", "-o", str(out)])
    assert res.exit_code == 0, res.output
    # A 6-inch figure at the default 150 dpi: at least 800 px wide (tight bounding box).
    assert _size(out)[0] >= 800
