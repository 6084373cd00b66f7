"""selaxis: soft robotic elements with selectable bending axes.

A silicone strip with a low-melting-point lattice inside; heaters melt chosen lines of the lattice
into hinges and tendons bend the strip about them. selaxis computes the shape (kinematics, tendon
lengths, coupling matrix, statics both ways), successive melting, workspaces and plans.
Units: mm, N, rad, N·mm/rad. Conventions: ``docs/conventions.md``.
"""

from typing import TYPE_CHECKING

from ._errors import (
    ClusterError,
    ConvergenceError,
    ElementFileError,
    InputError,
    MissingDependencyError,
    SelaxisError,
    UnreachableError,
)
from ._lazy import lazy_getattr as _lazy_getattr

if TYPE_CHECKING:  # what mypy and editors see; at run time ``__getattr__`` loads these on first use
    from ._distributed import cluster_client
    from .animation import animate_force_ramp, animate_sequence
    from .calibration import Calibration, MeasurementFileError, Measurements, calibrate, read_measurements
    from .design import Design, DesignResult, Evaluation, Target, Task, design_element, design_figure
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
    from .mjcf import to_mjcf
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
    from .uncertainty import (
        Uncertainty,
        angle_force_spread,
        plot_angle_force_spread,
        propagate,
        propagate_sequence,
    )
    from .workspace import WorkspaceResult, melt_options, sweep_workspace

__version__ = "0.1.0"

#: The public names loaded on first use, by the module that defines them (the imports above, for
#: type checkers; tests/test_structure.py checks that the two lists agree). ``import selaxis``
#: thus costs the errors module alone, and ``selaxis forward`` loads the statics, not the figures,
#: the animations, the dynamics, the design search or the cluster code.
_LAZY_MODULES: dict[str, tuple[str, ...]] = {
    "_distributed": ("cluster_client",),
    "animation": ("animate_force_ramp", "animate_sequence"),
    "calibration": ("Calibration", "MeasurementFileError", "Measurements", "calibrate", "read_measurements"),
    "design": ("Design", "DesignResult", "Evaluation", "Target", "Task", "design_element", "design_figure"),
    "dynamics": ("ForceProfile", "Simulation", "animate_simulation", "grasp_pen", "read_profile", "simulate"),
    "geometry": ("Element", "FoldLine", "Tendon", "as_axes", "axes_from_melted"),
    "gravity": ("gravity_energy", "mass_properties"),
    "io": ("element_to_toml",),
    "kinematics": (
        "FrozenShape",
        "Poses",
        "forward_kinematics",
        "joint_twists",
        "rotation_matrix",
        "springback_fraction",
        "twist_exp",
    ),
    "mjcf": ("to_mjcf",),
    "obstacles": ("Box", "Cylinder", "Obstacle", "Sphere", "wrap_cylinder"),
    "outlines": ("body_outlines", "lattice_lines"),
    "planning": ("Plan", "PlanStep", "plan"),
    "plotting": (
        "plot_angle_force",
        "plot_configuration",
        "plot_sequence",
        "plot_state",
        "plot_workspace",
        "workspace_figure",
    ),
    "sequences": ("MeltState", "MeltStep", "run_sequence"),
    "statics": (
        "Equilibrium",
        "InverseStatics",
        "forward_statics",
        "inverse_statics",
        "potential_energy",
        "stiffness_matrix",
    ),
    "tendons": ("coupling_matrix", "joint_limits", "tendon_lengths"),
    "tracking": ("Tracking", "follow", "plot_tracking"),
    "uncertainty": (
        "Uncertainty",
        "angle_force_spread",
        "plot_angle_force_spread",
        "propagate",
        "propagate_sequence",
    ),
    "workspace": ("WorkspaceResult", "melt_options", "sweep_workspace"),
}
_LAZY = {name: f"{__name__}.{module}" for module, names in _LAZY_MODULES.items() for name in names}


def __dir__() -> list[str]:
    import pkgutil  # the public submodules too, loaded or not (an eager package listed them)

    modules = {m.name for m in pkgutil.iter_modules(__path__) if not m.name.startswith("_")}
    return sorted(set(globals()) | set(__all__) | modules)


if not TYPE_CHECKING:  # hidden from mypy, which would otherwise accept any ``selaxis.<typo>``
    __getattr__ = _lazy_getattr(__name__, _LAZY, submodules=True)

#: Sorted; internal helpers stay private to their modules.
__all__ = [
    "Box",
    "Calibration",
    "ClusterError",
    "ConvergenceError",
    "Cylinder",
    "Design",
    "DesignResult",
    "Element",
    "ElementFileError",
    "Equilibrium",
    "Evaluation",
    "FoldLine",
    "ForceProfile",
    "FrozenShape",
    "InputError",
    "InverseStatics",
    "MeasurementFileError",
    "Measurements",
    "MeltState",
    "MeltStep",
    "MissingDependencyError",
    "Obstacle",
    "Plan",
    "PlanStep",
    "Poses",
    "SelaxisError",
    "Simulation",
    "Sphere",
    "Target",
    "Task",
    "Tendon",
    "Tracking",
    "Uncertainty",
    "UnreachableError",
    "WorkspaceResult",
    "angle_force_spread",
    "animate_force_ramp",
    "animate_sequence",
    "animate_simulation",
    "as_axes",
    "axes_from_melted",
    "body_outlines",
    "calibrate",
    "cluster_client",
    "coupling_matrix",
    "design_element",
    "design_figure",
    "element_to_toml",
    "follow",
    "forward_kinematics",
    "forward_statics",
    "grasp_pen",
    "gravity_energy",
    "inverse_statics",
    "joint_limits",
    "joint_twists",
    "lattice_lines",
    "mass_properties",
    "melt_options",
    "plan",
    "plot_angle_force",
    "plot_angle_force_spread",
    "plot_configuration",
    "plot_sequence",
    "plot_state",
    "plot_tracking",
    "plot_workspace",
    "potential_energy",
    "propagate",
    "propagate_sequence",
    "read_measurements",
    "read_profile",
    "rotation_matrix",
    "run_sequence",
    "simulate",
    "springback_fraction",
    "stiffness_matrix",
    "sweep_workspace",
    "tendon_lengths",
    "to_mjcf",
    "twist_exp",
    "workspace_figure",
    "wrap_cylinder",
]
