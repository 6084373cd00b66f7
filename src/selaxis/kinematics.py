"""Forward kinematics by the product of exponentials (docs/model.md, "Geometry and
kinematics"; Murray, Li & Sastry ch. 2-3).

Twists follow Murray, Li & Sastry: ``xi = (v, omega)``, a revolute joint with unit axis ``omega``
through point ``q`` has ``v = -omega x q``. Poses are homogeneous 4x4 matrices; ``T_s_b`` maps
coordinates in frame b to the base frame S, so ``p_s = T_s_b @ p_b`` and ``T_s_b @ T_b_c`` is
``T_s_c``. Every body frame coincides with S in the reference configuration, so a body point is
given by its reference coordinates and ``T_s_b`` carries it to its current place.

Successive melting (docs/model.md, "Successive melting") freezes bends into the reference. A
:class:`FrozenShape` holds, per joint, the frozen relative rotation ``F_i`` about the joint
centre ``q_i`` in the proximal body's reference coordinates. Body i is then at

.. math:: T_{s,b_i}(\\theta) = \\prod_{j \\le i} \\exp(\\hat\\xi_j \\theta_j) \\Phi_j,
          \\qquad \\Phi_j = \\begin{pmatrix} F_j & (I - F_j) q_j \\\\ 0 & 1 \\end{pmatrix},

which is the spec's ``g_i(theta) = exp(xi_1' theta_1) ... exp(xi_i' theta_i) g_i(0)'`` with the twists
carried into the frozen reference, ``xi_j' = Ad(Phi_1 ... Phi_{j-1}) xi_j`` and
``g_i(0)' = Phi_1 ... Phi_i`` (an axis is carried by the body on its proximal side).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._arrays import EPS, as_float_array, batch_shape, check_frozen_arrays, frozen, read_only
from ._arrays import hat as _hat
from ._errors import InputError
from ._geometry_cache import kept
from .geometry import Element, as_axes

__all__ = [
    "FrozenShape",
    "Memory",
    "springback_fraction",
    "Poses",
    "rotation_matrix",
    "twist_exp",
    "joint_twists",
    "forward_kinematics",
]


#: How a cooled joint remembers its shape (docs/model.md, "Successive melting").
Memory = Literal["reference", "cast"]


def _unit_axes(axis: ArrayLike, name: str) -> NDArray[np.float64]:
    """Finite unit vectors (..., 3); the tolerance on the norm is dtype-scaled."""
    w = as_float_array(axis, name, 3)
    if np.any(np.abs(np.linalg.norm(w, axis=-1) - 1.0) > 1e3 * EPS):
        raise InputError(f"{name} must be unit vectors, got norms {np.linalg.norm(w, axis=-1)}")
    return w


def rotation_matrix(axis: ArrayLike, theta: ArrayLike) -> NDArray[np.float64]:
    """Rotation by ``theta`` about a unit ``axis`` (Rodrigues' formula).

    .. math:: R = I + \\sin\\theta\\,\\hat\\omega + (1 - \\cos\\theta)\\,\\hat\\omega^2

    Parameters
    ----------
    axis : array_like, shape (..., 3)
        Unit rotation axes.
    theta : array_like, shape (...)
        Angles, rad, right-handed about ``axis``.

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    w = _unit_axes(axis, "axis")
    t = as_float_array(theta, "theta", unit="rad")
    batch_shape(w.shape[:-1], t.shape)
    t = t[..., None, None]
    W = _hat(w)
    return np.eye(3) + np.sin(t) * W + (1.0 - np.cos(t)) * (W @ W)


def rotation_vector(R: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rotation vector (axis times angle in rad, angle in [0, pi]) of a rotation matrix (3, 3).

    The steps of ``scipy.spatial.transform.Rotation.from_matrix(R).as_rotvec()`` for an orthogonal
    R (Markley's quaternion from the largest of the trace and the diagonal, normalised, made
    canonical, then ``angle = 2 atan2(|q_xyz|, q_w)`` and ``rotvec = angle / sin(angle / 2) q_xyz``,
    a Taylor series below 1e-3 rad), on one matrix in plain floats: the same bits, without
    importing scipy.spatial (a fifth of a second for every figure command) or its per-call
    overhead. R must be a rotation to round-off (scipy would first orthogonalise one that is not).
    """
    m = R.tolist()
    trace = m[0][0] + m[1][1] + m[2][2]
    decision = (m[0][0], m[1][1], m[2][2], trace)
    choice = max(range(4), key=decision.__getitem__)  # the first largest, as numpy's argmax
    q = [0.0, 0.0, 0.0, 0.0]  # (x, y, z, w)
    if choice == 3:
        q = [m[2][1] - m[1][2], m[0][2] - m[2][0], m[1][0] - m[0][1], 1 + trace]
    else:
        i, j, k = choice, (choice + 1) % 3, (choice + 2) % 3
        q[i] = 1 - trace + 2 * m[i][i]
        q[j] = m[j][i] + m[i][j]
        q[k] = m[k][i] + m[i][k]
        q[3] = m[k][j] - m[j][k]
    norm = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    x, y, z, w = (c / norm for c in q)
    # Canonical sign: w >= 0, and for w == 0 the first non-zero of x, y, z positive.
    if w < 0 or (w == 0 and (x < 0 or (x == 0 and (y < 0 or (y == 0 and z < 0))))):
        x, y, z, w = -x, -y, -z, -w
    angle = 2 * math.atan2(math.sqrt(x * x + y * y + z * z), w)
    if angle <= 1e-3:
        a2 = angle * angle
        scale = 2 + a2 / 12 + 7 * a2 * a2 / 2880
    else:
        scale = angle / math.sin(angle / 2)
    return np.array([scale * x, scale * y, scale * z])


def twist_exp(xi: ArrayLike, theta: ArrayLike) -> NDArray[np.float64]:
    """Exponential of a twist with a unit rotation axis, closed form (Murray, Li & Sastry eq. 2.36).

    .. math:: e^{\\hat\\xi\\theta} = \\begin{pmatrix} R & (I - R)(\\omega \\times v)
              + \\omega\\omega^T v\\,\\theta \\\\ 0 & 1 \\end{pmatrix}

    Parameters
    ----------
    xi : array_like, shape (..., 6)
        Twists (v, omega) with ``|omega| = 1``.
    theta : array_like, shape (...)
        Joint angles, rad.

    Returns
    -------
    ndarray, shape (..., 4, 4)
    """
    xi = as_float_array(xi, "xi", 6)
    t = as_float_array(theta, "theta", unit="rad")
    v, w = xi[..., :3], _unit_axes(xi[..., 3:], "xi[..., 3:] (omega)")
    R = rotation_matrix(w, t)
    p = ((np.eye(3) - R) @ np.cross(w, v)[..., None])[..., 0] + w * (w * v).sum(-1, keepdims=True) * t[
        ..., None
    ]
    shape = np.broadcast_shapes(R.shape[:-2], p.shape[:-1])
    T = np.zeros(shape + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = p
    T[..., 3, 3] = 1.0
    return T


@dataclass(frozen=True)
class FrozenShape:
    """A reference configuration with frozen bends (docs/model.md, "Successive melting").

    Its arrays are read-only (writable ones given to the constructor are copied).

    Attributes
    ----------
    rotations : ndarray, shape (..., N, 3, 3)
        Frozen relative rotation of body i about joint centre q_i, in body i-1's reference
        coordinates (identity for a joint never bent).
    bend : ndarray, shape (..., N)
        Sum of the angles (rad) each joint was frozen at so far. It decides which side of a joint
        is concave when later bends are measured from the frozen shape, and sets the wrap angle of
        the arc model; exact when a joint is re-bent about the same axis (see docs/conventions.md).
    """

    rotations: NDArray[np.float64]
    bend: NDArray[np.float64]

    def __post_init__(self) -> None:
        # Held values are read-only; a writable array given here is copied, so that the caller's
        # array stays theirs (STYLE point 17).
        # Lists, booleans, complex and NaN are refused by name (as_float_array), not converted.
        rot = as_float_array(self.rotations, "frozen rotations", 3)
        bend = as_float_array(self.bend, "frozen bend", None, "rad")
        object.__setattr__(self, "rotations", read_only(rot))
        object.__setattr__(self, "bend", read_only(bend))

    @classmethod
    def flat(cls, element: Element) -> FrozenShape:
        """The straight, flat reference: nothing frozen (made once per element and kept with it,
        as its cached tables are: the planner starts every trial's sequences from it)."""

        def make() -> FrozenShape:
            n = element.n_segments
            flat = cls(frozen(np.broadcast_to(np.eye(3), (n, 3, 3)).copy()), frozen(np.zeros(n)))
            return flat.check(element)  # (checked once, remembered)

        return kept(element, "_flat_reference", f"{cls.__module__}.{cls.__qualname__}", make)

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return tuple(self.bend.shape[:-1])

    def check(self, element: Element) -> FrozenShape:
        """This shape, checked against ``element`` (shapes, rotations, broadcasting batches).

        A shape whose arrays nothing can write (:func:`_immutable`) remembers that it passed for
        ``element.n_segments`` joints and is not checked again (the rotations' orthonormality is
        some 70 us for a 64-case batch, and a melt step or a planner's sweep passes the same shape
        to the statics, the kinematics and the next state): the same answer, as its values cannot
        have changed."""
        n = element.n_segments
        if self.__dict__.get("_checked_for") == n and self._immutable():
            return self
        check_frozen_arrays(self.rotations, self.bend, n)
        if self._immutable():  # (a view of a caller's writable array may change: never marked)
            object.__setattr__(self, "_checked_for", n)
        return self

    def _immutable(self) -> bool:
        return _immutable(self.rotations) and _immutable(self.bend)

    def _checked_like(self, source: FrozenShape) -> FrozenShape:
        """This shape (cases picked from ``source`` or broadcast from it), marked as checked for
        the joints ``source`` was checked for, if it was and its values cannot have changed since
        (its arrays immutable: a view of a caller's writable array may have been written)."""
        known = source.__dict__.get("_checked_for")
        if known is not None and source._immutable():
            object.__setattr__(self, "_checked_for", known)
        return self

    @classmethod
    def _of_checked(cls, rotations: NDArray[np.float64], bend: NDArray[np.float64]) -> FrozenShape:
        """A frozen shape of arrays taken from checked ones (their cases picked, broadcast or
        reshaped: float64 and finite already), made read-only where they are not, without the
        constructor's checks again (a third of a small batch's ``take``)."""
        shape = object.__new__(cls)
        object.__setattr__(shape, "rotations", read_only(rotations))
        object.__setattr__(shape, "bend", read_only(bend))
        return shape

    def take(self, index: NDArray[np.intp]) -> FrozenShape:
        """The cases ``index`` along the first batch axis."""
        picked = FrozenShape._of_checked(frozen(self.rotations[index]), frozen(self.bend[index]))
        return picked._checked_like(self)

    def flattened(self, batch: tuple[int, ...]) -> FrozenShape:
        """Broadcast to ``batch`` and flatten it into one batch axis."""
        n = self.bend.shape[-1]
        if len(batch) == 1 and self.rotations.shape[:-3] == batch and self.bend.shape[:-1] == batch:
            return self  # (already so)
        rot = np.broadcast_to(self.rotations, batch + (n, 3, 3)).reshape(-1, n, 3, 3)
        flat = FrozenShape._of_checked(rot, np.broadcast_to(self.bend, batch + (n,)).reshape(-1, n))
        return flat._checked_like(self)

    def frozen_with(
        self,
        element: Element,
        axes: NDArray[np.int64],
        theta: NDArray[np.float64],
        memory: Memory = "reference",
    ) -> FrozenShape:
        """The reference after a melt step that bent by ``theta`` about ``axes`` from this one,
        cooled and was released.

        Only melted joints (axis index >= 1) freeze; a solid joint's flex is elastic and springs
        back, so it keeps its reference. With ``memory="reference"`` a melted joint keeps the
        angle it cooled at; with ``memory="cast"`` it springs back toward the cast (flat) shape by
        ``k_melt / k_solid`` of its summed bend (silicone at rest flat, lattice frozen
        stress-free at the cooled angle; docs/model.md, "Successive melting"), the springback
        turning about the line just melted.

        Parameters
        ----------
        element : Element
        axes : ndarray of int, shape (..., N)
        theta : ndarray, shape (..., N)
            The step's angles under load, rad, from this reference.
        memory : {"reference", "cast"}

        Returns
        -------
        FrozenShape
        """
        melted = np.asarray(axes) != 0
        if memory == "cast":
            keep = 1.0 - springback_fraction(element, axes)
            theta = keep * (self.bend + theta) - self.bend
        elif memory != "reference":
            raise InputError(f"memory must be 'reference' or 'cast', got {memory!r}")
        theta = np.where(melted, theta, 0.0)
        R = _joint_rotations(element, axes, theta)
        return FrozenShape(frozen(R @ self.rotations), frozen(self.bend + theta))


def _immutable(a: NDArray[Any]) -> bool:
    """Nothing can write ``a``'s values: it and every array it views are read-only (an array
    unpickled, or a read-only view of a writable one, is not)."""
    while isinstance(a, np.ndarray):
        if a.flags.writeable:
            return False
        base = a.base
        if base is None:
            return True
        a = base
    return False


class TipPose:
    """Accessors shared by results that carry a tip pose ``tip`` of shape (..., 4, 4)."""

    tip: NDArray[np.float64]

    @property
    def tip_position(self) -> NDArray[np.float64]:
        """Tip position in S, mm, shape (..., 3)."""
        return self.tip[..., :3, 3]

    @property
    def tip_rotation(self) -> NDArray[np.float64]:
        """Tip orientation, shape (..., 3, 3)."""
        return self.tip[..., :3, :3]


@dataclass(frozen=True)
class Poses(TipPose):
    """Poses of the chain's rigid bodies and tip.

    Attributes
    ----------
    bodies : ndarray, shape (..., N + 1, 4, 4)
        ``T_s_b`` of body 0 (base piece, fixed) to body N (the piece carrying the tip).
    tip : ndarray, shape (..., 4, 4)
        ``T_s_tip``: the tip frame rides on body N at x = X_N (axes parallel to S in the reference).
    """

    bodies: NDArray[np.float64]
    tip: NDArray[np.float64]


def joint_twists(element: Element, axes: ArrayLike) -> NDArray[np.float64]:
    """Reference twists of the selected joints, ``xi_i = (-omega_i x q_i, omega_i)``.

    Parameters
    ----------
    element : Element
    axes : array_like of int, shape (..., N)
        Axis index per segment (0 solid, flexing about its transverse line).

    Returns
    -------
    ndarray, shape (..., N, 6)
    """
    ax = as_axes(element, axes)
    w = element.axis_table[np.arange(element.n_segments), ax]
    q = element.joint_points
    return np.concatenate([-np.cross(w, q), w], axis=-1)


def springback_fraction(element: Element, axes: ArrayLike) -> NDArray[np.float64]:
    """Fraction of its summed bend a cooled joint gives back on release under the cast memory.

    The solid joint is silicone plus lattice, ``k_solid = k_melt + k_lattice``; the silicone rests
    at the cast (flat) shape and the lattice freezes stress-free at the cooled bend b, so the
    released joint settles at ``b k_lattice / k_solid``, i.e. gives back

    .. math:: r = k_{melt} / k_{solid}

    (0.189 for a transverse line and 0.235 for a diagonal with the paper's Table I). Zero for a
    solid (axis 0) selection.

    Parameters
    ----------
    element : Element
    axes : array_like of int, shape (..., N)

    Returns
    -------
    ndarray, shape (..., N)
    """
    ax = as_axes(element, axes)
    table = element.stiffness_table
    n = np.arange(element.n_segments)
    return np.where(ax != 0, table[n, ax] / table[n, 0], 0.0)


def _joint_rotations(
    element: Element, axes: NDArray[np.int64], theta: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Rotation of every selected joint, (..., N, 3, 3), from tabulated hat(u) and hat(u)^2."""
    W, W2 = element.axis_hat_tables
    idx = (np.arange(element.n_segments), axes)
    t = theta[..., None, None]
    return _EYE3 + np.sin(t) * W[idx] + (1.0 - np.cos(t)) * W2[idx]


#: The 3x3 identity, made once (read-only): the small batches' kinematics add it at every call.
_EYE3 = frozen(np.eye(3))


@functools.lru_cache(maxsize=16)
def _eye_cases(batch: tuple[int, ...]) -> NDArray[np.float64]:
    """The identity broadcast to ``batch`` (a read-only view), made once per batch shape: the
    start of every chain (``np.broadcast_to`` is some 6 us of a small batch's 60 us chain)."""
    return np.broadcast_to(_EYE3, batch + (3, 3))


def cases_shape(*shapes: tuple[int, ...], frozen: FrozenShape | None = None) -> tuple[int, ...]:
    """Common batch shape of the inputs' leading dimensions and a frozen reference's."""
    return batch_shape(*shapes, *(() if frozen is None else (frozen.batch_shape,)))


def broadcast_cases(a: NDArray[Any], shape: tuple[int, ...]) -> NDArray[Any]:
    """``np.broadcast_to(a, shape)``, or ``a`` itself where it has that shape already (the same
    values without the call's cost; callers only read the result, or copy it)."""
    return a if a.shape == shape else np.broadcast_to(a, shape)


def _check_frozen(element: Element, frozen: FrozenShape | None) -> FrozenShape | None:
    if frozen is None:
        return None
    if not isinstance(frozen, FrozenShape):
        raise InputError(f"frozen must be a FrozenShape or None, got {type(frozen).__name__}")
    return frozen.check(element)


def forward_kinematics(
    element: Element, axes: ArrayLike, theta: ArrayLike, *, frozen: FrozenShape | None = None
) -> Poses:
    """Poses of every body and of the tip (product of exponentials, docs/model.md, "Geometry and
    kinematics").

    .. math:: T_{s,b_i}(\\theta) = e^{\\hat\\xi_1\\theta_1} \\cdots e^{\\hat\\xi_i\\theta_i}\\,T_{s,b_i}(0)

    Parameters
    ----------
    element : Element
    axes : array_like of int, shape (..., N)
        Axis index per segment.
    theta : array_like, shape (..., N)
        Joint angles, rad; positive bends the distal part toward +z (upper face concave).
    frozen : FrozenShape, optional
        A reference with frozen bends; ``theta`` is then measured from it.

    Returns
    -------
    Poses
        ``bodies`` (..., N + 1, 4, 4) and ``tip`` (..., 4, 4), mm.
    """
    ax = as_axes(element, axes)
    th = as_float_array(theta, "theta", element.n_segments, "rad")
    fz = _check_frozen(element, frozen)
    return _poses(element, ax, th, fz)


def _poses(element: Element, ax: NDArray[np.int64], th: NDArray[np.float64], fz: FrozenShape | None) -> Poses:
    """:func:`forward_kinematics` of arrays already checked (a caller's own axes, angles and
    reference): the same poses, without checking them again."""
    bodies, tip = _chain(element, ax, th, fz, keep_bodies=True)
    assert bodies is not None
    return Poses(bodies, tip)


def _chain(
    element: Element,
    ax: NDArray[np.int64],
    th: NDArray[np.float64],
    fz: FrozenShape | None,
    keep_bodies: bool,
) -> tuple[NDArray[np.float64] | None, NDArray[np.float64]]:
    """Body poses (if ``keep_bodies``) and the tip pose for validated inputs."""
    batch = cases_shape(ax.shape[:-1], th.shape[:-1], frozen=fz)
    n = element.n_segments
    R = _joint_rotations(element, ax, th)  # (..., N, 3, 3)
    if fz is not None:
        R = R @ fz.rotations
    R = broadcast_cases(R, batch + (n, 3, 3))
    q = element.joint_points
    # Relative transform of body i in body i-1: rotation R_i about q_i, i.e. [R_i, (I - R_i) q_i];
    # composed as 3x3 rotations and translations (cheaper than 4x4 products for large batches).
    t = q - (R @ q[:, :, None])[..., 0]  # (..., N, 3)
    t_col = t[..., None]  # (..., N, 3, 1): the columns the loop takes, its views made once
    bodies = None
    if keep_bodies:
        bodies = np.zeros(batch + (n + 1, 4, 4))
        bodies[..., :, 3, 3] = 1.0
        bodies[..., 0, :3, :3] = _EYE3
    R_cum = _eye_cases(batch)
    p_cum = np.zeros(batch + (3,))
    for i in range(n):
        p_cum = p_cum + (R_cum @ t_col[..., i, :, :])[..., 0]
        R_cum = R_cum @ R[..., i, :, :]
        if bodies is not None:
            bodies[..., i + 1, :3, :3] = R_cum
            bodies[..., i + 1, :3, 3] = p_cum
    tip = np.zeros(batch + (4, 4))
    tip[..., :3, :3] = R_cum
    tip[..., :3, 3] = p_cum + R_cum[..., :, 0] * element.length
    tip[..., 3, 3] = 1.0
    return bodies, tip
