"""Dynamics and contact of an element, simulated with MuJoCo (the model of :func:`selaxis.to_mjcf`).

:func:`simulate` applies a tendon-force profile (constant, a linear ramp, or a time series read from
CSV by :func:`read_profile`) to the exported model and samples the motion: joint angles (rad,
equal to selaxis's theta), tip position (mm), normal contact forces on each obstacle and between
pieces of the strip (N), and whether and when the motion settled. Units at this interface are
selaxis's (mm, N, rad) plus seconds; the MJCF inside is SI (see ``docs/mujoco.md``).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._arrays import as_float_array, as_forces, positive_number
from ._errors import InputError
from .geometry import Element, _check_element
from .kinematics import FrozenShape
from .mjcf import DEFAULT_DAMPING_TIME, DEFAULT_TIMESTEP, M_PER_MM, to_mjcf
from .obstacles import Cylinder, Obstacle, wrap_cylinder
from .sequences import MeltState

__all__ = [
    "ForceProfile",
    "Simulation",
    "animate_simulation",
    "grasp_pen",
    "plot_grasp",
    "read_profile",
    "simulate",
]

#: Default sampling interval of the returned trajectory, s.
DEFAULT_SAMPLE_DT = 0.005
#: Default settling tolerance on the joint angles, rad.
DEFAULT_SETTLE_TOL = 1e-3
#: How long the angles must stay within the tolerance to count as settled, s.
DEFAULT_SETTLE_WINDOW = 0.1


def _readonly(*arrays: NDArray[Any]) -> None:
    for a in arrays:
        a.setflags(write=False)


def _mujoco() -> Any:
    try:
        import mujoco
    except ImportError:  # pragma: no cover - installed by `pip install selaxis[dynamics]`
        raise InputError("dynamics need the mujoco package: pip install 'selaxis[dynamics]'") from None
    return mujoco


def _compile(xml: str) -> Any:
    """A MuJoCo model from MJCF text; a compile failure is one InputError line."""
    mujoco = _mujoco()
    try:
        return mujoco.MjModel.from_xml_string(xml)
    except ValueError as exc:
        raise InputError(f"MuJoCo cannot compile the exported model: {str(exc).splitlines()[0]}") from None


#: How far (rad) a sampled angle may lie beyond its hinge's range before the run counts as lost.
#: MuJoCo's joint limits are soft: a joint pressed on its limit goes past it, the further the
#: larger the tensions and the timestep (the default element, default timestep, 0.2 s ramp: 0.03
#: rad at 20 N on axes (3, 0, 3), 0.12 rad with all three transverse, 0.1 rad at 40 N on (1, 0,
#: 3)); a run the integrator has lost goes on far past (0.96 rad at 60 N, 28 rad at 1000 N). A
#: timestep ten times smaller keeps every one of those within 0.04 rad. What a run kept goes
#: past its limits is its ``limit_excess``.
LIMIT_SLACK = 0.5


#: The most timesteps one run takes: MuJoCo steps this model some 1e4 times a wall second here, so
#: 1e8 is hours (a duration of 1e9 s, or a timestep of 1e-9 s, ran without end).
MAX_STEPS = 100_000_000


def _run_steps(duration: float, dt: float, name: str = "duration") -> int:
    """The number of timesteps ``dt`` in ``duration`` (s), at least one: a duration shorter than
    one timestep would simulate nothing and report its start as the result."""
    n_steps = int(round(duration / dt))
    if n_steps < 1:
        raise InputError(f"{name} ({duration:g} s) is shorter than one timestep ({dt:g} s)")
    if n_steps > MAX_STEPS:
        raise InputError(
            f"{name} ({duration:g} s) is {n_steps:.3g} timesteps of {dt:g} s, more than {MAX_STEPS:.0e} "
            "(hours of MuJoCo's time): simulate less, or on a longer timestep"
        )
    return n_steps


def _hinge_ranges(model: Any, n: int) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """The first ``n`` hinges' ranges in the MuJoCo model (rad, lower and upper) and which are
    limited."""
    return model.jnt_range[:n, 0], model.jnt_range[:n, 1], model.jnt_limited[:n] != 0


def _check_run(model: Any, theta: NDArray[np.float64]) -> NDArray[np.float64]:
    """How far (rad, >= 0) each joint went beyond its hinge's range over the samples (T, N),
    shape (N,); a run the integrator lost refused: angles not finite, or beyond a range by more
    than :data:`LIMIT_SLACK` (the first such sample and joint named)."""
    if not np.all(np.isfinite(theta)):
        raise InputError("the simulation became unstable (non-finite angles); use a smaller timestep")
    lower, upper, limited = _hinge_ranges(model, theta.shape[-1])
    beyond = np.where(limited, np.maximum(theta - upper, lower - theta), 0.0)
    if beyond.max(initial=0.0) > LIMIT_SLACK:
        k, i = np.unravel_index(int(np.argmax(beyond)), beyond.shape)
        raise InputError(
            f"the simulation became unstable: joint {i + 1} reached {theta[k, i]:.3g} rad, "
            f"{beyond[k, i]:.3g} rad beyond its limit ({lower[i]:.3g} to {upper[i]:.3g} rad); "
            "use a smaller timestep (or smaller tensions)"
        )
    excess: NDArray[np.float64] = np.maximum(beyond.max(axis=0, initial=0.0), 0.0)
    return excess


def _check_start(model: Any, theta: NDArray[np.float64]) -> None:
    """Refuse starting angles (N,) outside the hinges' ranges (rad)."""
    lower, upper, limited = _hinge_ranges(model, theta.shape[-1])
    outside = limited & ((theta < lower) | (theta > upper))
    if outside.any():
        i = int(np.flatnonzero(outside)[0])
        raise InputError(
            f"initial_theta of joint {i + 1} is {theta[i]:.6g} rad, outside its limits "
            f"({lower[i]:.6g} to {upper[i]:.6g} rad)"
        )


def _checked_model(xml: str, n_obstacles: int) -> Any:
    """The MuJoCo model of exported MJCF text, refused where one of its ``n_obstacles`` obstacles
    overlaps the strip at rest (:func:`_rest_overlaps`)."""
    model = _compile(xml)
    _rest_overlaps(model, n_obstacles)
    return model


def _obstacle_geoms(model: Any, n_obstacles: int) -> NDArray[np.int64]:
    mujoco = _mujoco()
    return np.array(
        [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"obstacle{k + 1}") for k in range(n_obstacles)],
        dtype=np.int64,
    )


def _rest_overlaps(model: Any, n_obstacles: int) -> None:
    """Refuse obstacles that overlap the strip in its rest shape (qpos = 0, the state's reference).

    Measured with MuJoCo's signed geom distance for every piece, including the base piece, whose
    contacts with static obstacles MuJoCo never computes (both are fixed to the world)."""
    if n_obstacles == 0:
        return
    mujoco = _mujoco()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    pieces = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"piece{b}") for b in range(model.nbody - 1)]
    for k, gid in enumerate(_obstacle_geoms(model, n_obstacles)):
        for b, pid in enumerate(pieces):
            dist = mujoco.mj_geomDistance(model, data, pid, int(gid), 1.0, None)
            if dist < 0:
                raise InputError(
                    f"obstacles[{k}] overlaps piece {b} of the strip at rest (by {-dist / M_PER_MM:.3g} mm); "
                    "move it clear of the strip"
                )


def grasp_pen(
    element: Element,
    axes: ArrayLike,
    theta: ArrayLike,
    *,
    frozen: FrozenShape | None = None,
    squeeze: float = 0.7,
    clearance: float = 0.1,
) -> Cylinder:
    """A pen to grasp: the cylinder the statics shape wraps (:func:`selaxis.wrap_cylinder`), made
    ``squeeze`` mm thicker, with its axis moved along z until the flat strip clears it by
    ``clearance`` mm. The strip, closing from flat, meets it before reaching the statics shape and
    presses on it (the paper's Fig. 6, where the pen was fitted to the shape afterwards).

    Parameters
    ----------
    element : Element
    axes : array_like of int, shape (N,)
    theta : array_like, shape (N,)
        The statics shape, rad (for example ``forward_statics(...).theta``).
    frozen : FrozenShape, optional
        Reference of ``theta`` (a melt state); the clearance is then measured from the flat strip
        only, and the export refuses a pen that overlaps the frozen shape.
    squeeze, clearance : float
        mm.

    Returns
    -------
    Cylinder
    """
    pen = wrap_cylinder(element, axes, theta, frozen=frozen)
    radius = pen.radius + positive_number("squeeze", squeeze, "mm")
    gap = positive_number("clearance", clearance, "mm")
    side = math.copysign(1.0, float(pen.point[2]) or 1.0)
    point = pen.point.copy()
    point[2] = side * (0.5 * element.thickness + radius + gap)
    return Cylinder(point, pen.direction, radius, pen.extent)


# ----------------------------------------------------------------------------- force profiles
@dataclass(frozen=True)
class ForceProfile:
    """Tendon tensions over time, linear between samples and held after the last one.

    Attributes
    ----------
    time : ndarray, shape (K,)
        Sample times, s, strictly increasing, starting at or after 0 (before the first sample the
        first tensions hold).
    forces : ndarray, shape (K, m)
        Tensions, N, non-negative.
    """

    time: NDArray[np.float64]
    forces: NDArray[np.float64]

    def __post_init__(self) -> None:
        t = as_float_array(self.time, "profile time", unit="s").reshape(-1)
        f = as_float_array(self.forces, "profile forces", unit="N")
        if f.ndim != 2 or f.shape[0] != t.shape[0] or t.shape[0] == 0:
            raise InputError(
                f"profile forces must have shape (K, m) with K = {t.shape[0]} times, got {f.shape}"
            )
        if np.any(t < 0) or np.any(np.diff(t) <= 0):
            raise InputError("profile time must start at or after 0 s and increase strictly")
        as_forces(f, f.shape[1], "profile forces")
        t, f = t.copy(), f.copy()
        _readonly(t, f)
        object.__setattr__(self, "time", t)
        object.__setattr__(self, "forces", f)

    @classmethod
    def constant(cls, forces: ArrayLike, ramp: float = 0.0) -> ForceProfile:
        """``forces`` (m,) in N, reached linearly over ``ramp`` seconds (0: applied at once)."""
        f = np.asarray(as_float_array(forces, "forces", unit="N"), dtype=float)
        if f.ndim != 1:
            raise InputError(f"forces must have shape (m,), got {f.shape}")
        ramp = float(ramp)
        if not math.isfinite(ramp) or ramp < 0:
            raise InputError(f"ramp must be a duration >= 0 s, got {ramp!r}")
        if ramp == 0:
            return cls(np.array([0.0]), f[None])
        return cls(np.array([0.0, ramp]), np.stack([np.zeros_like(f), f]))

    @property
    def n_tendons(self) -> int:
        return int(self.forces.shape[1])

    @property
    def end(self) -> float:
        """Time after which the tensions stay constant, s."""
        return float(self.time[-1])

    def at(self, t: ArrayLike) -> NDArray[np.float64]:
        """Tensions at times ``t`` (...), N, shape (..., m)."""
        tt = np.asarray(t, dtype=float)
        cols = [np.interp(tt, self.time, self.forces[:, j]) for j in range(self.n_tendons)]
        return np.stack(cols, axis=-1)


def _numeric_rows(path: str | Path) -> list[tuple[int, list[float]]]:
    """The rows of a CSV file as (line number, finite numbers); blank lines, ``#`` comments and a
    header line are skipped. Any other cell that is not a finite number is one InputError naming
    the file and row, as is a file that cannot be read or is not UTF-8 (the library's one reader
    of text files, :func:`selaxis.io._read_text`)."""
    from .io import _read_text

    path, text = _read_text(path, InputError)
    out: list[tuple[int, list[float]]] = []
    for lineno, row in enumerate(csv.reader(text.splitlines()), start=1):
        cells = [c.strip() for c in row]
        if not cells or all(c == "" for c in cells) or cells[0].startswith("#"):
            continue
        try:
            values = [float(c) for c in cells]
        except ValueError:
            if lineno == 1:
                continue  # a header such as "t,f1,f2"
            raise InputError(f"{path}: row {lineno}: {row!r} is not a list of numbers") from None
        if not all(math.isfinite(v) for v in values):
            raise InputError(f"{path}: row {lineno}: values must be finite, got {row!r}")
        out.append((lineno, values))
    return out


def read_profile(path: str | Path, n_tendons: int | None = None) -> ForceProfile:
    """Read a force profile from CSV rows ``t, f1, f2, ...`` (s, N); a header line is allowed.

    Raises
    ------
    InputError
        Naming the file and row of the first bad value (wrong number of columns, not a number,
        negative tension, times not increasing).
    """
    rows: list[list[float]] = []
    for lineno, values in _numeric_rows(path):
        width = 1 + n_tendons if n_tendons is not None else len(rows[0]) if rows else len(values)
        if len(values) != width or width < 2:
            raise InputError(
                f"{path}: row {lineno} has {len(values)} columns; expected {max(width, 2)} (t, f1 .. fm)"
            )
        if any(v < 0 for v in values[1:]):
            raise InputError(f"{path}: row {lineno}: tensions must be >= 0 N (tendons only pull)")
        if rows and values[0] <= rows[-1][0]:
            raise InputError(f"{path}: row {lineno}: time {values[0]:g} s does not increase")
        rows.append(values)
    if not rows:
        raise InputError(f"{path}: no rows t, f1, f2, ... found")
    arr = np.array(rows)
    try:
        return ForceProfile(arr[:, 0], arr[:, 1:])
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None


# ----------------------------------------------------------------------------- the result
@dataclass(frozen=True)
class Simulation:
    """A simulated motion, sampled every ``sample_dt`` (arrays read-only).

    Attributes
    ----------
    time : ndarray, shape (T,)
        s.
    theta : ndarray, shape (T, N)
        Joint angles, rad, from the state's reference (= MuJoCo qpos; positive bends toward +z).
    tip : ndarray, shape (T, 3)
        Tip position in the base frame, mm.
    forces : ndarray, shape (T, m)
        Tendon tensions applied, N.
    contact_force : ndarray, shape (T, K)
        Total normal contact force between the strip and each obstacle, N.
    self_contact : ndarray, shape (T,)
        Total normal contact force between non-adjacent pieces of the strip, N.
    settled : bool
        The angles stayed within ``settle_tol`` of their final values for at least
        ``settle_window`` seconds after the forces stopped changing.
    settle_time : float or None
        The first sample time from which they stayed there, s (None if not settled).
    axes : ndarray of int, shape (N,)
    state : MeltState or None
    obstacles : tuple of Obstacle
    limit_excess : ndarray, shape (N,)
        How far each joint went beyond its limit over the run, rad (0: never). MuJoCo's limits
        are soft, so a joint pressed on one goes a little past it; more than a few hundredths of
        a radian says the timestep is too coarse for the tensions (a run beyond
        :data:`LIMIT_SLACK` is refused as lost).
    """

    time: NDArray[np.float64]
    theta: NDArray[np.float64]
    tip: NDArray[np.float64]
    forces: NDArray[np.float64]
    contact_force: NDArray[np.float64]
    self_contact: NDArray[np.float64]
    settled: bool
    settle_time: float | None
    axes: NDArray[np.int64]
    state: MeltState | None = None
    obstacles: tuple[Obstacle, ...] = field(default=())
    limit_excess: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        _readonly(
            self.time,
            self.theta,
            self.tip,
            self.forces,
            self.contact_force,
            self.self_contact,
            self.axes,
            self.limit_excess,
        )


@dataclass
class _Recorder:
    """Samples of a running simulation (internal, mutable while it runs)."""

    time: list[float] = field(default_factory=list)
    theta: list[NDArray[np.float64]] = field(default_factory=list)
    tip: list[NDArray[np.float64]] = field(default_factory=list)
    forces: list[NDArray[np.float64]] = field(default_factory=list)
    contact: list[NDArray[np.float64]] = field(default_factory=list)
    self_contact: list[float] = field(default_factory=list)


def _contact_forces(mujoco: Any, model: Any, data: Any, obstacle_ids: NDArray[np.int64]) -> tuple:
    """Normal contact force on each obstacle and between pieces of the strip, N."""
    on_obstacle = np.zeros(len(obstacle_ids))
    self_force = 0.0
    wrench = np.zeros(6)
    for k in range(data.ncon):
        c = data.contact[k]
        mujoco.mj_contactForce(model, data, k, wrench)
        hit = np.flatnonzero((obstacle_ids == c.geom1) | (obstacle_ids == c.geom2))
        if hit.size:
            on_obstacle[hit[0]] += wrench[0]
        else:
            self_force += wrench[0]
    return on_obstacle, self_force


def _record(
    rec: _Recorder,
    mujoco: Any,
    model: Any,
    data: Any,
    tip_site: int,
    obstacle_ids: Any,
    ctrl: NDArray[np.float64],
) -> None:
    rec.time.append(float(data.time))
    rec.theta.append(data.qpos.copy())
    rec.tip.append(data.site_xpos[tip_site] / M_PER_MM)
    rec.forces.append(np.array(ctrl, dtype=float))
    on_obstacle, self_force = _contact_forces(mujoco, model, data, obstacle_ids)
    rec.contact.append(on_obstacle)
    rec.self_contact.append(self_force)


def _settling(
    time: NDArray[np.float64], theta: NDArray[np.float64], after: float, tol: float, window: float
) -> tuple[bool, float | None]:
    """Whether and when the angles settled: the first sample time ``>= after`` from which every
    later sample lies within ``tol`` (rad) of the last one, if that lasts at least ``window`` s."""
    dev = np.abs(theta - theta[-1]).max(axis=-1)
    outside = np.flatnonzero((dev > tol) | (time < after))
    first = 0 if outside.size == 0 else int(outside[-1]) + 1
    if first >= len(time):
        return False, None
    t0 = float(time[first])
    if time[-1] - t0 < window:
        return False, None
    return True, t0


def _as_profile(
    element: Element, forces: ArrayLike | ForceProfile, ramp: float, duration: float
) -> ForceProfile:
    if isinstance(forces, ForceProfile):
        if ramp:
            raise InputError("give either a ForceProfile or constant forces with a ramp, not both")
        profile = forces
    else:
        f = as_forces(forces, element.n_tendons)
        if f.ndim != 1:
            raise InputError(f"forces must have shape ({element.n_tendons},) (one simulation), got {f.shape}")
        profile = ForceProfile.constant(f, ramp)
        if ramp > duration:  # the forces never reached: no run to compare with their statics
            raise InputError(
                f"ramp ({ramp:g} s) is longer than duration ({duration:g} s): the forces would not reach "
                "their values"
            )
    if profile.n_tendons != element.n_tendons:
        raise InputError(
            f"the force profile has {profile.n_tendons} tendons, the element {element.n_tendons}"
        )
    return profile


def simulate(
    element: Element,
    axes: ArrayLike,
    forces: ArrayLike | ForceProfile,
    *,
    duration: float = 1.0,
    ramp: float = 0.0,
    state: MeltState | None = None,
    obstacles: Sequence[Obstacle] = (),
    gravity: ArrayLike = (0.0, 0.0, 0.0),
    convex: str = "wrap",
    damping: float = DEFAULT_DAMPING_TIME,
    timestep: float = DEFAULT_TIMESTEP,
    sample_dt: float = DEFAULT_SAMPLE_DT,
    settle_tol: float = DEFAULT_SETTLE_TOL,
    settle_window: float = DEFAULT_SETTLE_WINDOW,
    initial_theta: ArrayLike | None = None,
    progress: Callable[[float], None] | None = None,
) -> Simulation:
    """Simulate the element under a tendon-force profile with MuJoCo, from rest.

    The model is :func:`selaxis.to_mjcf` of the same arguments: hinges with the joint stiffness and a
    damping ``k_i * damping``, tendons wrapping the fold lines, motors whose control is the tension.
    Starts at rest in the state's reference (``theta = 0``) unless ``initial_theta`` is given.

    Parameters
    ----------
    element : Element
    axes : array_like of int, shape (N,)
    forces : array_like, shape (m,), or ForceProfile
        Constant tensions in N (reached over ``ramp`` seconds), or a profile over time.
    duration : float
        Simulated time, s.
    ramp : float
        Linear ramp of constant forces, s.
    state, obstacles, gravity, convex, damping, timestep
        As for :func:`selaxis.to_mjcf` (gravity in m/s^2, damping a relaxation time in s).
    sample_dt : float
        Sampling interval of the returned trajectory, s.
    settle_tol, settle_window : float
        Settling: within ``settle_tol`` rad of the final angles for ``settle_window`` s.
    initial_theta : array_like, shape (N,), optional
        Starting angles, rad (at rest).
    progress : callable, optional
        Called with the fraction done (0..1) at every sample.

    Returns
    -------
    Simulation
    """
    _check_element(element)
    mujoco = _mujoco()
    T = positive_number("duration", duration, "s")
    profile = _as_profile(element, forces, ramp, T)
    dt_sample = positive_number("sample_dt", sample_dt, "s")
    tol = positive_number("settle_tol", settle_tol, "rad")
    window = positive_number("settle_window", settle_window, "s")
    obs = tuple(obstacles)
    xml = to_mjcf(
        element,
        axes,
        state=state,
        obstacles=obs,
        gravity=gravity,
        convex=convex,
        damping=damping,
        timestep=timestep,
        check=False,
    )
    model = _checked_model(xml, len(obs))
    data = mujoco.MjData(model)
    n_steps = _run_steps(T, float(model.opt.timestep))
    if initial_theta is not None:
        start = as_float_array(initial_theta, "initial_theta", element.n_segments, "rad")
        if start.shape != (element.n_segments,):
            raise InputError(f"initial_theta must have shape ({element.n_segments},), got {start.shape}")
        _check_start(model, start)
        data.qpos[:] = start
    mujoco.mj_forward(model, data)
    tip_site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tip")
    obstacle_ids = _obstacle_geoms(model, len(obs))
    rec = _Recorder()
    _run(mujoco, model, data, profile, n_steps, dt_sample, rec, tip_site, obstacle_ids, progress)
    time = np.array(rec.time)
    theta = np.array(rec.theta)
    excess = _check_run(model, theta)
    settled, settle_time = _settling(time, theta, profile.end, tol, window)
    from .geometry import as_axes

    return Simulation(
        time,
        theta,
        np.array(rec.tip),
        np.array(rec.forces),
        np.array(rec.contact).reshape(len(time), len(obs)),
        np.array(rec.self_contact),
        settled,
        settle_time,
        as_axes(element, axes).copy(),
        state,
        obs,
        excess,
    )


def _run(
    mujoco: Any,
    model: Any,
    data: Any,
    profile: ForceProfile,
    n_steps: int,
    dt_sample: float,
    rec: _Recorder,
    tip_site: int,
    obstacle_ids: Any,
    progress: Callable[[float], None] | None,
) -> None:
    """Take ``n_steps`` timesteps, setting the tensions every step and sampling every ``dt_sample``."""
    dt = float(model.opt.timestep)
    every = max(1, int(round(dt_sample / dt)))
    ctrl = profile.at(0.0)
    data.ctrl[:] = ctrl
    _record(rec, mujoco, model, data, tip_site, obstacle_ids, ctrl)
    changing_until = profile.end
    for k in range(1, n_steps + 1):
        t_next = data.time  # the force during the step is the one at its start
        if t_next <= changing_until + dt:
            ctrl = profile.at(t_next)
            data.ctrl[:] = ctrl
        mujoco.mj_step(model, data)
        if k % every == 0 or k == n_steps:
            mujoco.mj_forward(model, data)  # contacts and sites at the sampled state
            _record(rec, mujoco, model, data, tip_site, obstacle_ids, ctrl)
            if progress is not None:
                progress(k / n_steps)


def animate_simulation(
    element: Element, sim: Simulation, *, n_frames: int = 40, fig: Any = None, interval_ms: float = 80.0
) -> Any:
    """GIF-ready animation of a simulated motion, drawn by selaxis's own plotting (no OpenGL), with
    the obstacles; save it with ``anim.save("motion.gif", writer=PillowWriter(fps=12))``.

    Parameters
    ----------
    element : Element
    sim : Simulation
    n_frames : int
        Frames, taken at equal times from the samples.
    """
    from .animation import _animate
    from .kinematics import forward_kinematics
    from .mjcf import _piece_axes
    from .plotting._draw import _describe

    if not isinstance(sim, Simulation):
        raise InputError(f"sim must be a Simulation, got {type(sim).__name__}")
    if int(n_frames) < 2:
        raise InputError(f"n_frames must be at least 2, got {n_frames}")
    frozen = None if sim.state is None else sim.state.frozen
    bend0 = 0.0 if sim.state is None else sim.state.bend
    cut = _piece_axes(element, sim.axes, sim.state)
    idx = np.unique(np.linspace(0, len(sim.time) - 1, int(n_frames)).round().astype(int))
    frames = [
        {
            "poses": forward_kinematics(element, sim.axes, sim.theta[k], frozen=frozen),
            "cut": cut,
            "melted": sim.axes,
            "angles": bend0 + sim.theta[k],
            "forces": sim.forces[k],
            "title": f"t = {sim.time[k]:.2f} s: " + _describe(element, sim.axes, sim.forces[k]),
        }
        for k in idx
    ]
    return _animate(frames, element, fig, interval_ms, obstacles=sim.obstacles)


def plot_grasp(
    element: Element,
    axes: ArrayLike,
    forces: ArrayLike,
    *,
    duration: float = 1.0,
    ramp: float = 0.3,
    fig: Any = None,
) -> tuple[Any, Simulation, Cylinder]:
    """The paper's Fig. 6 simulated: the statics shape around its fitted pen beside the simulated
    grasp of a thicker pen (:func:`grasp_pen`), and the joint angles and contact force over time.

    Returns
    -------
    fig : Figure
    sim : Simulation
    pen : Cylinder
    """
    import matplotlib.pyplot as plt

    from .plotting import plot_configuration
    from .statics import forward_statics

    eq = forward_statics(element, axes, forces)
    fitted = wrap_cylinder(element, axes, eq.theta)
    pen = grasp_pen(element, axes, eq.theta)
    sim = simulate(element, axes, forces, duration=duration, ramp=ramp, obstacles=[pen])
    if fig is None:
        fig = plt.figure(figsize=(13.2, 4.2))
    a1 = fig.add_subplot(1, 3, 1, projection="3d")
    a2 = fig.add_subplot(1, 3, 2, projection="3d")
    a3 = fig.add_subplot(1, 3, 3)
    view = (math.radians(8.0), math.atan2(pen.direction[1], pen.direction[0]) - math.pi)  # rad
    plot_configuration(
        element,
        axes,
        eq.theta,
        ax=a1,
        forces=forces,
        obstacles=[fitted],
        view=view,
        title=f"statics: pen of {2 * fitted.radius:.1f} mm fitted afterwards",
    )
    plot_configuration(
        element,
        axes,
        sim.theta[-1],
        ax=a2,
        forces=sim.forces[-1],
        obstacles=[pen],
        view=view,
        title=f"MuJoCo: grasps a {2 * pen.radius:.1f} mm pen, {sim.contact_force[-1, 0]:.2f} N contact",
    )
    for i in range(sim.theta.shape[1]):
        a3.plot(sim.time, np.degrees(sim.theta[:, i]), label=f"joint {i + 1}")
    for i, th in enumerate(np.degrees(eq.theta)):
        a3.axhline(th, ls=":", color=f"C{i}", lw=0.8)
    a3.set_xlabel("time (s)")
    a3.set_ylabel("angle (deg); dotted: statics without the pen")
    twin = a3.twinx()
    twin.plot(sim.time, sim.contact_force[:, 0], "k--", label="contact force")
    twin.set_ylabel("contact force on the pen (N)")
    a3.legend(loc="lower right", fontsize=8)
    twin.legend(loc="center right", fontsize=8)
    a3.set_title("closing onto the pen (upper tendon ramped to 14 N)", fontsize=9)
    fig.tight_layout()
    return fig, sim, pen
