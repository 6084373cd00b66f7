"""Forward statics: one batched call against the paper's fixed point solved case by case.

Run: ``.venv/bin/python benchmarks/statics.py [--cases 100000] [--serial N]``.
Both are timed in the same process on the same random cases (these machines are noisy, so only
the ratio is meaningful). By default the fixed point solves every case one by one (about a minute
or two); ``--serial N`` times only the first N of them for a quick estimate. Forces are drawn up
to 6 N, where the paper's iteration mostly converges, so the baseline is not inflated by cases it
cannot solve. The coupled path (self-weight couples the joints: one batched projected Newton
over all joints together) is timed on the same cases with ``gravity=(0, 0, -9.81)``, side by side
with the separable fast path (gravity off), and the self-contact path (every case checked, the
interpenetrating ones re-solved one by one) on the first ``--contact`` cases.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import selaxis as sx


def random_cases(el: sx.Element, n: int, seed: int = 1):
    rng = np.random.default_rng(seed)
    axes = rng.integers(0, el.n_candidates + 1, size=(n, el.n_segments))
    forces = np.zeros((n, el.n_tendons))
    forces[np.arange(n), rng.integers(0, el.n_tendons, n)] = rng.uniform(0.0, 6.0, n)
    return axes, forces


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--cases", type=int, default=100_000)
    ap.add_argument("--serial", type=int, default=None, help="time the fixed point on this many cases")
    ap.add_argument("--contact", type=int, default=2000, help="cases timed with self-contact")
    args = ap.parse_args()
    el = sx.Element.default()
    axes, forces = random_cases(el, args.cases)

    t0 = time.perf_counter()
    eq = sx.forward_statics(el, axes, forces)
    batched = (time.perf_counter() - t0) / args.cases

    t0 = time.perf_counter()
    heavy = sx.forward_statics(el, axes, forces, gravity=(0.0, 0.0, -9.81), strict=False)
    coupled = (time.perf_counter() - t0) / args.cases

    n_contact = min(args.contact, args.cases)
    t0 = time.perf_counter()
    touch = sx.forward_statics(el, axes[:n_contact], forces[:n_contact], self_contact=True, strict=False)
    contact = (time.perf_counter() - t0) / n_contact

    n_serial = args.cases if args.serial is None else min(args.serial, args.cases)
    converged = 0
    t0 = time.perf_counter()
    for i in range(n_serial):
        fp = sx.forward_statics(el, axes[i], forces[i], method="fixed-point", strict=False)
        converged += bool(fp.converged)
    serial = (time.perf_counter() - t0) / n_serial

    print(f"cases                      {args.cases}")
    ok = bool(eq.converged.all())
    print(f"batched energy solver      {batched * 1e6:10.2f} us per solve  (all converged: {ok})")
    ok_c = bool(heavy.converged.all())
    print(f"coupled, with gravity      {coupled * 1e6:10.2f} us per solve  (all converged: {ok_c})")
    n_touch = int(touch.self_contact.sum())
    print(
        f"with self-contact          {contact * 1e6:10.2f} us per solve  ({n_touch}/{n_contact} in contact, "
        f"all converged: {bool(touch.converged.all())})"
    )
    print(f"fixed point, one by one    {serial * 1e6:10.2f} us per solve  ({converged}/{n_serial} conv.)")
    print(f"ratio                      {serial / batched:10.1f} x")


if __name__ == "__main__":
    main()
