"""Cost of self-contact in the workspace sweep, on the default element (docs/workspace.md).

Times one ``sweep_workspace`` per mode with self-contact off (the paper's model), on with the
default treatment (interpenetrating equilibria dropped), and on with them solved (the
constrained solve of every contact-limited case), after a warm-up call (compilation and the
Numba cache load are not counted). The solved sweep is run on the selective mode only unless
``--solve-all`` is given: with today's constrained solve it takes minutes on the others.

Run: ``python benchmarks/workspace_contact.py [--samples N] [--solve-all]``.
"""

from __future__ import annotations

import argparse
import time

from selaxis import Element
from selaxis.workspace import sweep_workspace


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=4000, help="successive paths per later step")
    parser.add_argument("--solve-all", action="store_true", help="also solve contact in every mode")
    args = parser.parse_args()
    el = Element.default()
    # warm-up: the compiled kernels loaded, serial and threaded (from 2,000 cases a chunk)
    sweep_workspace(el, "successive", samples_per_step=200)
    cases = [(False, "drop"), (True, "drop"), (True, "solve")]
    for mode in ("simultaneous", "selective", "successive"):
        for contact, treatment in cases:
            if treatment == "solve" and mode != "selective" and not args.solve_all:
                continue
            t0 = time.perf_counter()
            r = sweep_workspace(
                el, mode, samples_per_step=args.samples, self_contact=contact, contact_limited=treatment
            )
            dt = time.perf_counter() - t0
            label = "off" if not contact else treatment
            print(
                f"{mode:13s} contact {label:5s} {dt:8.3f} s  figure of merit {r.figure_of_merit:6d} voxels, "
                f"{r.n_configurations:6d} configurations, n_contact {r.n_contact:6d}, dropped {r.n_dropped}",
                flush=True,
            )


if __name__ == "__main__":
    main()
