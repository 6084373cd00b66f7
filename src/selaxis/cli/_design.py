"""CLI command ``design`` (element design for a task) and the shared ``--workers/--scheduler`` options."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING

import click
import numpy as np

from ._common import (
    FIGURE_FORMATS,
    SEED,
    dpi_option,
    echo_json,
    element_option,
    json_option,
    load_element,
    output_path,
    save_figure,
)
from ._workspace import _ProgressBar, cluster_options, plan_dict, step_lines

if TYPE_CHECKING:  # the design search is imported by the command
    from ..design import DesignResult, Task


def result_dict(res: DesignResult, task: Task) -> dict:
    """The design result as plain data (what ``selaxis design --json`` prints)."""
    best = res.best
    return {
        "variables": best.variables,
        "objective": best.objective,
        "all_reached": best.all_reached,
        "tolerance_mm": task.tolerance_mm,
        "targets": [
            {"error_mm": float(e), "reached": bool(r), "plan": plan_dict(p)}
            for e, r, p in zip(best.errors_mm, best.reached, best.plans, strict=True)
        ],
        "n_evaluations": res.n_evaluations,
        "wall_s": res.seconds,
        "evaluations_per_second": res.evaluations_per_second,
        "message": res.message,
        "pareto": [
            {
                "variables": e.variables,
                "mean_error_mm": float(np.mean(e.errors_mm)),
                "max_force_N": e.max_force,
            }
            for e in res.pareto
        ],
        "history": [{"variables": e.variables, "objective": e.objective} for e in res.history],
    }


def _echo_text(res: DesignResult, task: Task) -> None:
    best = res.best
    click.echo("best design: " + ", ".join(f"{n} = {v:.4g}" for n, v in best.variables.items()))
    el = best.element
    for i, (p, err, ok) in enumerate(zip(best.plans, best.errors_mm, best.reached, strict=True), 1):
        target = ", ".join(f"{v:.3f}" for v in p.target)
        click.echo(f"target {i} ({target}) mm: {err:.3f} mm, {'reached' if ok else 'missed'}")
        for line in step_lines(el, p):
            click.echo(f"  {line}")
    click.echo(
        f"{res.n_evaluations} designs scored in {res.seconds:.1f} s "
        f"({res.evaluations_per_second:.2f} per second); {res.message}"
    )
    click.echo(
        f"all targets reached (within {task.tolerance_mm:g} mm): {'yes' if best.all_reached else 'no'}"
    )


def register(group: click.Group) -> None:
    """Add the design command to ``group``."""

    @group.command(name="design")
    @click.argument("task_path", metavar="TASK.toml", type=click.Path(dir_okay=False))
    @click.option("--budget", type=int, default=200, show_default=True, help="Most designs scored.")
    @click.option("--seed", type=SEED, default=0, show_default=True, help="Seed of the search.")
    @click.option(
        "-o",
        "--output",
        type=click.Path(dir_okay=False),
        default=None,
        help="Write the best element as TOML (loads with --element).",
    )
    @click.option(
        "--plot",
        type=click.Path(dir_okay=False),
        default=None,
        help="Figure of the search and the best design's reach: .png, .svg or .pdf.",
    )
    @cluster_options
    @element_option
    @json_option
    @dpi_option
    def design_command(
        task_path: str,
        budget: int,
        seed: int,
        output: str | None,
        plot: str | None,
        workers: int | None,
        scheduler: str | None,
        element_path: str | None,
        as_json: bool,
        dpi: int,
    ) -> None:
        """Choose fold-line angle, segment lengths, tendon offset and segment count for a task file.

        Exit status 1 when the best design found misses a target.
        """
        from .._distributed import cluster_client
        from ..design import Task, design_element, design_figure
        from ..io import element_to_toml

        out_toml = None if output is None else output_path(output, (".toml",))
        out_plot = None if plot is None else output_path(plot, FIGURE_FORMATS, "--plot")
        task = Task.from_toml(task_path)
        base = load_element(element_path)
        bar = _ProgressBar("design search", start_from=0)
        try:
            with cluster_client(workers, scheduler) as client:
                res = design_element(task, base, budget=budget, seed=seed, client=client, progress=bar)
        finally:
            bar.close()
        if out_toml is not None:
            out_toml.parent.mkdir(parents=True, exist_ok=True)
            Path(out_toml).write_text(element_to_toml(res.best.element), encoding="utf-8")
        if out_plot is not None:
            import matplotlib

            matplotlib.use("Agg")
            save_figure(design_figure(res), out_plot, dpi)
        if as_json:
            out = result_dict(res, task)
            if output:
                out["element_file"] = output
            echo_json(out)
        else:
            _echo_text(res, task)
            if output:
                click.echo(f"best element written to {output}")
            if plot:
                click.echo(f"figure written to {plot}")
        if not res.best.all_reached:
            sys.exit(1)
