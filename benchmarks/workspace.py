"""Time of the selective workspace sweep and how it grows with the number of segments.

Grid: every axis selection (4^N) x 2 tendons x 20 force levels in (0, 20 N], 2 mm voxels; the
successive and simultaneous sweeps of the default element for comparison. Run with
``python benchmarks/workspace.py``; prints a table (about a minute).
"""

from __future__ import annotations

import time

from selaxis import Element
from selaxis.workspace import melt_options, workspace

N_FORCES = 20
FORCE_MAX = 20.0


def timed(element: Element, mode: str, repeats: int, **kw):
    best, res = float("inf"), None
    for _ in range(repeats):
        t = time.perf_counter()
        res = workspace(element, mode, force_max=FORCE_MAX, n_forces=N_FORCES, **kw)
        best = min(best, time.perf_counter() - t)
    return best, res


def main() -> None:
    grid = f"4^N axis selections x 2 tendons x {N_FORCES} forces in (0, {FORCE_MAX:g} N], 2 mm voxels"
    print(f"selective sweep: {grid}")
    head = ("mode", "N", "options", "equilibria", "time (s)", "us/equil.", "voxels")
    print("{:13s} {:>2s} {:>8s} {:>11s} {:>9s} {:>10s} {:>8s}".format(*head))
    rows = [("selective", n, {}) for n in (3, 4, 5, 6)]
    rows += [("simultaneous", 3, {}), ("successive", 3, {"steps": 2, "samples_per_step": 4000})]
    for mode, n, kw in rows:
        el = Element.uniform(n)
        q = len(melt_options(el, simultaneous=mode == "simultaneous")[0])
        equilibria = (q + kw.get("samples_per_step", 0) * (kw.get("steps", 1) - 1)) * N_FORCES
        seconds, res = timed(el, mode, 3 if n <= 4 else 1, **kw)
        print(
            f"{mode:13s} {n:2d} {q:8d} {equilibria:11d} {seconds:9.2f} {1e6 * seconds / equilibria:10.1f} "
            f"{res.figure_of_merit:8d}"
        )


if __name__ == "__main__":
    main()
