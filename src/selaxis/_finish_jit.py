"""The finish of contact-limited equilibria from their angles, by Numba.

Once the compiled contact solve (:mod:`selaxis._contact_loop_jit`) has the angles of cases from
the flat reference (no frozen bends, springs relaxed at the reference, no self-weight), what
forward statics reports besides them is arithmetic on tiny arrays, which NumPy spends its call
overhead on: :func:`finish` computes it in one compiled call per batch,

* the energy ``V = sum_i (k_i theta_i^2 / 2 + sum_j f_ij s_ij(theta_i))``, N·mm, the spans
  ``s_ij`` by the branches of :meth:`selaxis.tendons.SpanModel.spans` (the chord on the concave
  side; on the convex side the chord, the geodesic wrap ``hypot(p + |z| |theta|, q)`` or the
  arc ``chord_flat + |z| |theta|``; at a zero bend the side toward +1, as
  :func:`selaxis._joint.diagnose` asks);
* the chord-through-fold flags (:meth:`selaxis.tendons.SpanModel.through_fold` of a pulled
  tendon), the joints at a limit (within :data:`selaxis._joint.LIMIT_TOL`) with the limit
  margins, and the solid joints bent beyond ``Element.solid_validity``;
* the tip pose, the product of exponentials of :func:`selaxis.kinematics._chain`;
* the touching pairs from the separations (:func:`selaxis.contact.touching_matrix`), where
  asked.

Both contact paths of forward statics (the single call, :func:`selaxis._contact_solver.
single_contact`, and the batched re-solve of cases from the fused row code) finish through
this function whenever the solve ran compiled and the backend is not "numpy", so a case gives
the same bits alone and in a batch. Against NumPy's expressions (the "numpy" backend's
:func:`selaxis._joint.diagnose` and :func:`selaxis.kinematics._chain`) the energy and the tip
agree to round-off, not bit for bit (another libm's sin, cos and hypot, sums in another order):
within 1e-12 relative for the energy and 1e-12 of the element's length for the tip position
(tests/test_contact.py); the flags are exact comparisons of the same values and agree exactly.

It calls no other compiled module, so its disk cache (keyed by this file, like
:mod:`selaxis._kernel_jit`'s) never holds stale code of another.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from ._joint import LIMIT_TOL
from ._kernel_jit import announce

#: Rows of the span constants :func:`finish` reads, in its order (SpanModel's fields and z).
CONSTANTS = ("d2min", "rho", "delta", "chord_flat", "wrap_p", "wrap_q", "cross", "z")


@numba.njit(cache=True, error_model="numpy")
def _finish(
    ax: Any, th: Any, k: Any, f: Any, cst: Any, convex: Any, lower: Any, upper: Any, limit_tol: Any,
    W: Any, W2: Any, q: Any, length: Any, solid_validity: Any, sep: Any, pairs: Any, touch_tol: Any,
    energy: Any, at_limit: Any, margin: Any, through: Any, solid: Any, tip: Any, touching: Any,
) -> None:  # fmt: skip  # pragma: no cover - compiled
    """Fills energy (R,), at_limit, margin, through, solid (R, N), tip (R, 4, 4) and, where ``sep``
    has rows, touching (R, N + 1, N + 1) of R cases ``th`` (R, N); joint row j = r N + i of the
    per-joint operands k, lower, upper (J,), f and cst (8, J, K)."""
    r_cases, n = th.shape
    d2min, rho, delta, chord_flat = cst[0], cst[1], cst[2], cst[3]
    wrap_p, wrap_q, cross, z = cst[4], cst[5], cst[6], cst[7]
    Ri = np.empty((3, 3))
    Rn = np.empty((3, 3))
    Rc = np.empty((3, 3))
    tv = np.empty(3)
    pc = np.empty(3)
    for c in range(r_cases):
        total = 0.0
        for a in range(3):
            pc[a] = 0.0
            for b in range(3):
                Rc[a, b] = 1.0 if a == b else 0.0
        for i in range(n):
            j = c * n + i
            t = th[c, i]
            bend = t  # the summed bend, from the flat reference
            side = np.sign(bend)
            absb = abs(bend)
            v = 0.0
            thr = False
            for col in range(f.shape[1]):
                zc = z[j, col]
                zsign = np.sign(zc)
                half = 0.5 * (t - delta[j, col])
                cc = np.cos(half)
                d = np.sqrt(d2min[j, col] + 2.0 * rho[j, col] * cc * cc)
                # The energy's side at a zero bend: +1; the through-fold test's: the tendon's own.
                concave = (side if side != 0.0 else 1.0) == zsign
                s = d
                if convex == 1 and not concave:
                    s = np.hypot(wrap_p[j, col] + abs(zc) * absb, wrap_q[j, col])
                elif convex == 2 and not concave:
                    s = chord_flat[j, col] + abs(zc) * absb
                v += f[j, col] * s
                if convex == 0 and side != 0.0 and side != zsign and absb > cross[j, col] and f[j, col] > 0.0:
                    thr = True
            total += 0.5 * k[j] * t * t + v
            through[c, i] = thr
            at_limit[c, i] = (t >= upper[j] - limit_tol) or (t <= lower[j] + limit_tol)
            margin[c, i] = min(upper[j] - t, t - lower[j])
            solid[c, i] = ax[c, i] == 0 and abs(t) > solid_validity
            # The joint's rotation about its line through q_i, composed onto the chain.
            sn, cs = np.sin(t), 1.0 - np.cos(t)
            ka = ax[c, i]
            for a in range(3):
                for b in range(3):
                    Ri[a, b] = (1.0 if a == b else 0.0) + sn * W[i, ka, a, b] + cs * W2[i, ka, a, b]
            for a in range(3):
                tv[a] = q[i, a] - (Ri[a, 0] * q[i, 0] + Ri[a, 1] * q[i, 1] + Ri[a, 2] * q[i, 2])
            for a in range(3):
                pc[a] += Rc[a, 0] * tv[0] + Rc[a, 1] * tv[1] + Rc[a, 2] * tv[2]
                for b in range(3):
                    Rn[a, b] = Rc[a, 0] * Ri[0, b] + Rc[a, 1] * Ri[1, b] + Rc[a, 2] * Ri[2, b]
            for a in range(3):
                for b in range(3):
                    Rc[a, b] = Rn[a, b]
        energy[c] = total
        for a in range(4):
            for b in range(4):
                tip[c, a, b] = 0.0
        for a in range(3):
            for b in range(3):
                tip[c, a, b] = Rc[a, b]
            tip[c, a, 3] = pc[a] + Rc[a, 0] * length
        tip[c, 3, 3] = 1.0
    if sep.shape[0]:
        nb = n + 1
        for c in range(r_cases):
            for a in range(nb):
                for b in range(nb):
                    touching[c, a, b] = False
            for p in range(pairs.shape[0]):
                hit = abs(sep[c, p]) <= touch_tol
                touching[c, pairs[p, 0], pairs[p, 1]] = hit
                touching[c, pairs[p, 1], pairs[p, 0]] = hit


def finish(
    ax: NDArray[np.int64],
    th: NDArray[np.float64],
    k: NDArray[np.float64],
    f: NDArray[np.float64],
    cst: NDArray[np.float64],
    convex: int,
    lower: NDArray[np.float64],
    upper: NDArray[np.float64],
    chain: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], float, float],
    touch: tuple[NDArray[np.float64], NDArray[np.int64], float] | None = None,
) -> tuple[Any, ...]:
    """Energy (R,), at_limit, limit margin, chord-through-fold, solid-beyond-validity (R, N), tip
    (R, 4, 4) and touching (R, N + 1, N + 1) (None unless ``touch`` is given) of R cases from the
    flat reference.

    Operands C-contiguous, writeable (Numba types a read-only array apart: one signature serves
    every caller) and of their dtypes: ``ax``, ``th`` (R, N); ``k``, ``lower``, ``upper``
    (R N,) and ``f`` (R N, K) the joint rows (``JointProblem``'s); ``cst`` (8, R N, K) the span
    constants :data:`CONSTANTS`; ``convex`` the model's code
    (:data:`selaxis._joint_jit.CONVEX_CODES`); ``chain`` the element's ``axis_hat_tables``,
    ``joint_points``, length and ``solid_validity``; ``touch`` the separations (R, P) (exact near
    contact; the loop's are lower bounds beyond 1 % of the length, far above the touching
    tolerance), the pairs (P, 2) (:func:`selaxis.contact._all_pairs`) and
    :func:`selaxis.contact.touching_tol`."""
    r, n = th.shape
    announce(_finish, 4, "the contact solve")
    energy = np.empty(r)
    flags = np.empty((3, r, n), dtype=np.bool_)
    margin = np.empty((r, n))
    tip = np.empty((r, 4, 4))
    if touch is None:
        sep, pairs, tol = np.empty((0, 0)), np.empty((0, 2), dtype=np.int64), 0.0
        touching = np.empty((0, n + 1, n + 1), dtype=np.bool_)
    else:
        sep, pairs, tol = touch
        touching = np.empty((r, n + 1, n + 1), dtype=np.bool_)
    W, W2, q, length, solid_validity = chain
    _finish(ax, th, k, f, cst, convex, lower, upper, LIMIT_TOL, W, W2, q, length, solid_validity, sep, pairs,
            tol, energy, flags[0], margin, flags[1], flags[2], tip, touching)  # fmt: skip
    return energy, flags[0], margin, flags[1], flags[2], tip, (None if touch is None else touching)
