"""Figures under the Agg backend, checked on the drawn geometry (not only that something is drawn)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.animation import PillowWriter  # noqa: E402
from mpl_toolkits.mplot3d import proj3d  # noqa: E402
from PIL import Image  # noqa: E402

import selaxis  # noqa: E402
from selaxis.animation import _sequence_frames, animate_force_ramp, animate_sequence  # noqa: E402
from selaxis.obstacles import Box, Cylinder, Sphere, wrap_cylinder  # noqa: E402
from selaxis.outlines import body_outlines, body_polygons, fold_line_segment, place_outlines  # noqa: E402
from selaxis.plotting import (  # noqa: E402
    plot_angle_force,
    plot_configuration,
    plot_sequence,
    plot_state,
)
from selaxis.sequences import MeltState  # noqa: E402

ATOL = 1e-9
EL = selaxis.Element.default()
H = 0.5 * EL.thickness


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def _by_gid(ax, gid):
    found = [a for a in list(ax.collections) + list(ax.lines) + list(ax.texts) if a.get_gid() == gid]
    return found


def _tendon_lines(ax, t):
    """The drawn pieces of tendon t (1-based): its visible line and its line behind the strip."""
    return _by_gid(ax, f"tendon-{t}") + _by_gid(ax, f"tendon-{t}-hidden")


def _tendon_points(ax, t):
    """Every point drawn for tendon t, visible or hidden, shape (k, 3) (NaN run breaks dropped)."""
    pts = np.concatenate([np.column_stack(line.get_data_3d()) for line in _tendon_lines(ax, t)])
    return pts[~np.isnan(pts).any(axis=1)]


def _tendon_length(ax, t):
    """Drawn length of tendon t: its visible and hidden runs together, mm."""
    return sum(
        np.nansum(np.linalg.norm(np.diff(np.column_stack(line.get_data_3d()), axis=0), axis=1))
        for line in _tendon_lines(ax, t)
    )


def _project(ax, pts):
    x, y, _ = proj3d.proj_transform(*np.asarray(pts, float).T, ax.get_proj())
    return np.column_stack([x, y])


def _drawn_polygons(ax, gid="strip", draw=True):
    """The polygons of ``gid`` as projected on screen; ``draw=False`` reads them from the figure's
    last draw (one draw projects every panel of a figure: drawing it again gives the same ones)."""
    if draw:
        ax.figure.canvas.draw()
    (coll,) = _by_gid(ax, gid)
    return [p.vertices for p in coll.get_paths()]


def _matches(expected_2d, drawn):
    """Whether some drawn polygon has exactly the expected (projected) vertices."""
    for d in drawn:
        d = d[: len(expected_2d)]
        if d.shape == expected_2d.shape and all(
            np.min(np.linalg.norm(d - p, axis=1)) < 1e-9 for p in expected_2d
        ):
            return True
    return False


def _equilibrium(axes, forces):
    return selaxis.forward_statics(EL, axes, forces).theta


@pytest.mark.parametrize(
    "axes, forces", [((1, 0, 3), (4.0, 0.0)), ((2, 2, 2), (0.0, 6.0)), ((0, 3, 1), (5.0, 0.0))]
)
def test_plates_are_the_kinematics_body_outlines_on_both_faces(axes, forces):
    theta = _equilibrium(axes, forces)
    ax = plot_configuration(EL, axes, theta, forces=forces)
    drawn = _drawn_polygons(ax)
    for z in (H, -H):
        for poly in body_polygons(EL, axes, theta, z=z):
            assert _matches(_project(ax, poly), drawn)


def test_diagonal_fold_turns_a_triangle_out_of_the_plane():
    theta = _equilibrium((1, 0, 3), (4.0, 0.0))
    polys = body_polygons(EL, (1, 0, 3), theta)
    # Body 0 is the triangle above the diagonal and stays in the base plane; the rest of segment 1
    # turns about the diagonal, so its far corner (20, -10) rises while the diagonal itself stays put.
    assert len(polys[0]) == 3
    np.testing.assert_allclose(polys[0][:, 2], 0.0, atol=ATOL)
    corner = polys[1][np.argmin(np.linalg.norm(polys[1][:, :2] - [30.0, -10.0], axis=1))]
    assert corner[2] > 5.0
    on_fold = [
        p for p in polys[1] if np.min(np.linalg.norm(fold_line_segment(EL, 0, 1) - p[:2], axis=1)) < ATOL
    ]
    assert len(on_fold) == 2 and all(abs(p[2]) < ATOL for p in on_fold)


@pytest.mark.parametrize("axes", [(1, 0, 3), (0, 0, 0), (3, 2, 1), (2, 0, 0)])
def test_red_lines_are_exactly_the_melted_fold_lines(axes):
    theta = np.radians([30.0, -20.0, 40.0])
    ax = plot_configuration(EL, axes, theta)
    ax.figure.canvas.draw()
    red = _by_gid(ax, "lattice-melted")
    poses = selaxis.forward_kinematics(EL, axes, theta)
    expected = []
    for i, a in enumerate(axes):
        if a:
            seg = np.column_stack([fold_line_segment(EL, i, a), [0.0, 0.0]])
            expected.append(_project(ax, seg @ poses.bodies[i, :3, :3].T + poses.bodies[i, :3, 3]))
    if not expected:
        assert red == []
        return
    segs = red[0].get_segments()
    assert len(segs) == len(expected)
    for e in expected:
        assert any(np.allclose(s, e, atol=1e-9) or np.allclose(s[::-1], e, atol=1e-9) for s in segs)
    # Every other candidate line is drawn grey: a melted segment keeps its two unmelted lines, a
    # solid one its three, and an unmelted line crossing the fold is in two pieces.
    grey = _by_gid(ax, "lattice")[0].get_segments()
    n_lines = sum(3 - (a != 0) for a in axes)
    assert len(grey) >= n_lines


def test_tendons_chord_on_the_concave_side_and_arc_on_the_convex_side():
    axes, theta = (3, 3, 3), np.radians([60.0, 60.0, 60.0])
    ax = plot_configuration(EL, axes, theta, forces=(3.0, 0.0))
    poses = selaxis.forward_kinematics(EL, axes, theta)
    upper = _tendon_points(ax, 1)
    lower = _tendon_points(ax, 2)
    expected_fix = [
        np.array(
            [poses.bodies[k, :3, :3] @ EL.fixation_points[t, k] + poses.bodies[k, :3, 3] for k in range(4)]
        )
        for t in range(2)
    ]
    # Concave (upper) side: straight chords through the four fixation points only.
    fix = expected_fix[0]
    for p in fix:
        assert np.min(np.linalg.norm(upper - p, axis=1)) < ATOL
    for p in upper:
        s = np.clip(
            np.einsum("ij,ij->i", p - fix[:-1], fix[1:] - fix[:-1]) / np.sum((fix[1:] - fix[:-1]) ** 2, 1),
            0,
            1,
        )
        assert np.min(np.linalg.norm(fix[:-1] + s[:, None] * (fix[1:] - fix[:-1]) - p, axis=1)) < ATOL
    assert _tendon_length(ax, 1) == pytest.approx(
        np.linalg.norm(np.diff(fix, axis=0), axis=1).sum(), abs=1e-9
    )
    # Convex (lower) side: passes every fixation point and wraps each fold at radius |z|.
    for p in expected_fix[1]:
        assert np.min(np.linalg.norm(lower - p, axis=1)) < ATOL
    assert len(lower) > 4
    for i in range(3):
        q = poses.bodies[i, :3, :3] @ EL.joint_points[i] + poses.bodies[i, :3, 3]
        u = poses.bodies[i, :3, :3] @ EL.axis_table[i, 3]
        rel = lower - q
        dist = np.linalg.norm(rel - (rel @ u)[:, None] * u, axis=1)
        # Distance to fold i's line: the arc around it has radius |z| = 2.5 mm.
        assert np.sum(np.abs(dist - 2.5) < 1e-9) >= 8
    # The pulled tendon is emphasised and labelled with its force.
    lw = {t: _tendon_lines(ax, t)[0].get_linewidth() for t in (1, 2)}
    assert lw[1] > 2 * lw[2]
    assert _by_gid(ax, "force-label-1")[0].get_text().strip() == "3 N"
    assert _by_gid(ax, "force-label-2") == []


def test_convex_tendon_drawn_along_the_geodesic_on_a_diagonal():
    # Diagonal folds bent 60 deg: the lower (convex) tendon winds over each fold at radius |z| and
    # its drawn length is the geodesic span sum (the helix drawn with 8 chords, so a hair shorter).
    axes, theta = (1, 2, 1), np.radians([60.0, 60.0, 60.0])
    ax = plot_configuration(EL, axes, theta, forces=(3.0, 0.0))
    poses = selaxis.forward_kinematics(EL, axes, theta)
    lower = _tendon_points(ax, 2)
    for i in range(3):
        q = poses.bodies[i, :3, :3] @ EL.joint_points[i] + poses.bodies[i, :3, 3]
        u = poses.bodies[i, :3, :3] @ EL.axis_table[i, axes[i]]
        rel = lower - q
        dist = np.linalg.norm(rel - (rel @ u)[:, None] * u, axis=1)
        assert np.sum(np.abs(dist - 2.5) < 1e-9) >= 9
    drawn = _tendon_length(ax, 2)
    wrap = selaxis.tendon_lengths(EL, axes, theta)[1]
    arc = selaxis.tendon_lengths(EL, axes, theta, convex="arc")[1]
    assert wrap - 0.01 < drawn <= wrap + ATOL and arc - wrap > 1.0


def test_angle_labels_tip_frame_and_faded_comparison():
    theta = _equilibrium((1, 0, 3), (4.0, 0.0))
    ax = plot_configuration(
        EL, (1, 0, 3), theta, forces=(4, 0), show_tip_frame=True, compare=((0, 0, 0), np.zeros(3))
    )
    labels = [_by_gid(ax, f"angle-label-{i}")[0].get_text() for i in (1, 2, 3)]
    assert [float(s.split()[1].rstrip("°")) for s in labels] == pytest.approx(np.degrees(theta), abs=0.05)
    ghost = _drawn_polygons(ax, "strip-faded")
    for poly in body_polygons(EL, (0, 0, 0), np.zeros(3), z=H):
        assert _matches(_project(ax, poly), ghost)
    ax2 = plot_configuration(EL, (1, 0, 3), theta, show_angles=False)
    assert _by_gid(ax2, "angle-label-1") == []


def test_pen_fits_inside_the_parallel_diagonal_wrap():
    axes, forces = (1, 1, 1), (14.0, 0.0)
    theta = _equilibrium(axes, forces)
    pen = wrap_cylinder(EL, axes, theta)
    # Parallel diagonals: the pen lies along the fold lines.
    assert abs(pen.direction @ [np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0]) == pytest.approx(1.0)
    for z in (H, -H):
        for poly in body_polygons(EL, axes, theta, z=z):
            rel = poly - pen.point
            d = np.linalg.norm(rel - (rel @ pen.direction)[:, None] * pen.direction, axis=1)
            assert np.all(d >= pen.radius)
    assert 2.0 < pen.radius < 10.0
    ax = plot_configuration(EL, axes, theta, forces=forces, obstacles=[pen])
    assert len(_by_gid(ax, "obstacle")) == 1
    with pytest.raises(selaxis.InputError, match="obstacles"):
        plot_configuration(EL, axes, theta, obstacles=["pen"])
    with pytest.raises(selaxis.InputError, match="bent"):
        wrap_cylinder(EL, axes, np.zeros(3))
    with pytest.raises(selaxis.InputError, match="radius"):
        Cylinder(np.zeros(3), np.ones(3), -1.0)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        # checked when made, not where MuJoCo compiles the pen
        (
            lambda: Cylinder(np.zeros(3), (0, 1, 0), 5.0, extent=(5.0, -5.0)),
            r"^extent must be \(start, end\)",
        ),
        (
            lambda: Cylinder(np.zeros(3), (0, 1, 0), 5.0, extent=(5.0,)),
            r"^extent \(start, end\) must have shape",
        ),
        (
            lambda: Cylinder(np.zeros((2, 3)), (0, 1, 0), 5.0),
            r"^point must be 3 numbers \(mm\), got shape \(2, 3\)",
        ),
        (lambda: Sphere(np.zeros((2, 3)), 5.0), r"^centre must be 3 numbers \(mm\), got shape \(2, 3\)"),
        (lambda: Box(np.zeros(3), np.ones((2, 3))), r"^upper must be 3 numbers \(mm\), got shape \(2, 3\)"),
    ],
)
def test_obstacles_are_checked_when_they_are_made(make, message):
    with pytest.raises(selaxis.InputError, match=message):
        make()


@pytest.mark.parametrize("interval", [-5, 0, float("nan"), "100"])
def test_the_frame_interval_of_an_animation_is_a_positive_duration(interval):
    for animate in (
        lambda: animate_force_ramp(EL, (1, 0, 3), (4.0, 0.0), interval_ms=interval),
        lambda: animate_sequence(EL, [((3, 0, 0), (4.0, 0.0))], interval_ms=interval),
    ):
        with pytest.raises(selaxis.InputError, match=r"^interval_ms must be a finite positive number \(ms\)"):
            animate()


def test_state_panels_mark_each_step_and_end_in_the_s_shape():
    state = MeltState(EL).step((3, 0, 0), (4.0, 0.0)).step((0, 0, 3), (0.0, 4.0))
    axs = plot_sequence(state)
    assert len(axs) == 3
    axs[0].figure.canvas.draw()  # the three panels are one figure: one draw projects them all
    for k, ax in enumerate(axs[:2]):
        st = state.steps[k]
        drawn = _drawn_polygons(ax, draw=False)
        cut = np.array([3, 0, 0]) if k == 0 else np.array([3, 0, 3])
        for poly in place_outlines(body_outlines(EL, cut), st.poses.bodies, H):
            assert _matches(_project(ax, poly), drawn)
        red = _by_gid(ax, "lattice-melted")[0].get_segments()
        assert len(red) == 1
    # The S: the first joint bent up, the last down, and no melted (red) line on the frozen panel.
    assert state.bend[0] > 0 > state.bend[2]
    assert _by_gid(axs[2], "lattice-melted") == []
    assert _by_gid(axs[1], "strip-faded")  # the shape before step 2, faded
    single = plot_state(state, 0)
    assert single.get_title().startswith("step 1")
    with pytest.raises(selaxis.InputError, match="step"):
        plot_state(state, 2)
    with pytest.raises(selaxis.InputError, match="no steps"):
        plot_state(MeltState(EL))


def test_angle_force_curves_are_the_forward_statics_and_mark_the_limits():
    ax = plot_angle_force(EL, (1, 0, 3), tendon=0, force_max=30.0, n_points=31)
    f = np.linspace(0.0, 30.0, 31)
    eq = selaxis.forward_statics(EL, (1, 0, 3), np.column_stack([f, np.zeros_like(f)]))
    for i in range(3):
        (line,) = _by_gid(ax, f"angle-{i + 1}")
        np.testing.assert_allclose(line.get_xdata(), f)
        np.testing.assert_allclose(line.get_ydata(), np.degrees(eq.theta[:, i]), atol=1e-9)
        (limit,) = _by_gid(ax, f"limit-{i + 1}")
        assert limit.get_ydata()[0] == pytest.approx(np.degrees(eq.upper[0, i]))
    # The transverse joint saturates (its faces meet) and is marked at the force where it does:
    # solved between the samples (not the first sampled force past it) and labelled with it.
    (mark,) = _by_gid(ax, "saturation-3")
    first = int(np.flatnonzero(eq.at_limit[:, 2])[0])
    fs = float(mark.get_xdata()[0])
    assert f[first - 1] < fs < f[first]
    assert abs(fs - f[first]) > 0.05  # the grid's 1 N spacing would be off by this much
    tol = selaxis.plotting.angle_force_curve(EL, (1, 0, 3), tendon=0, force_max=30.0, n_points=31).force_tol
    assert tol < 1e-3
    probe = selaxis.forward_statics(EL, (1, 0, 3), np.array([[fs, 0.0], [fs - 2 * tol, 0.0]]))
    assert probe.at_limit[0, 2] and not probe.at_limit[1, 2]
    (label,) = _by_gid(ax, "saturation-label-3")
    assert label.get_text() == f"limit at {fs:.3g} N"
    assert _by_gid(ax, "saturation-1") == []  # the diagonal stays below its limit up to 30 N
    lower = plot_angle_force(EL, (1, 0, 3), tendon=1, force_max=10.0, n_points=5)
    assert np.all(_by_gid(lower, "angle-3")[0].get_ydata()[1:] < 0)
    with pytest.raises(selaxis.InputError, match="tendon"):
        plot_angle_force(EL, (1, 0, 3), tendon=2)
    with pytest.raises(selaxis.InputError, match="force_max"):
        plot_angle_force(EL, (1, 0, 3), force_max=-1.0)


def test_force_ramp_and_sequence_animations_write_gifs(tmp_path):
    anim = animate_force_ramp(EL, (1, 0, 3), (4.0, 0.0), n_frames=3)
    anim.save(tmp_path / "ramp.gif", writer=PillowWriter(fps=4), dpi=30)
    with Image.open(tmp_path / "ramp.gif") as im:
        assert im.n_frames == 3
    fig = plt.figure()
    anim = animate_sequence(
        EL, [((3, 0, 0), (4.0, 0.0)), ((0, 0, 3), (0.0, 4.0))], frames_per_step=2, fig=fig
    )
    anim.save(tmp_path / "seq.gif", writer=PillowWriter(fps=4), dpi=30)
    with Image.open(tmp_path / "seq.gif") as im:
        assert im.n_frames == 4
    # The legend fits inside the frame (a GIF is saved without a tight bounding box).
    renderer = fig.canvas.get_renderer()
    box = fig.axes[0].get_legend().get_window_extent(renderer)
    assert box.y0 >= 0 and box.x0 >= 0 and box.x1 <= fig.bbox.x1
    with Image.open(tmp_path / "ramp.gif") as im:
        first = np.asarray(im.convert("RGB"), dtype=float)
        im.seek(im.n_frames - 1)
        last = np.asarray(im.convert("RGB"), dtype=float)
    assert np.abs(first - last).mean() > 1.0  # the shape moves
    # The last frame of the sequence is its final step under full load, the first the flat strip.
    frames = _sequence_frames(EL, [((3, 0, 0), (4.0, 0.0)), ((0, 0, 3), (0.0, 4.0))], 2, "arc")
    state = MeltState(EL).step((3, 0, 0), (4.0, 0.0)).step((0, 0, 3), (0.0, 4.0))
    np.testing.assert_allclose(frames[-1]["poses"].bodies, state.steps[-1].poses.bodies, atol=1e-9)
    np.testing.assert_allclose(frames[0]["poses"].bodies, np.broadcast_to(np.eye(4), (4, 4, 4)), atol=1e-12)
    assert [fr["melted"].tolist() for fr in frames] == [[3, 0, 0]] * 2 + [[0, 0, 3]] * 2


@pytest.mark.parametrize(
    "call, word",
    [
        (lambda: plot_configuration(EL, (1, 0, 3), np.zeros((2, 3))), "theta"),
        (lambda: plot_configuration(EL, (1, 0), np.zeros(3)), "axes"),
        (lambda: plot_configuration(EL, (1, 0, 3), np.zeros(3), forces=(-1, 0)), "forces"),
        (lambda: plot_configuration(EL, (1, 0, 3), np.zeros(3), melted=(5, 0, 0)), "melted"),
        (lambda: plot_configuration(EL, (1, 0, 3), np.zeros(3), compare=(1, 2, 3)), "compare"),
        (lambda: plot_configuration(EL, (1, 0, 3), np.zeros(3), ax=plt.figure().add_subplot()), "3D"),
        (lambda: animate_force_ramp(EL, (1, 0, 3), (4, 0), n_frames=1), "n_frames"),
        (lambda: animate_sequence(EL, [((1, 0, 3),)]), "step 1"),
    ],
)
def test_bad_input_names_the_argument(call, word):
    with pytest.raises(selaxis.InputError, match=word):
        call()


def test_any_obstacle_is_drawn_with_its_own_surface():
    theta = selaxis.forward_statics(EL, (3, 3, 3), (4.0, 0.0)).theta
    ball = Sphere((30.0, 0.0, 20.0), 6.0)
    block = Box((-5.0, -15.0, -10.0), (0.0, 15.0, 0.0))
    ax = plot_configuration(EL, (3, 3, 3), theta, obstacles=[ball, block])
    surfaces = [c for c in ax.collections if c.get_gid() == "obstacle"]
    assert len(surfaces) == 2
    X, Y, Z = ball.surface()
    r = np.sqrt((X - 30.0) ** 2 + Y**2 + (Z - 20.0) ** 2)
    np.testing.assert_allclose(r, 6.0, atol=ATOL)
    X, Y, Z = block.surface()
    assert X.min() == -5.0 and X.max() == 0.0 and Z.min() == -10.0 and Z.max() == 0.0
    with pytest.raises(selaxis.InputError, match="upper must exceed lower"):
        Box((0.0, 0.0, 0.0), (1.0, -1.0, 1.0))
    with pytest.raises(selaxis.InputError, match="radius"):
        Sphere((0.0, 0.0, 0.0), 0.0)
    with pytest.raises(selaxis.InputError, match="Obstacle"):
        plot_configuration(EL, (3, 3, 3), theta, obstacles=["pen"])


def _ink(fig, keep) -> np.ndarray:
    """Pixels drawn by the artist ``keep`` alone (everything else hidden): a boolean mask."""
    ax = keep.axes
    hidden = [a for a in [*ax.get_children(), *fig.texts] if a is not keep and a.get_visible()]
    for a in hidden:
        a.set_visible(False)
    ax.set_axis_off()
    fig.canvas.draw()
    img = np.asarray(fig.canvas.buffer_rgba())[..., :3]
    for a in hidden:
        a.set_visible(True)
    ax.set_axis_on()
    return np.any(img < 250, axis=-1)


@pytest.mark.parametrize(
    ("axes", "forces"),
    [((0, 2, 2), (8.0, 0.0)), ((1, 1, 1), (14.0, 0.0)), ((1, 0, 3), (4.0, 0.0)), ((2, 3, 1), (0.0, 3.0))],
)
def test_force_labels_do_not_cover_the_angle_labels(axes, forces):
    # Fig. 5c ("8 N" on "theta3") and Fig. 6 ("14 N" on "theta3"), checked by the pixels each draws.
    eq = selaxis.forward_statics(EL, axes, forces)
    ax = plot_configuration(EL, axes, eq.theta, forces=forces)
    fig = ax.figure
    fig.set_dpi(100)
    force = [t for t in ax.texts if str(t.get_gid()).startswith("force-label-")]
    angle = [t for t in ax.texts if str(t.get_gid()).startswith("angle-label-")]
    assert len(force) == 1 and len(angle) == 3
    f_ink = _ink(fig, force[0])
    assert f_ink.sum() > 20
    for a in angle:
        assert not np.any(f_ink & _ink(fig, a)), a.get_text()
    plt.close(fig)


def test_a_configuration_has_a_legend_of_tendons_and_faces():
    from selaxis._scene import LOWER_FACE, UPPER_FACE

    ax = plot_configuration(EL, (1, 0, 3), (0.3, 0.1, 1.2), forces=(4.0, 0.0))
    legend = ax.get_legend()
    assert legend is not None and legend.get_gid() == "legend"
    labels = [t.get_text() for t in legend.get_texts()]
    assert labels[:2] == ["tendon 1: upper", "tendon 2: lower"]
    assert {"upper face", "lower face", "melted line"} <= set(labels)
    colours = dict(zip(labels, legend.legend_handles, strict=True))
    assert matplotlib.colors.to_hex(colours["upper face"].get_facecolor()) == UPPER_FACE
    assert matplotlib.colors.to_hex(colours["lower face"].get_facecolor()) == LOWER_FACE
    # The tendon lines drawn on the strip have the legend's colours.
    for t in (1, 2):
        (line,) = _by_gid(ax, f"tendon-{t}")
        assert line.get_color() == colours[labels[t - 1]].get_color()
    plt.close(ax.figure)
