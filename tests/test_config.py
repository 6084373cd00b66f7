import numpy as np
import pytest

import selaxis as sx


def test_example_element_is_the_default():
    el = sx.Element.from_toml("examples/element.toml")
    d = sx.Element.default()
    np.testing.assert_allclose(el.stiffness_table, d.stiffness_table)
    np.testing.assert_allclose(el.fold_angles, d.fold_angles)
    np.testing.assert_allclose(el.fixation_points, d.fixation_points)
    a = sx.forward_statics(el, (1, 0, 3), (4.0, 0.0))
    b = sx.forward_statics(d, (1, 0, 3), (4.0, 0.0))
    np.testing.assert_allclose(a.theta, b.theta)


def test_per_segment_tables(tmp_path):
    p = tmp_path / "el.toml"
    p.write_text(
        """
width = 16.0
[[segment]]
length = 16.0
[[segment]]
length = 24.0
solid_stiffness = 150.0
axis = [{ angle_deg = 90, stiffness = 30.0 }]
[[tendon]]
z = 2.0
[[tendon]]
z = -2.0
"""
    )
    el = sx.Element.from_toml(p)
    assert el.n_segments == 2 and list(el.n_candidates) == [3, 1]
    assert el.solid_stiffness == (115.0, 150.0)
    with pytest.raises(sx.InputError, match="segment 2 has no axis 2"):
        sx.as_axes(el, [1, 2])


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("widht = 3.0", "unknown key 'widht'"),
        ("width = -3.0", "width"),
        ("[[axis]]\nangle_deg = 45", "missing key 'stiffness'"),
        ("[[tendon]]\ny = 0.0", "missing key 'z'"),
        ("[[tendon]]\nz = 2.5\ncolour = 'red'", "tendon\\[0\\]: unknown key 'colour'"),
        ("segment_lengths = 'long'", "segment_lengths"),
        ("width = [", "not valid TOML"),
    ],
)
def test_bad_files_name_the_key(tmp_path, text, match):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(sx.ElementFileError, match=match):
        sx.Element.from_toml(p)


def test_missing_file():
    with pytest.raises(sx.ElementFileError, match="no such file"):
        sx.Element.from_toml("does/not/exist.toml")
