"""Option parsing shared by the CLI commands."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import click
import numpy as np

from .._errors import InputError
from ..geometry import Element, as_axes

if TYPE_CHECKING:  # pathlib is imported by the commands that write files
    from pathlib import Path


def parse_list(
    text: str, name: str, kind: type = float, count: int | None = None, items: str = "numbers"
) -> list[Any]:
    """Parse ``"1,0,3"`` into a list; a bad item is one clear error naming the option.

    ``name`` is the option as the user sees it, with its unit in parentheses; with ``count``, a
    list of another length is the error "``--option`` needs ``count`` ``items``, got n".
    """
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
    if count is not None and len(out) != count:
        raise InputError(f"{name.split(' (')[0]} needs {count} {items}, got {len(out)}")
    return out


def parse_axes(text: str, el: Element) -> np.ndarray:
    """``--axes``: one axis index per segment (0 = solid), checked as the library checks them."""
    return as_axes(el, np.array(parse_list(text, "--axes", int)), name="--axes")


def parse_forces(text: str, el: Element) -> np.ndarray:
    """``--forces``: one tension per tendon, N, checked as the library checks them, named so."""
    from .._arrays import as_forces

    f = np.array(parse_list(text, "--forces", count=el.n_tendons, items="tensions (N)"))
    return as_forces(f, el.n_tendons, "--forces")


def load_element(path: str | None) -> Element:
    """The element of ``--element FILE``, or the default element."""
    if path is not None and not path.strip():
        raise InputError("--element must name a file (TOML), got ''")
    return Element.default() if path is None else Element.from_toml(path)


def element_option(f: Callable[..., Any]) -> Callable[..., Any]:
    return click.option(
        "--element",
        "element_path",
        type=click.Path(dir_okay=False),
        default=None,
        help="Element design (TOML); default: the paper's 3-segment element.",
    )(f)


def json_option(f: Callable[..., Any]) -> Callable[..., Any]:
    return click.option(
        "--json", "as_json", is_flag=True, help="Print one JSON object (units in its 'units' block)."
    )(f)


class PositiveNumber(click.ParamType):
    """A finite number > 0 in ``unit``; click names the option in the one-line error."""

    name = "number"

    def __init__(self, unit: str) -> None:
        self.unit = unit

    def __repr__(self) -> str:
        return f"PositiveNumber({self.unit!r})"

    def convert(self, value: Any, param: Any, ctx: Any) -> float:
        try:
            v = float(value)
        except (TypeError, ValueError):
            self.fail(f"{value!r} is not a number ({self.unit})", param, ctx)
        if not (math.isfinite(v) and v > 0):
            self.fail(f"{value!r} is not a positive finite number ({self.unit})", param, ctx)
        return v


#: Whole numbers of at least 1 (steps, force levels, paths) and of at least 2 (Monte Carlo samples).
COUNT = click.IntRange(min=1)
SAMPLES = click.IntRange(min=2, max=1_000_000)
#: ``--frames`` of every animation: 2 to 500 frames.
FRAMES = click.IntRange(2, 500)
#: ``--seed`` of every command: a whole number >= 0 (NumPy's generators take no negative seed).
SEED = click.IntRange(min=0)


#: Default of ``--force-max`` on every command: the largest tendon tension searched or drawn, N.
FORCE_MAX_N = 20.0

#: Default and range of ``--dpi`` on every command that draws: a resolution a paper can use.
DEFAULT_DPI = 150
DPI_RANGE = click.IntRange(20, 600)


def force_max_option(f: Callable[..., Any]) -> Callable[..., Any]:
    """``--force-max N``: one option, one default on every command."""
    return click.option(
        "--force-max",
        type=PositiveNumber("N"),
        default=FORCE_MAX_N,
        show_default=True,
        help="Largest tendon tension, N.",
    )(f)


def dpi_option(f: Callable[..., Any]) -> Callable[..., Any]:
    """``--dpi``: one default and one range on every command that writes a figure or animation."""
    return click.option(
        "--dpi", type=DPI_RANGE, default=DEFAULT_DPI, show_default=True, help="Resolution, dots per inch."
    )(f)


#: The JSON units scheme of every command: a key names its unit by a suffix (``theta_deg``,
#: ``tip_mm``, ``time_s``) or is listed here; the printed object's ``units`` block repeats the unit of
#: every key it holds, so a reader never guesses.  Keys absent from both are dimensionless (counts,
#: flags, names, indices, rotation matrices); a group named with a unit (``limits_deg``) gives it to
#: its members, and a fitted parameter states its own ``unit`` beside its value.
UNITS = {
    "forces": "N",
    "forces_nonneg": "N",
    "forces_std": "N",
    "total_force": "N",
    "force_max": "N",
    "position": "mm",
    "residual": "N·mm",
    "residual_ls": "N·mm",
    "energy": "N·mm",
    "theta_rad": "rad",
    "tol": "mm",
    "covariance": "products of the parameters' units",
}

_SUFFIX_UNITS = {
    "_deg": "deg",
    "_rad": "rad",
    "_mm": "mm",
    "_N": "N",
    "_nmm": "N·mm",
    "_Nmm": "N·mm",
    "_s": "s",
    "_m_s2": "m/s^2",
    "_px": "px",
    "_mm3": "mm^3",
}


def unit_of(key: str) -> str | None:
    """The unit of a JSON key under the scheme above, or None (dimensionless)."""
    if key in UNITS:
        return UNITS[key]
    for suffix in sorted(_SUFFIX_UNITS, key=len, reverse=True):
        if key.endswith(suffix):
            return _SUFFIX_UNITS[suffix]
    return None


def units_block(obj: Any) -> dict[str, str]:
    """``{key: unit}`` for every key with a unit anywhere in ``obj`` (sorted by key)."""
    found: dict[str, str] = {}

    def walk(v: Any) -> None:
        if isinstance(v, dict):
            for k, x in v.items():
                u = unit_of(str(k))
                if u is not None:
                    found[str(k)] = u
                walk(x)
        elif isinstance(v, (list, tuple)):
            for x in v:
                walk(x)

    walk(obj)
    return dict(sorted(found.items()))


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


def _finite_json(value: Any) -> Any:
    """``value`` (of :func:`to_jsonable`) with every non-finite float as null: JSON has no
    Infinity or NaN (Python's json writes them, and strict readers refuse the result)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite_json(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite_json(v) for v in value]
    return value


def echo_json(obj: dict[str, Any]) -> None:
    """Print ``obj`` as one JSON object with its ``units`` block (the scheme of :data:`UNITS`);
    a number that is not finite (an error of an unreachable target, say) is null."""
    data = _finite_json(to_jsonable(obj))
    click.echo(json.dumps({**data, "units": units_block(data)}, indent=2, allow_nan=False))


def pose_dict(T: np.ndarray) -> dict[str, Any]:
    return {"position": T[:3, 3], "rotation": T[:3, :3]}


#: Figure formats matplotlib writes, chosen by the file extension.
FIGURE_FORMATS = (".png", ".svg", ".pdf")


def output_path(path: str, allowed: tuple[str, ...], option: str = "--output") -> Path:
    from pathlib import Path

    out = Path(path)
    if out.suffix.lower() not in allowed:
        raise InputError(f"{option}: {path!r} must end in {', '.join(allowed)} (the format is taken from it)")
    if out.is_dir():
        raise InputError(f"{option}: {path!r} is a folder, not a file")
    # Checked before the work, not when it is written at the end of a long search: a folder on
    # the way that is a file.
    for parent in out.parents:
        if parent.exists():
            if not parent.is_dir():
                raise InputError(f"{option}: {str(parent)!r} is a file, not a folder")
            break
    return out


def save_animation(anim: Any, fig: Any, out: Path, fps: int, dpi: int) -> None:
    """Write an animation as a GIF (creating its folder; through a temporary file beside it, so a
    failed write never leaves half a GIF), then close its figure."""
    import os

    import matplotlib.pyplot as plt
    from matplotlib.animation import PillowWriter

    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.stem}.tmp{out.suffix}")
    anim.save(tmp, writer=PillowWriter(fps=fps), dpi=dpi)
    plt.close(fig)
    os.replace(tmp, out)


def save_figure(fig: Any, out: Path, dpi: int) -> None:
    """Write a figure (creating its folder), then close it."""
    import matplotlib.pyplot as plt

    out.parent.mkdir(parents=True, exist_ok=True)
    if out.suffix.lower() != ".png":
        fig.savefig(out, dpi=dpi, bbox_inches="tight")
        plt.close(fig)
        return
    import io

    from PIL import Image

    # The pixels go to the palette step through an uncompressed TIFF in memory (the same RGBA
    # pixels a full-colour PNG would hold, without compressing them into a file and reading
    # them back).
    buf = io.BytesIO()
    fig.savefig(buf, format="tiff", dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    buf.seek(0)
    # A 256-colour palette keeps the flat-shaded figures sharp at a third of the size.
    with Image.open(buf) as im:
        small = im.convert("RGB").quantize(256, dither=Image.Dither.NONE)
    small.save(out, optimize=True)
