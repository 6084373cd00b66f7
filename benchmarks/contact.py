"""Cost of self-contact: the compiled check per case and the batched constrained solve per case.

Run: ``.venv/bin/python benchmarks/contact.py [--cases 100000] [--solve 2000] [--seed 0]``.
The paper element, random axis selections, random forces 0-20 N on both tendons:

* the check (``selaxis.contact.pair_separations``, compiled and NumPy) on the solved angles of
  ``--cases`` cases, and on a near-flat batch (forces 0-3 N) where the pose-free bound decides;
* forward statics of ``--solve`` cases with and without ``self_contact``: the interpenetrating
  cases, what the batched SQP costs per case, how many it leaves to SLSQP and how many neither
  settles; every converged result is checked for interpenetration;
* the constrained solve alone on those interpenetrating cases, per case: the batched SQP with its
  NumPy pieces, the compiled loop and the compiled pieces in the NumPy loop, and the
  one-case-at-a-time SLSQP reference on ``--reference`` of them, all in this process;
* single calls on the mix of ``benchmarks/statics.py`` (one tendon, 0-6 N; ``--single`` of its
  interpenetrating cases): ``forward_statics`` one case at a time, its contact-limited solve
  with NumPy pieces (``SELAXIS_BACKEND=numpy``), the compiled SQP loop (the compiled check is
  loaded here) and the compiled pieces in the NumPy loop (as before the loop was compiled),
  beside the paper-style fixed point and the paper's model on the same inputs, and the
  constrained solve alone, in CPU time of the calling thread (what other jobs on a shared
  machine change least); and the compiled single call straight from the element's tables
  (``selaxis._contact_solver.single_contact``) beside the batched path it skips.
"""

from __future__ import annotations

import argparse
import os
import time
from contextlib import nullcontext
from unittest.mock import patch

import numpy as np

import selaxis as sx
import selaxis._contact_solver as S
import selaxis.contact as C


def best_of(fn, repeats: int = 3, clock=time.perf_counter) -> float:  # type: ignore[no-untyped-def]
    best = np.inf
    for _ in range(repeats):
        t = clock()
        fn()
        best = min(best, clock() - t)
    return best


def batch(el: sx.Element, rng: np.random.Generator, m: int, f_max: float) -> tuple[np.ndarray, np.ndarray]:
    axes = np.stack([rng.integers(0, int(c) + 1, m) for c in el.n_candidates], -1)
    return axes, rng.uniform(0.0, f_max, (m, el.n_tendons))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--cases", type=int, default=100_000)
    ap.add_argument("--solve", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--reference", type=int, default=20)
    ap.add_argument("--single", type=int, default=40, help="single contact-limited calls timed")
    args = ap.parse_args()
    el = sx.Element.default()
    rng = np.random.default_rng(args.seed)
    limit = C.CONTACT_TOL * el.length
    for f_max in (20.0, 3.0):
        axes, forces = batch(el, rng, args.cases, f_max)
        theta = sx.forward_statics(el, axes, forces, strict=False, self_contact=False).theta
        C.pair_separations(el, axes[:8], theta[:8], None, kind="compiled")  # compile / load
        k = min(args.cases, 20_000)
        t_c = best_of(lambda a=axes, t=theta: C.pair_separations(el, a, t, None, kind="compiled"))
        t_n = best_of(lambda a=axes[:k], t=theta[:k]: C.pair_separations(el, a, t, None, kind="numpy"), 1)
        sep = C.pair_separations(el, axes, theta, None, kind="compiled")
        bad = int((sep < -limit).any(-1).sum())
        print(
            f"check, forces 0-{f_max:g} N: compiled {1e6 * t_c / args.cases:6.2f} us/case, "
            f"NumPy {1e6 * t_n / k:6.1f} us/case; {bad}/{args.cases} interpenetrate in the paper's model"
        )

    axes, forces = batch(el, rng, args.solve, 20.0)
    times: dict[str, float] = {}
    counts: dict[str, int] = {}
    solve, slsqp = S.solve_contact, S.constrained_equilibrium

    captured: list = []

    def timed_solve(*a, **k):  # type: ignore[no-untyped-def]
        captured.append((a, k))
        t = time.perf_counter()
        sol = solve(*a, **k)
        times["sqp"] = times.get("sqp", 0.0) + time.perf_counter() - t
        counts["sqp"] = counts.get("sqp", 0) + len(sol.converged)
        counts["left"] = counts.get("left", 0) + int((~sol.converged).sum())
        return sol

    def timed_slsqp(*a, **k):  # type: ignore[no-untyped-def]
        t = time.perf_counter()
        sol = slsqp(*a, **k)
        times["slsqp"] = times.get("slsqp", 0.0) + time.perf_counter() - t
        return sol

    with (
        patch.object(S, "solve_contact", timed_solve),
        patch.object(S, "constrained_equilibrium", timed_slsqp),
    ):
        sx.forward_statics(el, axes[:20], forces[:20], strict=False, self_contact=True)  # warm up
        times.clear()
        counts.clear()
        captured.clear()
        t = time.perf_counter()
        sx.forward_statics(el, axes, forces, strict=False, self_contact=False)
        t_free = time.perf_counter() - t
        t = time.perf_counter()
        eq = sx.forward_statics(el, axes, forces, strict=False, self_contact=True)
        t_all = time.perf_counter() - t
    sep = C.body_separation(el, axes, eq.theta)
    deep = int((eq.converged & (sep < -limit).any((-2, -1))).sum())
    n_sqp = max(counts.get("sqp", 0), 1)
    print(
        f"forward statics of {args.solve} cases: paper's model {1e6 * t_free / args.solve:.1f} us/case, "
        f"with self-contact {1e6 * t_all / args.solve:.0f} us/case"
    )
    print(
        f"  re-solved with contact: {counts.get('sqp', 0)} cases, batched SQP "
        f"{1e3 * times.get('sqp', 0.0) / n_sqp:.2f} ms/case; {counts.get('left', 0)} left to SLSQP "
        f"({times.get('slsqp', 0.0):.2f} s); not converged {int((~eq.converged).sum())}; "
        f"converged and interpenetrating {deep}"
    )
    if captured:
        side_by_side(captured, args.reference)
    single_calls(el, args.single)


def numpy_loop(el, ax, theta, lower, upper, frozen, prob, tol, max_iter):  # type: ignore[no-untyped-def]
    """The compiled loop handing every case back at its first iteration: the NumPy loop with the
    compiled pieces (as before the loop was compiled)."""
    from selaxis import _contact_loop_jit as L

    r, n = theta.shape
    s = C._all_pairs(n + 1).shape[0] * S._SLOTS
    status = np.full(r, L.HANDED_BACK)
    return (
        theta.copy(),
        np.zeros((r, s)),
        np.full((r, s), -1),
        np.zeros(r, np.int64),
        np.full(r, np.inf),
        status,
    )


def side_by_side(captured: list, n_reference: int) -> None:
    """The constrained solve of the captured contact cases: NumPy and compiled pieces of the batched
    SQP, and SLSQP on the first ``n_reference`` of them (per case, one process)."""
    from selaxis.gravity import take_cases

    (el, ax, th0, lo, hi, fz, prob, grav, _kind, tol), kw = captured[0]
    r, n = th0.shape
    out = []
    # "compiled pieces, NumPy loop": the compiled pieces (separations, features, gaps, step QP,
    # onset) in the NumPy loop, as the compiled kind ran before the whole loop was compiled.
    for kind in ("numpy", "compiled", "compiled pieces, NumPy loop"):
        pieces = kind.startswith("compiled ")
        with patch.object(S, "_compiled_loop", numpy_loop) if pieces else nullcontext():
            t = time.thread_time()
            sol = C.solve_contact(el, ax, th0, lo, hi, fz, prob, grav, kind.split(" ")[0], tol, **kw)
            spent = time.thread_time() - t
        out.append(f"{kind} {1e3 * spent / r:.2f} ms/case ({int((~sol.converged).sum())} left)")
    k = min(n_reference, r)
    idx = np.arange(k)
    sub, sub_g = take_cases(prob, grav, idx, n)
    energy = S._slsqp_energy(sub, sub_g, n)
    t = time.perf_counter()
    C.constrained_equilibrium(
        el,
        ax[:k],
        th0[:k],
        lo[:k],
        hi[:k],
        None if fz is None else fz.take(idx),
        energy,
        tol,
        -sub.model.bend0[:, 0].reshape(k, n),
    )
    out.append(f"SLSQP reference {1e3 * (time.perf_counter() - t) / k:.1f} ms/case ({k} cases)")
    print(f"  constrained solve of the {r} cases alone: " + "; ".join(out))


def thread_time(fn) -> float:  # type: ignore[no-untyped-def]
    """CPU seconds of the calling thread, best of two."""
    return best_of(fn, 2, time.thread_time)


def single_calls(el: sx.Element, count: int) -> None:
    """One call per case on the statics benchmark's mix: the interpenetrating cases' forward
    statics with contact (NumPy and compiled pieces), the paper-style fixed point and the paper's
    model on them, per call."""
    rng = np.random.default_rng(1)
    m = 4000
    axes = rng.integers(0, el.n_candidates + 1, size=(m, el.n_segments))
    forces = np.zeros((m, el.n_tendons))
    forces[np.arange(m), rng.integers(0, el.n_tendons, m)] = rng.uniform(0.0, 6.0, m)
    theta = sx.forward_statics(el, axes, forces, strict=False, self_contact=False).theta
    sep = C.pair_separations(el, axes, theta, None, kind="compiled")
    bad = np.flatnonzero((sep < -C.CONTACT_TOL * el.length).any(-1))[:count]
    k = bad.size

    def calls(**kw):  # type: ignore[no-untyped-def]
        return [sx.forward_statics(el, axes[i], forces[i], strict=False, **kw) for i in bad]

    out = {}
    # (the compiled pieces in the NumPy loop: the solve before the loop was compiled; "batched
    # path": the compiled loop reached through the joint problem and statics_contact, as before
    # a single case took S.single_contact)
    off = patch.object(S, "single_contact", lambda *a, **k: None)
    for label, env, fn, lean in (
        ("NumPy pieces", "numpy", S._compiled_loop, True),
        ("compiled loop", None, S._compiled_loop, True),
        ("compiled pieces, NumPy loop", None, numpy_loop, False),
        ("batched path", None, S._compiled_loop, False),
    ):
        with patch.dict(os.environ), patch.object(S, "_compiled_loop", fn), nullcontext() if lean else off:
            os.environ.pop("SELAXIS_BACKEND", None)
            if env is not None:
                os.environ["SELAXIS_BACKEND"] = env
            calls()  # warm up (loads or compiles the compiled pieces)
            out[label] = (thread_time(calls) / k, calls())
    paper = thread_time(lambda: calls(method="fixed-point", self_contact=False)) / k
    free = thread_time(lambda: calls(self_contact=False)) / k
    (t_n, a), (t_c, b), (t_f, c), (t_b, d) = out.values()
    # The constrained solve alone, inside those calls (CPU time of solve_contact, best of two).
    spent = [0.0]
    solve = S.solve_contact

    def timed(*args, **kw):  # type: ignore[no-untyped-def]
        t = time.thread_time()
        sol = solve(*args, **kw)
        spent[0] += time.thread_time() - t
        return sol

    t_s = np.inf
    with patch.object(S, "solve_contact", timed), off:
        for _ in range(2):
            spent[0] = 0.0
            calls()
            t_s = min(t_s, spent[0] / k)
    diff_f = max(np.abs(x.theta - y.theta).max() for x, y in zip(b, c, strict=True))
    diff = np.array([np.abs(x.theta - y.theta).max() for x, y in zip(a, b, strict=True)])
    mirror = np.array([np.abs(x.theta - y.theta[::-1]).max() for x, y in zip(a, b, strict=True)])
    same = int((diff <= 1e-7).sum())
    mirrored = int(((diff > 1e-7) & (mirror <= 1e-7)).sum())
    conv = sum(bool(x.converged) for x in b)
    print(
        f"single calls, {k} interpenetrating cases of the statics mix (CPU time per call): "
        f"contact-limited, NumPy pieces {1e3 * t_n:.2f} ms, compiled loop {1e3 * t_c:.2f} ms "
        f"({t_n / t_c:.1f}x); paper-style fixed point {1e3 * paper:.2f} ms, paper's model "
        f"{1e3 * free:.3f} ms; contact-limited / paper-style: NumPy {t_n / paper:.1f}, compiled "
        f"{t_c / paper:.1f}; {conv}/{k} converged; shapes of the two within 1e-7 rad: {same}, the mirror "
        f"image (symmetric cases): {mirrored}, largest difference otherwise "
        f"{np.where(diff <= 1e-7, 0.0, np.minimum(diff, mirror)).max():.1e} rad"
    )
    print(
        f"single calls, the same cases: compiled pieces in the NumPy loop {1e3 * t_f:.2f} ms, the "
        f"compiled loop {1e3 * t_c:.2f} ms ({t_f / t_c:.2f}x); largest difference of the shapes "
        f"{diff_f:.1e} rad; the constrained solve alone (solve_contact) in the compiled loop "
        f"{1e3 * t_s:.3f} ms per call"
    )
    same_b = sum(
        np.array_equal(x.theta, y.theta) and np.array_equal(x.touching, y.touching)
        for x, y in zip(b, d, strict=True)
    )
    print(
        f"single contact-limited calls, the same cases: straight from the tables (single_contact) "
        f"{1e6 * t_c:.0f} us, through the batched path {1e6 * t_b:.0f} us ({t_b / t_c:.1f}x); "
        f"paper-style fixed point {1e6 * paper:.0f} us, {paper / t_c:.1f}x the contact-limited call; "
        f"the same angles and touching pairs both ways: {same_b}/{k}"
    )


if __name__ == "__main__":
    main()
