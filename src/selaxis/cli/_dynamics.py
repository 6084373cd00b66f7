"""CLI commands for the MuJoCo export and dynamics: mjcf, simulate, follow.

A thin layer over :mod:`selaxis.mjcf`, :mod:`selaxis.simulate` and :mod:`selaxis.follow`: angles
in degrees at this edge, mm, N and seconds otherwise. Files are written only after everything they
hold has been computed (to a temporary file, then renamed), so a failure leaves nothing half-written.
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click
import numpy as np
from numpy.typing import NDArray

from .._errors import InputError
from ..geometry import Element
from ..statics import forward_statics
from ._common import (
    FIGURE_FORMATS,
    FRAMES,
    PositiveNumber,
    dpi_option,
    echo_json,
    element_option,
    json_option,
    load_element,
    output_path,
    parse_axes,
    parse_forces,
    save_animation,
    save_figure,
)
from ._physics import convex_override_option, gravity_option, parse_gravity

if TYPE_CHECKING:  # a melt state comes from ``--sequence``, read by the command that has one
    from ..sequences import MeltState


def _axes_forces(el: Element, axes: str | None, forces: str | None, need_forces: bool) -> tuple[Any, Any]:
    """``--axes`` (None if not given) and ``--forces`` (None if not given; required with ``need_forces``)."""
    ax = None if axes is None else parse_axes(axes, el)
    f = None
    if forces is not None:
        f = parse_forces(forces, el)
    if need_forces and f is None:
        raise InputError("give --forces (tensions in N, e.g. 4,0) or --profile FILE")
    return ax, f


def _state(
    el_path: str | None, sequence: str | None, convex: str | None = None
) -> tuple[Element, MeltState | None]:
    """The element and the melt state of ``--sequence`` (None without one), replayed with
    ``--convex`` where given, else with the file's own ``convex`` key (as ``selaxis sequence``)."""
    if sequence is None:
        return load_element(el_path), None
    from ._figures import _load_sequence

    state = _load_sequence(sequence, el_path, convex)
    return state.element, state


def _gravity(text: str | None) -> tuple[float, float, float]:
    """``--gravity`` as every command reads it; absent is no gravity (MuJoCo wants a vector)."""
    g = parse_gravity(text)
    return (0.0, 0.0, 0.0) if g is None else g


def _pen(
    el: Element, ax: Any, f: NDArray[np.float64] | None, state: MeltState | None, pen: bool
) -> list[Any]:
    if not pen:
        return []
    from ..dynamics import grasp_pen

    if f is None:
        raise InputError("--pen places the pen the statics shape grasps: give --forces too")
    eq = forward_statics(el, ax, f, **_statics_of(state, ax))
    return [grasp_pen(el, ax, eq.theta, frozen=None if state is None else state.frozen)]


def _statics_of(state: MeltState | None, ax: Any) -> dict[str, Any]:
    """The keywords that make forward statics the model of a melt state: its frozen reference,
    its rest angles (the cast memory), its convex-side model and its self-contact."""
    if state is None:
        return {}
    return {
        "frozen": state.frozen,
        "rest": state.rest(ax),
        "convex": state.convex,
        "self_contact": state.self_contact,
    }


def _write_text(path: str, text: str) -> Path:
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp")
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    os.replace(tmp, out)
    return out


#: A joint's excursion past its limit (rad, :attr:`selaxis.Simulation.limit_excess`) from which
#: ``simulate`` prints it: 0.01 rad, about half a degree.
_EXCESS_SHOWN = 0.01


def _fmt(values: Any, fmt: str = "{:8.3f}") -> str:
    return " ".join(fmt.format(v) for v in np.atleast_1d(values))


def _progress_bar(label: str, enabled: bool) -> tuple[Any, Callable[[float], None] | None]:
    """A click progress bar on standard error fed with fractions, or a silent stand-in."""
    import contextlib

    if not enabled:
        return contextlib.nullcontext(), None
    bar = click.progressbar(length=1000, label=label, file=sys.stderr)
    state = {"done": 0}

    def update(fraction: float) -> None:
        k = int(1000 * fraction)
        if k > state["done"]:
            bar.update(k - state["done"])
            state["done"] = k

    return bar, update


def _timestep_option(f: Callable[..., Any]) -> Callable[..., Any]:
    """``--timestep``: MuJoCo's integration step, the same option on every dynamics command."""
    from ..mjcf import DEFAULT_TIMESTEP

    return click.option(
        "--timestep",
        type=PositiveNumber("s"),
        default=DEFAULT_TIMESTEP,
        show_default=True,
        help="MuJoCo's integration step, s (smaller holds the joints nearer their soft limits "
        "under large tensions).",
    )(f)


def _common_options(f: Callable[..., Any]) -> Callable[..., Any]:
    f = click.option(
        "--sequence",
        type=click.Path(dir_okay=False),
        default=None,
        help="Start from the frozen shape of a melt sequence (TOML [[step]] tables).",
    )(f)
    f = gravity_option(f)
    f = click.option("--pen", is_flag=True, help="Add the pen the statics shape grasps (Fig. 6).")(f)
    return element_option(f)


def register(group: click.Group) -> None:
    """Add the dynamics commands (mjcf, simulate, follow) to ``group``."""

    @group.command()
    @click.option("--axes", default=None, help="Axes melted now, e.g. 1,0,3 (default: all solid).")
    @click.option("--forces", default=None, help="Tensions in N, used only to place --pen.")
    @convex_override_option("the --sequence file's 'convex' key")
    @_common_options
    @_timestep_option
    @click.option("-o", "--output", required=True, help="Output file: .xml (MJCF).")
    def mjcf(
        axes: str | None,
        forces: str | None,
        convex: str | None,
        sequence: str | None,
        gravity_text: str | None,
        pen: bool,
        element_path: str | None,
        timestep: float,
        output: str,
    ) -> None:
        """Write the MuJoCo model (MJCF, SI units) of the element with AXES melted."""
        from ..mjcf import to_mjcf

        output_path(output, (".xml",))
        el, state = _state(element_path, sequence, convex)
        # One model for the frozen shape and the exported tendons: --convex, else the file's key.
        convex = state.convex if state is not None else (convex or "wrap")
        ax, f = _axes_forces(el, axes, forces, need_forces=False)
        if ax is None:
            ax = np.zeros(el.n_segments, dtype=np.int64)
        obstacles = _pen(el, ax, f, state, pen)
        xml = to_mjcf(el, ax, state=state, obstacles=obstacles, gravity=_gravity(gravity_text), convex=convex,
                      timestep=timestep)  # fmt: skip
        out = _write_text(output, xml)
        click.echo(f"wrote {out}")

    @group.command()
    @click.option("--axes", required=True, help="Axes melted, e.g. 1,0,3 (0 solid).")
    @click.option("--forces", default=None, help="Constant tensions in N, e.g. 4,0.")
    @click.option("--duration", type=float, default=1.0, show_default=True, help="Simulated time, s.")
    @click.option("--ramp", type=float, default=0.0, show_default=True, help="Ramp the forces over this, s.")
    @click.option(
        "--profile",
        type=click.Path(dir_okay=False),
        default=None,
        help="Tensions over time: CSV rows t,f1,f2,... (s, N) instead of --forces.",
    )
    @_common_options
    @_timestep_option
    @json_option
    @click.option("-o", "--output", default=None, help="Write the motion as a GIF (.gif).")
    @click.option("--frames", type=FRAMES, default=40, show_default=True)
    @dpi_option
    def simulate(
        axes: str,
        forces: str | None,
        duration: float,
        ramp: float,
        profile: str | None,
        sequence: str | None,
        gravity_text: str | None,
        pen: bool,
        element_path: str | None,
        timestep: float,
        as_json: bool,
        output: str | None,
        frames: int,
        dpi: int,
    ) -> None:
        """Simulate the element in MuJoCo under tendon FORCES (or a --profile) from rest."""
        from .. import dynamics as sim_mod

        out = None if output is None else output_path(output, (".gif",))
        el, state = _state(element_path, sequence)
        ax, f = _axes_forces(el, axes, forces, need_forces=profile is None)
        if profile is not None and forces is not None:
            raise InputError("give either --forces or --profile, not both")
        load = sim_mod.read_profile(profile, el.n_tendons) if profile is not None else f
        final = load.forces[-1] if isinstance(load, sim_mod.ForceProfile) else f
        obstacles = _pen(el, ax, final, state, pen)
        bar, update = _progress_bar("simulating", enabled=not as_json and duration >= 2.0)
        t0 = time.perf_counter()
        with bar:
            sim = sim_mod.simulate(
                el,
                ax,
                load,
                duration=duration,
                ramp=ramp,
                state=state,
                obstacles=obstacles,
                gravity=_gravity(gravity_text),
                timestep=timestep,
                progress=update,
            )
        wall = time.perf_counter() - t0
        g = _gravity(gravity_text)
        eq = forward_statics(el, ax, final, gravity=g if any(g) else None, **_statics_of(state, ax))
        if out is not None:
            _write_gif(el, sim, out, frames, dpi)
        summary = {
            "time_s": float(sim.time[-1]),
            "theta_deg": np.degrees(sim.theta[-1]),
            "statics_theta_deg": np.degrees(eq.theta),
            "tip_mm": sim.tip[-1],
            "settled": sim.settled,
            "settle_time_s": sim.settle_time,
            "contact_force_N": sim.contact_force[-1],
            "self_contact_N": float(sim.self_contact[-1]),
            "limit_excess_deg": np.degrees(sim.limit_excess),
            "wall_s": wall,
        }
        if as_json:
            echo_json(summary)
            return
        click.echo(
            f"simulated {sim.time[-1]:.3f} s in {wall:.2f} s wall ({sim.time[-1] / wall:.1f}x real time)"
        )
        click.echo(f"final theta (deg)   {_fmt(summary['theta_deg'])}")
        click.echo(f"statics theta (deg) {_fmt(summary['statics_theta_deg'])}")
        click.echo(f"tip (mm)            {_fmt(sim.tip[-1])}")
        st = "no" if sim.settle_time is None else f"yes, at {sim.settle_time:.3f} s"
        click.echo(f"settled             {st}")
        if obstacles:
            click.echo(f"contact force (N)   {_fmt(sim.contact_force[-1])} on the pen")
        click.echo(f"self-contact (N)    {sim.self_contact[-1]:.3f}")
        if sim.limit_excess.max(initial=0.0) > _EXCESS_SHOWN:
            click.echo(
                f"past limits (deg)   {_fmt(summary['limit_excess_deg'])} "
                "(MuJoCo's soft joint limits, the most over the run)"
            )
        if out is not None:
            click.echo(f"wrote {out}")

    @group.command()
    @click.option("--axes", required=True, help="Axes melted, e.g. 1,0,3.")
    @click.option(
        "--path",
        "path_file",
        required=True,
        type=click.Path(dir_okay=False),
        help="CSV of path points: joint angles in degrees (one column per joint), or x,y,z in mm with --tip.",
    )
    @click.option("--tip", is_flag=True, help="The path holds tip positions (mm).")
    @click.option("--duration", type=float, default=2.0, show_default=True, help="Time to pass the path, s.")
    @click.option("--hold", type=float, default=0.5, show_default=True, help="Hold the end, s.")
    @click.option(
        "--gain", type=float, default=2.0, show_default=True, help="Proportional gain (x stiffness)."
    )
    @click.option("--no-feedback", is_flag=True, help="Feed-forward (inverse statics) only.")
    @gravity_option
    @element_option
    @_timestep_option
    @json_option
    @click.option("-o", "--output", default=None, help="Figure of desired vs simulated (.png/.svg/.pdf).")
    @dpi_option
    def follow(
        axes: str,
        path_file: str,
        tip: bool,
        duration: float,
        hold: float,
        gain: float,
        no_feedback: bool,
        gravity_text: str | None,
        element_path: str | None,
        timestep: float,
        as_json: bool,
        output: str | None,
        dpi: int,
    ) -> None:
        """Follow a path of joint angles or tip positions in MuJoCo (inverse statics plus feedback)."""
        from .. import tracking as follow_mod

        out = None if output is None else output_path(output, FIGURE_FORMATS)
        el = load_element(element_path)
        ax, _ = _axes_forces(el, axes, None, need_forces=False)
        lines, pts = _read_path(path_file, 3 if tip else el.n_segments)
        path = pts if tip else np.radians(pts)
        try:
            tr = follow_mod.follow(
                el,
                ax,
                path,
                duration=duration,
                hold=hold,
                target="tip" if tip else "theta",
                gain=gain,
                feedback=not no_feedback,
                gravity=_gravity(gravity_text),
                timestep=timestep,
            )
        except follow_mod.PathPointError as exc:  # in the file's words: its row, degrees or mm
            point = ",".join(f"{v:g}" for v in pts[exc.index]) + (" mm" if tip else " deg")
            raise InputError(
                f"{path_file}: row {lines[exc.index]}: {point} {exc.reason}; {exc.hint}"
            ) from None
        if out is not None:
            fig = follow_mod.plot_tracking(tr)
            save_figure(fig, out, dpi)
        summary = {
            "rms_error_deg": math.degrees(tr.rms_error),
            "max_error_deg": math.degrees(tr.max_error),
            "max_tip_error_mm": float(tr.tip_error.max()),
            "final_error_deg": math.degrees(float(tr.error[-1])),
        }
        if as_json:
            echo_json(summary)
            return
        click.echo(
            f"tracking error: rms {summary['rms_error_deg']:.2f} deg, "
            f"max {summary['max_error_deg']:.2f} deg, "
            f"tip max {summary['max_tip_error_mm']:.2f} mm, at the end {summary['final_error_deg']:.3f} deg"
        )
        if out is not None:
            click.echo(f"wrote {out}")


def _read_path(path: str, width: int) -> tuple[list[int], np.ndarray]:
    """The rows of a path file: their line numbers and values (K, width)."""
    from ..dynamics import _numeric_rows

    lines, rows = [], []
    for lineno, vals in _numeric_rows(path):
        if len(vals) != width:
            raise InputError(f"{path}: row {lineno} must hold {width} finite numbers, got {len(vals)}")
        lines.append(lineno)
        rows.append(vals)
    if len(rows) < 2:
        raise InputError(f"{path}: a path needs at least two rows")
    return lines, np.array(rows)


def _write_gif(el: Element, sim: Any, out: Path, frames: int, dpi: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..dynamics import animate_simulation

    fig = plt.figure(figsize=(5.0, 4.2))
    anim = animate_simulation(el, sim, n_frames=frames, fig=fig)
    save_animation(anim, fig, out, 12, dpi)


def demo_grasp(el: Element, out: Path, dpi: int, rows: list[str]) -> None:
    """The demo's simulated Fig. 6: statics beside the MuJoCo grasp (fig6_grasp_simulated.png)."""
    from ..dynamics import plot_grasp

    fig, sim, pen = plot_grasp(el, (1, 1, 1), (14.0, 0.0))
    rows.append(
        f"Fig. 6 simulated (MuJoCo): a {2 * pen.radius:.1f} mm pen stops the strip at theta "
        f"{_fmt(np.degrees(sim.theta[-1]), '{:6.1f}')} deg, contact force {sim.contact_force[-1, 0]:.2f} N, "
        f"settled at {sim.settle_time:.2f} s"
    )
    save_figure(fig, out / "fig6_grasp_simulated.png", dpi)
