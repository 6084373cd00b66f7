"""Write examples/measurements.csv: synthetic measurements of a strip with known stiffnesses.

The "device" has diagonal +45 28.6, transverse 19.6 and solid 104 N·mm/rad (diagonal -45 is not
melted in any row); its equilibria get normal noise of 0.3 deg and 0.3 mm, rounded to 0.1 as a
protractor and calipers would read them, and some readings are left out.
Run: ``python examples/make_measurements.py > examples/measurements.csv``.
"""

from __future__ import annotations

import numpy as np

import selaxis as sx
from selaxis._parameters import parameter_set

#: diagonal +45, diagonal -45, transverse, solid (N·mm/rad)
DEVICE = (28.6, 27.0, 19.6, 104.0)
NOISE = 0.3  # deg and mm
ROWS = [
    ((3, 0, 0), (2, 0)), ((3, 0, 0), (4, 0)), ((0, 3, 0), (3, 0)), ((0, 0, 3), (0, 3)),
    ((3, 3, 3), (1.5, 0)), ((3, 3, 3), (0, 2.5)), ((1, 0, 0), (3, 0)), ((1, 0, 3), (4, 0)),
    ((1, 0, 3), (2, 0)), ((0, 1, 0), (0, 5)), ((0, 0, 0), (6, 0)), ((0, 0, 0), (0, 10)),
    ((3, 0, 1), (3, 0)), ((1, 1, 1), (4, 0)),
]  # fmt: skip
HEADER = """\
# Measured equilibria of one strip (here: synthetic, generated from stiffnesses 28.6 diagonal +45,
# 19.6 transverse, 104 solid N·mm/rad with 0.3 deg / 0.3 mm noise). One row per measurement:
# axes = axis index per segment separated by spaces (0 solid, 1 diagonal +45, 2 diagonal -45,
# 3 transverse); f1, f2 = tendon tensions (N); measured joint angles (deg) and/or tip position (mm);
# empty cells are readings not taken; sigma_deg / sigma_mm = standard deviation of the readings.
# Lines starting with # are comments. No row melts diagonal -45, so it cannot be calibrated.
axes,f1,f2,theta1_deg,theta2_deg,theta3_deg,tip_x_mm,tip_y_mm,tip_z_mm,sigma_deg,sigma_mm"""


def main() -> None:
    device = parameter_set(sx.Element.default(), geometry=False).apply(np.array(DEVICE))
    rng = np.random.default_rng(2026)
    print(HEADER)
    for k, (axes, forces) in enumerate(ROWS):
        eq = sx.forward_statics(device, axes, forces)
        theta = [f"{v:.1f}" for v in np.degrees(eq.theta) + rng.normal(size=3) * NOISE]
        tip = [f"{v:.1f}" for v in eq.tip_position + rng.normal(size=3) * NOISE]
        if k % 3 == 1:  # tip not measured
            tip = ["", "", ""]
        if k % 4 == 2:  # first angle not measured
            theta[0] = ""
        if k == 8:  # angles not measured
            theta = ["", "", ""]
        cells = [
            " ".join(map(str, axes)),
            f"{forces[0]:g}",
            f"{forces[1]:g}",
            *theta,
            *tip,
            f"{NOISE}",
            f"{NOISE}",
        ]
        print(",".join(cells))


if __name__ == "__main__":
    main()
