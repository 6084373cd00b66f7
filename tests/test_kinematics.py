import numpy as np
import pytest

import selaxis as sx
from conftest import BATCH_SHAPES, EXACT, SOLVED, random_axes, random_theta
from selaxis.kinematics import FrozenShape


def _adjoint(T):
    R, p = T[:3, :3], T[:3, 3]
    ph = np.array([[0, -p[2], p[1]], [p[2], 0, -p[0]], [-p[1], p[0], 0]])
    Ad = np.zeros((6, 6))
    Ad[:3, :3] = R
    Ad[:3, 3:] = ph @ R
    Ad[3:, 3:] = R
    return Ad


@pytest.mark.parametrize("shape", BATCH_SHAPES)
def test_shapes(element, rng, shape):
    axes = random_axes(rng, element, shape)
    theta = random_theta(rng, shape, 3)
    poses = sx.forward_kinematics(element, axes, theta)
    assert poses.bodies.shape == tuple(shape) + (4, 4, 4)
    assert poses.tip.shape == tuple(shape) + (4, 4)
    assert sx.joint_twists(element, axes).shape == tuple(shape) + (3, 6)


def test_flat_reference(element):
    poses = sx.forward_kinematics(element, [1, 2, 3], [0.0, 0.0, 0.0])
    np.testing.assert_allclose(poses.bodies, np.broadcast_to(np.eye(4), (4, 4, 4)))
    np.testing.assert_allclose(poses.tip_position, [60.0, 0.0, 0.0])


def test_product_of_exponentials(element, rng):
    # forward_kinematics equals the plain product of twist exponentials (docs/model.md, "Geometry
    # and kinematics").
    for _ in range(10):
        axes = random_axes(rng, element, ())
        theta = random_theta(rng, (), 3)
        xi = sx.joint_twists(element, axes)
        g = np.eye(4)
        poses = sx.forward_kinematics(element, axes, theta)
        for i in range(3):
            g = g @ sx.twist_exp(xi[i], theta[i])
            np.testing.assert_allclose(poses.bodies[i + 1], g, atol=EXACT)


def test_single_transverse_joint_closed_form():
    el = sx.Element.uniform(1)
    theta = 0.7
    poses = sx.forward_kinematics(el, [3], [theta])
    # Tip: 10 mm to the joint, then 10 mm along the bent direction (cos, 0, sin).
    np.testing.assert_allclose(
        poses.tip_position, [10 + 10 * np.cos(theta), 0, 10 * np.sin(theta)], atol=EXACT
    )


def test_diagonal_fold_keeps_fold_line_fixed(element):
    # Points on the fold line of a diagonal do not move; the corner beyond it lifts.
    poses = sx.forward_kinematics(element, [1, 0, 0], [0.9, 0.0, 0.0])
    T = poses.bodies[1]
    for t in (-7.0, 0.0, 7.0):
        p = np.array([10 + t, t, 0.0, 1.0])  # fold line at +45 deg through q_1
        np.testing.assert_allclose(T @ p, p, atol=EXACT)
    corner = T @ np.array([20.0, -10.0, 0.0, 1.0])
    assert corner[2] > 5.0


def test_frozen_reference_is_poe_in_carried_twists(element, rng):
    # g_i = exp(xi_1' th_1) ... exp(xi_i' th_i) g_i(0)', xi_j' = Ad(Phi_1..Phi_{j-1}) xi_j
    # (docs/model.md, "Successive melting").
    ax0, th0 = random_axes(rng, element, ()), random_theta(rng, (), 3)
    frozen = FrozenShape.flat(element).frozen_with(element, ax0, th0)
    # Only melted joints freeze (a solid one springs back).
    th0 = np.where(ax0 != 0, th0, 0.0)
    np.testing.assert_array_equal(frozen.bend, th0)
    ax1, th1 = random_axes(rng, element, ()), random_theta(rng, (), 3)
    got = sx.forward_kinematics(element, ax1, th1, frozen=frozen).bodies
    ref = sx.forward_kinematics(element, ax0, th0).bodies  # g_i(0)' is the frozen shape
    xi = sx.joint_twists(element, ax1)
    g = np.eye(4)
    for i in range(3):
        xi_carried = _adjoint(ref[i]) @ xi[i]
        g = g @ sx.twist_exp(xi_carried, th1[i])
        np.testing.assert_allclose(got[i + 1], g @ ref[i + 1], atol=SOLVED)


def test_rotation_matrix_at_small_angles():
    u = np.array([0.0, -1.0, 0.0])
    for t in (0.0, 1e-9, -1e-9):
        R = sx.rotation_matrix(u, t)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=EXACT)
        np.testing.assert_allclose(
            R, np.eye(3) + t * np.array([[0, 0, -1], [0, 0, 0], [1, 0, 0]]), atol=1e-17
        )


def test_errors(element):
    with pytest.raises(sx.InputError, match="theta"):
        sx.forward_kinematics(element, [1, 0, 3], [0.1, 0.2])
    with pytest.raises(sx.InputError, match="finite"):
        sx.forward_kinematics(element, [1, 0, 3], [0.1, np.nan, 0.0])
    with pytest.raises(sx.InputError, match="do not broadcast"):
        sx.forward_kinematics(element, np.zeros((2, 3), int), np.zeros((3, 3)))
    with pytest.raises(sx.InputError, match="frozen"):
        sx.forward_kinematics(element, [1, 0, 3], [0, 0, 0], frozen="bent")


def test_rotation_vector_has_scipys_bits():
    # The kinematics' closed form (the scene's joint rotations, the obstacles' screw axes) against
    # scipy's Rotation (an independent implementation): random rotations, small and tiny angles,
    # half turns (the canonical sign) and the identity.
    from scipy.spatial.transform import Rotation

    from selaxis.kinematics import rotation_vector

    rng = np.random.default_rng(3)
    axis = rng.normal(size=(200, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    rotvecs = np.concatenate(
        [
            Rotation.random(500, random_state=4).as_rotvec(),
            axis[:50] * 1e-4,
            axis[50:100] * 1e-9,
            axis[100:] * np.pi,
            np.zeros((1, 3)),
            np.diag([np.pi, np.pi, np.pi]),
        ]
    )
    matrices = Rotation.from_rotvec(rotvecs).as_matrix()
    ours = np.array([rotation_vector(R) for R in matrices])
    np.testing.assert_array_equal(ours, Rotation.from_matrix(matrices).as_rotvec())


def test_frozen_check_is_remembered_only_where_nothing_can_write_the_arrays(element, monkeypatch):
    """A shape checked once is not checked again while its arrays are immutable; an unpickled
    copy (writable arrays) or a read-only view of a writable array is checked at every use, and
    a shape that fails keeps failing."""
    import pickle

    from selaxis import kinematics

    calls = []
    check = kinematics.check_frozen_arrays
    monkeypatch.setattr(kinematics, "check_frozen_arrays", lambda *a: calls.append(1) or check(*a))
    state = sx.MeltState(element).step((1, 2, 0), (5.0, 2.0))
    shape = state.frozen
    calls.clear()
    for _ in range(3):
        shape.check(element)
    assert len(calls) == 0  # checked when the state was made
    for derived in (shape.flattened((4,)), shape.flattened((4,)).take(np.arange(2))):
        derived.check(element)
    assert len(calls) == 0  # cases picked or broadcast from a checked shape
    copy = pickle.loads(pickle.dumps(shape))
    assert copy.rotations.flags.writeable
    copy.check(element)
    copy.check(element)
    assert len(calls) == 2
    writable = np.array(shape.rotations)
    view = FrozenShape(np.broadcast_to(writable, (2,) + writable.shape), np.broadcast_to(shape.bend, (2, 3)))
    view.check(element)
    writable[0] = 2.0 * np.eye(3)  # the caller writes its array: the view's next check sees it
    with pytest.raises(sx.InputError, match="rotation"):
        view.check(element)
    with pytest.raises(sx.InputError, match="rotation"):
        sx.forward_kinematics(element, (1, 0, 0), (0.0, 0.0, 0.0), frozen=view)
    # Cases picked from such a view, after the caller wrote it (the review's case): a fresh,
    # immutable copy of the new values, which inherits no mark from the view; and a melt state
    # holding the view checks it when asked for its poses.
    writable[0] = np.eye(3)
    view.check(element)
    writable[0] = 2.0 * np.eye(3)
    with pytest.raises(sx.InputError, match="rotation"):
        view.take(np.array([0, 1])).check(element)
    writable[0] = np.eye(3)
    held = sx.MeltState(element, frozen=view)
    writable[0] = 2.0 * np.eye(3)
    with pytest.raises(sx.InputError, match="rotation"):
        _ = held.poses
    with pytest.raises(sx.InputError, match=r"\(\.\.\., 4, 3, 3\)"):
        shape.check(sx.Element.uniform(4))
