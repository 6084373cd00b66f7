"""What ``import selaxis`` and ``selaxis forward`` load (issue 9: the CLI's start-up time).

The package loads its sub-modules on first use (``selaxis.__getattr__``, PEP 562) and each CLI
command imports what it needs when it runs, so a one-off call does not pay for the figures, the
dynamics, the cluster code or the compiler. Each case runs in a fresh interpreter and lists
``sys.modules`` there; no timing is asserted (``benchmarks/statics.py`` prints the CLI's wall
time against ``python -c "import numpy"``).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

STEPS = str(Path(__file__).resolve().parents[1] / "examples" / "steps.toml")

#: Third-party packages a one-off call must not load: figures (matplotlib, Pillow), the cluster
#: (dask, distributed), the dynamics (mujoco), the compiler (numba: the default single call runs
#: in plain Python until a process has made 500 of them), SciPy and the explorer's server.
HEAVY = (
    "matplotlib",
    "PIL",
    "dask",
    "distributed",
    "mujoco",
    "numba",
    "llvmlite",
    "scipy",
    "starlette",
    "uvicorn",
)

#: selaxis modules ``selaxis forward`` does not use: figures, animations, replays, sweeps,
#: planning, design, calibration, uncertainty, dynamics, the MuJoCo export, the explorer, the
#: cluster code, the inverse statics, the contact solver (a shape found apart needs none of it),
#: and the CLI's other command groups.
UNUSED_BY_FORWARD = (
    "selaxis._contact_points",
    "selaxis._contact_solver",
    "selaxis._distributed",
    "selaxis._inverse",
    "selaxis._nnls",
    "selaxis._scene",
    "selaxis.animation",
    "selaxis.calibration",
    "selaxis.cli._design",
    "selaxis.cli._dynamics",
    "selaxis.cli._explore",
    "selaxis.cli._figures",
    "selaxis.cli._workspace",
    "selaxis.design",
    "selaxis.dynamics",
    "selaxis.explore",
    "selaxis.io",
    "selaxis.mjcf",
    "selaxis.obstacles",
    "selaxis.planning",
    "selaxis.plotting",
    "selaxis.sequences",
    "selaxis.tracking",
    "selaxis.uncertainty",
    "selaxis.workspace",
)

_LIST_MODULES = "import json, sys; print(json.dumps(sorted(sys.modules)))"


def _modules_after(code: str) -> list[str]:
    """``sys.modules`` of a fresh interpreter after running ``code`` (its last line of output)."""
    env = {k: v for k, v in os.environ.items() if k != "SELAXIS_BACKEND"}  # the default backend
    proc = subprocess.run(
        [sys.executable, "-c", f"{code}\n{_LIST_MODULES}"],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.splitlines()[-1])


def _loaded(modules: list[str], names: tuple[str, ...]) -> list[str]:
    return sorted(n for n in names if any(m == n or m.startswith(n + ".") for m in modules))


def _cli(*args: str) -> str:
    """Code that runs ``selaxis ARGS`` in-process and fails unless it succeeds."""
    return (
        "from selaxis.cli import main\n"
        f"assert main({list(args)!r}, standalone_mode=False) == 0\n"
        "import sys; sys.stdout.flush()"
    )


def test_import_selaxis_loads_only_the_errors():
    modules = _modules_after("import selaxis")
    assert [m for m in modules if m.startswith("selaxis")] == ["selaxis", "selaxis._errors", "selaxis._lazy"]
    assert "numpy" not in modules
    assert _loaded(modules, HEAVY) == []


def test_a_public_name_loads_its_module_and_not_the_others():
    modules = _modules_after(
        "from selaxis import forward_statics, Element; import selaxis as sx; sx.InputError"
    )
    assert "selaxis.statics" in modules and "selaxis.geometry" in modules
    assert _loaded(modules, HEAVY) == []
    assert _loaded(modules, UNUSED_BY_FORWARD) == []


@pytest.mark.parametrize(
    "args",
    [
        ("forward", "--axes", "1,0,3", "--forces", "4,0"),  # the README's example
        ("forward", "--axes", "1,0,3", "--forces", "4,0", "--json"),
        ("forward", "--axes", "1,0,3", "--forces", "4,0", "--no-self-contact"),
    ],
)
def test_selaxis_forward_loads_only_what_it_uses(args):
    modules = _modules_after(_cli(*args))
    assert "selaxis.statics" in modules  # it did run the statics
    assert _loaded(modules, HEAVY) == []
    assert _loaded(modules, UNUSED_BY_FORWARD) == []


def test_the_commands_that_need_more_still_load_it(tmp_path):
    """The other side of the laziness: a command that draws gets matplotlib, a sequence its replay,
    a contact-limited shape the contact solver (so the listings above can show a module, and a lazy
    import that fails would fail here)."""
    modules = _modules_after(_cli("forward", "--axes", "3,3,3", "--forces", "20,0"))  # curls into contact
    assert "selaxis._contact_solver" in modules
    assert _loaded(modules, HEAVY) == []  # solved in NumPy: Numba is not loaded in this process
    modules = _modules_after(_cli("sequence", STEPS))
    assert {"selaxis.sequences", "selaxis.io"} <= set(modules)
    modules = _modules_after(
        _cli("plot", "--axes", "1,0,3", "--forces", "4,0", "-o", str(tmp_path / "a.png"))
    )
    assert _loaded(modules, ("matplotlib", "selaxis.plotting")) == ["matplotlib", "selaxis.plotting"]
    assert (tmp_path / "a.png").stat().st_size > 0


def test_the_command_groups_register_the_commands_they_are_listed_with():
    """The CLI imports a command group when one of its commands runs, found by name in
    ``COMMAND_GROUPS``; each group's ``register`` must add exactly the commands listed for it."""
    import importlib

    import click

    from selaxis.cli import COMMAND_GROUPS, main

    for module, names in COMMAND_GROUPS.items():
        group = click.Group()
        importlib.import_module(f"selaxis.cli.{module}").register(group)
        assert tuple(group.commands) == names, module
    listed = [n for names in COMMAND_GROUPS.values() for n in names]
    assert sorted(main.commands) == sorted(listed) and len(set(listed)) == len(listed)
    assert main.get_command(click.Context(main), "no-such-command") is None


def test_a_command_group_whose_import_fails_fails_again_at_the_next_call(monkeypatch):
    """A group leaves the pending list only once it is registered: an import that fails (a broken
    install, an optional dependency) fails again at the next call in a long-lived process (the
    explorer, a CliRunner session), rather than its commands turning into "No such command"."""
    import importlib

    import click

    import selaxis.cli as cli

    group = cli._Group(name="selaxis")
    real = importlib.import_module

    def broken(name: str, *args: object) -> object:
        if name == "selaxis.cli._design":
            raise ImportError("a broken install")
        return real(name, *args)

    monkeypatch.setattr(cli.importlib, "import_module", broken)
    ctx = click.Context(group)
    for _ in range(2):
        with pytest.raises(ImportError, match="a broken install"):
            group.get_command(ctx, "design")
    monkeypatch.setattr(cli.importlib, "import_module", real)
    assert group.get_command(ctx, "design") is not None
    assert group.get_command(ctx, "forward") is not None
