"""Named model parameters of an element: the stiffnesses (and optionally geometry) that calibration
fits and uncertainty propagation samples.

Every fold line of one name is one stiffness parameter (``"transverse"`` covers the transverse line
of every segment; a material constant, not one value per joint), and the solid stiffness of every
segment is the parameter ``"solid"``. Where members of a name differ in value or standard deviation
they are split per segment (``"transverse (segment 2)"``). Geometry parameters (``"tendon offset"``,
``"segment length"``) exist only where the element has one common value. Units: N·mm/rad and mm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._arrays import as_items
from ._errors import InputError
from .geometry import Element, FoldLine, _check_element

__all__ = ["ParameterSet", "parameter_set"]

#: Geometry parameters that can be fitted on request (they carry no standard deviation).
GEOMETRY = ("tendon offset", "segment length")


@dataclass(frozen=True)
class ParameterSet:
    """An ordered set of named parameters of one element (internal).

    ``members[j]`` lists the ``(segment, axis index)`` pairs that parameter j sets (axis 0 is the
    solid stiffness); geometry parameters have no members.
    """

    element: Element
    names: tuple[str, ...]
    members: tuple[tuple[tuple[int, int], ...], ...]
    values: NDArray[np.float64]  # (P,)
    stds: NDArray[np.float64]  # (P,), 0 for geometry

    def __post_init__(self) -> None:
        for a in (self.values, self.stds):
            a.setflags(write=False)

    @property
    def varied(self) -> NDArray[np.bool_]:
        """Which stiffnesses the parameters set, (N, axes + 1) like the element's stiffness table
        (column 0 the solid stiffness)."""
        out = np.zeros(self.element.stiffness_table.shape, dtype=bool)
        for members in self.members:
            for i, a in members:
                out[i, a] = True
        return out

    def subset(self, names: list[str] | tuple[str, ...]) -> ParameterSet:
        """The parameters named, in the order given."""
        idx = [self.index(n) for n in names]
        return ParameterSet(
            self.element,
            tuple(self.names[i] for i in idx),
            tuple(self.members[i] for i in idx),
            self.values[idx].copy(),
            self.stds[idx].copy(),
        )

    def index(self, name: str) -> int:
        if name not in self.names:
            raise InputError(f"unknown parameter {name!r}; this element has: {', '.join(self.names)}")
        return self.names.index(name)

    def apply(self, values: NDArray[np.float64], stds: NDArray[np.float64] | None = None) -> Element:
        """A copy of the element with parameter j set to ``values[j]`` (and its std to ``stds[j]``)."""
        el = self.element
        stiff = {
            (i, a): (fl.stiffness, fl.stiffness_std)
            for i, g in enumerate(el.candidates)
            for a, fl in enumerate(g, 1)
        }
        solid_std = el.solid_stiffness_std or (0.0,) * el.n_segments
        for i in range(el.n_segments):
            stiff[(i, 0)] = (el.solid_stiffness[i], solid_std[i])
        lengths, tendons, thickness = el.segment_lengths, el.tendons, el.thickness
        for j, name in enumerate(self.names):
            v = float(values[j])
            if name == "tendon offset":
                tendons = tuple(replace(t, z=math.copysign(v, t.z)) for t in tendons)
                # A tendon lies within the strip: a larger offset means a thicker strip.
                thickness = max(thickness, 2 * abs(v))
            elif name == "segment length":
                lengths = (v,) * el.n_segments
            else:
                for key in self.members[j]:
                    stiff[key] = (v, stiff[key][1] if stds is None else float(stds[j]))
        cands = tuple(
            tuple(FoldLine(fl.angle, stiff[i, a][0], fl.name, stiff[i, a][1]) for a, fl in enumerate(g, 1))
            for i, g in enumerate(el.candidates)
        )
        return replace(
            el,
            segment_lengths=lengths,
            candidates=cands,
            solid_stiffness=tuple(stiff[(i, 0)][0] for i in range(el.n_segments)),
            solid_stiffness_std=tuple(stiff[(i, 0)][1] for i in range(el.n_segments)),
            tendons=tendons,
            thickness=thickness,
        )


def _group(
    entries: list[tuple[str, int, int, float, float]],
) -> list[tuple[str, tuple[tuple[int, int], ...], float, float]]:
    """Merge (name, segment, axis, value, std) rows into parameters; split a name whose members
    disagree in value or std into one parameter per segment."""
    by_name: dict[str, list[tuple[int, int, float, float]]] = {}
    for name, i, a, v, s in entries:
        by_name.setdefault(name, []).append((i, a, v, s))
    out: list[tuple[str, tuple[tuple[int, int], ...], float, float]] = []
    for name, rows in by_name.items():
        if len({(v, s) for _, _, v, s in rows}) == 1:
            out.append((name, tuple((i, a) for i, a, _, _ in rows), rows[0][2], rows[0][3]))
        else:
            for i, a, v, s in rows:
                out.append((f"{name} (segment {i + 1})", ((i, a),), v, s))
    return out


def parameter_set(element: Element, geometry: bool = True) -> ParameterSet:
    """Every stiffness parameter of ``element`` (fold-line names, then ``"solid"``) and, with
    ``geometry``, the geometry parameters the element admits."""
    _check_element(element)
    entries = []
    for i, group in enumerate(element.candidates):
        for a, fl in enumerate(group, 1):
            entries.append((fl.name or f"segment {i + 1} axis {a}", i, a, fl.stiffness, fl.stiffness_std))
    solid_std = element.solid_stiffness_std or (0.0,) * element.n_segments
    solid = [("solid", i, 0, element.solid_stiffness[i], solid_std[i]) for i in range(element.n_segments)]
    rows = _group(entries) + _group(solid)
    if geometry:
        z = {abs(t.z) for t in element.tendons}
        if len(z) == 1:
            rows.append(("tendon offset", (), z.pop(), 0.0))
        if len(set(element.segment_lengths)) == 1 and all(t.fixation_x is None for t in element.tendons):
            rows.append(("segment length", (), element.segment_lengths[0], 0.0))
    return ParameterSet(
        element,
        tuple(r[0] for r in rows),
        tuple(r[1] for r in rows),
        np.array([r[2] for r in rows], dtype=float),
        np.array([r[3] for r in rows], dtype=float),
    )


def parameter_names(full: ParameterSet, value: object, name: str) -> list[str]:
    """The parameters ``value`` names, one name or a sequence of names, checked against ``full``
    (known, none twice): the one check of calibration's ``fit`` and the uncertainty's
    ``parameters``, ``name`` the argument. May be empty."""
    what = "a parameter name or a sequence of names"
    names = [value] if isinstance(value, str) else list(as_items(name, value, what))
    for n in names:
        if not isinstance(n, str) or n not in full.names:
            geo = [g for g in GEOMETRY if g not in full.names]
            why = f" ({', '.join(geo)} need one common value on the element)" if n in geo else ""
            raise InputError(
                f"{name}: unknown parameter {n!r}{why}; this element has: {', '.join(full.names)}"
            )
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise InputError(f"{name} names a parameter twice ({', '.join(map(repr, twice))}): {names}")
    return names


def convex_keyword(convex: str | None) -> dict[str, Any]:
    """``{"convex": convex}``, or nothing for None so that the statics' own default applies."""
    return {} if convex is None else {"convex": convex}


def quantity(name: str) -> tuple[str, str]:
    """What the parameter ``name`` is, in the plural, and its unit: ``("stiffnesses", "N·mm/rad")``,
    or for a geometry parameter its own name (``("tendon offsets", "mm")``)."""
    return (f"{name}s", "mm") if name in GEOMETRY else ("stiffnesses", "N·mm/rad")


def stiffness_names(params: ParameterSet) -> list[str]:
    """Names of the stiffness parameters (everything but geometry)."""
    return [n for n in params.names if n not in GEOMETRY]
