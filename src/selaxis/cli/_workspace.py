"""CLI commands for workspace sweeps and planning: ``workspace`` and ``plan``."""

from __future__ import annotations

import functools
import math
import sys
from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING, Any, cast

import click
import numpy as np

from .._errors import InputError
from ..geometry import Element
from ..tendons import ConvexModel
from ..workspace import CONTACT_LIMITED, MODES
from ._calibrate import uncertainty_dict, uncertainty_note, uncertainty_options
from ._common import (
    COUNT,
    FIGURE_FORMATS,
    SEED,
    PositiveNumber,
    dpi_option,
    echo_json,
    element_option,
    force_max_option,
    json_option,
    load_element,
    output_path,
    parse_list,
    pose_dict,
    save_figure,
)
from ._physics import contact_option, convex_option, gravity_option, parse_gravity, touching_pairs

if TYPE_CHECKING:  # the planner and the sweeps are imported by the commands that run them
    from ..planning import Plan
    from ..workspace import Mode

#: Sweeps with more equilibria than this show a progress bar (on standard error).
_PROGRESS_FROM = 50_000


#: A sweep estimated to take longer than this asks for ``--yes`` (or a smaller request), s.
_ASK_ABOVE_S = 600.0


def _equilibria_estimate(el: Element, mode: str, steps: int, paths: int, n_forces: int) -> int:
    """Equilibria a workspace sweep solves: every (axes, pulled tendon) of one selective step at
    ``n_forces`` levels, plus ``paths`` random paths at ``n_forces`` levels per successive step after
    the first (docs/workspace.md); an upper bound for the simultaneous mode."""
    per_step = int(np.prod([1 + len(c) for c in el.candidates])) * el.n_tendons * n_forces
    return per_step + (max(steps - 1, 0) * paths * n_forces if mode == "successive" else 0)


def _equilibria_per_second(el: Element, physics: dict[str, Any], solve: bool) -> float:
    """This machine's rate of a sweep's batched forward statics (with its self-contact
    treatment, :func:`selaxis.workspace.sweep_statics`), measured on 2,048 random equilibria (128
    when contact-limited ones are solved, ``solve``: each a constrained minimisation)."""
    import time

    from ..workspace import sweep_statics

    rng = np.random.default_rng(0)
    n = 128 if solve else 2048
    axes = np.column_stack([rng.integers(0, len(c) + 1, n) for c in el.candidates])
    forces = rng.uniform(0.0, 20.0, (n, el.n_tendons))
    t0 = time.perf_counter()
    sweep_statics(el, axes, forces, None, **physics)
    return n / max(time.perf_counter() - t0, 1e-9)


def _check_size(
    el: Element, names: list[str], steps: int, paths: int, n_forces: int, physics: dict[str, Any]
) -> None:
    """Refuse (unless ``--yes``) a sweep that would take hours, stating the estimate."""
    from ..workspace import solves_contact

    total = sum(_equilibria_estimate(el, m, steps, paths, n_forces) for m in names)
    solve = solves_contact(physics["self_contact"], physics["contact_limited"])
    if total < (1_000 if solve else 1_000_000):  # well under a minute at any measured rate
        return
    rate = _equilibria_per_second(el, physics, solve)
    seconds = total / rate
    if seconds > _ASK_ABOVE_S:
        raise InputError(
            f"this sweep solves about {total:,} equilibria, about {seconds / 3600:.1f} h here "
            f"({rate:,.0f} per second); reduce --paths, --steps or --n-forces"
            + (", or --contact-limited drop" if solve else "")
            + ", or pass --yes"
        )


def _contact_note(r: Any) -> str:
    """What a sweep did with self-contact, for its line of text."""
    if not r.self_contact:
        return " (no self-contact: bodies may pass through each other)"
    if r.contact_limited == "drop":
        return f", {r.n_contact} interpenetrating shapes dropped"
    return f", {r.n_contact} contact-limited"


class _ProgressBar:
    """``progress(done, total)`` callback drawing a click progress bar once a sweep is long."""

    def __init__(self, label: str, start_from: int = _PROGRESS_FROM) -> None:
        self.label = label
        self.start_from = start_from
        self.bar: Any = None
        self.shown = 0

    def __call__(self, done: int, total: int) -> None:
        if self.bar is None:
            if total < self.start_from:
                return
            self.bar = click.progressbar(length=total, label=self.label, file=sys.stderr)
            self.bar.__enter__()
        self.bar.update(done - self.shown)
        self.shown = done

    def close(self) -> None:
        if self.bar is not None:
            self.bar.__exit__(None, None, None)


def cluster_options(f: Callable[..., Any]) -> Callable[..., Any]:
    """``--workers N`` (start a local Dask cluster) and ``--scheduler ADDRESS`` (use a running one)."""
    f = click.option(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="Run the tasks on a running Dask scheduler, e.g. tcp://host:8786.",
    )(f)
    return click.option(
        "--workers",
        type=int,
        default=None,
        help="Start a local Dask cluster of N worker processes (default: everything in-process).",
    )(f)


def _rotation_from_rpy(text: str) -> np.ndarray:
    rpy = parse_list(text, "--target-rpy (degrees)", count=3, items="angles (roll, pitch, yaw in degrees)")
    from scipy.spatial.transform import Rotation

    return Rotation.from_euler("xyz", rpy, degrees=True).as_matrix()


def _shape(el: Element, text: str) -> np.ndarray:
    vals = parse_list(
        text,
        "--target-shape (mm)",
        count=3 * el.n_segments,
        items=f"numbers (x, y, z of the {el.n_segments} segment ends, mm)",
    )
    return np.reshape(vals, (el.n_segments, 3))


def plan_dict(p: Plan) -> dict:
    """The plan as plain data (what ``selaxis plan --json`` prints)."""
    out = {
        "reachable": p.reachable,
        "error_mm": p.error_mm,
        "tol_mm": p.tol_mm,
        "target": {"position": p.target},
        "tip": pose_dict(p.tip),
        "steps": [{"axes": s.axes, "forces": s.forces} for s in p.steps],
        "total_force": p.total_force,
        "n_evaluated": p.n_evaluated,
        "convex": p.convex,
        "gravity_m_s2": p.gravity,
        # None under --no-self-contact (not checked), as forward --json
        "self_contact": None if p.touching is None else bool(np.any(p.touching)),
        "touching": touching_pairs(p.touching),
    }
    if p.orientation_error_rad is not None:
        out["orientation_error_deg"] = math.degrees(p.orientation_error_rad)
    if p.shape_error_mm is not None:
        out["shape_error_mm"] = p.shape_error_mm
    if p.nearest is not None:
        out["nearest"] = {"position": p.nearest, "distance_mm": p.error_mm}
    if p.expected_error_mm is not None:
        out["expected_error_mm"] = p.expected_error_mm
        out["nominal_expected_error_mm"] = p.nominal_expected_error_mm
    return out


def step_lines(el: Element, p: Plan) -> list[str]:
    """One line per melt step of a plan: what is melted and which tendon is pulled how hard."""
    lines = []
    for i, s in enumerate(p.steps, 1):
        if not s.forces.any():
            lines.append(f"step {i}: nothing to do (the flat strip is the nearest)")
            continue
        pulled = ", ".join(f"tendon {j + 1} {f:.3f} N" for j, f in enumerate(s.forces) if f > 0) or "no force"
        melted = (
            ", ".join(f"segment {j + 1} {el.axis_name(j, int(a))}" for j, a in enumerate(s.axes) if a)
            or "nothing melted"
        )
        lines.append(f"step {i}: melt {melted}; pull {pulled}")
    return lines


def _vec(values: Iterable[float]) -> str:
    return "(" + ", ".join(f"{v:.3f}" for v in values) + ")"


def register(group: click.Group) -> None:
    """Add the workspace and plan commands to ``group``."""

    @group.command(name="workspace")
    @click.option(
        "--mode",
        "modes",
        type=click.Choice([*MODES, "all"]),
        multiple=True,
        help="Melting mode (repeat to compare; 'all' for the three). Default: selective.",
    )
    @click.option("--steps", type=COUNT, default=2, show_default=True, help="Most steps (successive).")
    @force_max_option
    @click.option("--n-forces", type=COUNT, default=20, show_default=True, help="Force levels per path.")
    @click.option(
        "--paths",
        "samples",
        type=COUNT,
        default=4000,
        show_default=True,
        help="Random paths per successive step after the first.",
    )
    @click.option(
        "--resolution", type=PositiveNumber("mm"), default=2.0, show_default=True, help="Voxel side, mm."
    )
    @click.option("--seed", type=SEED, default=0, show_default=True)
    @click.option(
        "-o",
        "--output",
        type=click.Path(dir_okay=False),
        default=None,
        help="Figure file: .png, .svg or .pdf.",
    )
    @dpi_option
    @click.option("--yes", is_flag=True, help="Run a sweep estimated to take longer than 10 minutes.")
    @cluster_options
    @convex_option
    @gravity_option
    @contact_option
    @click.option(
        "--contact-limited",
        type=click.Choice(list(CONTACT_LIMITED)),
        default="drop",
        show_default=True,
        help="With self-contact, shapes whose bodies would interpenetrate are dropped (the count is "
        "the region reached without self-contact) or solved (their contact-limited equilibria; "
        "exact, far slower).",
    )
    @element_option
    @json_option
    def workspace_command(
        modes: tuple[str, ...],
        steps: int,
        force_max: float,
        n_forces: int,
        samples: int,
        resolution: float,
        seed: int,
        output: str | None,
        dpi: int,
        yes: bool,
        workers: int | None,
        scheduler: str | None,
        convex: ConvexModel,
        gravity_text: str | None,
        self_contact: bool,
        contact_limited: str,
        element_path: str | None,
        as_json: bool,
    ) -> None:
        """Tip workspace under simultaneous, selective or successive melting, and its figure of merit."""
        from .._distributed import cluster_client
        from ..workspace import sweep_workspace

        out_path = None if output is None else output_path(output, FIGURE_FORMATS)
        el = load_element(element_path)
        names: list[str] = list(MODES) if "all" in modes else list(dict.fromkeys(modes or ["selective"]))
        physics: dict[str, Any] = {
            "convex": convex, "gravity": parse_gravity(gravity_text), "self_contact": self_contact,
            "contact_limited": contact_limited,
        }  # fmt: skip
        if not yes:
            _check_size(el, names, steps, samples, n_forces, physics)
        results = []
        with cluster_client(workers, scheduler) as client:
            for name in names:
                bar = _ProgressBar(f"{name} sweep")
                try:
                    results.append(
                        sweep_workspace(
                            el,
                            cast("Mode", name),
                            force_max=force_max,
                            n_forces=n_forces,
                            steps=steps,
                            samples_per_step=samples,
                            resolution=resolution,
                            seed=seed,
                            progress=bar,
                            client=client,
                            **physics,
                        )
                    )
                finally:
                    bar.close()
        if out_path is not None:
            import matplotlib

            matplotlib.use("Agg")
            from ..plotting import workspace_figure

            save_figure(workspace_figure(results), out_path, dpi)
        summaries = [r.summary() for r in results]
        if as_json:
            out = summaries[0] if len(summaries) == 1 else {"modes": summaries, "metric": results[0].metric}
            if output:
                out["figure"] = output
            echo_json(out)
            return
        click.echo(f"figure of merit: {results[0].metric}")
        for r in results:
            click.echo(
                f"{r.mode:13s} {r.figure_of_merit:8d} voxels ({r.volume_mm3:.0f} mm^3), "
                f"{r.orientation_cells} direction cells, {r.n_configurations} configurations"
                + _contact_note(r)
            )
        if output:
            click.echo(f"figure written to {output}")

    @group.command(name="plan")
    @click.option("--target", help="Tip position X,Y,Z in mm.")
    @click.option("--target-rpy", default=None, help="Tip orientation as roll,pitch,yaw (degrees, xyz).")
    @click.option("--target-shape", default=None, help="Segment-end points x1,y1,z1,...,xN,yN,zN in mm.")
    @click.option("--steps", type=COUNT, default=1, show_default=True, help="Most melt steps.")
    @click.option(
        "--tol", type=PositiveNumber("mm"), default=0.5, show_default=True, help="Position tolerance, mm."
    )
    @click.option(
        "--angle-tol",
        type=PositiveNumber("deg"),
        default=2.0,
        show_default=True,
        help="Orientation tolerance, deg.",
    )
    @force_max_option
    @click.option("--seed", type=SEED, default=0, show_default=True)
    @click.option(
        "--strict",
        is_flag=True,
        help="Out of reach is an error (one line, status 2) instead of the nearest plan and status 1.",
    )
    @click.option(
        "--robust",
        is_flag=True,
        help="Rank candidate plans by their expected tip error under the stiffness spread.",
    )
    @cluster_options
    @convex_option
    @gravity_option
    @contact_option
    @element_option
    @functools.partial(uncertainty_options, seed=False)
    @json_option
    def plan_command(
        target: str | None,
        target_rpy: str | None,
        target_shape: str | None,
        steps: int,
        tol: float,
        angle_tol: float,
        force_max: float,
        seed: int,
        strict: bool,
        robust: bool,
        workers: int | None,
        scheduler: str | None,
        convex: ConvexModel,
        gravity_text: str | None,
        self_contact: bool,
        element_path: str | None,
        uncertainty: bool,
        samples: int,
        as_json: bool,
    ) -> None:
        """Which axes to melt, which tendon to pull and how hard, step by step, to reach a target."""
        from .._distributed import cluster_client
        from ..planning import plan
        from ..uncertainty import propagate_sequence

        el = load_element(element_path)
        if target is None and target_shape is None:
            raise InputError("give --target X,Y,Z (mm) or --target-shape")
        with cluster_client(workers, scheduler) as client:
            p = plan(
                el,
                None
                if target is None
                else parse_list(target, "--target (mm)", count=3, items="numbers X,Y,Z (mm)"),
                steps=steps,
                target_rotation=None if target_rpy is None else _rotation_from_rpy(target_rpy),
                target_shape=None if target_shape is None else _shape(el, target_shape),
                tol=tol,
                angle_tol=math.radians(angle_tol),
                force_max=force_max,
                seed=seed,
                strict=strict,
                robust=robust,
                samples=samples,
                client=client,
                convex=convex,
                gravity=parse_gravity(gravity_text),
                self_contact=self_contact,
            )
        u = None
        if uncertainty:
            plan_steps = [(s.axes, s.forces) for s in p.steps]
            # the plan's model, and its tip under the last load (what its error is measured on)
            u = propagate_sequence(
                el,
                plan_steps,
                samples=samples,
                seed=seed,
                convex=convex,
                gravity=parse_gravity(gravity_text),
                tip="loaded",
                self_contact=self_contact,
            )[-1]
        if as_json:
            out = plan_dict(p)
            if u is not None:
                if p.expected_error_mm is None:  # --robust already ranked by (and reports) it
                    out["expected_error_mm"] = float(u.expected_error(p.target))
                spread = uncertainty_dict(u)
                out |= {k: v for k, v in spread.items() if k.startswith("tip") or k == "uncertainty"}
            echo_json(out)
            if not p.reachable:
                sys.exit(1)  # out of reach: the nearest plan was printed, the status says so
            return
        for line in step_lines(el, p):
            click.echo(line)
        click.echo(f"tip (mm)  {_vec(p.tip_position)}, {p.error_mm:.3f} mm from the target {_vec(p.target)}")
        if p.orientation_error_rad is not None:
            click.echo(f"orientation error {math.degrees(p.orientation_error_rad):.3f} deg")
        if p.shape_error_mm is not None:
            click.echo(f"shape error {p.shape_error_mm:.3f} mm (RMS over the segment ends)")
        if p.expected_error_mm is not None:
            click.echo(
                f"robust: expected error {p.expected_error_mm:.3f} mm over the stiffness spread "
                f"({samples} samples); the nominally best plan's: {p.nominal_expected_error_mm:.3f} mm"
            )
        if u is not None:
            click.echo(
                f"tip std (mm) {_vec(u.tip_std)}, expected error {float(u.expected_error(p.target)):.3f} mm"
            )
            click.echo(uncertainty_note(u))
        if p.reachable:
            click.echo(f"reachable: yes (within {p.tol_mm:g} mm)")
        else:
            assert p.nearest is not None
            click.echo(
                f"reachable: no, out of reach within {steps} step(s) and {force_max:g} N; nearest reachable "
                f"tip found {_vec(p.nearest)} mm, {p.error_mm:.3f} mm away"
            )
            sys.exit(1)
