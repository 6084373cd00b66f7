"""The explorer's requests as plain functions: a JSON body in, plain data out.

Each handler checks its body (a bad field raises :class:`~selaxis.InputError` naming it, which the
app answers with HTTP 400) and then calls the public library: :func:`~selaxis.forward_statics`,
:func:`~selaxis.inverse_statics`, :func:`~selaxis.run_sequence`, :func:`~selaxis.plan`,
:func:`~selaxis.sweep_workspace`. The answers are the CLI's ``--json`` objects (built by the same
functions), so the explorer and ``selaxis ... --json`` never disagree. Degrees at this edge, as on
the CLI; mm and N throughout.
"""

from __future__ import annotations

import hashlib
import io
import math
import sys
from typing import Any, cast

import numpy as np

from .._config import element_from_dict
from .._errors import InputError
from .._scene import _scene
from ..cli._calibrate import uncertainty_dict
from ..cli._common import to_jsonable
from ..cli._core import equilibrium_dict, forward_dict, inverse_dict, sequence_dict
from ..cli._workspace import plan_dict
from ..geometry import Element, as_axes
from ..kinematics import FrozenShape, Memory, forward_kinematics
from ..outlines import _cut_axes
from ..plotting import LATTICE, MELTED, TENDON_COLORS
from ..sequences import MeltState, _states
from ..statics import Method, forward_statics, inverse_statics
from ..tendons import CONVEX_MODELS, ConvexModel
from ..uncertainty import propagate, propagate_sequence
from ..workspace import MODES

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

#: Largest tension a request may ask for, N (a guard against typing slips, far above the model's range).
FORCE_LIMIT = 1000.0
#: Uploaded element designs kept (the oldest is forgotten first).
MAX_UPLOADS = 64
#: Most tip points of a workspace cloud sent to the page.
CLOUD_POINTS = 4000
#: Most Monte Carlo samples an uncertainty request may ask for (the CLI's default 2000 takes a few
#: seconds here; the bound keeps one request from holding a server thread for many minutes).
MAX_SAMPLES = 20_000


# --------------------------------------------------------------------------- body fields
def _field(body: dict[str, Any], key: str, default: Any = ...) -> Any:
    if key not in body:
        if default is ...:
            raise InputError(f"{key}: missing (the request body needs {key!r})")
        return default
    return body[key]


def _numbers(value: Any, key: str, n: int, kind: type) -> list[Any]:
    """A JSON list of n numbers (whole numbers if ``kind`` is int), finite."""
    if not isinstance(value, list):
        raise InputError(f"{key}: give a list of {n} numbers, got {type(value).__name__}")
    if len(value) != n:
        raise InputError(f"{key}: give {n} values, got {len(value)}")
    out = []
    for v in value:
        x = _as_float(v)
        if x is None or (kind is int and not x.is_integer()):
            what = "whole number" if kind is int else "finite number"
            raise InputError(f"{key}: {v!r} is not a {what}")
        out.append(kind(x))
    return out


def _as_float(v: Any) -> float | None:
    """A JSON number as a finite float, or None (booleans, strings, inf, NaN, huge integers)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    try:
        x = float(v)
    except OverflowError:
        return None
    return x if math.isfinite(x) else None


def _axes(el: Element, value: Any, key: str = "axes") -> np.ndarray:
    return as_axes(el, np.array(_numbers(value, key, el.n_segments, int), dtype=np.int64), name=key)


def _forces(el: Element, value: Any, key: str = "forces") -> np.ndarray:
    f = np.array(_numbers(value, key, el.n_tendons, float))
    if (f < 0).any() or (f > FORCE_LIMIT).any():
        raise InputError(
            f"{key}: tensions must be in 0 .. {FORCE_LIMIT:g} N (tendons only pull), got {f.tolist()}"
        )
    return f


def _choice(body: dict[str, Any], key: str, allowed: tuple[str, ...], default: str) -> str:
    value = body.get(key, default)
    if value not in allowed:
        raise InputError(f"{key}: must be one of {', '.join(allowed)}, got {value!r}")
    return value


def _convex(body: dict[str, Any]) -> ConvexModel:
    return cast(ConvexModel, _choice(body, "convex", CONVEX_MODELS, "wrap"))


def _gravity(body: dict[str, Any]) -> tuple[float, float, float] | None:
    """Optional ``gravity``: [gx, gy, gz] in m/s^2 in the base frame (absent or null: weightless)."""
    value = body.get("gravity")
    if value is None:
        return None
    g = _numbers(value, "gravity", 3, float)
    return (float(g[0]), float(g[1]), float(g[2]))


def _contact(body: dict[str, Any]) -> bool:
    """Optional ``self_contact`` (default true, as in the library)."""
    return _flag(body, "self_contact", True)


def _flag(body: dict[str, Any], key: str, default: bool = False) -> bool:
    value = body.get(key, default)
    if not isinstance(value, bool):
        raise InputError(f"{key}: must be true or false, got {value!r}")
    return value


def _memory(body: dict[str, Any]) -> Memory:
    return cast(Memory, _choice(body, "memory", ("reference", "cast"), "reference"))


def _uncertainty(body: dict[str, Any]) -> tuple[int, int, str] | None:
    """Optional ``uncertainty``: ``{"samples": N, "seed": S}`` (as ``--uncertainty --samples N``),
    for a sequence also ``"tip": "after" | "loaded"`` (:func:`~selaxis.propagate_sequence`)."""
    value = body.get("uncertainty")
    if value is None or value is False:
        return None
    if not isinstance(value, dict):
        raise InputError(f'uncertainty: give {{"samples": N}} (1 .. {MAX_SAMPLES}), got {value!r}')
    samples = _whole(value, "samples", 2000, 1, MAX_SAMPLES, "uncertainty.samples")
    seed = _whole(value, "seed", 0, 0, 2**32 - 1, "uncertainty.seed")
    tip = value.get("tip", "after")
    if tip not in ("after", "loaded"):
        raise InputError(f"uncertainty.tip: must be one of after, loaded, got {tip!r}")
    return samples, seed, tip


def _positive(body: dict[str, Any], key: str, default: float, unit: str) -> float:
    value = body.get(key, default)
    x = _as_float(value)
    if x is None or x <= 0:
        raise InputError(f"{key}: must be a positive number ({unit}), got {value!r}")
    return x


def _whole(body: dict[str, Any], key: str, default: int, lo: int, hi: int, name: str | None = None) -> int:
    value = body.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise InputError(f"{name or key}: must be a whole number in {lo} .. {hi}, got {value!r}")
    return value


def _steps(el: Element, value: Any) -> list[tuple[np.ndarray, np.ndarray]]:
    if not isinstance(value, list) or not value:
        raise InputError('steps: give a non-empty list of {"axes": [...], "forces": [...]} objects')
    out = []
    for i, st in enumerate(value):
        if not isinstance(st, dict):
            raise InputError(f"steps[{i}]: must be an object with 'axes' and 'forces', got {st!r}")
        out.append(
            (
                _axes(el, _field(st, "axes"), f"steps[{i}].axes"),
                _forces(el, _field(st, "forces"), f"steps[{i}].forces"),
            )
        )
    return out


# --------------------------------------------------------------------------- elements
class Elements:
    """Element designs the server knows, by id: ``"default"`` (the one it started with) and each
    design uploaded as TOML text (id: a hash of the text, so the same file gets the same id)."""

    def __init__(self, default: Element) -> None:
        self._by_id: dict[str, Element] = {"default": default}

    def get(self, body: dict[str, Any]) -> Element:
        key = body.get("element", "default")
        if not isinstance(key, str) or key not in self._by_id:
            raise InputError(
                f"element: unknown element id {key!r}; load the design first (POST /api/element)"
            )
        return self._by_id[key]

    def load(self, text: Any, name: str = "uploaded.toml") -> str:
        if not isinstance(text, str):
            raise InputError("toml: give the element file's text as a string")
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise InputError(f"toml: {name}: not valid TOML: {exc}") from None
        el = element_from_dict(data, name)
        key = hashlib.sha1(text.encode()).hexdigest()[:12]
        self._by_id.pop(key, None)
        self._by_id[key] = el
        # Keep the default and the most recent uploads (dicts keep insertion order).
        uploads = [k for k in self._by_id if k != "default"]
        for old in uploads[: max(0, len(uploads) - MAX_UPLOADS)]:
            del self._by_id[old]
        return key


def element_info(el: Element, key: str) -> dict[str, Any]:
    """What the page needs to build its controls: segments, candidate lines, tendons."""
    return {
        "id": key,
        "name": el.name,
        "n_segments": el.n_segments,
        "n_tendons": el.n_tendons,
        "segment_lengths": list(el.segment_lengths),
        "width": el.width,
        "thickness": el.thickness,
        "candidates": [
            [
                {"index": j + 1, "name": c.name, "angle_deg": math.degrees(c.angle), "stiffness": c.stiffness}
                for j, c in enumerate(group)
            ]
            for group in el.candidates
        ],
        "tendons": [
            {"name": t.name or f"tendon {k + 1}", "y": t.y, "z": t.z} for k, t in enumerate(el.tendons)
        ],
    }


# --------------------------------------------------------------------------- what the page draws
def scene_dict(
    el: Element, bodies: np.ndarray, tip: np.ndarray, cut: np.ndarray, melted: np.ndarray, forces: np.ndarray
) -> dict[str, Any]:
    """The configuration figure's geometry (:mod:`selaxis._scene`, the one the figures draw), mm.

    Faces are polygons cut along the fold lines (colour, whether outlined); lattice pieces carry
    the (segment, axis) they belong to, so a click names the line to melt; tendons are polylines,
    ``pulled`` when their tension is positive. Plain lists (``tolist``), ready for JSON.
    """
    sc = _scene(el, bodies, tip, cut, melted, thickness=True)
    return {
        "faces": [
            {"points": f.tolist(), "color": c, "edged": e}
            for f, c, e in zip(sc.faces, sc.colors, sc.edged, strict=True)
        ],
        "lattice": [
            {"points": p.tolist(), "segment": i + 1, "axis": j, "melted": False}
            for p, (i, j) in zip(sc.lattice, sc.lattice_ids, strict=True)
        ]
        + [
            {"points": p.tolist(), "segment": i + 1, "axis": j, "melted": True}
            for p, (i, j) in zip(sc.melted, sc.melted_ids, strict=True)
        ],
        "tendons": [
            {
                "points": p.tolist(),
                "pulled": bool(forces[t] > 0),
                "force": float(forces[t]),
                "color": TENDON_COLORS[t % len(TENDON_COLORS)],
            }
            for t, p in enumerate(sc.tendons)
        ],
        "tip": tip.tolist(),
        "colors": {"melted": MELTED, "lattice": LATTICE},
    }


def _check(
    el: Element,
    axes: np.ndarray,
    theta: np.ndarray,
    frozen: FrozenShape | None,
    rest: np.ndarray | None = None,
    convex: ConvexModel = "wrap",
) -> dict[str, Any]:
    """The paper's inverse check: the forces that hold the shown angles (eq. 22), from the library.

    :func:`~selaxis.inverse_statics` is the weightless, contact-free model: with gravity or
    self-contact on, the forces back differ from the applied ones by what the weight or the
    contact carries (the page says so).
    """
    # No search for a nearest configuration (it costs ~100 equilibria): the check only reports.
    sol = inverse_statics(
        el,
        axes,
        theta,
        frozen=frozen,
        theta_tol=math.radians(1e-3),
        nearest=False,
        rest=rest,
        convex=convex,
    )
    out = to_jsonable(inverse_dict(axes, sol))
    out.pop("nearest", None)  # not searched
    return out


def _spread_view(u: dict[str, Any], tip: np.ndarray) -> dict[str, Any]:
    """What the page draws of a spread: the loaded tip's mean and std (mm) for the ±1 sigma band."""
    return {"tip_mean_mm": u["tip_mean_mm"], "tip_std_mm": u["tip_std_mm"], "tip_mm": tip[:3, 3].tolist()}


# --------------------------------------------------------------------------- the endpoints
def forward(elements: Elements, body: dict[str, Any]) -> dict[str, Any]:
    """``POST /api/forward``: ``{"axes", "forces"}`` -> the ``selaxis forward --json`` object.

    Optional ``method``, ``convex``, ``gravity`` ([gx, gy, gz], m/s^2), ``self_contact`` (bool,
    default true; false: the paper's model) and ``uncertainty`` (``{"samples": N, "seed": S}``:
    the Monte Carlo spread over the stiffness stds, :func:`~selaxis.propagate`, as
    ``--uncertainty --samples N --seed S``; at most :data:`MAX_SAMPLES` samples). With
    ``"view": true`` it adds ``view`` (the scene to draw and the inverse check).
    """
    el = elements.get(body)
    axes, forces = _axes(el, _field(body, "axes")), _forces(el, _field(body, "forces"))
    method = cast(Method, _choice(body, "method", ("energy", "fixed-point"), "energy"))
    convex, gravity, contact, spread = (
        _convex(body),
        _gravity(body),
        _contact(body),
        _uncertainty(body),
    )
    eq = forward_statics(
        el, axes, forces, method=method, convex=convex, gravity=gravity, self_contact=contact
    )
    out = to_jsonable(forward_dict(eq, convex, gravity))
    if spread is not None:
        u = propagate(
            el,
            axes,
            forces,
            samples=spread[0],
            seed=spread[1],
            convex=convex,
            gravity=gravity,
            self_contact=contact,
        )
        out |= to_jsonable(uncertainty_dict(u))
    if body.get("view"):
        poses = forward_kinematics(el, eq.axes, eq.theta)
        out["view"] = {
            "scene": scene_dict(el, poses.bodies, poses.tip, eq.axes, eq.axes, eq.forces),
            "check": _check(el, eq.axes, eq.theta, None, convex=convex),
            "bend_deg": out["theta_deg"],
            "spread": None if spread is None else _spread_view(out, poses.tip),
        }
    return out


def _run(el: Element, body: dict[str, Any]) -> list[MeltState]:
    """Every state of the sequence of ``body["steps"]`` from the flat strip (the last is its
    result), with the body's physics (convex, memory, gravity, contact)."""
    steps = _steps(el, _field(body, "steps"))
    start = MeltState(
        el,
        convex=_convex(body),
        memory=_memory(body),
        gravity=_gravity(body),
        self_contact=_contact(body),
    )
    return list(_states(start, steps))


def sequence(elements: Elements, body: dict[str, Any]) -> dict[str, Any]:
    """``POST /api/sequence``: ``{"steps": [{"axes", "forces"}, ...]}`` -> ``selaxis sequence --json``.

    Optional ``convex``, ``memory`` ("reference" | "cast"), ``gravity``, ``self_contact`` and
    ``uncertainty`` (as on ``/api/forward``, with :func:`~selaxis.propagate_sequence`). With
    ``"view": true`` it adds the last step drawn as :func:`~selaxis.plot_state` draws it (each
    joint cut along the last line melted there; ``previous``: the plates of the frozen shape it
    started from, None for one step), its equilibrium and the inverse check of its angles from
    the frozen reference it started from.
    """
    el = elements.get(body)
    states = _run(el, body)
    state = states[-1]
    out = to_jsonable(sequence_dict(state))
    spread = _uncertainty(body)
    if spread is not None:
        us = propagate_sequence(
            el,
            [(st.axes, st.forces) for st in state.steps],
            samples=spread[0],
            seed=spread[1],
            convex=state.convex,
            memory=state.memory,
            gravity=state.gravity,
            tip=spread[2],
            self_contact=state.self_contact,
        )
        for row, u in zip(out["steps"], us, strict=True):
            row.update(to_jsonable(uncertainty_dict(u)))
        out["tip_std_mm"] = out["steps"][-1]["tip_std_mm"]
        out["uncertainty"] = out["steps"][-1]["uncertainty"]
    if body.get("view"):
        out["view"] = _state_view(states[-2], state)
        last = out["steps"][-1]
        out["view"]["spread"] = None if spread is None else _spread_view(last, state.steps[-1].poses.tip)
        if spread is not None:
            out["view"]["equilibrium"] |= {k: last[k] for k in ("theta_std_deg", "tip_std_mm", "uncertainty")}
    return out


def _state_view(before_last: MeltState, state: MeltState) -> dict[str, Any]:
    """The view of ``state``'s last step; ``before_last`` is the state that step started from."""
    el, last = state.element, state.steps[-1]
    assert before_last.frozen is not None
    k = len(state.steps) - 1
    scene = scene_dict(el, last.poses.bodies, last.poses.tip, _cut_axes(state, k), last.axes, last.forces)
    # The frozen shape the step started from, drawn faded (as plot_state draws it): its plates only.
    previous = None
    if k > 0:
        before, cut = state.steps[k - 1], _cut_axes(state, k - 1)
        ghost = _scene(el, before.poses.bodies, before.poses.tip, cut, cut, thickness=True)
        previous = [f.tolist() for f in ghost.faces]
    return {
        "scene": scene,
        "previous": previous,
        "check": _check(
            el, last.axes, last.theta, before_last.frozen, before_last.rest(last.axes), state.convex
        ),
        "equilibrium": to_jsonable(equilibrium_dict(last.equilibrium)),
        "bend_deg": np.degrees(state.bend).tolist(),
    }


def inverse(elements: Elements, body: dict[str, Any]) -> dict[str, Any]:
    """``POST /api/inverse``: ``{"axes", "theta_deg"}`` -> the ``selaxis inverse --json`` object.

    Optional ``force_max`` (N), ``tol_deg`` and ``convex`` as the CLI's options and defaults.
    """
    el = elements.get(body)
    axes = _axes(el, _field(body, "axes"))
    theta = np.radians(_numbers(_field(body, "theta_deg"), "theta_deg", el.n_segments, float))
    force_max = _positive(body, "force_max", 50.0, "N")
    tol_deg = _positive(body, "tol_deg", 1e-3, "deg")  # the CLI's --tol default
    convex = _convex(body)
    sol = inverse_statics(
        el,
        axes,
        theta,
        convex=convex,
        force_max=force_max,
        theta_tol=math.radians(tol_deg),
    )
    return to_jsonable(inverse_dict(axes, sol))


def plan_request(elements: Elements, body: dict[str, Any]) -> tuple[Element, dict[str, Any]]:
    """Checked arguments of :func:`selaxis.plan` for ``POST /api/plan`` (run as a job)."""
    el = elements.get(body)
    target = _numbers(_field(body, "target"), "target", 3, float)
    kwargs = {
        "target": target,
        "steps": _whole(body, "steps", 1, 1, 3),
        "tol": _positive(body, "tol", 0.5, "mm"),
        "force_max": _positive(body, "force_max", 20.0, "N"),
        "convex": _convex(body),
        "gravity": _gravity(body),
        "self_contact": _contact(body),
    }
    return el, kwargs


def run_plan(el: Element, kwargs: dict[str, Any], progress: Any) -> dict[str, Any]:
    from ..planning import plan

    kwargs = dict(kwargs)
    target = kwargs.pop("target")
    return to_jsonable(plan_dict(plan(el, target, progress=progress, **kwargs)))


def workspace_request(elements: Elements, body: dict[str, Any]) -> tuple[Element, dict[str, Any]]:
    """Checked arguments of :func:`selaxis.sweep_workspace` for ``POST /api/workspace`` (run as a job)."""
    el = elements.get(body)
    kwargs = {
        "mode": _choice(body, "mode", tuple(MODES), "selective"),
        "force_max": _positive(body, "force_max", 20.0, "N"),
        "n_forces": _whole(body, "n_forces", 20, 1, 200),
        "steps": _whole(body, "steps", 2, 1, 4),
        "samples_per_step": _whole(body, "samples_per_step", 1000, 1, 100_000),
        "convex": _convex(body),
        "self_contact": _contact(body),
    }
    return el, kwargs


def run_workspace(el: Element, kwargs: dict[str, Any], progress: Any) -> dict[str, Any]:
    from ..workspace import sweep_workspace

    res = sweep_workspace(el, progress=progress, **kwargs)
    pts = res.tip_position
    if len(pts) > CLOUD_POINTS:
        pts = pts[np.random.default_rng(0).choice(len(pts), CLOUD_POINTS, replace=False)]
    out = to_jsonable(res.summary())
    out["points"] = pts.tolist()
    return out


def figure(elements: Elements, body: dict[str, Any]) -> tuple[bytes, str]:
    """``POST /api/figure``: the current state drawn by the library's figures, PNG or SVG bytes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..plotting import plot_state

    el = elements.get(body)
    fmt = _choice(body, "format", ("png", "svg"), "png")
    ax = plot_state(_run(el, body)[-1], show_tip_frame=True)
    buf = io.BytesIO()
    ax.figure.savefig(buf, format=fmt, dpi=150, bbox_inches="tight")
    plt.close(ax.figure)
    return buf.getvalue(), "image/png" if fmt == "png" else "image/svg+xml"
