"""Trajectory following in MuJoCo: the paper's worked element (axes 1,0,3) driven out along the
upper tendon's statics curve and back, with inverse statics as feed-forward, with and without
feedback on the measured angles.

Run: ``python examples/follow_trajectory.py [figure.png]``.
"""

import sys

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402

import selaxis  # noqa: E402

el = selaxis.Element.default()
axes = (1, 0, 3)
# Desired path: the statics shapes for 0 -> 4 N -> 0 on the upper tendon (one tendon reaches it).
f = np.linspace(0.0, 4.0, 9)[:, None] * [1.0, 0.0]
path = selaxis.forward_statics(el, axes, np.concatenate([f, f[::-1][1:]])).theta

ff = selaxis.follow(el, axes, path, duration=1.0, feedback=False)
fb = selaxis.follow(el, axes, path, duration=1.0)
print(
    f"feed-forward only: rms error {np.degrees(ff.rms_error):.2f} deg, max {np.degrees(ff.max_error):.2f} deg"
)
print(
    f"with feedback:     rms error {np.degrees(fb.rms_error):.2f} deg, max {np.degrees(fb.max_error):.2f} deg"
)
print(f"feedback reduces the rms error {ff.rms_error / fb.rms_error:.1f}x")
if len(sys.argv) > 1:
    fig = selaxis.plot_tracking(fb)
    fig.savefig(sys.argv[1], dpi=110, bbox_inches="tight")
    print(f"wrote {sys.argv[1]}")
