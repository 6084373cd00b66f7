"""Shared test helpers: tolerances named once, seeded generators, batch shapes (STYLE 3, 12)."""

from __future__ import annotations

import math
import os
import sys

# The suite keeps its bytecode (__pycache__ is ignored by git) even where the shell sets
# PYTHONDONTWRITEBYTECODE (this machine's do): without it every pytest-xdist worker rewrote the
# asserts of every test module and compiled selaxis from source on every run (collection 4.7 s of
# CPU per worker instead of 2.1 s), and so did every subprocess that imports selaxis (the CLI's
# and the explorer's job processes read the files the workers write). Hypothesis too: pytest
# rewrites the asserts of every module of a package that brings a pytest plugin, so hypothesis
# is compiled anew (its own .pyc files unused) unless pytest may write its rewritten ones: 0.7 s
# of CPU in the controller and in each worker. Set before numpy and hypothesis are imported; the
# results are the same, only not compiled anew.
sys.dont_write_bytecode = False

# OpenBLAS's threads (NumPy's and SciPy's, a pool each) spin for 2**28 cycles (0.1 s here) after
# each threaded call before they sleep: 0.1 s of CPU per helper thread per burst of linear
# algebra, CPU the other worker needed (as Numba's, below). 2**4 cycles: the same threads and the
# same bits, the wait passive. OpenBLAS reads it when NumPy and SciPy load it: set before both.
os.environ.setdefault("OPENBLAS_THREAD_TIMEOUT", "4")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from hypothesis import settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

os.environ.setdefault("MPLBACKEND", "Agg")
# The suite asks for each backend itself, and tests/test_backends.py sets $SELAXIS_BACKEND where
# the variable is what it tests: one left set in the shell ("numpy") turned the auto paths a dozen
# tests check (the single calls' compiled kernel, the compiled contact solve) into NumPy's, and
# they failed on the shell's choice, not on a fault. Removed here, for subprocesses too.
os.environ.pop("SELAXIS_BACKEND", None)
# Numba's threads (the OpenMP layer) spin for a while after each threaded call by default: with
# two pytest-xdist workers on two cores that spinning took the CPU the other worker needed (a
# two-step plan: 3.5 s of CPU spinning, 1.9 s waiting passively; the same threads, the same bits).
# Set before the first threaded call loads the OpenMP runtime; subprocesses inherit it.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

# Property tests draw new examples on every run where they are developed; CI (.ci/run sets
# SELAXIS_CI) draws the same ones every time, so that what lands is what was run here, and a
# failure found by a fresh draw is reproduced and kept as an @example before it lands.
settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("SELAXIS_CI"):
    settings.load_profile("ci")

import selaxis as sx  # noqa: E402

#: Central finite-difference step (rad) and the agreement expected from it.
FD_STEP = 1e-5
FD_RTOL = 1e-6
FD_ATOL = 1e-7
#: Agreement of two exact computations of the same quantity (mm, rad).
EXACT = 1e-10
#: The same computation by two routes: round-off only.
ROUNDOFF = 1e-12
#: The forward-statics tolerance on angles, rad.
ANGLE_TOL = 1e-10
#: Quantities derived from solved angles (tips, energies, a second solve), mm / rad / N·mm.
SOLVED = 1e-9
#: Forces recovered from solved angles by inverse statics, N.
RECOVERED = 1e-8
#: Batch shapes every public function is tested at.
BATCH_SHAPES = [(), (1,), (3, 2)]


#: pytest-xdist groups that take longest, handed out first, longest first (in brackets: the sum of
#: each group's test durations, seconds, in one full run on this 2-core machine while other jobs
#: ran, about twice the idle machine's), so that no worker is left with a long one while the other
#: has finished (a group not listed comes after these, in collection order). Only the order: every
#: test runs. A name ending in "-" is a prefix (the README's commands are one group each:
#: tests/test_readme.py). test_lint is ~1 s with mypy's cache, 12 s or more on a clean clone (CI),
#: so it goes early. xdist gives each worker two groups at the start, then one more each time it
#: finishes one. Re-rank from ``pytest --durations=0`` when a group's time changes much.
SLOW_GROUPS = (
    "design",  # test_design and test_distributed (60)
    "browser",  # test_explore_browser (48)
    "test_contact_solve",  # (32)
    "test_reliability",  # (30)
    "test_explore_api",  # job processes included (27)
    "test_lint",
    "test_contact",  # (14)
    "test_calibration",  # (10)
    "test_robust_planning",  # (9)
    "test_single_calls",  # (9)
    "test_cli_figures",  # (9)
    "test_mujoco_dynamics",  # (7)
    "test_examples",  # (7)
    "test_one_place",  # (6)
    "test_figures_layering",  # (6)
    "test_backends",  # (5)
    "test_plotting",  # (5)
    "test_gravity",  # (5)
    "test_statics",  # (5)
    "test_uncertainty",  # (5)
    "readme-animate-",  # (4.5)
    "test_mujoco",  # (4.4)
    "readme-design-",  # (4.3)
    "test_planning",  # (4)
    "test_contact_check",  # (4)
    "test_figures_workspace",  # (4)
    "readme-plan-",  # (3.4 each)
    "test_figures_hidden",  # (3.3)
    "test_structure",  # (3.3)
    "test_statics_single",  # (2.9)
    "test_tendons",  # (2.8)
)


def _rank(group: str) -> int:
    for rank, name in enumerate(SLOW_GROUPS):
        if group == name or (name.endswith("-") and group.startswith(name)):
            return rank
    return len(SLOW_GROUPS)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Under pytest-xdist (``--dist loadgroup``) a module runs on one worker unless its tests name
    a group of their own (``xdist_group``): its module-scoped fixtures (servers, sweeps, searches)
    are made once, not once per worker. The slow groups come first (:data:`SLOW_GROUPS`; with
    ``--no-loadscope-reorder`` xdist hands the groups out in this order)."""
    for item in items:
        if item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(item.module.__name__ if item.module else "other"))
    items.sort(key=lambda item: _rank(_group(item)))


def _group(item: pytest.Item) -> str:
    mark = item.get_closest_marker("xdist_group")
    assert mark is not None
    return str(mark.args[0] if mark.args else mark.kwargs.get("name", ""))


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)


@pytest.fixture
def element() -> sx.Element:
    return sx.Element.default()


def random_axes(rng, el, shape):
    return rng.integers(0, el.n_candidates + 1, size=tuple(shape) + (el.n_segments,))


def fuzz_element(n, length, width, offset, solid, k):
    """An element as benchmarks/fuzz.py draws them: ``n`` segments of ``length`` and ``width``
    (mm), tendon offset (mm), solid stiffness and the melted stiffness of the +diagonal, the
    -diagonal and the transverse line (N·mm/rad)."""
    diag = math.atan2(width, length)
    return sx.Element.uniform(
        n, length=length, width=width, offset=offset, solid_stiffness=solid,
        candidates=[sx.FoldLine(diag, k[0]), sx.FoldLine(-diag, k[1]), sx.FoldLine(math.pi / 2, k[2])],
    )  # fmt: skip


def random_theta(rng, shape, n, low=0.05, high=1.2):
    """Angles of random sign pattern, kept away from zero (the convex/concave switch) and limits."""
    mag = rng.uniform(low, high, size=tuple(shape) + (n,))
    sign = rng.choice([-1.0, 1.0], size=mag.shape)
    return mag * sign


def central_difference(fun, theta, h=FD_STEP):
    """d fun / d theta_i by central differences: (..., n) -> (..., out, n)."""
    cols = []
    for i in range(theta.shape[-1]):
        e = np.zeros(theta.shape[-1])
        e[i] = h
        cols.append((fun(theta + e) - fun(theta - e)) / (2 * h))
    return np.stack(cols, axis=-1)


@pytest.fixture(scope="session")
def small_result() -> sx.DesignResult:
    """``design_element(small_task(), budget=SMALL_BUDGET, seed=3)``: one search shared by the design and
    cluster tests (both in the pytest-xdist group "design", so one worker computes it once)."""
    from test_design import SMALL_BUDGET, small_task

    return sx.design_element(small_task(), budget=SMALL_BUDGET, seed=3)


@st.composite
def random_elements(draw):
    """Random valid elements: 1-5 segments, own lengths, two fold-line angles, offset tendons."""
    n = draw(st.integers(1, 5))
    lengths = tuple(draw(st.floats(10.0, 40.0)) for _ in range(n))
    width = min(lengths)  # keeps every diagonal inside the segment
    angles = [draw(st.floats(45.0, 135.0)) for _ in range(2)]
    cands = tuple(sx.FoldLine.from_degrees(a, draw(st.floats(10.0, 50.0))) for a in angles)
    offsets = (draw(st.floats(0.5, 4.0)), -draw(st.floats(0.5, 4.0)))
    y = draw(st.floats(-0.2, 0.2)) * width
    tendons = tuple(sx.Tendon(y, z) for z in offsets)
    # The strip is as thick as its tendons' offsets (tendons run on the faces, as a TOML design's).
    thickness = 2 * max(abs(z) for z in offsets)
    return sx.Element(lengths, width, (cands,) * n, (115.0,) * n, tendons, thickness=thickness)
