"""The joints' energy of a built joint problem compiled by Numba, one row at a time.

:class:`selaxis._joint.JointProblem`'s energy ``V_i = k (theta - rest)^2 / 2 + sum_j f_j s_ij``
and its derivatives, the spans of every convex model (:meth:`selaxis.tendons.SpanModel.spans`)
included: the piece the compiled solves with coupled joints share, the constrained contact loop
(:mod:`selaxis._contact_loop_jit`) and the self-weight's coupled Newton solve
(:mod:`selaxis._coupled_jit`), with the projection of a step onto the limits and kinks both
line searches take. :func:`operands` packs a problem's arrays as they take them.

Cached on disk like :mod:`selaxis._kernel_jit`; the modules that call it name its source in their
``DEPENDS_DIGEST``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numba
import numpy as np

if TYPE_CHECKING:
    from ._joint import JointProblem

_EPS = 2.220446049250313e-16
#: Convex-side span models by code (:class:`selaxis.tendons.SpanModel`'s ``convex``).
CONVEX_CODES = {"chord": 0, "wrap": 1, "arc": 2}


def operands(prob: JointProblem) -> tuple[Any, ...]:
    """The arrays of ``prob`` as :func:`_joint` takes them (``en``), C-contiguous float64: k, f,
    the span model's per-tendon constants broadcast to f's shape, the summed bend at zero angle,
    the rest angles (zeros for none) and the convex model's code."""
    m = prob.model
    f = np.ascontiguousarray(prob.f, dtype=np.float64)

    def per_tendon(a: Any) -> Any:
        if a.shape != f.shape:  # (np.broadcast_to costs more than the rest of this for one case)
            a = np.broadcast_to(a, f.shape)
        return np.ascontiguousarray(a, dtype=np.float64)

    rows = prob.k.shape[0]
    rest = np.zeros(rows) if prob.rest is None else np.ascontiguousarray(prob.rest, dtype=np.float64)
    return (
        np.ascontiguousarray(prob.k, dtype=np.float64), f, *(per_tendon(getattr(m, name)) for name in (
            "d2min", "rho", "delta", "chord_flat", "wrap_p", "wrap_q", "z")),
        np.ascontiguousarray(m.bend0[:, 0], dtype=np.float64), rest, CONVEX_CODES[m.convex],
    )  # fmt: skip


@numba.njit(cache=True, error_model="numpy")
def _joint(j: Any, t: Any, direction: Any, en: Any, order: Any) -> Any:  # pragma: no cover - compiled
    """V, dV/dtheta, d2V/dtheta2 and the size of the torques that cancel in dV/dtheta
    (``|k theta| + sum_j f_j |s_j'|``, as :func:`selaxis.gravity.coupled_state` scales its
    tolerance) of joint row j at angle t (``order`` 0: V only), as
    :meth:`selaxis._joint.JointProblem` with :meth:`selaxis.tendons.SpanModel.spans`; at a zero
    summed bend the side is ``direction`` (0: each tendon's pulling side). ``en`` holds the
    problem's arrays (k, f, d2min, rho, delta, chord_flat, wrap_p, wrap_q, z, bend0, rest, convex)."""
    k, f, d2min, rho, delta, chord_flat, wrap_p, wrap_q, z, bend0, rest, convex = en
    e = t - rest[j]
    bend = bend0[j] + t
    v_s, g_s, h_s, a_s = 0.0, 0.0, 0.0, 0.0
    for c in range(f.shape[1]):
        zsign = np.sign(z[j, c])
        side = np.sign(bend)
        if side == 0.0:
            side = zsign if direction == 0.0 else direction
        half = 0.5 * (t - delta[j, c])
        cc, ss = np.cos(half), np.sin(half)
        two_rho = 2.0 * rho[j, c]
        tiny = np.sqrt(_EPS) * np.sqrt(rho[j, c] + d2min[j, c] + _EPS)
        d = np.sqrt(d2min[j, c] + two_rho * cc * cc)
        c_over_d = cc / d if d > tiny else 1.0 / np.sqrt(2.0 * rho[j, c] + _EPS)
        d1 = -rho[j, c] * ss * c_over_d
        d2 = -(0.5 * rho[j, c] * (cc * cc - ss * ss) + d1 * d1) / max(d, tiny)
        s0, s1, s2 = d, d1, d2
        if convex != 0 and side != zsign:  # the convex side: the fold is wrapped
            absz = abs(z[j, c])
            if convex == 1:
                x = wrap_p[j, c] + absz * abs(bend)
                wrap = np.hypot(x, wrap_q[j, c])
                safe = max(wrap, tiny)
                s0, s1, s2 = wrap, side * absz * x / safe, (absz * wrap_q[j, c]) ** 2 / safe**3
            else:
                s0, s1, s2 = chord_flat[j, c] + absz * abs(bend), side * absz, 0.0
        v_s += f[j, c] * s0
        if order > 0:
            g_s += f[j, c] * s1
            h_s += f[j, c] * s2
            a_s += f[j, c] * abs(s1)
    return 0.5 * k[j] * e * e + v_s, k[j] * e + g_s, k[j] + h_s, abs(k[j] * t) + a_s


@numba.njit(cache=True, error_model="numpy")
def _energy(base: Any, th: Any, en: Any) -> Any:  # pragma: no cover - compiled
    """The case's energy at ``th`` (N,), its joints the rows from ``base``."""
    total = 0.0
    for i in range(th.shape[0]):
        total += _joint(base + i, th[i], 0.0, en, 0)[0]
    return total


@numba.njit(cache=True, error_model="numpy")
def _project(th: Any, trial: Any, lo: Any, hi: Any, kink: Any) -> None:  # pragma: no cover
    """A trial step's angles ``trial`` (N,) from ``th`` projected onto the limits ``lo``, ``hi`` and
    stopped at a kink it would cross (where the joint is not on it already), in place: as
    :func:`selaxis._contact_solver._project` and the line search of
    :func:`selaxis.gravity.solve_coupled` (the energy is smooth between kinks)."""
    for i in range(th.shape[0]):
        t = min(max(trial[i], lo[i]), hi[i])
        if th[i] != kink[i] and np.sign(t - kink[i]) != np.sign(th[i] - kink[i]):
            t = kink[i]
        trial[i] = t
