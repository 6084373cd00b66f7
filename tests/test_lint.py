"""The code's own checks as tests: ruff (lint and format) and mypy with every function annotated
(``disallow_untyped_defs`` in pyproject.toml), so CI keeps them clean, not only a developer's run."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PATHS = ["src", "tests", "benchmarks", "examples"]


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", *args], cwd=ROOT, capture_output=True, text=True, timeout=600
    )


@pytest.mark.parametrize("command", [("ruff", "check", *PATHS), ("ruff", "format", "--check", *PATHS)])
def test_ruff_is_clean(command):
    proc = _run(*command)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_mypy_is_clean_with_every_function_annotated():
    config = (ROOT / "pyproject.toml").read_text()
    assert "disallow_untyped_defs = true" in config
    # mypy's incremental cache (.mypy_cache, git-ignored) re-checks only what changed: about 12 s
    # on a clean clone (CI), 1-2 s after that
    proc = _run("mypy")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "Success" in proc.stdout
