"""The README's shell commands run as written and print what it shows.

Every fenced block is read: a line ``$ selaxis ...`` is a command and the lines after it, up to the
next ``$`` line or the block's end, are its output. A README line ``...`` stands for any number of
lines; on a line that reports wall-clock time only the words are compared, not the numbers, and a
residual at round-off (below 1e-12) equals any other. In a
block of bare ``selaxis ...`` lines (no ``$``) every command must succeed. Blocks run in order in a
scratch directory that holds the repository's ``examples/``, so a later command can use an earlier
one's file: such a command runs after that one on the same pytest-xdist worker (one group), every
other command in a group of its own, so that both workers share the README's commands.
"""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest
from click.testing import CliRunner

from selaxis.cli import main

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")

#: Commands that need a cluster (a scheduler or worker processes) or files the README does not make.
_NEEDS_CLUSTER = ("--workers", "--scheduler", "big.toml")
#: Words of lines whose numbers are wall-clock times.
_TIMING = ("wall", "scored in", "per second", "real time")


def _blocks(text: str) -> list[list[str]]:
    return [b.splitlines() for b in re.findall(r"^```[a-z]*\n(.*?)^```", text, flags=re.S | re.M)]


def _commands() -> list[tuple[str, list[str] | None]]:
    """(command line, expected output lines or None for 'must succeed') in README order."""
    out: list[tuple[str, list[str] | None]] = []
    for block in _blocks(README):
        if any(line.startswith("$ selaxis") for line in block):
            current: list[str] | None = None
            for line in block:
                if line.startswith("$ "):
                    current = []
                    out.append((line[2:], current))
                elif current is not None:
                    current.append(line)
        else:
            out += [(line, None) for line in block if line.startswith("selaxis ")]
    return [(cmd, exp) for cmd, exp in out if not any(w in cmd for w in _NEEDS_CLUSTER)]


def _round_off(line: str) -> str:
    """A residual at round-off (``0.00e+00``, ``1.78e-15``) reads the same on every machine."""
    return re.sub(r"\d\.\d+e[-+]\d+", lambda m: "~0" if abs(float(m[0])) < 1e-12 else m[0], line)


def _same(expected: str, actual: str) -> bool:
    if _round_off(expected).rstrip() == _round_off(actual).rstrip():
        return True
    if any(w in expected for w in _TIMING):
        number = r"[-+]?\d[\d,]*\.?\d*"
        return re.sub(number, "#", expected).rstrip() == re.sub(number, "#", actual).rstrip()
    return False


def _matches(expected: list[str], actual: list[str]) -> bool:
    """Whether ``actual`` lines match ``expected``, where a line ``...`` matches any run of lines."""
    while expected and not expected[-1].strip():
        expected = expected[:-1]
    if not expected:
        return not actual
    head, rest = expected[0], expected[1:]
    if head.strip() == "...":
        return any(_matches(rest, actual[k:]) for k in range(len(actual) + 1))
    return bool(actual) and _same(head, actual[0]) and _matches(rest, actual[1:])


def _groups(commands: list[tuple[str, list[str] | None]]) -> list[str]:
    """The pytest-xdist group of each command: that of the command which wrote a file it reads
    (``-o``, ``--out``, ``--plot``), else one of its own, ``readme-<command>-<number>``."""
    writer: dict[str, str] = {}
    groups = []
    for k, (command, _) in enumerate(commands):
        args = shlex.split(command, comments=True)
        group = next((writer[a] for a in args if a in writer), f"readme-{args[1]}-{k + 1}")
        for flag, value in zip(args, args[1:], strict=False):
            if flag in ("-o", "--out", "--plot"):
                writer[value] = group
        groups.append(group)
    return groups


COMMANDS = _commands()
GROUPS = _groups(COMMANDS)


def test_the_readme_has_its_commands():
    names = {shlex.split(c, comments=True)[1] for c, _ in COMMANDS}
    assert {"forward", "inverse", "sequence", "fk", "plan", "calibrate", "plot", "animate"} <= names
    assert all(exp for c, exp in COMMANDS if "fk" in c.split()[:2]), "the fk example shows its output"


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    d = tmp_path_factory.mktemp("readme")
    (d / "examples").symlink_to(ROOT / "examples")
    return d


def test_a_command_reading_an_earlier_file_runs_after_it_on_one_worker():
    def index(word: str) -> int:
        return next(k for k, (c, _) in enumerate(COMMANDS) if word in c)

    design, reader, animate = index("-o best.toml"), index("--element best.toml"), index("animate")
    assert reader > design and GROUPS[reader] == GROUPS[design]
    assert GROUPS[animate] != GROUPS[design]  # independent commands can run on both workers


@pytest.mark.parametrize(
    ("command", "expected"),
    [
        pytest.param(command, expected, marks=pytest.mark.xdist_group(group))
        for (command, expected), group in zip(COMMANDS, GROUPS, strict=True)
    ],
    ids=[c for c, _ in COMMANDS],
)
def test_a_readme_command_runs_as_written(command, expected, scratch, monkeypatch):
    monkeypatch.chdir(scratch)
    args = shlex.split(command, comments=True)
    assert args[0] == "selaxis"
    r = CliRunner().invoke(main, args[1:])
    # 0 done, 1 answered but not met (an unreachable plan target, shown as such in the README).
    assert r.exit_code in (0, 1), f"{command}\n{r.output}"
    if expected is not None and any(line.strip() for line in expected):
        actual = r.stdout.splitlines()
        assert _matches(expected, actual), (
            f"{command}\n--- README\n" + "\n".join(expected) + ("\n--- printed\n" + "\n".join(actual))
        )
