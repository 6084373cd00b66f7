"""Input values NumPy would silently convert are refused with an error naming the argument."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

import selaxis
from selaxis import InputError

EL = selaxis.Element.default()


@pytest.mark.parametrize(
    ("forces", "words"),
    [
        ([True, 0], "booleans"),
        ([[4.0, 0.0], [False, 1.0]], "booleans"),
        ([4 + 1j, 0], "complex"),
        (np.array([4 + 0j, 0]), "complex"),
        ("4,0", "numbers"),
        ([[1, 2], [3]], "one shape"),
        (np.array([True, 0], dtype=object), "numbers"),
        (np.array([1j, 0], dtype=object), "numbers"),
    ],
)
def test_forces_that_numpy_would_convert_are_refused(forces, words):
    with pytest.raises(InputError, match="forces") as info:
        selaxis.forward_statics(EL, (1, 0, 3), forces)
    assert words in str(info.value)


def test_angles_are_checked_the_same_way():
    with pytest.raises(InputError, match="complex"):
        selaxis.forward_kinematics(EL, (1, 0, 3), [0.1 + 0.5j, 0.0, 0.0])
    with pytest.raises(InputError, match="booleans"):
        selaxis.inverse_statics(EL, (1, 0, 3), [True, 0.0, 0.0])


def test_real_numbers_of_any_numeric_type_are_accepted():
    ref = selaxis.forward_statics(EL, (1, 0, 3), (4.0, 0.0)).theta
    for forces in (
        [4, 0],
        np.array([4, 0], dtype=np.int32),
        [Fraction(4), 0],
        np.array([4, 0], dtype=object),
    ):
        np.testing.assert_array_equal(selaxis.forward_statics(EL, (1, 0, 3), forces).theta, ref)


def test_toml_booleans_where_numbers_belong(tmp_path):
    from selaxis.io import read_sequence

    f = tmp_path / "steps.toml"
    f.write_text("[[step]]\naxes = [3, 0, 0]\nforces = [true, 0]\n")
    with pytest.raises(InputError, match="booleans"):
        selaxis.run_sequence(EL, read_sequence(f).steps)
