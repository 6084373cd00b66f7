"""CLI commands for workspace sweeps and planning (filled in by the workspace issue)."""

from __future__ import annotations

import click


def register(group: click.Group) -> None:
    """Add this module's commands to ``group``."""
