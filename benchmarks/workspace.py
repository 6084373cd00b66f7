"""Time of the selective workspace sweep and how it grows with the number of segments.

Grid: every axis selection (4^N) x 2 tendons x 20 force levels in (0, 20 N], 2 mm voxels; the
successive and simultaneous sweeps of the default element for comparison. Beside each row, the
paper-style solve (the fixed point, one case per call, on 200 of the sweep's cases with forces up
to 6 N, where it mostly converges) and the ratio of its cost to the sweep's cost per
equilibrium. Every element's first sweep is timed (its tables are built in it); the compiled
kernels are loaded once before the table, as in a session. Each row runs twice: ``contact`` "off"
is the paper's model (``self_contact=False``: no check), "drop" the default (every equilibrium
checked for self-contact, interpenetrating ones left out at their bisected contact onset); the
default element is ``Element.uniform(3)``, so the N = 3 rows are its "off" and "drop" lines
(``benchmarks/workspace_contact.py`` adds the "solve" lines, in this table's format, and times
no other). Run with ``python benchmarks/workspace.py``; prints a table (about a minute).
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


#: The successive rows' options.
SUCCESSIVE = {"steps": 2, "samples_per_step": 4000}


def print_head() -> None:
    grid = f"4^N axis selections x 2 tendons x {N_FORCES} forces in (0, {FORCE_MAX:g} N], 2 mm voxels"
    print(f"selective sweep: {grid}")
    head = ("mode", "N", "contact", "options", "equilibria", "time (s)", "us/equil.", "voxels", "configs",
            "n_contact", "paper us")  # fmt: skip
    widths = ("13s", ">2s", ">7s", ">8s", ">11s", ">9s", ">10s", ">8s", ">8s", ">9s", ">9s")
    print(" ".join(f"{h:{w}}" for h, w in zip(head, widths, strict=True)) + "   ratio")


def print_row(mode: str, n: int, treatment: str, repeats: int, paper: float, **kw) -> None:
    """Time one sweep of ``Element.uniform(n)`` (``treatment`` "off", "drop" or "solve") and print
    its row: cost per equilibrium beside the paper-style solve's ``paper`` (s per solve)."""
    el = Element.uniform(n)
    q = len(melt_options(el, simultaneous=mode == "simultaneous")[0])
    equilibria = (q + kw.get("samples_per_step", 0) * (kw.get("steps", 1) - 1)) * N_FORCES
    contact = {"self_contact": False} if treatment == "off" else {"contact_limited": treatment}
    seconds, res = timed(el, mode, repeats, **contact, **kw)
    per = seconds / equilibria
    print(
        f"{mode:13s} {n:2d} {treatment:>7s} {q:8d} {equilibria:11d} {seconds:9.2f} {1e6 * per:10.1f} "
        f"{res.figure_of_merit:8d} {res.n_configurations:8d} {res.n_contact:9d} {1e6 * paper:9.0f} "
        f"{paper / per:6.3g}x",
        flush=True,
    )


def main() -> None:
    print(f"compiled kernels: first call (compile or cache load) {warm_up():.2f} s, not counted below")
    print_head()
    rows = [("selective", n, {}) for n in (3, 4, 5, 6)]
    rows += [("simultaneous", 3, {}), ("successive", 3, SUCCESSIVE)]
    for mode, n, kw in rows:
        paper = paper_style(Element.uniform(n))
        for treatment in ("off", "drop"):
            print_row(mode, n, treatment, 3 if n <= 4 else 1, paper, **kw)


if __name__ == "__main__":
    main()
