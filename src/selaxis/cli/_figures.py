"""CLI commands for figures, animations and the demo: plot, angle-force, animate, demo.

A thin layer over :mod:`selaxis.plotting`: options in degrees and N are parsed here, the figure is
written in the format named by the output's extension (PNG, SVG, PDF; GIF for animations).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click
import numpy as np
from numpy.typing import NDArray

from .._errors import InputError
from ..geometry import Element
from ..statics import forward_statics, inverse_statics
from ..tendons import ConvexModel
from ._calibrate import uncertainty_options
from ._common import (
    DEFAULT_DPI,
    FIGURE_FORMATS,
    FRAMES,
    dpi_option,
    echo_json,
    element_option,
    force_max_option,
    json_option,
    load_element,
    output_path,
    parse_axes,
    parse_forces,
    parse_list,
    save_animation,
    save_figure,
)
from ._physics import convex_option, convex_override_option

if TYPE_CHECKING:  # the replay of a sequence file is imported where a command reads one
    from ..sequences import MeltState


def _view(text: str | None) -> tuple[float, float] | None:
    if text is None:
        return None
    vals = parse_list(text, "--view (degrees)", count=2, items="angles ELEV,AZIM in degrees")
    if abs(vals[0]) > 180.0 or abs(vals[1]) > 360.0:
        raise InputError(f"--view angles must be within 180 (ELEV) and 360 (AZIM) degrees, got {text!r}")
    return math.radians(vals[0]), math.radians(vals[1])  # the library takes rad


def _single_case(
    el: Element, axes: str | None, forces: str | None, sequence: str | None
) -> tuple[NDArray[np.int64], NDArray[np.float64]] | None:
    """The (axes, forces) of ``--axes/--forces`` or the steps of ``--sequence``, not both."""
    if sequence is not None:
        if axes is not None or forces is not None:
            raise InputError("give either --sequence FILE or --axes and --forces, not both")
        return None
    if axes is None or forces is None:
        raise InputError("give --axes and --forces (e.g. --axes 1,0,3 --forces 4,0), or --sequence FILE")
    ax = parse_axes(axes, el)
    f = parse_forces(forces, el)
    return ax, f


def _load_sequence(path: str, element_path: str | None, convex: str | None = None) -> MeltState:
    """Replay a sequence file (``--convex`` overrides the file's span model)."""
    from ..io import read_sequence
    from ..sequences import run_sequence

    el0 = load_element(element_path) if element_path else None
    seq = read_sequence(path, el0)
    return run_sequence(
        seq.element,
        seq.steps,
        convex=convex or seq.convex,  # type: ignore[arg-type]
        memory=seq.memory,  # type: ignore[arg-type]
    )


def _case_options(f: Callable[..., Any]) -> Callable[..., Any]:
    f = click.option(
        "--sequence",
        type=click.Path(dir_okay=False),
        default=None,
        help="Successive melting: a TOML file of [[step]] tables (instead of --axes/--forces).",
    )(f)
    f = click.option("--forces", default=None, help="Tendon tensions in N, e.g. 4,0.")(f)
    f = click.option("--axes", default=None, help="Axis index per segment, e.g. 1,0,3 (0 solid).")(f)
    return element_option(f)


# ----------------------------------------------------------------------------- the demo
def _fmt(values: Any, fmt: str = "{:7.2f}") -> str:
    return " ".join(fmt.format(v) for v in np.atleast_1d(values))


def _panels(n: int, width: float = 4.4, height: float = 4.2) -> tuple[Any, list[Any]]:
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(width * n, height))
    return fig, [fig.add_subplot(1, n, i + 1, projection="3d") for i in range(n)]


#: The paper's Fig. 5: (a) is its worked example; (b) and (c) other melt patterns and forces.
FIG5_CASES = (
    ("a", (1, 0, 3), (4.0, 0.0)),
    ("b", (2, 3, 1), (0.0, 3.0)),
    ("c", (0, 2, 2), (8.0, 0.0)),
)
FIG6_CASE = ((1, 1, 1), (14.0, 0.0))
FIG7_STEPS = (((3, 0, 0), (4.0, 0.0)), ((0, 0, 3), (0.0, 4.0)))
BALL_CASE = ((3, 3, 3), (20.0, 0.0))
#: View of the ball and arm panels (elev, azim), rad.
BALL_VIEW = (math.radians(20.0), math.radians(-100.0))
ARM_CASE = ((0, 0, 0), (4.0, 0.0))


def _demo_tasks(el: Element, out: Path, dpi: int, rows: list[str]) -> list[tuple[str, Callable[[], None]]]:
    """The demo's figures, each a (file name, job) pair; jobs append lines to ``rows``."""
    from .. import animation, obstacles, plotting
    from ..sequences import run_sequence

    def fig5() -> None:
        fig, axs = _panels(len(FIG5_CASES))
        rows.append("Fig. 5    axes      forces (N)      theta (deg)                tip (mm)")
        for (label, axes, forces), ax in zip(FIG5_CASES, axs, strict=True):
            eq = forward_statics(el, axes, forces)
            rows.append(
                f"  ({label})    {','.join(map(str, axes))}     {_fmt(forces, '{:5.1f}')}     "
                f"{_fmt(eq.theta_deg)}     {_fmt(eq.tip_position)}"
            )
            plotting.plot_configuration(el, axes, eq.theta, ax=ax, forces=forces)
            ax.set_title(f"({label}) {ax.get_title()}", fontsize=9)
        axes, forces = FIG5_CASES[0][1:]
        eq = forward_statics(el, axes, forces)
        inv = inverse_statics(el, axes, eq.theta)
        rows.append(
            f"inverse   angles of (a) fed back: forces {_fmt(inv.forces_nonneg, '{:.3f}')} N, "
            f"residual {float(inv.residual):.1e} N·mm, reachable {'yes' if inv.reachable else 'no'}"
        )
        save_figure(fig, out / "fig5_configurations.png", dpi)

    def fig6() -> None:
        axes, forces = FIG6_CASE
        eq = forward_statics(el, axes, forces)
        pen = obstacles.wrap_cylinder(el, axes, eq.theta)
        rows.append(
            f"Fig. 6    axes {','.join(map(str, axes))}, upper {forces[0]:g} N: "
            f"theta {_fmt(eq.theta_deg)} deg, "
            f"wraps a pen of diameter {2 * pen.radius:.1f} mm"
        )
        fig, axs = _panels(2)
        plotting.plot_configuration(
            el,
            axes,
            eq.theta,
            ax=axs[0],
            forces=forces,
            obstacles=[pen],
            title="parallel diagonals, upper 14 N, around a pen",
        )
        # Looking along the pen shows the strip closing around it.
        az = math.atan2(pen.direction[1], pen.direction[0])
        plotting.plot_configuration(
            el,
            axes,
            eq.theta,
            ax=axs[1],
            forces=forces,
            obstacles=[pen],
            view=(math.radians(8.0), az - math.pi),
            show_angles=False,
            title="seen along the pen",
        )
        save_figure(fig, out / "fig6_pen_wrap.png", dpi)

    def fig7() -> None:
        state = run_sequence(el, FIG7_STEPS)
        for k, st in enumerate(state.steps, 1):
            rows.append(
                f"Fig. 7    step {k}: axes {','.join(map(str, st.axes))}, "
                f"forces {_fmt(st.forces, '{:.1f}')} N, "
                f"theta {_fmt(np.degrees(st.theta))} deg"
            )
        rows.append(
            f"          combined S-shape: bend {_fmt(np.degrees(state.bend))} deg, "
            f"tip {_fmt(state.tip_position)} mm"
        )
        fig, axs = _panels(len(state.steps) + 1)
        plotting.plot_sequence(state, axs=axs)
        save_figure(fig, out / "fig7_successive_melting.png", dpi)

    def ball_arm() -> None:
        fig, axs = _panels(2)
        for name, (axes, forces), ax in (
            ("curl into a tight ball", BALL_CASE, axs[0]),
            ("extend as a rigid arm", ARM_CASE, axs[1]),
        ):
            # Bodies are slabs: the tight ball stops where its end bodies touch.
            eq = forward_statics(el, axes, forces, self_contact=True)
            limit = ", at the limit" if eq.at_limit.any() else ""
            touch = np.argwhere(np.triu(np.asarray(eq.touching)))
            if touch.size:
                limit += ", bodies " + "; ".join(f"{a} and {b}" for a, b in touch) + " touch"
            rows.append(
                f"{name:<22}  axes {','.join(map(str, axes))}, upper {forces[0]:g} N: "
                f"theta {_fmt(eq.theta_deg)} deg{limit}, tip {_fmt(eq.tip_position)} mm"
            )
            compare = None
            if name.startswith("extend"):
                # The same force with every transverse line melted, faded, shows what solid segments resist.
                compare = ((3, 3, 3), forward_statics(el, (3, 3, 3), forces).theta)
            plotting.plot_configuration(
                el, axes, eq.theta, ax=ax, forces=forces, compare=compare, view=BALL_VIEW
            )
            faded = "\n(faded: the same force with every transverse line melted)" if compare else ""
            ax.set_title(f"{name}: {ax.get_title()}{faded}", fontsize=9)
        save_figure(fig, out / "ball_and_arm.png", dpi)

    def curves() -> None:
        import matplotlib.pyplot as plt

        axes, _ = FIG5_CASES[0][1:]
        fig, axs = plt.subplots(1, 2, figsize=(10.0, 3.8))
        plotting.plot_angle_force(el, axes, ax=axs[0], tendon=0, force_max=30.0)
        plotting.plot_angle_force(el, axes, ax=axs[1], tendon=1, force_max=30.0)
        save_figure(fig, out / "angle_force.png", dpi)

    def ramp() -> None:
        import matplotlib.pyplot as plt

        axes, forces = FIG5_CASES[0][1:]
        fig = plt.figure(figsize=(5.0, 4.2))
        anim = animation.animate_force_ramp(el, axes, forces, n_frames=12, fig=fig)
        save_animation(anim, fig, out / "ramp.gif", 6, dpi)

    def workspace_modes() -> None:
        from ..workspace import MODES, sweep_workspace

        results = [sweep_workspace(el, mode) for mode in MODES]
        rows.append(f"workspace  figure of merit: {results[0].metric}")
        for r in results:
            rows.append(f"  {r.mode:<13} {r.figure_of_merit:7d} voxels, {r.n_configurations} configurations")
        save_figure(plotting.workspace_figure(results), out / "workspace.png", dpi)

    def grasp() -> None:
        from ._dynamics import demo_grasp

        demo_grasp(el, out, dpi, rows)

    return [
        ("fig5_configurations.png", fig5),
        ("fig6_pen_wrap.png", fig6),
        ("fig6_grasp_simulated.png", grasp),
        ("fig7_successive_melting.png", fig7),
        ("ball_and_arm.png", ball_arm),
        ("angle_force.png", curves),
        ("ramp.gif", ramp),
        ("workspace.png", workspace_modes),
    ]


def run_demo(out: Path, dpi: int = DEFAULT_DPI, progress: bool = True) -> list[str]:
    """Write the demo figures into ``out``; return the lines of its table."""
    import matplotlib

    matplotlib.use("Agg")  # files only; never open a window
    el = Element.default()
    out.mkdir(parents=True, exist_ok=True)
    rows: list[str] = []
    tasks = _demo_tasks(el, out, dpi, rows)
    if not progress:  # silent (click's bar would write to standard output without a file)
        for _, job in tasks:
            job()
        return rows
    with click.progressbar(
        tasks, label="selaxis demo", file=sys.stderr, item_show_func=lambda t: t[0] if t else None
    ) as bar:
        for _, job in bar:
            job()
    return rows


def register(group: click.Group) -> None:
    """Add the figure commands (plot, angle-force, animate, demo) to ``group``."""

    @group.command()
    @_case_options
    @click.option("-o", "--output", required=True, help="Output file: .png, .svg or .pdf.")
    @click.option("--pen", is_flag=True, help="Draw the cylinder the strip wraps around (paper's Fig. 6).")
    @click.option("--tip-frame", is_flag=True, help="Draw the tip frame.")
    @click.option("--angles/--no-angles", default=True, show_default=True, help="Label the joint angles.")
    @click.option("--view", default=None, help="Viewing angles ELEV,AZIM in degrees.")
    @convex_override_option("a --sequence file's 'convex' key")
    @dpi_option
    def plot(
        axes: str | None,
        forces: str | None,
        sequence: str | None,
        element_path: str | None,
        output: str,
        pen: bool,
        tip_frame: bool,
        angles: bool,
        view: str | None,
        convex: ConvexModel | None,
        dpi: int,
    ) -> None:
        """Draw the equilibrium shape for AXES and FORCES, or a melt --sequence as a row of panels."""
        from .. import obstacles, plotting

        out = output_path(output, FIGURE_FORMATS)
        v = _view(view)
        el = load_element(element_path)
        case = _single_case(el, axes, forces, sequence)
        if case is None:
            assert sequence is not None  # _single_case returns None only for --sequence
            state = _load_sequence(sequence, element_path, convex)
            fig = plotting.plot_sequence(state, view=v, show_angles=angles, show_tip_frame=tip_frame)[
                0
            ].figure
        else:
            ax_sel, f = case
            eq = forward_statics(el, ax_sel, f, convex=convex or "wrap")
            pens = [obstacles.wrap_cylinder(el, ax_sel, eq.theta)] if pen else []
            fig = plotting.plot_configuration(
                el,
                ax_sel,
                eq.theta,
                forces=f,
                obstacles=pens,
                show_angles=angles,
                show_tip_frame=tip_frame,
                view=v,
            ).figure
        save_figure(fig, out, dpi)
        click.echo(f"wrote {out}")

    @group.command("angle-force")
    @click.option("--axes", required=True, help="Axis index per segment, e.g. 1,0,3.")
    @click.option(
        "--tendon", type=int, default=1, show_default=True, help="Pulled tendon (1 upper, 2 lower)."
    )
    @force_max_option
    @click.option("--points", type=click.IntRange(2, 2000), default=81, show_default=True)
    @convex_option
    @element_option
    @click.option("-o", "--output", default=None, help="Output file: .png, .svg or .pdf.")
    @dpi_option
    @uncertainty_options
    @json_option
    def angle_force(
        axes: str,
        tendon: int,
        force_max: float,
        points: int,
        convex: ConvexModel,
        element_path: str | None,
        output: str | None,
        dpi: int,
        uncertainty: bool,
        samples: int,
        seed: int,
        as_json: bool,
    ) -> None:
        """Joint angles against the force on one tendon, with the joint limits marked and the force
        where each joint saturates (--uncertainty: bands of +-1 standard deviation over the
        stiffness spread). Give -o for a figure, --json for the numbers, or both."""
        from .. import plotting

        if output is None and not as_json:
            raise InputError("give -o/--output FILE for the figure, --json for the numbers, or both")
        out = None if output is None else output_path(output, FIGURE_FORMATS)
        el = load_element(element_path)
        ax_sel = parse_axes(axes, el)
        if not 1 <= tendon <= el.n_tendons:
            raise InputError(f"--tendon must be 1 .. {el.n_tendons}, got {tendon}")
        if not (math.isfinite(force_max) and force_max > 0):
            raise InputError(f"--force-max must be a finite positive force (N), got {force_max:g}")
        curve: dict[str, Any] = dict(tendon=tendon - 1, force_max=force_max, n_points=points, convex=convex)
        if out is not None:
            if uncertainty:
                from ..uncertainty import plot_angle_force_spread

                ax = plot_angle_force_spread(el, ax_sel, samples=samples, seed=seed, **curve)
            else:
                ax = plotting.plot_angle_force(el, ax_sel, **curve)
            save_figure(ax.figure, out, dpi)
        if as_json:
            c = plotting.angle_force_curve(el, ax_sel, **curve)
            spread: dict[str, Any] = {}
            if uncertainty:  # the bands the figure draws, as numbers
                from ..uncertainty import angle_force_spread

                _, u = angle_force_spread(el, ax_sel, samples=samples, seed=seed, **curve)
                spread = {
                    "theta_std_deg": np.degrees(u.theta_std),
                    "theta_band_deg": {
                        "lower": np.degrees(u.theta_percentiles[0]),
                        "median": np.degrees(u.theta_percentiles[1]),
                        "upper": np.degrees(u.theta_percentiles[-1]),
                    },
                    "band_percentiles": [u.percentiles[0], u.percentiles[-1]],
                    "samples": u.samples,
                }
            echo_json(
                {
                    "axes": ax_sel,
                    "tendon": tendon,
                    "convex": convex,
                    "forces_N": c.forces,
                    "theta_deg": np.degrees(c.theta),
                    "limits_deg": np.degrees(c.limits),
                    "saturation_forces_N": list(c.saturation_forces),
                    "saturation_tol_N": c.force_tol,
                    **spread,
                    "figure": output,
                }
            )
        elif out is not None:
            click.echo(f"wrote {out}")

    @group.command()
    @_case_options
    @click.option("-o", "--output", required=True, help="Output file: .gif.")
    @click.option(
        "--frames",
        type=FRAMES,
        default=24,
        show_default=True,
        help="Frames of the force ramp (per step for --sequence).",
    )
    @click.option("--fps", type=click.IntRange(1, 60), default=8, show_default=True)
    @convex_override_option("a --sequence file's 'convex' key")
    @dpi_option
    def animate(
        axes: str | None,
        forces: str | None,
        sequence: str | None,
        element_path: str | None,
        output: str,
        frames: int,
        fps: int,
        convex: ConvexModel | None,
        dpi: int,
    ) -> None:
        """GIF of a force ramp from 0 to FORCES, or of a melt --sequence step by step."""
        import matplotlib.pyplot as plt

        from .. import animation
        from ..io import read_sequence

        out = output_path(output, (".gif",))
        el = load_element(element_path)
        case = _single_case(el, axes, forces, sequence)
        fig = plt.figure(figsize=(5.0, 4.2))
        if case is None:
            assert sequence is not None  # _single_case returns None only for --sequence
            seq = read_sequence(sequence, load_element(element_path) if element_path else None)
            anim = animation.animate_sequence(
                seq.element,
                seq.steps,
                frames_per_step=frames,
                convex=convex or seq.convex,  # type: ignore[arg-type]
                fig=fig,
                memory=seq.memory,  # type: ignore[arg-type]
            )
        else:
            anim = animation.animate_force_ramp(
                el, case[0], case[1], n_frames=frames, fig=fig, convex=convex or "wrap"
            )
        save_animation(anim, fig, out, fps, dpi)
        click.echo(f"wrote {out}")

    @group.command()
    @click.option(
        "--out",
        "out_dir",
        type=click.Path(file_okay=False),
        default="selaxis-demo",
        show_default=True,
        help="Directory for the figures.",
    )
    @dpi_option
    @json_option
    def demo(out_dir: str, dpi: int, as_json: bool) -> None:
        """Reproduce the paper's examples as figures: Fig 5 to 7, ball, arm, curves, workspace."""
        start = time.perf_counter()
        out = Path(out_dir)
        rows = run_demo(out, dpi)
        seconds = time.perf_counter() - start
        if as_json:
            files = sorted(str(p) for p in out.iterdir() if p.suffix.lower() in (*FIGURE_FORMATS, ".gif"))
            echo_json({"directory": str(out), "files": files, "table": rows, "dpi": dpi, "wall_s": seconds})
            return
        for line in rows:
            click.echo(line)
        click.echo(f"figures in {out}/ ({seconds:.1f} s)")
