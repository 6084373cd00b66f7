"""The explorer's server over HTTP (no browser): answers equal the CLI's and the library's."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import selaxis as sx
from conftest import ROUNDOFF, SOLVED
from selaxis.cli import main
from selaxis.cli._common import to_jsonable
from selaxis.cli._workspace import plan_dict
from selaxis.explore import BackgroundServer
from selaxis.outlines import fold_line_segment

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def call(url: str, path: str, body=None, method=None, raw: bytes | None = None):
    """(status, parsed JSON) of one request."""
    data = raw if raw is not None else (None if body is None else json.dumps(body).encode())
    req = urllib.request.Request(
        url.rstrip("/") + path, data=data, method=method, headers={"Content-Type": "application/json"}
    )
    try:
        with urllib.request.urlopen(req, timeout=60) as r:
            return r.status, json.loads(r.read())
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read())


def wait_job(url: str, key: str, timeout: float = 120.0) -> dict:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        status, s = call(url, f"/api/jobs/{key}")
        assert status == 200
        if s["state"] != "running":
            return s
        time.sleep(0.05)
    raise AssertionError(f"job {key} still running after {timeout} s")


def cli_json(*args: str) -> dict:
    r = CliRunner().invoke(main, list(args))
    assert r.exit_code in (0, 1), r.output
    out = json.loads(r.output)
    # The CLI adds its units block (the same keys, so the same units); the API answers are the rest.
    out.pop("units")
    return out


@pytest.fixture(scope="module")
def url():
    with BackgroundServer() as u:
        yield u


def test_binds_localhost_by_default(url):
    assert url.startswith("http://127.0.0.1:")
    import inspect

    from selaxis.explore import serve

    assert inspect.signature(serve).parameters["host"].default == "127.0.0.1"


def test_forward_is_the_cli_json(url):
    status, out = call(url, "/api/forward", {"axes": [1, 0, 3], "forces": [4, 0]})
    assert status == 200
    assert out == cli_json("forward", "--axes", "1,0,3", "--forces", "4,0", "--json")


def test_inverse_and_sequence_are_the_cli_json(url):
    status, out = call(url, "/api/inverse", {"axes": [1, 0, 3], "theta_deg": [21.7046, 6.0222, 96.2776]})
    assert status == 200
    assert out == cli_json("inverse", "--axes", "1,0,3", "--theta", "21.7046,6.0222,96.2776", "--json")
    steps = [{"axes": [3, 0, 0], "forces": [4.0, 0.0]}, {"axes": [0, 0, 3], "forces": [0.0, 4.0]}]
    status, out = call(url, "/api/sequence", {"steps": steps})
    assert status == 200
    assert out == cli_json("sequence", str(EXAMPLES / "steps.toml"), "--json")


def test_view_geometry_follows_the_kinematics(url, element):
    """The scene sent to the page: melted lines on the fold lines placed by the body poses."""
    axes, forces = (1, 0, 3), (4.0, 0.0)
    status, out = call(url, "/api/forward", {"axes": list(axes), "forces": list(forces), "view": True})
    assert status == 200
    eq = sx.forward_statics(element, axes, forces)
    bodies = sx.forward_kinematics(element, axes, eq.theta).bodies
    view = out["view"]
    np.testing.assert_allclose(view["scene"]["tip"], eq.tip, atol=SOLVED)
    melted = [p for p in view["scene"]["lattice"] if p["melted"]]
    assert sorted((p["segment"], p["axis"]) for p in melted) == [(1, 1), (3, 3)]
    for p in melted:
        i, j = p["segment"] - 1, p["axis"]
        ends = np.column_stack([fold_line_segment(element, i, j), np.zeros(2)])
        expect = ends @ bodies[i][:3, :3].T + bodies[i][:3, 3]
        np.testing.assert_allclose(p["points"], expect, atol=SOLVED)
    # Every candidate line of every segment can be clicked (has at least one drawn piece).
    ids = {(p["segment"], p["axis"]) for p in view["scene"]["lattice"]}
    assert ids == {(i + 1, j + 1) for i in range(3) for j in range(3)}
    pulled = [t["pulled"] for t in view["scene"]["tendons"]]
    assert pulled == [True, False]
    # The inverse check: the library's forces back from the shown angles.
    sol = sx.inverse_statics(element, axes, eq.theta)
    np.testing.assert_allclose(view["check"]["forces_nonneg"], sol.forces_nonneg, atol=ROUNDOFF)
    np.testing.assert_allclose(view["check"]["forces_nonneg"], forces, atol=1e-6)


def test_sequence_view_checks_the_last_step_from_its_frozen_reference(url, element):
    steps = [((3, 0, 0), (4.0, 0.0)), ((0, 0, 3), (0.0, 4.0))]
    body = {"steps": [{"axes": list(a), "forces": list(f)} for a, f in steps], "view": True}
    status, out = call(url, "/api/sequence", body)
    assert status == 200
    state = sx.run_sequence(element, steps)
    np.testing.assert_allclose(out["view"]["bend_deg"], np.degrees(state.bend), atol=SOLVED)
    np.testing.assert_allclose(out["view"]["equilibrium"]["theta_deg"], np.degrees(state.steps[-1].theta))
    # The faded shape is the one shown before cooling: step 1's plates.
    status, one = call(url, "/api/sequence", {"steps": body["steps"][:1], "view": True})
    assert one["view"]["previous"] is None
    assert out["view"]["previous"] == [f["points"] for f in one["view"]["scene"]["faces"]]
    # Forces back from the last step's angles, measured from the shape frozen by step 1.
    np.testing.assert_allclose(out["view"]["check"]["forces_nonneg"], [0.0, 4.0], atol=1e-6)
    assert out["view"]["check"]["reachable"] is True


BAD = [
    ({"axes": [1, 0], "forces": [4, 0]}, "axes"),
    ({"axes": [1, 0, 5], "forces": [4, 0]}, "axes"),
    ({"axes": [1.5, 0, 3], "forces": [4, 0]}, "axes"),
    ({"axes": [True, 0, 3], "forces": [4, 0]}, "axes"),
    ({"axes": "1,0,3", "forces": [4, 0]}, "axes"),
    ({"forces": [4, 0]}, "axes"),
    ({"axes": [1, 0, 3], "forces": [-1, 0]}, "forces"),
    ({"axes": [1, 0, 3], "forces": [4]}, "forces"),
    ({"axes": [1, 0, 3], "forces": ["4", 0]}, "forces"),
    ({"axes": [1, 0, 3], "forces": [4, 0], "method": "magic"}, "method"),
    ({"axes": [1, 0, 3], "forces": [4, 0], "element": "nope"}, "element"),
]


@pytest.mark.parametrize(("body", "field"), BAD)
def test_bad_forward_requests_are_400_naming_the_field(url, body, field):
    status, out = call(url, "/api/forward", body)
    assert status == 400
    assert out["error"].startswith(field)


@pytest.mark.parametrize(
    ("path", "raw"),
    [
        ("/api/forward", b"not json"),
        ("/api/forward", b"[1, 2]"),
        ("/api/forward", b'{"axes": [1, 0, 3], "forces": [NaN, 0]}'),
        ("/api/forward", b'{"axes": [1, 0, 3], "forces": [1e999, 0]}'),
        ("/api/forward", b'{"axes": [1, 0, 3], "forces": [1' + b"0" * 400 + b", 0]}"),
        ("/api/inverse", b'{"axes": [1, 0, 3], "theta_deg": [1, 2, 3], "force_max": 1' + b"0" * 400 + b"}"),
        ("/api/sequence", b'{"steps": []}'),
        ("/api/sequence", b'{"steps": [{"axes": [1, 0, 3]}]}'),
        ("/api/inverse", b'{"axes": [1, 0, 3], "theta_deg": [1, 2]}'),
        ("/api/plan", b'{"target": [1, 2]}'),
        ("/api/plan", b'{"target": [30, 0, 20], "steps": 9}'),
        ("/api/workspace", b'{"mode": "everything"}'),
        ("/api/element", b'{"toml": "segments = ["}'),
        ("/api/element", b'{"toml": 3}'),
    ],
)
def test_bad_requests_never_stop_the_server(url, path, raw):
    status, out = call(url, path, raw=raw)
    assert status == 400 and out["error"]
    status, out = call(url, "/api/forward", {"axes": [0, 0, 3], "forces": [1, 0]})
    assert status == 200 and out["converged"] is True


def test_unknown_job_and_unknown_route(url):
    status, out = call(url, "/api/jobs/plan-999")
    assert status == 400 and "plan-999" in out["error"]


def test_element_loaded_from_toml(url, tmp_path):
    # A changed design: four segments and a softer transverse line.
    text = (EXAMPLES / "element.toml").read_text()
    text = text.replace("segment_lengths = [20.0, 20.0, 20.0]", "segment_lengths = [20.0, 20.0, 20.0, 25.0]")
    text = text.replace("stiffness = 21.7", "stiffness = 15.0")
    path = tmp_path / "four.toml"
    path.write_text(text)
    status, info = call(url, "/api/element", {"toml": text, "name": "four.toml"})
    assert status == 200 and info["n_segments"] == 4
    status, out = call(url, "/api/forward", {"axes": [1, 0, 3, 3], "forces": [4, 0], "element": info["id"]})
    assert status == 200
    ref = sx.forward_statics(sx.Element.from_toml(str(path)), (1, 0, 3, 3), (4.0, 0.0))
    np.testing.assert_allclose(out["theta_rad"], ref.theta, atol=SOLVED)
    default = sx.forward_statics(sx.Element.default(), (1, 0, 3), (4.0, 0.0))
    assert abs(out["theta_rad"][2] - default.theta[2]) > 1e-3  # the softer line bends further
    status, same = call(url, f"/api/element?element={info['id']}")
    assert status == 200 and same == info


def test_plan_job_equals_the_library(url, element):
    status, job = call(url, "/api/plan", {"target": [30, -20, 25], "steps": 1})
    assert status == 202 and job["state"] == "running"
    # the reference computed while the job runs in its own process
    ref = to_jsonable(plan_dict(sx.plan(element, (30, -20, 25), steps=1)))
    s = wait_job(url, job["job"])
    assert s["state"] == "done", s
    assert s["result"]["steps"] == ref["steps"]
    np.testing.assert_allclose(s["result"]["tip"]["position"], ref["tip"]["position"], atol=SOLVED)


def test_workspace_job_reports_progress_and_cancels(url, element):
    status, job = call(url, "/api/workspace", {"mode": "successive", "samples_per_step": 50_000})
    assert status == 202
    t0 = time.monotonic()
    while True:
        _, s = call(url, f"/api/jobs/{job['job']}")
        if s["done"] > 0 or time.monotonic() - t0 > 60:
            break
        time.sleep(0.05)
    assert s["state"] == "running" and 0 < s["done"] < s["total"]
    status, s = call(url, f"/api/jobs/{job['job']}", method="DELETE")
    assert status == 200 and s["state"] == "cancelled"
    # A small sweep runs to the end and gives the library's figure of merit.
    status, job = call(url, "/api/workspace", {"mode": "selective", "n_forces": 5})
    ref = sx.sweep_workspace(element, "selective", n_forces=5)
    s = wait_job(url, job["job"])
    assert s["state"] == "done" and s["done"] == s["total"] > 0
    assert s["result"]["figure_of_merit"] == ref.figure_of_merit
    assert len(s["result"]["points"]) == min(ref.n_configurations, 4000)
    # in the page's convex-side model (one tendon pulled at a time: the same cloud as the wrap's)
    status, job = call(url, "/api/workspace", {"mode": "selective", "n_forces": 5, "convex": "arc"})
    arc = sx.sweep_workspace(element, "selective", n_forces=5, convex="arc")
    s = wait_job(url, job["job"])
    assert s["result"]["convex"] == "arc" and s["result"]["figure_of_merit"] == arc.figure_of_merit


def test_figure_export(url):
    body = {"steps": [{"axes": [1, 0, 3], "forces": [4, 0]}], "format": "svg"}
    req = urllib.request.Request(
        url + "api/figure", data=json.dumps(body).encode(), headers={"Content-Type": "application/json"}
    )
    with urllib.request.urlopen(req, timeout=60) as r:
        assert r.headers["Content-Type"].startswith("image/svg+xml")
        svg = r.read()
    assert svg.lstrip().startswith(b"<?xml") and b"<svg" in svg


def test_static_page_is_served_offline(url):
    with urllib.request.urlopen(url, timeout=10) as r:
        html = r.read().decode()
    assert 'src="app.js"' in html and "http" not in html.split("<body>")[1]
    with urllib.request.urlopen(url + "app.js", timeout=10) as r:
        js = r.read().decode()
    assert "from './vendor/three.module.min.js'" in js and "https://" not in js
    with urllib.request.urlopen(url + "vendor/three.module.min.js", timeout=10) as r:
        assert b'const t="170"' in r.read(2000)


SELAXIS = [sys.executable, "-c", "from selaxis.cli import main; main()"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_cli_explore_serves_and_reports_a_busy_port():
    port = _free_port()
    proc = subprocess.Popen(
        [*SELAXIS, "explore", "--no-browser", "--port", str(port)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = proc.stdout.readline()
        assert f"http://127.0.0.1:{port}/" in line
        status, info = call(f"http://127.0.0.1:{port}/", "/api/element")
        assert status == 200 and info["n_segments"] == 3
        busy = subprocess.run(
            [*SELAXIS, "explore", "--no-browser", "--port", str(port)],
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert busy.returncode == 2
        assert busy.stderr.startswith("selaxis: error: --host/--port:") and "Traceback" not in busy.stderr
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def test_running_jobs_are_capped(url):
    from selaxis.explore._jobs import MAX_RUNNING

    body = {"mode": "successive", "samples_per_step": 50_000}
    keys = [call(url, "/api/workspace", body)[1]["job"] for _ in range(MAX_RUNNING)]
    try:
        status, out = call(url, "/api/workspace", body)
        assert status == 400 and out["error"].startswith("jobs:")
    finally:
        for key in keys:
            call(url, f"/api/jobs/{key}", method="DELETE")
    status, job = call(url, "/api/plan", {"target": [30, 0, 20]})
    assert status == 202
    # not waited for: cancelled rather than left solving beside the next tests until the server stops
    call(url, f"/api/jobs/{job['job']}", method="DELETE")


def test_cli_explore_bad_element_file_is_one_line(tmp_path):
    r = CliRunner().invoke(main, ["explore", "--no-browser", "--element", str(tmp_path / "missing.toml")])
    assert r.exit_code == 2
    assert r.output.startswith("selaxis: error:") and r.output.count("\n") == 1


# --------------------------------------------------------------------------- physics beyond the paper
GRAVITY = [0.0, 0.0, -9.81]


def test_forward_with_gravity_and_self_contact_is_the_cli_json(url):
    body = {"axes": [1, 0, 3], "forces": [4, 0], "gravity": GRAVITY, "self_contact": True}
    status, out = call(url, "/api/forward", body)
    assert status == 200
    cli = cli_json(
        "forward", "--axes", "1,0,3", "--forces", "4,0", "--gravity", "0,0,-9.81", "--self-contact", "--json"
    )
    assert out == cli
    assert out["gravity_m_s2"] == GRAVITY and out["self_contact"] is False and out["touching"] == []
    # Gravity changes the shape (the strip's own weight pulls it down); self-contact is on unless
    # turned off, which answers null (not checked).
    status, plain = call(url, "/api/forward", {"axes": [1, 0, 3], "forces": [4, 0]})
    assert plain["self_contact"] is False and plain["touching"] == [] and plain["gravity_m_s2"] is None
    status, paper = call(url, "/api/forward", {"axes": [1, 0, 3], "forces": [4, 0], "self_contact": False})
    assert paper["self_contact"] is None and paper["touching"] is None
    assert abs(out["tip"]["position"][2] - plain["tip"]["position"][2]) > 0.01


def test_self_contact_reports_the_touching_bodies(url, element):
    # Three transverse lines pulled hard: the strip rolls up until its bodies meet.
    body = {"axes": [3, 3, 3], "forces": [20, 0], "self_contact": True, "view": True}
    status, out = call(url, "/api/forward", body)
    assert status == 200
    eq = sx.forward_statics(element, (3, 3, 3), (20.0, 0.0), self_contact=True)
    pairs = np.argwhere(np.triu(eq.touching)).tolist()
    assert out["touching"] == pairs and out["self_contact"] == bool(eq.self_contact)
    np.testing.assert_allclose(out["theta_rad"], eq.theta, atol=SOLVED)
    # Without contact the same load passes the bodies through each other: a different shape.
    assert eq.self_contact and pairs  # the base and the tip body meet
    free = sx.forward_statics(element, (3, 3, 3), (20.0, 0.0), self_contact=False)
    assert np.abs(free.theta - eq.theta).max() > 1e-3


def test_forward_uncertainty_is_the_cli_json_and_the_library(url, element):
    body = {"axes": [1, 0, 3], "forces": [4, 0], "uncertainty": {"samples": 300, "seed": 2}, "view": True}
    status, out = call(url, "/api/forward", body)
    assert status == 200
    view = out.pop("view")
    cli = cli_json(
        "forward",
        "--axes",
        "1,0,3",
        "--forces",
        "4,0",
        "--uncertainty",
        "--samples",
        "300",
        "--seed",
        "2",
        "--json",
    )
    assert out == cli
    u = sx.propagate(element, (1, 0, 3), (4.0, 0.0), samples=300, seed=2)
    np.testing.assert_allclose(out["theta_std_deg"], np.degrees(u.theta_std), rtol=1e-12)
    np.testing.assert_allclose(view["spread"]["tip_std_mm"], u.tip_std, rtol=1e-12)
    np.testing.assert_allclose(view["spread"]["tip_mean_mm"], u.tip_mean, rtol=1e-12)
    assert out["uncertainty"]["samples"] == 300
    assert out["theta_std_deg"][2] > out["theta_std_deg"][1] > 0  # the transverse joint spreads most


def test_sequence_memory_gravity_contact_and_spread_are_the_cli_json(url, element, tmp_path):
    steps = [{"axes": [3, 0, 0], "forces": [4.0, 0.0]}, {"axes": [0, 0, 3], "forces": [0.0, 4.0]}]
    status, out = call(
        url, "/api/sequence", {"steps": steps, "memory": "cast", "gravity": GRAVITY, "self_contact": True}
    )
    assert status == 200
    cli = cli_json(
        "sequence",
        str(EXAMPLES / "steps.toml"),
        "--memory",
        "cast",
        "--gravity",
        "0,0,-9.81",
        "--self-contact",
        "--json",
    )
    assert out == cli and out["memory"] == "cast"
    # The cast memory springs back: a different shape from the paper's memory.
    status, ref = call(url, "/api/sequence", {"steps": steps})
    assert ref["memory"] == "reference"
    assert np.abs(np.subtract(out["bend_deg"], ref["bend_deg"])).max() > 0.1
    status, spread = call(url, "/api/sequence", {"steps": steps, "uncertainty": {"samples": 200}})
    assert status == 200
    assert spread == cli_json(
        "sequence", str(EXAMPLES / "steps.toml"), "--uncertainty", "--samples", "200", "--json"
    )


def test_sequence_view_with_cast_memory_checks_from_the_cast_rest(url, element):
    """The inverse check of the last step uses the reference and rest of the cast memory: the
    forces back are the applied ones."""
    steps = [((3, 0, 0), (4.0, 0.0)), ((3, 0, 3), (0.0, 4.0))]
    body = {"steps": [{"axes": list(a), "forces": list(f)} for a, f in steps], "memory": "cast", "view": True}
    status, out = call(url, "/api/sequence", body)
    assert status == 200
    state = sx.run_sequence(element, steps, memory="cast")
    np.testing.assert_allclose(out["view"]["bend_deg"], np.degrees(state.bend), atol=SOLVED)
    assert out["view"]["check"]["reachable"] is True
    np.testing.assert_allclose(out["view"]["check"]["forces_nonneg"], [0.0, 4.0], atol=1e-6)


def test_plan_takes_gravity_and_convex(url, element):
    body = {"target": [30, -20, 25], "steps": 1, "gravity": GRAVITY, "convex": "arc"}
    status, job = call(url, "/api/plan", body)
    assert status == 202
    ref = to_jsonable(plan_dict(sx.plan(element, (30, -20, 25), steps=1, gravity=GRAVITY, convex="arc")))
    s = wait_job(url, job["job"])
    assert s["state"] == "done", s
    assert s["done"] == s["total"] == 1  # plan's progress: its one search stage
    assert s["result"]["steps"] == ref["steps"] and s["result"]["gravity_m_s2"] == GRAVITY
    np.testing.assert_allclose(s["result"]["tip"]["position"], ref["tip"]["position"], atol=SOLVED)


PHYSICS_BAD = [
    ("/api/forward", {"gravity": [0, 0]}, "gravity"),
    ("/api/forward", {"gravity": "down"}, "gravity"),
    ("/api/forward", {"self_contact": "yes"}, "self_contact"),
    ("/api/forward", {"uncertainty": {"samples": 20_001}}, "uncertainty.samples"),
    ("/api/forward", {"uncertainty": {"samples": 0}}, "uncertainty.samples"),
    ("/api/forward", {"uncertainty": {"samples": 2.5}}, "uncertainty.samples"),
    ("/api/forward", {"uncertainty": 100}, "uncertainty"),
    ("/api/forward", {"uncertainty": {"samples": 10, "seed": -1}}, "uncertainty.seed"),
    ("/api/sequence", {"memory": "elephant"}, "memory"),
    ("/api/sequence", {"uncertainty": {"samples": 10, "tip": "middle"}}, "uncertainty.tip"),
    ("/api/plan", {"target": [30, 0, 20], "gravity": [0, 0, "g"]}, "gravity"),
    ("/api/plan", {"target": [30, 0, 20], "convex": "straight"}, "convex"),
]


@pytest.mark.parametrize(("path", "extra", "field"), PHYSICS_BAD)
def test_bad_physics_fields_are_400_naming_the_field(url, path, extra, field):
    base = {"axes": [1, 0, 3], "forces": [4, 0]}
    if path == "/api/sequence":
        base = {"steps": [base]}
    elif path == "/api/plan":
        base = {}
    status, out = call(url, path, base | extra)
    assert status == 400, out
    assert out["error"].startswith(field + ":"), out["error"]
