"""The ``selaxis`` command line: a thin layer over the library (degrees at this edge only).

Every library error becomes one line on standard error and exit status 2; ``--json`` prints one
JSON object on standard output.
"""

from __future__ import annotations

import sys

import click

from .._errors import SelaxisError
from . import _core, _design, _figures, _workspace


class _Group(click.Group):
    def invoke(self, ctx: click.Context):  # type: ignore[override]
        try:
            return super().invoke(ctx)
        except SelaxisError as exc:
            click.echo(f"selaxis: error: {exc}", err=True)
            ctx.exit(2)
        except OSError as exc:  # a file that cannot be read or written
            where = f"{exc.filename}: " if exc.filename else ""
            click.echo(f"selaxis: error: {where}{exc.strerror or exc}", err=True)
            ctx.exit(2)


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="selaxis")
def main() -> None:
    """Model soft robotic elements with selectable bending axes.

    Angles on this command line are in degrees, lengths in mm, forces in N.
    """


for _module in (_core, _figures, _workspace, _design):
    _module.register(main)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
