"""Figures: the bent element in 3D, angle-force curves and the workspace (matplotlib, imported lazily).

Animations of the same scenes are in :mod:`selaxis.animation`. The figures are the last layer: they
import the core (geometry, kinematics, statics, sequences, workspace), which never imports them.

Conventions (``docs/conventions.md``): mm, N, rad inside, viewing angles included (figures label
degrees); a positive joint angle bends the distal part toward +z, so the upper face (tendon 1)
becomes concave. What a configuration figure shows:

* each rigid body as a solid plate cut along its fold lines (:func:`selaxis.outlines.body_outlines`):
  upper face blue, lower face orange, the strip's thickness as side walls, and on the convex side
  of every bent joint the face wrapped around the fold as a short arc;
* the lattice lines of every segment at the mid-plane, the melted ones red (the paper's Fig. 5 marks
  the activated heaters so), the others grey; a line that is not its segment's fold line crosses
  the fold and is drawn in two pieces, one on each body;
* every tendon through its fixation points: across a joint where its face is concave it is the
  straight chord, where its face is convex it follows the face's geodesic over the fold, a helix
  of radius |z| (the default ``convex="wrap"``; on a transverse fold the paper's arc, eqs. 6-7); a
  pulled tendon is drawn thick with its force. A piece of tendon that the strip hides from the
  viewer (on the face turned away, or behind another body) is drawn dotted and faded
  (docs/figures.md, "Hidden tendons").

The lattice lines and labels are drawn over the plates (an X-ray view), so a melted line inside the
strip is still seen.

One convention for the Axes: every ``plot_*`` function takes it as the keyword-only argument
``ax=None`` (``axs=None`` for :func:`plot_sequence`, one per panel), draws a new figure if it is
None, and returns the Axes it drew on.

Modules: :mod:`._draw` (scene to artists, visibility), :mod:`._configuration` (configurations and
melt sequences), :mod:`._curves` (angle-force), :mod:`._workspace` (workspace density and hulls).
"""

from ._configuration import plot_configuration, plot_sequence, plot_state
from ._curves import AngleForceCurve, angle_force_curve, plot_angle_force
from ._draw import DEFAULT_VIEW, LATTICE, MELTED, TENDON_COLORS
from ._workspace import plot_workspace, workspace_figure

__all__ = [
    "AngleForceCurve",
    "DEFAULT_VIEW",
    "LATTICE",
    "MELTED",
    "TENDON_COLORS",
    "angle_force_curve",
    "plot_angle_force",
    "plot_configuration",
    "plot_sequence",
    "plot_state",
    "plot_workspace",
    "workspace_figure",
]
