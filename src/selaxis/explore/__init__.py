"""A local web explorer: melt lattice lines by clicking, drag the tendon forces, see the strip.

``selaxis explore`` serves :func:`create_app` with uvicorn on 127.0.0.1 and opens the page. The
app is a thin layer over the public library (forward and inverse statics, successive melting,
planning, workspace), answering JSON; the page (``static/``, three.js vendored, no network at run
time) draws the scene geometry the figures draw, computed on the server.

Starlette and uvicorn are imported only here, lazily (the library itself never needs them).
"""

from __future__ import annotations

import socket
import threading
import webbrowser
from collections.abc import Callable
from typing import Any

from .._arrays import boolean
from .._errors import InputError
from ..geometry import Element

__all__ = ["create_app", "serve", "BackgroundServer"]


def create_app(element: Element | None = None, *, jobs: str = "auto") -> Any:
    """The explorer's ASGI app (see :mod:`selaxis.explore._app`)."""
    from ._app import create_app as _create

    return _create(element, jobs=jobs)


def _check_port(host: str, port: int) -> None:
    if not 0 <= port <= 65535:
        raise InputError(f"--port must be in 0 .. 65535, got {port}")
    try:
        with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as s:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            s.bind((host, port))
    except OSError as exc:
        raise InputError(f"--host/--port: cannot listen on {host}:{port} ({exc.strerror or exc})") from None


def _config(element: Element | None, host: str, port: int, jobs: str) -> Any:
    import uvicorn

    return uvicorn.Config(
        create_app(element, jobs=jobs), host=host, port=port, log_level="warning", lifespan="on"
    )


def serve(
    element: Element | None = None,
    *,
    host: str = "127.0.0.1",
    port: int = 8765,
    open_browser: bool = True,
    on_ready: Callable[[str], None] | None = None,
    jobs: str = "auto",
) -> None:
    """Serve the explorer until interrupted (Ctrl-C).

    Parameters
    ----------
    element : Element, optional
        The design the page starts with (default: the paper's element).
    host : str
        Address to bind; the default 127.0.0.1 keeps the server local to this machine.
    port : int
        TCP port.
    open_browser : bool
        Open the page in the default browser once the server listens.
    on_ready : callable, optional
        ``on_ready(url)`` once the server listens (the CLI prints the address).
    jobs : {"auto", "warm", "process"}
        How plan and workspace jobs start: "warm", forked from a forkserver that has the job
        code and its compiled kernels loaded (Linux; elsewhere "process"), "process", a fresh
        interpreter each (about 1 s of CPU more per job), or "auto", "warm" unless ``__main__``
        is a script run by path (which multiprocessing would run again in every job). The
        forkserver starts in the background when the page is first opened (or with the first
        job) and stops with the server.
    """
    import uvicorn

    open_browser = boolean("open_browser", open_browser)
    _check_port(host, port)
    server = uvicorn.Server(_config(element, host, port, jobs))
    url = f"http://{'[' + host + ']' if ':' in host else host}:{port}/"

    def ready() -> None:
        while not server.started and not server.should_exit:
            threading.Event().wait(0.05)
        if server.started:
            if on_ready is not None:
                on_ready(url)
            if open_browser:
                webbrowser.open(url)

    threading.Thread(target=ready, daemon=True).start()
    server.run()


class BackgroundServer:
    """The explorer served from a thread (tests, benchmarks): ``with BackgroundServer() as url: ...``.

    Binds 127.0.0.1 on a free port (``port=0``); ``url`` is the page's address. ``jobs`` as
    :func:`serve`'s; on exit the running jobs are ended and the forkserver is stopped.
    """

    def __init__(
        self, element: Element | None = None, host: str = "127.0.0.1", port: int = 0, jobs: str = "auto"
    ) -> None:
        import uvicorn

        self._server = uvicorn.Server(_config(element, host, port, jobs))
        #: The ASGI app served (its ``state.jobs``: the server's :class:`~selaxis.explore._jobs.Jobs`).
        self.app = self._server.config.app
        self._thread = threading.Thread(target=self._server.run, daemon=True)
        self.url = ""

    def __enter__(self) -> str:
        self._thread.start()
        while not self._server.started:
            if not self._thread.is_alive():
                raise RuntimeError("the explorer server did not start")
            threading.Event().wait(0.02)
        host, port = self._server.servers[0].sockets[0].getsockname()[:2]
        self.url = f"http://{host}:{port}/"
        return self.url

    def __exit__(self, *exc: object) -> None:
        self._server.should_exit = True
        self._thread.join(timeout=10)
