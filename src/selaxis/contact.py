"""Self-contact: the bodies are slabs of the element's thickness and must not interpenetrate.

Each rigid body is its mid-plane polygon (:func:`selaxis.outlines.body_outlines`) extruded to
``z = +-thickness / 2`` in its own frame: a convex polyhedron. Two convex polyhedra are disjoint
or touching exactly when some axis separates them (the separating axis theorem): a face normal of
either, or the cross product of an edge of each. The **separation** of a pair is

.. math:: \\phi_{ab}(\\theta) = \\max_{\\mathbf n} \\big( \\min_{y \\in B} \\mathbf n \\cdot y -
          \\max_{x \\in A} \\mathbf n \\cdot x \\ , \\
          \\min_{x \\in A} \\mathbf n \\cdot x - \\max_{y \\in B} \\mathbf n \\cdot y \\big),

mm, over those unit axes: ``phi > 0`` apart (a lower bound of their distance), ``phi = 0``
touching, ``phi < 0`` interpenetrating (then ``-phi`` is the penetration depth). Pairs checked:
bodies that share no fold line (non-adjacent) and are apart in the flat strip (two diagonals that
meet at a corner join their outer bodies at a point: the silicone there deforms, it is not a
contact). Adjacent bodies are kept apart by the joint limits (the transverse fold).

When an equilibrium interpenetrates, :func:`constrained_equilibrium` finds the constrained one:
the minimum of the potential energy among contact-free shapes, bodies touching.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _kernel
from ._arrays import EPS, as_float_array, cross3, frozen
from ._errors import InputError
from ._geometry_cache import geometry_cache
from ._lazy import lazy_getattr
from .geometry import Element, as_axes
from .kinematics import FrozenShape, _check_frozen, _poses, cases_shape

if TYPE_CHECKING:
    from ._contact_jit import CheckTables

__all__ = ["body_separation", "contact_pairs", "CONTACT_TOL"]

#: Separation (mm, relative to the element's length) within which two bodies count as touching.
CONTACT_TOL = 1e-7


@dataclass(frozen=True)
class _Slabs:
    """Reference geometry of the bodies of one axis selection (each body's own frame), stacked:
    each body's rows padded to the longest by repeating its last one (a repeated vertex, face
    normal or edge changes no projection's minimum or maximum and no separation), so that
    :func:`_separations` takes every pair at once. Arrays read-only."""

    vertices: NDArray[np.float64]  # (N + 1, 2k, 3): the 2k vertices of each body
    normals: NDArray[np.float64]  # (N + 1, k + 2, 3): face normals
    edges: NDArray[np.float64]  # (N + 1, k + 1, 3): edge directions
    pairs: tuple[tuple[int, int], ...]  # the pairs checked
    centre: NDArray[np.float64]  # (N + 1, 3) bounding-sphere centres
    radius: NDArray[np.float64]  # (N + 1,) bounding-sphere radii
    #: The checked pairs' bodies a, b (P,) each, their columns in :func:`_all_pairs` and both
    #: bodies of each pair (P, 2).
    pair_index: tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]
    #: vertices, normals and edges padded alike to the rows of the element's largest slab (the
    #: same sets; :func:`_wide_rows`), and which columns of :func:`_all_pairs` are checked
    #: (P_all,): what :func:`_numpy_pairs` stacks to take cases of several axis selections at
    #: once (none, size 0, where a table would not fit).
    wide: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]


def _wide_rows(element: Element) -> tuple[int, int, int]:
    """Rows of vertices, face normals and edges of the element's largest slab (2k, k + 1, k + 1
    for a polygon of k corners: the body table's, :func:`_body_table`)."""
    k = _body_table(element)[0].shape[3] // 2
    return 2 * k, k + 1, k + 1


def _padded(x: NDArray[np.float64], k: int) -> NDArray[np.float64]:
    """Body rows (B, k_0, 3) padded to (B, k, 3) with copies of each body's last row."""
    return frozen(np.concatenate([x, np.repeat(x[:, -1:], k - x.shape[1], axis=1)], axis=1))


def _stacked(parts: list[NDArray[np.float64]]) -> NDArray[np.float64]:
    """Arrays (k_i, 3) as one (len(parts), max k_i, 3), each padded with copies of its last row."""
    k = max(len(p) for p in parts)
    out = np.stack([np.concatenate([p, np.repeat(p[-1:], k - len(p), axis=0)]) for p in parts])
    return frozen(out)


def _slab(
    poly: NDArray[np.float64], half: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    k = len(poly)
    top = np.column_stack([poly, np.full(k, half)])
    bottom = np.column_stack([poly, np.full(k, -half)])
    d = np.roll(poly, -1, axis=0) - poly
    d3 = np.column_stack([d, np.zeros(k)])
    side = np.column_stack([d[:, 1], -d[:, 0], np.zeros(k)])
    side /= np.linalg.norm(side, axis=1, keepdims=True)
    normals = np.vstack([[0.0, 0.0, 1.0], side])  # the bottom normal is the top's, reversed
    edges = np.vstack([d3 / np.linalg.norm(d3, axis=1, keepdims=True), [0.0, 0.0, 1.0]])
    return np.vstack([top, bottom]), normals, edges


@geometry_cache(maxsize=512)
def _slabs(element: Element, axes: tuple[int, ...]) -> _Slabs:
    from .outlines import body_outlines

    polys = body_outlines(element, np.array(axes))
    half = 0.5 * element.thickness
    parts = [_slab(p, half) for p in polys]
    verts, normals, edges = (_stacked([p[i] for p in parts]) for i in range(3))
    n = len(polys)
    candidates = [(a, b) for a in range(n) for b in range(a + 2, n)]
    eye = np.broadcast_to(np.eye(4), (1, n, 4, 4))
    centre = frozen(np.array([p[0].mean(axis=0) for p in parts]))
    reach = [np.linalg.norm(p[0] - c, axis=1).max() for p, c in zip(parts, centre, strict=True)]
    radius = frozen(np.array(reach))
    index = _index(candidates, n)
    wide = (verts, normals, edges, np.zeros(0, dtype=bool))  # (none: size 0)
    flat = _Slabs(verts, normals, edges, tuple(candidates), centre, radius, index, wide)
    gap = _separations(flat, eye)[0]
    tol = _flat_tol(element)
    pairs = tuple(p for p, g in zip(candidates, gap, strict=True) if g > tol)
    index = _index(pairs, n)
    checked = np.zeros(len(candidates), dtype=bool)
    checked[index[2]] = True
    rows = _wide_rows(element)
    fits = all(x.shape[1] <= k for x, k in zip((verts, normals, edges), rows, strict=True))
    if fits:
        wide = (_padded(verts, rows[0]), _padded(normals, rows[1]), _padded(edges, rows[2]), frozen(checked))
    return _Slabs(verts, normals, edges, pairs, centre, radius, index, wide)


def _index(
    pairs: list[tuple[int, int]] | tuple[tuple[int, int], ...], n_bodies: int
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """The pairs' bodies a, b (P,) each, their columns in :func:`_all_pairs` and the pairs
    (P, 2), read-only."""
    ab = np.array(pairs, dtype=np.int64).reshape(-1, 2)
    a_idx, b_idx = ab.T.copy()
    return frozen(a_idx), frozen(b_idx), frozen(_pair_column(a_idx, b_idx, n_bodies)), frozen(ab)


def _axis_gaps(
    axes: NDArray[np.float64], vab: NDArray[np.float64], axis: NDArray[np.bool_] | None = None
) -> NDArray[np.float64]:
    """Largest gap between the projections of two vertex sets, ``vab`` (..., 2V, 3) the V of the
    first then the V of the second, over candidate axes (..., A, 3); an axis of length below 0.5
    (a parallel pair's edge cross) is none. ``axis`` (..., A): which are axes, where the caller
    knows it (None: every one)."""
    proj = np.einsum("...ak,...vk->...av", axes, vab)  # (both sets in one product: the same sums)
    proj = proj.reshape(proj.shape[:-1] + (2, -1))
    # (the ufuncs' reductions called directly: ndarray.min and max reach them through Python)
    low, high = np.minimum.reduce(proj, -1), np.maximum.reduce(proj, -1)  # (..., A, 2)
    gap = np.maximum(low[..., 1] - high[..., 0], low[..., 0] - high[..., 1])
    return np.maximum.reduce(gap if axis is None else np.where(axis, gap, -np.inf), -1)


def _norm(x: NDArray[np.float64], keepdims: bool = False) -> NDArray[np.float64]:
    """``np.linalg.norm(x, axis=-1, keepdims=keepdims)`` for real x, by the sum it computes there
    (the same bits) without its dispatch: the separating-axis test takes tiny arrays."""
    sq = x * x
    return np.sqrt(np.add.reduce(sq, axis=-1, keepdims=True) if keepdims else np.add.reduce(sq, axis=-1))


#: Pair rows (cases times pairs) :func:`_separations` takes at once (a long element's pairs in
#: blocks of this many too): its temporaries stay some MB.
_SEPARATION_BLOCK = 2048


def _separations(slabs: _Slabs, bodies: NDArray[np.float64], close: float = 1e-3) -> NDArray[np.float64]:
    """phi of every checked pair for M cases of one axis selection: bodies (M, N + 1, 4, 4).

    The face normals are tried first; only where none separates (by more than the contact
    tolerance) are the edge-edge axes added. A separating face axis proves the pair apart, and
    the full set of axes gives the exact separation where it matters (touching or overlapping).
    Every pair of a block of cases at once (the same products and sums per element as one pair
    at a time: the same bits).
    """
    tables = (slabs.vertices, slabs.normals, slabs.edges)
    return _blocks(tables, slabs.pair_index[3], bodies, close, None)


def _blocks(
    tables: tuple[NDArray[np.float64], ...], ab: NDArray[np.int64], bodies: NDArray[np.float64],
    close: float, checked: NDArray[np.bool_] | None,
) -> NDArray[np.float64]:  # fmt: skip
    """:func:`_separations` of the pairs ``ab`` (P, 2) over the slab tables (vertices, normals,
    edges; each (N + 1, K, 3), or (M, N + 1, K, 3) case by case), in blocks of
    :data:`_SEPARATION_BLOCK` pair rows; ``checked`` (M, P): the pairs whose edge axes are tried
    (None: every one)."""
    m, p_all = bodies.shape[0], ab.shape[0]
    out = np.empty((m, p_all))
    if not p_all:
        return out
    rows, cols = max(1, _SEPARATION_BLOCK // p_all), min(p_all, _SEPARATION_BLOCK)
    if 0 < m <= rows and p_all <= cols:  # (one block: the common case)
        return _block_separations(tables, bodies, ab, close, checked)
    per_case = tables[0].ndim == 4
    for lo in range(0, m, rows):
        r = slice(lo, lo + rows)
        part_tables = tuple(t[r] for t in tables) if per_case else tables
        for p in range(0, p_all, cols):  # (more than one block of pairs: a long element)
            c = slice(p, p + cols)
            part_checked = None if checked is None else checked[r, c]
            out[r, c] = _block_separations(part_tables, bodies[r], ab[c], close, part_checked)
    return out


def _block_separations(
    tables: tuple[NDArray[np.float64], ...], bodies: NDArray[np.float64], ab: NDArray[np.int64], close: float,
    checked: NDArray[np.bool_] | None,
) -> NDArray[np.float64]:  # fmt: skip
    """:func:`_blocks` of a block of cases (M, P) over the pairs ``ab`` (P, 2)."""
    m, p = bodies.shape[0], ab.shape[0]
    vertices, normals, edges = tables
    turn = "mbij,bkj->mbki" if vertices.ndim == 3 else "mbij,mbkj->mbki"  # (the same sums)
    R = bodies[..., :3, :3]
    placed = np.einsum(turn, R, vertices) + bodies[:, :, None, :3, 3]
    turned = np.einsum(turn, R, normals)
    vab = placed[:, ab].reshape(m, p, -1, 3)  # (M, P, 2V, 3): a's vertices, then b's
    faces = turned[:, ab].reshape(m, p, -1, 3)  # a's face normals, then b's
    # Finite poses turn the unit face normals into unit axes (the chain's rotations are
    # orthonormal, a frozen reference's are checked so): every face is an axis, and an edge cross
    # is one exactly where its length before normalising was (the test of _axis_gaps, not made
    # again). Non-finite poses take that test itself.
    finite = bool(np.logical_and.reduce(np.isfinite(R), None))
    gap = _axis_gaps(faces, vab, None if finite else _norm(faces) > 0.5)
    near = gap <= close
    mi, pi = np.nonzero(near if checked is None else near & checked)
    if mi.size:
        turned_e = np.einsum(turn, R, edges)  # (every body's: the same products)
        ea, eb = turned_e[mi, ab[pi, 0]], turned_e[mi, ab[pi, 1]]
        cross = cross3(ea[:, :, None, :], eb[:, None, :, :]).reshape(mi.size, -1, 3)
        norm = _norm(cross, keepdims=True)
        some = norm > 1e3 * EPS
        cross = np.where(some, cross / np.maximum(norm, EPS), 0.0)  # parallel: none
        edge = _axis_gaps(cross, vab[mi, pi], some[..., 0] if finite else _norm(cross) > 0.5)
        if mi.size == gap.size:  # (every pair of every case, in C order: exact phi)
            return np.maximum(gap, edge.reshape(gap.shape))
        gap[mi, pi] = np.maximum(gap[mi, pi], edge)
    return gap


def contact_pairs(element: Element, axes: ArrayLike) -> tuple[tuple[int, int], ...]:
    """The body pairs (a, b), a < b, checked for contact for one axis selection (N,)."""
    ax = as_axes(element, axes)
    if ax.ndim != 1:
        raise InputError(f"contact_pairs takes one axis selection, shape (N,), got shape {ax.shape}")
    return _slabs(element, tuple(int(a) for a in ax)).pairs


@lru_cache(maxsize=64)
def _all_pairs(n_bodies: int) -> NDArray[np.int64]:
    """Every pair (a, b) of non-adjacent bodies, a < b - 1, shape (P, 2), in a fixed order (by
    a, then b; :func:`_pair_column` gives a pair's row). Cached, so not to be written to (left
    writable: Numba types a read-only array apart, which would compile the kernels again)."""
    a, b = np.triu_indices(n_bodies, k=2)
    return np.stack([a, b], axis=-1).astype(np.int64)


def _pair_column(a: NDArray[np.int64], b: NDArray[np.int64], n_bodies: int) -> NDArray[np.int64]:
    """Rows of pairs (a, b), a < b - 1, in :func:`_all_pairs`: the pairs of every a' < a come
    first, n_bodies - 2 - a' of them, then b - a - 2 of a's own."""
    return a * (n_bodies - 2) - a * (a - 1) // 2 + b - a - 2


#: Self-contact is checked for elements of at most this many segments: the check visits every
#: pair of non-adjacent bodies, (N - 1) N / 2 of them, and a case's result carries the
#: (N + 1, N + 1) touching matrix.
MAX_CONTACT_SEGMENTS = 200


def check_contact_size(element: object) -> None:
    """Raise InputError for an element too long for the self-contact check."""
    if isinstance(element, Element) and element.n_segments > MAX_CONTACT_SEGMENTS:
        n = element.n_segments
        raise InputError(
            f"self_contact: checked for elements of at most {MAX_CONTACT_SEGMENTS} segments; this one "
            f"has {n} ({(n - 1) * n // 2:,} body pairs to check per case): pass self_contact=False "
            "for the paper's model, in which bodies may pass through each other"
        )


#: Face-axis gap (mm) below which the edge-edge axes are tried too: phi is exact below it.
_CLOSE = 1e-3
#: Bodies whose |phi| is at most this many CONTACT_TOL of the length count as touching
#: (``Equilibrium.touching``); :func:`pair_separations` is exact up to there.
TOUCH_FACTOR = 1e3


def touching_tol(element: Element) -> float:
    """|phi| (mm) up to which two bodies count as touching: ``TOUCH_FACTOR * CONTACT_TOL *
    length``. The non-exact :func:`pair_separations` gives the separating-axis value wherever phi
    is at most this (not only a lower bound), so every backend and batch size names the same
    pairs touching."""
    return TOUCH_FACTOR * CONTACT_TOL * element.length


#: Cases from which the check runs compiled under the "auto" backend.
AUTO_COMPILED_CASES = 64


def _numpy_pairs(
    element: Element, ax: NDArray[np.int64], bodies: NDArray[np.float64], exact: bool
) -> NDArray[np.float64]:
    """phi (M, P) over :func:`_all_pairs` by the NumPy separating-axis test, grouped by axis key."""
    n = element.n_segments
    out = np.full((ax.shape[0], _all_pairs(n + 1).shape[0]), np.inf)
    margin = touching_tol(element)
    groups = _axis_groups(element, ax)
    slabs_g = [_slabs(element, tuple(int(a) for a in ax_g)) for _, ax_g in groups]
    if len(groups) > 1 and all(sl.wide[3].size for sl in slabs_g):
        return _merged_pairs(element, groups, slabs_g, bodies, exact, out)
    for (rows, _), slabs in zip(groups, slabs_g, strict=True):
        if not slabs.pairs:
            continue
        # (one group: every row, in order; the chain's bodies are C-ordered, as a copy would be)
        whole = len(groups) == 1 and bodies.flags.c_contiguous
        T = bodies if whole else bodies[rows]
        a_idx, b_idx, columns, _ = slabs.pair_index
        if exact:  # every case goes on to the separating-axis test
            sep = _separations(slabs, T, np.inf)
        else:
            # Bounding spheres first: only cases where some checked pair's spheres overlap go on
            # to the separating-axis test; the others are apart by at least the spheres' gap.
            c = np.einsum("mbij,bj->mbi", T[..., :3, :3], slabs.centre) + T[..., :3, 3]
            gap = np.linalg.norm(c[:, a_idx] - c[:, b_idx], axis=-1)
            gap = gap - slabs.radius[a_idx] - slabs.radius[b_idx]
            near = (gap <= margin).any(-1)
            sep = gap.copy()
            if near.any():
                sep[near] = _separations(slabs, T[near], max(_CLOSE, margin))
        if whole:
            out[:, columns] = sep
        else:
            out[np.ix_(rows, columns)] = sep
    return out


def _merged_pairs(
    element: Element, groups: list[tuple[NDArray[np.intp], NDArray[np.int64]]], slabs_g: list[_Slabs],
    bodies: NDArray[np.float64], exact: bool, out: NDArray[np.float64],
) -> NDArray[np.float64]:  # fmt: skip
    """:func:`_numpy_pairs` of the cases of several axis groups at once (``out`` (M, P_all) of
    +inf, filled): each case's slab tables (:attr:`_Slabs.wide`) and checked pairs stacked, every
    pair of :func:`_all_pairs` taken (the same sums and extremes per pair as group by group: the
    same phi), the unchecked ones left +inf."""
    m = bodies.shape[0]
    group = np.empty(m, dtype=np.intp)
    for g, (rows, _) in enumerate(groups):
        group[rows] = g
    tables = tuple(np.asarray(np.stack([sl.wide[i] for sl in slabs_g])[group], np.float64) for i in range(3))
    checked = np.stack([sl.wide[3] for sl in slabs_g])[group]  # (M, P_all)
    ab = _all_pairs(element.n_segments + 1)
    rows = np.arange(m)
    tol = touching_tol(element)
    if not exact:
        # Bounding spheres first (as :func:`_numpy_pairs`), over the checked pairs only.
        centre = np.stack([sl.centre for sl in slabs_g])[group]
        radius = np.stack([sl.radius for sl in slabs_g])[group]
        c = np.einsum("mbij,mbj->mbi", bodies[..., :3, :3], centre) + bodies[..., :3, 3]
        a_idx, b_idx = ab[:, 0], ab[:, 1]
        gap = np.linalg.norm(c[:, a_idx] - c[:, b_idx], axis=-1)
        gap = gap - radius[:, a_idx] - radius[:, b_idx]
        out[...] = np.where(checked, gap, np.inf)
        rows = np.flatnonzero((out <= tol).any(-1))
        if not rows.size:
            return out
        bodies, tables, checked = bodies[rows], tuple(t[rows] for t in tables), checked[rows]
    close = np.inf if exact else max(_CLOSE, tol)
    sep = _blocks(tables, ab, bodies, close, checked)
    out[rows] = np.where(checked, sep, np.inf)
    return out


def _axis_groups(element: Element, ax: NDArray[np.int64]) -> list[tuple[NDArray[np.intp], NDArray[np.int64]]]:
    """The cases (M, N) grouped by their fold lines' geometry: (rows, axes of the group's first
    case) per group; one case is its own group (no sorting of keys), no case none."""
    if ax.shape[0] <= 1:
        return [(np.zeros(1, dtype=np.intp), ax[0])] if ax.shape[0] else []
    ids = _geometric_axes(element, ax)
    base = int(element.axis_table.shape[1])  # (ids below the axis count)
    if base ** ids.shape[1] < 2**62:  # each row's ids as the digits of one integer: a 1-D unique
        code = ids @ base ** np.arange(ids.shape[1], dtype=np.int64)
        _, first, inverse = np.unique(code, return_index=True, return_inverse=True)
    else:
        _, first, inverse = np.unique(ids, axis=0, return_index=True, return_inverse=True)
    # Each group's rows in increasing order (a stable sort of the group numbers).
    rows = np.split(
        np.argsort(inverse.reshape(-1), kind="stable"), np.cumsum(np.bincount(inverse.reshape(-1)))[:-1]
    )
    return [(r, ax[f]) for r, f in zip(rows, first, strict=True)]


@geometry_cache(maxsize=64)
def _line_ids(element: Element) -> tuple[NDArray[np.int64], tuple[NDArray[np.float64], ...]]:
    """The fold lines by their geometry: per segment, an id (N, C) for each axis index (equal
    angles, equal id: an element that lists one line many times, each with its own stiffness, has
    few distinct slabs) and the distinct angles."""
    n = element.n_segments
    ids = np.zeros(element.axis_table.shape[:2], dtype=np.int64)
    angles = []
    for i in range(n):
        k = int(element.n_candidates[i]) + 1
        uniq, inv = np.unique(element.fold_angles[i, :k], return_inverse=True)
        ids[i, :k] = inv.reshape(-1)
        angles.append(uniq)
    return ids, tuple(angles)


def _geometric_axes(element: Element, ax: NDArray[np.int64]) -> NDArray[np.int64]:
    """Axis indices (..., N) as line ids of :func:`_line_ids`."""
    return _line_ids(element)[0][np.arange(element.n_segments), ax]


@geometry_cache(maxsize=64)
def _body_table(element: Element) -> tuple[NDArray[np.float64] | NDArray[np.int64], ...]:
    """Slab geometry of body b for every pair of fold lines bounding it, for the compiled check:
    vertices (B, C, C, K, 3) and their count, face normals and count, edge directions and count,
    bounding-sphere centre (B, C, C, 3) and radius (B, C, C); indexed [b, proximal line's id,
    distal line's id] (:func:`_line_ids`; 0 where the body has no such line)."""
    from .outlines import _clip, _distal_normal, _strip_rectangle

    n = element.n_segments
    lines = _line_ids(element)[1]
    c = max(len(a) for a in lines)
    half = 0.5 * element.thickness
    rect = _strip_rectangle(element)
    q = element.joint_points[:, :2]
    parts: dict[tuple[int, int, int], tuple[NDArray[np.float64], ...]] = {}
    for b in range(n + 1):
        for a0 in range(len(lines[b - 1]) if b > 0 else 1):
            for a1 in range(len(lines[b]) if b < n else 1):
                angles = (lines[b - 1][a0] if b > 0 else 0.0, lines[b][a1] if b < n else 0.0)
                if not np.all(np.isfinite(angles)):
                    continue
                poly = rect
                if b > 0:
                    poly = _clip(poly, q[b - 1], _distal_normal(float(angles[0])))
                if b < n:
                    poly = _clip(poly, q[b], -_distal_normal(float(angles[1])))
                if len(poly) >= 3:
                    parts[(b, a0, a1)] = _slab(poly, half)
    k = max((len(v[0]) for v in parts.values()), default=1)
    V = np.zeros((n + 1, c, c, k, 3))
    Nr = np.zeros((n + 1, c, c, k, 3))
    Ed = np.zeros((n + 1, c, c, k, 3))
    nv, nn, ne = (np.zeros((n + 1, c, c), dtype=np.int64) for _ in range(3))
    cen = np.zeros((n + 1, c, c, 3))
    rad = np.zeros((n + 1, c, c))
    for (b, a0, a1), (verts, normals, edges) in parts.items():
        V[b, a0, a1, : len(verts)] = verts
        Nr[b, a0, a1, : len(normals)] = normals
        Ed[b, a0, a1, : len(edges)] = edges
        nv[b, a0, a1], nn[b, a0, a1], ne[b, a0, a1] = len(verts), len(normals), len(edges)
        cen[b, a0, a1] = verts.mean(axis=0)
        rad[b, a0, a1] = np.linalg.norm(verts - cen[b, a0, a1], axis=1).max()
    return V, nv, Nr, nn, Ed, ne, cen, rad


def _flat_tol(element: Element) -> float:
    """Separation (mm) at which two bodies count as meeting in the flat strip."""
    return 1e3 * EPS * (1.0 + element.length)


@geometry_cache(maxsize=64)
def _flat_gaps(element: Element) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The separation of every pair in the flat strip by the fold lines of both bodies (pairs
    that meet there are not checked, :func:`contact_pairs`), and the reach of every joint: the
    largest distance (mm) from its fold-line point to any point of the strip distal of it, so
    that turning joint i by an angle moves those points by at most angle * reach (the strip does
    not stretch: a point's distance from the joint is at most its distance along the strip)."""
    from . import _contact_jit

    gaps = _contact_jit.flat_pairs(
        _body_table(element), _all_pairs(element.n_segments + 1), _flat_tol(element)
    )
    x0 = element.boundaries[:-1]
    corner = np.hypot(element.length - x0, 0.5 * element.width + np.abs(element.joint_points[:, 1]))
    reach = corner + element.thickness  # off the mid-plane too
    return gaps, np.ascontiguousarray(reach)


#: The last element checked, its tables and its :class:`_OneCheck` (None until a single compiled
#: check asks for it), one tuple (replaced whole, so threads never see an element with another's
#: tables): a loop of single cases on one element finds them by identity, without hashing the
#: element (microseconds) for the cache of :func:`_build_tables`. (Not kept with the element: its
#: pickle, sent to a worker, would carry the tables, (N - 1) N / 2 pairs of them.)
_last_tables: tuple[Any, Any, Any] = (None, None, None)


def _check_tables(element: Element) -> CheckTables:
    """The element's arrays of the compiled check (:func:`_build_tables`)."""
    global _last_tables
    last = _last_tables
    if last[0] is element:
        tables: CheckTables = last[1]
        return tables
    tables = _build_tables(element)
    _last_tables = (element, tables, None)
    return tables


@geometry_cache(maxsize=64)
def _build_tables(element: Element) -> CheckTables:
    """The element's arrays of the compiled check, contiguous, in one tuple
    (:class:`selaxis._contact_jit.CheckTables`): built once per element, so that a call of the
    check passes them as they are (a single case pays microseconds)."""
    from . import _contact_jit

    n = element.n_segments
    W, W2 = element.axis_hat_tables
    gaps, reach = _flat_gaps(element)
    return _contact_jit.CheckTables._make((
        np.ascontiguousarray(_line_ids(element)[0]), np.ascontiguousarray(W), np.ascontiguousarray(W2),
        np.ascontiguousarray(element.joint_points), *_body_table(element), _all_pairs(n + 1), gaps,
        reach, _flat_tol(element), np.zeros((1, n, 3, 3)),
    ))  # fmt: skip


def check_kind(backend: str | None, cases: int) -> str:
    """ "compiled" or "numpy": the contact check for ``cases`` cases under ``backend``."""
    wanted = _kernel.check_backend(backend)
    if wanted == "compiled" or (
        wanted == "auto" and cases >= AUTO_COMPILED_CASES and _kernel.compiled_available()
    ):
        return "compiled"
    return "numpy"


#: The compiled check is loaded in this process (then it stays loaded; see :func:`_check_warm`).
_warm = False


def verdict_kind(backend: str | None, cases: int) -> str:
    """ "compiled" or "numpy": the check for ``cases`` cases whose answer is which pairs
    interpenetrate and which touch (the non-exact :func:`pair_separations`): as
    :func:`check_kind`, and compiled for a few cases too under "auto" where the compiled check is
    already loaded in this process (no import of Numba, no compile; 5-10 us for a case instead of
    the NumPy check's few hundred). Either kind gives the same answer (below
    :func:`touching_tol` both are the separating-axis value; tests/test_statics_single.py), so
    which one ran never shows in a result. Not for exact phi (the contact solve's own kind)."""
    wanted = _kernel.check_backend(backend)  # (read once: $SELAXIS_BACKEND where backend is None)
    if wanted == "auto" and cases < AUTO_COMPILED_CASES:  # (check_kind's "numpy")
        return "compiled" if _check_warm() else "numpy"
    return check_kind(wanted, cases)


def _check_warm() -> bool:
    """Whether the compiled check has run in this process (so a call costs no import, no load)."""
    global _warm
    if not _warm:
        import sys

        jit = sys.modules.get("selaxis._contact_jit")
        _warm = jit is not None and bool(jit.run_serial.signatures)
    return _warm


def interpenetrating(
    element: Element,
    ax_f: NDArray[np.int64],
    th_f: NDArray[np.float64],
    fz_f: FrozenShape | None,
    kind: str | None = None,
) -> NDArray[np.bool_]:
    """Which flat validated rows (M, N) pass bodies through each other (beyond ``CONTACT_TOL``
    of the length), shape (M,): ``(pair_separations(...) < -CONTACT_TOL * length).any(-1)``.
    ``kind`` as :func:`pair_separations`; None: a yes/no answer, so a few cases take the
    compiled check where it is already loaded in this process (no import of Numba, no
    compile), NumPy otherwise. The compiled verdict stops at a case's first interpenetrating
    pair and at a pair's first axis that separates by more than ``-CONTACT_TOL * length``: the
    same answer, as phi is the maximum over the axes."""
    if kind is None:
        kind = verdict_kind(None, ax_f.shape[0])  # a yes/no verdict: the same answer on either
    limit = -CONTACT_TOL * element.length
    if kind == "compiled":
        from . import _contact_jit

        rot = None if fz_f is None else np.broadcast_to(fz_f.rotations, ax_f.shape + (3, 3))
        # (close: a pair's test returns at a gap >= limit before that matters)
        return _contact_jit.check(ax_f, th_f, rot, _check_tables(element), 0.0, np.inf, limit, True)[1]
    sep = pair_separations(element, ax_f, th_f, fz_f, kind=kind)
    return np.asarray((sep < limit).any(-1))


def pair_separations(
    element: Element,
    ax_f: NDArray[np.int64],
    th_f: NDArray[np.float64],
    fz_f: FrozenShape | None,
    *,
    exact: bool = False,
    kind: str = "numpy",
) -> NDArray[np.float64]:
    """phi (mm) of every pair of :func:`_all_pairs` for flat validated rows (M, N), shape (M, P).

    ``+inf`` for pairs not checked (joined at a corner in the flat strip). Pairs whose bounding
    spheres are apart by more than :func:`touching_tol` get a lower bound of phi (the spheres'
    gap, or the compiled check's bound from the flat strip) unless ``exact``; wherever phi is at
    most ``max(1e-3 mm, touching_tol)`` (and everywhere with ``exact``) it is the separating-axis
    value, so that which pairs touch does not depend on ``kind``. ``kind`` is "numpy" or
    "compiled" (:mod:`selaxis._contact_jit`).
    """
    if kind == "compiled":
        from . import _contact_jit

        tt = touching_tol(element)
        margin, close = (np.inf, np.inf) if exact else (tt, max(_CLOSE, tt))
        rot = None if fz_f is None else np.broadcast_to(fz_f.rotations, ax_f.shape + (3, 3))
        return _contact_jit.check(ax_f, th_f, rot, _check_tables(element), margin, close, np.inf, False)[0]
    bodies = _poses(element, ax_f, th_f, fz_f).bodies
    return _numpy_pairs(element, ax_f, bodies, exact)


def touching_apart(
    element: Element, ax: NDArray[np.int64], th: NDArray[np.float64], kind: str
) -> NDArray[np.bool_] | None:
    """Which bodies touch, (N + 1, N + 1), for one validated case ``ax``, ``th`` (N,) from the
    flat reference, checked by ``kind`` (:func:`verdict_kind`); None where some interpenetrate
    (then the contact solve has work to do). The test and the matrix of
    :func:`selaxis.contact.checked_result`, without the batch machinery of many cases: the
    compiled kind calls the check's kernel with the operands :func:`_one_check` keeps with the
    element (the non-exact :func:`pair_separations`' own, so the same phi)."""
    if kind != "compiled":
        sep = pair_separations(element, ax[None], th[None], None, kind=kind)
        limit, tol = -CONTACT_TOL * element.length, touching_tol(element)
        return _touching_of(element, sep, sep.min(initial=np.inf), limit, tol)
    one = _one_check(element)
    sep = np.empty((1, one.pairs))
    if one.pairs:
        unused = np.zeros(1, dtype=bool)  # (the verdicts: not asked for)
        one.run(_case_operand(ax, np.int64), _case_operand(th, np.float64), *one.operands, sep, unused)
    # (a few pairs: Python's min of the list is quicker than NumPy's reduction, and the same value)
    low = min(sep[0].tolist(), default=np.inf) if one.pairs <= 64 else sep.min()
    return _touching_of(element, sep, low, one.limit, one.tol)


def _touching_of(
    element: Element, sep: NDArray[np.float64], low: float, limit: float, tol: float
) -> NDArray[np.bool_] | None:
    """:func:`touching_apart` of one case's non-exact pair separations ``sep`` (1, P) and their
    minimum ``low``: None below the interpenetration ``limit`` (mm), else which bodies touch
    (:func:`touching_matrix`; none where ``low`` exceeds the touching tolerance ``tol``)."""
    if low < limit:
        return None
    if low > tol:  # the common case: no pair near, nothing touches
        n_b = element.n_segments + 1
        return np.zeros((n_b, n_b), dtype=bool)
    return touching_matrix(element, sep)[0]


def _case_operand(a: NDArray[Any], dtype: type) -> NDArray[Any]:
    """One case's row ``a`` (N,) as a (1, N) operand of the compiled check: a view where ``a`` is
    already C-contiguous, aligned, writeable and of ``dtype`` (the single call's own arrays),
    else a copy (:func:`selaxis._contact_jit._operand`)."""
    if a.dtype.type is dtype and a.flags.carray:
        return a[None]
    return np.require(a[None], dtype=dtype, requirements=("C", "W"))


#: The verdict the compiled solve-and-check of one case (:func:`selaxis._single_jit.solve_checked`)
#: writes after its output row: no bodies touch, some touch, some interpenetrate (the contact
#: solve has work to do), or the check gave a NaN (the case is checked again by
#: :func:`touching_apart`, whose answer that is); a NaN there: some value of the row is not
#: finite, and the shape was not checked. (That module compiles its own copy of these values,
#: which a test keeps equal to these.)
APART, TOUCHING, INTERPENETRATING, UNCHECKED = 0.0, 1.0, 2.0, 3.0


class _OneCheck(NamedTuple):
    """What the compiled check of one case needs besides the case (:func:`touching_apart`)."""

    run: Any  # the serial kernel, selaxis._contact_jit.run_serial
    operands: tuple[Any, ...]  # its arguments between the case's rows and the outputs
    pairs: int  # P
    limit: float  # phi (mm) below which a pair interpenetrates: -CONTACT_TOL * length
    tol: float  # touching_tol
    #: The same operands packed into one float and one int array (:func:`_packed_check`), for
    #: the one compiled call that solves a case and checks it (:mod:`selaxis._single_jit`).
    floats: NDArray[np.float64]
    ints: NDArray[np.int64]


def _one_check(element: Element) -> _OneCheck:
    """The element's :class:`_OneCheck`, built at its first single compiled check and kept with
    its tables (``_last_tables``): the operands of :func:`pair_separations`' compiled, non-exact
    call (no frozen reference), in :func:`selaxis._contact_jit._run`'s order, so a call passes
    them as they are."""
    global _last_tables
    last = _last_tables
    if last[0] is element and last[2] is not None:
        one: _OneCheck = last[2]
        return one
    from . import _contact_jit

    tables = _check_tables(element)
    tt = touching_tol(element)
    operands = (tables.no_frozen, 0, *tables[:-1], tt, max(_CLOSE, tt), np.inf, False)
    _contact_jit.announce(_contact_jit.run_serial, 4, "the contact check")  # before a first compile
    floats, ints = _packed_tables(element)
    one = _OneCheck(
        _contact_jit.run_serial, operands, tables.pairs.shape[0], -CONTACT_TOL * element.length, tt, floats,
        ints,
    )  # fmt: skip
    _last_tables = (element, tables, one)
    return one


@geometry_cache(maxsize=64)
def _packed_tables(element: Element) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """The element's :func:`_packed_check` with the non-exact check's values (those of
    :func:`pair_separations`' compiled call), built once per geometry."""
    tables = _check_tables(element)
    tt = touching_tol(element)
    return _packed_check(
        tables, (tables.flat_tol, tt, max(_CLOSE, tt), np.inf, -CONTACT_TOL * element.length, tt)
    )


def _packed_check(
    tables: CheckTables, head: tuple[float, ...]
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """The check's tables of one element in two flat arrays, the layout
    :func:`selaxis._single_jit.solve_checked` unpacks: the floats ``head`` (flat_tol, margin,
    close, stop, the interpenetration limit, the touching tolerance), then W, W2, q, V, Nr, Ed,
    cen, rad, flat_gap, reach and zeros standing for the frozen rotations (N, 3, 3), each
    C-ordered; the ints N, C + 1, B, C, K, P, 0 (no frozen reference), 0 (phi, not a yes/no
    verdict), then ids, nv, nn, ne, pairs. Two operands instead of seventeen: a call pays the
    dispatcher per argument."""
    t = tables
    n, c1 = t.ids.shape
    b, c, _, k, _ = t.V.shape
    p = t.pairs.shape[0]
    ints = np.concatenate(
        [np.array([n, c1, b, c, k, p, 0, 0])] + [np.ravel(a) for a in (t.ids, t.nv, t.nn, t.ne, t.pairs)]
    ).astype(np.int64)
    floats = np.concatenate(
        [np.array(head, dtype=np.float64)]
        + [np.ravel(a) for a in (t.W, t.W2, t.q, t.V, t.Nr, t.Ed, t.cen, t.rad, t.flat_gap, t.reach)]
        + [np.zeros(n * 9)]
    ).astype(np.float64)
    return floats, ints


def touching_matrix(element: Element, sep: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Which bodies touch, (M, N + 1, N + 1), from the non-exact pair separations ``sep`` (M, P):
    |phi| at most :func:`touching_tol` (the ``touching`` of a result)."""
    return np.abs(_pair_matrix(element, sep)) <= touching_tol(element)


def _pair_matrix(element: Element, pairs: NDArray[np.float64]) -> NDArray[np.float64]:
    """(M, P) pair values as the symmetric (M, N + 1, N + 1) matrix, +inf off the pairs."""
    n_b = element.n_segments + 1
    out = np.full((pairs.shape[0], n_b, n_b), np.inf)
    a, b = _all_pairs(n_b).T
    out[:, a, b] = out[:, b, a] = pairs
    return out


def body_separation(
    element: Element,
    axes: ArrayLike,
    theta: ArrayLike,
    *,
    frozen: FrozenShape | None = None,
    backend: str | None = None,
) -> NDArray[np.float64]:
    """Separation phi (mm) of every pair of bodies, shape (..., N + 1, N + 1), symmetric.

    ``+inf`` for pairs not checked (the same body, adjacent bodies, bodies joined at a corner in
    the flat strip). Positive: apart (a lower bound of the distance: the bounding spheres' gap
    where those are apart); zero: touching; negative: interpenetrating (exact, the separating-
    axis value, wherever phi is at most 1e-3 mm or :func:`touching_tol`).

    Parameters
    ----------
    element : Element
    axes : array_like of int, shape (..., N)
    theta : array_like, shape (..., N)
        Joint angles, rad.
    frozen : FrozenShape, optional
    backend : {"auto", "numpy", "compiled"}, optional
        As for :func:`~selaxis.forward_statics`; "auto" compiles the check (Numba) from 64 cases.
    """
    ax = as_axes(element, axes)
    th = as_float_array(theta, "theta", element.n_segments, "rad")
    fz = _check_frozen(element, frozen)
    batch = cases_shape(ax.shape[:-1], th.shape[:-1], frozen=fz)
    n = element.n_segments
    ax_f = np.broadcast_to(ax, batch + (n,)).reshape(-1, n)
    th_f = np.broadcast_to(th, batch + (n,)).reshape(-1, n)
    fz_f = None if fz is None else fz.flattened(batch)
    kind = check_kind(backend, ax_f.shape[0])
    return _pair_matrix(element, pair_separations(element, ax_f, th_f, fz_f, kind=kind)).reshape(
        batch + (n + 1, n + 1)
    )


# The constrained solver lives in its own module; its public names are importable from here,
# loaded on first use (PEP 562): a shape checked and found apart needs none of its code.
_SOLVER_NAMES = (
    "ContactSolution",
    "EnergyCallback",
    "StaticsContact",
    "checked_result",
    "constrained_equilibrium",
    "contact_constraints",
    "solve_contact",
    "statics_contact",
)
if TYPE_CHECKING:
    from ._contact_solver import (  # noqa: F401
        ContactSolution,
        EnergyCallback,
        StaticsContact,
        checked_result,
        constrained_equilibrium,
        contact_constraints,
        solve_contact,
        statics_contact,
    )
else:  # hidden from mypy, which would otherwise accept any ``contact.<typo>``
    __getattr__ = lazy_getattr(__name__, dict.fromkeys(_SOLVER_NAMES, f"{__package__}._contact_solver"))
