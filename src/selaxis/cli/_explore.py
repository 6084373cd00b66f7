"""CLI command ``selaxis explore``: the browser explorer (a thin layer over :mod:`selaxis.explore`)."""

from __future__ import annotations

import click

from .._errors import InputError
from ._common import element_option, load_element


def register(group: click.Group) -> None:
    """Add ``explore`` to ``group``."""

    @group.command()
    @element_option
    @click.option(
        "--port", type=click.IntRange(0, 65535), default=8765, show_default=True, help="TCP port to serve on."
    )
    @click.option(
        "--host",
        default="127.0.0.1",
        show_default=True,
        help="Address to bind (the default keeps the explorer local to this machine).",
    )
    @click.option("--no-browser", is_flag=True, help="Do not open the page in the default browser.")
    @click.option(
        "--jobs",
        type=click.Choice(["warm", "process"]),
        default="warm",
        show_default=True,
        help="How plan and workspace jobs start: forked from a warm server process (Linux; "
        "elsewhere 'process'), or each in a fresh Python process (about 1 s of CPU more per job).",
    )
    def explore(element_path: str | None, port: int, host: str, no_browser: bool, jobs: str) -> None:
        """Serve the interactive explorer and open it in the browser (Ctrl-C stops it).

        Click lattice lines to melt them, drag the tendon forces, cool and melt in steps, plan a
        target; the address bar holds the state (e.g. /?axes=1,0,3&forces=4,0) to share it.
        """
        from ..explore import serve

        if not host.strip():  # ("" binds every interface, and the address printed is unusable)
            raise InputError("--host must name an address, e.g. 127.0.0.1 (0.0.0.0 for every interface)")
        el = load_element(element_path)

        def ready(url: str) -> None:
            click.echo(f"selaxis explorer on {url}  (Ctrl-C stops it)")

        # "warm", not "auto": this command's console script is a file run by path, which each
        # job runs again, harmlessly (it calls nothing unless it is __main__).
        serve(el, host=host, port=port, open_browser=not no_browser, on_ready=ready, jobs=jobs)
