"""Long requests (plan, workspace) as jobs in a child process: progress while they run, cancellable.

A plan or a workspace sweep takes from a fraction of a second to minutes. Each runs in its own
Python process (``python -m selaxis.explore._jobs``, so it shares no threads or locks with the
server and never re-runs the caller's script), which reads its request (pickled) on standard input
and writes JSON lines of progress and then the result on standard output. Ending the process stops
the job at once; the server never waits on it and stays responsive to the page's drags.
"""

from __future__ import annotations

import itertools
import json
import pickle
import subprocess
import sys
import threading
import time
from typing import Any

from .._errors import InputError, SelaxisError
from ..geometry import Element

#: Jobs kept (finished ones beyond this are forgotten, oldest first).
KEEP = 32
#: Jobs running at once (each is a process solving NumPy batches; more only share the cores).
MAX_RUNNING = 4


def _child() -> None:
    """The job process: run one request from standard input, report on standard output."""
    from . import _handlers

    kind, element, kwargs = pickle.load(sys.stdin.buffer)
    runner = {"plan": _handlers.run_plan, "workspace": _handlers.run_workspace}[kind]
    last = [0.0]

    def say(*msg: Any) -> None:
        sys.stdout.write(json.dumps(msg, allow_nan=False) + "\n")
        sys.stdout.flush()

    def progress(done: int, total: int) -> None:
        now = time.monotonic()
        if now - last[0] > 0.1 or done >= total:
            last[0] = now
            say("progress", int(done), int(total))

    try:
        say("done", runner(element, kwargs, progress))
    except SelaxisError as exc:
        say("error", str(exc))


class _Job:
    def __init__(self, key: str, kind: str, element: Element, kwargs: dict[str, Any]) -> None:
        self.key, self.kind = key, kind
        self.state = "running"
        self.done = self.total = 0
        self.result: Any = None
        self.error: str | None = None
        self.started = time.monotonic()
        self.finished: float | None = None
        self._lock = threading.Lock()
        self._process = subprocess.Popen(
            [sys.executable, "-m", "selaxis.explore._jobs"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
        )
        assert self._process.stdin is not None
        self._process.stdin.write(pickle.dumps((kind, element, kwargs)))
        self._process.stdin.close()
        threading.Thread(target=self._watch, daemon=True).start()

    def _watch(self) -> None:
        assert self._process.stdout is not None and self._process.stderr is not None
        for line in self._process.stdout:
            msg = json.loads(line)
            with self._lock:
                if self.state != "running":
                    return
                if msg[0] == "progress":
                    self.done, self.total = msg[1], msg[2]
                elif msg[0] == "done":
                    self._finish("done", result=msg[1])
                else:
                    self._finish("error", error=msg[1])
        self._process.wait()
        # No answer before the process ended: a crash; pass on the last line it wrote.
        err = self._process.stderr.read().decode(errors="replace").strip().splitlines()
        with self._lock:
            if self.state == "running":
                self._finish(
                    "error",
                    error="internal error: " + (err[-1] if err else "the job ended without an answer"),
                )

    def _finish(self, state: str, result: Any = None, error: str | None = None) -> None:
        self.state, self.result, self.error = state, result, error
        self.finished = time.monotonic()

    def cancel(self) -> None:
        with self._lock:
            if self.state == "running":
                self._process.terminate()
                self._finish("cancelled")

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
    """The server's jobs by id."""

    def __init__(self) -> None:
        self._jobs: dict[str, _Job] = {}
        self._ids = itertools.count(1)

    def start(self, kind: str, element: Element, kwargs: dict[str, Any]) -> dict[str, Any]:
        running = [k for k, j in self._jobs.items() if j.state == "running"]
        if len(running) >= MAX_RUNNING:
            raise InputError(
                f"jobs: {len(running)} jobs are running ({', '.join(running)}); "
                f"cancel one (DELETE /api/jobs/ID) or wait, at most {MAX_RUNNING} run at once"
            )
        key = f"{kind}-{next(self._ids)}"
        self._jobs[key] = _Job(key, kind, element, kwargs)
        finished = [k for k, j in self._jobs.items() if j.state != "running"]
        for k in finished[: max(0, len(self._jobs) - KEEP)]:
            del self._jobs[k]
        return self._jobs[key].status()

    def get(self, key: str) -> _Job | None:
        return self._jobs.get(key)

    def cancel_all(self) -> None:
        for job in list(self._jobs.values()):
            job.cancel()


if __name__ == "__main__":
    _child()
