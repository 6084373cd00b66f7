"""The contact onset's root finder, one step at a time, in plain Python scalars.

The onset of a case is where the way ``s * theta0`` (s from 0, the flat reference, to 1, the
paper model's equilibrium, which interpenetrates) first brings bodies into contact: a bracket
[a, b] of s, contact-free at a (the smallest exact separation f(a) >= 0), in contact at b
(f(b) < 0), closed to ``tol`` (2**-40), a returned. A bisection needs 40 evaluations of f; f is
continuous and piecewise smooth, but often kinked at its root (the separating axis that
measures a pair's gap is not the one that measures its overlap), so a two-sided secant
converges only linearly. The rule here takes the secant through the last two points on the
side of the latest one (superlinear on that side's smooth piece, kink or not), regula falsi
where that leaves the bracket, a halving where the steps do not shrink by half every two steps
(Brent's safeguard) or after :data:`SECANT_STEPS` steps, and puts every point on the grid of
multiples of tol, at least one step of it inside the bracket: once the latest end is on the
root's grid point the next point, one step past it, closes the bracket. So the ends are grid
points, and the result is the one the bisection (whose midpoints are grid points too) gives
wherever f changes sign once between grid points near the root: the same bits, decided by
signs, not by the values' round-off (the compiled and the NumPy separations differ in their
last bits). Where the ends' signs are not as assumed (f(0) < 0 or f(1) >= 0, or NaN) it halves
only, the bisection's own path. On the default element 8-13 evaluations (mean 9.4 on 132
cases) instead of 40.

The compiled onset (:func:`selaxis._contact_solve_jit._onset`) compiles these functions and the
NumPy one (:func:`selaxis._contact_solver._onset`) runs them as they are, case by case between
its batched evaluations: one rule, the same steps (the state is a tuple of floats: a, f(a), the
previous a and its f (NaN while none), the same four of b, the side of the latest point (+1 a,
-1 b, 0 none), the last two steps' lengths, and whether only halvings are left). No Numba here:
the NumPy path must not import it.
"""

from __future__ import annotations

import math
from typing import Any

#: Secant steps before the rule only halves (the default element's cases need at most 11).
SECANT_STEPS = 20


def start(fa: Any, fb: Any) -> Any:
    """The state of the bracket [0, 1] with f(0) = ``fa`` and f(1) = ``fb``."""
    halve = 0.0 if (fa >= 0.0 and fb < 0.0) else 1.0
    nan = float("nan")
    return (0.0, fa, nan, nan, 1.0, fb, nan, nan, 0.0, 2.0, 2.0, halve)


def next_point(st: Any, tol: Any, k: Any) -> Any:
    """The next s to evaluate f at, for the bracket ``st`` after ``k`` steps (``b - a > tol``)."""
    a, fa, a0, fa0, b, fb, b0, fb0, last, _, d2, halve = st
    w = b - a
    mid = a + 0.5 * w
    if halve > 0.0 or k >= SECANT_STEPS:
        return mid
    p = a if last > 0.0 else b
    x = float("nan")
    if last > 0.0 and fa0 != fa:
        x = a - fa * (a - a0) / (fa - fa0)
    if last < 0.0 and fb0 != fb:
        x = b - fb * (b - b0) / (fb - fb0)
    if not (a < x and x < b):  # (also NaN) regula falsi: fa >= 0 > fb
        x = a + w * (fa / (fa - fb))
    if not (abs(x - p) <= 0.5 * d2):  # (also NaN) the steps do not shrink: halve
        x = mid
    # On the grid of tol (exact: tol a power of 2, s in [0, 1]), strictly inside the bracket.
    x = math.floor(x / tol + 0.5) * tol
    return min(max(x, a + tol), b - tol)


def take(st: Any, x: Any, fx: Any) -> Any:
    """The state after f(``x``) = ``fx``: x the new a where fx >= 0, else the new b."""
    a, fa, a0, fa0, b, fb, b0, fb0, last, d1, _, halve = st
    moved = abs(x - (a if last > 0.0 else b))
    if fx >= 0.0:
        return (x, fx, a, fa, b, fb, b0, fb0, 1.0, moved, d1, halve)
    return (a, fa, a0, fa0, x, fx, b, fb, -1.0, moved, d1, halve)
