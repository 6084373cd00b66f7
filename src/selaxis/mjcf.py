"""Export an element (any axis selection, any melt state) as a MuJoCo model (MJCF).

selaxis stays the exact statics and design tool; MuJoCo (the ``mujoco`` package) adds inertia,
damping, gravity and contact. What maps to what (details and limits in ``docs/mujoco.md``):

* each rigid body of the strip (:func:`selaxis.body_outlines`, cut along the fold lines) is a MuJoCo
  body with a convex prism mesh of the element's ``thickness`` and an explicit inertial computed
  here from the outline, the thickness and the density (kg/m^3);
* every body frame equals the base frame S in the flat reference, so the MuJoCo body of piece i sits
  at ``Phi_i`` in its parent (the frozen bend of a :class:`MeltState` joint, baked into the
  placement) and its geoms and sites keep their reference coordinates;
* joint i is a hinge ``joint{i}`` through the joint centre ``q_i`` about the selected fold line (a
  solid segment: its transverse line with ``solid_stiffness``), expressed in the child frame as
  ``F_i^T u_i`` so that ``qpos == theta`` of selaxis with the same sign (positive bends the distal
  part toward +z); stiffness k_i, ``springref`` the spring's rest angle (0, or ``-bend`` for a
  re-melted joint of a ``memory="cast"`` state), damping ``k_i * damping`` (a relaxation time);
* tendon j is a spatial tendon ``tendon{j}`` through its fixation sites; across each fold line it
  meets a wrapping cylinder of radius |z_j| on the fold line with a side site on its distal side,
  so MuJoCo takes the straight chord on the concave side and the geodesic wrap on the convex side,
  ``L = sqrt((p_A + p_B + |z| |theta|)^2 + q^2)``;
* one motor ``tendon{j}`` per tendon with ``gear = -1``: ``ctrl`` is the tension in N (positive pulls);
* obstacles (:class:`Cylinder`, :class:`Sphere`, :class:`Box`) become static world geoms.

Units inside the MJCF are SI: metres, kilograms, seconds, newtons, N·m/rad (selaxis uses mm and
N·mm/rad: lengths are divided by 1000, stiffness by 1000).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any
from xml.sax.saxutils import quoteattr

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._arrays import EPS, as_float_array, boolean, positive_number
from ._errors import InputError
from .geometry import Element, _check_element
from .kinematics import FrozenShape
from .obstacles import Box, Cylinder, Obstacle, Sphere
from .outlines import _single_axes, body_outlines
from .sequences import MeltState
from .tendons import joint_limits

__all__ = ["DEFAULT_DAMPING_TIME", "MJCF_CONVEX", "to_mjcf"]

#: mm -> m.
M_PER_MM = 1e-3
#: Default density of the strip, kg/m^3 (silicone rubber), used when the element has none.
#: Default relaxation time of the hinge damping, s: damping c_i = k_i * tau.
DEFAULT_DAMPING_TIME = 0.02
#: Default time step, s: the lightest piece of the paper's element oscillates at about 300 Hz.
DEFAULT_TIMESTEP = 1e-4
#: Convex-side span models MuJoCo can represent (the wrap is geometry; the chord needs no wrap).
MJCF_CONVEX = ("wrap", "chord", "arc")
#: Time constant of contact and limit constraints, s (MuJoCo's solref), 20 time steps.
_SOLREF_TIME = 0.002
#: Upper end of the motors' control range, N.
_FORCE_MAX = 1000.0


def _prism_inertia(
    polygon: ArrayLike, thickness: float, density: float
) -> tuple[float, NDArray[np.float64], NDArray[np.float64]]:
    """Mass, centre of mass and inertia of a convex polygon extruded to ``thickness`` about z = 0.

    With the polygon integrals (shoelace sums over the counter-clockwise vertices)
    ``A = 1/2 sum c_k``, ``c_k = x_k y_{k+1} - x_{k+1} y_k``,
    ``Ixx_A = 1/12 sum (y_k^2 + y_k y_{k+1} + y_{k+1}^2) c_k`` and so on, the prism has
    ``m = rho A t`` and, about its centre of mass,

    .. math:: I_{xx} = \\rho t \\int (y - \\bar y)^2 dA + m t^2 / 12, \\quad
              I_{zz} = \\rho t \\int (x - \\bar x)^2 + (y - \\bar y)^2 dA, \\quad
              I_{xy} = -\\rho t \\int (x - \\bar x)(y - \\bar y) dA.

    Parameters
    ----------
    polygon : array_like, shape (k, 2)
        Vertices, mm, counter-clockwise (as :func:`selaxis.body_outlines` gives them).
    thickness : float
        mm.
    density : float
        kg/m^3.

    Returns
    -------
    mass : float
        kg.
    centre : ndarray, shape (3,)
        m, in the polygon's frame.
    inertia : ndarray, shape (3, 3)
        kg m^2 about the centre of mass, axes of the polygon's frame.
    """
    p = as_float_array(polygon, "polygon", 2, "mm") * M_PER_MM
    t = positive_number("thickness", thickness, "mm") * M_PER_MM
    rho = positive_number("density", density, "kg/m^3")
    x, y = p[:, 0], p[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    c = x * yn - xn * y
    area = 0.5 * c.sum()
    if len(p) < 3 or area <= 0:
        raise InputError(f"polygon must be counter-clockwise with positive area, got area {area:g} m^2")
    cx = ((x + xn) * c).sum() / (6 * area)
    cy = ((y + yn) * c).sum() / (6 * area)
    ixx = ((y * y + y * yn + yn * yn) * c).sum() / 12 - area * cy * cy  # int (y - cy)^2 dA
    iyy = ((x * x + x * xn + xn * xn) * c).sum() / 12 - area * cx * cx
    ixy = ((x * yn + 2 * x * y + 2 * xn * yn + xn * y) * c).sum() / 24 - area * cx * cy
    mass = rho * area * t
    slab = mass * t * t / 12
    inertia = np.array(
        [
            [rho * t * ixx + slab, -rho * t * ixy, 0.0],
            [-rho * t * ixy, rho * t * iyy + slab, 0.0],
            [0.0, 0.0, rho * t * (ixx + iyy)],
        ]
    )
    return float(mass), np.array([cx, cy, 0.0]), inertia


# ----------------------------------------------------------------------------- the layout
@dataclass(frozen=True)
class _Layout:
    """Everything the MJCF says, in SI units, before it is written as XML (internal)."""

    element: Element
    axes: NDArray[np.int64]
    frozen: FrozenShape
    outlines: tuple[NDArray[np.float64], ...]
    relative: NDArray[np.float64]  # (N, 3, 3): frozen rotation F_i of body i in body i-1
    hinge_axes: NDArray[np.float64]  # (N, 3): u_i in body i-1's frame (fold line of the selection)
    stiffness: NDArray[np.float64]  # (N,), N m/rad
    lower: NDArray[np.float64]  # (N,), rad
    upper: NDArray[np.float64]
    #: (N,) rad: where each hinge's spring is relaxed, ``MeltState.rest`` (the cast memory pulls a
    #: re-melted joint toward flat, ``-bend``); zero otherwise.
    springref: NDArray[np.float64]


def _check_state(element: Element, state: MeltState | None) -> FrozenShape:
    if state is None:
        return FrozenShape.flat(element)
    if not isinstance(state, MeltState):
        raise InputError(f"state must be a MeltState or None, got {type(state).__name__}")
    if state.element != element:
        raise InputError("state must belong to the same element as the one exported")
    assert state.frozen is not None
    if state.frozen.batch_shape != ():
        raise InputError(
            f"state must be one melt state, got a batch of shape {state.frozen.batch_shape}; "
            "MuJoCo models one configuration"
        )
    return state.frozen


def _check_convex(element: Element, axes: NDArray[np.int64], convex: str) -> str:
    if convex not in MJCF_CONVEX:
        raise InputError(f"convex must be one of {', '.join(MJCF_CONVEX)}, got {convex!r}")
    if convex == "arc":
        # The paper's arc is a geometric path only where it equals the wrap: fixation points
        # straight across the fold line (q = 0, p_A + p_B = flat span), e.g. transverse lines.
        u = element.axis_table[np.arange(element.n_segments), axes]
        pts = element.fixation_points
        along = np.abs(((pts[:, 1:] - pts[:, :-1]) * u).sum(-1))  # (m, N)
        if np.any(along > 1e3 * EPS * (1.0 + element.length)):
            j, i = np.argwhere(along > 1e3 * EPS * (1.0 + element.length))[0]
            raise InputError(
                f"convex='arc' cannot be modelled in MuJoCo across the fold line of segment {i + 1} "
                f"(tendon {j + 1} crosses it obliquely, where the arc is not a path); use convex='wrap'"
            )
    return convex


def _layout(element: Element, axes: ArrayLike, state: MeltState | None, convex: str) -> _Layout:
    _check_element(element)
    ax = _single_axes(element, axes)
    frozen = _check_state(element, state)
    _check_convex(element, ax, convex)
    n = element.n_segments
    lower, upper = joint_limits(element, ax, frozen=frozen)
    k = element.stiffness_table[np.arange(n), ax] * M_PER_MM
    u = element.axis_table[np.arange(n), ax]
    rest = None if state is None else state.rest(ax)
    return _Layout(
        element,
        ax,
        frozen,
        body_outlines(element, _piece_axes(element, ax, state)),
        np.asarray(frozen.rotations),
        u,
        k,
        lower,
        upper,
        np.zeros(n) if rest is None else np.asarray(rest, dtype=np.float64).reshape(n),
    )


def _piece_axes(element: Element, axes: NDArray[np.int64], state: MeltState | None) -> NDArray[np.int64]:
    """Fold line each piece is cut along: the axis melted now, else the last one melted there in
    the state's steps, else the transverse line (the drawing convention of selaxis.plotting)."""
    from .outlines import _cut_axes

    if state is None:
        return axes
    return np.where(axes != 0, axes, _cut_axes(state, len(state.steps) - 1))


# ----------------------------------------------------------------------------- XML writing
def _vec(v: ArrayLike) -> str:
    return " ".join(f"{float(x):.17g}" for x in np.atleast_1d(np.asarray(v, dtype=float)))


def _quat(R: NDArray[np.float64]) -> str:
    """MuJoCo quaternion (w, x, y, z) of a rotation matrix."""
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(R).as_quat()
    return _vec([w, x, y, z])


def _fold_frame(u: NDArray[np.float64]) -> NDArray[np.float64]:
    """A rotation whose z axis is ``u`` (MuJoCo cylinders run along their local z)."""
    e1 = np.cross(u, [0.0, 0.0, 1.0])
    e1 /= np.linalg.norm(e1)
    return np.column_stack([e1, np.cross(u, e1), u])


def _polygon_distance(a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
    """Distance between two disjoint convex polygons (k, 2): the least vertex-to-edge distance."""

    def one_way(p: NDArray[np.float64], poly: NDArray[np.float64]) -> float:
        best = np.inf
        for s, e in zip(poly, np.roll(poly, -1, axis=0), strict=True):
            d = e - s
            t = np.clip(((p - s) @ d) / (d @ d), 0.0, 1.0)
            best = min(best, float(np.min(np.linalg.norm(p - (s + t[:, None] * d), axis=1))))
        return best

    return min(one_way(a, b), one_way(b, a))


def _body_xml(lay: _Layout, b: int, density: float, damping: float) -> tuple[str, str]:
    """Opening tag and contents of body ``b`` (its mesh geom, inertial, joint and sites)."""
    el = lay.element
    t = el.thickness
    mass, com, inertia = _prism_inertia(lay.outlines[b], t, density)
    lines = []
    if b == 0:
        open_tag = '<body name="body0">'
    else:
        i = b - 1
        F = lay.relative[i]
        q = el.joint_points[i]
        # Phi_i = [F_i, (I - F_i) q_i]: the frozen bend about the joint centre, in mm -> m.
        pos = (q - F @ q) * M_PER_MM
        open_tag = f'<body name="body{b}" pos="{_vec(pos)}" quat="{_quat(F)}">'
        # The hinge about u_i in body i-1 equals the hinge about F_i^T u_i in body i (Phi_i fixes q_i).
        axis = F.T @ lay.hinge_axes[i]
        k = lay.stiffness[i]
        lines.append(
            f'<joint name="joint{b}" type="hinge" pos="{_vec(q * M_PER_MM)}" axis="{_vec(axis)}" '
            f'stiffness="{k:.17g}" springref="{lay.springref[i]:.17g}" damping="{k * damping:.17g}" '
            f'limited="true" '
            f'range="{lay.lower[i]:.17g} {lay.upper[i]:.17g}"/>'
        )
    full = [inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2]]
    lines.append(f'<inertial pos="{_vec(com)}" mass="{mass:.17g}" fullinertia="{_vec(full)}"/>')
    lines.append(f'<geom name="piece{b}" type="mesh" mesh="piece{b}" class="strip"/>')
    pts = el.fixation_points
    for j in range(el.n_tendons):
        lines.append(f'<site name="t{j + 1}_fix{b}" pos="{_vec(pts[j, b] * M_PER_MM)}" class="fixation"/>')
    if b < el.n_segments:
        lines.extend(_wrap_xml(lay, b))
    if b == el.n_segments:
        lines.append(f'<site name="tip" pos="{_vec([el.length * M_PER_MM, 0, 0])}" class="fixation"/>')
    return open_tag, "\n".join(lines)


def _wrap_xml(lay: _Layout, i: int) -> list[str]:
    """Wrapping cylinders and side sites of fold line i (0-based), carried by body i (proximal)."""
    el = lay.element
    u = lay.hinge_axes[i]
    q = el.joint_points[i]
    frame = _quat(_fold_frame(u))
    half = el.width  # longer than the fold line inside the strip; MuJoCo wraps the infinite line
    out = []
    for j, tendon in enumerate(el.tendons):
        r = abs(tendon.z)
        # A side site outside the cylinder, in the mid-plane on the distal in-plane normal
        # n = e_z x u of the fold line. MuJoCo wraps round the side the site is on. Scanning
        # MuJoCo 4.0 (p/|z| from 1 to 40): a site straight above the fold line stops wrapping
        # convex bends past 90 deg + atan(|z| / p); tilting it toward n extends the range, and
        # only the site on n itself wraps every convex bend up to the fold limit near pi, while
        # no position wraps a concave bend. tests/test_mujoco.py checks the lengths on random
        # elements over the whole joint range.
        mid = 0.5 * (el.fixation_points[j, i] + el.fixation_points[j, i + 1])
        foot = q + ((mid - q) @ u) * u
        side = foot + 2.0 * r * np.cross([0.0, 0.0, 1.0], u)
        out.append(
            f'<geom name="wrap{i + 1}_t{j + 1}" type="cylinder" pos="{_vec(q * M_PER_MM)}" quat="{frame}" '
            f'size="{r * M_PER_MM:.17g} {half * M_PER_MM:.17g}" class="wrap"/>'
        )
        out.append(f'<site name="side{i + 1}_t{j + 1}" pos="{_vec(side * M_PER_MM)}" class="fixation"/>')
    return out


def _mesh_xml(lay: _Layout) -> str:
    h = 0.5 * lay.element.thickness
    out = []
    for b, poly in enumerate(lay.outlines):
        verts = np.concatenate([np.column_stack([poly, np.full(len(poly), z)]) for z in (-h, h)]) * M_PER_MM
        out.append(f'<mesh name="piece{b}" vertex="{_vec(verts.ravel())}"/>')
    return "\n".join(out)


def _tendon_xml(lay: _Layout, convex: str) -> tuple[str, str]:
    el = lay.element
    tendons, motors = [], []
    for j in range(el.n_tendons):
        path = [f'<site site="t{j + 1}_fix0"/>']
        for i in range(el.n_segments):
            if convex != "chord":
                path.append(f'<geom geom="wrap{i + 1}_t{j + 1}" sidesite="side{i + 1}_t{j + 1}"/>')
            path.append(f'<site site="t{j + 1}_fix{i + 1}"/>')
        tendons.append(f'<spatial name="tendon{j + 1}" width="0.0003">\n' + "\n".join(path) + "\n</spatial>")
        motors.append(
            f'<motor name="tendon{j + 1}" tendon="tendon{j + 1}" gear="-1" ctrllimited="true" '
            f'ctrlrange="0 {_FORCE_MAX:g}"/>'
        )
    return "\n".join(tendons), "\n".join(motors)


def _obstacle_xml(obstacles: Sequence[Obstacle]) -> str:
    out = []
    for k, ob in enumerate(obstacles):
        name = f'name="obstacle{k + 1}" class="obstacle"'
        if isinstance(ob, Cylinder):
            lo, hi = ob.extent
            centre = (ob.point + 0.5 * (lo + hi) * ob.direction) * M_PER_MM
            size = _vec([ob.radius * M_PER_MM, 0.5 * (hi - lo) * M_PER_MM])
            out.append(
                f'<geom {name} type="cylinder" pos="{_vec(centre)}" '
                f'quat="{_quat(_fold_frame(ob.direction))}" size="{size}"/>'
            )
        elif isinstance(ob, Sphere):
            out.append(
                f'<geom {name} type="sphere" pos="{_vec(ob.centre * M_PER_MM)}" '
                f'size="{ob.radius * M_PER_MM:.17g}"/>'
            )
        elif isinstance(ob, Box):
            centre = 0.5 * (ob.lower + ob.upper) * M_PER_MM
            half = 0.5 * (ob.upper - ob.lower) * M_PER_MM
            out.append(f'<geom {name} type="box" pos="{_vec(centre)}" size="{_vec(half)}"/>')
        else:
            raise InputError(f"obstacles[{k}] must be a Cylinder, Sphere or Box, got {type(ob).__name__}")
    return "\n".join(out)


def _exclusions(lay: _Layout) -> str:
    """Contact pairs left out: adjacent pieces (they meet at their hinge; MuJoCo's parent filter
    does not cover piece 1, whose parent is welded to the world) and non-adjacent pieces that touch
    in the flat strip (a corner shared by two diagonals), which would be in contact from the
    start. Every other pair of pieces collides."""
    n = len(lay.outlines)
    out = [f'<exclude body1="body{a}" body2="body{a + 1}"/>' for a in range(n - 1)]
    for a in range(n):
        for b in range(a + 2, n):
            if _polygon_distance(lay.outlines[a], lay.outlines[b]) <= 1e-6 * lay.element.width:
                out.append(f'<exclude body1="body{a}" body2="body{b}"/>')
    return "\n".join(out)


def _check_obstacles(obstacles: Any) -> tuple[Obstacle, ...]:
    try:
        obs = tuple(obstacles)
    except TypeError:
        raise InputError(f"obstacles must be a list of Cylinder, Sphere or Box, got {obstacles!r}") from None
    return obs


def _gravity(gravity: ArrayLike) -> NDArray[np.float64]:
    from .gravity import as_gravity  # (the statics' check, its bound included)

    g = as_float_array(gravity, "gravity", 3, "m/s^2")
    as_gravity(g)
    if g.shape != (3,):
        raise InputError(f"gravity must be one vector (gx, gy, gz) in m/s^2, got shape {g.shape}")
    return g


def to_mjcf(
    element: Element,
    axes: ArrayLike,
    *,
    state: MeltState | None = None,
    obstacles: Sequence[Obstacle] = (),
    gravity: ArrayLike = (0.0, 0.0, 0.0),
    convex: str = "wrap",
    damping: float = DEFAULT_DAMPING_TIME,
    timestep: float = DEFAULT_TIMESTEP,
    check: bool = True,
) -> str:
    """The MJCF text of an element with ``axes`` melted, from a melt state, with obstacles.

    Units inside the file are SI (m, kg, s, N, N·m/rad); angles in radians. ``qpos`` of hinge
    ``joint{i}`` equals selaxis's ``theta[i - 1]`` measured from the state's reference (positive
    bends the distal part toward +z); ``ctrl`` of motor ``tendon{j}`` is the tension in N.

    Parameters
    ----------
    element : Element
    axes : array_like of int, shape (N,)
        Axis index per segment melted now (0: solid, a stiff hinge about its transverse line).
    state : MeltState, optional
        A melt state (one, not a batch); its frozen bends are baked into the body placement.
    obstacles : sequence of Cylinder, Sphere or Box
        Static obstacles (mm, base frame = MuJoCo world frame).
    gravity : array_like, shape (3,)
        m/s^2 in the base frame; default none (the paper's statics ignore gravity). The masses
        come from the outlines, ``element.thickness`` and the density (``element.density`` or
        1100 kg/m^3).
    convex : {"wrap", "chord", "arc"}
        Span on the convex side: the geodesic wrap (wrapping cylinders of radius |z|), the straight
        chord (no wrapping), or the paper's arc, accepted only where it equals the wrap (tendons
        crossing every selected fold line straight, e.g. transverse and solid segments).
    damping : float
        Relaxation time tau of the hinges, s: damping ``c_i = k_i tau`` (N·m·s/rad).
    timestep : float
        MuJoCo time step, s.
    check : bool
        Compile the model with MuJoCo and refuse obstacles that overlap the strip at rest.

    Returns
    -------
    str
        The MJCF document.

    Raises
    ------
    InputError
        An element or state MuJoCo cannot represent, a bad obstacle or an obstacle overlapping
        the strip in its rest shape.
    """
    lay = _layout(element, axes, state, convex)
    check = boolean("check", check)
    obs = _check_obstacles(obstacles)
    g = _gravity(gravity)
    tau = positive_number("damping", damping, "s")
    dt = positive_number("timestep", timestep, "s")
    density = float(element.density)  # kg/m^3
    positive_number("density", density, "kg/m^3")
    xml = _document(lay, obs, g, tau, dt, density, convex)
    if check:
        from .dynamics import _checked_model

        _checked_model(xml, len(obs))
    return xml


def _document(
    lay: _Layout,
    obs: tuple[Obstacle, ...],
    g: NDArray[np.float64],
    tau: float,
    dt: float,
    density: float,
    convex: str,
) -> str:
    el = lay.element
    bodies = [_body_xml(lay, b, density, tau) for b in range(el.n_segments + 1)]
    # Nest the chain: body b is a child of body b - 1.
    nested = ""
    for open_tag, inner in reversed(bodies):
        nested = f"{open_tag}\n{inner}\n{nested}</body>\n"
    tendons, motors = _tendon_xml(lay, convex)
    solref = f'solref="{_SOLREF_TIME:g} 1"'
    name = quoteattr(f"selaxis {el.name or 'element'} axes {','.join(map(str, lay.axes.tolist()))}")
    return f"""<mujoco model={name}>
<!-- Written by selaxis.to_mjcf. SI units: m, kg, s, N, N m/rad. qpos(jointI) = selaxis theta,
     ctrl(tendonJ) = tension in N (positive pulls). See docs/mujoco.md. -->
<compiler angle="radian" inertiafromgeom="false"/>
<option timestep="{dt:.17g}" gravity="{_vec(g)}" integrator="implicitfast"/>
<default>
<geom {solref}/>
<joint solreflimit="{_SOLREF_TIME:g} 1"/>
<default class="strip"><geom contype="1" conaffinity="1" condim="3" rgba="0.85 0.85 0.8 1"/></default>
<default class="wrap"><geom contype="0" conaffinity="0" group="3" rgba="0.3 0.6 0.9 0.2"/></default>
<default class="fixation"><site size="0.0005" group="3"/></default>
<default class="obstacle"><geom contype="1" conaffinity="1" condim="3" rgba="0.3 0.3 0.8 1"/></default>
</default>
<asset>
{_mesh_xml(lay)}
</asset>
<worldbody>
{nested}{_obstacle_xml(obs)}
</worldbody>
<contact>
{_exclusions(lay)}
</contact>
<tendon>
{tendons}
</tendon>
<actuator>
{motors}
</actuator>
</mujoco>
"""
