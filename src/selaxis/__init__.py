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
from .animation import animate_force_ramp, animate_sequence
from .geometry import Element, FoldLine, Tendon, as_axes, axes_from_melted
from .kinematics import (
    FrozenShape,
    Poses,
    forward_kinematics,
    joint_twists,
    rotation_matrix,
    springback_fraction,
    twist_exp,
)
from .obstacles import Box, Cylinder, Obstacle, Sphere, wrap_cylinder
from .outlines import body_outlines, lattice_lines
from .planning import Plan, PlanStep, plan
from .plotting import plot_angle_force, plot_configuration, plot_sequence, plot_state
from .sequences import MeltState, MeltStep, run_sequence
from .statics import (
    Equilibrium,
    InverseStatics,
    forward_statics,
    inverse_statics,
    potential_energy,
    stiffness_matrix,
)
from .tendons import coupling_matrix, joint_limits, tendon_lengths
from .workspace import WorkspaceResult, melt_options, plot_workspace, workspace, workspace_figure

__version__ = "0.1.0"

__all__ = [
    "ConvergenceError",
    "Box",
    "Cylinder",
    "Obstacle",
    "Sphere",
    "MeltState",
    "MeltStep",
    "Plan",
    "PlanStep",
    "WorkspaceResult",
    "animate_force_ramp",
    "animate_sequence",
    "body_outlines",
    "lattice_lines",
    "melt_options",
    "plan",
    "plot_angle_force",
    "plot_configuration",
    "plot_sequence",
    "plot_state",
    "plot_workspace",
    "run_sequence",
    "workspace",
    "workspace_figure",
    "wrap_cylinder",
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
    "springback_fraction",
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
