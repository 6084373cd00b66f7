"""Reading and writing element designs and melt sequences as TOML (formats in ``examples/``).

The file edge of the library: :func:`read_element` / :func:`write_element` for designs,
:func:`read_sequence` for a melt sequence's ``[[step]]`` tables. Messages name the file and the
offending key; degrees appear only here and at the CLI. This module depends on
:mod:`selaxis.geometry`, not the other way round (``Element.from_toml`` imports it when called).
"""

from __future__ import annotations

import json
import math
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ._arrays import as_forces
from ._errors import ElementFileError, InputError
from .geometry import (
    Element,
    FoldLine,
    Tendon,
    _check_element,
    _default_candidates,
    as_axes,
    axes_from_melted,
)

__all__ = [
    "SequenceFile",
    "element_from_dict",
    "element_to_toml",
    "read_element",
    "read_sequence",
    "read_toml",
    "write_element",
]

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

_ELEMENT_KEYS = {
    "name",
    "width",
    "thickness",
    "density",
    "solid_validity_deg",
    "segment_lengths",
    "solid_stiffness",
    "solid_stiffness_std",
    "axis",
    "segment",
    "tendon",
}
_AXIS_KEYS = {"name", "angle_deg", "stiffness", "stiffness_std"}
_SEGMENT_KEYS = {"length", "solid_stiffness", "solid_stiffness_std", "axis"}
_TENDON_KEYS = {"name", "y", "z", "fixation_x"}


def _file_path(
    path: object, error: type[InputError] = ElementFileError, name: str = "path", what: str = "a file name"
) -> Path:
    """``path`` (a str or an ``os.PathLike``) as a Path; anything else raises ``error`` saying
    that ``name`` must be ``what`` (``Path(None)`` would raise a TypeError, ``Path(5)`` too)."""
    if not isinstance(path, (str, os.PathLike)):
        raise error(f"{name} must be {what}, got {path!r}")
    return Path(path)


def _read_text(path: object, error: type[InputError] = ElementFileError) -> tuple[Path, str]:
    """The file ``path`` and its text, read as UTF-8: the one reader of the library's text files
    (designs, sequences, tasks, measurements, force profiles). A name that is no file name, a
    missing file, one that cannot be read (a folder, no permission) or text that is not UTF-8
    raise ``error`` naming the file."""
    p = _file_path(path, error)
    try:
        with p.open(encoding="utf-8", newline="") as fh:  # the line ends as written (csv, TOML)
            return p, fh.read()
    except FileNotFoundError:
        raise error(f"{p}: no such file") from None
    except OSError as exc:
        raise error(f"{p}: cannot be read ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise error(f"{p}: not UTF-8 text (byte {exc.start}); the file must be UTF-8") from None


def read_toml(path: str | Path) -> dict[str, Any]:
    p, text = _read_text(path)  # TOML is UTF-8 (TOML 1.0, "Spec")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ElementFileError(f"{p}: not valid TOML ({exc})") from None
    except RecursionError:  # arrays or tables nested thousands deep: not a design or a sequence
        raise ElementFileError(f"{p}: nested too deeply to be read as TOML") from None


def _check_keys(where: str, table: Any, allowed: set[str]) -> dict[str, Any]:
    if not isinstance(table, dict):
        raise ElementFileError(f"{where} must be a table, got {type(table).__name__}")
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise ElementFileError(f"{where}: unknown key {unknown[0]!r}; allowed: {', '.join(sorted(allowed))}")
    return table


def _axes_list(where: str, items: Any) -> tuple[FoldLine, ...]:
    if not isinstance(items, list) or not items:
        raise ElementFileError(f"{where} must be a non-empty array of tables")
    out = []
    for i, item in enumerate(items):
        key = f"{where}[{i}]"
        _check_keys(key, item, _AXIS_KEYS)
        for req in ("angle_deg", "stiffness"):
            if req not in item:
                raise ElementFileError(f"{key}: missing key {req!r}")
        try:
            out.append(
                FoldLine.from_degrees(
                    item["angle_deg"],
                    item["stiffness"],
                    str(item.get("name", "")),
                    item.get("stiffness_std", 0.0),
                )
            )
        except InputError as exc:
            raise ElementFileError(f"{key}: {exc}") from None
    return tuple(out)


def element_from_dict(data: dict[str, Any], source: str = "element") -> Element:
    """Build an :class:`Element` from the parsed TOML tables (see ``examples/element.toml``)."""
    _check_keys(source, data, _ELEMENT_KEYS)
    shared_axes = _axes_list(f"{source}: axis", data["axis"]) if "axis" in data else None
    width = data.get("width", 20.0)

    def default_axes(length: Any) -> tuple[FoldLine, ...]:
        # Without an [[axis]] list each segment gets the paper's three, diagonals corner to corner.
        if shared_axes is not None:
            return shared_axes
        try:
            return _default_candidates(float(length), float(width))
        except (TypeError, ValueError):
            return _default_candidates()  # the Element check then names the bad value

    solid_default = data.get("solid_stiffness", 115.0)
    solid_std_default = data.get("solid_stiffness_std", 11.0 if "solid_stiffness" not in data else 0.0)
    if "segment" in data and "segment_lengths" in data:
        raise ElementFileError(f"{source}: give either 'segment_lengths' or [[segment]] tables, not both")
    if "segment" in data:
        segs = data["segment"]
        if not isinstance(segs, list) or not segs:
            raise ElementFileError(f"{source}: 'segment' must be an array of tables ([[segment]])")
        lengths, cands, solids, solid_stds = [], [], [], []
        for i, seg in enumerate(segs):
            key = f"{source}: segment[{i}]"
            _check_keys(key, seg, _SEGMENT_KEYS)
            if "length" not in seg:
                raise ElementFileError(f"{key}: missing key 'length'")
            lengths.append(seg["length"])
            cands.append(
                _axes_list(f"{key}.axis", seg["axis"]) if "axis" in seg else default_axes(seg["length"])
            )
            solids.append(seg.get("solid_stiffness", solid_default))
            solid_stds.append(
                seg.get("solid_stiffness_std", 0.0 if "solid_stiffness" in seg else solid_std_default)
            )
    else:
        lengths = data.get("segment_lengths", [20.0, 20.0, 20.0])
        if not isinstance(lengths, list) or not lengths:
            raise ElementFileError(f"{source}: 'segment_lengths' must be a non-empty array of numbers (mm)")
        cands = [default_axes(x) for x in lengths]
        solids = [solid_default] * len(lengths)
        solid_stds = [solid_std_default] * len(lengths)
    if isinstance(solid_std_default, list):
        if len(solid_std_default) != len(lengths):
            raise ElementFileError(
                f"{source}: 'solid_stiffness_std' has {len(solid_std_default)} values for "
                f"{len(lengths)} segments"
            )
        solid_stds = list(solid_std_default)
    if isinstance(solid_default, list):
        if len(solid_default) != len(lengths):
            raise ElementFileError(
                f"{source}: 'solid_stiffness' has {len(solid_default)} values for {len(lengths)} segments"
            )
        solids = list(solid_default)
    tendons = []
    if not isinstance(data.get("tendon", []), list):
        raise ElementFileError(f"{source}: 'tendon' must be an array of tables ([[tendon]])")
    for i, t in enumerate(data.get("tendon", [])):
        key = f"{source}: tendon[{i}]"
        _check_keys(key, t, _TENDON_KEYS)
        if "z" not in t:
            raise ElementFileError(f"{key}: missing key 'z' (offset from the mid-plane, mm)")
        try:
            fx = t.get("fixation_x")
            tendons.append(
                Tendon(t.get("y", 0.0), t["z"], None if fx is None else tuple(fx), str(t.get("name", "")))
            )
        except (InputError, TypeError) as exc:
            raise ElementFileError(f"{key}: {exc}") from None
    if not tendons:
        tendons = [Tendon(0.0, 2.5, name="upper"), Tendon(0.0, -2.5, name="lower")]
    try:
        return Element(
            segment_lengths=tuple(lengths),
            width=width,
            candidates=tuple(cands),
            solid_stiffness=tuple(solids),
            tendons=tuple(tendons),
            thickness=data.get("thickness", 2 * max(abs(t.z) for t in tendons)),
            name=str(data.get("name", "")),
            solid_stiffness_std=tuple(solid_stds),
            density=data.get("density", 1100.0),
            solid_validity=_degrees_to_rad(source, data, "solid_validity_deg", 10.0),
        )
    except InputError as exc:
        raise ElementFileError(f"{source}: {exc}") from None


def _degrees_to_rad(source: str, data: dict[str, Any], key: str, default: float) -> float:
    value = data.get(key, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ElementFileError(f"{source}: {key!r} must be a number (degrees), got {value!r}")
    return math.radians(value)


def read_element(path: str | Path) -> Element:
    """Load an element design from a TOML file (raises ``ElementFileError`` naming the file and key)."""
    return element_from_dict(read_toml(path), str(path))


#: The name this reader had before :mod:`selaxis.io` was public.
element_from_toml = read_element


def write_element(element: Element, path: str | Path) -> Path:
    """Write ``element`` as a TOML design that :func:`read_element` reads back equal; return the path.

    The folder is created if needed; the file is UTF-8.
    """
    text = element_to_toml(element)
    out = _file_path(path)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text, encoding="utf-8")
    except OSError as exc:  # a folder of that name, a read-only place, a file where a folder goes
        raise ElementFileError(f"{out}: cannot be written ({exc.strerror})") from None
    return out


@dataclass(frozen=True)
class SequenceFile:
    """A melt sequence read from TOML: the element, its ``(axes, forces)`` steps, the convex span
    model and the memory model of cooled joints (``MeltState``)."""

    element: Element
    steps: list
    convex: str
    memory: str


def read_sequence(path: str | Path, element: Element | None = None) -> SequenceFile:
    """Read a melt sequence file.

    The file may name an element file (``element = "file.toml"``, relative to the sequence file)
    or hold an ``[element]`` table; otherwise ``element`` (or the default element) is used. Each
    ``[[step]]`` gives ``axes = [...]`` (one index per segment) or ``melt = [[segment, axis], ...]``
    (segments from 1) and ``forces = [...]`` in N. ``convex = "wrap" | "arc" | "chord"`` (default
    "wrap") and ``memory = "reference" | "cast"`` (cooled joints' memory, ``MeltState``) are
    optional.
    """
    data = read_toml(path)
    src = str(path)
    _check_keys(src, data, {"element", "step", "convex", "memory"})
    el = element
    if "element" in data and element is not None:
        raise ElementFileError(f"{src}: names its own element; do not also give one (--element)")
    if "element" in data:
        spec = data["element"]
        if isinstance(spec, str):
            el = element_from_toml(Path(path).parent / spec)
        else:
            el = element_from_dict(spec, f"{src}: [element]")
    if el is None:
        el = Element.default()
    steps = data.get("step")
    if not isinstance(steps, list) or not steps:
        raise ElementFileError(f"{src}: needs at least one [[step]] table")
    out = []
    for i, st in enumerate(steps):
        key = f"{src}: step {i + 1}"  # 1-based, as the output numbers the steps
        _check_keys(key, st, {"axes", "melt", "forces", "name"})
        if ("axes" in st) == ("melt" in st):
            raise ElementFileError(f"{key}: give exactly one of 'axes' or 'melt'")
        if "forces" not in st:
            raise ElementFileError(f"{key}: missing key 'forces' (N, one per tendon)")
        try:
            axes = np.asarray(st["axes"]) if "axes" in st else axes_from_melted(el, st["melt"])
            ax, f = as_axes(el, axes), as_forces(st["forces"], el.n_tendons)
            if ax.ndim != 1 or f.ndim != 1:
                raise InputError(
                    f"a step is one case: axes ({el.n_segments},) and forces ({el.n_tendons},), "
                    f"got shapes {ax.shape} and {f.shape}"
                )
            out.append((ax, f))
        except InputError as exc:
            raise ElementFileError(f"{key}: {exc}") from None
    convex = data.get("convex", "wrap")
    if convex not in ("wrap", "arc", "chord"):
        raise ElementFileError(f'{src}: \'convex\' must be "wrap", "arc" or "chord", got {convex!r}')
    memory = data.get("memory", "reference")
    if memory not in ("reference", "cast"):
        raise ElementFileError(f'{src}: \'memory\' must be "reference" or "cast", got {memory!r}')
    return SequenceFile(el, out, convex, memory)


def _toml_value(value: Any) -> str:
    """A TOML literal for a number, string or list of those (floats at full precision)."""
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)  # JSON string escapes are valid TOML
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return repr(float(value))


def element_to_toml(element: Element) -> str:
    """The TOML text of an element design, readable by :func:`element_from_toml`.

    Every segment is written as a ``[[segment]]`` table with its own fold lines, so designs that
    differ per segment (a calibrated element) round-trip; stiffness standard deviations included.
    """
    _check_element(element)
    lines = [
        "# Element design written by selaxis (mm, N, N·mm/rad; angles in degrees).",
        f"name = {_toml_value(element.name)}",
        f"width = {_toml_value(element.width)}",
        f"thickness = {_toml_value(element.thickness)}",
        f"density = {_toml_value(element.density)}",  # kg/m^3
        f"solid_validity_deg = {_toml_value(math.degrees(element.solid_validity))}",
    ]
    stds = element.solid_stiffness_std or (0.0,) * element.n_segments
    for i, group in enumerate(element.candidates):
        lines += [
            "",
            "[[segment]]",
            f"length = {_toml_value(element.segment_lengths[i])}",
            f"solid_stiffness = {_toml_value(element.solid_stiffness[i])}",
            f"solid_stiffness_std = {_toml_value(stds[i])}",
            "axis = [",
        ]
        for fl in group:
            lines.append(
                f"  {{ name = {_toml_value(fl.name)}, angle_deg = {_toml_value(np.degrees(fl.angle))}, "
                f"stiffness = {_toml_value(fl.stiffness)}, "
                f"stiffness_std = {_toml_value(fl.stiffness_std)} }},"
            )
        lines.append("]")
    for t in element.tendons:
        lines += [
            "",
            "[[tendon]]",
            f"name = {_toml_value(t.name)}",
            f"y = {_toml_value(t.y)}",
            f"z = {_toml_value(t.z)}",
        ]
        if t.fixation_x is not None:
            lines.append(f"fixation_x = {_toml_value(list(t.fixation_x))}")
    return "\n".join(lines) + "\n"
