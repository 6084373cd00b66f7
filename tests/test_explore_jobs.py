"""The explorer's jobs started warm (forked from the forkserver) and as fresh processes: the same
answers, cancel and crash reported alike, a forkserver with one thread, nothing left running."""

from __future__ import annotations

import os
import signal
import sys
import time
import types
import urllib.request

import pytest

from selaxis import Element
from selaxis._errors import InputError
from selaxis.explore import BackgroundServer, _handlers
from selaxis.explore._jobs import Jobs
from selaxis.explore._warm import SERIAL_KERNELS, choose_start

linux = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="warm jobs are forked on Linux only")

PLAN = ("plan", {"target": [30.0, -20.0, 25.0], "steps": 1})
WORKSPACE = ("workspace", {"mode": "selective", "n_forces": 5})
#: A sweep that runs for seconds, reporting progress (as test_explore_api's cancel test).
LONG = ("workspace", {"mode": "successive", "samples_per_step": 50_000})


def start(jobs: Jobs, kind: str, body: dict):
    """Start the request ``body`` of ``kind`` (checked as the endpoint checks it); its job."""
    check = {"plan": _handlers.plan_request, "workspace": _handlers.workspace_request}[kind]
    el, kwargs = check(_handlers.Elements(Element.default()), body)
    return jobs.get(jobs.start(kind, el, kwargs)["job"])


def wait(job, timeout: float = 120.0) -> dict:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        s = job.status()
        if s["state"] != "running":
            return s
        time.sleep(0.02)
    raise AssertionError(f"job {job.key} still running after {timeout} s")


def _stat(pid: int) -> list[str]:
    """/proc/PID/stat's fields after the command's name: state, parent's pid, ..."""
    with open(f"/proc/{pid}/stat") as f:
        return f.read().rsplit(")", 1)[1].split()


def _alive(pid: int) -> bool:
    """The process exists and is not a zombie."""
    try:
        return _stat(pid)[0] != "Z"
    except FileNotFoundError:
        return False


def _cmdline(pid: int, timeout: float = 10.0) -> str:
    """A process's command line, once its exec has set it: ``Popen`` returns when the exec has
    closed the parent's pipe, a moment before the new image's arguments are in place, and in that
    moment (seen on a loaded machine) the file reads empty."""
    deadline = time.monotonic() + timeout
    while True:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            line = f.read().replace(b"\0", b" ").decode()
        if line or time.monotonic() > deadline:
            return line
        time.sleep(0.01)


@pytest.fixture(scope="module")
def server():
    """A server whose jobs start warm (test_stopping_the_server_leaves_no_process stops it)."""
    srv = BackgroundServer(jobs="warm")
    srv.__enter__()
    yield srv
    srv.__exit__(None, None, None)


@pytest.fixture(scope="module")
def fresh():
    """Jobs forced onto the fresh-process path, and their answers to PLAN and WORKSPACE (both
    started before either is waited for: two processes of their own, side by side)."""
    jobs = Jobs("process")
    started = {kind: start(jobs, kind, body) for kind, body in (PLAN, WORKSPACE)}
    yield jobs, {kind: wait(job) for kind, job in started.items()}
    jobs.close()


def _main(spec: str | None, file: str | None) -> types.ModuleType:
    main = types.ModuleType("__main__")
    main.__spec__ = None if spec is None else types.SimpleNamespace(name=spec)  # type: ignore[assignment]
    if file is not None:
        main.__file__ = file
    return main


BY_PATH = _main(None, "/home/me/script.py")  # python script.py, a console script
AS_MODULE = _main("pytest.__main__", "/venv/lib/pytest/__main__.py")  # python -m pytest
A_MODULE = _main("myapp.serve", "/home/me/myapp/serve.py")  # python -m myapp.serve
NO_FILE = _main(None, None)  # python -c, the interactive interpreter


@pytest.mark.parametrize(
    ("jobs", "platform", "main", "expect"),
    [
        ("auto", "linux", AS_MODULE, "warm"),
        ("auto", "linux", NO_FILE, "warm"),
        ("auto", "linux", BY_PATH, "process"),  # multiprocessing would run the script in every job
        ("auto", "linux", A_MODULE, "process"),  # ... and a module run with -m, unless a __main__
        ("auto", "darwin", AS_MODULE, "process"),
        ("auto", "win32", NO_FILE, "process"),
        ("warm", "linux", BY_PATH, "warm"),  # asked for (the CLI's guarded console script)
        ("warm", "darwin", AS_MODULE, "process"),
        ("warm", "win32", AS_MODULE, "process"),
        ("process", "linux", AS_MODULE, "process"),
    ],
)
def test_auto_starts_warm_on_linux_unless_main_is_a_script_run_by_path(jobs, platform, main, expect):
    assert choose_start(jobs, platform, main) == expect


def test_an_unknown_jobs_setting_is_refused_by_name():
    with pytest.raises(InputError, match="jobs must be one of 'auto', 'warm', 'process', got 'fork'"):
        Jobs("fork")
    with pytest.raises(InputError, match="jobs must be one of"):
        BackgroundServer(jobs="threads")


def test_the_preloaded_kernels_are_serial_numba_dispatchers():
    """The forkserver loads these, and must not load a parallel one (that starts Numba's threads)."""
    import importlib

    from numba.core.registry import CPUDispatcher

    for name, kernels in SERIAL_KERNELS.items():
        module = importlib.import_module(f"selaxis.{name}")
        for kernel in kernels:
            fn = getattr(module, kernel)
            assert isinstance(fn, CPUDispatcher) and not fn.targetoptions.get("parallel"), (name, kernel)


def test_the_process_path_runs_a_fresh_interpreter(fresh):
    jobs, answers = fresh
    assert jobs.start_method == "process"
    assert {kind: s["state"] for kind, s in answers.items()} == {"plan": "done", "workspace": "done"}
    job = start(jobs, *LONG)
    try:
        assert _stat(job._child.pid)[1] == str(os.getpid())  # our child, not the forkserver's
        assert "-m selaxis.explore._jobs" in _cmdline(job._child.pid)
    finally:
        job.cancel()
    job.join(timeout=30)
    assert job.status()["state"] == "cancelled" and not _alive(job._child.pid)
    # Ended, it holds nothing open: its pipes and its standard error's file are closed.
    child = job._child
    assert child._process.stdin.closed and child._process.stdout.closed and child._stderr.closed


def _kept(make, into: list):
    """``make`` (a class or factory), keeping in ``into`` everything it makes."""

    def making(*args, **kwargs):
        into.append(make(*args, **kwargs))
        return into[-1]

    return making


def test_a_fresh_job_whose_interpreter_cannot_start_leaves_no_file_open(monkeypatch):
    """Popen refused (no more processes, say): the error reaches the caller and the temporary
    file made for the job's standard error is closed then, not left to the garbage collector."""
    import subprocess
    import tempfile

    from selaxis.explore import _jobs

    made = []

    def refuse(*args, **kwargs):
        raise OSError("no more processes")

    # (the jobs module's names alone: other threads' processes and files are not touched)
    files = types.SimpleNamespace(TemporaryFile=_kept(tempfile.TemporaryFile, made))
    monkeypatch.setattr(_jobs, "tempfile", files)
    monkeypatch.setattr(_jobs, "subprocess", types.SimpleNamespace(Popen=refuse, PIPE=subprocess.PIPE))
    jobs = Jobs("process")
    with pytest.raises(OSError, match="no more processes"):
        start(jobs, *PLAN)
    assert len(made) == 1 and made[0].closed
    assert jobs._jobs == {}  # no job registered for it


def test_a_fresh_job_whose_request_cannot_be_sent_leaves_no_process(monkeypatch):
    """The interpreter started but the request did not reach it (it cannot be pickled, or the
    pipe broke): the error reaches the caller, the process is killed and reaped, and its pipes
    and file are closed."""
    import pickle
    import subprocess

    from selaxis.explore import _jobs

    started = []

    def unpicklable(obj):
        raise pickle.PicklingError("cannot pickle this request")

    processes = types.SimpleNamespace(Popen=_kept(subprocess.Popen, started), PIPE=subprocess.PIPE)
    monkeypatch.setattr(_jobs, "subprocess", processes)
    monkeypatch.setattr(_jobs, "pickle", types.SimpleNamespace(dumps=unpicklable))
    jobs = Jobs("process")
    with pytest.raises(pickle.PicklingError, match="cannot pickle"):
        start(jobs, *PLAN)
    (proc,) = started
    assert proc.returncode is not None and not _alive(proc.pid)
    assert proc.stdin.closed and proc.stdout.closed and jobs._jobs == {}


@linux
def test_opening_the_page_starts_the_forkserver(server):
    """Not the server's start (a server nobody opens starts none), the page's first load; the
    first test of this module that uses the server."""
    from selaxis.explore import _warm

    jobs = server.app.state.jobs
    assert jobs.start_method == "warm" and not jobs._open
    with urllib.request.urlopen(server.url, timeout=10) as r:
        assert r.status == 200
    assert jobs._open
    _warm.FORKSERVER._warming.join(timeout=60)
    forkserver = _warm._server_pid()
    assert forkserver is not None and "selaxis.explore._preload" in _cmdline(forkserver)


@linux
def test_a_warm_answer_is_the_process_answer(server, fresh):
    jobs = server.app.state.jobs
    assert jobs.start_method == "warm"
    for kind, body in (PLAN, WORKSPACE):
        warm = wait(start(jobs, kind, body))
        assert warm["state"] == "done"
        assert warm["result"] == fresh[1][kind]["result"], kind  # the same JSON, float for float


@linux
def test_a_warm_job_is_forked_from_a_forkserver_with_one_thread(server):
    jobs = server.app.state.jobs
    job = start(jobs, *LONG)
    try:
        parent = int(_stat(job._child.pid)[1])
        assert parent != os.getpid() and "multiprocessing.forkserver" in _cmdline(parent)
        assert "selaxis.explore._preload" in _cmdline(parent)
        # Its threads after forking (a thread left by the preload would still be there; OpenBLAS
        # stops its own before each fork), and no Numba threading layer loaded: a parallel kernel
        # loaded or run there loads it (GNU OpenMP here, which then aborts the jobs' parallel
        # kernels: "fork() called from a process already using GNU OpenMP").
        assert os.listdir(f"/proc/{parent}/task") == [str(parent)]
        with open(f"/proc/{parent}/maps") as f:
            libraries = {line.split()[-1].rsplit("/", 1)[-1] for line in f if "/" in line}
        assert [
            lib for lib in libraries if lib.startswith(("omppool", "workqueue", "tbbpool", "libgomp"))
        ] == []
        while job.status()["done"] == 0 and job.status()["state"] == "running":
            time.sleep(0.02)
        assert job.status()["state"] == "running" and 0 < job.status()["done"] < job.status()["total"]
    finally:
        job.cancel()
    s = job.status()
    assert s["state"] == "cancelled" and "error" not in s and "result" not in s
    job.join(timeout=30)
    assert job._child._process.exitcode == -signal.SIGTERM and not _alive(job._child.pid)


def test_a_fresh_job_answers_whatever_it_and_its_libraries_print(fresh, monkeypatch, tmp_path):
    """What the job's start-up and libraries print is no message, and no amount of it stalls the
    job. A sitecustomize prints a line flushed at once and one left in the buffer, before the job
    takes its pipe over, and writes 100 kB to standard error, more than a pipe holds (64 kB)
    unread; then Numba's cache log goes to standard output (NUMBA_DEBUG_CACHE). The answer is the
    plan the quiet job gave."""
    jobs, answers = fresh
    (tmp_path / "sitecustomize.py").write_text(
        "import sys\n"
        "print('[sitecustomize] flushed', flush=True)\n"
        "print('[sitecustomize] buffered')\n"
        "sys.stderr.write(('x' * 99 + '\\n') * 1000)\n"
    )
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")]))
    monkeypatch.setenv("NUMBA_DEBUG_CACHE", "1")
    s = wait(start(jobs, *PLAN), timeout=60)
    assert s["state"] == "done", s
    assert s["result"] == answers["plan"]["result"]


@pytest.mark.parametrize("how", ["warm", "process"])
def test_closed_jobs_start_nothing(how):
    """Once a server's jobs are closed (it stopped) a job is refused in words, no process starts
    and no forkserver opens again."""
    jobs = Jobs(how)
    jobs.close()
    jobs.open()  # (the page opened late: nothing)
    with pytest.raises(InputError, match="the server has stopped"):
        start(jobs, *PLAN)
    assert not jobs._open and jobs._jobs == {}


@linux
def test_a_crash_is_an_internal_error_on_either_path(server, fresh):
    """An exception that is no SelaxisError (a kind no runner has): the last line of its
    traceback, as the fresh process's standard error ends; a killed job: no answer."""
    for jobs in (server.app.state.jobs, fresh[0]):
        job = jobs.get(jobs.start("bogus", Element.default(), {})["job"])
        s = wait(job)
        assert s["state"] == "error" and s["error"] == "internal error: KeyError: 'bogus'", jobs.start_method
    job = start(server.app.state.jobs, *LONG)
    while job.status()["done"] == 0 and job.status()["state"] == "running":
        time.sleep(0.02)
    assert job.status()["state"] == "running"
    os.kill(job._child.pid, signal.SIGKILL)
    s = wait(job)
    assert s["state"] == "error" and s["error"] == "internal error: the job ended without an answer"
    assert job._child._process.exitcode == -signal.SIGKILL


@linux
def test_a_warm_job_sees_the_environment_of_its_start(server, fresh, monkeypatch):
    """The forkserver started before this variable was set; the job reads it as a fresh process
    would (the library reads $SELAXIS_BACKEND at every call)."""
    monkeypatch.setenv("SELAXIS_BACKEND", "bogus")
    for jobs in (server.app.state.jobs, fresh[0]):
        s = wait(start(jobs, *PLAN))
        assert s["state"] == "error" and s["error"].startswith("SELAXIS_BACKEND must be one of"), (
            jobs.start_method
        )


@linux
def test_stopping_the_server_leaves_no_process(server):
    """The job and the forkserver end with the server; the resource tracker multiprocessing
    started beside the forkserver runs on (it ends with this process): stopping it would delete
    what other code registered with it since."""
    jobs = server.app.state.jobs
    running = start(jobs, *LONG)
    forkserver = int(_stat(running._child.pid)[1])
    assert _alive(forkserver)
    server.__exit__(None, None, None)
    assert running.status()["state"] == "cancelled"
    assert [pid for pid in (running._child.pid, forkserver) if _alive(pid)] == []


@linux
def test_stopping_does_not_wait_for_a_process_forked_since(monkeypatch):
    """A process forked from the server after its forkserver started (a user's fork Pool) holds
    a copy of the forkserver's "alive" pipe: the server's stop kills the forkserver instead of
    waiting for that process to end."""
    srv = BackgroundServer(jobs="warm")
    srv.__enter__()
    try:
        s = wait(start(srv.app.state.jobs, *PLAN))
        assert s["state"] == "done"
        child = os.fork()
        if child == 0:  # pragma: no cover - the forked copy only sleeps
            time.sleep(20)
            os._exit(0)
        t0 = time.monotonic()
        srv.__exit__(None, None, None)
        assert time.monotonic() - t0 < 5.0
    finally:
        if "child" in locals() and child:
            os.kill(child, signal.SIGKILL)
            os.waitpid(child, 0)


def test_reruns_main_follows_multiprocessing():
    from selaxis.explore._warm import reruns_main

    assert reruns_main(BY_PATH) and reruns_main(A_MODULE)
    assert not reruns_main(AS_MODULE) and not reruns_main(NO_FILE)
    assert not reruns_main(_main("__main__", None))


@pytest.mark.parametrize(("args", "expect"), [([], "warm"), (["--jobs", "process"], "process")])
def test_the_cli_starts_warm_jobs_unless_told(monkeypatch, args, expect):
    """`selaxis explore` passes "warm": its console script is a file run by path, which "auto"
    would refuse, though it runs nothing unless it is __main__."""
    from click.testing import CliRunner

    import selaxis.explore
    from selaxis.cli import main

    seen = {}
    monkeypatch.setattr(selaxis.explore, "serve", lambda *a, **kw: seen.update(kw))
    r = CliRunner().invoke(main, ["explore", "--no-browser", *args])
    assert r.exit_code == 0, r.output
    assert seen["jobs"] == expect
