"""Explorer latency: from a slider drag to the new shape on screen, against the 50 ms goal.

Run: ``.venv/bin/python benchmarks/explore_latency.py [--drags 60] [--chromium /usr/bin/chromium]
[--gravity] [--self-contact]`` (the last two: drags with the page's gravity -z and self-contact).

Two measurements on the same server (uvicorn in a thread, 127.0.0.1):

* **server**: ``POST /api/forward`` with the scene (what one drag asks for), timed from this
  client over HTTP: solve, inverse check, scene geometry, JSON, the round trip;
* **end to end** in headless Chromium (WebGL by SwiftShader, no GPU): the force slider's ``input``
  event is fired with a new value, and the page's own clock runs from that event until the frame
  after the new shape is drawn (``window.selaxis.timings``: request, draw and total). Each drag
  step waits for the previous one to be drawn, so the times do not include queueing.
"""

from __future__ import annotations

import argparse
import json
import shutil
import time
import urllib.request

import numpy as np

from selaxis.explore import BackgroundServer

GOAL_MS = 50.0


def _stats(name: str, ms: np.ndarray) -> None:
    print(
        f"{name:<28} median {np.median(ms):6.1f}  p95 {np.percentile(ms, 95):6.1f}  max {ms.max():6.1f} ms"
        f"   within {GOAL_MS:g} ms: {100 * np.mean(ms <= GOAL_MS):5.1f} %"
    )


def server_times(url: str, n: int, rng: np.random.Generator, physics: dict) -> np.ndarray:
    out = []
    for _ in range(n):
        body = {"axes": [1, 0, 3], "forces": [float(rng.uniform(0, 20)), 0.0], "view": True, **physics}
        req = urllib.request.Request(
            url + "api/forward", data=json.dumps(body).encode(), headers={"Content-Type": "application/json"}
        )
        t0 = time.perf_counter()
        with urllib.request.urlopen(req) as r:
            r.read()
        out.append((time.perf_counter() - t0) * 1e3)
    return np.array(out)


def browser_times(
    url: str, n: int, chromium: str, rng: np.random.Generator, query: str
) -> dict[str, np.ndarray]:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=["--enable-unsafe-swiftshader"])
        page = browser.new_page(viewport={"width": 1280, "height": 760})
        page.goto(url + "?axes=1,0,3&forces=0,0" + query)
        page.wait_for_function("window.selaxis && window.selaxis.idle && window.selaxis.renders > 0")
        page.evaluate("window.selaxis.timings = []")
        for k in range(n):
            value = round(float(rng.uniform(0, 20)), 2)
            page.evaluate(
                "v => { const s = document.getElementById('force-1'); s.value = v;"
                " s.dispatchEvent(new Event('input', {bubbles: true})); }",
                value,
            )
            page.wait_for_function(f"window.selaxis.idle && window.selaxis.timings.length > {k}")
        timings = page.evaluate("window.selaxis.timings")
        browser.close()
    keys = ("total", "request", "server", "draw", "build")
    return {key: np.array([t[key] for t in timings]) for key in keys}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--drags", type=int, default=60, help="drag steps (and server requests) to time")
    ap.add_argument("--chromium", default=shutil.which("chromium") or "/usr/bin/chromium")
    ap.add_argument("--gravity", action="store_true", help="with gravity -z (9.81 m/s^2)")
    ap.add_argument("--self-contact", action="store_true", help="with self-contact")
    args = ap.parse_args()
    physics: dict = {}
    query = ""
    if args.gravity:
        physics["gravity"], query = [0.0, 0.0, -9.81], query + "&gravity=-z"
    if args.self_contact:
        physics["self_contact"], query = True, query + "&contact=1"
    rng = np.random.default_rng(0)
    with BackgroundServer() as url:
        server_times(url, 5, rng, physics)  # warm-up
        _stats("server, HTTP round trip", server_times(url, args.drags, rng, physics))
        t = browser_times(url, args.drags, args.chromium, rng, query)
    _stats("browser: request + reply", t["request"])
    _stats("browser: of which server", t["server"])
    _stats("browser: draw to frame", t["draw"])
    _stats("  of which building + GL", t["build"])
    _stats("end to end (drag -> shape)", t["total"])


if __name__ == "__main__":
    main()
