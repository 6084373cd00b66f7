"""One case's forward statics from the flat reference and its self-contact check in one compiled
call (the default single call, :func:`selaxis.forward_statics` with ``self_contact=True``; and,
where this call is loaded, the paper's model's single call, unchecked).

:func:`solve_checked` tests the case's values as the single call's plain checks do (an array's
values are not tested in Python: a microsecond less), runs the fused row code of the serial
kernel (:func:`selaxis._kernel_jit.run_flat_serial`, the same compiled code and so the same
bits) and then, where every value of its output row is finite, the check of one case
(:func:`selaxis._contact_jit._case`, non-exact: the operands of
:func:`selaxis.contact.pair_separations`' compiled call, so the same phi), and gives the verdict
of :func:`selaxis.contact.touching_apart`: one dispatch instead of two, and the check's tables
passed as two packed arrays (:func:`selaxis.contact._packed_check`) instead of 26 arguments.

Cached on disk like :mod:`selaxis._kernel_jit`. Numba keys a cache entry on its own file only,
while this code links the compiled functions of :mod:`selaxis._kernel_jit` and
:mod:`selaxis._contact_jit`: :data:`DEPENDS_DIGEST` names their sources, so that an edit of one
of them must change this file too (tests/test_single_calls.py checks the digest), which
invalidates its cache.
"""

from __future__ import annotations

import numba
import numpy as np

from ._contact_jit import _case, _scratch
from ._kernel_jit import out_width, run_flat_serial

#: The first 16 hex digits of the sha256 of ``_kernel_jit.py`` and ``_contact_jit.py`` read one
#: after the other (see the module's docstring).
DEPENDS_DIGEST = "fec47bd71e1d20ec"

#: The verdicts :func:`solve_checked` writes (:data:`selaxis.contact.APART`, ...), written out
#: here because they are compiled in: Numba's cache of this file would keep old values if they
#: changed elsewhere (tests/test_single_calls.py checks they equal contact's).
APART, TOUCHING, INTERPENETRATING, UNCHECKED = 0.0, 1.0, 2.0, 3.0
#: Its verdicts besides: solved, not checked (``check`` 0); an input value the plain checks
#: refuse (not solved).
SOLVED, REFUSED = 4.0, 5.0

#: Values at the head of the packed float operand: flat_tol, margin, close, stop, limit, tol.
FLOAT_HEAD = 6
#: Values at the head of the packed int operand: N, C + 1, B, C, K, P, has_fz (0), verdict (0).
INT_HEAD = 8


@numba.njit(cache=True, error_model="numpy")
def solve_checked(  # type: ignore[no-untyped-def]  # pragma: no cover
    tab, n, m, c1, high, limit, axes, forces, tol, max_iter, n_grid, model, check, fchk, ichk, out
):
    """One case (axes (n,), forces (m,)) by :func:`selaxis._kernel_jit.run_flat_serial` into
    ``out[:out_width(n)]``; then its verdict (:data:`selaxis.contact.APART`, ...) into
    ``out[out_width(n)]`` and, with ``check``, the non-exact phi of every pair into the P values
    after it (:func:`selaxis._contact_jit._case` with the operands unpacked from ``fchk``,
    ``ichk``: :func:`selaxis.contact._packed_check`); without, the verdict :data:`SOLVED`.

    The values are checked first as :func:`selaxis.statics._one_case` checks them, each axis
    index within 0 to ``high[i]`` (segment i's candidates) and each force within 0 to ``limit``
    N (so finite): where one is not, the verdict :data:`REFUSED`, nothing solved (the caller's
    full checks then say what is wrong)."""
    width = out_width(n)
    for i in range(n):
        if axes[i] < 0 or axes[i] > high[i]:
            out[width] = REFUSED
            return
    for j in range(m):
        if not (forces[j] >= 0.0 and forces[j] <= limit):  # (NaN too)
            out[width] = REFUSED
            return
    row = out[:width]
    run_flat_serial(tab, n, m, c1, axes, forces, tol, max_iter, n_grid, model, row)
    for v in range(width):
        if not np.isfinite(row[v]):
            out[width] = np.nan
            return
    if check == 0:
        out[width] = SOLVED
        return
    nj, c1_, b, c, k, p, has_fz = ichk[0], ichk[1], ichk[2], ichk[3], ichk[4], ichk[5], ichk[6]
    verdict = ichk[7] != 0
    # (one reshape per run of equal shapes: each costs a call of Numba's reshape helper)
    o = INT_HEAD
    ids = ichk[o : o + nj * c1_].reshape((nj, c1_))
    o += nj * c1_
    counts = ichk[o : o + 3 * b * c * c].reshape((3, b, c, c))
    nv, nn, ne = counts[0], counts[1], counts[2]
    o += 3 * b * c * c
    pairs = ichk[o : o + 2 * p].reshape((p, 2))
    flat_tol, margin, close, stop, limit, touch = fchk[0], fchk[1], fchk[2], fchk[3], fchk[4], fchk[5]
    o = FLOAT_HEAD
    s = nj * c1_ * 9
    hats = fchk[o : o + 2 * s].reshape((2, nj, c1_, 3, 3))
    W, W2 = hats[0], hats[1]
    o += 2 * s
    q = fchk[o : o + nj * 3].reshape((nj, 3))
    o += nj * 3
    s = b * c * c * k * 3
    slabs = fchk[o : o + 3 * s].reshape((3, b, c, c, k, 3))
    V, Nr, Ed = slabs[0], slabs[1], slabs[2]
    o += 3 * s
    cen = fchk[o : o + b * c * c * 3].reshape((b, c, c, 3))
    o += b * c * c * 3
    rad = fchk[o : o + b * c * c].reshape((b, c, c))
    o += b * c * c
    s = p * c * c * c * c
    flat_gap = fchk[o : o + s].reshape((p, c, c, c, c))
    o += s
    reach = fchk[o : o + nj]
    o += nj
    fz = fchk[o : o + nj * 9].reshape((nj, 3, 3))  # (no frozen reference: not read)
    sep = out[width + 1 : width + 1 + p]
    if p > 0:
        tables = (ids, W, W2, q, V, nv, Nr, nn, Ed, ne, cen, rad, pairs, flat_gap, reach, flat_tol)
        _case(axes, out[:n], fz, has_fz, tables, margin, close, stop, verdict, sep, _scratch(nj, k))
    # The least phi (Python's min of the values, NumPy's too: no NaN among them), and the verdict
    # of contact._touching_of.
    low = np.inf
    for j in range(p):
        if np.isnan(sep[j]):
            out[width] = UNCHECKED
            return
        if sep[j] < low:
            low = sep[j]
    if low < limit:
        out[width] = INTERPENETRATING
    elif low > touch:
        out[width] = APART
    else:
        out[width] = TOUCHING


def extra_width(p: int) -> int:
    """Values :func:`solve_checked` writes after the output row for P pairs: the verdict, phi
    (P = 0 without ``check``)."""
    return 1 + p
