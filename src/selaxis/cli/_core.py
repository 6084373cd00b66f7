"""CLI commands of the core model: forward, inverse, fk, sequence."""

from __future__ import annotations

import itertools
import math
import sys
from typing import TYPE_CHECKING, Any

import click
import numpy as np

from ..geometry import Element
from ..kinematics import forward_kinematics
from ..statics import Equilibrium, forward_statics, solid_beyond_validity
from ..tendons import joint_limits
from ._calibrate import uncertainty_dict, uncertainty_note, uncertainty_options
from ._common import (
    PositiveNumber,
    echo_json,
    element_option,
    force_max_option,
    json_option,
    load_element,
    parse_axes,
    parse_forces,
    parse_list,
    pose_dict,
)
from ._physics import (
    contact_option,
    convex_option,
    convex_override_option,
    gravity_option,
    parse_gravity,
    touching_pairs,
)

if TYPE_CHECKING:  # imported by the commands that use them: `selaxis forward` needs neither
    from ..sequences import MeltState
    from ..statics import InverseStatics
    from ..uncertainty import Uncertainty


def _theta_rad(el: Element, text: str) -> np.ndarray:
    vals = parse_list(text, "--theta (degrees)", count=el.n_segments, items="angles (degrees)")
    return np.radians(vals)


def _fmt(values: Any, fmt: str = "{:8.3f}") -> str:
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
        "chord_through_fold": eq.chord_through_fold,
        "solid_beyond_validity": eq.solid_beyond_validity,
        "self_contact": eq.self_contact,
        "touching": touching_pairs(eq.touching),
        "tip": pose_dict(eq.tip),
    }


def forward_dict(eq: Equilibrium, convex: str, gravity: tuple[float, float, float] | None) -> dict:
    """A forward-statics answer as plain data (what ``selaxis forward --json`` prints)."""
    return {**equilibrium_dict(eq), "convex": convex, "gravity_m_s2": gravity}


def inverse_dict(axes: np.ndarray, sol: InverseStatics) -> dict:
    """An inverse-statics answer as plain data (what ``selaxis inverse --json`` prints)."""
    out: dict[str, Any] = {
        "axes": axes,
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
        "interpenetrating": sol.interpenetrating,
    }
    if not sol.reachable:
        out["nearest"] = {
            "theta_deg": np.degrees(sol.theta_nearest),
            "forces": sol.forces_nearest,
            "distance_deg": math.degrees(float(sol.distance)),
        }
    return out


def sequence_dict(state: MeltState) -> dict:
    """A melt sequence's steps and final shape as plain data (what ``selaxis sequence --json`` prints)."""
    rows = [
        {
            "axes": st.axes,
            "forces": st.forces,
            "theta_deg": np.degrees(st.theta),
            "bend_deg": np.degrees(st.bend),
            "converged": st.equilibrium.converged,
            "stable": st.equilibrium.stable,
            "at_limit": st.equilibrium.at_limit,
            "residual_Nmm": st.equilibrium.residual,
            "chord_through_fold": st.equilibrium.chord_through_fold,
            "solid_beyond_validity": st.equilibrium.solid_beyond_validity,
            "self_contact": st.equilibrium.self_contact,
            "touching": touching_pairs(st.equilibrium.touching),
            "tip": pose_dict(st.poses.tip),
            "bodies": [pose_dict(T) for T in st.poses.bodies],
        }
        for st in state.steps
    ]
    return {
        "convex": state.convex,
        "memory": state.memory,
        "gravity_m_s2": state.gravity,
        "steps": rows,
        "bend_deg": np.degrees(state.bend),
        "tip": pose_dict(state.tip),
    }


def _warn_solid(beyond: Any, element: Element | None) -> None:
    """One line on stderr naming the solid joints bent beyond the solid validity angle
    (``beyond`` (..., N), :func:`selaxis.statics.solid_beyond_validity`), if any; the angle too
    when the element is known."""
    if not np.any(beyond):
        return
    joints = sorted(
        {int(i) + 1 for i in np.argwhere(np.asarray(beyond).reshape(-1, beyond.shape[-1]))[:, -1]}
    )
    angle = "" if element is None else f" ({math.degrees(element.solid_validity):g} deg)"
    click.echo(
        f"selaxis: warning: solid joint(s) {','.join(map(str, joints))} bent beyond the solid validity angle"
        f"{angle}; a solid segment is only a linear spring for small bends",
        err=True,
    )


def warn_model_range(eq: Equilibrium, element: Element | None = None, frozen: Any = None) -> None:
    """One line on stderr for each way the result leaves the model's range.

    With ``element`` (and ``frozen``, the result's reference, None: flat), a result solved
    without self-contact (``--no-self-contact``) is also checked for bodies that pass through
    each other (:func:`selaxis.contact.body_separation`, microseconds for one case): the
    paper's model does not know the strip's thickness.
    """
    if eq.chord_through_fold is not None and np.any(eq.chord_through_fold):
        joints = sorted({int(i) + 1 for i in np.argwhere(eq.chord_through_fold)[:, -1]})
        click.echo(
            f"selaxis: warning: the straight chord passes through the fold at joint(s) "
            f"{','.join(map(str, joints))}; convex='chord' is unphysical there (use --convex wrap)",
            err=True,
        )
    if eq.solid_beyond_validity is not None:
        _warn_solid(eq.solid_beyond_validity, element)
    if element is not None and eq.self_contact is None:
        from ..contact import CONTACT_TOL, body_separation

        phi = body_separation(element, eq.axes, eq.theta, frozen=frozen)
        pairs = np.argwhere(np.triu(phi < -CONTACT_TOL * element.length).any(axis=tuple(range(phi.ndim - 2))))
        if len(pairs):
            names = ", ".join(f"{a}-{b}" for a, b in pairs)
            click.echo(
                f"selaxis: warning: bodies {names} pass through each other in this shape (the paper's "
                "model ignores the thickness); without --no-self-contact it is the contact-limited shape",
                err=True,
            )


def _print_equilibrium(eq: Equilibrium) -> None:
    click.echo(f"axes          {_fmt(eq.axes, '{:8d}')}")
    click.echo(f"forces (N)    {_fmt(eq.forces)}")
    click.echo(f"theta (deg)   {_fmt(eq.theta_deg)}")
    limits = ["limit" if a else "-" for a in eq.at_limit]
    click.echo(f"at limit      {' '.join(f'{s:>8}' for s in limits)}")
    click.echo(f"tip (mm)      {_fmt(eq.tip_position)}")
    if eq.touching is not None:
        pairs = touching_pairs(eq.touching) or []
        click.echo("contact       " + (", ".join(f"bodies {a} and {b}" for a, b in pairs) or "none"))
    click.echo(
        f"converged {bool(eq.converged)} in {int(eq.iterations)} iterations, residual "
        f"{float(eq.residual):.2e} N·mm, {'stable' if eq.stable else 'UNSTABLE'} ({eq.method})"
    )


def _print_spread(u: Uncertainty, indent: str = "") -> None:
    lo, hi = u.theta_percentiles[0], u.theta_percentiles[-1]
    q = f"{u.percentiles[0]:g}-{u.percentiles[-1]:g} %"
    click.echo(f"{indent}theta std (deg) {_fmt(np.degrees(u.theta_std))}")
    click.echo(f"{indent}theta {q:<9} {_fmt(np.degrees(lo))}  to {_fmt(np.degrees(hi))} deg")
    click.echo(f"{indent}tip std (mm)    {_fmt(u.tip_std)}")


def register(group: click.Group) -> None:
    """Add the core commands to ``group``."""

    @group.command()
    @click.option("--axes", required=True, help="Axis index per segment, e.g. 1,0,3 (0 solid).")
    @click.option("--forces", required=True, help="Tendon tensions in N, e.g. 4,0.")
    @click.option(
        "--method", type=click.Choice(["energy", "fixed-point"]), default="energy", show_default=True
    )
    @convex_option
    @gravity_option
    @contact_option
    @element_option
    @uncertainty_options
    @json_option
    def forward(
        axes: str,
        forces: str,
        method: Any,
        convex: Any,
        gravity_text: str | None,
        self_contact: bool,
        element_path: str | None,
        uncertainty: bool,
        samples: int,
        seed: int,
        as_json: bool,
    ) -> None:
        """Equilibrium shape for melted AXES and tendon FORCES (forward statics)."""
        el = load_element(element_path)
        ax = parse_axes(axes, el)
        f = parse_forces(forces, el)
        gravity = parse_gravity(gravity_text)
        eq = forward_statics(
            el, ax, f, method=method, convex=convex, gravity=gravity, self_contact=self_contact
        )
        warn_model_range(eq, el)
        u = None
        if uncertainty:
            from ..uncertainty import propagate

            u = propagate(
                el,
                ax,
                f,
                samples=samples,
                seed=seed,
                convex=convex,
                gravity=gravity,
                self_contact=self_contact,
            )
        if as_json:
            out = forward_dict(eq, convex, gravity)
            echo_json(out | ({} if u is None else uncertainty_dict(u)))
            return
        _print_equilibrium(eq)
        if u is not None:
            _print_spread(u)
            click.echo(uncertainty_note(u))

    @group.command()
    @click.option("--axes", required=True, help="Axis index per segment, e.g. 1,0,3.")
    @click.option("--theta", required=True, help="Desired joint angles in degrees, e.g. 20,5,90.")
    @convex_option
    @force_max_option
    @click.option(
        "--angle-tol",
        "tol_deg",
        type=PositiveNumber("deg"),
        default=1e-3,
        show_default=True,
        help="Angle error (deg) within which THETA counts as reached.",
    )
    @contact_option
    @element_option
    @json_option
    def inverse(
        axes: str,
        theta: str,
        convex: Any,
        force_max: float,
        tol_deg: float,
        self_contact: bool,
        element_path: str | None,
        as_json: bool,
    ) -> None:
        """Tendon forces that hold the angles THETA (inverse statics)."""
        from ..statics import inverse_statics

        el = load_element(element_path)
        ax = parse_axes(axes, el)
        th = _theta_rad(el, theta)
        sol = inverse_statics(
            el, ax, th, convex=convex, force_max=force_max, theta_tol=math.radians(tol_deg),
            self_contact=self_contact,
        )  # fmt: skip
        out = inverse_dict(ax, sol)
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
            if sol.interpenetrating is not None and bool(sol.interpenetrating):
                why.append("bodies pass through each other in this shape")
            elif sol.stable and sol.within_limits:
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
    def fk(axes: str, theta: str, element_path: str | None, as_json: bool) -> None:
        """Body and tip poses for AXES at angles THETA (forward kinematics).

        Body i (0 the base piece, N the tip piece) is shown by its mid-line point at the segment
        boundary X_i (mm, where the tendons are fixed). --json also gives each body's pose T_s_i:
        a product-of-exponentials map of the flat reference, so its translation is where the map
        carries the base origin, not a point of the body.
        """
        el = load_element(element_path)
        ax = parse_axes(axes, el)
        th = _theta_rad(el, theta)
        poses = forward_kinematics(el, ax, th)
        # Body i carries the mid-line point (X_i, 0, 0) of the flat strip: p = T_s_i (X_i, 0, 0).
        points = poses.bodies[:, :3, 0] * el.boundaries[:, None] + poses.bodies[:, :3, 3]
        lower, upper = joint_limits(el, ax)
        beyond = (th < lower) | (th > upper)
        if np.any(beyond):
            joints = ",".join(str(int(i) + 1) for i in np.flatnonzero(beyond))
            click.echo(
                f"selaxis: warning: joint(s) {joints} beyond their limits (the faces or tendons would "
                f"pass through each other; lower {_fmt(np.degrees(lower), '{:.1f}')} deg, upper "
                f"{_fmt(np.degrees(upper), '{:.1f}')} deg); the pose is geometry only",
                err=True,
            )
        solid_beyond = solid_beyond_validity(el, ax, th)  # (forward statics' flag and warning)
        _warn_solid(solid_beyond, el)
        if as_json:
            echo_json(
                {
                    "axes": ax,
                    "theta_deg": np.degrees(th),
                    "limits_deg": {"lower": np.degrees(lower), "upper": np.degrees(upper)},
                    "beyond_limits": beyond,
                    "solid_beyond_validity": solid_beyond,
                    "tip": pose_dict(poses.tip),
                    "bodies": [
                        {"x_mm": x, "point_mm": p, "rotation": T[:3, :3], "translation_mm": T[:3, 3]}
                        for x, p, T in zip(el.boundaries, points, poses.bodies, strict=True)
                    ],
                }
            )
            return
        for i, (x, p) in enumerate(zip(el.boundaries, points, strict=True)):
            click.echo(f"body {i}  at X = {x:4.1f} (mm) {_fmt(p)}")
        click.echo(f"tip               (mm) {_fmt(poses.tip_position)}")
        R = poses.tip_rotation
        for r in range(3):
            click.echo(f"        rotation       {_fmt(R[r], '{:8.4f}')}")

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
    @convex_override_option("the file's 'convex' key")
    @gravity_option
    @contact_option
    @element_option
    @uncertainty_options
    @json_option
    def sequence(
        steps_file: str,
        memory: Any,
        convex: Any,
        gravity_text: str | None,
        self_contact: bool,
        element_path: str | None,
        uncertainty: bool,
        samples: int,
        seed: int,
        as_json: bool,
    ) -> None:
        """Successive melting: run the [[step]] tables of STEPS_FILE (TOML) in order."""
        from ..io import read_sequence
        from ..sequences import MeltState, _states
        from ..uncertainty import propagate_sequence

        el0 = load_element(element_path) if element_path else None
        seq = read_sequence(steps_file, el0)
        el, steps, convex, memory = seq.element, seq.steps, convex or seq.convex, memory or seq.memory
        gravity = parse_gravity(gravity_text)
        spread = (
            propagate_sequence(
                el,
                steps,
                samples=samples,
                seed=seed,
                convex=convex,
                memory=memory,
                gravity=gravity,
                self_contact=self_contact,
            )  # fmt: skip
            if uncertainty
            else None
        )
        start = MeltState(el, convex=convex, memory=memory, gravity=gravity, self_contact=self_contact)
        states = list(_states(start, steps))
        state = states[-1]
        for before, after in itertools.pairwise(states):  # each step from the shape cooled before it
            warn_model_range(after.steps[-1].equilibrium, el, before.frozen)
        out = sequence_dict(state)
        rows = out["steps"]
        if spread is not None:
            for r, u in zip(rows, spread, strict=True):
                r.update(uncertainty_dict(u))
            out["tip_std_mm"] = spread[-1].tip_std
            out["uncertainty"] = rows[-1]["uncertainty"]
        if as_json:
            echo_json(out)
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
            click.echo(f"        {flags}; residual {float(r['residual_Nmm']):.2e} N·mm")
            click.echo(
                f"        loaded tip {_fmt(r['tip']['position'])} mm; "
                f"cooled and released shape {_fmt(r['bend_deg'], '{:8.3f}')} deg"
            )
            if spread is not None:
                u = spread[i - 1]
                click.echo(
                    f"        theta std {_fmt(np.degrees(u.theta_std), '{:8.3f}')} deg  "
                    f"tip std {_fmt(u.tip_std)} mm"
                )
        if spread is not None:
            click.echo(uncertainty_note(spread[-1]))
        click.echo(f"final tip {_fmt(pose_dict(state.tip)['position'])} mm")
