"""selaxis: soft robotic elements with selectable bending axes.

A silicone strip with a low-melting-point lattice inside; heaters melt chosen lines of the lattice
into hinges and tendons bend the strip about them. selaxis computes the shape (kinematics, tendon
lengths, coupling matrix, statics both ways), successive melting, workspaces and plans.
Units: mm, N, rad, N·mm/rad. Conventions: ``docs/conventions.md``.
"""

from ._errors import (
    ConvergenceError,
    ElementFileError,
    InputError,
    SelaxisError,
    UnreachableError,
)
from .geometry import Element, FoldLine, Tendon, as_axes, axes_from_melted
from .kinematics import FrozenShape, Poses, forward_kinematics, joint_twists, rotation_matrix, twist_exp
from .statics import (
    Equilibrium,
    InverseStatics,
    forward_statics,
    inverse_statics,
    potential_energy,
    stiffness_matrix,
)
from .tendons import coupling_matrix, joint_limits, tendon_lengths

__version__ = "0.1.0"

__all__ = [
    "ConvergenceError",
    "Element",
    "ElementFileError",
    "Equilibrium",
    "FoldLine",
    "FrozenShape",
    "InputError",
    "InverseStatics",
    "Poses",
    "SelaxisError",
    "Tendon",
    "UnreachableError",
    "as_axes",
    "axes_from_melted",
    "coupling_matrix",
    "forward_kinematics",
    "forward_statics",
    "inverse_statics",
    "joint_limits",
    "joint_twists",
    "potential_energy",
    "rotation_matrix",
    "stiffness_matrix",
    "tendon_lengths",
    "twist_exp",
]
