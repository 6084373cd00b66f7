"""Speed of calibration and uncertainty propagation (CPU seconds, median of a few runs).

* a 60-measurement, 4-parameter fit (synthetic measurements of the default element, 0.5 deg noise;
  7 of the 60 shapes are contact-limited under the self-contact default), on the sweeps' backend
  (what ``calibrate`` uses: compiled wherever Numba is installed, ``workspace._sweep_backend``) and,
  in the same process, on NumPy alone (``SELAXIS_BACKEND=numpy``: what a 60-case batch ran on
  before the fit followed the sweeps' rule), with their ratio and the largest difference of the
  fitted values in units of their std;
* Monte Carlo with 2,000 samples on the paper example (one case), including the linearised estimate;
* the same for a 2-step melt sequence.
"""

from __future__ import annotations

import argparse
import math
import os
import time
from unittest.mock import patch

import numpy as np

import selaxis as sx
from selaxis import _geometry_cache
from selaxis._parameters import parameter_set


def _timed(fn, repeats):
    times = []
    for _ in range(repeats):
        _geometry_cache.clear_all()  # every run starts cold: no element table cached
        t = time.process_time()
        out = fn()
        times.append(time.process_time() - t)
    return float(np.median(times)), out


def _on_numpy(fn):
    """``fn()`` with ``SELAXIS_BACKEND=numpy`` (every piece of the statics on NumPy)."""
    with patch.dict(os.environ, {"SELAXIS_BACKEND": "numpy"}):
        return fn()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    el = sx.Element.default()
    rng = np.random.default_rng(0)
    device = parameter_set(el, geometry=False).apply(np.array([25.0, 29.0, 20.0, 100.0]))
    axes = rng.integers(0, 4, size=(60, 3))
    forces = np.zeros((60, 2))
    forces[np.arange(60), rng.integers(0, 2, 60)] = rng.uniform(0.5, 6.0, 60)
    theta = sx.forward_statics(device, axes, forces).theta + rng.normal(size=(60, 3)) * math.radians(0.5)
    meas = sx.Measurements.from_arrays(el, axes, forces, theta=theta, sigma_theta=math.radians(0.5))
    t_fit, cal = _timed(lambda: sx.calibrate(el, meas), args.repeats)
    t_np, cal_np = _on_numpy(lambda: _timed(lambda: sx.calibrate(el, meas), args.repeats))
    t_mc, u = _timed(lambda: sx.propagate(el, (1, 0, 3), (4.0, 0.0), samples=2000), args.repeats)
    steps = [((3, 0, 0), (4.0, 0.0)), ((0, 0, 3), (0.0, 4.0))]
    t_seq, _ = _timed(lambda: sx.propagate_sequence(el, steps, samples=2000), args.repeats)
    shift = max(abs(cal.parameters[n] - cal_np.parameters[n]) / cal.std[n] for n in cal.names)
    print(f"{'fit, 60 measurements, 4 parameters':<44}{t_fit:8.3f} s  (converged {cal.converged})")
    print(
        f"{'  the same fit on NumPy alone':<44}{t_np:8.3f} s  ({t_np / t_fit:.1f}x the sweeps' backend; "
        f"fitted values {shift:.1e} std apart)"
    )
    std3 = math.degrees(u.theta_std[2])
    print(f"{'propagate, 2000 samples, one case':<44}{t_mc:8.3f} s  (theta3 std {std3:.2f} deg)")
    print(f"{'propagate_sequence, 2000 samples, 2 steps':<44}{t_seq:8.3f} s")


if __name__ == "__main__":
    main()
