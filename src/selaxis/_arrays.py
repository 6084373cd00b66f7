"""Input checks shared by the public functions (errors at the boundary, STYLE point 9)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._errors import InputError

#: Relative scale of "zero" in float64 computations, used to build dtype-scaled thresholds.
EPS = float(np.finfo(np.float64).eps)


def as_float_array(
    value: ArrayLike, name: str, last: int | None = None, unit: str = "", *, finite: bool = True
) -> NDArray[np.float64]:
    """Return ``value`` as a finite float64 array whose last dimension is ``last`` (if given);
    with ``finite=False`` NaN and inf are left for the caller to judge (a missing reading, an
    unidentified parameter's variance).

    Booleans, complex numbers, strings and None are refused, not converted: NumPy would read
    ``True`` as 1, drop an imaginary part, parse ``"5"`` as 5 and read None as NaN.
    """
    if value is None:
        raise InputError(f"{name} must be an array of numbers, got None")
    if isinstance(value, (list, tuple)) and _holds_bool(value):
        raise InputError(f"{name} must hold numbers, not booleans, got {value!r}")
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):  # ragged nesting
        raise InputError(f"{name} must be an array of numbers of one shape, got {value!r}") from None
    kind = raw.dtype.kind
    if kind == "b":
        raise InputError(f"{name} must hold numbers, not booleans, got {value!r}")
    if kind == "c":
        raise InputError(f"{name} must hold real numbers, got complex values {value!r}")
    if kind == "O" and _real_objects(raw):  # e.g. Fractions: convert if they are real
        try:
            raw = raw.astype(np.float64)
        except (TypeError, ValueError):
            pass
    if raw.dtype.kind not in "iuf":
        raise InputError(f"{name} must be an array of numbers, got {value!r}")
    arr = raw.astype(np.float64, copy=False)
    if last is not None and (arr.ndim == 0 or arr.shape[-1] != last):
        raise InputError(f"{name} must have shape (..., {last}), got shape {arr.shape}")
    if finite and not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must be finite{' (' + unit + ')' if unit else ''}, got NaN or inf")
    return arr


def as_vector(value: ArrayLike, name: str, size: int, unit: str = "") -> NDArray[np.float64]:
    """One vector of ``size`` finite numbers (:func:`as_float_array` without a batch), shape (size,)."""
    arr = as_float_array(value, name, size, unit)
    if arr.shape != (size,):
        raise InputError(f"{name} must be {size} numbers{_unit(unit)}, got shape {arr.shape}")
    return arr


def as_items(name: str, value: object, what: str) -> tuple[Any, ...]:
    """The items of ``value``, a sequence (or other iterable), as a tuple; None, a number, a
    string (``"555"`` is not three 5 mm segments), a dict, a set and anything else not iterable
    are refused,
    ``what`` saying what was expected (``"a sequence of Tendon values"``)."""
    # (a dict would give its keys and a set no order: neither is a sequence of items)
    if value is not None and not isinstance(value, (str, bytes, dict, set, frozenset)):
        try:
            return tuple(value)  # type: ignore[arg-type]
        except TypeError:
            pass
    raise InputError(f"{name} must be {what}, got {value!r}")


def check_frozen_arrays(rotations: NDArray[np.float64], bend: NDArray[np.float64], n: int) -> None:
    """Check a frozen shape's arrays for an element of ``n`` joints (see ``FrozenShape``).

    ``rotations (..., n, 3, 3)`` must be rotations (orthonormal with determinant +1, to a tolerance
    of ``1e6`` float64 epsilons, the round-off of long products of rotations), ``bend (..., n)``
    finite angles in rad, and their batch shapes must broadcast together.
    """
    if rotations.shape[-3:] != (n, 3, 3) or bend.shape[-1:] != (n,):
        raise InputError(
            f"frozen shape must have rotations (..., {n}, 3, 3) and bend (..., {n}), got "
            f"{rotations.shape} and {bend.shape}"
        )
    try:
        np.broadcast_shapes(rotations.shape[:-3], bend.shape[:-1])
    except ValueError:
        raise InputError(
            f"frozen shape: the batch shapes of rotations {rotations.shape[:-3]} and bend "
            f"{bend.shape[:-1]} do not broadcast"
        ) from None
    tol = 1e6 * EPS
    gram = np.einsum("...ji,...jk->...ik", rotations, rotations)
    off = np.abs(gram - np.eye(3)).max(initial=0.0)
    det = np.linalg.det(rotations) if rotations.size else np.ones(0)
    if off > tol or np.any(np.abs(det - 1.0) > tol):
        raise InputError(
            "frozen shape: rotations must be rotation matrices (R^T R = I, det R = +1), got one off "
            f"by {max(off, float(np.abs(det - 1.0).max(initial=0.0))):.3g}"
        )


def _real_objects(raw: NDArray[Any]) -> bool:
    """Whether an object array may be converted to numbers: it holds no boolean and no None
    (which NumPy reads as NaN), a lone object (0-d) included."""
    flat = raw.reshape(-1).tolist()
    return not _holds_bool(flat) and not any(v is None for v in flat)


def _holds_bool(items: list | tuple) -> bool:
    """Whether a nested list holds a boolean anywhere (``[True, 0]`` becomes an int array)."""
    return any(
        isinstance(v, (bool, np.bool_)) or (isinstance(v, (list, tuple)) and _holds_bool(v)) for v in items
    )


#: Largest tendon tension accepted, N. A silicone strip tears long before (its tendons hold tens of
#: N); far above it the energies (force times millimetres of tendon travel, squared stiffness terms)
#: leave float64's range and a result would be inf or NaN, not an answer.
FORCE_LIMIT_N = 1e6


def as_forces(value: ArrayLike, n_tendons: int, name: str = "forces") -> NDArray[np.float64]:
    """Tendon forces, N, shape (..., m): finite, non-negative (a tendon can only pull) and at most
    :data:`FORCE_LIMIT_N`."""
    arr = as_float_array(value, name, n_tendons, "N")
    if np.any(arr < 0):
        raise InputError(f"{name} must be non-negative (tendons only pull), got a minimum of {arr.min():g} N")
    if np.any(arr > FORCE_LIMIT_N):
        raise _beyond_force_limit(name, float(arr.max()))
    return arr


def _beyond_force_limit(name: str, largest: float) -> InputError:
    """The error of a tension (or a bound on tensions) ``name`` above :data:`FORCE_LIMIT_N`."""
    return InputError(
        f"{name} must be at most {FORCE_LIMIT_N:g} N (beyond it the model's energies overflow and a "
        f"silicone strip has long torn), got {largest:g} N"
    )


def force_bound(name: str, value: object) -> float:
    """A largest tension (a sweep's, a plan's, a search's ``force_max``), N: a finite positive
    number at most :data:`FORCE_LIMIT_N`, which every force it bounds must be."""
    x = positive_number(name, value, "N")
    if x > FORCE_LIMIT_N:
        raise _beyond_force_limit(name, x)
    return x


def single_forces(value: ArrayLike, n_tendons: int, name: str = "forces") -> NDArray[np.float64]:
    """One set of tendon forces (:func:`as_forces` without a batch), N, shape (m,)."""
    arr = as_forces(value, n_tendons, name)
    if arr.ndim != 1:
        raise InputError(f"{name} must have shape ({n_tendons},), got shape {arr.shape}")
    return arr


def frozen(a: NDArray[Any]) -> NDArray[Any]:
    """Mark an array this code has just made, and shares with no one, read-only; return it.

    Values that are held (an element's tables, a frozen shape, a cached table) must not change
    under the caches keyed by equal values (STYLE point 17)."""
    a.setflags(write=False)
    return a


def read_only(value: ArrayLike) -> NDArray[Any]:
    """A read-only array with the values of ``value``: itself when it is already read-only, a
    read-only copy otherwise (so that the caller's array stays theirs to write)."""
    a = np.asarray(value)
    if a.flags.writeable:
        a = a.copy()
        a.setflags(write=False)
    return a


def batch_shape(*shapes: tuple[int, ...]) -> tuple[int, ...]:
    """Broadcast batch shapes, naming the clash if there is one."""
    # The common case, every input of one batch shape or none (()), without NumPy's broadcast
    # machinery (some microseconds a call, for the small batches of the planner's trials).
    given = [s for s in shapes if s != ()]
    if all(s == given[0] for s in given[1:]):
        return tuple(given[0]) if given else ()
    try:
        return tuple(np.broadcast_shapes(*shapes))
    except ValueError:
        raise InputError(f"batch shapes {', '.join(str(s) for s in shapes)} do not broadcast") from None


def cross3(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """``np.cross(a, b)`` of float64 3-vectors along the last axis (broadcast), its very operations
    (each component ``a_i b_j - a_j b_i``, the same bits) without its axis handling and copies,
    which cost several times the products on the small arrays of span constants and gravity."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def hat(w: NDArray[np.float64]) -> NDArray[np.float64]:
    """Skew matrix of vectors, (..., 3) -> (..., 3, 3): ``hat(w) @ p == cross(w, p)``."""
    z = np.zeros_like(w[..., 0])
    return np.stack(
        [
            np.stack([z, -w[..., 2], w[..., 1]], axis=-1),
            np.stack([w[..., 2], z, -w[..., 0]], axis=-1),
            np.stack([-w[..., 1], w[..., 0], z], axis=-1),
        ],
        axis=-2,
    )


def _unit(unit: str) -> str:
    return f" ({unit})" if unit else ""


def finite_number(name: str, value: object, unit: str = "") -> float:
    """A finite real scalar as a float; booleans and strings are not numbers (``float("5")`` would
    read one)."""
    x = None
    if not isinstance(value, (bool, np.bool_, str, bytes)):
        try:
            x = float(value)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            pass
    if x is None or not math.isfinite(x):
        raise InputError(f"{name} must be a finite number{_unit(unit)}, got {value!r}")
    return x


def _signed(name: str, value: object, unit: str, positive: bool) -> float:
    """A finite number > 0 (``positive``) or >= 0."""
    try:
        x = finite_number(name, value, unit)
    except InputError:
        x = math.nan
    if not (x > 0.0 if positive else x >= 0.0):
        kind = "a finite positive number" if positive else "a finite number >= 0"
        raise InputError(f"{name} must be {kind}{_unit(unit)}, got {value!r}")
    return x


def positive_number(name: str, value: object, unit: str = "") -> float:
    """A finite positive scalar; booleans are not numbers."""
    return _signed(name, value, unit, positive=True)


def nonnegative_number(name: str, value: object, unit: str = "") -> float:
    """A finite scalar >= 0; booleans are not numbers."""
    return _signed(name, value, unit, positive=False)


def whole_number(name: str, value: object, low: int = 1, unit: str = "") -> int:
    """An integer >= ``low``; booleans and floats (even 2.0) are not whole numbers here."""
    ok = isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))
    if not (ok and value >= low):  # type: ignore[operator]
        raise InputError(f"{name} must be a whole number >= {low}{_unit(unit)}, got {value!r}")
    return int(value)  # type: ignore[call-overload]


def positive_integer(name: str, value: object, unit: str = "") -> int:
    """A whole number >= 1; booleans are not numbers."""
    return whole_number(name, value, 1, unit)


def boolean(name: str, value: object) -> bool:
    """True or False (NumPy's booleans too); 1, 0 or "yes" are not."""
    if not isinstance(value, (bool, np.bool_)):
        raise InputError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def one_of(name: str, value: object, allowed: tuple[str, ...]) -> str:
    """One of the strings ``allowed`` (a solver, a model, a mode), named in the error otherwise."""
    if not isinstance(value, str) or value not in allowed:
        words = [repr(a) for a in allowed]
        listed = words[0] if len(words) == 1 else f"{', '.join(words[:-1])} or {words[-1]}"
        raise InputError(f"{name} must be {listed}, got {value!r}")
    return value


def seed_value(name: str, value: object) -> int:
    """A random seed: a whole number >= 0."""
    return whole_number(name, value, 0)
