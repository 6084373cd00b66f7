"""CLI options of the physics beyond the paper: the convex-side model and gravity."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import click

from ..tendons import CONVEX_MODELS
from ._common import parse_list

_CONVEX_HELP = "Tendon on the convex side of a fold: geodesic wrap, the paper's arc, or straight chord."


def convex_option(f: Callable[..., Any]) -> Callable[..., Any]:
    """``--convex {wrap,arc,chord}``: the convex-side span model (default the geodesic wrap)."""
    return click.option(
        "--convex",
        type=click.Choice(list(CONVEX_MODELS)),
        default=CONVEX_MODELS[0],
        show_default=True,
        help=_CONVEX_HELP,
    )(f)


def convex_override_option(source: str) -> Callable[[Callable[..., Any]], Callable[..., Any]]:
    """``--convex`` with the same choices, whose default is taken from ``source`` (a file)."""

    def deco(f: Callable[..., Any]) -> Callable[..., Any]:
        return click.option(
            "--convex",
            type=click.Choice(list(CONVEX_MODELS)),
            default=None,
            help=f"{_CONVEX_HELP} Default: {source}, else wrap.",
        )(f)

    return deco


def gravity_option(f: Callable[..., Any]) -> Callable[..., Any]:
    """``--gravity GX,GY,GZ`` in m/s^2 (base frame); absent: the paper's weightless model."""
    return click.option(
        "--gravity",
        "gravity_text",
        default=None,
        metavar="GX,GY,GZ",
        help="Gravity in the base frame, m/s^2, e.g. 0,0,-9.81 (strip flat, upper face up).",
    )(f)


def contact_option(f: Callable[..., Any]) -> Callable[..., Any]:
    """``--self-contact/--no-self-contact``: bodies are slabs that must not interpenetrate (on by
    default; ``--no-self-contact`` is the paper's model)."""
    return click.option(
        "--self-contact/--no-self-contact",
        default=True,
        show_default=True,
        help="Bodies are slabs of the element's thickness that must not interpenetrate: a shape "
        "that would is its contact-limited equilibrium. --no-self-contact: the paper's model, "
        "where bodies may pass through each other.",
    )(f)


def touching_pairs(touching: Any) -> list[list[int]] | None:
    """The touching body pairs (a, b), a < b, of one case, or None when not checked."""
    import numpy as np

    return None if touching is None else np.argwhere(np.triu(touching)).tolist()


def parse_gravity(text: str | None) -> tuple[float, float, float] | None:
    if text is None:
        return None
    values = parse_list(text, "--gravity (m/s^2)", count=3, items="components GX,GY,GZ in m/s^2")
    return (values[0], values[1], values[2])
