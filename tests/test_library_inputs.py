"""Bad library input raises InputError / ElementFileError naming the argument (not a NumPy error)."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

import selaxis
from selaxis.cli import main
from selaxis.kinematics import FrozenShape

EL = selaxis.Element.default()
I3 = np.eye(3)


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def test_a_frozen_shape_from_lists_is_the_same_as_from_arrays():
    rot = np.stack([_rz(0.3), I3, _rz(-0.2)])
    from_lists = FrozenShape(rot.tolist(), [0.3, 0.0, -0.2])
    from_arrays = FrozenShape(rot, np.array([0.3, 0.0, -0.2]))
    a = selaxis.forward_kinematics(EL, (1, 0, 3), (0.1, 0.0, 0.2), frozen=from_lists)
    b = selaxis.forward_kinematics(EL, (1, 0, 3), (0.1, 0.0, 0.2), frozen=from_arrays)
    np.testing.assert_array_equal(a.tip, b.tip)
    assert not from_lists.rotations.flags.writeable


@pytest.mark.parametrize(
    ("rotations", "bend", "match"),
    [
        (np.stack([2 * I3] * 3), np.zeros(3), "rotation matrices"),  # scaled
        (np.stack([np.diag([1.0, 1.0, -1.0])] * 3), np.zeros(3), "rotation matrices"),  # a mirror
        (np.stack([I3 + 1e-6] * 3), np.zeros(3), "rotation matrices"),  # off by far more than round-off
        (np.stack([I3] * 3), [0.0, np.nan, 0.0], "frozen bend must be finite"),
        (np.broadcast_to(I3, (2, 3, 3, 3)), np.zeros((3, 3)), "do not broadcast"),
        ([[1.0, 2.0], [3.0]], np.zeros(3), "frozen rotations"),
        (np.stack([I3] * 3) + 0j, np.zeros(3), "real numbers"),
        (np.stack([I3] * 3), [True, False, False], "booleans"),
        (np.stack([I3] * 2), np.zeros(2), r"rotations \(\.\.\., 3, 3, 3\)"),  # two joints for three
    ],
)
def test_a_frozen_shape_that_is_not_one_is_refused(rotations, bend, match):
    with pytest.raises(selaxis.InputError, match=match):
        fz = FrozenShape(rotations, bend)
        selaxis.forward_statics(EL, (1, 0, 3), (4.0, 0.0), frozen=fz)


def test_round_off_of_a_product_of_rotations_is_still_a_rotation():
    r = I3
    for _ in range(1000):
        r = r @ _rz(0.1)
    fz = FrozenShape(np.stack([r, I3, I3]), np.zeros(3))
    assert fz.check(EL) is fz


def test_a_batch_of_frozen_shapes_that_broadcasts_is_accepted():
    fz = FrozenShape(np.broadcast_to(I3, (2, 1, 3, 3, 3)), np.zeros((1, 4, 3)))
    assert fz.check(EL) is fz


def _cli(*args):
    return CliRunner().invoke(main, list(args))


def test_a_toml_file_that_is_not_utf8_is_one_line(tmp_path):
    f = tmp_path / "latin1.toml"
    f.write_bytes('name = "Gr\xfcn"\n'.encode("latin-1"))
    with pytest.raises(selaxis.ElementFileError, match="not UTF-8"):
        selaxis.Element.from_toml(f)
    r = _cli("forward", "--axes", "1,0,3", "--forces", "4,0", "--element", str(f))
    assert r.exit_code == 2 and r.stderr.count("\n") == 1 and "not UTF-8" in r.stderr


def test_a_deeply_nested_toml_file_is_one_line(tmp_path):
    f = tmp_path / "deep.toml"
    f.write_text("a = " + "[" * 5000 + "]" * 5000 + "\n", encoding="utf-8")
    with pytest.raises(selaxis.ElementFileError, match="nested too deeply"):
        selaxis.Element.from_toml(f)
    r = _cli("sequence", str(f))
    assert r.exit_code == 2 and r.stderr.count("\n") == 1 and "nested too deeply" in r.stderr


@pytest.mark.parametrize(
    "module", ["geometry", "obstacles", "plotting", "animation", "outlines"], ids=lambda m: f"selaxis.{m}"
)
def test_public_names_are_sorted_and_exist(module):
    import importlib

    mod = importlib.import_module(f"selaxis.{module}")
    assert list(mod.__all__) == sorted(mod.__all__)
    assert all(hasattr(mod, name) for name in mod.__all__)


def test_selaxis_io_writes_an_element_it_reads_back_equal(tmp_path):
    import dataclasses

    from selaxis import io

    el = dataclasses.replace(EL, name="Grün", thickness=6.0, density=1250.0, solid_validity=0.3)
    path = io.write_element(el, tmp_path / "sub" / "design.toml")
    assert path.read_bytes().decode("utf-8").count("Grün") == 1
    back = io.read_element(path)
    assert back.density == 1250.0  # density and the solid validity angle were not written before
    assert back.solid_validity == pytest.approx(0.3, rel=1e-15)
    back = dataclasses.replace(back, solid_validity=0.3)  # the angle passes through degrees
    assert back == el
    assert selaxis.Element.from_toml(str(path)) == el
    with pytest.raises(selaxis.InputError, match="must be an Element"):
        io.write_element("not an element", tmp_path / "x.toml")


def test_geometry_does_not_import_the_file_format():
    import ast
    from pathlib import Path

    src = Path(selaxis.geometry.__file__).read_text(encoding="utf-8")
    top = [n for n in ast.parse(src).body if isinstance(n, (ast.Import, ast.ImportFrom))]
    assert not any(getattr(n, "module", "") in ("io", "_config") for n in top)
