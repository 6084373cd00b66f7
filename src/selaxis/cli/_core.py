"""CLI commands of the core model: forward, inverse, fk, sequence."""

from __future__ import annotations

import math
import sys

import click
import numpy as np

from .._config import read_sequence
from .._errors import InputError
from ..geometry import Element, as_axes
from ..kinematics import forward_kinematics
from ..sequences import MeltState
from ..statics import Equilibrium, forward_statics, inverse_statics
from ._common import echo_json, element_option, json_option, load_element, parse_list, pose_dict


def _axes(el: Element, text: str) -> np.ndarray:
    return as_axes(el, np.array(parse_list(text, "--axes", int)), name="--axes")


def _theta_rad(el: Element, text: str) -> np.ndarray:
    vals = parse_list(text, "--theta (degrees)")
    if len(vals) != el.n_segments:
        raise InputError(f"--theta needs {el.n_segments} angles (degrees), got {len(vals)}")
    return np.radians(vals)


def _fmt(values, fmt="{:8.3f}") -> str:
    return " ".join(fmt.format(v) for v in np.atleast_1d(values))


def equilibrium_dict(eq: Equilibrium) -> dict:
    return {
        "axes": eq.axes,
        "forces": eq.forces,
        "theta_deg": eq.theta_deg,
        "theta_rad": eq.theta,
        "converged": eq.converged,
        "iterations": eq.iterations,
        "residual": eq.residual,
        "stable": eq.stable,
        "at_limit": eq.at_limit,
        "limits_deg": {"lower": np.degrees(eq.lower), "upper": np.degrees(eq.upper)},
        "limit_margin_deg": np.degrees(eq.limit_margin),
        "energy": eq.energy,
        "method": eq.method,
        "tip": pose_dict(eq.tip),
    }


def _print_equilibrium(eq: Equilibrium) -> None:
    click.echo(f"axes          {_fmt(eq.axes, '{:8d}')}")
    click.echo(f"forces (N)    {_fmt(eq.forces)}")
    click.echo(f"theta (deg)   {_fmt(eq.theta_deg)}")
    limits = ["limit" if a else "-" for a in eq.at_limit]
    click.echo(f"at limit      {' '.join(f'{s:>8}' for s in limits)}")
    click.echo(f"tip (mm)      {_fmt(eq.tip_position)}")
    click.echo(
        f"converged {bool(eq.converged)} in {int(eq.iterations)} iterations, residual "
        f"{float(eq.residual):.2e} N·mm, {'stable' if eq.stable else 'UNSTABLE'} ({eq.method})"
    )


def register(group: click.Group) -> None:
    """Add the core commands to ``group``."""

    @group.command()
    @click.option("--axes", required=True, help="Axis index per segment, e.g. 1,0,3 (0 solid).")
    @click.option("--forces", required=True, help="Tendon tensions in N, e.g. 4,0.")
    @click.option(
        "--method", type=click.Choice(["energy", "fixed-point"]), default="energy", show_default=True
    )
    @click.option("--convex", type=click.Choice(["arc", "chord"]), default="arc", show_default=True)
    @element_option
    @json_option
    def forward(axes, forces, method, convex, element_path, as_json):
        """Equilibrium shape for melted AXES and tendon FORCES (forward statics)."""
        el = load_element(element_path)
        ax = _axes(el, axes)
        f = np.array(parse_list(forces, "--forces"))
        if f.size != el.n_tendons:
            raise InputError(f"--forces needs {el.n_tendons} tensions (N), got {f.size}")
        eq = forward_statics(el, ax, f, method=method, convex=convex)
        if as_json:
            echo_json(equilibrium_dict(eq))
        else:
            _print_equilibrium(eq)

    @group.command()
    @click.option("--axes", required=True, help="Axis index per segment, e.g. 1,0,3.")
    @click.option("--theta", required=True, help="Desired joint angles in degrees, e.g. 20,5,90.")
    @click.option("--convex", type=click.Choice(["arc", "chord"]), default="arc", show_default=True)
    @click.option(
        "--force-max", type=float, default=50.0, show_default=True, help="N, for the nearest search."
    )
    @click.option(
        "--tol",
        "tol_deg",
        type=float,
        default=1e-3,
        show_default=True,
        help="Angle error (deg) within which THETA counts as reached.",
    )
    @element_option
    @json_option
    def inverse(axes, theta, convex, force_max, tol_deg, element_path, as_json):
        """Tendon forces that hold the angles THETA (inverse statics)."""
        if not (math.isfinite(tol_deg) and tol_deg > 0):
            raise InputError(f"--tol must be a positive angle in degrees, got {tol_deg:g}")
        el = load_element(element_path)
        ax = _axes(el, axes)
        th = _theta_rad(el, theta)
        sol = inverse_statics(el, ax, th, convex=convex, force_max=force_max, theta_tol=math.radians(tol_deg))
        out = {
            "axes": ax,
            "theta_deg": np.degrees(sol.theta),
            "forces": sol.forces,
            "forces_nonneg": sol.forces_nonneg,
            "residual": sol.residual,
            "residual_ls": sol.residual_ls,
            "stable": sol.stable,
            "within_limits": sol.within_limits,
            "reachable": sol.reachable,
            "from_reference": sol.from_reference,
            "forces_unique": sol.forces_unique,
        }
        if not sol.reachable:
            out["nearest"] = {
                "theta_deg": np.degrees(sol.theta_nearest),
                "forces": sol.forces_nearest,
                "distance_deg": math.degrees(float(sol.distance)),
            }
        if as_json:
            echo_json(out)
            if not sol.reachable:
                sys.exit(1)  # not reachable: the nearest configuration was printed
            return
        click.echo(f"theta (deg)         {_fmt(np.degrees(sol.theta))}")
        click.echo(f"forces, least sq.   {_fmt(sol.forces)} N   residual {float(sol.residual_ls):.2e} N·mm")
        click.echo(
            f"forces, f >= 0      {_fmt(sol.forces_nonneg)} N   residual {float(sol.residual):.2e} N·mm"
        )
        if sol.reachable:
            path = (
                ""
                if sol.from_reference
                else " (stable, but not reached from the flat strip by applying these forces at once)"
            )
            click.echo(f"reachable: yes{path}")
            if not sol.forces_unique:
                click.echo("forces not unique: other non-negative forces hold it stably too")
        else:
            why = []
            if sol.stable and sol.within_limits:
                why.append("no non-negative forces hold it")
            if not sol.stable:
                why.append("unstable")
            if not sol.within_limits:
                why.append("beyond a joint limit")
            click.echo(f"reachable: no ({', '.join(why)})")
            click.echo(
                f"nearest reachable   {_fmt(np.degrees(sol.theta_nearest))} deg with forces "
                f"{_fmt(sol.forces_nearest)} N ({math.degrees(float(sol.distance)):.3f} deg away)"
            )
            sys.exit(1)

    @group.command()
    @click.option("--axes", required=True, help="Axis index per segment, e.g. 1,0,3.")
    @click.option("--theta", required=True, help="Joint angles in degrees, e.g. 20,5,90.")
    @element_option
    @json_option
    def fk(axes, theta, element_path, as_json):
        """Body and tip poses for AXES at angles THETA (forward kinematics)."""
        el = load_element(element_path)
        ax = _axes(el, axes)
        th = _theta_rad(el, theta)
        poses = forward_kinematics(el, ax, th)
        if as_json:
            echo_json(
                {
                    "axes": ax,
                    "theta_deg": np.degrees(th),
                    "tip": pose_dict(poses.tip),
                    "bodies": [pose_dict(T) for T in poses.bodies],
                }
            )
            return
        for i, T in enumerate(poses.bodies):
            click.echo(f"body {i}  origin (mm) {_fmt(T[:3, 3])}")
        click.echo(f"tip     (mm)        {_fmt(poses.tip_position)}")
        R = poses.tip_rotation
        for r in range(3):
            click.echo(f"        rotation    {_fmt(R[r], '{:8.4f}')}")

    @group.command()
    @click.argument("steps_file", type=click.Path(dir_okay=False))
    @click.option(
        "--memory",
        type=click.Choice(["reference", "cast"]),
        default=None,
        help="How cooled joints remember their shape: 'reference' keeps the cooled angle (the "
        "paper's), 'cast' springs back by k_melt/k_solid toward the flat cast. Default: the file's "
        "'memory' key, else reference.",
    )
    @element_option
    @json_option
    def sequence(steps_file, memory, element_path, as_json):
        """Successive melting: run the [[step]] tables of STEPS_FILE (TOML) in order."""
        el0 = load_element(element_path) if element_path else None
        seq = read_sequence(steps_file, el0)
        state = MeltState(seq.element, convex=seq.convex, memory=memory or seq.memory)
        rows = []
        for axes, forces in seq.steps:
            state = state.step(axes, forces)
            st = state.steps[-1]
            rows.append(
                {
                    "axes": st.axes,
                    "forces": st.forces,
                    "theta_deg": np.degrees(st.theta),
                    "bend_deg": np.degrees(st.bend),
                    "converged": st.equilibrium.converged,
                    "stable": st.equilibrium.stable,
                    "at_limit": st.equilibrium.at_limit,
                    "residual_nmm": st.equilibrium.residual,
                    "tip": pose_dict(st.poses.tip),
                    "bodies": [pose_dict(T) for T in st.poses.bodies],
                }
            )
        if as_json:
            echo_json(
                {
                    "memory": state.memory,
                    "steps": rows,
                    "bend_deg": np.degrees(state.bend),
                    "tip": pose_dict(state.tip),
                }
            )
            return
        click.echo(f"memory: {state.memory}")
        for i, r in enumerate(rows, 1):
            click.echo(
                f"step {i}: axes {_fmt(r['axes'], '{:d}')}  forces {_fmt(r['forces'], '{:.2f}')} N  "
                f"theta {_fmt(r['theta_deg'], '{:8.3f}')} deg"
            )
            flags = "converged" if r["converged"] else "NOT converged"
            flags += ", stable" if r["stable"] else ", NOT stable"
            if np.any(r["at_limit"]):
                flags += f", at limit: joints {_fmt(np.flatnonzero(r['at_limit']) + 1, '{:d}')}"
            click.echo(f"        {flags}; residual {float(r['residual_nmm']):.2e} N·mm")
            click.echo(
                f"        loaded tip {_fmt(r['tip']['position'])} mm; "
                f"cooled and released shape {_fmt(r['bend_deg'], '{:8.3f}')} deg"
            )
        click.echo(f"final tip {_fmt(pose_dict(state.tip)['position'])} mm")
