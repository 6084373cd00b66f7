"""The MuJoCo export against independent references: closed-form inertia and tendon lengths,
selaxis kinematics and statics, and an energy minimisation with gravity written here.

Where the library today has only the paper's arc on the convex side, the statics comparisons use
transverse and solid segments (where the arc equals the geodesic wrap) or a wrap reference written
in this file. The tests marked SWITCH also compare with the library's ``convex="wrap"`` and
``forward_statics(..., gravity=...)`` as soon as those exist (``LIBRARY_WRAP``, ``LIBRARY_GRAVITY``
detect them), keeping the independent references of this file.
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import math
import typing

import mujoco
import numpy as np
import pytest
from scipy.optimize import minimize, minimize_scalar

import selaxis
from selaxis import Element, InputError, MeltState
from selaxis.kinematics import rotation_matrix
from selaxis.mjcf import M_PER_MM, _prism_inertia, to_mjcf
from selaxis.outlines import body_outlines

#: Named tolerances of this file.
LENGTH_TOL_M = 1e-9
REST_TOL_RAD = 1e-3
POSE_TOL_MM = 1e-9
MESH_RTOL = 1e-6

EL = Element.default()

#: SWITCH: the library's geodesic wrap and self-weight (issue 8), used once they are there.
LIBRARY_WRAP = "wrap" in typing.get_args(selaxis.tendons.ConvexModel)
LIBRARY_GRAVITY = "gravity" in inspect.signature(selaxis.forward_statics).parameters


def _model(xml: str):
    return mujoco.MjModel.from_xml_string(xml)


@functools.cache
def _default_model(axes: tuple[int, ...]):
    """``_model(to_mjcf(EL, axes, check=False))``, built once per axis selection for this module:
    the tendon-length tests draw the same selections of the default element over and over (64 of
    them); each test reads the model only (its own MjData), so every draw checks the same model
    its own export would have built."""
    return _model(to_mjcf(EL, axes, check=False))


def _lengths_mm(model, theta) -> np.ndarray:
    data = mujoco.MjData(model)
    data.qpos[:] = theta
    mujoco.mj_forward(model, data)
    return data.ten_length / M_PER_MM


def wrap_reference(element: Element, axes, theta) -> np.ndarray:
    """Independent span lengths (N, m), mm: the concave chord ``|R(u, theta) v - w|`` and the convex
    geodesic wrap ``sqrt((p_A + p_B + |z| |theta|)^2 + q^2)``, p the in-plane distances of the
    fixation points from the fold line, q their separation along it."""
    out = np.zeros((element.n_segments, element.n_tendons))
    for i in range(element.n_segments):
        u = element.axis_table[i, axes[i]]
        q0 = element.joint_points[i]
        normal = np.cross([0.0, 0.0, 1.0], u)
        for j, tendon in enumerate(element.tendons):
            A = element.fixation_points[j, i] - q0
            B = element.fixation_points[j, i + 1] - q0
            if theta[i] * tendon.z > 0:
                out[i, j] = np.linalg.norm(rotation_matrix(u, theta[i]) @ B - A)
            else:
                p_sum = abs(A @ normal) + abs(B @ normal) + abs(tendon.z * theta[i])
                out[i, j] = math.hypot(p_sum, (B - A) @ u)
    return out


# ----------------------------------------------------------------------------- the model itself
def test_joint_and_motor_names_and_units():
    m = _model(to_mjcf(EL, (1, 0, 3)))
    assert [m.joint(i).name for i in range(m.njnt)] == ["joint1", "joint2", "joint3"]
    assert [m.actuator(i).name for i in range(m.nu)] == ["tendon1", "tendon2"]
    assert [m.tendon(i).name for i in range(m.ntendon)] == ["tendon1", "tendon2"]
    # SI: stiffness N m/rad = N mm/rad / 1000, lengths in m.
    np.testing.assert_allclose(m.jnt_stiffness, np.array([27.0, 115.0, 21.7]) * 1e-3)
    np.testing.assert_allclose(_lengths_mm(m, np.zeros(3)), [60.0, 60.0], atol=1e-9)
    assert m.opt.timestep == pytest.approx(1e-4)


@pytest.mark.parametrize("axes", [(1, 0, 3), (2, 2, 1), (3, 3, 3), (0, 1, 2)])
def test_inertia_matches_mujoco_mesh_integration(axes):
    """Our closed-form prism inertia against MuJoCo's own integration of the same meshes."""
    xml = to_mjcf(EL, axes, check=False)
    density = EL.density
    mesh_xml = xml.replace('inertiafromgeom="false"', 'inertiafromgeom="true"')
    mesh_xml = mesh_xml.replace('class="strip"/>', f'class="strip" density="{density}"/>')
    mesh_xml = "\n".join(line for line in mesh_xml.splitlines() if "<inertial" not in line)
    # Wrapping cylinders and obstacles carry no mass.
    mesh_xml = mesh_xml.replace('class="wrap"/>', 'class="wrap" mass="0"/>')
    ours, mesh = _model(xml), _model(mesh_xml)
    # MuJoCo stores mesh vertices in single precision: agreement to float32 round-off.
    np.testing.assert_allclose(ours.body_mass[1:], mesh.body_mass[1:], rtol=MESH_RTOL)
    for b in range(1, ours.nbody):
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, mesh.body_iquat[b])
        full_mesh = R.reshape(3, 3) @ np.diag(mesh.body_inertia[b]) @ R.reshape(3, 3).T
        mujoco.mju_quat2Mat(R, ours.body_iquat[b])
        full_ours = R.reshape(3, 3) @ np.diag(ours.body_inertia[b]) @ R.reshape(3, 3).T
        scale = EL.length * M_PER_MM
        np.testing.assert_allclose(ours.body_ipos[b], mesh.body_ipos[b], atol=MESH_RTOL * scale)
        np.testing.assert_allclose(full_ours, full_mesh, atol=MESH_RTOL * np.abs(full_mesh).max())


def test_prism_inertia_of_a_rectangle():
    """A 20 x 10 mm plate 5 mm thick: m = rho V, Ixx = m (w^2 + t^2) / 12, Izz = m (l^2 + w^2) / 12."""
    mass, com, inertia = _prism_inertia([[0, 0], [20, 0], [20, 10], [0, 10]], 5.0, 1000.0)
    assert mass == pytest.approx(1000.0 * 20e-3 * 10e-3 * 5e-3)
    np.testing.assert_allclose(com, [10e-3, 5e-3, 0.0])
    expected = mass / 12 * np.diag([10e-3**2 + 5e-3**2, 20e-3**2 + 5e-3**2, 20e-3**2 + 10e-3**2])
    np.testing.assert_allclose(inertia, expected, atol=1e-18)


def test_masses_follow_the_element_density():
    dense = dataclasses.replace(EL, density=2000.0)
    assert EL.density == 1100.0
    m1, m2 = _model(to_mjcf(EL, (3, 3, 3))), _model(to_mjcf(dense, (3, 3, 3)))
    np.testing.assert_allclose(m2.body_mass[1:], m1.body_mass[1:] * 2000.0 / 1100.0)
    # 3 segments of 20 x 20 x 5 mm at 1100 kg/m^3.
    assert m1.body_mass.sum() == pytest.approx(1100.0 * 60e-3 * 20e-3 * 5e-3)


@pytest.mark.parametrize("seed", range(4))
def test_body_poses_match_forward_kinematics(seed):
    """qpos == theta with the same sign: MuJoCo's body frames equal selaxis's T_s_b, with a frozen
    melt state baked into the placement."""
    rng = np.random.default_rng(seed)
    state = MeltState(EL).step(rng.integers(0, 4, 3), rng.uniform(0, 5, 2))
    axes = rng.integers(0, 4, 3)
    m = _model(to_mjcf(EL, axes, state=state))
    data = mujoco.MjData(m)
    theta = rng.uniform(-1.0, 1.0, 3)
    data.qpos[:] = theta
    mujoco.mj_forward(m, data)
    poses = selaxis.forward_kinematics(EL, axes, theta, frozen=state.frozen)
    for b in range(EL.n_segments + 1):
        np.testing.assert_allclose(data.xpos[b + 1] / M_PER_MM, poses.bodies[b, :3, 3], atol=POSE_TOL_MM)
        np.testing.assert_allclose(data.xmat[b + 1].reshape(3, 3), poses.bodies[b, :3, :3], atol=1e-12)
    tip = data.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "tip")] / M_PER_MM
    np.testing.assert_allclose(tip, poses.tip_position, atol=POSE_TOL_MM)


def test_positive_angle_bends_toward_upper_face():
    m = _model(to_mjcf(EL, (3, 3, 3)))
    data = mujoco.MjData(m)
    data.qpos[:] = [0.0, 0.0, 0.3]
    mujoco.mj_forward(m, data)
    assert data.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "tip")][2] > 0


# ----------------------------------------------------------------------------- tendon lengths
@pytest.mark.parametrize("seed", range(3))
def test_tendon_lengths_match_the_closed_form_wrap(seed):
    """Random axes (diagonals included) and random angles across the whole joint range."""
    rng = np.random.default_rng(seed)
    for _ in range(40):
        axes = rng.integers(0, 4, 3)
        m = _default_model(tuple(int(a) for a in axes))
        lo, hi = selaxis.joint_limits(EL, axes)
        theta = rng.uniform(lo, hi)
        ref = wrap_reference(EL, axes, theta).sum(axis=0)
        np.testing.assert_allclose(_lengths_mm(m, theta) * M_PER_MM, ref * M_PER_MM, atol=LENGTH_TOL_M)


def _random_element(rng) -> Element:
    """Segments of different lengths and width, thin or thick, tendons off the centre line with
    unequal |z|, fold lines corner to corner and transverse."""
    n = int(rng.integers(1, 5))
    lengths = rng.uniform(10.0, 30.0, n)
    width, offset = float(rng.uniform(8.0, 25.0)), float(rng.uniform(0.5, 6.0))
    cands = tuple(
        tuple(
            selaxis.FoldLine.from_degrees(d, 25.0)
            for d in (math.degrees(math.atan2(width, x)), -math.degrees(math.atan2(width, x)), 90.0)
        )
        for x in lengths
    )
    tendons = (
        selaxis.Tendon(float(rng.uniform(-width / 4, width / 4)), offset),
        selaxis.Tendon(float(rng.uniform(-width / 4, width / 4)), -offset * float(rng.uniform(0.5, 1.5))),
    )
    return Element(tuple(lengths), width, cands, (115.0,) * n, tendons, thickness=3.2 * offset)


@pytest.mark.parametrize("seed", range(3))
def test_tendon_lengths_on_random_elements(seed):
    rng = np.random.default_rng(50 + seed)
    for _ in range(15):
        el = _random_element(rng)
        models = {}  # an axis selection drawn again for this element reads the model built for it
        for _ in range(4):
            axes = rng.integers(0, 4, el.n_segments)
            key = tuple(int(a) for a in axes)
            if key not in models:
                models[key] = _model(to_mjcf(el, axes, check=False))
            m = models[key]
            lo, hi = selaxis.joint_limits(el, axes)
            # Near the limits too: the fold limit of a thin strip is close to a half turn.
            edge = np.where(rng.random(el.n_segments) < 0.5, lo, hi) * 0.9999
            theta = np.where(rng.random(el.n_segments) < 0.3, edge, rng.uniform(lo, hi))
            ref = wrap_reference(el, axes, theta).sum(axis=0)
            np.testing.assert_allclose(_lengths_mm(m, theta) * M_PER_MM, ref * M_PER_MM, atol=LENGTH_TOL_M)


def test_tendon_lengths_at_the_limits_and_near_zero():
    for axes in [(1, 1, 1), (3, 3, 3), (2, 0, 1)]:
        m = _default_model(tuple(int(a) for a in axes))
        lo, hi = selaxis.joint_limits(EL, axes)
        for theta in [1e-9 * np.ones(3), -1e-9 * np.ones(3), hi * (1 - 1e-9), lo * (1 - 1e-9), np.zeros(3)]:
            ref = wrap_reference(EL, axes, theta).sum(axis=0)
            np.testing.assert_allclose(_lengths_mm(m, theta) * M_PER_MM, ref * M_PER_MM, atol=LENGTH_TOL_M)


def test_tendon_lengths_match_the_library():
    """SWITCH: today transverse and solid segments only, where the library's arc is the wrap; with
    the library's convex="wrap" every axis selection."""
    rng = np.random.default_rng(7)
    for _ in range(30):
        axes = rng.integers(0, 4, 3) if LIBRARY_WRAP else rng.choice([0, 3], 3)
        kw = {"convex": "wrap"} if LIBRARY_WRAP else {}
        m = _default_model(tuple(int(a) for a in axes))
        lo, hi = selaxis.joint_limits(EL, axes)
        theta = rng.uniform(lo, hi)
        np.testing.assert_allclose(
            _lengths_mm(m, theta) * M_PER_MM,
            selaxis.tendon_lengths(EL, axes, theta, **kw) * M_PER_MM,
            atol=LENGTH_TOL_M,
        )


def test_chord_export_takes_the_chord_on_both_sides():
    m = _model(to_mjcf(EL, (1, 2, 3), convex="chord", check=False))
    theta = np.array([-0.8, 0.6, -1.2])
    np.testing.assert_allclose(
        _lengths_mm(m, theta), selaxis.tendon_lengths(EL, (1, 2, 3), theta, convex="chord"), atol=1e-9
    )


# ----------------------------------------------------------------------------- rest state = statics
def _rest(axes, forces, **kw):
    sim = selaxis.simulate(EL, axes, forces, duration=kw.pop("duration", 0.8), **kw)
    assert sim.settled
    return sim.theta[-1]


@pytest.mark.parametrize("seed", range(3))
def test_rest_state_matches_forward_statics(seed):
    """Transverse and solid segments (arc == wrap), one tendon and co-contraction."""
    rng = np.random.default_rng(100 + seed)
    axes = rng.choice([0, 3], 3)
    one = np.zeros(2)
    one[rng.integers(0, 2)] = rng.uniform(0.5, 4.0)
    both = rng.uniform(0.5, 3.0, 2)
    for forces in (one, both):
        eq = selaxis.forward_statics(EL, axes, forces)
        assert eq.converged and eq.stable and not np.any(eq.at_limit)
        np.testing.assert_allclose(_rest(axes, forces), eq.theta, atol=REST_TOL_RAD)


def test_rest_state_matches_forward_statics_on_random_elements():
    """Other lengths, widths, thicknesses (so masses and frequencies), tendon offsets."""
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(10):
        el = _random_element(rng)
        axes = rng.choice([0, 3], el.n_segments)
        forces = np.zeros(2)
        forces[rng.integers(0, 2)] = rng.uniform(0.3, 3.0)
        eq = selaxis.forward_statics(el, axes, forces)
        if not (eq.converged and eq.stable) or np.any(eq.at_limit):
            continue
        sim = selaxis.simulate(el, axes, forces, duration=0.8)
        assert sim.settled
        np.testing.assert_allclose(sim.theta[-1], eq.theta, atol=REST_TOL_RAD)
        checked += 1
    assert checked >= 6


def _wrap_statics(axes, forces):
    """Independent forward statics with the wrap: V separates per joint, k theta^2 / 2 + f . s(theta),
    minimised from the flat strip downhill (the library's forward_statics(convex="wrap") once it exists
    is compared too, see LIBRARY_WRAP)."""
    k = EL.stiffness_table[np.arange(3), axes]
    theta = np.zeros(3)
    for i in range(3):

        def V(t, i=i):
            th = np.zeros(3)
            th[i] = t
            return 0.5 * k[i] * t * t + forces @ wrap_reference(EL, axes, th)[i]

        lo, hi = selaxis.joint_limits(EL, axes)
        side = 1.0 if V(1e-4) < V(-1e-4) else -1.0
        bound = hi[i] if side > 0 else lo[i]
        theta[i] = minimize_scalar(
            V, bounds=sorted((0.0, 0.95 * bound)), method="bounded", options={"xatol": 1e-12}
        ).x
    return theta


@pytest.mark.parametrize(
    "axes, forces", [((1, 2, 3), (3.0, 2.0)), ((2, 1, 1), (1.0, 4.0)), ((1, 0, 2), (0.0, 3.0))]
)
def test_rest_state_with_diagonals_matches_the_wrap_statics(axes, forces):
    forces = np.array(forces)
    rest = _rest(axes, forces)
    np.testing.assert_allclose(rest, _wrap_statics(axes, forces), atol=REST_TOL_RAD)
    if LIBRARY_WRAP:  # SWITCH
        eq = selaxis.forward_statics(EL, axes, forces, convex="wrap")
        np.testing.assert_allclose(rest, eq.theta, atol=REST_TOL_RAD)


def _gravity_statics(axes, forces, gravity, start):
    """Independent statics with self-weight: minimise V + sum_b m_b (-g . c_b(theta)) with the
    centres of mass carried by selaxis kinematics (the library's forward_statics(gravity=...) once it
    exists is compared too, see LIBRARY_GRAVITY)."""
    masses, centres = [], []
    for poly in body_outlines(EL, axes):
        mass, com, _ = _prism_inertia(poly, EL.thickness, EL.density)
        masses.append(mass)
        centres.append(com / M_PER_MM)
    k = EL.stiffness_table[np.arange(3), axes]
    g = np.asarray(gravity)

    def V(theta):
        T = selaxis.forward_kinematics(EL, axes, theta).bodies
        c = np.einsum("bij,bj->bi", T[:, :3, :3], np.array(centres)) + T[:, :3, 3]  # mm
        weight = -sum(mb * (g @ cb) for mb, cb in zip(masses, c * M_PER_MM, strict=True))  # J
        spring = 0.5 * np.sum(k * theta**2) * M_PER_MM  # N mm -> J
        tendons = forces @ selaxis.tendon_lengths(EL, axes, theta) * M_PER_MM
        return (spring + tendons + weight) * 1e3

    return minimize(
        V, start, method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-14, "maxiter": 20000}
    ).x


@pytest.mark.parametrize("gravity", [(0.0, 0.0, -9.81), (-9.81, 0.0, 0.0)])
def test_rest_state_with_gravity_matches_the_energy_minimum(gravity):
    axes, forces = (3, 0, 3), np.array([2.0, 0.0])
    no_g = selaxis.forward_statics(EL, axes, forces).theta
    ref = _gravity_statics(axes, forces, gravity, no_g)
    assert np.abs(ref - no_g).max() > 20 * REST_TOL_RAD  # gravity matters here
    rest = _rest(axes, forces, gravity=gravity)
    np.testing.assert_allclose(rest, ref, atol=REST_TOL_RAD)
    if LIBRARY_GRAVITY:  # SWITCH
        eq = selaxis.forward_statics(EL, axes, forces, gravity=gravity)
        np.testing.assert_allclose(rest, eq.theta, atol=REST_TOL_RAD)


def test_melt_state_step_matches_statics_from_the_frozen_shape():
    state = MeltState(EL).step((3, 0, 0), (4.0, 0.0))
    eq = selaxis.forward_statics(EL, (0, 0, 3), (0.0, 4.0), frozen=state.frozen)
    np.testing.assert_allclose(_rest((0, 0, 3), (0.0, 4.0), state=state), eq.theta, atol=REST_TOL_RAD)


# ----------------------------------------------------------------------------- contact
def test_pen_grasp_of_fig6_stops_on_the_pen_with_a_contact_force():
    axes, forces = (1, 1, 1), (14.0, 0.0)
    eq = selaxis.forward_statics(EL, axes, forces)
    pen = selaxis.grasp_pen(EL, axes, eq.theta)
    free = selaxis.simulate(EL, axes, forces, duration=0.8, ramp=0.3)
    held = selaxis.simulate(EL, axes, forces, duration=0.8, ramp=0.3, obstacles=[pen])
    np.testing.assert_allclose(free.theta[-1], eq.theta, atol=REST_TOL_RAD)
    assert held.settled and free.settled
    assert np.all(held.theta[-1] < eq.theta - 0.01)  # stopped short of the free shape
    assert held.theta[-1].min() > 1.0  # but closed a long way onto the pen
    assert held.contact_force[-1, 0] > 0.2
    assert np.all(free.contact_force.shape == (len(free.time), 0))
    # Balance about the pen: the contact force appears only once the strip reaches it.
    assert held.contact_force[0, 0] == 0.0


def test_box_and_sphere_become_geoms_and_block_the_strip():
    box = selaxis.Box((50.0, -15.0, -30.0), (70.0, 15.0, -6.0))
    ball = selaxis.Sphere((30.0, 0.0, 40.0), 3.0)
    m = _model(to_mjcf(EL, (3, 3, 3), obstacles=[box, ball]))
    types = {m.geom(g).name: int(m.geom_type[g]) for g in range(m.ngeom) if m.geom(g).name.startswith("obst")}
    assert types == {"obstacle1": mujoco.mjtGeom.mjGEOM_BOX, "obstacle2": mujoco.mjtGeom.mjGEOM_SPHERE}
    np.testing.assert_allclose(m.geom_size[m.geom("obstacle1").id], [0.01, 0.015, 0.012])
    sim = selaxis.simulate(EL, (3, 3, 3), (0.0, 3.0), duration=0.6, obstacles=[box])
    free = selaxis.forward_statics(EL, (3, 3, 3), (0.0, 3.0))
    assert sim.contact_force[-1, 0] > 0.05
    assert sim.theta[-1, 2] > free.theta[2] + 0.05  # the box holds the tip up


def test_self_contact_of_a_tight_curl_is_reported():
    sim = selaxis.simulate(EL, (3, 3, 3), (20.0, 0.0), duration=0.4, ramp=0.2)
    assert sim.self_contact.max() > 1.0
    assert sim.self_contact[0] == 0.0


def test_obstacle_overlapping_the_strip_at_rest_is_refused():
    with pytest.raises(InputError, match=r"obstacles\[0\] overlaps piece 0"):
        to_mjcf(EL, (1, 1, 1), obstacles=[selaxis.Sphere((5.0, 0.0, 0.0), 4.0)])
    with pytest.raises(InputError, match=r"obstacles\[0\] overlaps"):
        selaxis.simulate(EL, (1, 1, 1), (1.0, 0.0), obstacles=[selaxis.Sphere((45.0, 0.0, 2.0), 2.0)])


# ----------------------------------------------------------------------------- bad input
def test_what_mujoco_cannot_represent_is_one_clear_error():
    with pytest.raises(
        InputError, match="convex='arc' cannot be modelled in MuJoCo across the fold line of segment 1"
    ):
        to_mjcf(EL, (1, 0, 3), convex="arc")
    to_mjcf(EL, (3, 0, 3), convex="arc")  # the arc is the wrap there
    with pytest.raises(InputError, match="convex must be one of"):
        to_mjcf(EL, (3, 0, 3), convex="helix")
    batch = MeltState(EL).step([(3, 0, 0), (0, 0, 3)], (4.0, 0.0))
    with pytest.raises(InputError, match="state must be one melt state"):
        to_mjcf(EL, (0, 0, 0), state=batch)
    with pytest.raises(InputError, match="one selection"):
        to_mjcf(EL, [(1, 0, 3), (3, 3, 3)])
    with pytest.raises(InputError, match="obstacles\\[0\\] must be a Cylinder, Sphere or Box"):
        to_mjcf(EL, (1, 0, 3), obstacles=["pen"])
    with pytest.raises(InputError, match="gravity"):
        to_mjcf(EL, (1, 0, 3), gravity=(0, -9.81))
    with pytest.raises(InputError, match="damping"):
        to_mjcf(EL, (1, 0, 3), damping=0.0)
    with pytest.raises(InputError, match="state must belong to the same element"):
        to_mjcf(Element.uniform(4), (0, 0, 0, 0), state=MeltState(EL))


def test_cast_memory_state_relaxes_where_the_statics_do():
    # memory="cast": a re-melted joint's spring is relaxed at -bend (springref), as MeltState.rest.
    st = selaxis.MeltState(EL, memory="cast").step((3, 0, 0), (4.0, 0.0))
    ax, f = (3, 0, 3), (2.0, 0.0)
    sim = selaxis.simulate(EL, ax, f, state=st, duration=3.0)
    eq = selaxis.forward_statics(EL, ax, f, frozen=st.frozen, rest=st.rest(ax))
    assert sim.settled
    np.testing.assert_allclose(sim.theta[-1], eq.theta, atol=1e-6)
    ref = selaxis.MeltState(EL).step((3, 0, 0), (4.0, 0.0))  # the reference memory differs
    assert np.abs(selaxis.forward_statics(EL, ax, f, frozen=ref.frozen).theta - eq.theta).max() > 0.1
