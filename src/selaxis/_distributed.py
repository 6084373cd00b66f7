"""Scale-out on dask.distributed: run a list of independent tasks in-process or on a cluster.

Every sweep that scales out (the workspace sweep, the planner's candidate evaluation, the design
search) cuts its batch into the *same* tasks whether or not a cluster is used, and puts the results
back together in task order. With ``client=None`` the tasks run one after the other in this
process; with a ``dask.distributed.Client`` they are submitted to its workers. Because the tasks
and their order are the same, the results are identical (bit for bit) with and without Dask.

``dask[distributed]`` is an optional dependency (the ``cluster`` extra); only the functions that
are given a client, or asked to start one, import it.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any

from ._arrays import positive_integer, positive_number
from ._errors import ClusterError, InputError, MissingDependencyError

__all__ = ["cluster_client", "run_tasks", "require_distributed", "check_client"]

_INSTALL = "pip install 'selaxis[cluster]'"


def require_distributed() -> Any:
    """The ``distributed`` module, or a :class:`MissingDependencyError` saying how to install it."""
    try:
        import distributed
    except ImportError:
        raise MissingDependencyError(
            f"scale-out needs dask.distributed, which is not installed; install it with {_INSTALL}"
        ) from None
    return distributed


def check_client(client: Any) -> None:
    """Raise InputError unless ``client`` is None or a ``dask.distributed.Client``."""
    if client is None:
        return
    distributed = require_distributed()
    if not isinstance(client, distributed.Client):
        raise InputError(f"client must be a dask.distributed.Client or None, got {type(client).__name__}")


def run_tasks(
    func: Callable[..., Any],
    args: Sequence[tuple[Any, ...]],
    client: Any = None,
    *,
    on_done: Callable[[int], None] | None = None,
) -> list[Any]:
    """``[func(*a) for a in args]``, in-process or on the workers of a Dask client.

    Parameters
    ----------
    func : callable
        A module-level function (the workers import it by name).
    args : sequence of tuple
        One argument tuple per task.
    client : dask.distributed.Client, optional
        None runs the tasks here, one after the other.
    on_done : callable, optional
        Called with a task's index as each task finishes (in finishing order on a cluster).

    Returns
    -------
    list
        The results in the order of ``args``.
    """
    if client is None:
        out = []
        for i, a in enumerate(args):
            out.append(func(*a))
            if on_done is not None:
                on_done(i)
        return out
    check_client(client)
    distributed = require_distributed()
    # pure=False: the tasks are not hashed (hashing large arrays costs more than it saves)
    futures = [client.submit(func, *a, pure=False) for a in args]
    index = {f.key: i for i, f in enumerate(futures)}
    for f in distributed.as_completed(futures):
        if f.status == "error":
            f.result()  # re-raises the worker's exception here
        if on_done is not None:
            on_done(index[f.key])
    return client.gather(futures)


@contextmanager
def cluster_client(
    workers: int | None = None, scheduler: str | None = None, *, timeout: float = 10.0
) -> Iterator[Any]:
    """A Dask client for ``--workers N`` (a local cluster started here) or ``--scheduler ADDRESS``.

    Yields None when neither is given (everything runs in-process). The local cluster has ``N``
    worker processes of one thread each (NumPy does the vectorising within a task) and is shut
    down on exit; a client to a running scheduler is closed, the cluster left running.
    ``timeout`` (s) bounds the wait for the scheduler.
    """
    if workers is not None and scheduler is not None:
        raise InputError("give either workers (a local cluster) or scheduler (a running one), not both")
    # (checked here: InputError is a ValueError, which the connection below turns into a ClusterError)
    wait = positive_number("timeout", timeout, "s")
    if workers is None and scheduler is None:
        yield None
        return
    distributed = require_distributed()
    if workers is not None:
        n = positive_integer("workers", workers)
        cluster = distributed.LocalCluster(
            n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0"
        )
        try:
            with distributed.Client(cluster) as client:
                yield client
        finally:
            cluster.close()
        return
    try:
        client = distributed.Client(scheduler, timeout=f"{wait}s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise ClusterError(f"scheduler {scheduler!r}: cannot connect ({exc})") from None
    try:
        yield client
    finally:
        client.close()
