"""The paper's worked example: 4 N on the upper tendon with axes (1, 0, 3), and back again.

Run: ``python examples/paper_example.py [out.png]``.
"""

import sys

import numpy as np

import selaxis

el = selaxis.Element.default()
axes, forces = (1, 0, 3), (4.0, 0.0)

eq = selaxis.forward_statics(el, axes, forces)
print(
    "theta (deg)",
    np.round(eq.theta_deg, 3),
    "stable",
    bool(eq.stable),
    "tip (mm)",
    np.round(eq.tip_position, 3),
)

# Feed the angles back: the inverse must return about 4 N on the upper tendon and 0 N on the lower.
sol = selaxis.inverse_statics(el, axes, eq.theta)
print(
    "forces (N)",
    np.round(sol.forces_nonneg, 6),
    "residual",
    f"{float(sol.residual):.1e}",
    "reachable",
    bool(sol.reachable),
)

# The picture: bodies cut along the fold lines, melted lines red, the pulled tendon labelled.
ax = selaxis.plot_configuration(el, axes, eq.theta, forces=forces)
out = sys.argv[1] if len(sys.argv) > 1 else "paper_example.png"
ax.figure.savefig(out, dpi=120, bbox_inches="tight")
print("wrote", out)
