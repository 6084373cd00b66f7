"""The former home of the TOML reader and writer, now the public :mod:`selaxis.io` (kept for the
modules that still import from here)."""

from .io import (  # noqa: F401
    SequenceFile,
    _check_keys,
    element_from_dict,
    element_from_toml,
    element_to_toml,
    read_element,
    read_sequence,
    read_toml,
    write_element,
)
