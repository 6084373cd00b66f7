"""Statics speed: the paper-style solver against the NumPy and compiled backends, batched and
single, forward and inverse, side by side in one process.

Run: ``.venv/bin/python benchmarks/statics.py [--cases 100000] [--serial 500]``.

* **paper-style**: the paper's fixed point ``theta <- K^-1 P(theta) f`` (SymPy-free), one case per
  call (``method="fixed-point"``), on the first ``--serial`` cases;
* **forward, batched**: every case in one call, ``backend="numpy"`` and ``"compiled"`` (the fused
  Numba kernel; its one-off compile or cache load is timed separately and left out), the latter
  also on one thread (``numba.set_num_threads(1)``), to show what the threads add, and that
  line and the paper-style one again in CPU time of the calling thread (a last line: on a machine
  shared with other jobs, wall times swing with their load, the thread's CPU time much less);
* **forward, single**: one case per call, ``backend="numpy"``, ``"auto"`` and ``"compiled"`` (the
  serial kernel). In this process the kernel is loaded, so "auto" takes it too (the same bits as
  plain Python; so does a loop of single calls once the kernel loads from its cache; the
  default single call, with the compiled check loaded too, solves and checks a case in one
  compiled call, loaded here with the kernel, under "auto" from its cache in the background); the
  "fresh process" lines time "auto" in a new interpreter, before any load: the fused row code in
  plain Python, what a one-off call and the CLI get (no Numba imported); one of them with the
  default self-contact (the NumPy check, and the contact solve on NumPy pieces where met);
* **inverse**: ``inverse_statics`` on reachable targets (the equilibria just solved), batched and
  one by one, with ``SELAXIS_BACKEND`` numpy and auto (its replay of forward statics follows it;
  one target takes the scalar path where its joints are free and its forces unique);
* the coupled path (gravity), batched on NumPy and compiled (``selaxis._coupled_jit``;
  ``benchmarks/gravity.py`` times it in the planner and the workspace too), and self-contact.

Forces are drawn up to 6 N, where the paper's iteration mostly converges, so the baseline is
not inflated by cases it cannot solve. Every line passes ``self_contact=False``: the paper's model,
so that the lines stay comparable whatever the default; but four: "with self-contact",
"forward single, auto, self-contact" (and its fresh-process line) and "inverse single, auto,
self-contact", the default, which
checks each shape for bodies that pass through each other (and solves the contact-limited
equilibrium where they would). The two default single calls are timed again at the end in CPU
time of the calling thread, all and split: the cases without contact (the check alone) and with
it (the contact solve; for the inverse, targets that interpenetrate, whose nearest shape is the
contact-limited one), each group with its share of the default's time. These machines are noisy: only ratios
measured in the same run mean much.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import selaxis as sx


def random_cases(el: sx.Element, n: int, seed: int = 1):
    rng = np.random.default_rng(seed)
    axes = rng.integers(0, el.n_candidates + 1, size=(n, el.n_segments))
    forces = np.zeros((n, el.n_tendons))
    forces[np.arange(n), rng.integers(0, el.n_tendons, n)] = rng.uniform(0.0, 6.0, n)
    return axes, forces


def per_case(fn, n: int) -> float:
    """Seconds per case of ``fn()`` solving n cases (best of two when quick)."""
    t0 = time.perf_counter()
    fn()
    first = time.perf_counter() - t0
    if first < 2.0:
        t0 = time.perf_counter()
        fn()
        first = min(first, time.perf_counter() - t0)
    return first / n


def cpu_per_case(fn, n: int) -> float:
    """CPU seconds of the calling thread per case of ``fn()`` (best of two): what other jobs on a
    shared machine change least (they take the core away, not this thread's cycles)."""
    best = float("inf")
    for _ in range(2):
        t0 = time.thread_time()
        fn()
        best = min(best, time.thread_time() - t0)
    return best / n


def wall_time(cmd: list[str], repeats: int = 5) -> float:
    """Best wall time of a fresh process, s."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True)
        best = min(best, time.perf_counter() - t0)
    return best


def fresh_single(what: str, n: int, contact: bool = False) -> tuple[float, bool]:
    """Seconds per single ``what`` ("forward" or "inverse") call under "auto" in a fresh process
    (fewer calls than ``AUTO_LOAD_CALLS``: plain Python throughout), and whether Numba got imported;
    ``contact``: the default (self-contact), else the paper's model."""
    code = f"""
import sys, time
sys.path.insert(0, {str(Path(__file__).parent)!r})
import selaxis as sx
from statics import random_cases
el = sx.Element.default()
axes, forces = random_cases(el, {n})
theta = sx.forward_statics(el, axes, forces, self_contact=False).theta
if {what!r} == "forward":
    call = lambda i: sx.forward_statics(el, axes[i], forces[i], self_contact={contact!r})
else:
    call = lambda i: sx.inverse_statics(el, axes[i], theta[i], self_contact={contact!r})
call(0)
t0 = time.perf_counter()
for i in range({n}):
    call(i)
print((time.perf_counter() - t0) / {n}, "numba" in sys.modules)
"""
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    seconds, numba = out.stdout.split()
    return float(seconds), numba == "True"


def split(lines: list, what: str, calls, contact: np.ndarray, names: tuple[str, str]) -> None:
    """The default single calls in CPU time of the calling thread (what the machine's other jobs
    change least), all of them and apart for the cases without and with contact (``contact``
    (M,) bool), each group with its share of the whole: which part limits the default's ratio.
    Appends (label, seconds per call, note) to ``lines``."""
    every = np.arange(contact.size)
    lines.append(
        (f"{what} single default, all", cpu_per_case(lambda: calls(every), every.size), f"{every.size} calls")
    )
    groups = [
        (name, c) for name, c in zip(names, (np.flatnonzero(~contact), np.flatnonzero(contact)), strict=True)
    ]
    times = [cpu_per_case(lambda c=c: calls(c), c.size) if c.size else 0.0 for _, c in groups]
    whole = sum(t * c.size for t, (_, c) in zip(times, groups, strict=True))
    for t, (name, c) in zip(times, groups, strict=True):
        if c.size:
            share = 100 * t * c.size / whole
            lines.append((f"  {name}", t, f"{c.size} calls, {share:.0f} % of the time"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--cases", type=int, default=100_000)
    ap.add_argument("--serial", type=int, default=500, help="cases of the paper-style solver, one by one")
    ap.add_argument("--single", type=int, default=300, help="single forward calls timed per backend")
    ap.add_argument("--inverse", type=int, default=2000, help="inverse targets (batched; a tenth one by one)")
    ap.add_argument("--contact", type=int, default=2000, help="cases timed with self-contact")
    args = ap.parse_args()
    el = sx.Element.default()
    axes, forces = random_cases(el, args.cases)
    rows = []
    cpu_lines: list = []  # the default single calls' split, CPU time (split())

    def row(label, seconds, note=""):
        rows.append((label, seconds, note))

    n_serial = min(args.serial, args.cases)
    conv = [0]

    def paper():
        conv[0] = 0
        for i in range(n_serial):
            fp = sx.forward_statics(
                el, axes[i], forces[i], method="fixed-point", strict=False, self_contact=False
            )
            conv[0] += bool(fp.converged)

    base = per_case(paper, n_serial)
    row("paper-style fixed point, one by one", base, f"{conv[0]}/{n_serial} converged")

    t0 = time.perf_counter()
    sx.forward_statics(el, axes[:10], forces[:10], backend="compiled", self_contact=False)
    sx.forward_statics(el, axes[:3000], forces[:3000], backend="compiled", self_contact=False)  # threads
    sx.forward_statics(el, axes[0], forces[0], backend="compiled", self_contact=False)  # single calls
    sx.forward_statics(el, axes[0], forces[0], backend="compiled")  # the default's solve-and-check
    warm = time.perf_counter() - t0
    for backend in ("numpy", "compiled"):
        eq = sx.forward_statics(el, axes, forces, backend=backend, self_contact=False)
        s = per_case(
            lambda b=backend: sx.forward_statics(el, axes, forces, backend=b, self_contact=False), args.cases
        )
        row(
            f"forward batched, {backend}", s, f"{args.cases} cases, all converged: {bool(eq.converged.all())}"
        )
    import numba  # the compiled line again on one thread: what the second core adds

    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    s = per_case(
        lambda: sx.forward_statics(el, axes, forces, backend="compiled", self_contact=False), args.cases
    )
    cpu_kernel = cpu_per_case(
        lambda: sx.forward_statics(el, axes, forces, backend="compiled", self_contact=False), args.cases
    )  # one thread: all of the work runs on the calling thread
    numba.set_num_threads(threads)
    row("forward batched, compiled, 1 thread", s, f"{args.cases} cases (the line above: {threads} threads)")
    cpu_paper = cpu_per_case(paper, n_serial)
    ref = sx.forward_statics(
        el, axes[: args.single], forces[: args.single], backend="numpy", self_contact=False
    )
    for backend in ("numpy", "auto", "compiled"):

        def single(b=backend):
            for i in range(args.single):
                sx.forward_statics(el, axes[i], forces[i], backend=b, self_contact=False)

        row(f"forward single, {backend}", per_case(single, args.single), f"{args.single} calls")

    def single_default(cases) -> None:  # the default: the shape is checked, contact solved where met
        for i in cases:
            sx.forward_statics(el, axes[i], forces[i])

    touch = sx.forward_statics(el, axes[: args.single], forces[: args.single]).self_contact
    row(
        "forward single, auto, self-contact",
        per_case(lambda: single_default(range(args.single)), args.single),
        f"{args.single} calls, the default ({int(touch.sum())} in contact)",
    )
    split(cpu_lines, "forward", single_default, touch, ("without contact", "with contact (solved)"))
    s, numba = fresh_single("forward", args.single)
    row("forward single, auto, fresh process", s, f"{args.single} calls, Numba imported: {numba}")
    s, numba = fresh_single("forward", args.single, contact=True)
    row(
        "forward single, auto, self-contact, fresh process",
        s,
        f"{args.single} calls, the default (the NumPy check; contact solved on NumPy pieces), "
        f"Numba imported: {numba}",
    )

    n_inv = min(args.inverse, args.cases)
    n_inv1 = max(n_inv // 10, 1)
    targets = (
        ref.theta
        if n_inv <= args.single
        else sx.forward_statics(el, axes[:n_inv], forces[:n_inv], self_contact=False).theta
    )
    for backend in ("numpy", "auto"):
        os.environ["SELAXIS_BACKEND"] = backend
        inv = sx.inverse_statics(el, axes[:n_inv], targets[:n_inv], self_contact=False)
        s = per_case(lambda: sx.inverse_statics(el, axes[:n_inv], targets[:n_inv], self_contact=False), n_inv)
        row(f"inverse batched, {backend}", s, f"{n_inv} targets, {int(inv.reachable.sum())} reachable")

        def inv_single(contact: bool = False) -> None:
            for i in range(n_inv1):
                sx.inverse_statics(el, axes[i], targets[i], self_contact=contact)

        row(f"inverse single, {backend}", per_case(inv_single, n_inv1), f"{n_inv1} calls")
    inter = sx.inverse_statics(el, axes[:n_inv1], targets[:n_inv1]).interpenetrating
    row(  # the default checks the target for interpenetration (compiled: the check is loaded here)
        "inverse single, auto, self-contact",
        per_case(lambda: inv_single(True), n_inv1),
        f"{n_inv1} calls, the default (target checked; {int(inter.sum())} interpenetrate)",
    )

    def inv_default(cases) -> None:
        for i in cases:
            sx.inverse_statics(el, axes[i], targets[i])

    split(cpu_lines, "inverse", inv_default, inter, ("target apart", "target interpenetrates"))
    os.environ.pop("SELAXIS_BACKEND")
    s, numba = fresh_single("inverse", n_inv1)
    row("inverse single, auto, fresh process", s, f"{n_inv1} calls, Numba imported: {numba}")

    g = (0.0, 0.0, -9.81)
    heavy = sx.forward_statics(el, axes, forces, gravity=g, strict=False, self_contact=False, backend="numpy")
    s = per_case(
        lambda: sx.forward_statics(
            el, axes, forces, gravity=g, strict=False, self_contact=False, backend="numpy"
        ),
        args.cases,
    )
    row("coupled, with gravity (numpy)", s, f"all converged: {bool(heavy.converged.all())}")
    heavy = sx.forward_statics(
        el, axes, forces, gravity=g, strict=False, self_contact=False, backend="compiled"
    )
    s = per_case(
        lambda: sx.forward_statics(
            el, axes, forces, gravity=g, strict=False, self_contact=False, backend="compiled"
        ),
        args.cases,
    )
    row("coupled, with gravity (compiled)", s, f"all converged: {bool(heavy.converged.all())}")
    n_c = min(args.contact, args.cases)
    touch = sx.forward_statics(el, axes[:n_c], forces[:n_c], self_contact=True, strict=False)
    s = per_case(
        lambda: sx.forward_statics(el, axes[:n_c], forces[:n_c], self_contact=True, strict=False), n_c
    )
    row("with self-contact (numpy)", s, f"{int(touch.self_contact.sum())}/{n_c} in contact")

    script = Path(sys.executable).with_name("selaxis")  # the installed command, else the module
    command = [str(script)] if script.exists() else [sys.executable, "-m", "selaxis"]
    cli = wall_time([*command, "forward", "--axes", "1,0,3", "--forces", "4,0"])
    numpy_import = wall_time([sys.executable, "-c", "import numpy"])
    print(f"compiled kernel: first call (compile or cache load) {warm:.2f} s, not counted below")
    print(
        f"CLI `selaxis forward --axes 1,0,3 --forces 4,0`: {cli:.2f} s wall, {cli / numpy_import:.1f}x "
        f"`python -c 'import numpy'` ({numpy_import:.2f} s); best of 5"
    )
    print(f"{'':52s} {'us per solve':>13s} {'vs paper':>9s}")
    for label, s, note in rows:
        print(f"{label:52s} {s * 1e6:13.2f} {base / s:8.1f}x  {note}")
    print(
        f"CPU time of the calling thread (other jobs on the machine change it least): paper-style "
        f"{cpu_paper * 1e6:.2f} us, forward batched compiled on 1 thread {cpu_kernel * 1e6:.3f} us per "
        f"case: {cpu_paper / cpu_kernel:.0f}x"
    )
    print(
        "the default single calls, split; CPU time of the calling thread "
        f"(paper-style {cpu_paper * 1e6:.1f} us):"
    )
    for label, s, note in cpu_lines:
        print(f"  {label:50s} {s * 1e6:13.2f} {cpu_paper / s:8.1f}x  {note}")


if __name__ == "__main__":
    main()
