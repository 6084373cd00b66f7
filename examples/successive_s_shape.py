"""Successive melting (the paper's Fig. 7): an S-shape that no single melt step reaches.

Run: ``python examples/successive_s_shape.py``.
"""

import numpy as np

import selaxis

el = selaxis.Element.default()
state = selaxis.MeltState(el)
state = state.step((3, 0, 0), (4.0, 0.0))  # melt segment 1 across, pull the upper tendon, cool
state = state.step((0, 0, 3), (0.0, 4.0))  # melt segment 3 across, pull the lower tendon, cool
print("frozen shape (deg)", np.round(np.degrees(state.bend), 3), "tip (mm)", np.round(state.tip_position, 3))

# From the flat strip, with the same joints melted, no non-negative tendon forces hold that shape.
sol = selaxis.inverse_statics(el, (3, 0, 3), state.bend)
print("one step reaches it:", bool(sol.reachable), f"(residual {float(sol.residual):.2f} N·mm)")

# Which single step comes closest, and which plan reaches the S-shape's tip?
plan = selaxis.plan(el, state.tip_position, steps=2)
for i, step in enumerate(plan.steps, 1):
    print(f"plan step {i}: axes {step.axes.tolist()}, forces {np.round(step.forces, 3).tolist()} N")
print(f"plan tip error {plan.error_mm:.3f} mm, reachable {plan.reachable}")
