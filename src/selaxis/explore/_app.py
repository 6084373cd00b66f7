"""The explorer's ASGI app (Starlette): JSON endpoints over the library and the static page.

Endpoints (bodies and answers are JSON objects; degrees, mm, N):

=========================  =====================================================================
``GET  /api/element``       the element (``?element=ID``): segments, candidate lines, tendons
``POST /api/element``       ``{"toml": "..."}``: load a design, answer its ``id`` and description
``POST /api/forward``       ``{"axes", "forces"}``: as ``selaxis forward --json``
``POST /api/inverse``       ``{"axes", "theta_deg"}``: as ``selaxis inverse --json``
``POST /api/sequence``      ``{"steps": [{"axes", "forces"}, ...]}``: as ``selaxis sequence --json``
``POST /api/plan``          ``{"target": [x, y, z], "steps"}``: starts a job (as ``selaxis plan``)
``POST /api/workspace``     ``{"mode", ...}``: starts a job (as ``selaxis workspace``)
``GET  /api/jobs/ID``       a job's state, progress (``done`` of ``total``) and, when done, result
``DELETE /api/jobs/ID``     cancels a job
``POST /api/figure``        ``{"steps", "format": "png"|"svg"}``: the library's figure of the state
=========================  =====================================================================

A bad request gets HTTP 400 and ``{"error": "..."}``; a model that cannot answer (a solver that
did not converge) 422; nothing a request sends stops the server.
"""

from __future__ import annotations

import contextlib
import json
import threading
import time
import traceback
from collections.abc import AsyncIterator, Callable
from importlib import resources
from typing import Any

from starlette.applications import Starlette
from starlette.concurrency import run_in_threadpool
from starlette.requests import Request
from starlette.responses import JSONResponse, Response
from starlette.routing import Mount, Route
from starlette.staticfiles import StaticFiles

from .._errors import InputError, SelaxisError
from ..geometry import Element, _check_element
from . import _handlers
from ._jobs import Jobs

#: Largest request body accepted, bytes (an element file or a long sequence is a few kB).
MAX_BODY = 1_000_000


class _Json(JSONResponse):
    def render(self, content: Any) -> bytes:
        # NaN is not JSON; a NaN reaching here is a bug to report, never a number to pass on.
        return json.dumps(content, allow_nan=False, separators=(",", ":")).encode()


def _error(status: int, message: str) -> _Json:
    return _Json({"error": message}, status_code=status)


async def _body(request: Request) -> dict[str, Any]:
    raw = await request.body()
    if len(raw) > MAX_BODY:
        raise InputError(f"request body: larger than {MAX_BODY} bytes")
    if not raw.strip():
        return {}
    try:
        body = json.loads(raw)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"request body: not valid JSON ({exc})") from None
    if not isinstance(body, dict):
        raise InputError(f"request body: must be a JSON object, got {type(body).__name__}")
    return body


def _guarded(fn: Callable[[Request], Any]) -> Callable[[Request], Any]:
    """Turn every failure of a request into a JSON error answer; the server carries on."""

    async def endpoint(request: Request) -> Response:
        t0 = time.perf_counter()
        try:
            response = await fn(request)
        except InputError as exc:
            return _error(400, str(exc))
        except SelaxisError as exc:
            return _error(422, str(exc))
        except Exception as exc:  # a bug (or a NaN refused while writing the answer): say so, log it
            traceback.print_exc()
            return _error(500, f"internal error: {type(exc).__name__}: {exc}")
        response.headers["Server-Timing"] = f"compute;dur={(time.perf_counter() - t0) * 1e3:.2f}"
        return response

    return endpoint


def create_app(element: Element | None = None, *, jobs: str = "auto") -> Starlette:
    """The explorer app for ``element`` (default: the paper's element).

    Parameters
    ----------
    element : Element, optional
        The design the page starts with (id ``"default"``); others can be loaded as TOML.
    jobs : {"auto", "warm", "process"}
        How plan and workspace jobs start (:func:`selaxis.explore._warm.choose_start`): forked
        from a warm forkserver (Linux; started in the background when the page is first opened
        or with the first job, stopped with the server) or each in a fresh interpreter;
        "auto" is "warm" unless ``__main__`` is a script run by path.

    Returns
    -------
    starlette.applications.Starlette
        An ASGI app; serve it with :func:`selaxis.explore.serve` or any ASGI server.
    """
    if element is not None:
        _check_element(element)
    elements = _handlers.Elements(element if element is not None else Element.default())
    job_list = Jobs(jobs)
    figure_lock = threading.Lock()  # pyplot is not thread-safe

    def json_call(
        handler: Callable[[_handlers.Elements, dict[str, Any]], dict[str, Any]],
    ) -> Callable[[Request], Any]:
        async def call(request: Request) -> Response:
            body = await _body(request)
            return _Json(await run_in_threadpool(handler, elements, body))

        return _guarded(call)

    async def element_get(request: Request) -> Response:
        key = request.query_params.get("element", "default")
        el = elements.get({"element": key})
        return _Json(_handlers.element_info(el, key))

    async def element_post(request: Request) -> Response:
        body = await _body(request)
        key = elements.load(body.get("toml"), str(body.get("name", "uploaded.toml")))
        return _Json(_handlers.element_info(elements.get({"element": key}), key))

    def job_start(
        check: Callable[[_handlers.Elements, dict[str, Any]], tuple[Element, dict[str, Any]]], kind: str
    ) -> Callable[[Request], Any]:
        async def start(request: Request) -> Response:
            el, kwargs = check(elements, await _body(request))
            # in a thread: a warm job's first start waits for the forkserver's preload
            return _Json(await run_in_threadpool(job_list.start, kind, el, kwargs), status_code=202)

        return _guarded(start)

    def _job(request: Request) -> Any:
        job = job_list.get(request.path_params["key"])
        if job is None:
            raise InputError(f"job: no job {request.path_params['key']!r}")
        return job

    async def job_get(request: Request) -> Response:
        return _Json(_job(request).status())

    async def job_delete(request: Request) -> Response:
        job = _job(request)
        job.cancel()
        return _Json(job.status())

    async def figure(request: Request) -> Response:
        body = await _body(request)

        def draw() -> tuple[bytes, str]:
            with figure_lock:
                return _handlers.figure(elements, body)

        data, media = await run_in_threadpool(draw)
        return Response(data, media_type=media)

    static = resources.files("selaxis.explore") / "static"
    files = StaticFiles(directory=str(static), html=True)

    async def page(scope: Any, receive: Any, send: Any) -> None:
        # The page opened: start the warm jobs' forkserver (in the background, about 1.3 s), so
        # that its first plan is warm; a server nobody opens (or only asks without jobs) pays
        # nothing for it, and a job asked for first starts it itself.
        if scope["type"] == "http" and scope["path"] in ("/", "/index.html"):
            job_list.open()
        await files(scope, receive, send)

    routes = [
        Route("/api/element", _guarded(element_get), methods=["GET"]),
        Route("/api/element", _guarded(element_post), methods=["POST"]),
        Route("/api/forward", json_call(_handlers.forward), methods=["POST"]),
        Route("/api/inverse", json_call(_handlers.inverse), methods=["POST"]),
        Route("/api/sequence", json_call(_handlers.sequence), methods=["POST"]),
        Route("/api/plan", job_start(_handlers.plan_request, "plan"), methods=["POST"]),
        Route("/api/workspace", job_start(_handlers.workspace_request, "workspace"), methods=["POST"]),
        Route("/api/jobs/{key}", _guarded(job_get), methods=["GET"]),
        Route("/api/jobs/{key}", _guarded(job_delete), methods=["DELETE"]),
        Route("/api/figure", _guarded(figure), methods=["POST"]),
        Mount("/", page),
    ]

    @contextlib.asynccontextmanager
    async def lifespan(app: Starlette) -> AsyncIterator[None]:
        # One request before the first real one, so the page's first shape does not wait for the
        # lazy imports and first-call set-up of the solver and the scene (about a second).
        el = elements.get({})
        warm = {"axes": [0] * el.n_segments, "forces": [0.0] * el.n_tendons, "view": True}
        await run_in_threadpool(_handlers.forward, elements, warm)
        yield
        await run_in_threadpool(job_list.close)

    app = Starlette(routes=routes, lifespan=lifespan)
    app.state.elements = elements
    app.state.jobs = job_list
    return app
