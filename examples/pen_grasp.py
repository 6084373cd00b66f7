"""The paper's Fig. 6 simulated in MuJoCo: parallel diagonals, 14 N on the upper tendon, a pen
across the strip. The strip closes onto the pen, stops on it and presses with a contact force.

Run: ``python examples/pen_grasp.py [figure.png] [element.xml]``.
"""

import sys

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402

import selaxis  # noqa: E402
from selaxis.dynamics import plot_grasp  # noqa: E402

el = selaxis.Element.default()
axes, forces = (1, 1, 1), (14.0, 0.0)
fig, sim, pen = plot_grasp(el, axes, forces)
eq = selaxis.forward_statics(el, axes, forces)
print(f"statics without the pen: theta {np.round(np.degrees(eq.theta), 2)} deg")
print(f"simulated with a {2 * pen.radius:.2f} mm pen: theta {np.round(np.degrees(sim.theta[-1]), 2)} deg")
print(f"contact force on the pen {sim.contact_force[-1, 0]:.3f} N")
print(f"settled {sim.settled} at {sim.settle_time:.3f} s")
if len(sys.argv) > 1:
    fig.savefig(sys.argv[1], dpi=110, bbox_inches="tight")
    print(f"wrote {sys.argv[1]}")
if len(sys.argv) > 2:
    with open(sys.argv[2], "w") as fh:
        fh.write(selaxis.to_mjcf(el, axes, obstacles=[pen]))
    print(f"wrote {sys.argv[2]}")
