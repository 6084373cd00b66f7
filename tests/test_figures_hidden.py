"""Hidden tendons: pieces the strip hides from the viewer are drawn dotted and faded (docs/figures.md).

The drawing decides visibility itself (mplot3d has no depth buffer). These tests check that choice
against independent geometry: the face normals of the kinematics' bodies, matplotlib's own camera,
and a top view in which a point is hidden exactly when a body's plate lies above it.
"""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from click.testing import CliRunner  # noqa: E402
from matplotlib.path import Path  # noqa: E402
from mpl_toolkits.mplot3d import proj3d  # noqa: E402
from PIL import Image  # noqa: E402

import selaxis  # noqa: E402
from selaxis._scene import _scene, occluded, view_direction  # noqa: E402
from selaxis.cli import main  # noqa: E402
from selaxis.outlines import body_polygons  # noqa: E402
from selaxis.plotting import TENDON_COLORS, plot_configuration  # noqa: E402
from selaxis.plotting._draw import HIDDEN_ALPHA  # noqa: E402

EL = selaxis.Element.default()
H = 0.5 * EL.thickness
ABOVE = (math.radians(60.0), math.radians(-105.0))
BELOW = (math.radians(-60.0), math.radians(-105.0))
TOP = (0.5 * math.pi, -0.5 * math.pi)


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def _line(ax, gid):
    (line,) = [a for a in ax.lines if a.get_gid() == gid]
    return line


def _points(ax, gid):
    pts = np.column_stack(_line(ax, gid).get_data_3d())
    return pts[~np.isnan(pts).any(axis=1)]


def test_view_direction_is_matplotlibs_line_of_sight():
    # Moving a point along the view direction does not move it on screen, and brings it nearer.
    ax = plot_configuration(EL, (1, 0, 3), (0.3, 0.1, 1.2), view=(0.4, -1.9))
    M = ax.get_proj()
    u = view_direction(math.radians(ax.elev), math.radians(ax.azim))
    p = np.array([20.0, 3.0, 4.0])
    a = np.array(proj3d.proj_transform(*p, M))
    b = np.array(proj3d.proj_transform(*(p + 10.0 * u), M))
    np.testing.assert_allclose(a[:2], b[:2], atol=1e-12)
    assert b[2] != pytest.approx(a[2])
    assert ax.elev == pytest.approx(math.degrees(0.4)) and ax.azim == pytest.approx(math.degrees(-1.9))


@pytest.mark.parametrize("theta", [(0.0, 0.0, 0.0), (0.2, -0.1, 0.3)])
def test_strip_from_above_hides_the_lower_tendon_and_from_below_the_upper(theta):
    poses = selaxis.forward_kinematics(EL, (3, 3, 3), theta)
    for view, seen, behind in ((ABOVE, 1, 2), (BELOW, 2, 1)):
        u = view_direction(*view)
        # Independent: every body's upper-face normal R e_z faces this viewer (above) or not (below).
        facing = poses.bodies[:, :3, 2] @ u
        assert np.all(facing > 0) if seen == 1 else np.all(facing < 0)
        ax = plot_configuration(EL, (3, 3, 3), theta, forces=(2.0, 2.0), view=view)
        assert len(_points(ax, f"tendon-{seen}")) > 50
        assert len(_points(ax, f"tendon-{seen}-hidden")) == 0
        assert len(_points(ax, f"tendon-{behind}")) == 0
        hidden = _line(ax, f"tendon-{behind}-hidden")
        assert len(_points(ax, f"tendon-{behind}-hidden")) > 50
        assert hidden.get_linestyle() == ":" and hidden.get_alpha() == HIDDEN_ALPHA
        assert hidden.get_color() == TENDON_COLORS[behind - 1]
        # Drawn over the plates (seen, faded) but under the visible tendon.
        assert 1.0 < hidden.get_zorder() < _line(ax, f"tendon-{seen}").get_zorder()


def _face_above(point, polys):
    """Whether some face (planar polygon, 3D) covers ``point`` seen from +z, and lies above it:
    matplotlib's point-in-polygon on the xy projection and the face's plane height there."""
    for poly in polys:
        if not Path(poly[:, :2]).contains_point(point[:2]):
            continue
        n = np.cross(poly[1] - poly[0], poly[2] - poly[0])
        if abs(n[2]) < 1e-9:
            continue
        z = poly[0, 2] - (n[0] * (point[0] - poly[0, 0]) + n[1] * (point[1] - poly[0, 1])) / n[2]
        if z > point[2] + 1e-6:
            return True
    return False


@pytest.mark.parametrize(
    ("axes", "theta"),
    [((3, 0, 0), np.radians([150.0, 0.0, 0.0])), ((3, 3, 3), np.radians([100.0, -60.0, 40.0]))],
)
def test_seen_from_the_top_a_piece_is_hidden_exactly_where_a_face_lies_above_it(axes, theta):
    ax = plot_configuration(EL, axes, theta, forces=(3.0, 0.0), view=TOP)
    poses = selaxis.forward_kinematics(EL, axes, theta)
    faces = _scene(EL, poses.bodies, poses.tip, np.array(axes), np.array(axes), True).faces
    # The faces are the kinematics' plates (test_plotting) plus side walls and hinge arcs.
    plates = [p for z in (H, -H) for p in body_polygons(EL, axes, theta, z=z)]
    assert all(any(f.shape == p.shape and np.allclose(f, p) for f in faces) for p in plates)
    n_hidden = 0
    for t in (1, 2):
        for gid, expect in ((f"tendon-{t}", False), (f"tendon-{t}-hidden", True)):
            pts = np.column_stack(_line(ax, gid).get_data_3d())
            mids = 0.5 * (pts[1:] + pts[:-1])
            mids = mids[~np.isnan(mids).any(axis=1)]
            for m in mids:
                assert _face_above(m, faces) is expect, (gid, m)
            n_hidden += len(mids) if expect else 0
    assert n_hidden > 20


def test_a_tendon_on_a_face_turned_to_the_viewer_is_hidden_behind_another_body():
    # Folded back 150 deg, bodies 1-3 lie over body 0: the upper tendon's first fixation point is on
    # body 0's upper face, which faces the viewer above, yet body 1 hides it.
    theta = np.radians([150.0, 0.0, 0.0])
    poses = selaxis.forward_kinematics(EL, (3, 0, 0), theta)
    assert poses.bodies[0, :3, 2] @ view_direction(*TOP) > 0.99
    ax = plot_configuration(EL, (3, 0, 0), theta, forces=(3.0, 0.0), view=TOP)
    start = EL.fixation_points[0, 0]
    hidden, visible = _points(ax, "tendon-1-hidden"), _points(ax, "tendon-1")
    assert np.min(np.linalg.norm(hidden - start, axis=1)) < 1e-9
    assert len(visible) == 0 or np.min(np.linalg.norm(visible - start, axis=1)) > 0.1
    # The fixation dot there is faded too.
    dots = [c for c in ax.collections if c.get_alpha() == HIDDEN_ALPHA]
    assert any(np.allclose(c._offsets3d[0], start[0]) for c in dots)


def test_occluded_on_a_single_square():
    square = [np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]])]
    up = np.array([0.0, 0.0, 1.0])
    pts = np.array(
        [
            [0.5, 0.5, -1.0],  # under the square: hidden from above
            [1.5, 0.5, -1.0],  # beside it
            [0.5, 0.5, 1.0],  # in front of it
            [0.5, 0.5, 0.0],  # on it (its own face)
            [1.0, 0.5, -1.0],  # under its edge: a grazing ray is not blocked
        ]
    )
    np.testing.assert_array_equal(occluded(pts, square, up), [True, False, False, False, False])
    np.testing.assert_array_equal(occluded(pts, square, -up), [False, False, True, False, False])
    # Seen edge-on, a face covers nothing.
    assert not occluded(pts, square, np.array([1.0, 0.0, 0.0])).any()


def test_view_is_in_radians_and_degrees_are_refused():
    with pytest.raises(selaxis.InputError, match="view must be .* in rad"):
        plot_configuration(EL, (1, 0, 3), (0.3, 0.1, 1.2), view=(38.0, -105.0))
    ax = plot_configuration(EL, (1, 0, 3), (0.3, 0.1, 1.2), view=(0.5, 1.0))
    assert ax.elev == pytest.approx(math.degrees(0.5))


def test_legend_names_the_hidden_style():
    ax = plot_configuration(EL, (1, 0, 3), (0.3, 0.1, 1.2), forces=(4.0, 0.0))
    assert "tendon behind the strip" in [t.get_text() for t in ax.get_legend().get_texts()]


def _saturated_pixels(path, colour):
    rgb = np.asarray(Image.open(path).convert("RGB"), dtype=float)
    target = np.array(matplotlib.colors.to_rgb(colour)) * 255
    return int(np.sum(np.linalg.norm(rgb - target, axis=-1) < 30))


def test_cli_view_from_below_draws_the_upper_tendon_faded(tmp_path):
    # The CLI takes --view in degrees. Bent a little (1 N), every upper face turns away from a viewer
    # below, so the pulled upper tendon is drawn faded: far fewer pixels carry its full colour.
    counts = {}
    for name, view in (("above", "60,-105"), ("below", "-60,-105")):
        out = tmp_path / f"{name}.png"
        res = CliRunner().invoke(
            main,
            [
                "plot",
                "--axes",
                "3,3,3",
                "--forces",
                "1,0",
                "--no-angles",
                f"--view={view}",
                "--dpi",
                "60",
                "-o",
                str(out),
            ],
        )
        assert res.exit_code == 0, res.output
        counts[name] = _saturated_pixels(out, TENDON_COLORS[0])
    assert counts["above"] > 100 and counts["below"] < counts["above"] / 4
    res = CliRunner().invoke(
        main, ["plot", "--axes", "3,3,3", "--forces", "3,0", "--view", "0,400", "-o", str(tmp_path / "x.png")]
    )
    assert res.exit_code == 2 and "--view" in res.output


def _moller_trumbore(points, faces, u, scale):
    """Independent reference: each face fanned into triangles, each ray p + t u tested against
    every triangle by its barycentric coordinates (Moller & Trumbore 1997)."""
    hidden = np.zeros(len(points), dtype=bool)
    for f in faces:
        for b, c in zip(f[1:-1], f[2:], strict=True):
            e1, e2 = b - f[0], c - f[0]
            h = np.cross(u, e2)
            det = e1 @ h
            if abs(det) < 1e-12:
                continue
            s = points - f[0]
            bu = (s @ h) / det
            q = np.cross(s, e1)
            bv = (q @ u) / det
            t = (q @ e2) / det
            hidden |= (bu > 1e-9) & (bv > 1e-9) & (bu + bv < 1 - 1e-9) & (t > 1e-6 * scale)
    return hidden


@pytest.mark.parametrize("seed", [0, 1])
def test_occluded_matches_a_ray_triangle_reference_on_a_bent_strip(seed):
    rng = np.random.default_rng(seed)
    theta = rng.uniform(-2.0, 2.0, 3)
    poses = selaxis.forward_kinematics(EL, (1, 3, 2), theta)
    faces = _scene(EL, poses.bodies, poses.tip, np.array([1, 3, 2]), np.array([1, 3, 2]), True).faces
    pts = np.concatenate(faces)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    probe = rng.uniform(lo - 2.0, hi + 2.0, (5000, 3))  # more than one chunk of the vectorised test
    u = rng.normal(size=3)
    u /= np.linalg.norm(u)
    scale = 1.0 + np.abs(np.stack([np.abs(f).max() for f in faces])).max()
    got = occluded(probe, faces, u)
    want = _moller_trumbore(probe, faces, u, scale)
    assert 100 < got.sum() < len(probe) - 100
    np.testing.assert_array_equal(got, want)
