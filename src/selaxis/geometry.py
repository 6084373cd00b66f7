"""The element: segments, candidate fold lines, joint stiffness and tendons.

Conventions (see ``docs/conventions.md``): base frame S at the proximal end of segment 1 on the
mid-plane, x along the strip, y across it, z through its thickness (upper face at +z); mm, N, rad,
N·mm/rad. A fold-line angle is measured in the mid-plane from +x toward +y and lies in (0, pi); the
unit rotation axis of a fold line is the direction of the line chosen with a negative y component,
so that a positive joint angle bends the distal part toward +z (the upper face becomes concave).

Axis index per segment: 0 is *solid* (nothing melted; the segment still flexes a little about its
transverse line with the solid stiffness, a documented choice), 1.. are the segment's candidate fold
lines in the order given. The default element has, per segment, 1 = diagonal at +45 degrees,
2 = diagonal at -45 degrees (stored as 135), 3 = transverse (90 degrees).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._arrays import (
    EPS,
    as_items,
    finite_number,
    frozen,
    hat,
    nonnegative_number,
    positive_integer,
    positive_number,
)
from ._errors import InputError

__all__ = [
    "Element",
    "FoldLine",
    "TRANSVERSE_DEG",
    "Tendon",
    "as_axes",
    "axes_from_melted",
]

#: Fold-line angle of a transverse line (along y), degrees.
TRANSVERSE_DEG = 90.0

# Default dimensions (the paper gives none; a documented choice, docs/model.md "Choices": Dimensions).
_DEFAULT_LENGTH_MM = 20.0
_DEFAULT_WIDTH_MM = 20.0
_DEFAULT_OFFSET_MM = 2.5
# Joint stiffness, the paper's Table I (PCL at 60 C), N·mm/rad.
K_TRANSVERSE_MELTED = 21.7
K_DIAGONAL_MELTED = 27.0
K_SOLID = 115.0
# Their standard deviations, Table I (the spread of the measurements), N·mm/rad.
K_TRANSVERSE_MELTED_STD = 1.4
K_DIAGONAL_MELTED_STD = 1.0
K_SOLID_STD = 11.0


def _numbers(name: str, value: Any, unit: str) -> tuple[Any, ...]:
    """``value`` as a tuple of items, one per segment (``"555"`` is not three 5 mm segments)."""
    return as_items(name, value, f"a sequence of numbers ({unit})")


@dataclass(frozen=True)
class FoldLine:
    """A candidate bending axis of a segment: a straight fold line through the segment centre.

    Parameters
    ----------
    angle : float
        Direction of the fold line in the mid-plane, rad, measured from +x toward +y. Any value is
        reduced modulo pi into (0, pi); a line along x (angle 0) is not a bending axis.
    stiffness : float
        Torsional stiffness of the melted joint, N·mm/rad.
    name : str
        A label for tables and figures; fold lines of one name form one stiffness parameter in
        calibration and uncertainty (:mod:`selaxis.calibration`).
    stiffness_std : float
        Standard deviation of ``stiffness``, N·mm/rad (0: known exactly).
    """

    angle: float
    stiffness: float
    name: str = ""
    stiffness_std: float = 0.0

    def __post_init__(self) -> None:
        angle = finite_number("fold line angle", self.angle) % math.pi
        # A line within a few ulps of the x axis cannot bend the strip about y.
        if angle < 1e3 * EPS or math.pi - angle < 1e3 * EPS:
            raise InputError(
                f"fold line angle must not be parallel to the strip (x axis), got {self.angle!r} rad"
            )
        object.__setattr__(self, "angle", angle)
        object.__setattr__(self, "stiffness", positive_number("fold line stiffness", self.stiffness))
        object.__setattr__(
            self, "stiffness_std", nonnegative_number("fold line stiffness_std", self.stiffness_std)
        )

    @classmethod
    def from_degrees(
        cls, angle_deg: float, stiffness: float, name: str = "", stiffness_std: float = 0.0
    ) -> FoldLine:
        """Build a fold line from an angle in degrees (from +x toward +y)."""
        return cls(math.radians(finite_number("angle_deg", angle_deg)), stiffness, name, stiffness_std)

    @property
    def rotation_axis(self) -> NDArray[np.float64]:
        """Unit rotation axis, shape (3,): the line's direction with negative y component.

        With this axis a positive joint angle lifts the distal side toward +z.
        """
        return np.array([-math.cos(self.angle), -math.sin(self.angle), 0.0])


@dataclass(frozen=True)
class Tendon:
    """A tendon running along the strip at a fixed (y, z) offset from the centre line.

    Parameters
    ----------
    y, z : float
        Offsets in mm. ``z > 0`` is the upper face (pulling it gives positive angles), ``z < 0`` the
        lower face; ``z == 0`` has no moment arm and is rejected.
    fixation_x : sequence of float, optional
        x positions (mm) of its N + 1 fixation points; point k must lie on body k for every
        candidate fold line. Default: the segment boundaries X_0 .. X_N.
    name : str
        A label for tables and figures.
    """

    y: float
    z: float
    fixation_x: tuple[float, ...] | None = None
    name: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "y", finite_number("tendon y", self.y))
        z = finite_number("tendon z", self.z)
        if z == 0.0:
            raise InputError("tendon z must be non-zero (a tendon on the mid-plane has no moment arm)")
        object.__setattr__(self, "z", z)
        if self.fixation_x is not None:
            object.__setattr__(
                self,
                "fixation_x",
                tuple(finite_number("tendon fixation_x", x) for x in self.fixation_x),
            )


def _default_candidates(
    length: float = _DEFAULT_LENGTH_MM, width: float = _DEFAULT_WIDTH_MM
) -> tuple[FoldLine, ...]:
    """The paper's three candidates: both diagonals (corner to corner, 45 degrees for a square
    segment) and the transverse line, with Table I's stiffness."""
    diag = math.degrees(math.atan2(width, length))
    name = f"{diag:g}" if abs(diag - 45.0) > 1e-9 else "45"
    return (
        FoldLine.from_degrees(diag, K_DIAGONAL_MELTED, f"diagonal +{name}", K_DIAGONAL_MELTED_STD),
        FoldLine.from_degrees(-diag, K_DIAGONAL_MELTED, f"diagonal -{name}", K_DIAGONAL_MELTED_STD),
        FoldLine.from_degrees(TRANSVERSE_DEG, K_TRANSVERSE_MELTED, "transverse", K_TRANSVERSE_MELTED_STD),
    )


@dataclass(frozen=True)
class Element:
    """A strip of N segments with candidate fold lines and tendons (immutable).

    Its derived arrays (``fixation_points``, ``stiffness_table``, ``fold_angles``, ...) are cached
    and read-only: equal elements share cached tables, so none of them may change.

    Parameters
    ----------
    segment_lengths : sequence of float, shape (N,)
        Segment lengths l_i, mm. Segment i spans x in [X_{i-1}, X_i]; its joint sits at its centre.
    width : float
        Strip width, mm (y from -width/2 to +width/2).
    candidates : sequence of sequence of FoldLine, length N
        Candidate fold lines of each segment; axis index j >= 1 selects ``candidates[i][j - 1]``.
    solid_stiffness : sequence of float, shape (N,)
        Stiffness of a segment with nothing melted, N·mm/rad; it flexes about its transverse line.
    tendons : sequence of Tendon
        The tendons, in the order of the force vector.
    thickness : float
        Strip thickness, mm: the pictures' plates and, with ``self_contact``, the slabs the bodies
        are (they must not interpenetrate). At least ``2 max |z|`` of the tendons: a tendon runs on
        or inside a face.
    name : str
    solid_stiffness_std : sequence of float, shape (N,), optional
        Standard deviation of each ``solid_stiffness``, N·mm/rad (default: zeros, known exactly).
    density : float
        Mass density, kg/m^3, uniform over the strip's box volume (length x width x thickness);
        default 1100 (silicone). Used only when statics are given ``gravity``.
    solid_validity : float
        Largest bend, rad, up to which a solid segment is modelled as a linear spring; results
        flag solid joints bent further (default 10 degrees, see ``docs/model.md``).
    """

    segment_lengths: tuple[float, ...]
    width: float
    candidates: tuple[tuple[FoldLine, ...], ...]
    solid_stiffness: tuple[float, ...]
    tendons: tuple[Tendon, ...]
    thickness: float = 2 * _DEFAULT_OFFSET_MM
    name: str = field(default="", compare=False)
    solid_stiffness_std: tuple[float, ...] | None = None
    density: float = 1100.0
    solid_validity: float = math.radians(10.0)

    def __post_init__(self) -> None:
        lengths = tuple(
            positive_number(f"segment_lengths[{i}]", x)
            for i, x in enumerate(_numbers("segment_lengths", self.segment_lengths, "mm"))
        )
        if not lengths:
            raise InputError("an element needs at least one segment, got segment_lengths=()")
        n = len(lengths)
        object.__setattr__(self, "segment_lengths", lengths)
        object.__setattr__(self, "width", positive_number("width", self.width))
        object.__setattr__(self, "thickness", positive_number("thickness", self.thickness))
        object.__setattr__(self, "density", positive_number("density (kg/m^3)", self.density))
        object.__setattr__(
            self, "solid_validity", positive_number("solid_validity (rad)", self.solid_validity)
        )
        groups = as_items("candidates", self.candidates, "one sequence of FoldLine values per segment")
        cands = tuple(
            as_items(f"candidates[{i}]", g, "a sequence of FoldLine values") for i, g in enumerate(groups)
        )
        if len(cands) != n:
            raise InputError(f"candidates must list one group per segment ({n}), got {len(cands)}")
        for i, group in enumerate(cands):
            for c in group:
                if not isinstance(c, FoldLine):
                    raise InputError(f"candidates[{i}] must hold FoldLine values, got {c!r}")
        object.__setattr__(self, "candidates", cands)
        for i, group in enumerate(cands):
            # A fold line must cross the strip inside its own segment (a diagonal of a square runs
            # exactly corner to corner); otherwise it would cut into the neighbours.
            for j, c in enumerate(group):
                reach = abs(math.cos(c.angle) / math.sin(c.angle)) * self.width / 2
                if reach > lengths[i] / 2 * (1 + 1e3 * EPS):
                    raise InputError(
                        f"candidates[{i}][{j}]: a fold line at {math.degrees(c.angle):g} deg leaves segment "
                        f"{i + 1} (length {lengths[i]:g} mm) before crossing the {self.width:g} mm width"
                    )
        solid = tuple(
            positive_number(f"solid_stiffness[{i}]", x)
            for i, x in enumerate(_numbers("solid_stiffness", self.solid_stiffness, "N·mm/rad"))
        )
        if len(solid) != n:
            raise InputError(f"solid_stiffness must have {n} values (one per segment), got {len(solid)}")
        object.__setattr__(self, "solid_stiffness", solid)
        solid_std = (
            (0.0,) * n
            if self.solid_stiffness_std is None
            else _numbers("solid_stiffness_std", self.solid_stiffness_std, "N·mm/rad")
        )
        if len(solid_std) != n:
            raise InputError(
                f"solid_stiffness_std must have {n} values (one per segment), got {len(solid_std)}"
            )
        object.__setattr__(
            self,
            "solid_stiffness_std",
            tuple(nonnegative_number(f"solid_stiffness_std[{i}]", x) for i, x in enumerate(solid_std)),
        )
        tendons = as_items("tendons", self.tendons, "a sequence of Tendon values")
        if not tendons:
            raise InputError("an element needs at least one tendon, got tendons=()")
        for t in tendons:
            if not isinstance(t, Tendon):
                raise InputError(f"tendons must hold Tendon values, got {t!r}")
            if abs(t.y) >= self.width / 2:
                raise InputError(f"tendon y must lie inside the strip (|y| < {self.width / 2}), got {t.y}")
            # A tendon runs on or inside a face: an offset beyond half the thickness would hang in
            # the air, with a moment arm the strip does not have.
            if abs(t.z) > self.thickness / 2 * (1 + 1e3 * EPS):
                raise InputError(
                    f"tendon z must lie within the strip's thickness (|z| <= {self.thickness / 2:g} mm "
                    f"for thickness {self.thickness:g} mm), got {t.z:g} mm"
                )
        object.__setattr__(self, "tendons", tendons)
        self._check_fixations()

    # ----------------------------------------------------------------- constructors
    @classmethod
    def default(cls) -> Element:
        """The paper's element with the default dimensions (docs/model.md, "Choices").

        Three 20 mm square segments, width 20 mm, tendons at z = +2.5 mm (upper, tendon 1) and
        z = -2.5 mm (lower, tendon 2) on y = 0, fixed at the segment boundaries; candidate axes
        1 = diagonal +45 deg (27.0 N·mm/rad), 2 = diagonal -45 deg (27.0), 3 = transverse (21.7);
        solid 115 N·mm/rad (the paper's Table I), with Table I's standard deviations 1.0 (diagonal),
        1.4 (transverse) and 11 (solid) N·mm/rad.
        """
        return cls.uniform(3)

    @classmethod
    def uniform(
        cls,
        n_segments: int,
        *,
        length: float = _DEFAULT_LENGTH_MM,
        width: float = _DEFAULT_WIDTH_MM,
        offset: float = _DEFAULT_OFFSET_MM,
        solid_stiffness: float = K_SOLID,
        candidates: Sequence[FoldLine] | None = None,
        solid_stiffness_std: float = K_SOLID_STD,
    ) -> Element:
        """An element of ``n_segments`` equal segments with the default candidates and two tendons.

        Parameters
        ----------
        n_segments : int
            Number of segments N >= 1.
        length, width, offset : float
            Segment length, strip width and tendon offset |z|, mm.
        solid_stiffness : float
            N·mm/rad.
        solid_stiffness_std : float
            Its standard deviation, N·mm/rad (Table I's 11 by default).
        candidates : sequence of FoldLine, optional
            Candidate fold lines shared by every segment (default: the paper's three, with the
            diagonals running corner to corner of a ``length`` x ``width`` segment).
        """
        n_segments = positive_integer("n_segments", n_segments)
        length = positive_number("length", length)
        width = positive_number("width", width)
        group = tuple(candidates) if candidates is not None else _default_candidates(length, width)
        offset = positive_number("offset", offset)
        return cls(
            segment_lengths=(length,) * n_segments,
            width=width,
            candidates=(group,) * n_segments,
            solid_stiffness=(solid_stiffness,) * n_segments,
            tendons=(Tendon(0.0, offset, name="upper"), Tendon(0.0, -offset, name="lower")),
            thickness=2 * offset,
            solid_stiffness_std=(solid_stiffness_std,) * n_segments,
        )

    @classmethod
    def from_toml(cls, path: str) -> Element:
        """Load an element design from a TOML file (format in ``examples/element.toml``); the same
        as :func:`selaxis.io.read_element`, imported only when called so that geometry does not
        depend on the file format."""
        from .io import read_element

        return read_element(path)

    def scaled_stiffness(self, factor: float) -> Element:
        """A copy with every stiffness multiplied by ``factor``.

        The paper notes k scales with the elastic modulus and the area moment of inertia of the
        joint's cross-section, so ``factor = I_new / I_ref`` (or ``E_new / E_ref``) carries Table I
        to another geometry or material.
        """
        f = positive_number("factor", factor)
        cands = tuple(
            tuple(FoldLine(c.angle, c.stiffness * f, c.name, c.stiffness_std * f) for c in group)
            for group in self.candidates
        )
        return Element(
            self.segment_lengths,
            self.width,
            cands,
            tuple(k * f for k in self.solid_stiffness),
            self.tendons,
            self.thickness,
            self.name,
            tuple(s * f for s in self.solid_stiffness_std or ()),
        )

    # ----------------------------------------------------------------- sizes
    @property
    def n_segments(self) -> int:
        """Number of segments (= joints) N."""
        return len(self.segment_lengths)

    @property
    def n_tendons(self) -> int:
        """Number of tendons m."""
        return len(self.tendons)

    @cached_property
    def n_candidates(self) -> NDArray[np.int64]:
        """Number of candidate fold lines per segment, shape (N,)."""
        return frozen(np.array([len(g) for g in self.candidates], dtype=np.int64))

    # ----------------------------------------------------------------- derived arrays
    @cached_property
    def boundaries(self) -> NDArray[np.float64]:
        """Segment boundaries X_0 .. X_N along x, mm, shape (N + 1,)."""
        return frozen(np.concatenate([[0.0], np.cumsum(self.segment_lengths)]))

    @cached_property
    def length(self) -> float:
        """Total length X_N, mm."""
        return float(self.boundaries[-1])

    @cached_property
    def joint_points(self) -> NDArray[np.float64]:
        """Joint centres q_i = (X_{i-1} + l_i / 2, 0, 0), mm, shape (N, 3)."""
        q = np.zeros((self.n_segments, 3))
        q[:, 0] = self.boundaries[:-1] + 0.5 * np.asarray(self.segment_lengths)
        return frozen(q)

    @cached_property
    def fold_angles(self) -> NDArray[np.float64]:
        """Fold-line angle per (segment, axis index), rad, shape (N, C + 1); index 0 is the solid
        segment's transverse line, missing candidates are NaN."""
        return self._candidate_table(math.radians(TRANSVERSE_DEG), "angle")

    @cached_property
    def stiffness_table(self) -> NDArray[np.float64]:
        """Joint stiffness per (segment, axis index), N·mm/rad, shape (N, C + 1); index 0 solid."""
        return self._candidate_table(self.solid_stiffness, "stiffness")

    def _candidate_table(self, solid: float | tuple[float, ...], field: str) -> NDArray[np.float64]:
        """Per (segment, axis index), shape (N, C + 1): ``solid`` at index 0, the candidate fold
        lines' ``field`` at 1.., NaN where a segment has fewer candidates."""
        n, c = self.n_segments, int(self.n_candidates.max(initial=0))
        table = np.full((n, c + 1), np.nan)
        table[:, 0] = solid
        for i, group in enumerate(self.candidates):
            for j, fl in enumerate(group):
                table[i, j + 1] = getattr(fl, field)
        return frozen(table)

    @cached_property
    def axis_table(self) -> NDArray[np.float64]:
        """Unit rotation axis per (segment, axis index), shape (N, C + 1, 3); see FoldLine."""
        ang = self.fold_angles
        return frozen(np.stack([-np.cos(ang), -np.sin(ang), np.zeros_like(ang)], axis=-1))

    @cached_property
    def axis_hat_tables(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``hat(u)`` and ``hat(u) @ hat(u)`` of every rotation axis, each (N, C + 1, 3, 3), for
        Rodrigues' formula ``R = I + sin(theta) hat(u) + (1 - cos(theta)) hat(u)^2``."""
        W = hat(np.nan_to_num(self.axis_table))
        return frozen(W), frozen(W @ W)

    @cached_property
    def fixation_points(self) -> NDArray[np.float64]:
        """Fixation points of each tendon in the reference configuration, mm, shape (m, N + 1, 3).

        Point k of a tendon lies on body k (body 0 is proximal of fold line 1, body N the tip)."""
        pts = np.zeros((self.n_tendons, self.n_segments + 1, 3))
        for j, t in enumerate(self.tendons):
            xs = self.boundaries if t.fixation_x is None else np.asarray(t.fixation_x)
            pts[j, :, 0] = xs
            pts[j, :, 1] = t.y
            pts[j, :, 2] = t.z
        return frozen(pts)

    @cached_property
    def geometry_key(self) -> tuple[Any, ...]:
        """Every field but the stiffnesses, their standard deviations and the element's and fold
        lines' names (the tendons enter whole, their names too): equal for
        elements that differ only in stiffness (a calibration's trial elements), which share the
        tables of their geometry (:func:`selaxis._geometry_cache.geometry_cache`)."""
        angles = tuple(tuple(c.angle for c in group) for group in self.candidates)
        return (self.segment_lengths, self.width, angles, self.tendons, self.thickness, self.density,
                self.solid_validity)  # fmt: skip

    @cached_property
    def tendon_z(self) -> NDArray[np.float64]:
        """z offset of each tendon, mm, shape (m,)."""
        return frozen(np.array([t.z for t in self.tendons]))

    def _check_fixations(self) -> None:
        n = self.n_segments
        for j, t in enumerate(self.tendons):
            if t.fixation_x is not None and len(t.fixation_x) != n + 1:
                raise InputError(
                    f"tendon {j + 1} fixation_x must have N + 1 = {n + 1} values, got {len(t.fixation_x)}"
                )
        # Python floats: some twenty dot products of two numbers each, which as NumPy calls cost
        # more than half of building a small element (a design builds hundreds). Each product is
        # rounded on its own (plain IEEE arithmetic, the same on every machine; NumPy's length-2
        # matmul used BLAS, fused multiply-adds on some builds), so only for a fixation point
        # within round-off of a fold line can the verdict differ from before.
        pts = self.fixation_points[:, :, :2].tolist()
        q = self.joint_points[:, :2].tolist()
        ang = self.fold_angles.tolist()
        for i in range(n):
            qx, qy = q[i]
            for a in range(int(self.n_candidates[i]) + 1):
                # Normal of fold line (i, a) pointing distally (+x side).
                nx, ny = math.sin(ang[i][a]), -math.cos(ang[i][a])
                for j in range(self.n_tendons):
                    (bx, by), (ax, ay) = pts[j][i], pts[j][i + 1]
                    before = (bx - qx) * nx + (by - qy) * ny
                    after = (ax - qx) * nx + (ay - qy) * ny
                    if not (before < 0.0 < after):
                        raise InputError(
                            f"tendon {j + 1} fixation points {i} and {i + 1} (x = {bx:g}, "
                            f"{ax:g}) must lie on either side of fold line {a} of "
                            f"segment {i + 1}"
                        )

    def axis_name(self, segment: int, index: int) -> str:
        """Label of axis ``index`` of segment ``segment`` (both 0-based for the segment)."""
        if index == 0:
            return "solid"
        fl = self.candidates[segment][index - 1]
        return fl.name or f"fold {math.degrees(fl.angle):g} deg"


def _check_element(element: object, name: str = "element") -> Element:
    """``element`` itself if it is an :class:`Element`; InputError naming ``name`` otherwise (the
    one check of every public function taking an element)."""
    if not isinstance(element, Element):
        raise InputError(f"{name} must be an Element, got {type(element).__name__}")
    return element


def as_axes(element: Element, axes: ArrayLike, *, name: str = "axes") -> NDArray[np.int64]:
    """Validate an axis selection and return it as an integer array of shape (..., N).

    Parameters
    ----------
    element : Element
    axes : array_like of int, shape (..., N)
        Axis index per segment: 0 solid, 1 .. C_i a candidate fold line.

    Raises
    ------
    InputError
        If the last dimension is not N, a value is not an integer, or an index does not exist.
    """
    _check_element(element)
    try:
        arr = np.asarray(axes)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be an array of integers, got {axes!r}") from None
    n = element.n_segments
    if arr.ndim == 0 or arr.shape[-1] != n:
        raise InputError(f"{name} must have shape (..., {n}) (one index per segment), got shape {arr.shape}")
    if arr.dtype.kind == "b" or arr.dtype.kind not in "iuf":
        raise InputError(f"{name} must hold integers, got dtype {arr.dtype}")
    if arr.dtype.kind == "f":
        if not np.all(np.isfinite(arr)) or np.any(arr != np.round(arr)):
            raise InputError(f"{name} must hold whole numbers, got {arr.tolist() if arr.size < 20 else arr}")
    out = arr.astype(np.int64)
    bad = (out < 0) | (out > element.n_candidates)
    if np.any(bad):
        idx = np.argwhere(bad)[0]
        seg = int(idx[-1])
        raise InputError(
            f"{name}: segment {seg + 1} has no axis {int(out[tuple(idx)])}; allowed 0 (solid) to "
            f"{int(element.n_candidates[seg])}"
        )
    return out


def axes_from_melted(element: Element, melted: Iterable[tuple[int, int]]) -> NDArray[np.int64]:
    """Axis selection from a list of melted (segment, axis) pairs, segments numbered from 1.

    Segments not listed stay solid (index 0). Two axes on one segment are rejected: a segment can
    have at most one melted line at a time.

    Examples
    --------
    >>> axes_from_melted(Element.default(), [(1, 1), (3, 3)])
    array([1, 0, 3])
    """
    _check_element(element)
    out = np.zeros(element.n_segments, dtype=np.int64)
    seen: dict[int, int] = {}
    try:
        pairs = list(melted)
    except TypeError:
        raise InputError(f"melted must be a list of (segment, axis) pairs, got {melted!r}") from None
    for pair in pairs:
        try:
            seg, ax = pair
        except (TypeError, ValueError):
            raise InputError(f"melted must hold (segment, axis) pairs, got {pair!r}") from None
        if not all(
            isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_)) for v in (seg, ax)
        ):
            raise InputError(f"melted: (segment, axis) must be whole numbers, got {pair!r}")
        seg, ax = int(seg), int(ax)
        if not 1 <= seg <= element.n_segments:
            raise InputError(f"melted: segment {seg} does not exist; allowed 1 to {element.n_segments}")
        if seg in seen:
            raise InputError(
                f"melted: segment {seg} has two axes ({seen[seg]} and {ax}); at most one per segment"
            )
        if not 1 <= ax <= element.n_candidates[seg - 1]:
            raise InputError(
                f"melted: segment {seg} has no axis {ax}; allowed 1 to {int(element.n_candidates[seg - 1])}"
            )
        seen[seg] = ax
        out[seg - 1] = ax
    return out
