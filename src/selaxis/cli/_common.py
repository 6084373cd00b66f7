"""Option parsing shared by the CLI commands."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import click
import numpy as np

from .._errors import InputError
from ..geometry import Element


def parse_list(text: str, name: str, kind: type = float) -> list[Any]:
    """Parse ``"1,0,3"`` into a list; a bad item is one clear error naming the option."""
    parts = [p.strip() for p in text.split(",")] if text.strip() else []
    out = []
    for p in parts:
        try:
            v = kind(p)
        except ValueError:
            raise InputError(
                f"{name}: {p!r} is not a {'whole number' if kind is int else 'number'}"
            ) from None
        if kind is float and not math.isfinite(v):
            raise InputError(f"{name}: {p!r} is not finite")
        out.append(v)
    if not out:
        raise InputError(f"{name}: give a comma-separated list, got {text!r}")
    return out


def load_element(path: str | None) -> Element:
    """The element of ``--element FILE``, or the default element."""
    return Element.default() if path is None else Element.from_toml(path)


def element_option(f):
    return click.option(
        "--element",
        "element_path",
        type=click.Path(dir_okay=False),
        default=None,
        help="Element design (TOML); default: the paper's 3-segment element.",
    )(f)


def json_option(f):
    return click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")(f)


def to_jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.bool_,)):
        return bool(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating,)):
        return float(value)
    if isinstance(value, dict):
        return {k: to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    return value


def echo_json(obj: dict[str, Any]) -> None:
    click.echo(json.dumps(to_jsonable(obj), indent=2))


def pose_dict(T: np.ndarray) -> dict[str, Any]:
    return {"position": T[:3, 3], "rotation": T[:3, :3]}


#: Figure formats matplotlib writes, chosen by the file extension.
FIGURE_FORMATS = (".png", ".svg", ".pdf")


def output_path(path: str, allowed: tuple[str, ...], option: str = "--output") -> Path:
    out = Path(path)
    if out.suffix.lower() not in allowed:
        raise InputError(f"{option}: {path!r} must end in {', '.join(allowed)} (the format is taken from it)")
    return out


def save_figure(fig: Any, out: Path, dpi: int) -> None:
    """Write a figure (creating its folder), then close it."""
    import matplotlib.pyplot as plt

    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    if out.suffix.lower() == ".png":
        # A 256-colour palette keeps the flat-shaded figures sharp at a third of the size.
        from PIL import Image

        with Image.open(out) as im:
            small = im.convert("RGB").quantize(256, dither=Image.Dither.NONE)
        small.save(out, optimize=True)
