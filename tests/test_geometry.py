import dataclasses
import math

import numpy as np
import pytest

import selaxis as sx


def test_default_element_matches_spec(element):
    assert element.n_segments == 3 and element.n_tendons == 2
    np.testing.assert_allclose(element.boundaries, [0, 20, 40, 60])
    np.testing.assert_allclose(element.joint_points[:, 0], [10, 30, 50])
    np.testing.assert_allclose(element.tendon_z, [2.5, -2.5])
    np.testing.assert_allclose(element.stiffness_table[0], [115.0, 27.0, 27.0, 21.7])
    r2 = math.sqrt(0.5)
    np.testing.assert_allclose(element.axis_table[0, 1], [-r2, -r2, 0], atol=1e-15)
    np.testing.assert_allclose(element.axis_table[0, 2], [r2, -r2, 0], atol=1e-15)
    np.testing.assert_allclose(element.axis_table[0, 3], [0, -1, 0], atol=1e-15)
    np.testing.assert_allclose(element.axis_table[0, 0], [0, -1, 0], atol=1e-15)


def test_rotation_axes_bend_distal_part_up(element):
    # A positive angle about every axis moves a point distal of the joint toward +z.
    for a in range(4):
        u = element.axis_table[0, a]
        p = np.array([10.0, 0.0, 0.0])  # 10 mm distal of q_1 = (10, 0, 0)
        assert np.cross(u, p)[2] > 0


def test_axes_validation(element):
    np.testing.assert_array_equal(sx.as_axes(element, [1, 0, 3]), [1, 0, 3])
    with pytest.raises(sx.InputError, match="segment 3 has no axis 4"):
        sx.as_axes(element, [1, 0, 4])
    with pytest.raises(sx.InputError, match="shape"):
        sx.as_axes(element, [1, 0])
    with pytest.raises(sx.InputError, match="integers"):
        sx.as_axes(element, ["a", "b", "c"])
    with pytest.raises(sx.InputError, match="whole numbers"):
        sx.as_axes(element, [1.5, 0, 0])
    with pytest.raises(sx.InputError):
        sx.as_axes(element, [-1, 0, 0])


def test_axes_from_melted(element):
    np.testing.assert_array_equal(sx.axes_from_melted(element, [(1, 1), (3, 3)]), [1, 0, 3])
    with pytest.raises(sx.InputError, match="two axes"):
        sx.axes_from_melted(element, [(1, 1), (1, 3)])
    with pytest.raises(sx.InputError, match="segment 4 does not exist"):
        sx.axes_from_melted(element, [(4, 1)])
    with pytest.raises(sx.InputError, match="no axis 7"):
        sx.axes_from_melted(element, [(2, 7)])


def test_element_validation():
    with pytest.raises(sx.InputError, match="length"):
        sx.Element.uniform(3, length=-1.0)
    with pytest.raises(sx.InputError, match="segment_lengths"):
        sx.Element((20.0, -1.0), 20.0, ((), ()), (115.0, 115.0), (sx.Tendon(0.0, 2.5),))


def test_uniform_diagonals_run_corner_to_corner():
    el = sx.Element.uniform(4, length=15.0)
    np.testing.assert_allclose(np.degrees(el.fold_angles[0, 1:]), [53.130102, 126.869898, 90.0], atol=1e-6)
    with pytest.raises(sx.InputError, match="z must be non-zero"):
        sx.Tendon(0.0, 0.0)
    with pytest.raises(sx.InputError, match="parallel"):
        sx.FoldLine(0.0, 10.0)
    with pytest.raises(sx.InputError, match="stiffness"):
        sx.FoldLine(1.0, float("nan"))
    el = sx.Element.default()
    # A fixation point on the wrong side of a fold line is rejected, naming the tendon.
    bad = sx.Tendon(0.0, 2.5, fixation_x=(0.0, 5.0, 40.0, 60.0))
    with pytest.raises(sx.InputError, match="tendon 1 fixation points"):
        sx.Element(el.segment_lengths, el.width, el.candidates, el.solid_stiffness, (bad,))
    with pytest.raises(sx.InputError, match="n_segments"):
        sx.Element.uniform(0)


def test_foldline_angle_is_reduced_mod_pi():
    assert sx.FoldLine.from_degrees(-45.0, 27.0).angle == pytest.approx(math.radians(135.0))


def test_scaled_stiffness(element):
    el2 = element.scaled_stiffness(2.0)
    np.testing.assert_allclose(el2.stiffness_table, 2 * element.stiffness_table)


# ---------------------------------------------------------------- issue 7, reproduction 4
def test_held_arrays_are_read_only_and_equal_elements_stay_equal():
    el = sx.Element.default()
    before = sx.forward_statics(el, (1, 0, 3), (4.0, 0.0)).theta
    for name in (
        "fixation_points",
        "stiffness_table",
        "fold_angles",
        "axis_table",
        "joint_points",
        "boundaries",
        "tendon_z",
        "n_candidates",
    ):
        arr = getattr(el, name)
        with pytest.raises(ValueError, match="read-only"):
            arr[...] = 0
    for arr in el.axis_hat_tables:
        assert not arr.flags.writeable
    # An equal element (sharing the cached tables) still gives the paper's answer.
    again = sx.forward_statics(sx.Element.default(), (1, 0, 3), (4.0, 0.0)).theta
    np.testing.assert_array_equal(again, before)
    np.testing.assert_allclose(np.degrees(again), [21.705, 6.022, 96.278], atol=5e-4)


def test_frozen_shapes_and_states_hold_read_only_copies():
    el = sx.Element.default()
    rot = np.broadcast_to(np.eye(3), (3, 3, 3)).copy()
    bend = np.zeros(3)
    fz = sx.FrozenShape(rot, bend)
    rot[0, 0, 0] = 5.0  # the caller's array stays theirs; the frozen shape kept its own copy
    assert fz.rotations[0, 0, 0] == 1.0 and not fz.rotations.flags.writeable
    assert not fz.bend.flags.writeable
    s = sx.MeltState(el).step((1, 0, 3), (4.0, 0.0))
    step = s.steps[0]
    held = [s.frozen.rotations, s.frozen.bend, step.axes, step.forces, step.bend, step.poses.bodies]
    held += [step.equilibrium.theta, step.equilibrium.lower, step.equilibrium.tip]
    assert not any(a.flags.writeable for a in held)
    # A result nobody else holds may be written.
    eq = sx.forward_statics(el, (1, 0, 3), (4.0, 0.0))
    eq.theta[0] = 0.0
    from selaxis.tendons import _reference_table

    table = _reference_table(el, "arc")
    assert not table.model.delta.flags.writeable and not table.lower.flags.writeable


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("candidates", None, "candidates must be one sequence of FoldLine values per segment, got None"),
        (
            "candidates",
            (None, None, None),
            r"candidates\[0\] must be a sequence of FoldLine values, got None",
        ),
        ("tendons", None, "tendons must be a sequence of Tendon values, got None"),
        # a dict would give its keys, a set no order
        ("segment_lengths", {20.0: 1, 21.0: 2}, r"segment_lengths must be .*, got \{20.0: 1, 21.0: 2\}"),
        ("segment_lengths", {20.0}, r"segment_lengths must be .*, got \{20.0\}"),
        ("tendons", 5, "tendons must be a sequence of Tendon values, got 5"),
        (
            "solid_stiffness_std",
            3.0,
            r"solid_stiffness_std must be a sequence of numbers \(N·mm/rad\), got 3.0",
        ),
    ],
)
def test_an_elements_sequences_refuse_what_is_no_sequence_by_name(field, value, message):
    with pytest.raises(sx.InputError, match=f"^{message}$"):
        dataclasses.replace(sx.Element.default(), **{field: value})
