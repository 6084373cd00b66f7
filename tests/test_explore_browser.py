"""The explorer in a real browser: headless Chromium driven by Playwright.

Every number the page shows is compared with the library computed here; the screenshots are
checked for the strip's colours where the physics puts them. Skipped (with the reason) only when
no Chromium is installed: ``make test`` installs Debian's ``chromium`` when run as root.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import selaxis as sx
from conftest import SOLVED
from selaxis.explore import BackgroundServer
from selaxis.io import read_sequence

#: One pytest-xdist worker drives the browser: Chromium starts once.
pytestmark = pytest.mark.xdist_group("browser")

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
#: Where to save the README's screenshot (set SELAXIS_SCREENSHOT=docs/images/explorer.png).
SCREENSHOT = os.environ.get("SELAXIS_SCREENSHOT")
VIEWPORT = {"width": 1280, "height": 760}
#: Face and line colours of the figures (selaxis._scene, selaxis.plotting), RGB.
UPPER, LOWER, MELTED = (158, 202, 225), (253, 174, 107), (214, 39, 40)


def _chromium() -> str | None:
    for path in (os.environ.get("SELAXIS_CHROMIUM"), shutil.which("chromium"), "/usr/bin/chromium"):
        if path and os.path.exists(path):
            return path
    return None


@pytest.fixture(scope="module")
def browser():
    path = _chromium()
    if path is None:
        pytest.skip(
            "no Chromium found (tried $SELAXIS_CHROMIUM, chromium on PATH, /usr/bin/chromium): "
            "install Debian's chromium (make test does so when run as root)"
        )
    from playwright.sync_api import sync_playwright  # here, not at collection on every worker

    with sync_playwright() as p:
        # SwiftShader gives WebGL without a GPU (headless machines, CI).
        b = p.chromium.launch(executable_path=path, args=["--enable-unsafe-swiftshader"])
        yield b
        b.close()


@pytest.fixture(scope="module")
def url():
    with BackgroundServer() as u:
        yield u


@pytest.fixture(scope="module")
def _tab(browser):
    """One browser context and tab for the module (a context per test cost ~0.25 s each, and each
    fetched and parsed the page's scripts afresh), with the page errors it has seen."""
    context = browser.new_context(viewport=VIEWPORT, accept_downloads=True)
    pg = context.new_page()
    errors: list[str] = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    yield pg, errors
    context.close()


@pytest.fixture
def page(_tab):
    """The module's tab, and no page error during the test. Every test starts by opening its own
    address, a new document, so nothing of the last one's page is left: no state, no handlers
    (a detour through about:blank first cost a navigation, ~0.1 s of Chromium's CPU, per test)."""
    pg, errors = _tab
    errors.clear()
    yield pg
    assert not errors, errors


def settle(page, renders_before: int = 0) -> None:
    """Wait until every change made so far is drawn."""
    page.wait_for_function(
        f"window.selaxis && window.selaxis.idle && window.selaxis.renders > {renders_before}", timeout=30_000
    )


def renders(page) -> int:
    return page.evaluate("window.selaxis.renders")


def open_page(page, url: str, query: str = "") -> None:
    page.goto(url + query)
    settle(page)


def shown(page, element_id: str, key: str = "deg") -> np.ndarray:
    return np.array(json.loads(page.get_attribute(f"#{element_id}", f"data-{key}")))


def click_line(page, segment: int, axis: int, s: float = 0.25) -> None:
    """Click a point a fraction s along lattice line (segment, axis) where the page draws it."""
    pos = page.evaluate(f"window.selaxis.screenOf({segment}, {axis}, {s})")
    assert pos is not None, f"lattice line {axis} of segment {segment} is not drawn"
    n = renders(page)
    page.mouse.click(pos["x"], pos["y"])
    settle(page, n)


def state(page) -> dict:
    return page.evaluate("window.selaxis.state")


def colour_fraction(img: np.ndarray, rgb: tuple[int, int, int], tol: float = 30.0) -> float:
    """Share of pixels within ``tol`` of ``rgb`` (Euclidean in RGB; squared on both sides, which for
    these whole-number distances picks the same pixels as the norm, without its square roots)."""
    d = img - np.array(rgb)
    return float((np.einsum("...k,...k->...", d, d) < tol * tol).mean())


def drawn_fraction(img: np.ndarray) -> float:
    """Share of the view's pixels that are not background white."""
    return float((img < 245).any(axis=-1).mean())


def view_pixels(page, path: Path) -> np.ndarray:
    page.locator("#view").screenshot(path=str(path))
    with Image.open(path) as im:
        return np.asarray(im.convert("RGB"), dtype=float)


# --------------------------------------------------------------------------------------------- tests
def test_shared_url_shows_the_library_equilibrium(page, url, element):
    open_page(page, url, "?axes=1,0,3&forces=4,0")
    eq = sx.forward_statics(element, (1, 0, 3), (4.0, 0.0))
    np.testing.assert_allclose(shown(page, "theta"), eq.theta_deg, atol=SOLVED)
    assert page.inner_text("#theta") == ", ".join(f"{v:.3f}" for v in eq.theta_deg)
    np.testing.assert_allclose(shown(page, "tip", "mm"), eq.tip_position, atol=SOLVED)
    assert page.input_value("#force-1") == "4" and page.input_value("#axis-3") == "3"
    assert "stable" in page.inner_text("#stability")
    # The paper's inverse check: the forces back from the shown angles.
    assert page.inner_text("#check").startswith("forces back 4.000, 0.000 N")


def test_click_a_lattice_line_melts_it_and_again_makes_it_solid(page, url, element):
    open_page(page, url, "?axes=0,0,0&forces=4,0")
    click_line(page, 1, 3)
    assert state(page)["axes"] == [3, 0, 0]
    eq = sx.forward_statics(element, (3, 0, 0), (4.0, 0.0))
    np.testing.assert_allclose(shown(page, "theta"), eq.theta_deg, atol=SOLVED)
    assert "axes=3,0,0" in page.url
    # Another line of the same segment replaces it (one per segment) ...
    click_line(page, 1, 1)
    assert state(page)["axes"] == [1, 0, 0]
    # ... and clicking the melted line again leaves the segment solid.
    click_line(page, 1, 1)
    assert state(page)["axes"] == [0, 0, 0]
    np.testing.assert_allclose(
        shown(page, "theta"), sx.forward_statics(element, (0, 0, 0), (4.0, 0.0)).theta_deg, atol=SOLVED
    )


def test_dragging_a_slider_updates_the_shape_while_dragging(page, url, element):
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    open_page(page, url, "?axes=1,0,3&forces=0,0")
    box = page.locator("#force-1").bounding_box()
    y = box["y"] + box["height"] / 2
    start = renders(page)
    page.mouse.move(box["x"] + 3, y)
    page.mouse.down()
    for k in range(1, 16):  # up to 1.5 s of dragging to 40 % of the range
        n = renders(page)
        page.mouse.move(box["x"] + 3 + k * 0.4 / 15 * box["width"], y)
        # on to the next move once this one's shape is drawn, after 100 ms at the latest
        with contextlib.suppress(PlaywrightTimeout):
            page.wait_for_function(f"window.selaxis.renders > {n}", timeout=100)
    during = renders(page) - start
    page.mouse.up()
    settle(page, start)
    assert during >= 3, f"only {during} shapes drawn while dragging"
    f = float(page.input_value("#force-1"))
    assert 5.0 < f < 20.0
    assert float(page.input_value("#force-1-value")) == f
    eq = sx.forward_statics(element, (1, 0, 3), (f, 0.0))
    np.testing.assert_allclose(shown(page, "theta"), eq.theta_deg, atol=SOLVED)


def test_cool_melt_a_second_step_and_export_the_sequence(page, url, element, tmp_path):
    open_page(page, url, "?axes=3,0,0&forces=4,0")
    n = renders(page)
    page.click("#cool")
    settle(page, n)
    assert state(page)["steps"] == [{"axes": [3, 0, 0], "forces": [4, 0]}]
    click_line(page, 3, 3)
    n = renders(page)
    page.fill("#force-2-value", "4")
    settle(page, n)
    steps = [((3, 0, 0), (4.0, 0.0)), ((0, 0, 3), (0.0, 4.0))]
    ref = sx.run_sequence(element, steps)
    np.testing.assert_allclose(shown(page, "bend"), np.degrees(ref.bend), atol=SOLVED)
    np.testing.assert_allclose(shown(page, "theta"), np.degrees(ref.steps[-1].theta), atol=SOLVED)
    # The page draws the step under its load, and its tip readout is that shape's tip.
    np.testing.assert_allclose(shown(page, "tip", "mm"), ref.steps[-1].poses.tip[:3, 3], atol=SOLVED)
    with page.expect_download() as download:
        page.click("#export-toml")
    path = tmp_path / "exported.toml"
    download.value.save_as(path)
    seq = read_sequence(path)
    el, read = seq.element, seq.steps
    assert el == element and seq.convex == "wrap"  # no convex key: the library default
    assert [(a.tolist(), f.tolist()) for a, f in read] == [([3, 0, 0], [4.0, 0.0]), ([0, 0, 3], [0.0, 4.0])]
    np.testing.assert_allclose(sx.run_sequence(el, read).bend, ref.bend, atol=SOLVED)
    # The address holds both steps: opened anew it shows the same shape.
    shared = page.url
    assert "steps=3,0,0:4,0" in shared
    page.goto(shared)
    settle(page)
    np.testing.assert_allclose(shown(page, "bend"), np.degrees(ref.bend), atol=SOLVED)
    # Undo takes the frozen step back for editing.
    n = renders(page)
    page.click("#undo")
    settle(page, n)
    assert state(page)["steps"] == [] and state(page)["axes"] == [3, 0, 0]
    np.testing.assert_allclose(shown(page, "theta"), np.degrees(ref.steps[0].theta), atol=SOLVED)


def test_screenshots_draw_the_strip(page, url, tmp_path):
    """Flat strip seen from above: its upper face, nothing melted. Fig. 5a: segment 3 folds up
    past 90 deg, so its lower face turns to the camera; the two melted lines are red."""
    open_page(page, url, "?axes=0,0,0&forces=0,0")
    flat = view_pixels(page, tmp_path / "flat.png")
    open_page(page, url, "?axes=1,0,3&forces=4,0")
    bent = view_pixels(page, tmp_path / "bent.png")
    if SCREENSHOT:
        page.screenshot(path=SCREENSHOT)
    assert colour_fraction(flat, UPPER) > 0.05
    assert colour_fraction(flat, LOWER) < 0.001
    assert colour_fraction(flat, MELTED) < 0.0005
    assert colour_fraction(bent, UPPER) > 0.02
    assert colour_fraction(bent, LOWER) > 0.01
    assert colour_fraction(bent, MELTED) > 0.001
    # Background white around the strip: the camera frames it rather than filling the view.
    white = (flat > 245).all(axis=-1)
    assert 0.3 < white.mean() < 0.97


def test_a_bad_address_is_reported_and_the_page_still_works(page, url, element):
    open_page(page, url, "?axes=9,9,9&forces=4,0")
    assert page.get_attribute("#status", "class") == "error"
    assert "axes" in page.inner_text("#status")
    assert state(page)["axes"] == [0, 0, 0]
    np.testing.assert_allclose(
        shown(page, "theta"), sx.forward_statics(element, (0, 0, 0), (0.0, 0.0)).theta_deg, atol=SOLVED
    )


def test_plan_from_a_typed_target(page, url, element):
    target = sx.forward_statics(element, (3, 0, 3), (6.0, 0.0)).tip_position
    open_page(page, url)
    page.fill("#target", ",".join(f"{v:.3f}" for v in target))
    page.select_option("#plan-steps", "1")
    page.click("#plan")
    page.wait_for_function(
        "!document.getElementById('plan-apply').disabled"
        " || document.getElementById('status').className === 'error'",
        timeout=120_000,
    )
    assert page.get_attribute("#status", "class") != "error", page.inner_text("#status")
    # The job's state was asked for soon at first (25 ms, then twice as long each time), then
    # four times a second.
    waits = page.evaluate("window.selaxis.pollWaits")
    assert waits and waits == [min(25 * 2**k, 250) for k in range(len(waits))]
    n = renders(page)
    page.click("#plan-apply")
    settle(page, n)
    assert np.linalg.norm(shown(page, "tip", "mm") - target) < 0.5
    assert "reachable" in page.inner_text("#plan-result")


def test_element_loaded_from_a_toml_file(page, url, tmp_path):
    text = (EXAMPLES / "element.toml").read_text()
    path = tmp_path / "four.toml"
    path.write_text(
        text.replace("segment_lengths = [20.0, 20.0, 20.0]", "segment_lengths = [20.0, 20.0, 20.0, 20.0]")
    )
    open_page(page, url)
    n = renders(page)
    page.set_input_files("#element-file", str(path))
    settle(page, n)
    assert page.locator("#segments select").count() == 4
    assert len(shown(page, "theta")) == 4
    assert "element=" in page.url


def test_joint_limits_are_reported(page, url, element):
    # the paper's model (contact=0): every joint at its fold
    open_page(page, url, "?axes=3,3,3&forces=20,0&contact=0")
    eq = sx.forward_statics(element, (3, 3, 3), (20.0, 0.0), self_contact=False)
    assert eq.at_limit.all()
    text = page.inner_text("#limits")
    assert text.count("at limit") == 3
    assert f"({np.degrees(eq.upper[0]):.1f}°)" in text
    assert "limit carries part of the load" in page.inner_text("#check")


def test_figure_and_view_exports(page, url, tmp_path):
    open_page(page, url, "?axes=1,0,3&forces=4,0")
    with page.expect_download() as download:
        page.click("#export-svg")
    svg = tmp_path / "figure.svg"
    download.value.save_as(svg)
    assert svg.read_bytes().lstrip().startswith(b"<?xml") and b"<svg" in svg.read_bytes()
    with page.expect_download() as download:
        page.click("#export-view")
    png = tmp_path / "view.png"
    download.value.save_as(png)
    box = page.locator("#view").bounding_box()
    with Image.open(png) as im:
        assert im.size == (round(box["width"]), round(box["height"]))
        pixels = np.asarray(im.convert("RGB"), dtype=float)
    assert colour_fraction(pixels, UPPER) > 0.02 and colour_fraction(pixels, MELTED) > 0.001


def test_workspace_cloud_point_becomes_the_target(page, url, element):
    open_page(page, url)
    page.click("#workspace")
    tips = sx.sweep_workspace(element, "selective").tip_position  # while the page's job runs
    page.wait_for_function(
        "document.getElementById('workspace-progress').textContent.includes('tips')", timeout=120_000
    )
    assert f"{len(tips)} tips" in page.inner_text("#workspace-progress")
    # The cloud point farthest in the view from the strip's lattice lines, so the click hits it.
    lines = page.evaluate(
        "[1, 2, 3].flatMap(s => [1, 2, 3].map(a => window.selaxis.screenOf(s, a, 0.5)))"
        ".concat([1, 2, 3].flatMap(s => [1, 2, 3].map(a => window.selaxis.screenOf(s, a, 0.1))))"
    )
    lines = np.array([[q["x"], q["y"]] for q in lines if q])
    screen = np.array(
        [[q["x"], q["y"]] for q in page.evaluate("ps => ps.map(window.selaxis.project)", tips.tolist())]
    )
    box = page.locator("#view").bounding_box()
    inside = (
        (screen[:, 0] > box["x"] + 20)
        & (screen[:, 0] < box["x"] + box["width"] - 20)
        & (screen[:, 1] > box["y"] + 20)
        & (screen[:, 1] < box["y"] + box["height"] - 20)
    )
    far = np.linalg.norm(screen[:, None, :] - lines[None, :, :], axis=-1).min(axis=1)
    k = int(np.argmax(np.where(inside, far, -1.0)))
    page.mouse.click(*screen[k])
    target = np.array([float(v) for v in page.input_value("#target").split(",")])
    # The picked point is a tip of the cloud near the clicked one (within the pick radius, 1 mm).
    assert np.linalg.norm(tips - target, axis=1).min() < 0.01
    assert np.linalg.norm(target - tips[k]) < 3.0


def test_orbit_and_zoom_move_the_camera_not_the_state(page, url, tmp_path):
    open_page(page, url, "?axes=1,0,3&forces=4,0")
    before = view_pixels(page, tmp_path / "before.png")
    box = page.locator("#view").bounding_box()
    cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(cx, cy)
    page.mouse.wheel(0, -400)  # zoom in
    page.wait_for_timeout(100)
    zoomed = view_pixels(page, tmp_path / "zoomed.png")
    assert drawn_fraction(zoomed) > 1.5 * drawn_fraction(before)
    page.mouse.move(cx, cy)
    page.mouse.down()
    page.mouse.move(cx + 150, cy + 40, steps=8)
    page.mouse.up()
    page.wait_for_timeout(100)
    turned = view_pixels(page, tmp_path / "turned.png")
    assert np.abs(turned - zoomed).mean() > 1.0
    assert state(page)["axes"] == [1, 0, 3]  # a drag is not a click: nothing melted


# --------------------------------------------------------------------- physics beyond the paper
G = (0.0, 0.0, -9.81)


def test_gravity_and_self_contact_toggles(page, url, element):
    open_page(page, url, "?axes=3,3,3&forces=20,0")
    # self-contact is on by default (as in the library and the CLI); off is the paper's model
    assert page.inner_text("#physics").startswith("gravity off · self-contact on")
    assert page.is_checked("#self-contact") and "contact=" not in page.url
    n = renders(page)
    page.uncheck("#self-contact")
    settle(page, n)
    assert "contact=0" in page.url and "self-contact off" in page.inner_text("#physics")
    assert page.inner_text("#contact") == "not checked (self-contact off)"
    n = renders(page)
    page.select_option("#gravity", "-z")
    settle(page, n)
    assert "gravity=-z" in page.url
    assert page.inner_text("#physics").startswith("gravity on (0, 0, -9.81) m/s²")
    eq = sx.forward_statics(element, (3, 3, 3), (20.0, 0.0), gravity=G, self_contact=False)
    np.testing.assert_allclose(shown(page, "theta"), eq.theta_deg, atol=SOLVED)
    n = renders(page)
    page.check("#self-contact")
    settle(page, n)
    assert "contact=" not in page.url and "self-contact on" in page.inner_text("#physics")
    eq = sx.forward_statics(element, (3, 3, 3), (20.0, 0.0), gravity=G, self_contact=True)
    np.testing.assert_allclose(shown(page, "theta"), eq.theta_deg, atol=SOLVED)
    pairs = np.argwhere(np.triu(eq.touching)).tolist()
    assert eq.self_contact and pairs
    assert shown(page, "contact", "touching").tolist() == pairs
    assert page.inner_text("#contact") == ", ".join(f"bodies {a} and {b} touch" for a, b in pairs)
    assert "weightless, contact-free model" in page.inner_text("#check")
    # The shared address brings both toggles back.
    page.goto(page.url)
    settle(page)
    assert page.input_value("#gravity") == "-z" and page.is_checked("#self-contact")
    np.testing.assert_allclose(shown(page, "theta"), eq.theta_deg, atol=SOLVED)


def test_convex_model_choice_reaches_shape_plan_address_and_export(page, url, element, tmp_path):
    # Co-contraction on a diagonal: the lower tendon runs on the convex side of joint 1 (11.0 deg
    # with the geodesic wrap, 6.6 deg with the paper's arc).
    open_page(page, url, "?axes=1,0,3&forces=4,2")
    assert page.input_value("#convex") == "wrap" and "convex side wrap" in page.inner_text("#physics")
    wrap = sx.forward_statics(element, (1, 0, 3), (4.0, 2.0), convex="wrap")
    arc = sx.forward_statics(element, (1, 0, 3), (4.0, 2.0), convex="arc")
    assert abs(wrap.theta_deg[0] - arc.theta_deg[0]) > 4.0  # the choice shows
    np.testing.assert_allclose(shown(page, "theta"), wrap.theta_deg, atol=SOLVED)
    n = renders(page)
    page.select_option("#convex", "arc")
    settle(page, n)
    assert "convex=arc" in page.url and "convex side arc" in page.inner_text("#physics")
    np.testing.assert_allclose(shown(page, "theta"), arc.theta_deg, atol=SOLVED)
    page.fill("#target", "30,-20,25")
    with page.expect_request("**/api/plan") as request:
        page.click("#plan")
    assert request.value.post_data_json["convex"] == "arc"
    page.wait_for_function("!document.getElementById('plan-cancel').disabled", timeout=30_000)
    page.click("#plan-cancel")
    with page.expect_download() as download:
        page.click("#export-toml")
    path = tmp_path / "arc.toml"
    download.value.save_as(path)
    assert read_sequence(path).convex == "arc"
    # The shared address brings the choice back.
    page.goto(page.url)
    settle(page)
    assert page.input_value("#convex") == "arc"
    np.testing.assert_allclose(shown(page, "theta"), arc.theta_deg, atol=SOLVED)


def test_uncertainty_spread_and_band(page, url, element):
    open_page(page, url, "?axes=1,0,3&forces=4,0&uncertainty=200")
    assert page.is_checked("#uncertainty") and page.input_value("#samples") == "200"
    page.wait_for_function("document.getElementById('spread').dataset.tipStd", timeout=120_000)
    u = sx.propagate(element, (1, 0, 3), (4.0, 0.0), samples=200)
    np.testing.assert_allclose(shown(page, "spread", "theta-std"), np.degrees(u.theta_std), rtol=1e-9)
    np.testing.assert_allclose(shown(page, "spread", "tip-std"), u.tip_std, rtol=1e-9)
    text = page.inner_text("#spread")
    assert (
        text.startswith(f"θ std {np.degrees(u.theta_std[0]):.2f}")
        and "tip std" in text
        and "200 samples" in text
    )
    (band,) = page.evaluate("window.selaxis.band()")
    np.testing.assert_allclose(band["center"], u.tip_mean, atol=1e-9)
    np.testing.assert_allclose(band["radii"], np.maximum(u.tip_std, 0.05), atol=1e-9)
    # Off again: no spread, no band, nothing in the address.
    n = renders(page)
    page.uncheck("#uncertainty")
    settle(page, n)
    assert page.inner_text("#spread") == "off" and page.evaluate("window.selaxis.band()") == []
    assert "uncertainty" not in page.url


def test_memory_and_gravity_reach_the_sequence_and_its_toml(page, url, element, tmp_path):
    from selaxis._config import read_sequence

    open_page(page, url, "?steps=3,0,0:4,0&axes=3,0,3&forces=0,4&gravity=-z")
    steps = [((3, 0, 0), (4.0, 0.0)), ((3, 0, 3), (0.0, 4.0))]
    ref = sx.run_sequence(element, steps, gravity=G)
    np.testing.assert_allclose(shown(page, "bend"), np.degrees(ref.bend), atol=SOLVED)
    assert "memory reference" in page.inner_text("#physics")
    n = renders(page)
    page.select_option("#memory", "cast")
    settle(page, n)
    assert "memory=cast" in page.url and "memory cast" in page.inner_text("#physics")
    cast = sx.run_sequence(element, steps, gravity=G, memory="cast")
    np.testing.assert_allclose(shown(page, "bend"), np.degrees(cast.bend), atol=SOLVED)
    assert np.abs(cast.bend - ref.bend).max() > 1e-3  # the two memories differ here
    np.testing.assert_allclose(shown(page, "theta"), np.degrees(cast.steps[-1].theta), atol=SOLVED)
    with page.expect_download() as download:
        page.click("#export-toml")
    path = tmp_path / "cast.toml"
    download.value.save_as(path)
    seq = read_sequence(path)
    assert seq.memory == "cast" and "--gravity 0,0,-9.81" in path.read_text()
    replay = sx.run_sequence(seq.element, seq.steps, memory=seq.memory, gravity=G)
    np.testing.assert_allclose(replay.bend, cast.bend, atol=SOLVED)


def test_model_range_warnings_are_shown(page, url, element):
    open_page(page, url, "?axes=1,0,3&forces=4,0")
    eq = sx.forward_statics(element, (1, 0, 3), (4.0, 0.0))
    assert not eq.solid_beyond_validity.any()
    assert page.inner_text("#warnings") == "none"
    open_page(page, url, "?axes=0,0,3&forces=10,0")
    eq = sx.forward_statics(element, (0, 0, 3), (10.0, 0.0))
    joints = ", ".join(str(i + 1) for i in np.flatnonzero(eq.solid_beyond_validity))
    assert joints
    assert f"solid joint(s) {joints} bent beyond the solid validity angle" in page.inner_text("#warnings")


def test_bad_physics_in_the_address_and_the_samples_box(page, url, element):
    open_page(page, url, "?axes=1,0,3&forces=4,0&gravity=sideways")
    assert page.get_attribute("#status", "class") == "error"
    assert page.inner_text("#status").startswith("address: gravity:")
    assert page.input_value("#gravity") == "none" and state(page)["axes"] == [0, 0, 0]
    open_page(page, url, "?axes=1,0,3&forces=4,0&uncertainty=20001")
    assert page.inner_text("#status").startswith("address: uncertainty:")
    assert not page.is_checked("#uncertainty")
    # A sample count beyond the server's bound is refused on the page, the last good one kept.
    page.fill("#samples", "20001")
    page.dispatch_event("#samples", "change")
    assert page.inner_text("#status").startswith("samples: give a whole number in 1 .. 20000")
    assert page.input_value("#samples") == "200" and state(page)["physics"]["samples"] == 200


def test_plan_and_figure_requests_carry_the_physics(page, url):
    # self-contact off (the server's default is on: only "off" is sent)
    open_page(page, url, "?axes=1,0,3&forces=4,0&gravity=-y&contact=0&memory=cast")
    page.fill("#target", "30,-20,25")
    with page.expect_request("**/api/plan") as request:
        page.click("#plan")
    body = request.value.post_data_json
    assert body["gravity"] == [0, -9.81, 0] and body["convex"] == "wrap" and body["self_contact"] is False
    page.wait_for_function("!document.getElementById('plan-cancel').disabled", timeout=30_000)
    page.click("#plan-cancel")
    with page.expect_request("**/api/figure") as request, page.expect_download():
        page.click("#export-png")
    body = request.value.post_data_json
    assert body["gravity"] == [0, -9.81, 0] and body["self_contact"] is False and body["memory"] == "cast"
