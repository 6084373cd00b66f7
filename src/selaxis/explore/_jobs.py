"""Long requests (plan, workspace) as jobs in child processes: progress while they run, cancellable.

A plan or a workspace sweep takes from a fraction of a second to minutes. Each runs in a process
of its own, so it shares no threads or locks with the server, ending it stops the job at once, and
the server never waits on it and stays responsive to the page's drags.

The processes come from one **job server** per explorer server (``python -m
selaxis.explore._jobs``, so it never re-runs the caller's script), started with the explorer.
It imports the library and loads its compiled solvers once, then forks a child for each request:
a job starts solving at once instead of after a second of imports and set-up in a fresh Python.
Requests go to it pickled on standard input; it passes its children's progress and results back
as JSON lines on standard output, each tagged with its job's id. It never solves in parallel
itself (Numba's OpenMP threads make a later ``fork`` unsafe); if it finds such threads running,
or where ``os.fork`` does not exist, it starts each job as a fresh
``python -m selaxis.explore._jobs --one`` instead (the same answers, a second later). When the
explorer server stops, or dies, the job server's standard input ends, and it ends its children
and itself.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import os
import pickle
import selectors
import signal
import struct
import subprocess
import sys
import tempfile
import threading
import time
from typing import IO, Any

from .._errors import InputError, SelaxisError
from ..geometry import Element

#: Jobs kept (finished ones beyond this are forgotten, oldest first).
KEEP = 32
#: Jobs running at once (each is a process solving NumPy batches; more only share the cores).
MAX_RUNNING = 4

_FRAME = struct.Struct("!I")  # a request's length before its pickle


# --------------------------------------------------------------------------- in the job's process
def _run(kind: str, element: Element, kwargs: dict[str, Any], out: IO[str]) -> None:
    """Run one request, writing its JSON lines (progress, then done or error) to ``out``."""
    from . import _handlers

    runner = {"plan": _handlers.run_plan, "workspace": _handlers.run_workspace}[kind]
    last = [0.0]

    def say(*msg: Any) -> None:
        out.write(json.dumps(msg, allow_nan=False) + "\n")
        out.flush()

    def progress(done: int, total: int) -> None:
        now = time.monotonic()
        if now - last[0] > 0.1 or done >= total:
            last[0] = now
            say("progress", int(done), int(total))

    try:
        say("done", runner(element, kwargs, progress))
    except SelaxisError as exc:
        say("error", str(exc))


def _die_with_parent() -> None:
    """Have Linux end this process (SIGTERM) when the job server that started it dies, so a killed
    job server leaves no job solving on (elsewhere its ending standard input ends the jobs)."""
    if sys.platform.startswith("linux"):
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG


def _one() -> None:
    """``--one``: run the request on standard input, report on standard output."""
    _die_with_parent()
    kind, element, kwargs = pickle.load(sys.stdin.buffer)
    _run(kind, element, kwargs, sys.stdout)


def _warm() -> None:
    """Imports and first calls a job would otherwise pay for (about a second): a small serial
    sweep, which loads the compiled solvers from Numba's disk cache (in 0.7 s of CPU here)."""
    from .. import planning  # noqa: F401  (imported by every plan)
    from . import _handlers

    _handlers.run_workspace(Element.default(), {"mode": "selective", "n_forces": 2}, lambda done, total: None)


def _fork_safe() -> bool:
    """Whether forking now is safe: no Numba parallel threads started in this process."""
    if not hasattr(os, "fork"):
        return False
    parallel = sys.modules.get("numba.np.ufunc.parallel")
    return parallel is None or not getattr(parallel, "_is_initialized", True)


class _Child:
    """One job's process as the job server sees it: its pid, the pipe it writes to, its stderr."""

    def __init__(
        self, key: str, pid: int, fd: int, stderr: IO[bytes], proc: subprocess.Popen[bytes] | None
    ) -> None:
        self.key, self.pid, self.fd, self.stderr, self.proc = key, pid, fd, stderr, proc
        self.buffer = b""
        self.answered = False


def _serve() -> None:
    """The job server: start each request's child, pass on what the children write."""
    # Ignore Ctrl-C in the terminal's process group: the explorer server ends us by closing stdin.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _warm()
    out = sys.stdout.buffer
    out.write(b'["ready"]\n')
    out.flush()
    stdin = sys.stdin.buffer.fileno()
    sel = selectors.DefaultSelector()
    sel.register(stdin, selectors.EVENT_READ)
    children: dict[int, _Child] = {}  # by pipe fd
    inbox = b""
    server = os.getpid()

    def tell(*msg: Any) -> None:
        out.write(json.dumps(msg, allow_nan=False).encode() + b"\n")
        out.flush()

    def start(key: str, kind: str, element: Element, kwargs: dict[str, Any]) -> None:
        stderr = tempfile.TemporaryFile()
        if _fork_safe():
            r, w = os.pipe()
            pid = os.fork()
            if pid == 0:  # the job's process
                code = 1
                try:
                    _die_with_parent()
                    if os.getppid() != server:  # it died before the call
                        os._exit(1)
                    # Only the job server reads the pipes: a write after it died fails at once.
                    for fd in [r, *children]:
                        os.close(fd)
                    os.dup2(stderr.fileno(), 2)
                    devnull = os.open(os.devnull, os.O_RDWR)
                    os.dup2(devnull, 0)
                    os.dup2(devnull, 1)  # a stray print cannot garble the server's lines
                    with os.fdopen(w, "w") as pipe:
                        _run(kind, element, kwargs, pipe)
                    code = 0
                except BaseException:
                    import traceback

                    traceback.print_exc()
                finally:
                    sys.stderr.flush()
                    os._exit(code)
            os.close(w)
            child = _Child(key, pid, r, stderr, None)
        else:
            proc = subprocess.Popen(
                [sys.executable, "-m", "selaxis.explore._jobs", "--one"],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=stderr,
            )
            assert proc.stdin is not None and proc.stdout is not None
            proc.stdin.write(pickle.dumps((kind, element, kwargs)))
            proc.stdin.close()
            child = _Child(key, proc.pid, proc.stdout.fileno(), stderr, proc)
        children[child.fd] = child
        sel.register(child.fd, selectors.EVENT_READ)

    def cancel(key: str) -> None:
        for child in children.values():
            if child.key == key:
                child.answered = True  # the server has marked it cancelled
                _kill(child.pid)

    def ended(child: _Child) -> None:
        sel.unregister(child.fd)
        del children[child.fd]
        if child.proc is not None:
            child.proc.wait()
            child.proc.stdout.close()  # type: ignore[union-attr]
        else:
            os.close(child.fd)
            os.waitpid(child.pid, 0)
        if not child.answered:
            # No answer before the process ended: a crash; pass on the last line it wrote.
            child.stderr.seek(0)
            err = child.stderr.read().decode(errors="replace").strip().splitlines()
            tell(
                "error",
                child.key,
                "internal error: " + (err[-1] if err else "the job ended without an answer"),
            )
        child.stderr.close()

    try:
        while True:
            for sk, _ in sel.select():
                fd = int(sk.fd)  # type: ignore[call-overload]
                data = os.read(fd, 65536)
                if fd == stdin:
                    if not data:
                        return
                    inbox += data
                    while len(inbox) >= _FRAME.size:
                        (n,) = _FRAME.unpack_from(inbox)
                        if len(inbox) < _FRAME.size + n:
                            break
                        msg = pickle.loads(inbox[_FRAME.size : _FRAME.size + n])
                        inbox = inbox[_FRAME.size + n :]
                        if msg[0] == "start":
                            start(*msg[1:])
                        else:
                            cancel(msg[1])
                    continue
                child = children[fd]
                if not data:
                    ended(child)
                    continue
                *lines, child.buffer = (child.buffer + data).split(b"\n")
                for line in lines:
                    if child.answered:
                        break
                    msg = json.loads(line)
                    child.answered = msg[0] != "progress"
                    tell(msg[0], child.key, *msg[1:])
    finally:
        for child in children.values():
            _kill(child.pid)
        for child in children.values():
            _reap(child)


def _kill(pid: int, sig: int = signal.SIGTERM) -> None:
    try:
        os.kill(pid, sig)
    except ProcessLookupError:
        pass


def _reap(child: _Child, timeout: float = 2.0) -> None:
    """Wait for an ended child (no zombie left behind), killing it if SIGTERM did not end it."""
    if child.proc is not None:
        try:
            child.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            child.proc.kill()
            child.proc.wait()
        return
    end = time.monotonic() + timeout
    while os.waitpid(child.pid, os.WNOHANG) == (0, 0):
        if time.monotonic() > end:
            _kill(child.pid, signal.SIGKILL)
            os.waitpid(child.pid, 0)
            return
        time.sleep(0.01)


# --------------------------------------------------------------------------- in the explorer server
class _Job:
    def __init__(self, key: str, kind: str) -> None:
        self.key, self.kind = key, kind
        self.state = "running"
        self.done = self.total = 0
        self.result: Any = None
        self.error: str | None = None
        self.started = time.monotonic()
        self.finished: float | None = None
        self.lock = threading.Lock()
        self.server: _Server | None = None  # the job server running it

    def finish(self, state: str, result: Any = None, error: str | None = None) -> None:
        """(Under ``lock``.)"""
        if self.state == "running":
            self.state, self.result, self.error = state, result, error
            self.finished = time.monotonic()

    def status(self) -> dict[str, Any]:
        with self.lock:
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


class _Server:
    """The job server process, seen from the explorer server: requests in, tagged lines out."""

    def __init__(self, jobs: dict[str, _Job]) -> None:
        self._jobs = jobs
        self._lock = threading.Lock()
        self.process = subprocess.Popen(
            [sys.executable, "-m", "selaxis.explore._jobs"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
        )
        self._stderr: list[bytes] = []
        self.ready = False  # warmed up (before, it has no jobs to end)
        threading.Thread(target=self._read, daemon=True).start()
        threading.Thread(target=self._read_stderr, daemon=True).start()

    def alive(self) -> bool:
        return self.process.poll() is None

    def send(self, *msg: Any) -> None:
        data = pickle.dumps(msg)
        assert self.process.stdin is not None
        with self._lock:
            self.process.stdin.write(_FRAME.pack(len(data)) + data)
            self.process.stdin.flush()

    def _read(self) -> None:
        assert self.process.stdout is not None
        for line in self.process.stdout:
            what, *rest = json.loads(line)
            if what == "ready":
                self.ready = True
                continue
            key = rest.pop(0)
            job = self._jobs.get(key)
            if job is None:
                continue
            with job.lock:
                if what == "progress":
                    job.done, job.total = rest
                elif what == "done":
                    job.finish("done", result=rest[0])
                else:
                    job.finish("error", error=rest[0])
        self.process.wait()
        # The job server ended (a crash, or the explorer closing it): its jobs cannot answer.
        err = b"".join(self._stderr).decode(errors="replace").strip().splitlines()
        for job in list(self._jobs.values()):
            if job.server is self:  # (not those of a job server started since)
                with job.lock:
                    job.finish(
                        "error",
                        error="internal error: the job server ended" + (f": {err[-1]}" if err else ""),
                    )

    def _read_stderr(self) -> None:
        assert self.process.stderr is not None
        for line in self.process.stderr:
            self._stderr = [*self._stderr[-20:], line]

    def close(self, timeout: float = 5.0) -> None:
        """End the job server (it ends its jobs when its standard input closes)."""
        assert self.process.stdin is not None
        if not self.ready:  # still loading the library: nothing of its own to end
            self.process.terminate()
        with self._lock:
            try:
                self.process.stdin.close()
            except OSError:
                pass
        try:
            self.process.wait(timeout)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()


class Jobs:
    """The explorer server's jobs by id, run by its job server (started by :meth:`warm` or the
    first job, restarted if it dies, ended by :meth:`close`)."""

    def __init__(self) -> None:
        self._jobs: dict[str, _Job] = {}
        self._ids = itertools.count(1)
        self._server: _Server | None = None
        self._lock = threading.Lock()

    def warm(self) -> None:
        """Start the job server now, so the first job does not wait for it."""
        self._job_server()

    def _job_server(self) -> _Server:
        with self._lock:
            if self._server is None or not self._server.alive():
                self._server = _Server(self._jobs)
            return self._server

    def start(self, kind: str, element: Element, kwargs: dict[str, Any]) -> dict[str, Any]:
        running = [k for k, j in self._jobs.items() if j.state == "running"]
        if len(running) >= MAX_RUNNING:
            raise InputError(
                f"jobs: {len(running)} jobs are running ({', '.join(running)}); "
                f"cancel one (DELETE /api/jobs/ID) or wait, at most {MAX_RUNNING} run at once"
            )
        key = f"{kind}-{next(self._ids)}"
        self._jobs[key] = job = _Job(key, kind)
        job.server = self._job_server()
        job.server.send("start", key, kind, element, kwargs)
        finished = [k for k, j in self._jobs.items() if j.state != "running"]
        for k in finished[: max(0, len(self._jobs) - KEEP)]:
            del self._jobs[k]
        return job.status()

    def get(self, key: str) -> _Job | None:
        return self._jobs.get(key)

    def cancel(self, job: _Job) -> None:
        """Stop ``job`` if it is running (its process is ended at once)."""
        with job.lock:
            running = job.state == "running"
            job.finish("cancelled")
        if running and job.server is not None and job.server.alive():
            with contextlib.suppress(OSError):  # it ended meanwhile, and its jobs with it
                job.server.send("cancel", job.key)

    def close(self) -> None:
        """Cancel every running job and end the job server."""
        for job in list(self._jobs.values()):
            with job.lock:
                job.finish("cancelled")
        with self._lock:
            server, self._server = self._server, None
        if server is not None:
            server.close()


if __name__ == "__main__":
    if sys.argv[1:] == ["--one"]:
        _one()
    else:
        _serve()
        # Its jobs are ended and reaped: skip the interpreter's teardown (a third of a second with
        # Numba loaded), which the explorer's shutdown would wait for.
        sys.stdout.flush()
        os._exit(0)
