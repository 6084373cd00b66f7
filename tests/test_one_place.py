"""Issue 12's "one place" rules: one replay loop (``sequences._states``, which ``run_sequence``
keeps the last of), one set of validators (``_arrays``), and the library's internal pieces that
should say what they carry (named steps and small dataclasses instead of tuples)."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

import selaxis as sx
from selaxis import uncertainty
from selaxis.animation import _sequence_frames

SRC = Path(sx.__file__).parent
EL = sx.Element.default()
STEPS = [((3, 0, 0), (4.0, 0.0)), ((0, 0, 3), (0.0, 4.0)), ((0, 2, 0), (2.0, 2.0))]


def _modules():
    for path in sorted(SRC.rglob("*.py")):
        yield path.relative_to(SRC).as_posix(), ast.parse(path.read_text(encoding="utf-8"))


def _loops(tree):
    loop_types = (ast.For, ast.While, ast.ListComp, ast.SetComp, ast.DictComp, ast.GeneratorExp)
    return [node for node in ast.walk(tree) if isinstance(node, loop_types)]


def test_no_module_but_sequences_steps_a_melt_state_by_hand():
    found = []
    for name, tree in _modules():
        if name == "sequences.py":
            continue
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and getattr(node.func, "attr", None) == "step":
                found.append(f"{name}:{node.lineno} calls .step(...)")
        for loop in _loops(tree):
            for node in ast.walk(loop):
                if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "MeltState":
                    found.append(f"{name}:{node.lineno} builds a MeltState in a loop")
    assert found == []


@pytest.mark.parametrize("memory", ["reference", "cast"])
def test_the_uncertainty_replay_is_run_sequence_step_by_step(memory):
    physics = uncertainty._physics(None, memory, None, True)
    checked, _ = uncertainty._steps(EL, STEPS)
    rows = uncertainty._replay(EL, checked, physics)
    assert len(rows) == len(STEPS)
    for k, (theta, loaded_tip, tip_after) in enumerate(rows):
        state = sx.run_sequence(EL, STEPS[: k + 1], memory=memory)
        np.testing.assert_array_equal(theta, state.steps[-1].theta)
        np.testing.assert_array_equal(loaded_tip, state.steps[-1].poses.tip_position)
        np.testing.assert_array_equal(tip_after, state.tip_position)


@pytest.mark.parametrize("memory", ["reference", "cast"])
def test_sequence_frames_ramp_each_step_to_run_sequences_shape(memory):
    frames = _sequence_frames(EL, STEPS, 3, "wrap", memory)
    assert len(frames) == 3 * len(STEPS)
    for k in range(len(STEPS)):
        state = sx.run_sequence(EL, STEPS[: k + 1], memory=memory)
        first, last = frames[3 * k], frames[3 * k + 2]
        before = sx.run_sequence(EL, STEPS[:k], memory=memory)
        # each step's ramp starts unloaded from the shape frozen before it (which, with the
        # reference memory, is where the unloaded strip rests) ...
        np.testing.assert_allclose(first["forces"], 0.0)
        if memory == "reference":
            np.testing.assert_allclose(first["poses"].tip, before.tip, atol=1e-9)
        # ... and ends at the step's equilibrium under its full load
        np.testing.assert_allclose(last["forces"], STEPS[k][1])
        np.testing.assert_allclose(last["poses"].tip, state.steps[-1].poses.tip, atol=1e-9)
        np.testing.assert_allclose(last["angles"], before.bend + state.steps[-1].theta, atol=1e-9)
