"""The ``selaxis`` command line: a thin layer over the library (degrees at this edge only).

Every error is one line ``selaxis: error: ...`` on standard error, never a traceback or a usage
block. Exit status: 0 success; 1 the answer is printed but says the request cannot be met (an
unreachable configuration or target); 2 bad input (library input errors, files, and click's own
option, choice, range and path errors alike); 3 a solver did not converge. ``--json`` prints one
JSON object on standard output.

Each command group is a module of this package with a ``register(group)`` function; a group's
module (and the library code it imports) is loaded when one of its commands runs, or when the
help lists them all, so ``selaxis forward`` compiles neither the figures' nor the sweeps' commands.
"""

from __future__ import annotations

import importlib
import os
import sys
from collections.abc import MutableMapping
from typing import Any

import click

from .._errors import ConvergenceError, SelaxisError

#: Exit status of bad input, and of a solver that did not converge (see the module docstring).
EXIT_INPUT = 2
EXIT_NOT_CONVERGED = 3


def _fail(message: str, code: int) -> None:
    click.echo(f"selaxis: error: {message}", err=True)
    raise click.exceptions.Exit(code)


def _quiet_stdout() -> None:
    """Point standard output at /dev/null, so that the interpreter's last flush of what is still
    buffered for a closed pipe raises nothing either (the recipe of Python's signal docs)."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())


#: The command groups, in the order of their registration, and the commands each registers
#: (tests/test_startup.py checks this against what their ``register`` functions add).
COMMAND_GROUPS: dict[str, tuple[str, ...]] = {
    "_core": ("forward", "inverse", "fk", "sequence"),
    "_figures": ("plot", "angle-force", "animate", "demo"),
    "_workspace": ("workspace", "plan"),
    "_calibrate": ("calibrate",),
    "_dynamics": ("mjcf", "simulate", "follow"),
    "_explore": ("explore",),
    "_design": ("design",),
}


class _Group(click.Group):
    """The ``selaxis`` group: one-line errors, and command groups registered on first use."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self._pending = dict(COMMAND_GROUPS)  # groups not registered yet
        super().__init__(*args, **kwargs)

    def _register(self, module: str) -> None:
        if module in self._pending:
            # (imported and registered before it leaves the pending list: an import that fails
            # fails again at the next call, instead of the group's commands going missing)
            importlib.import_module(f"{__name__}.{module}").register(self)
            del self._pending[module]

    @property
    def commands(self) -> MutableMapping[str, click.Command]:
        """Every command (``main.commands``, the help's list): all groups registered."""
        for module in list(self._pending):
            self._register(module)
        return self._commands

    @commands.setter
    def commands(self, value: MutableMapping[str, click.Command]) -> None:
        self._commands = value

    def add_command(self, cmd: click.Command, name: str | None = None) -> None:
        name = name or cmd.name
        if name is None:
            raise TypeError("Command has no name.")
        self._commands[name] = cmd  # not through ``commands``, which would register every group

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        for module, names in list(self._pending.items()):
            if cmd_name in names:
                self._register(module)
        return self._commands.get(cmd_name)

    def main(self, *args: Any, standalone_mode: bool = True, **kwargs: Any) -> Any:  # type: ignore[override]
        # click prints its own usage errors as a usage block; run non-standalone and print them as
        # the one-line errors every other failure gives.
        try:
            code = super().main(*args, standalone_mode=False, **kwargs)  # type: ignore[call-overload]
        except click.exceptions.NoArgsIsHelpError as exc:  # no command: click's whole usage block
            names = ", ".join(self.list_commands(exc.ctx)) if exc.ctx is not None else ""
            click.echo(f"selaxis: error: give a command, one of: {names} (see 'selaxis --help')", err=True)
            code = EXIT_INPUT
        except click.UsageError as exc:
            where = f" (see '{exc.ctx.command_path} --help')" if exc.ctx is not None else ""
            click.echo(f"selaxis: error: {exc.format_message()}{where}", err=True)
            code = EXIT_INPUT
        except click.ClickException as exc:  # e.g. click's own file errors
            click.echo(f"selaxis: error: {exc.format_message()}", err=True)
            code = exc.exit_code
        except click.Abort:
            click.echo("selaxis: aborted", err=True)
            code = 1
        code = code if isinstance(code, int) else 0
        if standalone_mode:
            sys.exit(code)
        return code

    def make_context(self, *args: Any, **kwargs: Any) -> click.Context:
        # The group's own --help is printed while its context is made, before any command runs;
        # click turns a broken pipe there (``selaxis --help | head``) into exit status 1.
        try:
            return super().make_context(*args, **kwargs)
        except BrokenPipeError:
            _quiet_stdout()
            raise click.exceptions.Exit(0) from None

    def invoke(self, ctx: click.Context) -> Any:
        try:
            return super().invoke(ctx)
        except ConvergenceError as exc:
            _fail(f"the solver did not converge: {exc.fact}", EXIT_NOT_CONVERGED)
        except SelaxisError as exc:
            _fail(str(exc), EXIT_INPUT)
        except BrokenPipeError:  # the reader went away (``selaxis ... | head``): not an error of ours
            _quiet_stdout()
            raise click.exceptions.Exit(0) from None
        except OSError as exc:  # a file that cannot be read or written
            where = f"{exc.filename}: " if exc.filename else ""
            _fail(f"{where}{exc.strerror or exc}", EXIT_INPUT)


@click.group(name="selaxis", cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="selaxis")
def main() -> None:
    """Model soft robotic elements with selectable bending axes.

    Angles on this command line are in degrees, lengths in mm, forces in N.
    """


if __name__ == "__main__":  # pragma: no cover
    main()
