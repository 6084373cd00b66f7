"""Names a module gives on first use (a PEP 562 module ``__getattr__``).

The package's public names and the re-exports of :mod:`selaxis.statics` (inverse statics) and
:mod:`selaxis.contact` (the constrained solver) are imported when first looked up, so that an
import loads only what its caller uses: ``import selaxis`` costs the errors module, and a forward
solve (``selaxis forward``) neither the inverse's nor the contact solver's code. Each such module
also imports the names under ``if TYPE_CHECKING:``, which is what mypy and editors see.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Mapping
from importlib import import_module
from typing import Any


def lazy_getattr(module: str, homes: Mapping[str, str], submodules: bool = False) -> Callable[[str], Any]:
    """The ``__getattr__`` of ``module``: each name of ``homes`` from the module named there.

    Parameters
    ----------
    module : str
        The module's ``__name__``.
    homes : mapping of str to str
        Name -> full name of the module that defines it. A name is imported from there when it
        is first looked up and kept in ``module``'s namespace, so it comes here once.
    submodules : bool
        ``module`` is a package: any other name that is one of its submodules is imported too
        (``selaxis.statics`` after ``import selaxis`` alone), as an eager package would have it.
    """

    def __getattr__(name: str) -> Any:
        missing = AttributeError(f"module {module!r} has no attribute {name!r}")
        home = homes.get(name)
        if home is not None:
            value = getattr(import_module(home), name)
        elif not submodules or name.startswith("__"):  # dunder probes (``__wrapped__``) are no modules
            raise missing
        else:
            try:
                value = import_module(f"{module}.{name}")
            except ModuleNotFoundError as exc:
                if exc.name != f"{module}.{name}":
                    raise  # the submodule exists but needs something not installed
                raise missing from None
        vars(sys.modules[module])[name] = value
        return value

    return __getattr__


def module(name: str) -> Any:
    """The module of full name ``name``, imported on its first use and then found in
    ``sys.modules`` (well under a microsecond, where an ``import`` statement in a function runs
    importlib's machinery, microseconds, at every call): for the hot paths that reach the
    compiled modules, which load Numba, only once they need them."""
    found = sys.modules.get(name)
    return found if found is not None else import_module(name)
