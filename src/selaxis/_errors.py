"""The exceptions selaxis raises.

Every error a user can cause is a subclass of :class:`SelaxisError`; the CLI turns any of them into
one line on standard error and a non-zero exit. Input errors are also ``ValueError`` so that code
written against NumPy conventions catches them.
"""

from __future__ import annotations

__all__ = [
    "SelaxisError",
    "InputError",
    "ElementFileError",
    "ConvergenceError",
    "UnreachableError",
    "MissingDependencyError",
    "ClusterError",
]


class SelaxisError(Exception):
    """Base class of every error raised on purpose by selaxis."""


class InputError(SelaxisError, ValueError):
    """An argument has the wrong shape, type or value.

    The message names the argument, what was given and what is allowed.
    """


class ElementFileError(InputError):
    """An element or sequence file (TOML) cannot be read or does not describe a valid input.

    The message names the file and the offending key.
    """


class ConvergenceError(SelaxisError, RuntimeError):
    """A solver did not reach its tolerance.

    Raised instead of returning an unconverged result as if it had converged. ``fact`` says what
    did not converge; ``hint`` (may be empty) what a caller of the library can do about it. The
    message is both; the CLI prints the fact alone, in its own words.
    """

    def __init__(self, fact: str, hint: str = "") -> None:
        super().__init__(f"{fact}; {hint}" if hint else fact)
        self.fact = fact
        self.hint = hint


class UnreachableError(SelaxisError):
    """A requested configuration or target cannot be reached by the element."""


class MissingDependencyError(SelaxisError, ImportError):
    """An optional dependency a requested feature needs is not installed.

    The message says which extra to install (e.g. ``pip install 'selaxis[cluster]'``).
    """


class ClusterError(SelaxisError, RuntimeError):
    """A Dask scheduler cannot be reached."""
