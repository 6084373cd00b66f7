"""``python -m selaxis``: the same command line as ``selaxis``."""

from .cli import main

main()
