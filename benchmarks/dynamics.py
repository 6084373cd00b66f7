"""MuJoCo dynamics: simulated seconds per wall-clock second for the paper's element.

Run: ``.venv/bin/python benchmarks/dynamics.py [--duration 5]``. Times ``selaxis.simulate`` (time step
1e-4 s, samples every 5 ms) for the worked example (axes 1,0,3, 4 N upper), a co-contraction, and
the Fig. 6 pen grasp with contact; model export and compilation are included. Then
``selaxis.follow`` (a control step every 1 ms: inverse statics feed-forward plus feedback) along
the worked example's statics path out to 4 N and back, as examples/follow_trajectory.py.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import selaxis as sx


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--duration", type=float, default=5.0, help="simulated seconds per case")
    args = ap.parse_args()
    el = sx.Element.default()
    eq = sx.forward_statics(el, (1, 1, 1), (14.0, 0.0))
    pen = sx.grasp_pen(el, (1, 1, 1), eq.theta)
    cases = [
        ("worked example 1,0,3, 4 N upper", (1, 0, 3), (4.0, 0.0), ()),
        ("co-contraction 3,3,3, 3 N + 2 N", (3, 3, 3), (3.0, 2.0), ()),
        ("Fig. 6 pen grasp 1,1,1, 14 N, contact", (1, 1, 1), (14.0, 0.0), (pen,)),
    ]
    for label, axes, forces, obstacles in cases:
        t0 = time.perf_counter()
        sim = sx.simulate(el, axes, forces, duration=args.duration, ramp=0.3, obstacles=obstacles)
        wall = time.perf_counter() - t0
        print(f"{label:<40} {sim.time[-1] / wall:7.1f} simulated s per wall s ({wall:.2f} s wall)")
    f = np.linspace(0.0, 4.0, 9)[:, None] * [1.0, 0.0]
    path = sx.forward_statics(el, (1, 0, 3), np.concatenate([f, f[::-1][1:]])).theta
    t0 = time.perf_counter()
    tr = sx.follow(el, (1, 0, 3), path, duration=args.duration)
    wall = time.perf_counter() - t0
    label = "follow 1,0,3 out to 4 N and back"
    print(f"{label:<40} {tr.time[-1] / wall:7.1f} simulated s per wall s ({wall:.2f} s wall)")


if __name__ == "__main__":
    main()
