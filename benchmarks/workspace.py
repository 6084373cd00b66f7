"""Time of the selective workspace sweep and how it grows with the number of segments.

Grid: every axis selection (4^N) x 2 tendons x 20 force levels in (0, 20 N], 2 mm voxels; the
successive and simultaneous sweeps of the default element for comparison. Beside each row, the
paper-style solve (the fixed point, one case per call, on 200 of the sweep's cases with forces up
to 6 N, where it mostly converges) and the ratio of its cost to the sweep's cost per
equilibrium. Every element's first sweep is timed (its tables are built in it); the compiled
kernels are loaded once before the table, as in a session. Each row runs twice: ``contact`` "off"
is the paper's model (``self_contact=False``: no check), "drop" the default (every equilibrium
checked for self-contact, interpenetrating ones left out at their bisected contact onset). Run
with ``python benchmarks/workspace.py``; prints a table (about a minute).
"""

from __future__ import annotations

import os
import time

import numpy as np

from selaxis import Element, forward_statics
from selaxis.workspace import melt_options, sweep_workspace

N_FORCES = 20
FORCE_MAX = 20.0


def timed(element: Element, mode: str, repeats: int, **kw):
    best, res = float("inf"), None
    for _ in range(repeats):
        t = time.perf_counter()
        res = sweep_workspace(element, mode, force_max=FORCE_MAX, n_forces=N_FORCES, **kw)
        best = min(best, time.perf_counter() - t)
    return best, res


def paper_style(element: Element, n: int = 200) -> float:
    """Seconds per solve of the paper's fixed point, one case per call."""
    rng = np.random.default_rng(0)
    axes = rng.integers(1, element.n_candidates + 1, size=(n, element.n_segments))
    forces = np.zeros((n, element.n_tendons))
    forces[np.arange(n), rng.integers(0, element.n_tendons, n)] = rng.uniform(0.0, 6.0, n)
    t = time.perf_counter()
    for i in range(n):
        forward_statics(element, axes[i], forces[i], method="fixed-point", strict=False, self_contact=False)
    return (time.perf_counter() - t) / n


def warm_up() -> float:
    """Load the compiled kernels (statics, cell counting) once, as a session would; seconds."""
    os.environ["SELAXIS_BACKEND"] = "compiled"
    t = time.perf_counter()
    sweep_workspace(Element.uniform(2), "selective", n_forces=80)  # 2,560 cases: the threaded kernel too
    os.environ.pop("SELAXIS_BACKEND")
    return time.perf_counter() - t


def main() -> None:
    grid = f"4^N axis selections x 2 tendons x {N_FORCES} forces in (0, {FORCE_MAX:g} N], 2 mm voxels"
    print(f"compiled kernels: first call (compile or cache load) {warm_up():.2f} s, not counted below")
    print(f"selective sweep: {grid}")
    head = ("mode", "N", "contact", "options", "equilibria", "time (s)", "us/equil.", "voxels", "paper us")
    print("{:13s} {:>2s} {:>7s} {:>8s} {:>11s} {:>9s} {:>10s} {:>8s} {:>9s}   ratio".format(*head))
    rows = [("selective", n, {}) for n in (3, 4, 5, 6)]
    rows += [("simultaneous", 3, {}), ("successive", 3, {"steps": 2, "samples_per_step": 4000})]
    for mode, n, kw in rows:
        el = Element.uniform(n)
        q = len(melt_options(el, simultaneous=mode == "simultaneous")[0])
        equilibria = (q + kw.get("samples_per_step", 0) * (kw.get("steps", 1) - 1)) * N_FORCES
        paper = paper_style(el)
        for contact in (False, True):
            seconds, res = timed(el, mode, 3 if n <= 4 else 1, self_contact=contact, **kw)
            per = seconds / equilibria
            label = "drop" if contact else "off"
            print(
                f"{mode:13s} {n:2d} {label:>7s} {q:8d} {equilibria:11d} {seconds:9.2f} "
                f"{1e6 * per:10.1f} {res.figure_of_merit:8d} {1e6 * paper:9.0f} {paper / per:6.0f}x"
            )


if __name__ == "__main__":
    main()
