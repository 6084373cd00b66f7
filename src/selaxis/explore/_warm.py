"""Warm jobs: the explorer's jobs forked from a process that has the job code loaded already.

A job started as a fresh interpreter (:mod:`selaxis.explore._jobs`) spends 0.7-0.9 s of CPU
before any work: importing NumPy, SciPy, Numba and the library, then loading the compiled
kernels from Numba's disk cache. Here the standard library's forkserver
(``multiprocessing.get_context("forkserver")``) does that once: its preload,
:mod:`selaxis.explore._preload`, runs :func:`preload` before the server forks its first job, and
each job is a fork of it (a ``Process`` with a one-way ``Pipe`` for the same JSON messages).

Fork safety: at every fork the forkserver has only its main thread. The preload loads only the
*serial* kernels (:data:`SERIAL_KERNELS`) and runs none: loading or running a parallel (prange)
kernel starts Numba's threading layer, whose threads a fork does not copy and whose GNU OpenMP
runtime then aborts every parallel kernel of a job ("fork() called from a process already using
GNU OpenMP, this is unsafe"); each job loads its parallel kernels itself. OpenBLAS's own thread
(started by ``import numpy``) is stopped by OpenBLAS's fork handler before every fork and not
restarted there (the forkserver does no linear algebra). tests/test_explore_jobs.py reads the
forkserver's threads and libraries while a job runs.

Which start a server uses (:func:`choose_start`): "process" on every platform but Linux (Windows
has no forkserver, and on macOS CPython avoids forking), and under "auto" also where
``__main__`` is a file run by path, which multiprocessing would run again in every child (as
``__mp_main__``). The forkserver itself never runs ``__main__`` (its preload names our module
only).
"""

from __future__ import annotations

import contextlib
import importlib
import json
import os
import signal
import sys
import threading
import traceback
from typing import Any

from .._errors import InputError

#: How a server starts its jobs: "auto" (:func:`choose_start`), "warm" (forked from the warm
#: forkserver, Linux), "process" (a fresh interpreter each, ``python -m selaxis.explore._jobs``).
JOB_STARTS = ("auto", "warm", "process")

#: The module the forkserver imports before its first fork (its import runs :func:`preload`).
PRELOAD = f"{__package__}._preload"

#: The serial compiled kernels a plan or workspace job calls, per module: loaded from Numba's
#: disk cache by the preload. The parallel ones (``run``, ``run_parallel``, ...) are left to the
#: job, which loads them from the cache itself (about 10 ms each): see the module docstring.
SERIAL_KERNELS = {
    "_kernel_jit": ("run_serial", "run_fields_serial", "run_flat_serial", "path_cells"),
    "_contact_jit": ("run_serial", "_flat_pairs"),
    "_contact_solve_jit": ("run_serial",),
    "_single_jit": ("solve_checked",),
}

#: The modules a job imports beyond :mod:`selaxis.explore._handlers` (its runners import them
#: on first use).
JOB_MODULES = ("planning", "workspace", "_contact_solver", "_contact_points")


def choose_start(jobs: str, platform: str | None = None, main: Any = None) -> str:
    """How jobs start under the setting ``jobs``: "warm" or "process".

    Parameters
    ----------
    jobs : {"auto", "warm", "process"}
        "process": a fresh interpreter per job. "warm": forked from the warm forkserver where the
        platform is Linux, else "process". "auto": as "warm", except "process" where
        multiprocessing would run ``main`` again in every job (:func:`reruns_main`): a file run
        by path (``python script.py``, a console script) or a module run with ``-m`` that is not
        a package's ``__main__`` (``python -m pkg.mod``); ``python -m pkg`` (its ``__main__``),
        an interactive session and ``python -c`` are not. The ``selaxis explore`` command passes
        "warm" (its console script runs nothing unless it is ``__main__``).
    platform : str, optional
        ``sys.platform`` (default: this one's).
    main : module, optional
        The ``__main__`` module (default: this process's).

    Raises
    ------
    InputError
        ``jobs`` is not one of :data:`JOB_STARTS`.
    """
    if jobs not in JOB_STARTS:
        raise InputError(f"jobs must be one of {', '.join(map(repr, JOB_STARTS))}, got {jobs!r}")
    platform = sys.platform if platform is None else platform
    if jobs == "process" or not platform.startswith("linux"):
        return "process"
    if jobs == "auto" and reruns_main(sys.modules["__main__"] if main is None else main):
        return "process"
    return "warm"


def reruns_main(main: Any) -> bool:
    """Whether multiprocessing runs the ``__main__`` module ``main`` again (as ``__mp_main__``)
    in a child it starts: a module run with ``-m`` unless its name is ``__main__`` or ends in
    ``.__main__``, and a file run by path (no spec, a ``__file__``), as
    ``multiprocessing.spawn.prepare`` decides."""
    name = getattr(getattr(main, "__spec__", None), "name", None)
    if name is not None:
        return not (name == "__main__" or name.endswith(".__main__"))
    return getattr(main, "__file__", None) is not None


def preload() -> None:
    """The forkserver's start (:mod:`selaxis.explore._preload`): import the job code and load its
    serial kernels, synchronously, so that the server is warm before its first fork and has no
    thread but its own. Ctrl-C is ignored here and in the jobs (forked with this handler): the
    server ends its jobs when it stops. A failure leaves the rest to the jobs (they import and
    load what is missing), never the forkserver dead."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        from . import _handlers, _jobs  # noqa: F401

        for name in JOB_MODULES:
            importlib.import_module(f"selaxis.{name}")
        for name, kernels in SERIAL_KERNELS.items():
            module = importlib.import_module(f"selaxis.{name}")
            for kernel in kernels:
                _load_cached(getattr(module, kernel))
    except Exception:  # another Numba's internals, an unreadable cache: the jobs load it
        return


def _load_cached(fn: Any) -> int:
    """Load each signature of the serial dispatcher ``fn`` that its disk cache holds fresh (for
    this CPU and source) into it, so that nothing is compiled here; the number loaded."""
    if fn.targetoptions.get("parallel"):
        return 0  # would start Numba's threading layer
    index = fn._cache._cache_file._load_index()  # empty where missing or stale
    magic = fn.targetctx.codegen().magic_tuple()
    loaded = 0
    for key in index:
        if key[1] == magic and key[0] not in fn.overloads:
            fn.compile(key[0])
            loaded += 1
    return loaded


def run_forked(conn: Any, request: tuple[str, Any, dict[str, Any]], environ: dict[str, str]) -> None:
    """A warm job (the target of its ``Process``): run ``request`` as
    :func:`selaxis.explore._jobs.work` does, with ``os.environ`` the server's at the job's start
    (what a library read once at import in the forkserver, Numba's settings among them, keeps
    the forkserver's values), the messages sent on ``conn``. An exception ends it with exit
    code 1 after a last message naming it (the last line of its traceback, as the fresh
    process's standard error has it)."""
    from ._jobs import work

    os.environ.clear()
    os.environ.update(environ)

    def say(*msg: Any) -> None:
        conn.send_bytes(json.dumps(msg, allow_nan=False).encode())

    try:
        work(request, say)
    except Exception as exc:
        say("crash", traceback.format_exception_only(exc)[-1].strip())
        sys.exit(1)


def _ready() -> None:
    """The first process the forkserver forks: nothing (its start waits for the preload)."""


class Forkserver:
    """The forkserver of this process (multiprocessing has one per process) for the servers that
    start warm jobs: started in the background when the first opens, stopped when the last
    closes, where it was not running before (the resource tracker multiprocessing starts beside
    it runs on, until this process ends)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._users = 0
        self._warming: threading.Thread | None = None
        self._owned = False

    def context(self) -> Any:
        """The forkserver context, its preload set (where the forkserver starts on this call)."""
        import multiprocessing

        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload([PRELOAD])
        return ctx

    def open(self) -> None:
        """One more server uses it: the first starts it, in the background (a job started
        meanwhile waits for the preload)."""
        with self._lock:
            self._users += 1
            if self._users == 1:
                self._owned = _server_pid() is None
                self._warming = threading.Thread(target=self._warm, name="selaxis-forkserver", daemon=True)
                self._warming.start()

    def _warm(self) -> None:
        try:
            ready = self.context().Process(target=_ready, daemon=True)
            ready.start()
            ready.join()
        except Exception:  # killed by close() while preloading, or cannot start: a job says so
            pass

    def close(self) -> None:
        """A server stopped using it (after its jobs ended): the last stops it, killed (idle or
        still preloading) rather than waited for."""
        from multiprocessing import forkserver

        with self._lock:
            self._users -= 1
            if self._users > 0:
                return
            warming, self._warming = self._warming, None
            # Killed, not asked to end: it ends by itself when every copy of its "alive" pipe is
            # closed, and a process forked from this one since it started (a user's fork Pool)
            # holds a copy, for which _stop() would wait.
            pid = _server_pid() if self._owned else None
            if pid:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGKILL)
            if warming is not None:
                warming.join()
            stop = getattr(forkserver._forkserver, "_stop", None)
            if self._owned and stop is not None:
                stop()  # (closes our end of the pipe and reaps the killed server)
            # The resource tracker multiprocessing starts beside it is left running (it ends
            # with this process): stopping it would delete what other code registered with it
            # since, shared memory in use among them.


def _server_pid() -> int | None:
    """The forkserver's process id, None where it is not running (0 where multiprocessing's
    internals differ: then it is left alone)."""
    from multiprocessing import forkserver

    return getattr(forkserver._forkserver, "_forkserver_pid", 0)  # type: ignore[no-any-return]


#: The process's forkserver.
FORKSERVER = Forkserver()
