"""selaxis: soft robotic elements with selectable bending axes.

A silicone strip with a low-melting-point lattice inside; heaters melt chosen lines of the lattice
into hinges and tendons bend the strip about them. selaxis computes the shape (kinematics, tendon
lengths, coupling matrix, statics both ways), successive melting, workspaces and plans.
Units: mm, N, rad, N·mm/rad. Conventions: ``docs/conventions.md``.
"""

from ._distributed import cluster_client
from ._errors import (
    ClusterError,
    ConvergenceError,
    ElementFileError,
    InputError,
    MissingDependencyError,
    SelaxisError,
    UnreachableError,
)
from .animation import animate_force_ramp, animate_sequence
from .calibration import Calibration, MeasurementFileError, Measurements, calibrate, read_measurements
from .design import Design, DesignResult, Evaluation, Target, Task, design, design_figure
from .dynamics import ForceProfile, Simulation, animate_simulation, grasp_pen, read_profile, simulate
from .geometry import Element, FoldLine, Tendon, as_axes, axes_from_melted
from .gravity import gravity_energy, mass_properties
from .io import element_to_toml
from .kinematics import (
    FrozenShape,
    Poses,
    forward_kinematics,
    joint_twists,
    rotation_matrix,
    springback_fraction,
    twist_exp,
)
from .mjcf import prism_inertia, to_mjcf
from .obstacles import Box, Cylinder, Obstacle, Sphere, wrap_cylinder
from .outlines import body_outlines, lattice_lines
from .planning import Plan, PlanStep, plan
from .plotting import (
    plot_angle_force,
    plot_configuration,
    plot_sequence,
    plot_state,
    plot_workspace,
    workspace_figure,
)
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
from .tracking import Tracking, follow, plot_tracking
from .uncertainty import Uncertainty, plot_angle_force_spread, propagate, propagate_sequence
from .workspace import WorkspaceResult, melt_options, workspace

__version__ = "0.1.0"

__all__ = [
    "Calibration",
    "MeasurementFileError",
    "Measurements",
    "Uncertainty",
    "calibrate",
    "plot_angle_force_spread",
    "propagate",
    "propagate_sequence",
    "read_measurements",
    "ForceProfile",
    "Tracking",
    "animate_simulation",
    "follow",
    "grasp_pen",
    "plot_tracking",
    "Simulation",
    "prism_inertia",
    "read_profile",
    "simulate",
    "to_mjcf",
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
    "ClusterError",
    "MissingDependencyError",
    "Design",
    "DesignResult",
    "Evaluation",
    "Target",
    "Task",
    "design",
    "design_figure",
    "element_to_toml",
    "cluster_client",
    "gravity_energy",
    "mass_properties",
]
