"""Calibration: fit the element's stiffnesses (and optionally geometry) to measured shapes.

Measurements are equilibria of the real strip: melted axes, tendon tensions, and the measured
joint angles and/or tip position (file format in ``examples/measurements.csv`` and
:func:`read_measurements`). :func:`calibrate` solves the weighted nonlinear least-squares problem

.. math:: \\hat p = \\arg\\min_p \\sum_r \\left(\\frac{y_r(p) - y_r^{meas}}{\\sigma_r}\\right)^2

over every reading r (an angle in rad with sigma in rad, or a tip coordinate in mm with sigma in
mm), where ``y(p)`` is :func:`~selaxis.forward_statics` of all measurements in one batch, with
SciPy's trust-region reflective solver (bounded so that every trial is a valid element). The
covariance of the estimate is the Gauss-Newton one, ``C = (J^T J)^{-1}`` with ``J`` the Jacobian
of the weighted residuals (central differences at the solution); when the file does not state
every reading's sigma, the sigmas are relative weights and ``C`` is scaled by the reduced
chi-square ``chi^2 / (n - p)``. Parameters the data cannot determine (no reading depends on them,
or a combination of them is unresolved: a singular value of the column-scaled ``J`` below
``IDENTIFIABLE_RTOL`` of the largest) are flagged and given an infinite standard deviation;
those found at the start are not fitted and keep their starting value. See
``docs/calibration.md``.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._arrays import as_float_array, as_forces
from ._errors import InputError
from ._parameters import (
    GEOMETRY,
    ParameterSet,
    convex_keyword,
    parameter_names,
    parameter_set,
    stiffness_names,
)
from .geometry import Element, _check_element, as_axes
from .io import _file_path, _read_text
from .statics import forward_statics
from .tendons import ConvexModel
from .workspace import _sweep_backend

__all__ = ["Calibration", "MeasurementFileError", "Measurements", "calibrate", "read_measurements"]

#: A parameter direction whose scaled singular value is below this fraction of the largest is not
#: determined by the data.
IDENTIFIABLE_RTOL = 1e-6
#: Relative step of the solver's forward-difference Jacobian (SciPy's default is sqrt(eps), 1.5e-8):
#: a contact-limited shape is solved to a tolerance, not to round-off, and its last digits differ
#: between backends; at 1.5e-8 that noise is a large part of a difference quotient and the steps
#: wander, while at 1e-5 (the step of the covariance's central differences) it is not.
DIFF_STEP = 1e-5
#: Default reading uncertainties when a row gives none (relative weights then).
DEFAULT_SIGMA_DEG = 1.0
DEFAULT_SIGMA_MM = 1.0


class MeasurementFileError(InputError):
    """A measurements file cannot be read; the message names the file and the bad lines."""


@dataclass(frozen=True)
class Measurements:
    """Measured equilibria, M rows (immutable arrays).

    Attributes
    ----------
    axes : ndarray of int, shape (M, N)
    forces : ndarray, shape (M, m)
        Tendon tensions, N.
    theta : ndarray, shape (M, N)
        Measured joint angles, rad; NaN where not measured.
    tip : ndarray, shape (M, 3)
        Measured tip position, mm; NaN where not measured.
    sigma_theta : ndarray, shape (M,)
        Standard deviation of each angle reading, rad.
    sigma_tip : ndarray, shape (M,)
        Standard deviation of each tip coordinate, mm.
    sigma_given : bool
        Every row stated the sigma of the readings it has (then sigmas are absolute).
    lines : ndarray of int, shape (M,)
        Line number of each row in its file (1-based; row index + 1 for arrays).
    """

    axes: NDArray[np.int64]
    forces: NDArray[np.float64]
    theta: NDArray[np.float64]
    tip: NDArray[np.float64]
    sigma_theta: NDArray[np.float64]
    sigma_tip: NDArray[np.float64]
    sigma_given: bool
    lines: NDArray[np.int64]

    def __post_init__(self) -> None:
        for name in ("axes", "forces", "theta", "tip", "sigma_theta", "sigma_tip", "lines"):
            getattr(self, name).setflags(write=False)

    @property
    def n_measurements(self) -> int:
        return len(self.axes)

    @property
    def n_readings(self) -> int:
        """Number of measured values (angles plus tip coordinates)."""
        return int(np.isfinite(self.theta).sum() + np.isfinite(self.tip).sum())

    @classmethod
    def from_arrays(
        cls,
        element: Element,
        axes: ArrayLike,
        forces: ArrayLike,
        *,
        theta: ArrayLike | None = None,
        tip: ArrayLike | None = None,
        sigma_theta: ArrayLike | None = None,
        sigma_tip: ArrayLike | None = None,
    ) -> Measurements:
        """Measurements from arrays: axes (M, N), forces (M, m) in N, theta (M, N) in rad and/or
        tip (M, 3) in mm with NaN for missing readings, sigmas (M,) or scalars in rad and mm
        (default 1 deg and 1 mm as relative weights)."""
        ax = as_axes(element, axes)
        if ax.ndim != 2:
            raise InputError(f"axes must have shape (M, {element.n_segments}), got {ax.shape}")
        M, n = ax.shape
        f = as_forces(forces, element.n_tendons)
        if f.shape != (M, element.n_tendons):
            raise InputError(f"forces must have shape ({M}, {element.n_tendons}), got {f.shape}")
        th = _readings(theta, (M, n), "theta")
        tp = _readings(tip, (M, 3), "tip")
        given = sigma_theta is not None or sigma_tip is not None
        s_th = _sigma(sigma_theta, M, math.radians(DEFAULT_SIGMA_DEG), "sigma_theta")
        s_tp = _sigma(sigma_tip, M, DEFAULT_SIGMA_MM, "sigma_tip")
        empty = ~(np.isfinite(th).any(1) | np.isfinite(tp).any(1))
        if empty.any():
            raise InputError(f"measurement {int(np.argmax(empty)) + 1} has no reading (theta or tip)")
        return cls(ax.copy(), f.copy(), th, tp, s_th, s_tp, given, np.arange(1, M + 1))


def _missing_as_nan(value: object) -> object:
    """``value`` with every None in its (nested) lists as NaN: a reading not taken."""
    if value is None:
        return math.nan
    if isinstance(value, (list, tuple, np.ndarray)) and not isinstance(value, str):
        return [_missing_as_nan(v) for v in value]
    return value


def _readings(value: ArrayLike | None, shape: tuple[int, ...], name: str) -> NDArray[np.float64]:
    if value is None:
        return np.full(shape, np.nan)
    # (refused by name as forces are: strings, booleans, complex values; NaN or None is a missing
    # reading, as it was before the check)
    given: Any = value if isinstance(value, np.ndarray) and value.dtype != object else _missing_as_nan(value)
    arr = as_float_array(given, name, finite=False).copy()
    if arr.shape != shape or np.isinf(arr).any():
        raise InputError(
            f"{name} must have shape {shape} with finite values or NaN (missing), got {arr.shape}"
        )
    return arr


def _sigma(value: ArrayLike | None, M: int, default: float, name: str) -> NDArray[np.float64]:
    if value is None:
        return np.full(M, default)
    arr = np.broadcast_to(as_float_array(value, name), (M,)).copy()
    if np.any(arr <= 0):
        raise InputError(f"{name} must be positive, got a minimum of {arr.min():g}")
    return arr


# ------------------------------------------------------------------------------ the file format
def _columns(element: Element) -> dict[str, str]:
    n, m = element.n_segments, element.n_tendons
    cols = {"axes": "axes"}
    cols.update({f"f{j}": "force" for j in range(1, m + 1)})
    cols.update({f"theta{i}_deg": "theta" for i in range(1, n + 1)})
    cols.update({c: "tip" for c in ("tip_x_mm", "tip_y_mm", "tip_z_mm")})
    cols.update({"sigma_deg": "sigma", "sigma_mm": "sigma"})
    return cols


def _cell_number(text: str, column: str) -> float | None:
    text = text.strip()
    if not text:
        return None
    try:
        v = float(text)
    except ValueError:
        raise ValueError(f"{column}: {text!r} is not a number") from None
    if not math.isfinite(v):
        raise ValueError(f"{column}: {text!r} is not finite")
    return v


def _parse_row(element: Element, row: dict[str, str]) -> tuple[Any, ...]:
    n, m = element.n_segments, element.n_tendons
    try:
        ax = [int(t) for t in row["axes"].split()]
    except ValueError:
        raise ValueError(f"axes: {row['axes']!r} must be whole numbers separated by spaces") from None
    try:
        ax_arr = as_axes(element, np.array(ax))
    except InputError as exc:
        raise ValueError(str(exc)) from None
    forces = []
    for j in range(1, m + 1):
        v = _cell_number(row.get(f"f{j}", ""), f"f{j}")
        if v is None or v < 0:
            raise ValueError(f"f{j}: a tension >= 0 N is required, got {row.get(f'f{j}', '')!r}")
        forces.append(v)
    theta = [_cell_number(row.get(f"theta{i}_deg", ""), f"theta{i}_deg") for i in range(1, n + 1)]
    tip = [_cell_number(row.get(c, ""), c) for c in ("tip_x_mm", "tip_y_mm", "tip_z_mm")]
    if all(v is None for v in theta + tip):
        raise ValueError("no reading (give theta*_deg and/or tip_*_mm)")
    sig = {}
    for c in ("sigma_deg", "sigma_mm"):
        v = _cell_number(row.get(c, ""), c)
        if v is not None and v <= 0:
            raise ValueError(f"{c} must be positive, got {v:g}")
        sig[c] = v
    need = [c for c, used in (("sigma_deg", theta), ("sigma_mm", tip)) if any(x is not None for x in used)]
    stated = all(sig[c] is not None for c in need)
    nan = float("nan")
    return (
        ax_arr,
        forces,
        [math.radians(v) if v is not None else nan for v in theta],
        [v if v is not None else nan for v in tip],
        math.radians(sig["sigma_deg"]) if sig["sigma_deg"] else math.radians(DEFAULT_SIGMA_DEG),
        sig["sigma_mm"] or DEFAULT_SIGMA_MM,
        stated,
    )


def read_measurements(path: str | Path, element: Element) -> Measurements:
    """Read a measurements file (CSV; format in ``examples/measurements.csv``).

    One row per measured equilibrium, a header row naming the columns: ``axes`` (axis index per
    segment separated by spaces, e.g. ``1 0 3``), ``f1 .. fm`` (tendon tensions, N), measured
    ``theta1_deg .. thetaN_deg`` and/or ``tip_x_mm, tip_y_mm, tip_z_mm``, optional ``sigma_deg`` /
    ``sigma_mm`` (the reading's standard deviation). Empty cells are missing readings; lines
    starting with ``#`` are comments. Every bad row is named by its line number in one error, and
    nothing is returned from a file with any bad row.

    Raises
    ------
    MeasurementFileError
        Missing file, unknown or missing columns, or bad rows (all of them listed).
    """
    _check_element(element)
    p, text = _read_text(path, MeasurementFileError)
    numbered = [
        (k, line)
        for k, line in enumerate(text.splitlines(), 1)
        if line.strip() and not line.lstrip().startswith("#")
    ]
    if not numbered:
        raise MeasurementFileError(f"{p}: no header row and no measurements")
    header_line, header = numbered[0]
    names = [c.strip() for c in next(csv.reader([header]))]
    allowed = _columns(element)
    unknown = [c for c in names if c not in allowed]
    if unknown:
        raise MeasurementFileError(
            f"{p}: line {header_line}: unknown column {unknown[0]!r}; allowed: {', '.join(allowed)}"
        )
    required = ["axes"] + [f"f{j}" for j in range(1, element.n_tendons + 1)]
    missing = [c for c in required if c not in names]
    if missing:
        raise MeasurementFileError(f"{p}: line {header_line}: missing column {missing[0]!r}")
    if not any(allowed[c] in ("theta", "tip") for c in names):
        raise MeasurementFileError(f"{p}: line {header_line}: no theta*_deg or tip_*_mm column")
    rows, errors = [], []
    for k, line in numbered[1:]:
        cells = next(csv.reader([line]))
        if len(cells) != len(names):
            errors.append(f"line {k}: {len(cells)} cells for {len(names)} columns")
            continue
        try:
            rows.append((k, _parse_row(element, dict(zip(names, cells, strict=True)))))
        except ValueError as exc:
            errors.append(f"line {k}: {exc}")
    if errors:
        more = f" (and {len(errors) - 5} more bad rows)" if len(errors) > 5 else ""
        raise MeasurementFileError(f"{p}: " + "; ".join(errors[:5]) + more + "; nothing was read")
    if not rows:
        raise MeasurementFileError(f"{p}: no measurements after the header")
    return Measurements(
        axes=np.array([r[0] for _, r in rows], dtype=np.int64),
        forces=np.array([r[1] for _, r in rows], dtype=float),
        theta=np.array([r[2] for _, r in rows], dtype=float),
        tip=np.array([r[3] for _, r in rows], dtype=float),
        sigma_theta=np.array([r[4] for _, r in rows], dtype=float),
        sigma_tip=np.array([r[5] for _, r in rows], dtype=float),
        sigma_given=all(r[6] for _, r in rows),
        lines=np.array([k for k, _ in rows], dtype=np.int64),
    )


# ---------------------------------------------------------------------------------- the fit
@dataclass(frozen=True)
class Calibration:
    """Result of :func:`calibrate`.

    Attributes
    ----------
    names : tuple of str
        The fitted parameters, in the order of ``covariance``.
    parameters : mapping of str to float
        Fitted values (N·mm/rad for stiffnesses, mm for geometry).
    std : mapping of str to float
        Standard deviations; ``inf`` for a parameter the data cannot determine.
    covariance : ndarray, shape (P, P)
        Covariance of the fitted values (rows and columns of undetermined parameters are 0
        off the diagonal and inf on it).
    identifiable : mapping of str to bool
    identified_names, identified_covariance : tuple of str, ndarray (P', P')
        The parameters the data determine and their (finite) covariance, the spread
        :func:`~selaxis.propagate` takes (``covariance=``, ``parameters=``).
    initial : mapping of str to float
        Starting values (the element's).
    residuals : ndarray, shape (M, N + 3)
        Predicted minus measured per measurement: N angles in degrees, then the tip in mm; NaN
        where that reading was not measured.
    rms_residual_deg, rms_residual_mm : float or None
        RMS over the angle readings (deg) and the tip readings (mm); None without such readings.
    chi2 : float
        Sum of squared weighted residuals at the solution.
    absolute_sigma : bool
        The sigmas were stated for every reading (else ``covariance`` is scaled by chi2 / dof).
    n_measurements, n_readings : int
    lines : ndarray of int, shape (M,)
        Line number of each measurement in its file.
    element : Element
        The calibrated element, with the fitted stiffness standard deviations (undetermined
        parameters keep their value and std).
    converged : bool
        SciPy reported convergence.
    """

    names: tuple[str, ...]
    parameters: Mapping[str, float]
    std: Mapping[str, float]
    covariance: NDArray[np.float64]
    identifiable: Mapping[str, bool]
    initial: Mapping[str, float]
    residuals: NDArray[np.float64]
    rms_residual_deg: float | None
    rms_residual_mm: float | None
    chi2: float
    absolute_sigma: bool
    n_measurements: int
    n_readings: int
    lines: NDArray[np.int64]
    element: Element
    converged: bool

    @property
    def identified_names(self) -> tuple[str, ...]:
        """The fitted parameters the data determine (``identifiable``), in the order of ``names``."""
        return tuple(n for n in self.names if self.identifiable[n])

    @property
    def identified_covariance(self) -> NDArray[np.float64]:
        """Covariance of :attr:`identified_names`, shape (P', P'), finite (read-only): the spread
        :func:`~selaxis.propagate` takes, ``propagate(cal.element, axes, forces,
        covariance=cal.identified_covariance, parameters=cal.identified_names)``. The parameters
        the data do not determine (an infinite variance in ``covariance``) are left out: they do
        not spread there."""
        keep = [i for i, n in enumerate(self.names) if self.identifiable[n]]
        out = self.covariance[np.ix_(keep, keep)]  # (a copy)
        out.setflags(write=False)
        return out


def _fit_names(full: ParameterSet, fit: Sequence[str] | None) -> list[str]:
    if fit is None:
        return stiffness_names(full)
    names = parameter_names(full, fit, "fit")
    if not names:
        raise InputError("fit must name at least one parameter")
    return names


class _Model:
    """Weighted residuals of the measurements as a function of the fitted parameters."""

    def __init__(self, params: ParameterSet, meas: Measurements, convex: ConvexModel | None):
        self.params, self.meas, self.convex = params, meas, convex
        # Values below these are invalid elements: differences there are one-sided.
        self.lower = _lower_scale(params.element, list(params.names)) * params.values
        self.has_theta = np.isfinite(meas.theta)
        self.has_tip = np.isfinite(meas.tip)

    def predict(self, values: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        # A fit is a sweep of repeated small solves (one per evaluation of the residuals): the
        # sweeps' backend, so that its few contact-limited re-solves and its checks run compiled
        # wherever Numba is installed instead of on NumPy for a batch too small for "auto".
        eq = forward_statics(
            self.params.apply(values), self.meas.axes, self.meas.forces, backend=_sweep_backend(),
            **convex_keyword(self.convex),
        )  # fmt: skip
        return eq.theta, eq.tip_position

    def weighted(self, values: NDArray[np.float64]) -> NDArray[np.float64]:
        theta, tip = self.predict(values)
        m = self.meas
        r_th = (theta - m.theta) / m.sigma_theta[:, None]
        r_tip = (tip - m.tip) / m.sigma_tip[:, None]
        return np.concatenate([r_th[self.has_theta], r_tip[self.has_tip]])

    def jacobian(self, values: NDArray[np.float64]) -> NDArray[np.float64]:
        """Central differences of the weighted residuals, (R, P); forward ones on a lower bound."""
        cols = []
        for j in range(len(values)):
            h = 1e-5 * abs(values[j])
            up, down = values.copy(), values.copy()
            up[j] += h
            if values[j] - h >= self.lower[j]:
                down[j] -= h
            cols.append((self.weighted(up) - self.weighted(down)) / (up[j] - down[j]))
        return np.stack(cols, axis=1)


def _lower_scale(element: Element, names: list[str]) -> NDArray[np.float64]:
    """Lower bounds of the fitted scale factors: 1e-3, and for the segment length the shortest
    length whose fold lines still cross the strip inside the segment (Element's own check)."""
    low = np.full(len(names), 1e-3)
    if "segment length" in names:
        reach = max(
            abs(math.cos(c.angle) / math.sin(c.angle)) * element.width / 2
            for group in element.candidates
            for c in group
        )
        # A line running exactly corner to corner is allowed (Element checks with a few ulps).
        low[names.index("segment length")] = min(max(1e-3, 2 * reach / element.segment_lengths[0]), 1.0)
    return low


def _solve(
    model: _Model, x0: NDArray[np.float64], live: NDArray[np.intp]
) -> tuple[NDArray[np.float64], bool]:
    """Least-squares values of the ``live`` parameters (others stay at x0), and convergence."""
    from scipy.optimize import least_squares

    x = x0.copy()
    if not live.size:
        return x, True

    def residual(u: NDArray[np.float64]) -> NDArray[np.float64]:
        trial = x0.copy()
        trial[live] = u * x0[live]
        return model.weighted(trial)

    # Fit the scale factors u = p / p0 (well conditioned), bounded to stay valid elements.
    lower = _lower_scale(model.params.element, [model.params.names[j] for j in live])
    sol = least_squares(
        residual, np.ones(live.size), bounds=(lower, 1e3), method="trf", xtol=1e-12, ftol=1e-12, gtol=1e-12,
        diff_step=DIFF_STEP,
    )  # fmt: skip
    x[live] = sol.x * x0[live]
    return x, bool(sol.status > 0)


def _covariance(J: NDArray[np.float64], dead: NDArray[np.bool_], scale: float | None) -> NDArray[np.float64]:
    """Gauss-Newton covariance (J^T J)^-1 of the determined parameters, times ``scale`` (the
    reduced chi-square) when the sigmas were relative; inf on the diagonal for the others."""
    p = J.shape[1]
    live = np.flatnonzero(~dead)
    cov = np.zeros((p, p))
    if live.size:
        c = np.linalg.pinv(J[:, live].T @ J[:, live])
        cov[np.ix_(live, live)] = c if scale is None else c * scale
    cov[dead, dead] = np.inf
    return cov


def _undetermined(J: NDArray[np.float64], values: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Parameters with a share in a direction the data do not resolve (relative singular value
    below IDENTIFIABLE_RTOL of the parameter-scaled Jacobian)."""
    Js = J * values
    norms = np.linalg.norm(Js, axis=0)
    dead = norms <= IDENTIFIABLE_RTOL * max(norms.max(initial=0.0), np.finfo(float).tiny)
    live = np.flatnonzero(~dead)
    if live.size:
        _, s, vt = np.linalg.svd(Js[:, live], full_matrices=False)
        weak = s <= IDENTIFIABLE_RTOL * s[0]
        if weak.any():
            share = (vt[weak] ** 2).sum(0)
            dead[live[share > 0.01]] = True
    return dead


def calibrate(
    element: Element,
    measurements: Measurements | str | Path,
    *,
    fit: str | list[str] | tuple[str, ...] | None = None,
    convex: ConvexModel | None = None,
) -> Calibration:
    """Fit the element's parameters to measured equilibria (weighted nonlinear least squares).

    Parameters
    ----------
    element : Element
        The model to calibrate; its values are the starting point.
    measurements : Measurements or path
        A :class:`Measurements` (e.g. :meth:`Measurements.from_arrays`) or a CSV file
        (:func:`read_measurements`).
    fit : str or sequence of str, optional
        Parameters to fit (default: every stiffness: each fold-line name and ``"solid"``); also
        ``"tendon offset"`` and ``"segment length"`` (mm) where the element has one common value.
    convex : str, optional
        Span model on the convex side, passed to the statics (default: theirs).

    Returns
    -------
    Calibration

    Raises
    ------
    InputError
        Unknown parameter names, fewer readings than parameters, bad measurements.
    MeasurementFileError
        A bad measurements file (bad rows named by line number).
    """
    _check_element(element)
    if isinstance(measurements, Measurements):
        meas = measurements
    else:
        path = _file_path(measurements, InputError, "measurements", "a Measurements or a file name")
        meas = read_measurements(path, element)
    if meas.axes.shape[1] != element.n_segments or meas.forces.shape[1] != element.n_tendons:
        raise InputError("measurements do not match the element (segments or tendons differ)")
    full = parameter_set(element)
    names = _fit_names(full, fit)
    params = full.subset(names)
    model = _Model(params, meas, convex)
    x0 = params.values.copy()
    dead = _undetermined(model.jacobian(x0), x0)
    live = np.flatnonzero(~dead)
    n_read, P = meas.n_readings, live.size
    if n_read <= P:
        raise InputError(
            f"{n_read} readings cannot determine {P} parameters; need more readings than parameters"
        )

    x, converged = _solve(model, x0, live)
    J = model.jacobian(x)
    dead |= _undetermined(J, x)
    r = model.weighted(x)
    chi2 = float(r @ r)
    cov = _covariance(J, dead, None if meas.sigma_given else chi2 / max(n_read - int((~dead).sum()), 1))
    std = np.sqrt(np.diag(cov))
    theta, tip = model.predict(x)
    res_th = np.where(model.has_theta, np.degrees(theta - np.nan_to_num(meas.theta)), np.nan)
    res_tip = np.where(model.has_tip, tip - np.nan_to_num(meas.tip), np.nan)
    stds_out = np.where(dead, params.stds, std)
    stiff = np.array([n not in GEOMETRY for n in names])
    calibrated = params.apply(x, np.where(stiff, stds_out, 0.0))
    residuals = np.concatenate([res_th, res_tip], axis=1)
    for a in (cov, residuals):
        a.setflags(write=False)
    return Calibration(
        names=tuple(names),
        parameters=_frozen({n: float(v) for n, v in zip(names, x, strict=True)}),
        std=_frozen({n: float(s) for n, s in zip(names, std, strict=True)}),
        covariance=cov,
        identifiable=_frozen({n: not bool(d) for n, d in zip(names, dead, strict=True)}),
        initial=_frozen({n: float(v) for n, v in zip(names, x0, strict=True)}),
        residuals=residuals,
        rms_residual_deg=_rms(res_th),
        rms_residual_mm=_rms(res_tip),
        chi2=chi2,
        absolute_sigma=meas.sigma_given,
        n_measurements=meas.n_measurements,
        n_readings=n_read,
        lines=meas.lines,
        element=calibrated,
        converged=converged,
    )


def _frozen(d: dict) -> Mapping:
    """A read-only view of a dict (results are immutable)."""
    return MappingProxyType(d)


def _rms(values: NDArray[np.float64]) -> float | None:
    v = values[np.isfinite(values)]
    return float(np.sqrt(np.mean(v**2))) if v.size else None
