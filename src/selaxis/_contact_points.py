"""Contact points and constraints of the constrained contact solve (:mod:`selaxis._contact_solver`).

For the pairs of bodies near contact, the points where the separating axes meet the slabs
(:func:`_contact_features`: up to ``_SLOTS`` per pair, each with the axis it belongs to), their
gaps at trial angles (:func:`_feature_values`, compiled where the solve is) and the linearised
constraints of a step problem (:func:`contact_constraints`). The NumPy functions are the
reference; the compiled ones (:mod:`selaxis._contact_solve_jit`) repeat their float operations.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._arrays import EPS, cross3
from .contact import (
    _all_pairs,
    _body_table,
    _check_tables,
    _geometric_axes,
    _norm,
)
from .geometry import Element
from .kinematics import FrozenShape, _poses

#: Finite-difference step (rad) of the separations' derivatives.
_FD = 1e-5
#: Pairs closer than this (relative to the element's length) join the working set.
_NEAR = 1e-6
#: Pairs within this (relative to the length) of contact get contact points; the solve needs
#: their separations exact, the others' only as bounds above it (the compiled loop's too).
_RANGE = 1e-2


#: Contact points per pair in the constrained solve.
_SLOTS = 8
#: Separating axes whose gap is within this (relative to the length) of a pair's best tie with it.
_TIE = 1e-9
#: Most choices of tied axes (combinations over a case's touching pairs) one case's step tries.
_CHOICES = 64


@dataclass(frozen=True)
class _Features:
    """The contact features of the constrained solve, slots (R, P, C): a separating axis (type 0
    a face of body a, 1 a face of body b, 2 the cross product of an edge of each; its index, its
    orientation) and a vertex u of a and v of b; ``key`` identifies a slot's feature. ``ties``
    (R, P) counts each pair's separating axes (with orientation) tied with its best within
    ``_TIE`` of the length (1 on a pair without contact points)."""

    valid: NDArray[np.bool_]
    kind: NDArray[np.int64]
    i: NDArray[np.int64]
    j: NDArray[np.int64]
    sign: NDArray[np.float64]
    u: NDArray[np.int64]
    v: NDArray[np.int64]
    key: NDArray[np.int64]
    ties: NDArray[np.int64]


def _body_keys(ax: NDArray[np.int64], n: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Table indices (R, N + 1) of every body: the axes of its proximal and distal fold line."""
    zero = np.zeros(ax.shape[:-1] + (1,), dtype=np.int64)
    return np.concatenate([zero, ax], -1), np.concatenate([ax, zero], -1)


def _place_table(
    table: Any,
    b: Any,
    k0: Any,
    k1: Any,
    R: NDArray[np.float64],
    t: NDArray[np.float64] | None,
) -> NDArray[np.float64]:
    """Rows of a body table ([b, k0, k1], (I, K, 3)) carried by poses R (I, 3, 3) (+ t (I, 3))."""
    x = np.einsum("iab,ikb->ika", R, table[b, k0, k1])
    return x if t is None else x + t[:, None, :]


def _pair_bodies(
    element: Element,
    ax: NDArray[np.int64],
    theta: NDArray[np.float64],
    fz: FrozenShape | None,
    ri: NDArray[np.int64],
    ki: NDArray[np.int64],
) -> tuple[tuple[Any, Any, Any], tuple[Any, Any, Any], NDArray[np.float64], NDArray[np.float64]]:
    """For pairs ``ki`` of cases ``ri`` (each (I,)): the body-table keys ``(b, k0, k1)`` of both
    bodies of each pair and their poses, (I, 4, 4) each."""
    n = element.n_segments
    bodies = _poses(element, ax, theta, fz).bodies
    k0, k1 = _body_keys(_geometric_axes(element, ax), n)
    pairs = _all_pairs(n + 1)
    a, b = pairs[ki, 0], pairs[ki, 1]
    ka, kb = (a, k0[ri, a], k1[ri, a]), (b, k0[ri, b], k1[ri, b])
    return ka, kb, bodies[ri, a], bodies[ri, b]


def _contact_features(
    element: Element, ax: NDArray[np.int64], theta: NDArray[np.float64], fz: FrozenShape | None,
    phi: NDArray[np.float64], rank: NDArray[np.int64] | None = None, kind: str = "numpy",
) -> _Features:  # fmt: skip
    """For every pair within 1 % of the length of contact (``phi``, (R, P)): its best separating
    axis and the vertices on both sides that come within 1e-4 of the length of the extremes along
    it: the contact points, each a smooth constraint ``n . (y_v - x_u) >= 0`` (one vertex where
    the axis is a face normal of that body, whose support is the face).

    Where several axes tie for the best (``ties``), ``rank`` (R, P) picks the pair's axis among
    them: 0 the best, k the (k+1)-th best of the tied ones (None: the best everywhere).

    Both orderings are stable (equal gaps, equal scores: the lower index first), so that the
    compiled rows (``kind="compiled"``, :func:`selaxis._contact_solve_jit.features`: the same
    float operations in the same order) keep the same slots."""
    # (the compiled kind finds the body table among the check's arrays without hashing the element)
    V, nv, Nr, nn, Ed, ne, _, _ = _check_tables(element)[4:12] if kind == "compiled" else _body_table(element)
    r, p = phi.shape
    k = V.shape[3]
    kf = face_edge_slots(nn, ne)
    Nr, Ed = Nr[..., :kf, :], Ed[..., :kf, :]
    shape = (r, p, _SLOTS)
    ints = [np.zeros(shape, np.int64) for _ in range(6)]
    out = _Features(
        np.zeros(shape, bool), ints[0], ints[1], ints[2], np.ones(shape), ints[3], ints[4], ints[5],
        np.ones((r, p), np.int64),
    )  # fmt: skip
    ri, ki = np.nonzero(np.isfinite(phi) & (phi <= _RANGE * element.length))
    if not ri.size:
        return out
    ka, kb, Ta, Tb = _pair_bodies(element, ax, theta, fz, ri, ki)
    if kind == "compiled" and k * k >= _SLOTS:
        from . import _contact_solve_jit

        pick = np.zeros(len(ri), np.int64) if rank is None else rank[ri, ki]
        ok, kind_, fi, fj, sgn, u, v, ties = _contact_solve_jit.features(
            (V, nv, Nr, nn, Ed, ne), _parallel(element), np.stack(ka, -1), np.stack(kb, -1), Ta, Tb,
            pick, kf, _TIE * element.length, 1e-4 * element.length, _SLOTS,
        )  # fmt: skip
        return _filled(out, (ri, ki), k, ok, kind_, fi, fj, sgn, u, v, ties)
    Ra, Rb = Ta[:, :3, :3], Tb[:, :3, :3]
    xa = _place_table(V, *ka, Ra, Ta[:, :3, 3])
    xb = _place_table(V, *kb, Rb, Tb[:, :3, 3])
    idx, idf = np.arange(k), np.arange(kf)
    ma, mb = idx < nv[ka][:, None], idx < nv[kb][:, None]
    fa, fb = _place_table(Nr, *ka, Ra, None), _place_table(Nr, *kb, Rb, None)
    ea, eb = _place_table(Ed, *ka, Ra, None), _place_table(Ed, *kb, Rb, None)
    cross = cross3(ea[:, :, None, :], eb[:, None, :, :])  # (I, KF, KF, 3)
    norm = _norm(cross)
    m_cross = (idf < ne[ka][:, None])[:, :, None] & (idf < ne[kb][:, None])[:, None, :] & (norm > 1e-6)
    cross = cross / np.maximum(norm, EPS)[..., None]
    axes = np.concatenate([fa, fb, cross.reshape(-1, kf * kf, 3)], 1)  # (I, Q, 3)
    m_axes = np.concatenate([idf < nn[ka][:, None], idf < nn[kb][:, None], m_cross.reshape(-1, kf * kf)], 1)
    big = np.inf
    if nv[ka].min() > 0 and nv[kb].min() > 0:
        # A body's padding rows as copies of its first vertex: the projections' extremes are the
        # real vertices' without masking them (the padding is masked again where it counts).
        xa, xb = np.where(ma[..., None], xa, xa[:, :1]), np.where(mb[..., None], xb, xb[:, :1])
        pa = np.einsum("iqc,ikc->iqk", axes, xa)
        pb = np.einsum("iqc,ikc->iqk", axes, xb)
        gap_pos, gap_neg = pb.min(-1) - pa.max(-1), pa.min(-1) - pb.max(-1)
    else:
        pa = np.einsum("iqc,ikc->iqk", axes, xa)
        pb = np.einsum("iqc,ikc->iqk", axes, xb)
        gap_pos = np.where(mb[:, None], pb, big).min(-1) - np.where(ma[:, None], pa, -big).max(-1)
        gap_neg = np.where(ma[:, None], pa, big).min(-1) - np.where(mb[:, None], pb, -big).max(-1)
    gaps = np.where(m_axes[..., None], np.stack([gap_pos, gap_neg], -1), -big).reshape(len(ri), -1)
    # The axes tied with the best: each gives other contact points (the pair may separate along
    # any of them), and ``rank`` picks one. Axes that are the same function of the angles (the
    # normals of parallel faces of one body, the cross products of parallel edges) count once.
    order = np.argsort(-gaps, -1, kind="stable")
    top = np.take_along_axis(gaps, order, -1)
    tied = top >= top[:, :1] - _TIE * element.length
    # The tied axes are a prefix of the sorted order (gaps descending, NaN last): the test of an
    # earlier tied axis of the same class needs the first t columns only, t the longest prefix
    # (each axis's two orientations, 2q and 2q + 1, of its class).
    t = int(tied.sum(-1).max(initial=0))
    c_t = np.take_along_axis(_axis_classes(element, ka, kb, m_axes), order[:, :t] // 2, -1)
    tied_t = tied[:, :t]
    seen = (c_t[:, :, None] == c_t[:, None, :]) & tied_t[:, None, :] & np.tri(t, k=-1, dtype=bool)
    first = np.zeros(tied.shape, dtype=bool)  # (I, G) in the sorted order
    first[:, :t] = tied_t & ~seen.any(-1)
    ties = first.sum(-1)
    pick = np.zeros(len(ri), np.int64) if rank is None else np.minimum(rank[ri, ki], ties - 1)
    # The position in the sorted order of the pick-th first-of-its-class tied axis.
    at = np.argmax(np.cumsum(first, -1) > pick[:, None], -1)
    best = order[np.arange(len(ri)), at]
    q, sgn = best // 2, np.where(best % 2 == 0, 1.0, -1.0)
    sa = sgn[:, None] * pa[np.arange(len(ri)), q]  # (I, K) projections along the oriented axis
    sb = sgn[:, None] * pb[np.arange(len(ri)), q]
    sa = np.where(ma, sa, -big)
    sb = np.where(mb, sb, big)
    delta = 1e-4 * element.length
    near_u = sa >= sa.max(-1, keepdims=True) - delta
    near_v = sb <= sb.min(-1, keepdims=True) + delta
    kind_ = np.where(q < kf, 0, np.where(q < 2 * kf, 1, 2))
    # On a face normal of a body its face's vertices are equally far along the axis, the same
    # gap as functions of the angles: one of them, the first (not the extreme by round-off, so
    # that the contact point's key, which carries its multiplier, stays put from step to step).
    near_u = np.where((kind_ == 0)[:, None], idx == np.argmax(near_u, -1)[:, None], near_u)
    near_v = np.where((kind_ == 1)[:, None], idx == np.argmax(near_v, -1)[:, None], near_v)
    score = np.where(near_u[:, :, None] & near_v[:, None, :], sb[:, None, :] - sa[:, :, None], big)
    order = np.argsort(score.reshape(len(ri), -1), -1, kind="stable")[:, :_SLOTS]
    ok = np.take_along_axis(score.reshape(len(ri), -1), order, -1) < big
    fi = np.where(kind_ == 2, (q - 2 * kf) // kf, np.where(kind_ == 1, q - kf, q))
    fj = np.where(kind_ == 2, (q - 2 * kf) % kf, 0)
    return _filled(out, (ri, ki), k, ok, kind_, fi, fj, sgn, order // k, order % k, ties)


def _filled(
    out: _Features, slot: tuple[NDArray[np.intp], NDArray[np.intp]], k: int, ok: NDArray[np.bool_],
    kind_: NDArray[np.int64], fi: NDArray[np.int64], fj: NDArray[np.int64], sgn: NDArray[np.float64],
    u: NDArray[np.int64], v: NDArray[np.int64], ties: NDArray[np.int64],
) -> _Features:  # fmt: skip
    """``out`` with the features of the pairs ``slot`` (I rows: ``ok``, ``u``, ``v`` (I, C), the
    rest (I,)) put in place, their keys made (``k`` vertices per body)."""
    out.valid[slot] = ok
    out.kind[slot] = kind_[:, None]
    out.i[slot] = fi[:, None]
    out.j[slot] = fj[:, None]
    out.sign[slot] = sgn[:, None]
    out.u[slot] = u
    out.v[slot] = v
    out.key[slot] = ((((kind_ * k + fi) * k + fj) * 2 + (sgn > 0))[:, None] * k + u) * k + v
    out.ties[slot] = ties
    return out


#: The last element asked and its parallel table (:func:`_parallel`), one tuple replaced whole.
_last_parallel: tuple[Any, Any] = (None, None)


def _parallel(element: Element) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """:func:`_parallel_table`, found by identity for the element of the last call (a loop of
    single cases on one element does not hash it, microseconds, at every step)."""
    global _last_parallel
    last = _last_parallel
    if last[0] is element:
        table: tuple[NDArray[np.int64], NDArray[np.int64]] = last[1]
        return table
    table = _parallel_table(element)
    _last_parallel = (element, table)
    return table


@lru_cache(maxsize=64)
def _parallel_table(element: Element) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """For every slab of the body table (:func:`selaxis.contact._body_table`, [b, k0, k1]) the
    first face normal parallel to each (B, C, C, K) and the first edge direction parallel to each:
    a body's directions turn together, so which are parallel does not depend on the angles."""
    _, _, Nr, nn, Ed, ne, _, _ = _body_table(element)
    kf = face_edge_slots(nn, ne)

    def first_parallel(d: NDArray[np.float64]) -> NDArray[np.int64]:
        par = np.linalg.norm(np.cross(d[..., :, None, :], d[..., None, :, :]), axis=-1) < 1e-9
        return np.asarray(np.argmax(par, -1), dtype=np.int64)  # the first direction parallel to each

    return first_parallel(np.asarray(Nr, dtype=np.float64)[..., :kf, :]), first_parallel(
        np.asarray(Ed, dtype=np.float64)[..., :kf, :]
    )


def _axis_classes(
    element: Element, ka: tuple[Any, Any, Any], kb: tuple[Any, Any, Any], mask: NDArray[np.bool_]
) -> NDArray[np.int64]:
    """A class per candidate axis of :func:`_contact_features` ((I, Q), faces of a, faces of b,
    cross products of an edge of each; ``ka``, ``kb`` the bodies' table keys), equal for axes that
    are the same function of the angles: normals of parallel faces of one body (they turn
    together), cross products of parallel edges."""
    normals, edges = _parallel(element)
    kf = normals.shape[-1]
    ca, cb = edges[ka], edges[kb]
    cross = 2 * kf + ca[:, :, None] * kf + cb[:, None, :]
    out = np.concatenate([normals[ka], kf + normals[kb], cross.reshape(-1, kf * kf)], 1)
    return np.where(mask, out, -1 - np.arange(out.shape[1]))  # masked axes: each its own class


#: The fields of :class:`_Features` that fix a contact point's gap (:func:`_feature_values`).
_SLOT_FIELDS = ("valid", "kind", "i", "j", "sign", "u", "v")


def _feature_values(
    element: Element, ax: NDArray[np.int64], theta: NDArray[np.float64], fz: FrozenShape | None,
    slots: dict[str, NDArray[Any]],
) -> NDArray[np.float64]:  # fmt: skip
    """The contact-point gaps ``n . (y_v - x_u)`` (R, P, C) of fixed features (0 where invalid);
    ``slots`` holds the :data:`_SLOT_FIELDS` of :class:`_Features`, each (R, P, C)."""
    V, _, Nr, _, Ed, _, _, _ = _body_table(element)
    valid = slots["valid"]
    out = np.zeros(valid.shape)
    ri, ki, ci = np.nonzero(valid)
    if not ri.size:
        return out
    ka, kb, Ta, Tb = _pair_bodies(element, ax, theta, fz, ri, ki)
    Ra, Rb = Ta[:, :3, :3], Tb[:, :3, :3]
    sl = (ri, ki, ci)
    kind_, fi, fj = slots["kind"][sl], slots["i"][sl], slots["j"][sl]
    # (each slot's rows of the body tables gathered at once: [b, k0, k1, row], not the slab first)
    x = np.einsum("iab,ib->ia", Ra, V[(*ka, slots["u"][sl])]) + Ta[:, :3, 3]
    y = np.einsum("iab,ib->ia", Rb, V[(*kb, slots["v"][sl])]) + Tb[:, :3, 3]
    # Each slot's axis, by its kind only: a face of a, a face of b, an edge of each crossed.
    axis = np.empty((ri.size, 3))
    for k, (R, key) in enumerate(((Ra, ka), (Rb, kb))):
        on = kind_ == k
        axis[on] = np.einsum("iab,ib->ia", R[on], Nr[_rows_of(key, on, fi)])
    on = kind_ == 2
    c = cross3(
        np.einsum("iab,ib->ia", Ra[on], Ed[_rows_of(ka, on, fi)]),
        np.einsum("iab,ib->ia", Rb[on], Ed[_rows_of(kb, on, fj)]),
    )
    axis[on] = c / np.maximum(_norm(c, keepdims=True), EPS)
    out[sl] = slots["sign"][sl] * ((y - x) * axis).sum(-1)
    return out


def _rows_of(key: tuple[Any, Any, Any], on: NDArray[np.bool_], row: NDArray[np.int64]) -> tuple[Any, ...]:
    """The index of the rows ``row[on]`` of the body-table slabs ``key[on]`` (``(b, k0, k1)``)."""
    return (key[0][on], key[1][on], key[2][on], row[on])


def _compiled_feature_values(
    element: Element, ax: NDArray[np.int64], theta: NDArray[np.float64], fz: FrozenShape | None,
    feat: _Features, steps: NDArray[np.float64],
) -> NDArray[np.float64]:  # fmt: skip
    """The gaps of :func:`_feature_values` at ``theta + steps[j]`` for every step (J, N), shape
    (J, R, P * C), by the compiled kernel (:func:`selaxis._contact_jit.feature_gaps`)."""
    from . import _contact_jit

    r, n = theta.shape
    ri, ki, ci = np.nonzero(feat.valid)  # grouped by case (C order)
    sl = (ri, ki, ci)
    sign = feat.sign[sl].astype(np.int64)
    slot = np.stack([ki, feat.kind[sl], feat.i[sl], feat.j[sl], sign, feat.u[sl], feat.v[sl]], -1)
    tb = _check_tables(element)  # (the compiled check's arrays: built once per element)
    rot = None if fz is None else np.broadcast_to(fz.rotations, ax.shape + (3, 3))
    gaps = _contact_jit.feature_gaps(
        ax, tb.ids[np.arange(n), ax], theta, steps, rot, tb.W, tb.W2, tb.q, tuple(tb[4:12]), tb.pairs,
        np.searchsorted(ri, np.arange(r + 1)), slot,
    )  # fmt: skip
    out = np.zeros((steps.shape[0],) + feat.valid.shape)
    out[:, ri, ki, ci] = gaps.T
    return out.reshape(steps.shape[0], r, -1)


def face_edge_slots(nn: NDArray[Any], ne: NDArray[Any]) -> int:
    """The slots of face normals and edge directions a body needs (fewer than its vertices): the
    most of either over the body table's counts ``nn``, ``ne``."""
    return int(max(nn.max(), ne.max()))


@lru_cache(maxsize=64)
def fd_steps(n: int) -> NDArray[np.float64]:
    """The angle steps (J, N) of :func:`contact_constraints`' central differences: none, +h e_i,
    -h e_i, then +h (e_i + e_j) and -h (e_i + e_j) for i < j (h = 1e-5 rad). Shared (cached):
    not to be written. (Writeable all the same: Numba's dispatcher is slow on read-only arrays.)"""
    eye = np.eye(n)
    diag2 = np.array([eye[i] + eye[j] for i in range(n) for j in range(i + 1, n)]).reshape(-1, n)
    return np.ascontiguousarray(_FD * np.concatenate([np.zeros((1, n)), eye, -eye, diag2, -diag2]))


def contact_constraints(
    element: Element, ax: NDArray[np.int64], theta: NDArray[np.float64], fz: FrozenShape | None,
    feat: _Features, kind: str = "numpy",
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:  # fmt: skip
    """Contact-point gaps c (R, S), dc/dtheta (R, S, N) and d2c/dtheta2 (R, S, N, N) of fixed
    features (S = P * C slots; +inf and zero derivatives where a slot is empty), by central
    differences (step 1e-5 rad) of the smooth gaps, in one batched evaluation (NumPy, or the
    compiled kernel with ``kind="compiled"``)."""
    r, n = theta.shape
    h = _FD
    pairs_ij = [(i, j) for i in range(n) for j in range(i + 1, n)]
    steps = fd_steps(n)
    m = steps.shape[0]
    if kind == "compiled":
        val = _compiled_feature_values(element, ax, theta, fz, feat, steps)
    else:
        th = (theta[None] + steps[:, None, :]).reshape(-1, n)
        ax_s = np.broadcast_to(ax, (m, r, n)).reshape(-1, n)
        fz_s = None if fz is None else fz.take(np.tile(np.arange(r), m))
        tile = lambda a: np.broadcast_to(a, (m,) + a.shape).reshape((-1,) + a.shape[1:])  # noqa: E731
        slots = {name: tile(getattr(feat, name)) for name in _SLOT_FIELDS}
        val = _feature_values(element, ax_s, th, fz_s, slots).reshape(m, r, -1)
    c0, plus, minus = val[0], val[1 : n + 1], val[n + 1 : 2 * n + 1]
    jac = np.moveaxis((plus - minus) / (2 * h), 0, -1)
    hess = np.zeros(c0.shape + (n, n))
    for i in range(n):
        hess[..., i, i] = (plus[i] - 2 * c0 + minus[i]) / (h * h)
    npair = len(pairs_ij)
    for q, (i, j) in enumerate(pairs_ij):
        pp, mm = val[2 * n + 1 + q], val[2 * n + 1 + npair + q]
        hess[..., i, j] = hess[..., j, i] = (pp + mm - plus[i] - minus[i] - plus[j] - minus[j] + 2 * c0) / (
            2 * h * h
        )
    ok = feat.valid.reshape(r, -1)
    return (
        np.where(ok, c0, np.inf),
        np.where(ok[..., None], jac, 0.0),
        np.where(ok[..., None, None], hess, 0.0),
    )
