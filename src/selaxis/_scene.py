"""What a configuration figure draws, as geometry: placed body faces, hinge arcs, tendon paths.

Pure NumPy (no matplotlib): :mod:`selaxis.plotting` turns a :class:`_Scene` into artists. Same
conventions as the rest of the package (``docs/conventions.md``): mm, rad; the tendon on the
concave side of a joint is the straight chord, on the convex side it wraps the fold (a cylinder
of radius |z|) along its geodesic, a helix (the default ``convex="wrap"`` model).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ._arrays import EPS
from .geometry import Element
from .kinematics import rotation_matrix, rotation_vector
from .outlines import (
    body_outlines,
    fold_line_segment,
    lattice_lines,
    place_outlines,
    split_by_bodies,
)

#: Points of each hinge arc (faces and tendons wrapped around a fold).
_ARC_STEPS = 8
#: Face colours: upper face, lower face, side walls.
UPPER_FACE = "#9ecae1"
LOWER_FACE = "#fdae6b"
WALL = "#e0e0e0"


def _relative_rotation(Ta: NDArray[np.float64], Tb: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rotation vector of body b relative to body a (in a's reference coordinates), shape (3,)."""
    return rotation_vector(Ta[:3, :3].T @ Tb[:3, :3])


def _hinge_transforms(
    Ta: NDArray[np.float64],
    q: NDArray[np.float64],
    rv: NDArray[np.float64],
    steps: int = _ARC_STEPS,
) -> NDArray[np.float64]:
    """Poses interpolated from body a to body b about the joint centre q, shape (steps + 1, 4, 4).

    Body b is body a rotated about a line through q (kinematics: ``[R, (I - R) q]``), so turning
    through a fraction s of that rotation sweeps the hinge. ``rv`` is b's rotation vector relative
    to a (:func:`_relative_rotation`).
    """
    angle = float(np.linalg.norm(rv))
    u = rv / angle if angle > 0 else np.array([0.0, -1.0, 0.0])
    s = np.linspace(0.0, 1.0, steps + 1)
    R = rotation_matrix(u, s * angle)
    H = np.zeros((steps + 1, 4, 4))
    H[:, :3, :3] = R
    H[:, :3, 3] = q - (R @ q)
    H[:, 3, 3] = 1.0
    return Ta @ H


def _apply(T: NDArray[np.float64], p: NDArray[np.float64]) -> NDArray[np.float64]:
    """``T @ [p, 1]`` for points p (..., 3) and poses T (4, 4) or (k, 4, 4) matched with p."""
    return (T[..., :3, :3] @ p[..., None])[..., 0] + T[..., :3, 3]


class _Hinges:
    """The joints of one configuration: each body's rotation relative to the one before it and
    each hinge's sweep (:func:`_hinge_transforms`), made once and shared by the faces and by every
    tendon that wraps a fold."""

    def __init__(self, element: Element, bodies: NDArray[np.float64]) -> None:
        self._bodies = bodies
        self._centres = element.joint_points
        self.rotations = [_relative_rotation(bodies[i], bodies[i + 1]) for i in range(element.n_segments)]
        self._sweeps: dict[int, NDArray[np.float64]] = {}

    def sweep(self, i: int) -> NDArray[np.float64]:
        """The poses across joint i, shape (_ARC_STEPS + 1, 4, 4)."""
        if i not in self._sweeps:
            b = self._bodies
            self._sweeps[i] = _hinge_transforms(b[i], self._centres[i], rv=self.rotations[i])
        return self._sweeps[i]


def _bend_sign(element: Element, cut: NDArray[np.int64], rv: NDArray[np.float64], i: int) -> float:
    """Sign of the bend at joint i (``rv``: the distal body's rotation vector relative to the
    proximal one): +1 if the upper face is concave, -1 if the lower one, 0 if flat."""
    u = element.axis_table[i, cut[i]]
    comp = float(rv @ u)
    return 0.0 if abs(comp) <= 1e3 * EPS else math.copysign(1.0, comp)


@dataclass(frozen=True)
class _Scene:
    """World-space geometry of one configuration, ready to draw."""

    faces: list[NDArray[np.float64]]
    colors: list[str]
    edged: list[bool]
    melted: list[NDArray[np.float64]]
    lattice: list[NDArray[np.float64]]
    tendons: list[NDArray[np.float64]]
    fixations: NDArray[np.float64]  # (m, N + 1, 3)
    joints: NDArray[np.float64]  # (N, 3) fold points on the mid-plane
    tip: NDArray[np.float64]
    #: (segment, axis index) of each piece of ``melted`` and ``lattice`` (which lattice line it is).
    melted_ids: list[tuple[int, int]] = field(default_factory=list)
    lattice_ids: list[tuple[int, int]] = field(default_factory=list)

    def points(self) -> NDArray[np.float64]:
        return np.concatenate(self.faces + self.tendons)


def _scene(
    element: Element,
    bodies: NDArray[np.float64],
    tip: NDArray[np.float64],
    cut: NDArray[np.int64],
    melted: NDArray[np.int64],
    thickness: bool,
) -> _Scene:
    n = element.n_segments
    outlines = body_outlines(element, cut)
    h = 0.5 * element.thickness if thickness else 0.0
    faces: list[NDArray[np.float64]] = []
    colors: list[str] = []
    edged: list[bool] = []
    top = place_outlines(outlines, bodies, h)
    bottom = place_outlines(outlines, bodies, -h)
    for b in range(n + 1):
        faces += [top[b], bottom[b]]
        colors += [UPPER_FACE, LOWER_FACE]
        edged += [True, True]
        if thickness:
            # Side walls along the strip's own edges; edges on a fold line open onto the hinge.
            poly = outlines[b]
            for j in range(len(poly)):
                k = (j + 1) % len(poly)
                if _on_fold(element, cut, b, poly[j], poly[k]):
                    continue
                faces.append(np.array([top[b][j], top[b][k], bottom[b][k], bottom[b][j]]))
                colors.append(WALL)
                edged.append(False)
    # The convex face of every bent joint wraps around the fold (a fan of thin quads).
    hinges = _Hinges(element, bodies)
    bends = np.array([_bend_sign(element, cut, hinges.rotations[i], i) for i in range(n)])
    for i in range(n):
        if thickness and bends[i] != 0.0:
            z = -bends[i] * h
            hinge = hinges.sweep(i)
            ends = fold_line_segment(element, i, int(cut[i]))
            edge = np.column_stack([ends, [z, z]])
            ring = np.stack([_apply(hinge, e[None, :].repeat(len(hinge), 0)) for e in edge], axis=1)
            color = LOWER_FACE if bends[i] > 0 else UPPER_FACE
            for s in range(len(hinge) - 1):
                faces.append(np.array([ring[s, 0], ring[s, 1], ring[s + 1, 1], ring[s + 1, 0]]))
                colors.append(color)
                edged.append(False)
    # Lattice lines at the mid-plane, cut where they cross the fold line into one piece per body.
    lines = lattice_lines(element)
    melted_pieces: list[NDArray[np.float64]] = []
    plain_pieces: list[NDArray[np.float64]] = []
    melted_ids: list[tuple[int, int]] = []
    plain_ids: list[tuple[int, int]] = []
    for i in range(n):
        for j in range(1, int(element.n_candidates[i]) + 1):
            # The fold line itself is the shared edge of bodies i and i + 1 (on the rotation axis,
            # so both carry it to the same place); draw it once, on the proximal body.
            on_fold = abs(element.fold_angles[i, j] - element.fold_angles[i, cut[i]]) <= 1e3 * EPS
            pieces = [(i, lines[i, j - 1])] if on_fold else split_by_bodies(outlines, lines[i, j - 1])
            for b, piece in pieces:
                world = place_outlines((piece,), bodies[b : b + 1])[0]
                (melted_pieces if melted[i] == j else plain_pieces).append(world)
                (melted_ids if melted[i] == j else plain_ids).append((i, j))
    tendons = [_tendon_path(element, bodies, cut, bends, hinges, t) for t in range(element.n_tendons)]
    fix = np.stack([_apply(bodies, element.fixation_points[t]) for t in range(element.n_tendons)])
    joints = np.array([_apply(bodies[i], element.joint_points[i]) for i in range(n)])
    return _Scene(
        faces, colors, edged, melted_pieces, plain_pieces, tendons, fix, joints, tip, melted_ids, plain_ids
    )


def _on_fold(
    element: Element, cut: NDArray[np.int64], b: int, p: NDArray[np.float64], q: NDArray[np.float64]
) -> bool:
    """Whether the outline edge p-q of body b lies on one of its two fold lines."""
    tol = 1e6 * EPS * (1.0 + element.length)
    for i in (b - 1, b):
        if 0 <= i < element.n_segments:
            a = float(element.fold_angles[i, cut[i]])
            nrm = np.array([math.sin(a), -math.cos(a)])
            c = element.joint_points[i, :2]
            if abs((p - c) @ nrm) <= tol and abs((q - c) @ nrm) <= tol:
                return True
    return False


def _tendon_path(
    element: Element,
    bodies: NDArray[np.float64],
    cut: NDArray[np.int64],
    bends: NDArray[np.float64],
    hinges: _Hinges,
    t: int,
) -> NDArray[np.float64]:
    """Polyline of tendon t in the base frame, shape (k, 3).

    Across joint i the tendon is the straight chord between its fixation points on bodies i and
    i + 1 where its face is concave (or the joint is flat); where its face is convex it follows the
    geodesic of the face (``convex="wrap"``): unrolled, a straight line from one fixation point to
    the other across the fold's cylinder of radius |z|, so it meets the fold line at ``t_e``,
    winds over it as a helix and leaves it at ``t_x`` (positions along the fold line).
    """
    ref = element.fixation_points[t]
    z = element.tendons[t].z
    pts = [_apply(bodies[0], ref[0])]
    for i in range(element.n_segments):
        if bends[i] != 0.0 and bends[i] * z < 0:
            a = float(element.fold_angles[i, cut[i]])
            d = np.array([math.cos(a), math.sin(a), 0.0])
            n = np.array([math.sin(a), -math.cos(a), 0.0])
            q = element.joint_points[i]
            n_a, n_b = abs((ref[i] - q) @ n), abs((ref[i + 1] - q) @ n)
            t_a, t_b = (ref[i] - q) @ d, (ref[i + 1] - q) @ d
            wrap = abs(z) * float(np.linalg.norm(hinges.rotations[i]))
            total = n_a + wrap + n_b
            hinge = hinges.sweep(i)
            s = np.linspace(0.0, 1.0, len(hinge))[:, None]
            along = t_a + (t_b - t_a) * (n_a + s * wrap) / total
            cross = q + along * d + np.array([0.0, 0.0, z])
            pts.extend(_apply(hinge, cross))
        pts.append(_apply(bodies[i + 1], ref[i + 1]))
    return np.array(pts)


# ----------------------------------------------------------------------------- visibility
def view_direction(elev: float, azim: float) -> NDArray[np.float64]:
    """Unit vector from the scene toward the viewer for a view (elev, azim) in rad, z up.

    matplotlib's camera (``Axes3D.view_init``) looks at the scene from
    ``(cos elev cos azim, cos elev sin azim, sin elev)``; the figures use the orthographic
    projection, so this one direction holds at every point.
    """
    return np.array([math.cos(elev) * math.cos(azim), math.cos(elev) * math.sin(azim), math.sin(elev)])


def resample(path: NDArray[np.float64], step: float) -> NDArray[np.float64]:
    """The polyline ``path`` (k, 3) with every segment split into pieces of at most ``step`` mm;
    the original vertices are kept, shape (k', 3)."""
    d = np.linalg.norm(np.diff(path, axis=0), axis=1)
    n = np.maximum(np.ceil(d / step).astype(int), 1)
    s = [np.arange(m) / m for m in n]
    pts = [a + si[:, None] * (b - a) for a, b, si in zip(path[:-1], path[1:], s, strict=True)]
    return np.concatenate([*pts, path[-1:]])


def occluded(
    points: NDArray[np.float64], faces: list[NDArray[np.float64]], toward: NDArray[np.float64]
) -> NDArray[np.bool_]:
    """Which points (k, 3) the strip's faces hide from a viewer in direction ``toward`` (3,).

    The rule (docs/figures.md, "Hidden tendons"): a point is hidden when the ray from it toward the
    viewer, ``p + s u`` with ``s > 0``, passes through the inside of a face (every face is a planar
    convex polygon). A point on a face whose outward normal n points away from the viewer
    (``n . u < 0``) is hidden this way by its own slab, the face on the other side of the strip's
    thickness; a point on a face turned toward the viewer is hidden only by another body in front
    of it. Hits closer than ``1e-6`` of the scene's size (the face a point lies on) and faces seen
    edge-on do not count.

    Returns
    -------
    ndarray of bool, shape (k,)
    """
    if not faces or not len(points):
        return np.zeros(len(points), dtype=bool)
    kmax = max(len(f) for f in faces)
    # Pad each polygon with its last vertex: the extra edges have zero length and test nothing.
    V = np.stack([np.concatenate([f, np.repeat(f[-1:], kmax - len(f), axis=0)]) for f in faces])
    E = np.roll(V, -1, axis=1) - V  # (F, K, 3) edges
    area = 0.5 * np.cross(V, np.roll(V, -1, axis=1)).sum(axis=1)  # Newell's normal, (F, 3)
    size = float(np.linalg.norm(area, axis=1).max())
    scale = 1.0 + float(np.abs(V).max())
    keep = np.linalg.norm(area, axis=1) > 1e-9 * max(size, 1.0)
    V, E, area = V[keep], E[keep], area[keep]
    n = area / np.linalg.norm(area, axis=1, keepdims=True)
    denom = n @ toward  # (F,)
    front = np.abs(denom) > 1e-9  # a face seen edge-on covers nothing
    V, E, n, denom = V[front], E[front], n[front], denom[front]
    offset = np.einsum("fj,fj->f", n, V[:, 0])
    edge_len = np.linalg.norm(E, axis=-1)  # (F, K)
    # Strictly inside (by a margin): a ray grazing an edge or a seam between faces is not blocked.
    margin = 1e-9 * scale * edge_len[None]
    out = np.zeros(len(points), dtype=bool)
    # Points in chunks: the hit tests hold (chunk, F, K, 3) numbers, kept to about 8 MB.
    chunk = max(1, 2**20 // max(1, V.shape[0] * V.shape[1]))
    for a in range(0, len(points), chunk):
        p = points[a : a + chunk]
        s = (offset[None, :] - p @ n.T) / denom  # ray parameter of each face's plane, (k, F)
        X = p[:, None, :] + s[..., None] * toward  # hit points, (k, F, 3)
        rel = X[:, :, None, :] - V[None]  # (k, F, K, 3)
        side = np.einsum("fj,kfej->kfe", n, np.cross(E[None], rel))
        inside = np.all((side > margin) | (edge_len[None] == 0), axis=-1)
        out[a : a + chunk] = np.any(inside & (s > 1e-6 * scale), axis=1)
    return out
