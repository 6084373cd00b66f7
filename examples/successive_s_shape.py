"""Successive melting (the paper's Fig. 7): an S-shape that no single melt step reaches.

Run: ``python examples/successive_s_shape.py``.
"""

import numpy as np

import selaxis

el = selaxis.Element.default()
# Melt segment 1 across, pull the upper tendon, cool, release; then segment 3 with the lower one.
state = selaxis.MeltState(el).step((3, 0, 0), (4.0, 0.0)).step((0, 0, 3), (0.0, 4.0))
print("frozen shape (deg)", np.round(np.degrees(state.bend), 3), "tip (mm)", np.round(state.tip_position, 3))
# The same steps when the silicone remembers its flat cast: each cooled joint gives back
# k_melt / k_solid (19 % for a transverse line) of its bend on release.
cast = selaxis.MeltState(el, memory="cast").step((3, 0, 0), (4.0, 0.0)).step((0, 0, 3), (0.0, 4.0))
print("cast memory (deg) ", np.round(np.degrees(cast.bend), 3), "tip (mm)", np.round(cast.tip_position, 3))

# With the same joints melted, equal tensions hold the S-shape (both joints bistable past their
# buckling tension), but applied to the flat strip they buckle both joints the same way.
sol = selaxis.inverse_statics(el, (3, 0, 3), state.bend)
print(f"held by forces {np.round(sol.forces_nonneg, 3).tolist()} N: {bool(sol.reachable)}")
print("one loading from the flat strip reaches it:", bool(sol.from_reference))

# Which plan reaches the S-shape's tip (under the last step's load)?
plan = selaxis.plan(el, state.steps[-1].poses.tip_position, steps=2)
for i, step in enumerate(plan.steps, 1):
    print(f"plan step {i}: axes {step.axes.tolist()}, forces {np.round(step.forces, 3).tolist()} N")
print(f"plan tip error {plan.error_mm:.3f} mm, reachable {plan.reachable}")
