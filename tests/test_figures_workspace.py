"""The workspace figure: densities and hulls per mode instead of sampled dots, and a legend of counts."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from click.testing import CliRunner  # noqa: E402
from matplotlib.collections import PathCollection  # noqa: E402
from matplotlib.path import Path  # noqa: E402
from PIL import Image  # noqa: E402

import selaxis  # noqa: E402
from selaxis.cli import main  # noqa: E402
from selaxis.plotting import plot_workspace, workspace_figure  # noqa: E402
from selaxis.plotting._workspace import ALPHA_RANGE, PROJECTIONS  # noqa: E402

EL = selaxis.Element.default()


@pytest.fixture(scope="module")
def results():
    return [selaxis.sweep_workspace(EL, m, n_forces=8) for m in ("simultaneous", "selective")]


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def _artist(ax, gid):
    (a,) = [a for a in [*ax.images, *ax.lines, *ax.collections, *ax.patches] if a.get_gid() == gid]
    return a


@pytest.mark.parametrize("projection", ["xz", "xy", "yz"])
def test_density_shades_exactly_the_cells_the_tip_reaches(results, projection):
    ax = plot_workspace(results, projection=projection)
    i, j = PROJECTIONS[projection]
    assert ax.get_xlabel() == f"{'xyz'[i]} (mm)" and ax.get_ylabel() == f"{'xyz'[j]} (mm)"
    # No scatter of sampled tips any more.
    assert not [c for c in ax.collections if isinstance(c, PathCollection)]
    x0, _, y0, _ = _artist(ax, "density-selective").get_extent()
    c = results[0].resolution
    for res in results:
        image = _artist(ax, f"density-{res.mode}")
        alpha = image.get_array()[..., 3]  # rows: vertical axis
        p = res.tip_position[:, [i, j]]
        # Independent count: a dictionary of the cells of every tip, in Python.
        cells: dict[tuple[int, int], int] = {}
        for a, b in np.floor((p - [x0, y0]) / c).astype(int):
            cells[(a, b)] = cells.get((a, b), 0) + 1
        shaded = {(int(a), int(b)) for b, a in np.argwhere(alpha > 0)}
        assert shaded == set(cells)
        top = max(cells, key=cells.get)
        assert alpha[top[1], top[0]] == pytest.approx(ALPHA_RANGE[1])
        once = [k for k, v in cells.items() if v == 1]
        assert all(alpha[b, a] == pytest.approx(ALPHA_RANGE[0]) for a, b in once)
        # The outline is the projection's convex hull: it holds every tip, its corners are tips.
        hull = _artist(ax, f"hull-{res.mode}").get_xydata()
        assert (
            Path(hull).contains_points(p, radius=1e-6).all()
            or Path(hull[::-1]).contains_points(p, radius=1e-6).all()
        )
        assert all(np.min(np.linalg.norm(p - v, axis=1)) < 1e-9 for v in hull)


def test_3d_view_draws_each_modes_convex_hull(results):
    ax = plot_workspace(results)
    assert ax.name == "3d"
    for res in results:
        surf = _artist(ax, f"hull-{res.mode}")
        p = res.tip_position
        centre = p.mean(axis=0)
        tris = np.asarray(surf._faces)  # the 3D triangles as given to matplotlib, (n, 3, 3)
        assert tris.shape[1:] == (3, 3) and len(tris) >= 4
        # Every tip is on the inner side of every facet's plane (a convex hull), within round-off.
        for tri in tris:
            n = np.cross(tri[1] - tri[0], tri[2] - tri[0])
            n = n if n @ (centre - tri[0]) < 0 else -n
            assert np.all((p - tri[0]) @ n <= 1e-6 * np.linalg.norm(n) * 100)


def test_figure_has_count_bars_three_projections_and_a_legend_of_voxels(results):
    fig = workspace_figure(results)
    assert len(fig.axes) == 4
    bars = fig.axes[0]
    for res in results:
        assert _artist(bars, f"count-{res.mode}").get_height() == res.figure_of_merit
    (legend,) = fig.legends
    texts = [t.get_text() for t in legend.get_texts()]
    for res, text in zip(results, texts, strict=True):
        assert text.startswith(res.mode)
        assert f"{res.figure_of_merit:,} voxels of {res.resolution:g} mm" in text
        assert f"{res.n_configurations:,} configurations" in text
    assert legend.get_texts()[0].get_fontsize() >= 8


def test_a_mode_with_no_configurations_keeps_its_legend_line(results):
    import dataclasses

    empty = dataclasses.replace(
        results[0], mode="simultaneous", tip=np.zeros((0, 4, 4)), n_steps=np.zeros(0, int), figure_of_merit=0
    )
    fig = workspace_figure([empty, results[1]])
    assert [t.get_text().split(":")[0] for t in fig.legends[0].get_texts()] == ["simultaneous", "selective"]
    assert not [a for a in fig.axes[1].images if a.get_gid() == "density-simultaneous"]
    plot_workspace([empty, results[1]])  # the 3D hulls skip it too
    with pytest.raises(selaxis.InputError, match="no tip positions"):
        workspace_figure([empty])


def test_bad_arguments(results):
    with pytest.raises(selaxis.InputError, match="projection"):
        plot_workspace(results, projection="xx")
    with pytest.raises(selaxis.InputError, match="2D Axes"):
        plot_workspace(results, projection="xy", ax=plt.figure().add_subplot(projection="3d"))
    with pytest.raises(selaxis.InputError, match="cell"):
        plot_workspace(results, projection="xy", cell=-1.0)


def test_cli_workspace_figure_at_the_requested_dpi(tmp_path):
    widths = {}
    for dpi in (40, 80):
        out = tmp_path / f"ws{dpi}.png"
        res = CliRunner().invoke(
            main,
            ["workspace", "--mode", "selective", "--mode", "simultaneous", "--n-forces", "4"]
            + ["-o", str(out), "--dpi", str(dpi)],
        )
        assert res.exit_code == 0, res.output
        with Image.open(out) as im:
            widths[dpi] = im.size[0]
    assert widths[80] == pytest.approx(2 * widths[40], rel=0.03)
