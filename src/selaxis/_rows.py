"""The per-joint solve of :mod:`selaxis._joint`, one row (joint of one case) at a time, in scalar
arithmetic: the same formulas and branches as the batched NumPy reference, written so that
Numba can compile it (:mod:`selaxis._kernel`) and plain Python can run it for a single case
without the batch machinery (no compiler involved).

A row is one joint of one case, held in a small row buffer (:func:`row_size`): its stiffness,
frozen bend and spring rest angle, and per tendon the span model's constants, the tendon's
offset z and its force. :func:`one_row` fills it from a built :class:`selaxis._joint.JointProblem`,
:func:`flat_case` from the element's packed per-(segment, axis) table; every container is flat
(1-D arrays compiled, lists in plain Python), so one code runs both ways.
``model`` is 0 for "wrap", 1 for "arc", 2 for "chord". Divisions that NumPy lets become inf or
NaN go through :func:`_div`, so that plain Python does the same.
"""

from __future__ import annotations

import math
from typing import Any

EPS = 2.220446049250313e-16
_FLAT = 64 * EPS
LIMIT_TOL = 64 * EPS * math.pi
MODEL_CODES = {"wrap": 0, "arc": 1, "chord": 2}


def _div(a: float, b: float) -> float:
    """a / b with NumPy's inf / NaN where b is 0 (Python raises)."""
    if b == 0.0:
        if a == 0.0 or a != a:
            return math.nan
        return math.inf if (a > 0.0) == (math.copysign(1.0, b) > 0.0) else -math.inf
    return a / b


def _max(a: float, b: float) -> float:
    """np.maximum: NaN if either is NaN (Python's max depends on the order)."""
    if a != a or b != b:
        return math.nan
    return a if a >= b else b


def _min(a: float, b: float) -> float:
    """np.minimum, NaN-propagating like it."""
    if a != a or b != b:
        return math.nan
    return a if a <= b else b


def _sign(x: float) -> float:
    """np.sign of a non-NaN float."""
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0


#: Row buffer: k, bend0, rest, then per tendon j at ``_ROW + _PER * j``: d2min, rho, delta,
#: chord_flat, wrap_p, wrap_q, z, f (the constants of one joint of one case), and the chord's
#: guard ``sqrt(EPS) sqrt(rho + d2min + EPS)`` (:func:`finish_row`, once per row, not per step).
_ROW = 3
_PER = 9


def row_size(m: int) -> int:
    """Length of the row buffer of a joint with ``m`` tendons."""
    return _ROW + _PER * m


def finish_row(rb: Any, m: int) -> None:
    """Derive the per-tendon constants of a filled row buffer (SpanModel._tiny)."""
    for j in range(m):
        o = _ROW + _PER * j
        rb[o + 8] = math.sqrt(EPS) * math.sqrt(rb[o + 1] + rb[o] + EPS)


def _span(
    rb: Any, o: int, theta: float, bend: float, direction: float, model: int
) -> tuple[float, float, float]:
    """Span, slope and curvature of the tendon at offset ``o`` of row buffer ``rb``
    (tendons.SpanModel.spans, one value)."""
    d2min, rho_j, delta, z = rb[o], rb[o + 1], rb[o + 2], rb[o + 6]
    zsign = _sign(z)
    side = _sign(bend)
    if side == 0.0:
        side = zsign if direction == 0.0 else direction
    concave = side == zsign
    tiny = rb[o + 8]
    absz = abs(z)
    if concave or model == 2:
        half = 0.5 * (theta - delta)
        co = math.cos(half)
        si = math.sin(half)
        d = math.sqrt(d2min + 2.0 * rho_j * co * co)
        if d > tiny:
            c_over_d = co / d
        else:
            c_over_d = 1.0 / math.sqrt(2.0 * rho_j + EPS)
        d1 = -rho_j * si * c_over_d
        d2 = -(0.5 * rho_j * (co * co - si * si) + d1 * d1) / _max(d, tiny)
        return d, d1, d2
    if model == 0:
        x = rb[o + 4] + absz * abs(bend)
        q = rb[o + 5]
        # sqrt and products, not math.hypot and **: CPython's hypot is its own algorithm and its
        # ** calls pow, where Numba calls the C library's hypot and multiplies, so the plain-Python
        # and the compiled row code would differ in the last bits (tests/test_single_calls.py).
        wrap = math.sqrt(x * x + q * q)
        safe = _max(wrap, tiny)
        aq = absz * q
        return wrap, side * absz * x / safe, aq * aq / (safe * safe * safe)
    return rb[o + 3] + absz * abs(bend), side * absz, 0.0


def _eval(
    rb: Any, m: int, theta: float, direction: float, model: int
) -> tuple[float, float, float, float, float]:
    """dV/dtheta, d2V/dtheta2, V, the torque scale ``|k e| + sum f |s'|`` (+ EPS)
    and the curvature scale ``k + sum f |s''|`` of row buffer ``rb`` at ``theta``, one-sided
    toward ``direction`` at a zero summed bend (0: each tendon's own pulling side)."""
    k = rb[0]
    e = theta - rb[2]
    g = 0.0
    h = 0.0
    v = 0.0
    t = 0.0
    cv = 0.0
    bend = rb[1] + theta
    for j in range(m):
        o = _ROW + _PER * j
        fj = rb[o + 7]
        if fj == 0.0:  # a slack tendon adds nothing (the batched build drops its column too)
            continue
        s0, s1, s2 = _span(rb, o, theta, bend, direction, model)
        v += fj * s0
        g += fj * s1
        h += fj * s2
        t += fj * abs(s1)
        cv += fj * abs(s2)
    return k * e + g, k + h, 0.5 * k * e * e + v, abs(k * e) + t + EPS, k + cv


def _descend(
    rb: Any,
    m: int,
    start: float,
    s: float,
    lower: float,
    upper: float,
    smooth: bool,
    g0: float,
    h0: float,
    g_bound: float,
    tol: float,
    max_iter: int,
    n_grid: int,
    model: int,
    res: Any,
) -> None:
    """From ``start`` downhill along ``s`` (+1 / -1) to the first minimum (_joint._descend);
    ``g_bound`` is dV/dtheta at the limit ahead, one-sided toward ``s``. Writes theta,
    iterations, converged into ``res[0:3]`` (and uses ``res[3:6]``): the bracket, then the
    safeguarded Newton steps."""
    _bracket(rb, m, start, s, lower, upper, smooth, g0, h0, g_bound, n_grid, model, res, 0)
    if res[2] == 0.0:
        x, lo_a, hi_a = res[3], res[4], res[5]
        done = False
        for it in range(1, max_iter + 1):
            x, lo_a, hi_a, done = _step(rb, m, start, s, x, lo_a, hi_a, tol, model)
            if done:
                res[1] = it
                res[2] = 1.0
                break
        if not done:
            res[1] = max_iter
        res[0] = start + s * x


def _bracket(
    rb: Any,
    m: int,
    start: float,
    s: float,
    lower: float,
    upper: float,
    smooth: bool,
    g0: float,
    h0: float,
    g_bound: float,
    n_grid: int,
    model: int,
    st: Any,
    o: int,
) -> None:
    """:func:`_descend` up to its Newton steps: theta, iterations (0), converged into
    ``st[o:o + 3]``; where steps are needed (converged 0), their start x and bracket
    ``[lo, hi]`` (distances along ``s`` from ``start``) into ``st[o + 3:o + 6]``."""
    bend0 = rb[1]
    bound = upper if s > 0 else lower
    span = _max(s * (bound - start), 0.0)
    lo = 0.0
    hi = span
    g_lo = s * g0
    g_hi = s * g_bound
    if g_lo >= 0.0 and h0 < 0.0 and span > 0.0:
        nudge = _min(math.sqrt(EPS), 0.5 * span)
        e5 = _eval(rb, m, start + s * nudge, s, model)
        g_n = s * e5[0]
        if g_n < 0.0:
            lo = nudge
            g_lo = g_n
    found = g_hi >= 0.0
    if not smooth:
        # The grid tau_i = (i / n_grid) span, i = 1..n_grid, up to its first up-crossing.
        first = -1
        tau_prev = 0.0
        dv_prev = 0.0
        dv_0 = 0.0
        tau_f = 0.0
        dv_f = 0.0
        for idx in range(n_grid):
            tau = ((idx + 1) / n_grid) * span
            e5 = _eval(rb, m, start + s * tau, s, model)
            dv = s * e5[0]
            if idx == 0:
                dv_0 = dv
            if dv >= 0.0:
                first = idx
                tau_f = tau
                dv_f = dv
                break
            tau_prev = tau
            dv_prev = dv
        found = first >= 0
        if first > 0:
            lo = tau_prev
            g_lo = dv_prev
        else:
            lo = 0.0
        if found:
            hi = tau_f
            g_hi = dv_f
        else:
            hi = span
            g_hi = dv_0
    tau_kink = s * (-bend0 - start)
    on_kink = False
    if tau_kink > 0.0 and tau_kink < hi:
        tk = tau_kink
        e5 = _eval(rb, m, start + s * tk, s, model)
        g_k = s * e5[0]
        if g_k >= 0.0:
            if not lo < tk:
                e5 = _eval(rb, m, start, s, model)
                lo = 0.0
                g_lo = s * e5[0]
            hi = tk
            g_hi = g_k
            found = True
            e5 = _eval(rb, m, start + s * tk, -s, model)
            on_kink = s * e5[0] < 0.0
    theta = start if found else bound
    iterations = 0
    converged = (not found) or span == 0.0
    if on_kink:
        theta = -bend0
        converged = True
    if not converged:
        x = lo - _div(g_lo * (hi - lo), g_hi - g_lo)
        tangent = _div(-g_lo, h0)
        if smooth and h0 > 0.0 and tangent > lo and tangent < hi:
            x = tangent
        if not math.isfinite(x):
            x = 0.5 * (lo + hi)
        st[o + 3] = x
        st[o + 4] = lo
        st[o + 5] = hi
    st[o] = theta
    st[o + 1] = iterations
    st[o + 2] = 1.0 if converged else 0.0


def _step(
    rb: Any, m: int, start: float, s: float, x: float, lo_a: float, hi_a: float, tol: float, model: int
) -> tuple[float, float, float, bool]:
    """One safeguarded Newton step of :func:`_descend` from x in the bracket ``[lo_a, hi_a]``:
    the next x, the bracket, and whether it is the last (the step or the bracket below ``tol``)."""
    e5 = _eval(rb, m, start + s * x, s, model)
    g = s * e5[0]
    h = e5[1]
    if g < 0.0:
        lo_a = x
    if g >= 0.0:
        hi_a = x
    newton = x - _div(g, h)
    if h > 0.0 and newton >= lo_a and newton <= hi_a:
        x_new = newton
    else:
        x_new = 0.5 * (lo_a + hi_a)
    return x_new, lo_a, hi_a, abs(x_new - x) < 0.5 * tol or hi_a - lo_a < tol


def solve_row(
    rb: Any,
    m: int,
    lower: float,
    upper: float,
    smooth: bool,
    tol: float,
    max_iter: int,
    n_grid: int,
    model: int,
    res: Any,
) -> None:
    """_joint.solve_energy for one row: theta, iterations, converged into ``res[0:3]``."""
    e5 = _eval(rb, m, 0.0, 1.0, model)
    g_r, h_r, noise_r = e5[0], e5[1], _FLAT * e5[3]
    e5 = _eval(rb, m, 0.0, -1.0, model)
    g_l, h_l, noise_l = e5[0], e5[1], _FLAT * e5[3]
    solve_from(
        rb,
        m,
        lower,
        upper,
        smooth,
        g_r,
        h_r,
        noise_r,
        g_l,
        h_l,
        noise_l,
        False,
        0.0,
        0.0,
        tol,
        max_iter,
        n_grid,
        model,
        res,
    )


def solve_from(
    rb: Any,
    m: int,
    lower: float,
    upper: float,
    smooth: bool,
    g_r: float,
    h_r: float,
    noise_r: float,
    g_l: float,
    h_l: float,
    noise_l: float,
    have_bounds: bool,
    g_upper: float,
    g_lower: float,
    tol: float,
    max_iter: int,
    n_grid: int,
    model: int,
    res: Any,
) -> None:
    """:func:`solve_row` from the one-sided dV/dtheta, d2V/dtheta2 and torque noise at theta = 0
    (right, left); with ``have_bounds``, dV/dtheta at the upper limit (toward +) and the lower
    (toward -) are given, else evaluated where needed."""
    right, left = _sides(g_r, h_r, noise_r, g_l, h_l, noise_l)
    theta = 0.0
    iterations = 0.0
    converged = 1.0
    if not have_bounds and right:
        g_upper = _eval(rb, m, upper, 1.0, model)[0]
    if not have_bounds and left:
        g_lower = _eval(rb, m, lower, -1.0, model)[0]
    if right or left:
        if right:
            _descend(
                rb, m, 0.0, 1.0, lower, upper, smooth, g_r, h_r, g_upper, tol, max_iter, n_grid, model, res
            )
        else:
            _descend(
                rb, m, 0.0, -1.0, lower, upper, smooth, g_l, h_l, g_lower, tol, max_iter, n_grid, model, res
            )
        theta, iterations, converged = res[0], res[1], res[2]
    if right and left:
        _descend(rb, m, 0.0, -1.0, lower, upper, smooth, g_l, h_l, g_lower, tol, max_iter, n_grid, model, res)
    _settle(rb, m, right and left, theta, iterations, converged, res[0], res[1], res[2], tol, model, res)


def _sides(
    g_r: float, h_r: float, noise_r: float, g_l: float, h_l: float, noise_l: float
) -> tuple[bool, bool]:
    """Whether V goes downhill from theta = 0 toward + and toward - (beyond its round-off)."""
    right = (g_r < -noise_r) or (abs(g_r) <= noise_r and h_r < 0.0)
    left = (g_l > noise_l) or (abs(g_l) <= noise_l and h_l < 0.0)
    return right, left


def _settle(
    rb: Any,
    m: int,
    both: bool,
    theta: float,
    iterations: float,
    converged: float,
    theta_l: float,
    iterations_l: float,
    converged_l: float,
    tol: float,
    model: int,
    res: Any,
) -> None:
    """The end of :func:`solve_from` after its descents (theta, iterations, converged of the
    first; with ``both``, the second's, toward -, is taken where its energy is lower), kinks
    snapped: into ``res[0:3]``."""
    if both:
        e5 = _eval(rb, m, theta_l, 0.0, model)
        e_new = e5[2]
        e5 = _eval(rb, m, theta, 0.0, model)
        e_old = e5[2]
        iterations += iterations_l
        if e_new < e_old - _FLAT * abs(e_old):
            theta = theta_l
            converged = converged_l
    # _joint._snap_to_kinks
    kink = -rb[1]
    if abs(theta - kink) <= tol and theta != kink:
        e5 = _eval(rb, m, kink, -1.0, model)
        g_kl, noise_kl = e5[0], _FLAT * e5[3]
        e5 = _eval(rb, m, kink, 1.0, model)
        if g_kl <= noise_kl and e5[0] >= -_FLAT * e5[3]:
            theta = kink
    res[0] = theta
    res[1] = iterations
    res[2] = converged


def diagnose_row(
    rb: Any, m: int, theta: float, lower: float, upper: float, tol: float, model: int, out: Any
) -> None:
    """_joint.diagnose for one row into ``out[3:9]``: at_limit, stable, residual, balanced,
    within, energy (booleans as 0.0 / 1.0)."""
    e5 = _eval(rb, m, theta, 1.0, model)
    g_r, h_r, energy, torque, curv = e5[0], e5[1], e5[2], e5[3], e5[4]
    g_l, h_l = g_r, h_r
    if rb[1] + theta == 0.0:
        e5 = _eval(rb, m, theta, -1.0, model)
        g_l, h_l = e5[0], e5[1]
        torque = _max(torque, e5[3])
    noise = _FLAT * torque
    h_noise = _FLAT * curv
    at_hi = theta >= upper - LIMIT_TOL
    at_lo = theta <= lower + LIMIT_TOL
    clamped = at_hi and at_lo
    held = (at_hi and g_l <= noise) or (at_lo and g_r >= -noise) or (g_l < -noise and g_r > noise) or clamped
    stable = held or (h_l > h_noise and h_r > h_noise)
    residual = _max(_max(g_l, -g_r), 0.0)
    if at_hi:
        residual = _max(g_l, 0.0)
    if at_lo:
        residual = _max(-g_r, 0.0)
    if clamped:
        residual = 0.0
    within = theta >= lower - LIMIT_TOL and theta <= upper + LIMIT_TOL
    res_tol = 2.0 * tol * _max(_max(abs(h_l), abs(h_r)), rb[0]) + noise
    out[3] = 1.0 if (at_hi or at_lo) else 0.0
    out[4] = 1.0 if stable else 0.0
    out[5] = residual
    out[6] = 1.0 if (residual <= res_tol and within) else 0.0
    out[7] = 1.0 if within else 0.0
    out[8] = energy


def one_row(r: int, a: Any, tol: float, max_iter: int, n_grid: int, model: int, rb: Any, res: Any) -> None:
    """Solve and diagnose row ``r`` of a built joint problem into ``res`` (9): theta, iterations,
    converged, at_limit, stable, residual, balanced, within, energy. ``a`` holds the rows'
    arrays: k, f, d2min, rho, delta, chord_flat, wrap_p, wrap_q, z (M, m), bend0, rest,
    lower, upper, smooth (M,); ``rb`` is a row buffer of :func:`row_size` (m)."""
    m = len(a[1][r])
    rb[0] = a[0][r]
    rb[1] = a[9][r]
    rb[2] = a[10][r]
    for j in range(m):
        o = _ROW + _PER * j
        rb[o] = a[2][r][j]
        rb[o + 1] = a[3][r][j]
        rb[o + 2] = a[4][r][j]
        rb[o + 3] = a[5][r][j]
        rb[o + 4] = a[6][r][j]
        rb[o + 5] = a[7][r][j]
        rb[o + 6] = a[8][r][j]
        rb[o + 7] = a[1][r][j]
    finish_row(rb, m)
    solve_row(rb, m, a[11][r], a[12][r], a[13][r], tol, max_iter, n_grid, model, res)
    diagnose_row(rb, m, res[0], a[11][r], a[12][r], tol, model, res)


# -- the fused flat-reference case -------------------------------------------------------------
#: Per (segment, axis) block of the packed table (:func:`table_layout`): stiffness, lower, upper,
#: then per tendon q at ``3 + 9 q``: d2min, rho, delta, chord_flat, wrap_p, wrap_q, cross, and
#: whether the slope is convex toward + and toward - (1.0 / 0.0); then hat(u) and hat(u)^2,
#: row-major (9 each); then per tendon q at ``3 + 9 m + 18 + 7 q`` what the row code would
#: evaluate at points fixed by the table (:func:`tendon_constants`): the chord's guard, slope
#: and curvature at theta = 0 toward + and toward -, the slope at the upper limit (toward +) and
#: at the lower (toward -).
_TAB_PER = 9
_PRE_PER = 7


def block_size(m: int) -> int:
    """Length of one (segment, axis) block of the packed table for ``m`` tendons."""
    return 3 + (_TAB_PER + _PRE_PER) * m + 18


def tendon_constants(
    d2min: float,
    rho: float,
    delta: float,
    chord_flat: float,
    wrap_p: float,
    wrap_q: float,
    z: float,
    lower: float,
    upper: float,
    model: int,
) -> list[float]:
    """The last ``_PRE_PER`` entries of a tendon in a block of the packed table: the values
    :func:`_span` gives on the flat reference (zero frozen bend) at theta = 0 (toward + and -)
    and at the limits, computed by the same code, so that the fused kernel reads what it would
    have evaluated (plain Python; NaN where Python's math refuses absurd values)."""
    rb = [0.0] * row_size(1)
    rb[_ROW : _ROW + 8] = [d2min, rho, delta, chord_flat, wrap_p, wrap_q, z, 1.0]
    try:
        finish_row(rb, 1)
        right = _span(rb, _ROW, 0.0, 0.0, 1.0, model)
        left = _span(rb, _ROW, 0.0, 0.0, -1.0, model)
        at_upper = _span(rb, _ROW, upper, 0.0 + upper, 1.0, model)[1]
        at_lower = _span(rb, _ROW, lower, 0.0 + lower, -1.0, model)[1]
    except (ArithmeticError, ValueError):
        return [math.nan] * _PRE_PER
    return [rb[_ROW + 8], right[1], right[2], left[1], left[2], at_upper, at_lower]


def out_width(n: int) -> int:
    """Columns per case of the fused kernel's output (:func:`flat_case`)."""
    return 7 * n + 21


def flat_case(
    j: int,
    tab: Any,
    n: int,
    m: int,
    c1: int,
    axes: Any,
    forces: Any,
    tol: float,
    max_iter: int,
    n_grid: int,
    model: int,
    rb: Any,
    ev: Any,
    res: Any,
    sc: Any,
    out: Any,
) -> None:
    """Forward statics of case ``j`` from the flat reference straight from the packed tables,
    without building a joint problem (what :func:`selaxis.statics._problem` gathers, then the
    solve, the diagnosis and the tip pose of ``kinematics._chain``, fused).

    ``tab``: the packed table (``_kernel.flat_table``): ``n * c1`` blocks of :func:`block_size`,
    then the joint points (n, 3), z (m,), the tip length and the solid validity angle. ``axes``
    (M * n,) and ``forces`` (M * m,) are flat; ``out`` (M * :func:`out_width`) gets per case
    theta, at_limit, lower, upper, limit_margin, chord_through_fold, solid_beyond_validity (n
    each), iterations, converged, residual, stable, energy, and the tip pose (16, row-major);
    booleans as 1.0 / 0.0. ``rb``, ``ev``, ``res``, ``sc``: scratch of :func:`row_size` (m), 8,
    9 and 30 (``ev[5:8]`` holds the joint's translation while the pose is chained).
    """
    fb = j * m
    _begin_case(ev, sc)
    for i in range(n):
        a = axes[j * n + i]
        _setup_joint(tab, i, a, n, m, c1, forces, fb, rb, res)
        base = (i * c1 + a) * block_size(m)
        lo = tab[base + 1]
        hi = tab[base + 2]
        # res holds the joint's values at 0 and at the limits (_setup_joint) until solve_from writes it
        solve_from(
            rb,
            m,
            lo,
            hi,
            res[0] != 0.0,
            res[1],
            res[2],
            res[3],
            res[4],
            res[5],
            res[6],
            True,
            res[7],
            res[8],
            tol,
            max_iter,
            n_grid,
            model,
            res,
        )
        _finish_joint(tab, i, a, n, m, c1, forces, fb, tol, model, rb, ev, res, sc, out, j * out_width(n))
    _end_case(tab, n, m, c1, ev, sc, out, j * out_width(n))


def _begin_case(ev: Any, sc: Any) -> None:
    """Zero a case's running sums (``ev[0:5]``: iterations, converged, residual, stable,
    energy) and its pose (``sc``: identity rotation, zero translation)."""
    ev[0] = 0.0
    ev[1] = 1.0
    ev[2] = 0.0
    ev[3] = 1.0
    ev[4] = 0.0
    # running pose: R_cum row-major in sc[0:9], R_i in sc[9:18], the product in sc[18:27], p_cum in sc[27:30]
    for r in range(30):
        sc[r] = 0.0
    sc[0] = 1.0
    sc[4] = 1.0
    sc[8] = 1.0


def _setup_joint(
    tab: Any, i: int, a: int, n: int, m: int, c1: int, forces: Any, fb: int, rb: Any, pre: Any
) -> None:
    """Joint ``i`` on axis ``a`` of a case with forces at ``fb``: its row buffer ``rb`` from the
    packed table, and into ``pre[0:9]`` whether it is smooth, then dV/dtheta, d2V/dtheta2 and
    the torque noise at 0 toward + and toward -, and dV/dtheta at the upper and the lower limit
    (the arguments of :func:`solve_from`)."""
    bs = block_size(m)
    zo = n * c1 * bs + 3 * n
    base = (i * c1 + a) * bs
    # smooth: for each side some pulled tendon is concave on, every pulled slope is convex
    smooth = True
    for kk in range(2):
        sign = 1.0 if kk == 0 else -1.0
        reach = False
        allok = True
        for q in range(m):
            if forces[fb + q] > 0.0:
                if _sign(tab[zo + q]) == sign:
                    reach = True
                if tab[base + 3 + _TAB_PER * q + 7 + kk] == 0.0:
                    allok = False
        if reach and not allok:
            smooth = False
    k = tab[base]
    rb[0] = k
    rb[1] = 0.0
    rb[2] = 0.0
    pre_at = base + 3 + _TAB_PER * m + 18
    # dV/dtheta, d2V/dtheta2 and the torque scale at 0 (toward +, -), dV/dtheta at the limits:
    # _eval's sums, in its order, of the table's values at these fixed points
    g_r = 0.0
    h_r = 0.0
    t_r = 0.0
    g_l = 0.0
    h_l = 0.0
    t_l = 0.0
    g_u = 0.0
    g_d = 0.0
    for q in range(m):
        o = _ROW + _PER * q
        t = base + 3 + _TAB_PER * q
        for u in range(6):
            rb[o + u] = tab[t + u]
        fq = forces[fb + q]
        rb[o + 6] = tab[zo + q]
        rb[o + 7] = fq
        p = pre_at + _PRE_PER * q
        rb[o + 8] = tab[p]
        if fq == 0.0:
            continue
        g_r += fq * tab[p + 1]
        h_r += fq * tab[p + 2]
        t_r += fq * abs(tab[p + 1])
        g_l += fq * tab[p + 3]
        h_l += fq * tab[p + 4]
        t_l += fq * abs(tab[p + 3])
        g_u += fq * tab[p + 5]
        g_d += fq * tab[p + 6]
    lo = tab[base + 1]
    hi = tab[base + 2]
    ke = k * (0.0 - 0.0)
    pre[0] = 1.0 if smooth else 0.0
    pre[1] = ke + g_r
    pre[2] = k + h_r
    pre[3] = _FLAT * (abs(ke) + t_r + EPS)
    pre[4] = ke + g_l
    pre[5] = k + h_l
    pre[6] = _FLAT * (abs(ke) + t_l + EPS)
    pre[7] = k * (hi - 0.0) + g_u
    pre[8] = k * (lo - 0.0) + g_d


def _finish_joint(
    tab: Any,
    i: int,
    a: int,
    n: int,
    m: int,
    c1: int,
    forces: Any,
    fb: int,
    tol: float,
    model: int,
    rb: Any,
    ev: Any,
    res: Any,
    sc: Any,
    out: Any,
    ob: int,
) -> None:
    """Joint ``i`` solved (theta, iterations, converged in ``res[0:3]``): diagnosed, written
    into the case's output at ``ob``, added to its running sums and chained onto its pose."""
    bs = block_size(m)
    seg = n * c1 * bs
    zo = seg + 3 * n
    base = (i * c1 + a) * bs
    lo = tab[base + 1]
    hi = tab[base + 2]
    diagnose_row(rb, m, res[0], lo, hi, tol, model, res)
    th = res[0]
    out[ob + i] = th
    out[ob + n + i] = res[3]
    out[ob + 2 * n + i] = lo
    out[ob + 3 * n + i] = hi
    out[ob + 4 * n + i] = _min(hi - th, th - lo)
    ev[0] = max(ev[0], res[1])
    ev[1] = 1.0 if (ev[1] != 0.0 and res[2] != 0.0 and res[6] != 0.0) else 0.0
    ev[2] = _max(ev[2], res[5])
    ev[3] = 1.0 if (ev[3] != 0.0 and res[4] != 0.0) else 0.0
    ev[4] += res[8]
    fold = 0.0
    if model == 2:
        side = _sign(th)
        for q in range(m):
            zq = _sign(tab[zo + q])
            s_q = side if side != 0.0 else zq
            if forces[fb + q] > 0.0 and s_q != zq and abs(th) > tab[base + 3 + _TAB_PER * q + 6]:
                fold = 1.0
    out[ob + 5 * n + i] = fold
    out[ob + 6 * n + i] = 1.0 if (a == 0 and abs(th) > tab[zo + m + 1]) else 0.0
    # R_i = I + sin(th) W + (1 - cos(th)) W^2; t_i = q_i - R_i q_i; p += R_cum t_i; R_cum = R_cum R_i
    sn = math.sin(th)
    cs1 = 1.0 - math.cos(th)
    w = base + 3 + _TAB_PER * m
    for r in range(3):
        for q in range(3):
            sc[9 + 3 * r + q] = (
                (1.0 if r == q else 0.0) + sn * tab[w + 3 * r + q] + cs1 * tab[w + 9 + 3 * r + q]
            )
    p0 = tab[seg + 3 * i]
    p1 = tab[seg + 3 * i + 1]
    p2 = tab[seg + 3 * i + 2]
    for r in range(3):
        ev[5 + r] = (p0 if r == 0 else (p1 if r == 1 else p2)) - (
            sc[9 + 3 * r] * p0 + sc[10 + 3 * r] * p1 + sc[11 + 3 * r] * p2
        )
    for r in range(3):
        sc[27 + r] += sc[3 * r] * ev[5] + sc[3 * r + 1] * ev[6] + sc[3 * r + 2] * ev[7]
    for r in range(3):
        for q in range(3):
            sc[18 + 3 * r + q] = (
                sc[3 * r] * sc[9 + q] + sc[3 * r + 1] * sc[12 + q] + sc[3 * r + 2] * sc[15 + q]
            )
    for r in range(9):
        sc[r] = sc[18 + r]


def _end_case(tab: Any, n: int, m: int, c1: int, ev: Any, sc: Any, out: Any, ob: int) -> None:
    """A case's running sums and tip pose (the last body's pose times the tip offset) into its
    output at ``ob``."""
    length = tab[n * c1 * block_size(m) + 3 * n + m]
    c = ob + 7 * n
    for r in range(5):
        out[c + r] = ev[r]
    t = c + 5
    for r in range(3):
        for q in range(3):
            out[t + 4 * r + q] = sc[3 * r + q]
        out[t + 4 * r + 3] = sc[27 + r] + sc[3 * r] * length
        out[t + 12 + r] = 0.0
    out[t + 15] = 1.0


# -- many cases in lockstep ---------------------------------------------------------------------
#: Per descent in the lockstep scratch ``ds``: theta, iterations, converged, x, lo, hi (as
#: :func:`_bracket` writes them), and its direction s; two descents per joint.
_DESCENT = 7


def lockstep_cases(
    j0: int,
    j1: int,
    tab: Any,
    n: int,
    m: int,
    c1: int,
    axes: Any,
    forces: Any,
    tol: float,
    max_iter: int,
    n_grid: int,
    model: int,
    rbs: Any,
    pres: Any,
    ds: Any,
    jobs: Any,
    done: Any,
    ev: Any,
    res: Any,
    sc: Any,
    out: Any,
) -> None:
    """Cases ``j0`` to ``j1 - 1`` as :func:`flat_case` solves them, with the same arithmetic in
    another order: every joint set up and bracketed, then the Newton steps of all their
    descents run in lockstep (one step of each per sweep: the steps of different joints do not
    wait on each other, where one joint's steps do), then each joint settled, diagnosed and
    chained. Case ``j`` goes to ``out`` at ``(j - j0) * out_width(n)``. Scratch for J =
    (j1 - j0) n joints: ``rbs`` (J, row_size(m)), ``pres`` (J, 9), ``ds`` (2 J _DESCENT),
    ``jobs`` (2 J ints), ``done`` (2 J booleans); ``ev``, ``res``, ``sc`` as for flat_case."""
    bs = block_size(m)
    n_jobs = 0
    for jj in range(j1 - j0):
        j = j0 + jj
        for i in range(n):
            a = axes[j * n + i]
            jt = jj * n + i
            rb = rbs[jt]
            pre = pres[jt]
            _setup_joint(tab, i, a, n, m, c1, forces, j * m, rb, pre)
            lo = tab[(i * c1 + a) * bs + 1]
            hi = tab[(i * c1 + a) * bs + 2]
            right, left = _sides(pre[1], pre[2], pre[3], pre[4], pre[5], pre[6])
            o = 2 * _DESCENT * jt
            if right:
                _bracket(rb, m, 0.0, 1.0, lo, hi, pre[0] != 0.0, pre[1], pre[2], pre[7], n_grid, model, ds, o)
                ds[o + 6] = 1.0
            elif left:
                _bracket(
                    rb, m, 0.0, -1.0, lo, hi, pre[0] != 0.0, pre[4], pre[5], pre[8], n_grid, model, ds, o
                )
                ds[o + 6] = -1.0
            if (right or left) and ds[o + 2] == 0.0:
                jobs[n_jobs] = 2 * jt
                n_jobs += 1
            if right and left:
                o += _DESCENT
                _bracket(
                    rb, m, 0.0, -1.0, lo, hi, pre[0] != 0.0, pre[4], pre[5], pre[8], n_grid, model, ds, o
                )
                ds[o + 6] = -1.0
                if ds[o + 2] == 0.0:
                    jobs[n_jobs] = 2 * jt + 1
                    n_jobs += 1
    _steps_in_lockstep(rbs, m, ds, jobs, done, n_jobs, tol, max_iter, model)
    width = out_width(n)
    for jj in range(j1 - j0):
        j = j0 + jj
        _begin_case(ev, sc)
        for i in range(n):
            a = axes[j * n + i]
            jt = jj * n + i
            rb = rbs[jt]
            pre = pres[jt]
            right, left = _sides(pre[1], pre[2], pre[3], pre[4], pre[5], pre[6])
            o = 2 * _DESCENT * jt
            theta = 0.0
            iterations = 0.0
            converged = 1.0
            if right or left:
                theta, iterations, converged = ds[o], ds[o + 1], ds[o + 2]
            b = o + _DESCENT
            _settle(
                rb,
                m,
                right and left,
                theta,
                iterations,
                converged,
                ds[b],
                ds[b + 1],
                ds[b + 2],
                tol,
                model,
                res,
            )
            _finish_joint(tab, i, a, n, m, c1, forces, j * m, tol, model, rb, ev, res, sc, out, jj * width)
        _end_case(tab, n, m, c1, ev, sc, out, jj * width)


def _steps_in_lockstep(
    rbs: Any, m: int, ds: Any, jobs: Any, done: Any, n_jobs: int, tol: float, max_iter: int, model: int
) -> None:
    """The Newton steps of :func:`_descend` (from ``start`` 0) for the descents ``jobs[:n_jobs]``
    (descent ``d`` of joint ``d // 2`` at ``ds[_DESCENT d]``), one step of each active descent per
    sweep, until each is done or has taken ``max_iter``: theta, iterations, converged into
    ``ds``, as :func:`_descend` writes them."""
    active = n_jobs
    it = 0
    while active > 0 and it < max_iter:
        it += 1
        for k in range(active):
            o = _DESCENT * jobs[k]
            x, lo_a, hi_a, last = _step(
                rbs[jobs[k] // 2], m, 0.0, ds[o + 6], ds[o + 3], ds[o + 4], ds[o + 5], tol, model
            )
            ds[o + 3] = x
            ds[o + 4] = lo_a
            ds[o + 5] = hi_a
            done[k] = last
        kept = 0
        for k in range(active):
            d = jobs[k]
            if done[k]:
                o = _DESCENT * d
                ds[o] = 0.0 + ds[o + 6] * ds[o + 3]
                ds[o + 1] = it
                ds[o + 2] = 1.0
            else:
                jobs[kept] = d
                kept += 1
        active = kept
    for k in range(active):  # no convergence within max_iter: converged stays 0
        o = _DESCENT * jobs[k]
        ds[o] = 0.0 + ds[o + 6] * ds[o + 3]
        ds[o + 1] = max_iter
