"""Speed of the design search: designs scored per second, in-process and on a local Dask cluster.

The task is the 1-variable design of ``examples/task.toml`` (the diagonal angle, four one-step
targets) with a budget of 40 and no early stop at the tolerance, so every run scores the same
designs. Run with ``python benchmarks/design.py [--workers 2]`` (the cluster needs the
``cluster`` extra); prints one line per run, and the in-process run's CPU time against a baseline
in the same process: the same search with each target planned alone, as
:func:`selaxis.planning.plan` plans it (the search plans a trial element's targets together, which
does the work that does not depend on the target once: the same plans).
"""

from __future__ import annotations

import argparse
import dataclasses
import time

from selaxis import Element, design
from selaxis._distributed import cluster_client
from selaxis.design import Task, design_element
from selaxis.planning import Plan

BUDGET = 40


def run(task: Task, client, label: str) -> float:
    t, cpu = time.perf_counter(), time.process_time()
    res = design_element(task, budget=BUDGET, seed=0, client=client)
    wall, cpu = time.perf_counter() - t, time.process_time() - cpu
    angle = res.best.variables["diagonal_angle_deg"]
    print(
        f"{label:32s} {res.n_evaluations:4d} designs  {wall:6.1f} s  "
        f"{res.n_evaluations / wall:6.2f} designs/s "
        f"({res.n_evaluations * len(task.targets) / wall:6.2f} plans/s)"
        f"  best angle {angle:.3f} deg, errors {res.best.errors_mm.max():.3f} mm max"
        + ("" if client else f"; CPU {cpu:.1f} s")  # a machine shared with other jobs: its own share
    )
    return cpu


def _one_by_one(task: Task, element: Element) -> list[Plan]:
    """The plans of ``design._plans``, each target planned alone (a task of that target only)."""
    return [p for t in task.targets for p in _TOGETHER(dataclasses.replace(task, targets=(t,)), element)]


#: The search's own ``design._plans``.
_TOGETHER = design._plans


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2, help="local Dask workers (0: skip)")
    args = parser.parse_args()
    # a tiny force weight turns off the early stop, so every run scores BUDGET designs
    task = dataclasses.replace(Task.from_toml("examples/task.toml"), force_weight=1e-9)
    design._plans(task, Element.default())  # warm: the compiled kernels loaded before either run
    shared = run(task, None, "in-process")
    design._plans = _one_by_one  # the baseline
    try:
        alone = run(task, None, "in-process, targets one by one")
    finally:
        design._plans = _TOGETHER
    print(f"a trial element's targets planned together: {alone / shared:.2f}x less CPU than one by one")
    if args.workers:
        with cluster_client(workers=args.workers) as client:
            run(task, client, f"LocalCluster, {args.workers} workers")


if __name__ == "__main__":
    main()
