"""Uncertainty of every prediction from the spread of the element's stiffnesses.

An element carries a standard deviation per stiffness (``FoldLine.stiffness_std``,
``Element.solid_stiffness_std``; the default element has Table I's). The stiffness parameters are
those of :mod:`selaxis.calibration`: one per fold-line name plus ``"solid"``, each a material
constant shared by every joint of its kind. :func:`propagate` and :func:`propagate_sequence` carry
their spread to the joint angles and the tip two ways:

* **Monte Carlo** (default): ``samples`` parameter vectors drawn from the normal distribution
  ``N(p, Sigma)`` with a fixed seed, every one solved in one batched call; mean, standard
  deviation and percentiles are taken over the samples. Exact up to sampling error (the standard
  deviation to about ``1 / sqrt(2 samples)``, 1.6 % at 2,000 samples).
* **linearised**: ``Sigma_y = J Sigma J^T`` with ``J = dy/dp`` from central differences at the
  nominal parameters; accurate while y is close to linear in p over the spread (not near a joint
  limit or a snap). It is always computed next to the Monte Carlo, and ``linear_difference``
  says how far apart the two are.

The batched evaluation builds one element whose segments carry, per sample, a copy of each used
fold line with that sample's stiffness (a solid segment whose stiffness varies becomes a fold
line on its transverse line), so all samples are one :func:`~selaxis.forward_statics` batch.
A line standing for a solid segment is released as a solid segment is (it springs back to its
reference, it does not freeze), so multi-step sequences are one batch too. The nominal case is
solved both ways on every call; if they disagree, or a geometry parameter spreads, or the cast
memory's springback needs each sample's own solid stiffness, the samples are solved one element
at a time instead, so the result never depends on the shortcut.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from itertools import islice
from statistics import NormalDist
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._arrays import (
    as_float_array,
    as_forces,
    batch_shape,
    boolean,
    force_bound,
    positive_integer,
    seed_value,
    whole_number,
)
from ._errors import InputError
from ._parameters import (
    GEOMETRY,
    ParameterSet,
    convex_keyword,
    parameter_names,
    parameter_set,
    quantity,
    stiffness_names,
)
from .geometry import Element, FoldLine, as_axes
from .kinematics import Memory
from .sequences import MeltState, _states, _step_pairs
from .tendons import ConvexModel

__all__ = [
    "Uncertainty",
    "angle_force_spread",
    "plot_angle_force_spread",
    "propagate",
    "propagate_sequence",
    "stiffness_spread",
]

#: Percentiles reported by default (5th, median, 95th).
PERCENTILES = (5.0, 50.0, 95.0)
#: Percentiles of the +-1 sigma band of a normal distribution.
_ONE_SIGMA = (15.865525393145708, 50.0, 84.13447460685429)
#: Relative central-difference step of the linearised estimate.
_REL_STEP = 1e-5
#: Agreement of the shortcut with the direct nominal solve (rad and mm).
_CHECK_TOL = 1e-8
#: The linearised estimate counts as accurate within this relative difference of the Monte Carlo.
LINEAR_TOLERANCE = 0.1


@dataclass(frozen=True)
class Uncertainty:
    """Spread of the joint angles and the tip of one (batch of) case(s) or one sequence step.

    Arrays carry the batch shape ``...`` of the inputs; ``S`` is the number of samples and ``Q``
    the number of percentiles.

    Attributes
    ----------
    theta : ndarray, shape (..., N)
        Nominal joint angles, rad.
    theta_mean, theta_std : ndarray, shape (..., N)
        Mean and standard deviation over the samples (linearised: nominal and linearised std), rad.
    theta_percentiles : ndarray, shape (Q, ..., N)
    tip, tip_mean, tip_std : ndarray, shape (..., 3)
        Tip position (nominal, mean, standard deviation per coordinate), mm.
    tip_percentiles : ndarray, shape (Q, ..., 3)
    theta_std_linear, tip_std_linear : ndarray
        The linearised standard deviations, rad and mm.
    theta_samples : ndarray, shape (S, ..., N)
    tip_samples : ndarray, shape (S, ..., 3)
        The Monte Carlo samples (S = 0 for the linearised method).
    percentiles : ndarray, shape (Q,)
    method : {"monte-carlo", "linear"}
        Where ``theta_std``, ``tip_std`` and the percentiles come from.
    samples, seed : int
    parameters : tuple of str
        The parameters with a spread, in the order of ``covariance``.
    covariance : ndarray, shape (P, P)
        Their covariance, (N·mm/rad)^2.
    linear_difference : float or None
        Largest relative difference between the linearised and the Monte Carlo standard
        deviations over the components that spread at all (None for the linearised method).
    """

    theta: NDArray[np.float64]
    theta_mean: NDArray[np.float64]
    theta_std: NDArray[np.float64]
    theta_percentiles: NDArray[np.float64]
    tip: NDArray[np.float64]
    tip_mean: NDArray[np.float64]
    tip_std: NDArray[np.float64]
    tip_percentiles: NDArray[np.float64]
    theta_std_linear: NDArray[np.float64]
    tip_std_linear: NDArray[np.float64]
    theta_samples: NDArray[np.float64]
    tip_samples: NDArray[np.float64]
    percentiles: NDArray[np.float64]
    method: str
    samples: int
    seed: int
    parameters: tuple[str, ...]
    covariance: NDArray[np.float64]
    linear_difference: float | None

    @property
    def linear_accurate(self) -> bool | None:
        """The linearised estimate is within ``LINEAR_TOLERANCE`` of the Monte Carlo."""
        return None if self.linear_difference is None else self.linear_difference <= LINEAR_TOLERANCE

    def expected_error(self, target: ArrayLike) -> NDArray[np.float64]:
        """Expected distance of the tip from ``target`` (mm, shape (...,)) over the samples."""
        if self.method != "monte-carlo":
            raise InputError("expected_error needs the Monte Carlo samples (method='monte-carlo')")
        t = np.asarray(target, dtype=float)
        return np.linalg.norm(self.tip_samples - t, axis=-1).mean(0)


# ----------------------------------------------------------------------------- the parameters
def stiffness_spread(
    element: Element, covariance: ArrayLike | None = None, parameters: str | Sequence[str] | None = None
) -> tuple[ParameterSet, NDArray[np.float64]]:
    """The parameters with a spread and their covariance: by default the element's stiffness
    standard deviations, independent; with ``covariance``, the named parameters (geometry ones
    of a calibration included; those are solved one element per sample, slower)."""
    full = parameter_set(element)
    if covariance is None:
        names = [n for n in stiffness_names(full) if full.stds[full.index(n)] > 0.0]
        params = full.subset(names)
        return params, np.diag(params.stds**2)
    if parameters is None:
        raise InputError("covariance needs the parameter names it is ordered by (parameters=...)")
    params = full.subset(parameter_names(full, parameters, "parameters"))
    return params, _checked_covariance(covariance, params.names)


def _checked_covariance(covariance: ArrayLike, names: tuple[str, ...]) -> NDArray[np.float64]:
    """``covariance`` of the parameters ``names``, (N·mm/rad)^2 or mm^2: a real, finite, symmetric,
    positive semi-definite (P, P) matrix. An infinite or NaN variance is named by its parameter:
    a calibration gives one to every parameter its data do not determine."""
    cov = as_float_array(covariance, "covariance", finite=False)
    p = len(names)
    if cov.shape != (p, p):
        raise InputError(
            f"covariance must be a ({p}, {p}) matrix, one row and column per parameter "
            f"({', '.join(names) or 'none'}), got shape {cov.shape}"
        )
    unknown = [n for n, v in zip(names, np.diag(cov), strict=True) if not math.isfinite(v)]
    if unknown:
        raise InputError(
            f"covariance: the variance of {', '.join(map(repr, unknown))} is not finite (a calibration "
            "whose data do not determine a parameter gives it an infinite one, Calibration.identifiable); "
            "leave such parameters out, e.g. covariance=cal.identified_covariance, "
            "parameters=cal.identified_names"
        )
    if not np.all(np.isfinite(cov)):
        raise InputError("covariance must be finite, got NaN or inf off the diagonal")
    if not np.allclose(cov, cov.T):
        raise InputError("covariance must be symmetric")
    if cov.size and np.linalg.eigvalsh(cov).min() < -1e-12 * max(1.0, float(np.abs(cov).max())):
        raise InputError("covariance must be positive semi-definite")
    return cov


def _draw(params: ParameterSet, cov: NDArray[np.float64], samples: int, seed: int) -> NDArray[np.float64]:
    rng = np.random.default_rng(seed)
    if len(params.names) == 0:
        return np.broadcast_to(params.values, (samples, 0)).copy()
    draws = rng.multivariate_normal(params.values, cov, size=samples, method="eigh")
    low = draws <= 0.0
    if low.any():
        j = int(np.argwhere(low)[0, 1])
        what, unit = quantity(params.names[j])
        raise InputError(
            f"the spread of {params.names[j]!r} ({np.sqrt(cov[j, j]):g} about {params.values[j]:g} "
            f"{unit}) draws non-positive {what}; a normal model does not fit so wide a spread"
        )
    return draws


# ------------------------------------------------------------------------------ the evaluation
def _steps(element: Element, steps: Any) -> tuple[list[tuple[NDArray, NDArray]], tuple[int, ...]]:
    """Validated steps broadcast to their common batch shape."""
    out = []
    for _, axes, forces in _step_pairs(steps):
        out.append((as_axes(element, axes), as_forces(forces, element.n_tendons)))
    if not out:
        raise InputError("a sequence needs at least one (axes, forces) step")
    batch = batch_shape(*(a.shape[:-1] for a, _ in out), *(f.shape[:-1] for _, f in out))
    n, m = element.n_segments, element.n_tendons
    return [(np.broadcast_to(a, batch + (n,)), np.broadcast_to(f, batch + (m,))) for a, f in out], batch


def _physics(convex: ConvexModel | None, memory: str, gravity: ArrayLike | None, self_contact: bool) -> dict:
    """The MeltState keywords of a replay: the statics' own defaults where nothing is given."""
    self_contact = boolean("self_contact", self_contact)
    out: dict = dict(convex_keyword(convex))
    out["memory"] = memory
    out["self_contact"] = self_contact
    if gravity is not None:
        out["gravity"] = gravity
    return out


def _replay(
    element: Element, steps: Any, physics: dict, as_solid: list[Any] | None = None
) -> list[tuple[Any, Any, Any]]:
    """Per step: (theta (..., N), loaded tip (..., 3), tip after the step (..., 3)); ``physics``
    are the MeltState keywords (convex model, memory, gravity); ``as_solid`` per step, the joints
    that stand for solid segments (:func:`_expanded`)."""
    states = islice(_states(MeltState(element, **physics), steps, as_solid), 1, None)
    return [(s.steps[-1].theta, s.steps[-1].equilibrium.tip[..., :3, 3], s.tip_position) for s in states]


def _expanded(
    params: ParameterSet, values: NDArray[np.float64], steps: Any
) -> tuple[Element, list[Any], list[Any]]:
    """One element holding every sample's stiffness, the steps' axes in it, and per step the
    joints whose line stands for a solid segment (a solid stiffness that varies; see module doc):
    they are released as a solid segment is, not frozen (``MeltState._step``)."""
    el = params.element
    S = len(values)
    n = el.n_segments
    table = np.broadcast_to(el.stiffness_table, (S,) + el.stiffness_table.shape).copy()
    for j, members in enumerate(params.members):
        for i, a in members:
            table[:, i, a] = values[:, j]
    varied = params.varied
    cands, maps = [], []
    for i in range(n):
        present = np.unique(np.concatenate([ax[..., i].ravel() for ax, _ in steps]))
        used = [int(a) for a in present if a != 0 or varied[i, 0]]
        group = [
            FoldLine(el.fold_angles[i, a], table[s, i, a], el.axis_name(i, a)) for a in used for s in range(S)
        ]
        lookup = np.zeros(el.stiffness_table.shape[1], dtype=np.int64)  # unvaried solid stays 0
        for k, a in enumerate(used):
            lookup[a] = 1 + k * S
        cands.append(tuple(group))
        maps.append((lookup, used))
    big = replace(el, candidates=tuple(cands))
    s_index = np.arange(S)
    new_steps, as_solid = [], []
    for ax, f in steps:
        exp = np.empty((S,) + ax.shape, dtype=np.int64)
        for i in range(n):
            lookup, moved = maps[i]
            base = lookup[ax[..., i]]
            moves = np.isin(ax[..., i], moved)
            exp[..., i] = np.where(moves, base + s_index.reshape((S,) + (1,) * (ax.ndim - 1)), 0)
        new_steps.append((exp, np.broadcast_to(f, (S,) + f.shape)))
        as_solid.append(np.broadcast_to((ax == 0) & varied[:, 0], exp.shape))
    return big, new_steps, as_solid


def _evaluate(
    params: ParameterSet, values: NDArray[np.float64], steps: Any, physics: dict, tip_kind: int = 2
) -> tuple[list[Any], list[Any]]:
    """Replay ``steps`` for every parameter row of ``values`` (S, P): per step, arrays with a
    leading sample axis, plus the nominal replay on the element itself.

    The batched shortcut (one element holding every sample, see :func:`_expanded`) is used when
    its replay of the nominal row matches the direct one in everything that is reported or that
    a later step starts from: every step's angles and loaded tip, the tip after every step but
    the last, and the last one's too when ``tip_kind`` (2) reports it. A solid segment whose
    stiffness varies stands there as a line of solid stiffness, released as a solid segment is
    (not frozen); under the cast memory its springback needs each sample's solid stiffness, so
    such samples are replayed one element at a time, as are geometry spreads.
    """
    nominal = _replay(params.element, steps, physics)
    # The one element holds each sample's melted stiffnesses but only the nominal solid one,
    # which the cast memory's springback (k_melt / k_solid) and its check read: a solid stiffness
    # that spreads then needs an element per sample, melted or solid segments alike (the nominal
    # row would pass the check below, the samples' rows be wrong). Geometry changes the whole
    # element.
    cast_solid = physics.get("memory") == "cast" and bool(params.varied[:, 0].any())
    per_sample = cast_solid or any(n in GEOMETRY for n in params.names)
    if not per_sample:
        rows = np.concatenate([values, params.values[None]])
        big, big_steps, as_solid = _expanded(params, rows, steps)
        try:
            out = _replay(big, big_steps, physics, as_solid)
        except InputError:  # e.g. the cast memory: a sample's melted stiffness above the solid one
            out = None
        scale = max(1.0, params.element.length)
        last = len(steps) - 1

        def close(o: Any, nom: Any, k: int) -> bool:
            kinds = (0, 1, 2) if (k < last or tip_kind == 2) else (0, 1)
            return all(
                np.abs(o[q][-1] - nom[q]).max(initial=0.0) <= _CHECK_TOL * (1.0 if q == 0 else scale)
                for q in kinds
            )

        if out is not None and all(
            close(o, nom, k) for k, (o, nom) in enumerate(zip(out, nominal, strict=True))
        ):
            return [tuple(a[:-1] for a in o) for o in out], nominal
    per = [_replay(params.apply(v), steps, physics) for v in values]
    stacked = [tuple(np.stack([p[k][q] for p in per]) for q in range(3)) for k in range(len(steps))]
    return stacked, nominal


def _quantile(percent: float) -> float:
    """Standard normal quantile of ``percent`` (strictly between 0 and 100)."""
    return NormalDist().inv_cdf(percent / 100.0)


def _linear_std(J: NDArray[np.float64], cov: NDArray[np.float64]) -> NDArray[np.float64]:
    """sqrt(diag(J Sigma J^T)) for J (..., d, P)."""
    return np.sqrt(np.maximum(np.einsum("...ip,pq,...iq->...i", J, cov, J), 0.0))


def _relative_difference(linear: Any, mc: Any, scale: float) -> float:
    spread = mc > 1e-6 * scale
    if not spread.any():
        return 0.0
    return float(np.max(np.abs(linear[spread] / mc[spread] - 1.0)))


def propagate_sequence(
    element: Element,
    steps: Any,
    *,
    samples: int = 2000,
    seed: int = 0,
    method: str = "monte-carlo",
    convex: ConvexModel | None = None,
    covariance: ArrayLike | None = None,
    parameters: str | Sequence[str] | None = None,
    percentiles: tuple[float, ...] = PERCENTILES,
    memory: Memory = "reference",
    gravity: ArrayLike | None = None,
    tip: str = "after",
    self_contact: bool = True,
) -> tuple[Uncertainty, ...]:
    """Spread of every step of a melt sequence (successive melting, :class:`MeltState`).

    Parameters
    ----------
    element : Element
        Its stiffness standard deviations set the spread (unless ``covariance`` is given).
    steps : sequence of (axes, forces)
        ``axes`` (..., N) and ``forces`` (..., m) in N per step, batch shapes broadcast.
    samples : int
        Monte Carlo samples (drawn with ``numpy.random.default_rng(seed)``).
    seed : int
    method : {"monte-carlo", "linear"}
        Source of the reported spread; the linearised estimate is computed in both cases.
    convex : str, optional
        Span model on the convex side, passed to the statics (default: theirs).
    covariance : array_like, shape (P, P), optional
        Covariance of the stiffness parameters named by ``parameters`` ((N·mm/rad)^2), e.g. a
        calibration's ``identified_covariance`` and ``identified_names`` (its ``covariance`` holds
        an infinite variance for a parameter its data do not determine, which is refused, named);
        default: the element's stds, independent.
    parameters : str or sequence of str, optional
        The parameters ``covariance`` is ordered by, none twice (one name: one parameter).
    percentiles : tuple of float
        In percent.
    memory : {"reference", "cast"}
        Memory model of the cooled joints (:class:`MeltState`).
    gravity : array_like, shape (3,), optional
        Gravity in the base frame, m/s^2, for every step (:class:`MeltState`).
    tip : {"after", "loaded"}
        Which tip each step reports: after the step (the cooled shape, load released; default) or
        under the step's load (``MeltStep.poses``, what a plan's error is measured on).
    self_contact : bool
        True (default): bodies are slabs that must not interpenetrate, in every sample
        (:class:`MeltState`): a sample whose shape would interpenetrate is its contact-limited
        equilibrium. False: the paper's model.

    Returns
    -------
    tuple of Uncertainty
        One per step: ``theta`` is the step's angles (from its reference), ``tip`` the tip chosen
        by ``tip``, as :class:`MeltState` reports them.
    """
    if tip not in ("after", "loaded"):
        raise InputError(f"tip must be 'after' or 'loaded', got {tip!r}")
    physics = _physics(convex, memory, gravity, self_contact)
    tip_kind = 2 if tip == "after" else 1
    return _propagate(
        element, steps, samples, seed, method, physics, covariance, parameters, percentiles, tip_kind
    )


def propagate(
    element: Element,
    axes: ArrayLike,
    forces: ArrayLike,
    *,
    samples: int = 2000,
    seed: int = 0,
    method: str = "monte-carlo",
    convex: ConvexModel | None = None,
    covariance: ArrayLike | None = None,
    parameters: str | Sequence[str] | None = None,
    percentiles: tuple[float, ...] = PERCENTILES,
    gravity: ArrayLike | None = None,
    self_contact: bool = True,
) -> Uncertainty:
    """Spread of the forward-statics equilibrium (angles and loaded tip) over the stiffness spread.

    Parameters
    ----------
    element : Element
    axes : array_like of int, shape (..., N)
    forces : array_like, shape (..., m)
        Tendon tensions, N.
    samples, seed, method, convex, covariance, parameters, percentiles, gravity, self_contact
        As in :func:`propagate_sequence`.

    Returns
    -------
    Uncertainty
        ``theta`` (..., N) rad and ``tip`` (..., 3) mm of the loaded equilibrium
        (:func:`~selaxis.forward_statics`), with their spread.

    Examples
    --------
    >>> u = propagate(Element.default(), (1, 0, 3), (4.0, 0.0), samples=500)
    >>> bool(u.theta_std[2] > u.theta_std[1])   # the transverse joint spreads most
    True
    """
    physics = _physics(convex, "reference", gravity, self_contact)
    return _propagate(
        element, [(axes, forces)], samples, seed, method, physics, covariance, parameters, percentiles, 1
    )[0]


def _propagate(
    element: Element, steps: Any, samples: int, seed: int, method: str, physics: dict, covariance: Any,
    parameters: Any, percentiles: Any, tip_kind: int,
) -> tuple[Uncertainty, ...]:  # fmt: skip
    if method not in ("monte-carlo", "linear"):
        raise InputError(f"method must be 'monte-carlo' or 'linear', got {method!r}")
    samples = positive_integer("samples", samples)
    seed = seed_value("seed", seed)
    q = np.asarray(percentiles, dtype=float)
    if q.ndim != 1 or not np.all((q > 0) & (q < 100)):
        raise InputError(f"percentiles must be numbers strictly between 0 and 100, got {percentiles!r}")
    params, cov = stiffness_spread(element, covariance, parameters)
    steps, _ = _steps(element, steps)
    P = len(params.names)
    h = _REL_STEP * params.values
    plus = params.values + np.diag(h) if P else np.empty((0, 0))
    minus = params.values - np.diag(h) if P else np.empty((0, 0))
    draws = _draw(params, cov, samples, seed) if method == "monte-carlo" else np.empty((0, P))
    rows = np.concatenate([plus, minus, draws]) if P else np.empty((0, 0))
    if len(rows):
        results, nominal = _evaluate(params, rows, steps, physics, tip_kind)
    else:  # nothing spreads: every sample is the nominal
        nominal = _replay(element, steps, physics)
        results = [tuple(np.broadcast_to(a, (len(draws),) + a.shape) for a in nom) for nom in nominal]
    out = []
    scale = max(1.0, element.length)
    for res, nom in zip(results, nominal, strict=True):
        theta = _spread(res[0], nom[0], h, cov, method, q)
        tip = _spread(res[tip_kind], nom[tip_kind], h, cov, method, q)
        diff = None
        if method == "monte-carlo":
            diff = max(
                _relative_difference(theta["linear"], theta["std"], 1.0),
                _relative_difference(tip["linear"], tip["std"], scale),
            )
        arrays = {f"theta{k}": v for k, v in _fields(theta).items()} | {
            f"tip{k}": v for k, v in _fields(tip).items()
        }
        for v in arrays.values():
            v.setflags(write=False)
        out.append(
            Uncertainty(
                **arrays,
                percentiles=q.copy(),
                method=method,
                samples=samples if method == "monte-carlo" else 0,
                seed=seed,
                parameters=params.names,
                covariance=cov.copy(),
                linear_difference=diff,
            )
        )
    return tuple(out)


def _fields(stats: dict) -> dict:
    """Uncertainty field suffixes of one quantity's statistics."""
    return {
        "": stats["nominal"],
        "_mean": stats["mean"],
        "_std": stats["std"],
        "_percentiles": stats["percentiles"],
        "_std_linear": stats["linear"],
        "_samples": stats["samples"],
    }


def _spread(values: Any, nominal: Any, h: Any, cov: Any, method: str, q: Any) -> dict:
    """Statistics of one quantity from its evaluated rows: the 2P central-difference rows (plus,
    then minus), then the Monte Carlo samples. Arrays of float."""
    P = len(h)
    if P:
        step = 2 * h.reshape((P,) + (1,) * nominal.ndim)
        J = np.moveaxis((values[:P] - values[P : 2 * P]) / step, 0, -1)  # (..., d, P)
        linear = _linear_std(J, cov)
    else:
        linear = np.zeros_like(nominal)
    mc = values[2 * P :]
    if method == "monte-carlo":
        ddof = 1 if len(mc) > 1 else 0
        mean, std, pct = mc.mean(0), mc.std(0, ddof=ddof), np.percentile(mc, q, axis=0)
    else:  # normal quantiles about the nominal
        z = np.array([_quantile(x) for x in q]).reshape((-1,) + (1,) * nominal.ndim)
        mean, std, pct = nominal, linear, nominal + z * linear
    out = dict(nominal=nominal, mean=mean, std=std, percentiles=pct, linear=linear, samples=mc)
    return {k: np.array(v, dtype=float) for k, v in out.items()}


def angle_force_spread(
    element: Element,
    axes: ArrayLike,
    *,
    tendon: int = 0,
    force_max: float = 20.0,
    n_points: int = 81,
    samples: int = 2000,
    seed: int = 0,
    convex: ConvexModel | None = None,
) -> tuple[NDArray[np.float64], Uncertainty]:
    """The spread of :func:`~selaxis.angle_force_curve` over the stiffness spread: the ramp's
    forces (K,), N, and :func:`propagate` at each, its percentiles the central 68.3 % (first and
    last, +-1 sigma of a normal spread) and the median. What :func:`plot_angle_force_spread`
    draws and ``selaxis angle-force --uncertainty --json`` prints.

    Parameters
    ----------
    element, axes, tendon, force_max, n_points
        As in :func:`~selaxis.angle_force_curve`.
    samples, seed, convex
        As in :func:`propagate`.
    """
    f = np.linspace(0.0, force_bound("force_max", force_max), positive_integer("n_points", n_points))
    if not whole_number("tendon", tendon, 0) < element.n_tendons:
        raise InputError(f"tendon must be in 0 .. {element.n_tendons - 1}, got {tendon}")
    forces = np.zeros((len(f), element.n_tendons))
    forces[:, tendon] = f
    u = propagate(element, axes, forces, samples=samples, seed=seed, convex=convex, percentiles=_ONE_SIGMA)
    return f, u


def plot_angle_force_spread(
    element: Element,
    axes: ArrayLike,
    *,
    ax: Any = None,
    tendon: int = 0,
    force_max: float = 20.0,
    n_points: int = 81,
    samples: int = 2000,
    seed: int = 0,
    convex: ConvexModel | None = None,
) -> Any:
    """:func:`~selaxis.plot_angle_force` with a +-1 sigma band around each joint's curve: the
    central 68.3 % of the Monte Carlo samples over the stiffness spread (:func:`propagate`),
    which is mean +- std for a normal spread and, unlike it, never crosses a joint limit. The bands
    carry the gids ``band-1`` .. ``band-N``.

    Parameters
    ----------
    element, axes, ax, tendon, force_max, n_points
        As in :func:`~selaxis.plot_angle_force`.
    samples, seed, convex
        As in :func:`propagate`.

    Returns
    -------
    Axes
    """
    from .plotting import plot_angle_force

    ax = plot_angle_force(
        element, axes, ax=ax, tendon=tendon, force_max=force_max, n_points=n_points, **convex_keyword(convex)
    )
    f, u = angle_force_spread(
        element, axes, tendon=tendon, force_max=force_max, n_points=n_points, samples=samples, seed=seed,
        convex=convex,
    )  # fmt: skip
    lo, hi = np.degrees(u.theta_percentiles[0]), np.degrees(u.theta_percentiles[-1])
    for i in range(element.n_segments):
        band = ax.fill_between(f, lo[:, i], hi[:, i], color=f"C{i}", alpha=0.2, lw=0)
        band.set_gid(f"band-{i + 1}")
    note = f"±1σ bands (central 68 %) over the stiffness spread, {u.samples} samples"
    ax.set_title(f"{ax.get_title()}\n{note}", fontsize=9)
    return ax
