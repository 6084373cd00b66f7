"""Cost of solving self-contact in the workspace sweep, on the default element (docs/workspace.md).

Times ``sweep_workspace(..., contact_limited="solve")`` (the constrained solve of every
contact-limited case) on the selective mode, and on the others with ``--solve-all`` (with today's
constrained solve it takes minutes there), after the warm-up of ``benchmarks/workspace.py``
(compilation and the Numba cache load are not counted). The rows are in that script's format,
by its helper; the same sweeps with self-contact off (the paper's model) and with the default
treatment ("drop") are its N = 3 rows (the default element is ``Element.uniform(3)``): this
script does not time them again.

Run: ``python benchmarks/workspace_contact.py [--samples N] [--solve-all]``.
"""

from __future__ import annotations

import argparse

from workspace import SUCCESSIVE, paper_style, print_head, print_row, warm_up

from selaxis import Element


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=SUCCESSIVE["samples_per_step"],
                        help="successive paths per later step")  # fmt: skip
    parser.add_argument("--solve-all", action="store_true", help="also solve contact in every mode")
    args = parser.parse_args()
    print(f"compiled kernels: first call (compile or cache load) {warm_up():.2f} s, not counted below")
    print("(the 'off' and 'drop' lines of these sweeps: python benchmarks/workspace.py, N = 3)")
    print_head()
    paper = paper_style(Element.default())
    modes = ("simultaneous", "selective", "successive") if args.solve_all else ("selective",)
    for mode in modes:
        kw = {**SUCCESSIVE, "samples_per_step": args.samples} if mode == "successive" else {}
        print_row(mode, 3, "solve", 1, paper, **kw)


if __name__ == "__main__":
    main()
