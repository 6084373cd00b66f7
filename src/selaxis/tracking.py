"""Trajectory following, the paper's control step: inverse statics as feed-forward plus feedback.

:func:`follow` takes a path of joint angles (or tip positions) that one tendon can reach, computes
the tension schedule that holds each point in statics (:func:`selaxis.inverse_statics`,
non-negative forces), and runs it in MuJoCo with a feedback correction on the measured angles:

.. math:: \\tau^* = P(\\theta_d) f_{ff} + g_p K (\\theta_d - \\theta) - g_d K \\dot\\theta, \\qquad
          f = \\arg\\min_{f \\ge 0} \\| P(\\theta) f - \\tau^* \\|,

with K the joint stiffness, P the coupling matrix at the measured angles, ``g_p`` a dimensionless
gain and ``g_d`` a time (s). The result holds the desired and simulated motion and the tracking
error.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._arrays import as_float_array, boolean, force_bound, nonnegative_number, positive_number
from ._errors import InputError, UnreachableError
from .dynamics import _check_run, _checked_model, _mujoco, _readonly, _run_steps
from .geometry import Element
from .gravity import one_gravity
from .kinematics import FrozenShape, forward_kinematics
from .mjcf import DEFAULT_DAMPING_TIME, DEFAULT_TIMESTEP, to_mjcf
from .obstacles import Obstacle
from .outlines import _single_axes
from .sequences import MeltState
from .statics import forward_statics, inverse_statics, stiffness_matrix
from .tendons import ConvexModel, SpanModel, span_model

__all__ = ["Tracking", "follow", "plot_tracking", "tip_path_to_theta"]


@dataclass(frozen=True)
class Tracking:
    """Result of :func:`follow` (arrays read-only), sampled every control period.

    Attributes
    ----------
    time : ndarray, shape (T,)
        s.
    desired : ndarray, shape (T, N)
        Desired joint angles, rad.
    theta : ndarray, shape (T, N)
        Simulated joint angles, rad.
    forces : ndarray, shape (T, m)
        Commanded tensions, N.
    feedforward : ndarray, shape (T, m)
        The inverse-statics part of the tensions, N.
    desired_tip, tip : ndarray, shape (T, 3)
        Desired and simulated tip positions, mm.
    error : ndarray, shape (T,)
        Largest joint-angle error ``max_i |theta_i - desired_i|``, rad.
    rms_error, max_error : float
        Over the whole run, rad.
    tip_error : ndarray, shape (T,)
        ``|tip - desired_tip|``, mm.
    """

    time: NDArray[np.float64]
    desired: NDArray[np.float64]
    theta: NDArray[np.float64]
    forces: NDArray[np.float64]
    feedforward: NDArray[np.float64]
    desired_tip: NDArray[np.float64]
    tip: NDArray[np.float64]
    error: NDArray[np.float64]
    rms_error: float
    max_error: float
    tip_error: NDArray[np.float64]

    def __post_init__(self) -> None:
        _readonly(self.time, self.desired, self.theta, self.forces, self.feedforward)
        _readonly(self.desired_tip, self.tip, self.error, self.tip_error)


def tip_path_to_theta(
    element: Element,
    axes: ArrayLike,
    tips: ArrayLike,
    *,
    frozen: FrozenShape | None = None,
    force_max: float = 30.0,
    tol: float = 0.5,
    convex: ConvexModel = "wrap",
    rest: ArrayLike | None = None,
    gravity: ArrayLike | None = None,
    self_contact: bool = True,
) -> NDArray[np.float64]:
    """Joint angles (K, N) whose statics tip is nearest each target tip (K, 3), mm, pulling one
    tendon: for each target, the tension of each tendon alone in [0, force_max] is searched
    (a grid, then a bounded scalar minimisation of the tip distance). ``convex``, ``rest``,
    ``gravity`` and ``self_contact`` are passed to :func:`~selaxis.forward_statics` (the model of
    a state): by default the angles are contact-limited equilibria where the bodies would
    otherwise interpenetrate.

    Raises
    ------
    UnreachableError
        If a target lies farther than ``tol`` mm from every tip one tendon reaches.
    """
    ax = _single_axes(element, axes)
    P = as_float_array(tips, "path", 3, "mm")
    if P.ndim != 2:
        raise InputError(f"a tip path must have shape (K, 3), got {P.shape}")
    fmax = force_bound("force_max", force_max)
    m = element.n_tendons
    grid = np.linspace(0.0, fmax, 121)
    self_contact = boolean("self_contact", self_contact)
    model: dict[str, Any] = {"convex": convex, "rest": rest, "gravity": gravity, "self_contact": self_contact}
    out = np.zeros((len(P), element.n_segments))
    sweeps = []
    for j in range(m):
        f = np.zeros((len(grid), m))
        f[:, j] = grid
        eq = forward_statics(element, ax, f, frozen=frozen, **model)
        sweeps.append(eq.tip_position)

    def tip_of(j: int, force: float) -> NDArray[np.float64]:
        f = np.zeros(m)
        f[j] = force
        return forward_statics(element, ax, f, frozen=frozen, **model).tip_position

    for k, target in enumerate(P):
        best = (np.inf, 0, 0.0)
        for j in range(m):
            d = np.linalg.norm(sweeps[j] - target, axis=1)
            g = int(np.argmin(d))
            lo, hi = grid[max(g - 1, 0)], grid[min(g + 1, len(grid) - 1)]
            from scipy.optimize import minimize_scalar  # here: scipy.optimize costs 0.5 s to import

            res = minimize_scalar(
                lambda x, j=j, target=target: float(np.linalg.norm(tip_of(j, x) - target)),
                bounds=(lo, hi),
                method="bounded",
                options={"xatol": 1e-6},
            )
            if res.fun < best[0]:
                best = (float(res.fun), j, float(res.x))
        if best[0] > tol:
            raise PathPointError(
                k, target, "mm", f"is {best[0]:.3g} mm from every tip one tendon reaches (tensions up to "
                f"{fmax:g} N)", f"the tolerance is {tol:g} mm",
            )  # fmt: skip
        pull = np.zeros(m)
        pull[best[1]] = best[2]
        out[k] = forward_statics(element, ax, pull, frozen=frozen, **model).theta
    return out


def _desired_path(
    element: Element, ax: NDArray[np.int64], path: ArrayLike, target: str, frozen: FrozenShape | None,
    model: dict[str, Any],
) -> NDArray[np.float64]:  # fmt: skip
    if target == "theta":
        th = as_float_array(path, "path", element.n_segments, "rad")
        if th.ndim != 2 or len(th) < 2:
            raise InputError(
                f"a joint-angle path must have shape (K, {element.n_segments}), K >= 2, got {th.shape}"
            )
        return th
    if target == "tip":
        th = tip_path_to_theta(element, ax, path, frozen=frozen, **model)
        if len(th) < 2:
            raise InputError("a tip path needs at least two points")
        return th
    raise InputError(f"target must be 'theta' or 'tip', got {target!r}")


def _feedforward(
    element: Element, ax: NDArray[np.int64], path: NDArray[np.float64], frozen: FrozenShape | None,
    model: dict[str, Any],
) -> NDArray[np.float64]:  # fmt: skip
    """Non-negative inverse-statics tensions of every path point in the state's model (convex-side
    spans, cast memory, weight, self-contact); refuses what they cannot hold."""
    inv = inverse_statics(element, ax, path, frozen=frozen, nearest=False, **model)
    bad = np.flatnonzero(~inv.reachable)
    if bad.size:
        k = int(bad[0])
        if inv.interpenetrating is not None and inv.interpenetrating.reshape(-1)[k]:
            raise PathPointError(
                k,
                path[k],
                "rad",
                "passes bodies through each other (self-contact)",
                "give a path whose shapes stay apart",
            )
        residual = float(inv.residual[k])
        raise PathPointError(
            k, path[k], "rad", f"is not held by non-negative tensions (residual {residual:.3g} N·mm)",
            "give a path one tendon can reach",
        )  # fmt: skip
    return inv.forces_nonneg


class PathPointError(UnreachableError):
    """A point of a followed path no statics equilibrium holds: ``index`` (0-based) into the
    path, the ``point`` (joint angles in rad, or a tip position in mm: ``unit``), ``reason`` and
    ``hint`` in words (the CLI names the file's row, and degrees, instead)."""

    def __init__(self, index: int, point: NDArray[np.float64], unit: str, reason: str, hint: str) -> None:
        super().__init__(f"path[{index}] = {np.round(point, 6).tolist()} {unit} {reason}; {hint}")
        self.index, self.point, self.unit, self.reason, self.hint = index, point, unit, reason, hint


def _statics_model(state: MeltState | None, ax: NDArray[np.int64], gravity: ArrayLike) -> dict[str, Any]:
    """The statics options the feed-forward and the desired path share with the simulation: the
    state's convex-side model, cast memory (its springs' rest angles) and self-contact (on without
    a state), and the weight (None when zero)."""
    g = one_gravity(gravity)
    return {
        "convex": "wrap" if state is None else state.convex,
        "rest": None if state is None else state.rest(ax),
        "gravity": None if g is None or not any(g) else g,
        "self_contact": True if state is None else state.self_contact,
    }


def follow(
    element: Element,
    axes: ArrayLike,
    path: ArrayLike,
    *,
    duration: float = 2.0,
    hold: float = 0.5,
    target: str = "theta",
    state: MeltState | None = None,
    obstacles: Sequence[Obstacle] = (),
    gravity: ArrayLike = (0.0, 0.0, 0.0),
    gain: float = 2.0,
    damping_gain: float = 0.01,
    feedback: bool = True,
    control_dt: float = 1e-3,
    damping: float = DEFAULT_DAMPING_TIME,
    timestep: float = DEFAULT_TIMESTEP,
    progress: Callable[[float], None] | None = None,
) -> Tracking:
    """Follow a path of joint angles (or tip positions) in MuJoCo; report the tracking error.

    Parameters
    ----------
    element : Element
    axes : array_like of int, shape (N,)
    path : array_like, shape (K, N) or (K, 3)
        Joint angles (rad, ``target="theta"``) or tip positions (mm, ``target="tip"``), passed at
        equal time steps over ``duration``; linear in between, then held for ``hold`` seconds.
    duration, hold : float
        s.
    target : {"theta", "tip"}
        With "tip" the path's joint angles are statics equilibria (:func:`tip_path_to_theta`) in
        the state's model, contact-limited where the bodies would interpenetrate unless the
        state has ``self_contact=False`` (no state: contact on).
    state, obstacles, gravity, damping, timestep
        As for :func:`selaxis.simulate`. The feed-forward (and a "tip" path's angles) are solved
        in the state's statics model, its ``self_contact`` included.
    gain : float
        Proportional gain g_p (dimensionless, in units of the joint stiffness).
    damping_gain : float
        Derivative gain g_d, s.
    feedback : bool
        Add the feedback term (False: feed-forward only).
    control_dt : float
        Control period, s (the samples of the result).

    Returns
    -------
    Tracking

    Raises
    ------
    UnreachableError
        If a path point cannot be held by non-negative tensions.
    """
    mujoco = _mujoco()
    ax = _single_axes(element, axes)
    frozen = None if state is None else state.frozen
    T = positive_number("duration", duration, "s")
    hold = nonnegative_number("hold", hold, "s")
    feedback = boolean("feedback", feedback)
    gp = positive_number("gain", gain) if feedback else 0.0
    gd = positive_number("damping_gain", damping_gain, "s") if feedback else 0.0
    dt_c = positive_number("control_dt", control_dt, "s")
    statics = _statics_model(state, ax, gravity)
    desired_path = _desired_path(element, ax, path, target, frozen, statics)
    ff_path = _feedforward(element, ax, desired_path, frozen, statics)
    xml = to_mjcf(
        element,
        ax,
        state=state,
        obstacles=obstacles,
        gravity=gravity,
        damping=damping,
        timestep=timestep,
        check=False,
    )
    model = _checked_model(xml, len(tuple(obstacles)))
    data = mujoco.MjData(model)
    knots = np.linspace(0.0, T, len(desired_path))
    k_diag = np.diag(stiffness_matrix(element, ax))
    dt = float(model.opt.timestep)
    every = max(1, int(round(dt_c / dt)))
    n_steps = _run_steps(T + hold, dt, "duration + hold")
    if every > n_steps:  # one control step, at the start: nothing followed, nothing to report
        raise InputError(f"control_dt ({dt_c:g} s) is longer than duration + hold ({T + hold:g} s)")
    rows = []
    f = np.zeros(element.n_tendons)
    spans = span_model(element, ax, frozen, statics["convex"])  # the axes' and reference's alone
    for k in range(n_steps + 1):
        if k % every == 0:
            t = float(data.time)
            th_d = np.array([np.interp(t, knots, desired_path[:, i]) for i in range(element.n_segments)])
            f_ff = np.array([np.interp(t, knots, ff_path[:, j]) for j in range(element.n_tendons)])
            theta = data.qpos.copy()
            f = _command(spans, theta, data.qvel.copy(), th_d, f_ff, k_diag, (gp, gd))
            data.ctrl[:] = f
            rows.append((t, th_d, theta, f.copy(), f_ff))
            if progress is not None:
                progress(k / n_steps)
        if k < n_steps:
            mujoco.mj_step(model, data)
    _check_run(model, np.array([r[2] for r in rows]))
    return _tracking(element, ax, frozen, rows)


def _command(
    spans: SpanModel, theta: NDArray[np.float64], omega: NDArray[np.float64], th_d: NDArray[np.float64],
    f_ff: NDArray[np.float64], k_diag: NDArray[np.float64], gains: tuple[float, float],
) -> NDArray[np.float64]:  # fmt: skip
    """Tensions for the desired torque, ``argmin_{f >= 0} |P(theta) f - tau*|``. ``spans`` is the
    state's span model, made once for the run: the coupling matrices P = -(dL/dtheta)^T at the
    desired and the measured angles are its derivatives at both at once (the bits of
    :func:`~selaxis.coupling_matrix` at each, without its checks and its model built twice at
    every control step, three quarters of the step's time)."""
    gp, gd = gains
    if gp == 0.0 and gd == 0.0:
        return f_ff
    _, d1, _ = spans.spans(np.stack([th_d, theta]))
    P_d, P = -d1[0], -d1[1]
    tau = P_d @ f_ff + gp * k_diag * (th_d - theta) - gd * k_diag * omega
    from scipy.optimize import nnls  # here: scipy.optimize costs 0.5 s to import

    f, _ = nnls(P, tau)
    return f


def _tracking(
    element: Element, ax: NDArray[np.int64], frozen: FrozenShape | None, rows: list[Any]
) -> Tracking:
    time = np.array([r[0] for r in rows])
    desired = np.array([r[1] for r in rows])
    theta = np.array([r[2] for r in rows])
    forces = np.array([r[3] for r in rows])
    ff = np.array([r[4] for r in rows])
    tip = forward_kinematics(element, ax, theta, frozen=frozen).tip_position
    desired_tip = forward_kinematics(element, ax, desired, frozen=frozen).tip_position
    err = np.abs(theta - desired).max(axis=1)
    return Tracking(
        time,
        desired,
        theta,
        forces,
        ff,
        desired_tip,
        tip,
        err,
        float(np.sqrt(np.mean(err**2))),
        float(err.max()),
        np.linalg.norm(tip - desired_tip, axis=1),
    )


def plot_tracking(tracking: Tracking, fig: Any = None, title: str | None = None) -> Any:
    """Figure of desired (dashed) and simulated (solid) joint angles over time, in degrees, and the
    tip error below; returns the matplotlib Figure."""
    import matplotlib.pyplot as plt

    if not isinstance(tracking, Tracking):
        raise InputError(f"tracking must be a Tracking, got {type(tracking).__name__}")
    if fig is None:
        fig = plt.figure(figsize=(6.4, 4.8))
    top, bottom = fig.subplots(2, 1, sharex=True, height_ratios=(3, 1))
    t = tracking.time
    for i in range(tracking.theta.shape[1]):
        (line,) = top.plot(t, np.degrees(tracking.theta[:, i]), label=f"joint {i + 1} simulated")
        top.plot(
            t,
            np.degrees(tracking.desired[:, i]),
            "--",
            color=line.get_color(),
            label=f"joint {i + 1} desired",
        )
    top.set_ylabel("angle (deg)")
    top.legend(fontsize=7, ncol=2)
    top.set_title(
        title
        or f"trajectory following: rms error {np.degrees(tracking.rms_error):.2f} deg, "
        f"max {np.degrees(tracking.max_error):.2f} deg",
        fontsize=9,
    )
    bottom.plot(t, tracking.tip_error, color="k")
    bottom.set_ylabel("tip error (mm)")
    bottom.set_xlabel("time (s)")
    fig.tight_layout()
    return fig
