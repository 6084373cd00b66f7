"""The per-joint solve of :mod:`selaxis._joint`, one row (joint of one case) at a time, in scalar
arithmetic: the same formulas and branches as the batched NumPy reference, written so that
Numba can compile it (:mod:`selaxis._kernel`) and plain Python can run it for a single case
without the batch machinery (no compiler involved).

Rows are those of a built :class:`selaxis._joint.JointProblem`: stiffness ``k`` (M,), forces
``f`` (M, m), the span model's constants (M, m), its frozen bend ``bend0`` (M,), the limits and
the ``smooth`` flags (M,), the springs' rest angles (M,; zeros where there is no rest).
``model`` is 0 for "wrap", 1 for "arc", 2 for "chord". Divisions that NumPy lets become inf or
NaN go through :func:`_div`, so that plain Python does the same.
"""

from __future__ import annotations

import math

EPS = 2.220446049250313e-16
_FLAT = 64 * EPS
LIMIT_TOL = 64 * EPS * math.pi
MODEL_CODES = {"wrap": 0, "arc": 1, "chord": 2}


def _div(a, b):
    if b == 0.0:
        if a == 0.0 or a != a:
            return math.nan
        return math.inf if (a > 0.0) == (math.copysign(1.0, b) > 0.0) else -math.inf
    return a / b


def _max(a, b):
    """np.maximum: NaN if either is NaN (Python's max depends on the order)."""
    if a != a or b != b:
        return math.nan
    return a if a >= b else b


def _min(a, b):
    """np.minimum, NaN-propagating like it."""
    if a != a or b != b:
        return math.nan
    return a if a <= b else b


def _sign(x):
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0


def _span(c, theta, bend, direction, model, j, out):
    """Span, slope and curvature of tendon j of row ``c`` (a tuple of the row's arrays) into ``out``."""
    d2min, rho, delta, chord_flat, wrap_p, wrap_q, z = c[2], c[3], c[4], c[5], c[6], c[7], c[8]
    zsign = _sign(z[j])
    side = _sign(bend)
    if side == 0.0:
        side = zsign if direction == 0.0 else direction
    concave = side == zsign
    rho_j = rho[j]
    tiny = math.sqrt(EPS) * math.sqrt(rho_j + d2min[j] + EPS)
    absz = abs(z[j])
    if concave or model == 2:
        half = 0.5 * (theta - delta[j])
        co = math.cos(half)
        si = math.sin(half)
        d = math.sqrt(d2min[j] + 2.0 * rho_j * co * co)
        if d > tiny:
            c_over_d = co / d
        else:
            c_over_d = 1.0 / math.sqrt(2.0 * rho_j + EPS)
        d1 = -rho_j * si * c_over_d
        d2 = -(0.5 * rho_j * (co * co - si * si) + d1 * d1) / _max(d, tiny)
        out[0] = d
        out[1] = d1
        out[2] = d2
    elif model == 0:
        x = wrap_p[j] + absz * abs(bend)
        q = wrap_q[j]
        wrap = math.hypot(x, q)
        safe = _max(wrap, tiny)
        out[0] = wrap
        out[1] = side * absz * x / safe
        out[2] = (absz * q) ** 2 / safe**3
    else:
        out[0] = chord_flat[j] + absz * abs(bend)
        out[1] = side * absz
        out[2] = 0.0


def _eval(c, theta, direction, model, out):
    """Into ``out``: dV/dtheta, d2V/dtheta2, V, the torque scale ``|k e| + sum f |s'|`` (+ EPS)
    and the curvature scale ``k + sum f |s''|`` of row ``c`` at ``theta``, one-sided toward
    ``direction`` at a zero summed bend (0: each tendon's own pulling side)."""
    k, f, bend0, rest, tmp = c[0], c[1], c[9], c[10], c[11]
    e = theta - rest
    g = 0.0
    h = 0.0
    v = 0.0
    t = 0.0
    cv = 0.0
    bend = bend0 + theta
    for j in range(len(f)):
        fj = f[j]
        if fj == 0.0:  # a slack tendon adds nothing (the batched build drops its column too)
            continue
        _span(c, theta, bend, direction, model, j, tmp)
        v += fj * tmp[0]
        g += fj * tmp[1]
        h += fj * tmp[2]
        t += fj * abs(tmp[1])
        cv += fj * abs(tmp[2])
    out[0] = k * e + g
    out[1] = k + h
    out[2] = 0.5 * k * e * e + v
    out[3] = abs(k * e) + t + EPS
    out[4] = k + cv


def _descend(c, start, s, lower, upper, smooth, g0, h0, tol, max_iter, n_grid, model, ev, res):
    """From ``start`` downhill along ``s`` (+1 / -1) to the first minimum (_joint._descend);
    writes theta, iterations, converged into ``res[0:3]``."""
    bend0 = c[9]
    bound = upper if s > 0 else lower
    span = _max(s * (bound - start), 0.0)
    lo = 0.0
    hi = span
    g_lo = s * g0
    _eval(c, bound, s, model, ev)
    g_hi = s * ev[0]
    if g_lo >= 0.0 and h0 < 0.0 and span > 0.0:
        nudge = _min(math.sqrt(EPS), 0.5 * span)
        _eval(c, start + s * nudge, s, model, ev)
        g_n = s * ev[0]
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
            _eval(c, start + s * tau, s, model, ev)
            dv = s * ev[0]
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
        _eval(c, start + s * tk, s, model, ev)
        g_k = s * ev[0]
        if g_k >= 0.0:
            if not lo < tk:
                _eval(c, start, s, model, ev)
                lo = 0.0
                g_lo = s * ev[0]
            hi = tk
            g_hi = g_k
            found = True
            _eval(c, start + s * tk, -s, model, ev)
            on_kink = s * ev[0] < 0.0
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
        lo_a = lo
        hi_a = hi
        done = False
        for it in range(1, max_iter + 1):
            _eval(c, start + s * x, s, model, ev)
            g = s * ev[0]
            h = ev[1]
            if g < 0.0:
                lo_a = x
            if g >= 0.0:
                hi_a = x
            newton = x - _div(g, h)
            if h > 0.0 and newton >= lo_a and newton <= hi_a:
                x_new = newton
            else:
                x_new = 0.5 * (lo_a + hi_a)
            done = abs(x_new - x) < 0.5 * tol or hi_a - lo_a < tol
            x = x_new
            if done:
                iterations = it
                converged = True
                break
        theta = start + s * x
        if not done:
            iterations = max_iter
    res[0] = theta
    res[1] = iterations
    res[2] = 1.0 if converged else 0.0


def solve_row(c, lower, upper, smooth, tol, max_iter, n_grid, model, ev, res):
    """_joint.solve_energy for one row: theta, iterations, converged into ``res[0:3]``."""
    _eval(c, 0.0, 1.0, model, ev)
    g_r, h_r, noise_r = ev[0], ev[1], _FLAT * ev[3]
    _eval(c, 0.0, -1.0, model, ev)
    g_l, h_l, noise_l = ev[0], ev[1], _FLAT * ev[3]
    right = (g_r < -noise_r) or (abs(g_r) <= noise_r and h_r < 0.0)
    left = (g_l > noise_l) or (abs(g_l) <= noise_l and h_l < 0.0)
    theta = 0.0
    iterations = 0.0
    converged = 1.0
    if right or left:
        if right:
            _descend(c, 0.0, 1.0, lower, upper, smooth, g_r, h_r, tol, max_iter, n_grid, model, ev, res)
        else:
            _descend(c, 0.0, -1.0, lower, upper, smooth, g_l, h_l, tol, max_iter, n_grid, model, ev, res)
        theta, iterations, converged = res[0], res[1], res[2]
    if right and left:
        _descend(c, 0.0, -1.0, lower, upper, smooth, g_l, h_l, tol, max_iter, n_grid, model, ev, res)
        _eval(c, res[0], 0.0, model, ev)
        e_new = ev[2]
        _eval(c, theta, 0.0, model, ev)
        e_old = ev[2]
        iterations += res[1]
        if e_new < e_old - _FLAT * abs(e_old):
            theta = res[0]
            converged = res[2]
    # _joint._snap_to_kinks
    kink = -c[9]
    if abs(theta - kink) <= tol and theta != kink:
        _eval(c, kink, -1.0, model, ev)
        g_kl, noise_kl = ev[0], _FLAT * ev[3]
        _eval(c, kink, 1.0, model, ev)
        if g_kl <= noise_kl and ev[0] >= -_FLAT * ev[3]:
            theta = kink
    res[0] = theta
    res[1] = iterations
    res[2] = converged


def diagnose_row(c, theta, lower, upper, tol, model, ev, out):
    """_joint.diagnose for one row into ``out[3:9]``: at_limit, stable, residual, balanced,
    within, energy (booleans as 0.0 / 1.0)."""
    _eval(c, theta, 1.0, model, ev)
    g_r, h_r, energy, torque, curv = ev[0], ev[1], ev[2], ev[3], ev[4]
    g_l, h_l = g_r, h_r
    if c[9] + theta == 0.0:
        _eval(c, theta, -1.0, model, ev)
        g_l, h_l = ev[0], ev[1]
        torque = _max(torque, ev[3])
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
    res_tol = 2.0 * tol * _max(_max(abs(h_l), abs(h_r)), c[0]) + noise
    out[3] = 1.0 if (at_hi or at_lo) else 0.0
    out[4] = 1.0 if stable else 0.0
    out[5] = residual
    out[6] = 1.0 if (residual <= res_tol and within) else 0.0
    out[7] = 1.0 if within else 0.0
    out[8] = energy


def one_row(r, a, tol, max_iter, n_grid, model, tmp, ev, res):
    """Solve and diagnose row ``r`` into ``res`` (9): theta, iterations, converged, at_limit,
    stable, residual, balanced, within, energy. ``a`` holds the rows' arrays: k, f, d2min, rho,
    delta, chord_flat, wrap_p, wrap_q, z, bend0, rest, lower, upper, smooth."""
    c = (
        a[0][r],
        a[1][r],
        a[2][r],
        a[3][r],
        a[4][r],
        a[5][r],
        a[6][r],
        a[7][r],
        a[8][r],
        a[9][r],
        a[10][r],
        tmp,
    )
    solve_row(c, a[11][r], a[12][r], a[13][r], tol, max_iter, n_grid, model, ev, res)
    diagnose_row(c, res[0], a[11][r], a[12][r], tol, model, ev, res)


def flat_case(j, tab, axes, forces, tol, max_iter, n_grid, model, tmp, ev, res, sc, out):
    """Forward statics of case ``j`` from the flat reference straight from the element's tables,
    without building a joint problem (what :func:`selaxis.statics._problem` gathers, then the
    solve, the diagnosis and the tip pose of ``kinematics._chain``, fused).

    ``tab``: stiffness (N, C+1); d2min, rho, delta, chord_flat, wrap_p, wrap_q, cross (N, C+1, m);
    z (m,); lower, upper (N, C+1); slope_convex (2, N, C+1, m); hat(u), hat(u)^2 (N, C+1, 3, 3);
    joint points (N, 3); the tip length. ``out``: theta, at_limit, lower, upper (M, N),
    chord_through_fold (M, N), per case iterations, converged, residual, stable, energy (M,),
    tip (M, 4, 4). ``sc``: scratch (30,) for the running pose.
    """
    stiff, d2min, rho, delta, chord_flat, wrap_p, wrap_q, cross, z = (
        tab[0],
        tab[1],
        tab[2],
        tab[3],
        tab[4],
        tab[5],
        tab[6],
        tab[7],
        tab[8],
    )
    lower_t, upper_t, sconv, w1, w2, qpts, length = (
        tab[9],
        tab[10],
        tab[11],
        tab[12],
        tab[13],
        tab[14],
        tab[15],
    )
    o_theta, o_at, o_lo, o_hi, o_fold, o_iter, o_conv, o_res, o_stab, o_en, o_tip = (
        out[0],
        out[1],
        out[2],
        out[3],
        out[4],
        out[5],
        out[6],
        out[7],
        out[8],
        out[9],
        out[10],
    )
    f = forces[j]
    m = len(f)
    n = axes.shape[1]
    it_max = 0.0
    conv = True
    res_max = 0.0
    stab = True
    energy = 0.0
    # running pose: R_cum row-major in sc[0:9], R_i in sc[9:18], the product in sc[18:27], p_cum in sc[27:30]
    for r in range(30):
        sc[r] = 0.0
    sc[0] = sc[4] = sc[8] = 1.0
    for i in range(n):
        a = axes[j, i]
        smooth = True
        for kk in range(2):
            sign = 1.0 if kk == 0 else -1.0
            reach = False
            allok = True
            for q in range(m):
                if f[q] > 0.0:
                    if _sign(z[q]) == sign:
                        reach = True
                    if not sconv[kk, i, a, q]:
                        allok = False
            if reach and not allok:
                smooth = False
        c = (
            stiff[i, a],
            f,
            d2min[i, a],
            rho[i, a],
            delta[i, a],
            chord_flat[i, a],
            wrap_p[i, a],
            wrap_q[i, a],
            z,
            0.0,
            0.0,
            tmp,
        )
        lo = lower_t[i, a]
        hi = upper_t[i, a]
        solve_row(c, lo, hi, smooth, tol, max_iter, n_grid, model, ev, res)
        diagnose_row(c, res[0], lo, hi, tol, model, ev, res)
        th = res[0]
        o_theta[j, i] = th
        o_at[j, i] = res[3] != 0.0
        o_lo[j, i] = lo
        o_hi[j, i] = hi
        it_max = max(it_max, res[1])
        conv = conv and res[2] != 0.0 and res[6] != 0.0
        res_max = _max(res_max, res[5])
        stab = stab and res[4] != 0.0
        energy += res[8]
        fold = False
        if model == 2:
            side = _sign(th)
            for q in range(m):
                s_q = side if side != 0.0 else _sign(z[q])
                if f[q] > 0.0 and s_q != _sign(z[q]) and abs(th) > cross[i, a, q]:
                    fold = True
        o_fold[j, i] = fold
        # R_i = I + sin(th) W + (1 - cos(th)) W^2; t_i = q_i - R_i q_i; p += R_cum t_i; R_cum = R_cum R_i
        sn = math.sin(th)
        cs1 = 1.0 - math.cos(th)
        for r in range(3):
            for q in range(3):
                sc[9 + 3 * r + q] = (1.0 if r == q else 0.0) + sn * w1[i, a, r, q] + cs1 * w2[i, a, r, q]
        for r in range(3):
            t_r = qpts[i, r] - (
                sc[9 + 3 * r] * qpts[i, 0] + sc[10 + 3 * r] * qpts[i, 1] + sc[11 + 3 * r] * qpts[i, 2]
            )
            tmp[r] = t_r
        for r in range(3):
            sc[27 + r] += sc[3 * r] * tmp[0] + sc[3 * r + 1] * tmp[1] + sc[3 * r + 2] * tmp[2]
        for r in range(3):
            for q in range(3):
                sc[18 + 3 * r + q] = (
                    sc[3 * r] * sc[9 + q] + sc[3 * r + 1] * sc[12 + q] + sc[3 * r + 2] * sc[15 + q]
                )
        for r in range(9):
            sc[r] = sc[18 + r]
    o_iter[j] = it_max
    o_conv[j] = conv
    o_res[j] = res_max
    o_stab[j] = stab
    o_en[j] = energy
    for r in range(3):
        for s in range(3):
            o_tip[j, r, s] = sc[3 * r + s]
        o_tip[j, r, 3] = sc[27 + r] + sc[3 * r] * length
        o_tip[j, 3, r] = 0.0
    o_tip[j, 3, 3] = 1.0
