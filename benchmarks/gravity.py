"""Time of the self-weight's coupled solve: NumPy's batched loop against the compiled one.

With gravity the joints couple, and forward statics minimises the full energy over all joints of
a case together (``selaxis.gravity.solve_coupled``). It runs on NumPy over the batch, or case by
case in one compiled call (``selaxis._coupled_jit``) where the row solver would run compiled
(``backend="compiled"``, the sweeps, large "auto" batches). Each line times the same work both
ways in this process and prints the ratio (the machine's noise changes both alike):

* **forward**: ``forward_statics(..., gravity=(0, 0, -9.81), self_contact=False)`` on random axes
  and forces up to 6 N of the default element, batched (2,000 cases) and one case per call
  (200 calls);
* **plan**: ``plan(el, (30, -20, 25), gravity=...)``, one step and two (the planner's sweep and
  force refinement: many small batches), with ``SELAXIS_BACKEND=numpy`` (every solve and check
  on NumPy) against the default (before round 16 the default ran the coupled solve alone on
  NumPy, the rest compiled: a 2-step plan then took about 21 s);
* **workspace**: the selective sweep of the default element with gravity (10 force levels).

The compiled pieces are loaded (or compiled, once) before the table. The two backends agree to
the solve's tolerance, not bit for bit (tests/test_gravity.py); each line prints the largest
difference of the angles, or of the plans' tip errors. Run with ``python benchmarks/gravity.py``
(about 40 s; ``--quick`` leaves out the two-step plan on NumPy, some 28 s alone). Each column
sets its backend itself; a ``SELAXIS_BACKEND`` of the shell is set aside (and said so).
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable
from typing import Any

import numpy as np

import selaxis as sx
from selaxis.workspace import sweep_workspace

G = (0.0, 0.0, -9.81)


def timed(fn: Callable[[], Any], repeats: int = 1) -> tuple[float, Any]:
    """Best wall time of ``repeats`` calls, and the last result."""
    best, out = float("inf"), None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def on_numpy(fn: Callable[[], Any]) -> Callable[[], Any]:
    """``fn`` with ``SELAXIS_BACKEND=numpy`` (what the sweeps read)."""

    def run() -> Any:
        os.environ["SELAXIS_BACKEND"] = "numpy"  # (main set a shell's value aside)
        try:
            return fn()
        finally:
            os.environ.pop("SELAXIS_BACKEND")

    return run


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="leave out the two-step plan on NumPy")
    args = ap.parse_args()
    shell = os.environ.pop("SELAXIS_BACKEND", None)
    if shell:
        print(f"SELAXIS_BACKEND={shell} set aside: each column sets its own backend")
    el = sx.Element.default()
    rng = np.random.default_rng(0)
    n = el.n_segments
    cases = 2000
    axes = np.stack([rng.integers(0, el.n_candidates[i] + 1, cases) for i in range(n)], -1)
    forces = rng.uniform(0.0, 6.0, (cases, el.n_tendons))
    kw: dict[str, Any] = dict(gravity=G, strict=False, self_contact=False)

    t = time.perf_counter()
    sx.forward_statics(el, axes[:200], forces[:200], backend="compiled", **kw)  # the parallel batch
    sx.forward_statics(el, axes[0], forces[0], backend="compiled", **kw)
    sx.plan(el, (30.0, -20.0, 25.0), gravity=G)
    warm = time.perf_counter() - t
    print(f"compiled pieces: first calls (compile or cache load) {warm:.2f} s, not counted")

    rows: list[tuple[str, float, float, str]] = []

    def batch(backend: str) -> Callable[[], Any]:
        return lambda: sx.forward_statics(el, axes, forces, backend=backend, **kw)

    (t_np, a), (t_c, b) = timed(batch("numpy"), 3), timed(batch("compiled"), 3)
    diff = np.abs(a.theta - b.theta).max()
    note = f"{cases} cases, angles within {diff:.1e} rad"
    rows.append(("forward batched, per case", t_np / cases, t_c / cases, note))

    calls = 200

    def singles(backend: str) -> Callable[[], Any]:
        return lambda: [
            sx.forward_statics(el, a, f, backend=backend, **kw)
            for a, f in zip(axes[:calls], forces[:calls], strict=True)
        ]

    (t_np, a), (t_c, b) = timed(singles("numpy"), 2), timed(singles("compiled"), 2)
    diff = max(np.abs(x.theta - y.theta).max() for x, y in zip(a, b, strict=True))
    note = f"{calls} calls, angles within {diff:.1e} rad"
    rows.append(("forward single, per call", t_np / calls, t_c / calls, note))

    for steps in (1, 2):

        def planned(steps: int = steps) -> Any:
            return sx.plan(el, (30.0, -20.0, 25.0), steps=steps, gravity=G)

        if steps == 2 and args.quick:
            continue
        (t_np, a), (t_c, b) = timed(on_numpy(planned)), timed(planned)
        note = f"tip error {a.error_mm:.3f} / {b.error_mm:.3f} mm, {b.n_evaluated} equilibria"
        rows.append((f"plan, {steps} step{'s' * (steps > 1)}", t_np, t_c, note))

    def swept() -> Any:
        return sweep_workspace(el, "selective", n_forces=10, gravity=G)

    (t_np, a), (t_c, b) = timed(on_numpy(swept)), timed(swept)
    rows.append(
        ("workspace selective, 10 forces", t_np, t_c, f"{a.figure_of_merit} / {b.figure_of_merit} voxels")
    )

    print(f"{'':34s} {'numpy':>12s} {'compiled':>12s} {'ratio':>7s}")
    for label, s_np, s_c, note in rows:
        unit, scale = ("us", 1e6) if s_np < 0.1 else ("s", 1.0)
        print(
            f"{label:34s} {s_np * scale:9.2f} {unit:2s} {s_c * scale:9.2f} {unit:2s} "
            f"{s_np / s_c:6.1f}x  {note}"
        )


if __name__ == "__main__":
    main()
