"""CLI commands for workspace sweeps and planning: ``workspace`` and ``plan``."""

from __future__ import annotations

import math
import sys
from typing import Any

import click
import numpy as np

from .._errors import InputError
from ..geometry import Element
from ..planning import Plan, plan
from ..workspace import MODES, workspace, workspace_figure
from ._common import (
    FIGURE_FORMATS,
    echo_json,
    element_option,
    json_option,
    load_element,
    output_path,
    parse_list,
    pose_dict,
    save_figure,
)
from ._physics import convex_option, gravity_option, parse_gravity

#: Sweeps with more equilibria than this show a progress bar (on standard error).
_PROGRESS_FROM = 50_000


class _ProgressBar:
    """``progress(done, total)`` callback drawing a click progress bar once a sweep is long."""

    def __init__(self, label: str) -> None:
        self.label = label
        self.bar: Any = None
        self.shown = 0

    def __call__(self, done: int, total: int) -> None:
        if self.bar is None:
            if total < _PROGRESS_FROM:
                return
            self.bar = click.progressbar(length=total, label=self.label, file=sys.stderr)
            self.bar.__enter__()
        self.bar.update(done - self.shown)
        self.shown = done

    def close(self) -> None:
        if self.bar is not None:
            self.bar.__exit__(None, None, None)


def _rotation_from_rpy(text: str) -> np.ndarray:
    rpy = parse_list(text, "--target-rpy (degrees)")
    if len(rpy) != 3:
        raise InputError(f"--target-rpy needs 3 angles (roll, pitch, yaw in degrees), got {len(rpy)}")
    from scipy.spatial.transform import Rotation

    return Rotation.from_euler("xyz", rpy, degrees=True).as_matrix()


def _shape(el: Element, text: str) -> np.ndarray:
    vals = parse_list(text, "--target-shape (mm)")
    if len(vals) != 3 * el.n_segments:
        raise InputError(
            f"--target-shape needs {3 * el.n_segments} numbers (x, y, z of the {el.n_segments} "
            f"segment ends, mm), got {len(vals)}"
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
    }
    if p.orientation_error_rad is not None:
        out["orientation_error_deg"] = math.degrees(p.orientation_error_rad)
    if p.shape_error_mm is not None:
        out["shape_error_mm"] = p.shape_error_mm
    if p.nearest is not None:
        out["nearest"] = {"position": p.nearest, "distance_mm": p.error_mm}
    return out


def _vec(values) -> str:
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
    @click.option("--steps", type=int, default=2, show_default=True, help="Most steps (successive).")
    @click.option("--force-max", type=float, default=20.0, show_default=True, help="Largest tension, N.")
    @click.option("--n-forces", type=int, default=20, show_default=True, help="Force levels per path.")
    @click.option(
        "--samples",
        type=int,
        default=4000,
        show_default=True,
        help="Random paths per successive step after the first.",
    )
    @click.option("--resolution", type=float, default=2.0, show_default=True, help="Voxel side, mm.")
    @click.option("--seed", type=int, default=0, show_default=True)
    @click.option(
        "-o",
        "--output",
        type=click.Path(dir_okay=False),
        default=None,
        help="Figure file: .png, .svg or .pdf.",
    )
    @convex_option
    @gravity_option
    @element_option
    @json_option
    def workspace_command(
        modes,
        steps,
        force_max,
        n_forces,
        samples,
        resolution,
        seed,
        output,
        convex,
        gravity_text,
        element_path,
        as_json,
    ):
        """Tip workspace under simultaneous, selective or successive melting, and its figure of merit."""
        out_path = None if output is None else output_path(output, FIGURE_FORMATS)
        el = load_element(element_path)
        names = list(MODES) if "all" in modes else list(dict.fromkeys(modes or ["selective"]))
        results = []
        for name in names:
            bar = _ProgressBar(f"{name} sweep")
            try:
                results.append(
                    workspace(
                        el,
                        name,
                        force_max=force_max,
                        n_forces=n_forces,
                        steps=steps,
                        samples_per_step=samples,
                        resolution=resolution,
                        seed=seed,
                        progress=bar,
                        convex=convex,
                        gravity=parse_gravity(gravity_text),
                    )
                )
            finally:
                bar.close()
        if output:
            import matplotlib

            matplotlib.use("Agg")
            save_figure(workspace_figure(results), out_path, 80)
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
            )
        if output:
            click.echo(f"figure written to {output}")

    @group.command(name="plan")
    @click.option("--target", help="Tip position X,Y,Z in mm.")
    @click.option("--target-rpy", default=None, help="Tip orientation as roll,pitch,yaw (degrees, xyz).")
    @click.option("--target-shape", default=None, help="Segment-end points x1,y1,z1,...,xN,yN,zN in mm.")
    @click.option("--steps", type=int, default=1, show_default=True, help="Most melt steps.")
    @click.option("--tol", type=float, default=0.5, show_default=True, help="Position tolerance, mm.")
    @click.option(
        "--angle-tol", type=float, default=2.0, show_default=True, help="Orientation tolerance, deg."
    )
    @click.option("--force-max", type=float, default=20.0, show_default=True, help="Largest tension, N.")
    @click.option("--seed", type=int, default=0, show_default=True)
    @click.option(
        "--strict",
        is_flag=True,
        help="Out of reach is an error (one line, status 2) instead of the nearest plan and status 1.",
    )
    @convex_option
    @gravity_option
    @element_option
    @json_option
    def plan_command(
        target,
        target_rpy,
        target_shape,
        steps,
        tol,
        angle_tol,
        force_max,
        seed,
        strict,
        convex,
        gravity_text,
        element_path,
        as_json,
    ):
        """Which axes to melt, which tendon to pull and how hard, step by step, to reach a target."""
        el = load_element(element_path)
        if target is None and target_shape is None:
            raise InputError("give --target X,Y,Z (mm) or --target-shape")
        p = plan(
            el,
            None if target is None else parse_list(target, "--target (mm)"),
            steps=steps,
            target_rotation=None if target_rpy is None else _rotation_from_rpy(target_rpy),
            target_shape=None if target_shape is None else _shape(el, target_shape),
            tol=tol,
            angle_tol=math.radians(angle_tol),
            force_max=force_max,
            seed=seed,
            strict=strict,
            convex=convex,
            gravity=parse_gravity(gravity_text),
        )
        if as_json:
            echo_json(plan_dict(p))
            if not p.reachable:
                sys.exit(1)  # out of reach: the nearest plan was printed, the status says so
            return
        for i, s in enumerate(p.steps, 1):
            if not s.forces.any():
                click.echo(f"step {i}: nothing to do (the flat strip is the nearest)")
                continue
            pulled = (
                ", ".join(f"tendon {j + 1} {f:.3f} N" for j, f in enumerate(s.forces) if f > 0) or "no force"
            )
            melted = (
                ", ".join(f"segment {j + 1} {el.axis_name(j, int(a))}" for j, a in enumerate(s.axes) if a)
                or "nothing melted"
            )
            click.echo(f"step {i}: melt {melted}; pull {pulled}")
        click.echo(f"tip (mm)  {_vec(p.tip_position)}, {p.error_mm:.3f} mm from the target {_vec(p.target)}")
        if p.orientation_error_rad is not None:
            click.echo(f"orientation error {math.degrees(p.orientation_error_rad):.3f} deg")
        if p.shape_error_mm is not None:
            click.echo(f"shape error {p.shape_error_mm:.3f} mm (RMS over the segment ends)")
        if p.reachable:
            click.echo(f"reachable: yes (within {p.tol_mm:g} mm)")
        else:
            assert p.nearest is not None
            click.echo(
                f"reachable: no, out of reach within {steps} step(s) and {force_max:g} N; nearest reachable "
                f"tip found {_vec(p.nearest)} mm, {p.error_mm:.3f} mm away"
            )
            sys.exit(1)
