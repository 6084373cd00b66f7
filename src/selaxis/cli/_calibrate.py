"""CLI: ``selaxis calibrate`` (fit the element to measurements) and the ``--uncertainty`` options
shared by the other commands."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import click
import numpy as np

from .._errors import InputError
from ._common import SAMPLES, SEED, echo_json, element_option, json_option, load_element
from ._physics import convex_option

if TYPE_CHECKING:  # the fit and the spread are imported by the commands that use them
    from ..calibration import Calibration
    from ..uncertainty import Uncertainty


def uncertainty_options(f: Callable[..., Any], seed: bool = True) -> Callable[..., Any]:
    """``--uncertainty``, ``--samples`` and (unless the command has one) ``--seed``."""
    if seed:
        f = click.option(
            "--seed", type=SEED, default=0, show_default=True, help="Seed of the Monte Carlo samples."
        )(f)
    f = click.option("--samples", type=SAMPLES, default=2000, show_default=True, help="Monte Carlo samples.")(
        f
    )
    return click.option(
        "--uncertainty",
        is_flag=True,
        help="Propagate the element's stiffness standard deviations (Monte Carlo; linearised too).",
    )(f)


def _finite_or_none(values: Any) -> list[float | None] | float | None:
    """Lists for JSON: NaN (a reading not taken) and inf (undetermined) become null."""
    arr = np.asarray(values, dtype=float)
    return (
        [None if not math.isfinite(v) else float(v) for v in arr.ravel()]
        if arr.ndim
        else (None if not math.isfinite(float(arr)) else float(arr))
    )


def uncertainty_dict(u: Uncertainty, degrees: bool = True) -> dict:
    """The JSON keys of a propagated spread: ``theta_std_deg``, ``tip_std_mm``, percentiles."""
    conv = np.degrees if degrees else (lambda a: a)
    return {
        "theta_std_deg": conv(u.theta_std),
        "theta_mean_deg": conv(u.theta_mean),
        "theta_percentiles_deg": {
            f"{q:g}": conv(v) for q, v in zip(u.percentiles, u.theta_percentiles, strict=True)
        },
        "tip_std_mm": u.tip_std,
        "tip_mean_mm": u.tip_mean,
        "tip_percentiles_mm": {f"{q:g}": v for q, v in zip(u.percentiles, u.tip_percentiles, strict=True)},
        "uncertainty": {
            "method": u.method,
            "samples": u.samples,
            "seed": u.seed,
            "parameters": list(u.parameters),
            "parameter_std": np.sqrt(np.diag(u.covariance)),
            "theta_std_linear_deg": conv(u.theta_std_linear),
            "tip_std_linear_mm": u.tip_std_linear,
            "linear_difference": u.linear_difference,
        },
    }


def uncertainty_note(u: Uncertainty) -> str:
    """One line saying which estimate is shown and how the other compares."""
    spread = ", ".join(
        f"{n} ±{s:g}" for n, s in zip(u.parameters, np.sqrt(np.diag(u.covariance)), strict=True)
    )
    head = (
        f"uncertainty: Monte Carlo, {u.samples} samples (seed {u.seed})"
        if u.method == "monte-carlo"
        else ("uncertainty: linearised (central differences)")
    )
    if u.linear_difference is not None:
        verdict = "agrees" if u.linear_accurate else "does NOT agree (nonlinear here)"
        head += f"; the linearised estimate {verdict}, largest difference {100 * u.linear_difference:.0f} %"
    return f"{head}; stiffness spread (N·mm/rad): {spread or 'none'}"


def _print_calibration(cal: Calibration, source: str) -> None:
    sig = (
        "sigmas from the file"
        if cal.absolute_sigma
        else "sigmas as relative weights, std scaled by the residuals"
    )
    click.echo(
        f"calibrated from {source}: {cal.n_measurements} measurements, {cal.n_readings} readings ({sig})"
    )
    click.echo(f"{'parameter':<22}{'value':>10}{'std':>10}{'start':>10}")
    for n in cal.names:
        std = f"{cal.std[n]:10.3f}" if cal.identifiable[n] else f"{'-':>10}"
        note = "" if cal.identifiable[n] else "  not determined by the data (kept)"
        click.echo(f"{n:<22}{cal.parameters[n]:10.3f}{std}{cal.initial[n]:10.3f}{note}")
    parts = []
    if cal.rms_residual_deg is not None:
        parts.append(f"{cal.rms_residual_deg:.3f} deg (angles)")
    if cal.rms_residual_mm is not None:
        parts.append(f"{cal.rms_residual_mm:.3f} mm (tip)")
    dof = cal.n_readings - sum(cal.identifiable.values())
    click.echo(f"RMS residual {', '.join(parts)}; chi-square {cal.chi2:.1f} for {dof} degrees of freedom")
    n = cal.residuals.shape[1] - 3
    click.echo("residuals, predicted - measured (deg per joint | mm per tip coordinate; - not measured):")
    for line, row in zip(cal.lines, cal.residuals, strict=True):
        cells = ["-" if not math.isfinite(v) else f"{v:+.2f}" for v in row]
        angles, tip = " ".join(f"{c:>6}" for c in cells[:n]), " ".join(f"{c:>6}" for c in cells[n:])
        click.echo(f"  line {int(line):>3}: {angles} | {tip}")


def register(group: click.Group) -> None:
    """Add ``calibrate`` to ``group``."""

    @group.command(name="calibrate")
    @click.argument("measurements", type=click.Path(dir_okay=False))
    @click.option(
        "--fit",
        default=None,
        help="Parameters to fit, comma-separated (default: every stiffness: the fold-line names and "
        "solid; also 'tendon offset', 'segment length').",
    )
    @click.option("-o", "--output", default=None, help="Write the calibrated element (TOML).")
    @convex_option
    @element_option
    @json_option
    def calibrate_command(
        measurements: str,
        fit: str | None,
        output: str | None,
        convex: Any,
        element_path: str | None,
        as_json: bool,
    ) -> None:
        """Fit the element's stiffnesses to the measured equilibria in MEASUREMENTS (CSV)."""
        from pathlib import Path

        from .._parameters import GEOMETRY
        from ..calibration import calibrate
        from ..io import element_to_toml

        el = load_element(element_path)
        names = None
        if fit is not None:
            names = [p.strip() for p in fit.split(",") if p.strip()]
            if not names:
                raise InputError(f"--fit: give parameter names separated by commas, got {fit!r}")
        if output is not None and Path(output).suffix.lower() != ".toml":
            raise InputError(f"-o/--output: {output!r} must end in .toml")
        cal = calibrate(el, measurements, fit=names, convex=convex)
        if output is not None:
            out = Path(output)
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_text(element_to_toml(cal.element), encoding="utf-8")
        if as_json:
            echo_json(
                {
                    "parameters": {
                        n: {
                            "value": cal.parameters[n],
                            "std": _finite_or_none(cal.std[n]),
                            "identifiable": cal.identifiable[n],
                            "initial": cal.initial[n],
                            "unit": "mm" if n in GEOMETRY else "N·mm/rad",
                        }
                        for n in cal.names
                    },
                    "rms_residual_deg": cal.rms_residual_deg,
                    "rms_residual_mm": cal.rms_residual_mm,
                    "n_measurements": cal.n_measurements,
                    "n_readings": cal.n_readings,
                    "chi2": cal.chi2,
                    "absolute_sigma": cal.absolute_sigma,
                    "converged": cal.converged,
                    "covariance": [_finite_or_none(r) for r in cal.covariance],
                    "residuals": [
                        {
                            "line": int(line),
                            "theta_deg": _finite_or_none(row[:-3]),
                            "tip_mm": _finite_or_none(row[-3:]),
                        }
                        for line, row in zip(cal.lines, cal.residuals, strict=True)
                    ],
                }
            )
        else:
            _print_calibration(cal, measurements)
            if output is not None:
                click.echo(f"wrote {output} (use it with --element {output})")
