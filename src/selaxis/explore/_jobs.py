"""Long requests (plan, workspace) as jobs in a child process: progress while they run, cancellable.

A plan or a workspace sweep takes from a fraction of a second to minutes. Each runs in a process
of its own, so it shares no threads or locks with the server; it writes JSON messages of progress
and then the result (:func:`work`), ending the process stops the job at once, and the server never
waits on it and stays responsive to the page's drags. A job starts one of two ways (the server's
``jobs`` setting, :func:`selaxis.explore._warm.choose_start`):

- **warm** (Linux): forked from the standard library's forkserver, which imported the job code
  and loaded its serial compiled kernels once (:mod:`selaxis.explore._warm`), a
  ``multiprocessing`` ``Process`` with a one-way ``Pipe`` for the messages. A one-step plan: about
  0.15 s of CPU and 0.2 s until its answer.
- **process** (every other platform, and under "auto" where ``__main__`` is a script run by
  path): a fresh interpreter, ``python -m selaxis.explore._jobs``, which reads its request
  (pickled) on standard input and writes the messages as JSON lines on the pipe that is its
  standard output when it starts (what its libraries print goes to standard error, a file). A
  one-step plan: about 1 s of CPU, most of it importing Numba and loading the kernels.

Neither re-runs the caller's script. Either way a job that ends without an answer (a crash) is
reported as "internal error: " and the last line of its traceback.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import os
import pickle
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

from .._errors import InputError, SelaxisError
from ..geometry import Element
from ._warm import FORKSERVER, choose_start, run_forked

#: Jobs kept (finished ones beyond this are forgotten, oldest first).
KEEP = 32
#: Jobs running at once (each is a process solving NumPy batches; more only share the cores).
MAX_RUNNING = 4

Request = tuple[str, Element, dict[str, Any]]


def work(request: Request, say: Callable[..., None]) -> None:
    """Run one job's request (kind, element, arguments), telling ``say`` its progress (at most
    ten times a second) and then ``("done", result)`` or ``("error", message)``."""
    from . import _handlers

    kind, element, kwargs = request
    runner = {"plan": _handlers.run_plan, "workspace": _handlers.run_workspace}[kind]
    last = [0.0]

    def progress(done: int, total: int) -> None:
        now = time.monotonic()
        if now - last[0] > 0.1 or done >= total:
            last[0] = now
            say("progress", int(done), int(total))

    try:
        say("done", runner(element, kwargs, progress))
    except SelaxisError as exc:
        say("error", str(exc))


def _child() -> None:
    """The fresh job process: run one request from standard input, report on the pipe that is
    standard output when it starts. From then on standard output is standard error, so that
    nothing the libraries print (Numba's cache log, a C library's notice) is read as a message."""
    messages = os.fdopen(os.dup(sys.stdout.fileno()), "w", encoding="utf-8")
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())
    sys.stdout.flush()  # (what start-up printed and left in the buffer goes to standard error)

    def say(*msg: Any) -> None:
        messages.write(json.dumps(msg, allow_nan=False) + "\n")
        messages.flush()

    work(pickle.load(sys.stdin.buffer), say)


#: The end of a fresh job's standard error read for its last line (bytes).
_TAIL = 1 << 16


class _Fresh:
    """A job in a fresh interpreter (``python -m selaxis.explore._jobs``). Its standard error
    goes to a temporary file, not a pipe: a pipe nobody reads while the job runs would stall it
    once its libraries had written 64 kB there (an import log, warnings)."""

    def __init__(self, request: Request) -> None:
        self._stderr = tempfile.TemporaryFile()
        try:
            self._process = subprocess.Popen(
                [sys.executable, "-m", "selaxis.explore._jobs"],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=self._stderr,
            )
        except BaseException:  # no process: its file is closed now, not left to the collector
            self._stderr.close()
            raise
        self.pid = self._process.pid
        assert self._process.stdin is not None
        try:
            self._process.stdin.write(pickle.dumps(request))
            self._process.stdin.close()
        except BaseException:  # (the interpreter died at once: a broken pipe) nothing is left open
            self._process.kill()
            self.end()
            raise

    def messages(self) -> Iterator[list[Any]]:
        """The job's messages; a line that is none (written before :func:`_child` took the pipe
        over, by the interpreter's start-up) is passed over."""
        assert self._process.stdout is not None
        for line in self._process.stdout:
            try:
                msg = json.loads(line)
            except ValueError:
                continue
            if isinstance(msg, list) and msg:
                yield msg

    def end(self) -> str | None:
        """Wait for the process; the last line it wrote on standard error, if any. Its pipes and
        the file are closed then (a finished job kept its output pipe until it was forgotten)."""
        self._process.wait()
        for pipe in (self._process.stdin, self._process.stdout):
            if pipe is not None:
                with contextlib.suppress(OSError):
                    pipe.close()
        with self._stderr as f:
            f.seek(max(0, f.seek(0, os.SEEK_END) - _TAIL))
            err = f.read().decode(errors="replace").strip().splitlines()
        return err[-1] if err else None

    def terminate(self) -> None:
        self._process.terminate()


class _Forked:
    """A warm job: a ``Process`` forked from the forkserver (:mod:`selaxis.explore._warm`)."""

    def __init__(self, request: Request) -> None:
        ctx = FORKSERVER.context()
        self._conn, child_end = ctx.Pipe(duplex=False)
        self._process = ctx.Process(
            target=run_forked, args=(child_end, request, dict(os.environ)), daemon=True
        )
        self._process.start()
        child_end.close()  # the child's copy alone keeps it open: its end is the pipe's end
        self.pid = self._process.pid
        self._last: str | None = None

    def messages(self) -> Iterator[list[Any]]:
        while True:
            try:
                msg = json.loads(self._conn.recv_bytes())
            except EOFError:
                return
            if msg[0] == "crash":
                self._last = msg[1]
            else:
                yield msg

    def end(self) -> str | None:
        """Wait for the process; the exception it ended with, if any."""
        self._process.join()
        self._conn.close()
        return self._last

    def terminate(self) -> None:
        if self._process.exitcode is None:
            self._process.terminate()


class _Job:
    def __init__(self, key: str, kind: str, element: Element, kwargs: dict[str, Any], start: str) -> None:
        self.key, self.kind = key, kind
        self.state = "running"
        self.done = self.total = 0
        self.result: Any = None
        self.error: str | None = None
        self.started = time.monotonic()
        self.finished: float | None = None
        self._lock = threading.Lock()
        self._child = (_Forked if start == "warm" else _Fresh)((kind, element, kwargs))
        self._watcher = threading.Thread(target=self._watch, daemon=True)
        self._watcher.start()

    def _watch(self) -> None:
        for msg in self._child.messages():
            with self._lock:
                if self.state != "running":
                    break
                if msg[0] == "progress":
                    self.done, self.total = msg[1], msg[2]
                elif msg[0] == "done":
                    self._finish("done", result=msg[1])
                else:
                    self._finish("error", error=msg[1])
        last = self._child.end()
        # No answer before the process ended: a crash; pass on the last line it wrote.
        with self._lock:
            if self.state == "running":
                self._finish("error", error="internal error: " + (last or "the job ended without an answer"))

    def _finish(self, state: str, result: Any = None, error: str | None = None) -> None:
        self.state, self.result, self.error = state, result, error
        self.finished = time.monotonic()

    def cancel(self) -> None:
        with self._lock:
            if self.state == "running":
                self._child.terminate()
                self._finish("cancelled")

    def join(self, timeout: float | None = None) -> None:
        """Wait until the job's process has ended and been reaped."""
        self._watcher.join(timeout)

    def status(self) -> dict[str, Any]:
        with self._lock:
            end = self.finished if self.finished is not None else time.monotonic()
            out: dict[str, Any] = {
                "job": self.key,
                "kind": self.kind,
                "state": self.state,
                "done": self.done,
                "total": self.total,
                "elapsed_s": end - self.started,
            }
            if self.state == "done":
                out["result"] = self.result
            if self.error is not None:
                out["error"] = self.error
            return out


class Jobs:
    """The server's jobs by id.

    Parameters
    ----------
    jobs : {"auto", "warm", "process"}
        How jobs start (:func:`selaxis.explore._warm.choose_start`); :attr:`start_method` is the
        choice, "warm" or "process".
    """

    def __init__(self, jobs: str = "auto") -> None:
        self.start_method = choose_start(jobs)
        self._jobs: dict[str, _Job] = {}
        self._ids = itertools.count(1)
        self._lock = threading.Lock()
        self._open_lock = threading.Lock()
        self._open = False
        self._closed = False

    def _refuse_closed(self) -> None:
        if self._closed:
            raise InputError("jobs: the server has stopped, so no job starts")

    def open(self) -> None:
        """Start warm jobs' forkserver, in the background (the page opened, or a job starts);
        again, or once the jobs are closed: nothing."""
        with self._open_lock:
            if self.start_method == "warm" and not self._open and not self._closed:
                self._open = True
                FORKSERVER.open()

    def start(self, kind: str, element: Element, kwargs: dict[str, Any]) -> dict[str, Any]:
        """Start a job; its status. Blocks while a warm job's forkserver is still preloading
        (call it from a thread, not the event loop).

        Raises
        ------
        InputError
            Too many jobs are running, or the jobs were closed (the server stopped: a job
            started then would outlive it, and a warm one restart the forkserver).
        """
        self.open()
        with self._lock:
            self._refuse_closed()
            running = [k for k, j in self._jobs.items() if j.state == "running"]
            if len(running) >= MAX_RUNNING:
                raise InputError(
                    f"jobs: {len(running)} jobs are running ({', '.join(running)}); "
                    f"cancel one (DELETE /api/jobs/ID) or wait, at most {MAX_RUNNING} run at once"
                )
            key = f"{kind}-{next(self._ids)}"
            self._jobs[key] = _Job(key, kind, element, kwargs, self.start_method)
            finished = [k for k, j in self._jobs.items() if j.state != "running"]
            for k in finished[: max(0, len(self._jobs) - KEEP)]:
                del self._jobs[k]
            return self._jobs[key].status()

    def get(self, key: str) -> _Job | None:
        return self._jobs.get(key)

    def cancel_all(self) -> None:
        for job in list(self._jobs.values()):
            job.cancel()

    def close(self) -> None:
        """The server stops: cancel the running jobs, wait for their processes, and let the
        forkserver stop (:meth:`selaxis.explore._warm.Forkserver.close`)."""
        with self._open_lock, self._lock:  # (no job registers, no forkserver opens, after this)
            self._closed = True
        self.cancel_all()
        for job in list(self._jobs.values()):
            job.join(timeout=30)
        with self._open_lock:
            if self._open:
                self._open = False
                FORKSERVER.close()


if __name__ == "__main__":
    _child()
