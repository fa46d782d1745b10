"""The viewer in a real browser: Debian's chromium, headless, driven by playwright.

Checks what a user sees: the page connects, the GUI is there, the slider and the play box
move the vehicles on the server, the render is not blank, no page errors; the static
export plays with no Python behind it; and how fast 1000 vehicles update.
"""

from __future__ import annotations

import functools
import http.server
import io
import threading
import time

import numpy as np
import pytest
from _records import transport_record
from conftest import RUNS, open_page
from PIL import Image

from hippojax.viz import Viewer, export_static, ned_to_world

# The viser client connects in ~1-4 s on a quiet 2-core machine, but took > 30 s at load average 10.
_CONNECT_S = 90.0


def _wait(cond, timeout_s: float, what: str, poll_s: float = 0.05):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        v = cond()
        if v:
            return v
        time.sleep(poll_s)
    raise AssertionError(f"timed out after {timeout_s:.0f} s waiting for {what}")


def _png(data: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"), dtype=np.float64)


def _shot(page) -> np.ndarray:
    """The 3-D view (the first canvas) as RGB. page.screenshot with a clip, because an element
    screenshot waits for two identical animation frames, which a slow software renderer may not give."""
    box = page.locator("canvas").first.bounding_box()
    return _png(page.screenshot(clip=box))


def _not_blank(img: np.ndarray) -> tuple[float, float]:
    """(pixel std, fraction of pixels far from the median colour): a blank canvas has both ~0."""
    med = np.median(img.reshape(-1, 3), axis=0)
    far = np.abs(img - med).sum(-1) > 40
    return float(img.std()), float(far.mean())


@pytest.fixture(scope="module")
def live(browser_context):
    recs = [transport_record(seed=0), transport_record(seed=1)]
    viewer = Viewer(recs)
    page, errors = open_page(browser_context, viewer.url)
    _wait(lambda: viewer.server.get_clients(), _CONNECT_S, "the page's websocket client")
    page.wait_for_selector("text=Time step", timeout=_CONNECT_S * 1e3)
    yield viewer, page, errors
    page.close()
    viewer.close()


def test_page_connects_and_gui_is_there(live):
    viewer, page, _ = live
    assert len(viewer.server.get_clients()) == 1
    text = page.evaluate("() => document.body.innerText")
    for label in ("Time step", "Playing", "Speed (x real time)", "Scenario", "Paths", "vehicle influence",
                  "object influence", "obstacle", "position in n", "attitude (ZYX Euler)"):  # fmt: skip
        assert label in text, f"GUI label {label!r} missing"
    assert page.get_by_label("Vehicle", exact=True).input_value() == "auv0"  # the plots' vehicle picker
    # The eta plots are drawn (uPlot canvases), not just titled.
    assert page.locator(".uplot canvas").count() >= 2
    assert page.locator("canvas").count() >= 3  # the 3-D view plus the plots


def test_slider_in_browser_moves_vehicles_on_server(live):
    viewer, page, _ = live
    viewer.set_time(0)
    rec = viewer.record
    p0, q0 = viewer.vehicle_poses()
    np.testing.assert_allclose(p0, rec.eta[0, :, :3], atol=1e-5)
    slider = page.get_by_role("slider").first
    slider.focus()
    slider.press("End")  # drag to the last step, as a user's keyboard does
    _wait(lambda: viewer.time_index == rec.n_steps - 1, 10, "the slider's End key to reach the server")
    p1, q1 = viewer.vehicle_poses()
    np.testing.assert_allclose(p1, rec.eta[-1, :, :3], atol=1e-5)
    assert np.abs(p1 - p0).max() > 0.5  # they really moved (the object drifts 4 m north)
    assert np.abs(q1 - q0).max() > 0.05
    for _ in range(3):
        slider.press("ArrowLeft")
    _wait(lambda: viewer.time_index == rec.n_steps - 4, 10, "three ArrowLeft steps")
    np.testing.assert_allclose(viewer.vehicle_poses()[0], rec.eta[-4, :, :3], atol=1e-5)


def test_play_in_browser_advances_time(live):
    viewer, page, _ = live
    viewer.set_time(0)
    page.get_by_label("Playing").click()
    _wait(lambda: viewer.playing, 10, "the Playing box to reach the server")
    i = _wait(lambda: viewer.time_index if viewer.time_index >= 5 else 0, 10, "playback to advance 5 steps")
    assert i >= 5
    page.get_by_label("Playing").click()
    _wait(lambda: not viewer.playing, 10, "pause")
    stopped = viewer.time_index
    time.sleep(0.4)
    assert viewer.time_index == stopped  # paused means paused


def test_scenario_picker_in_browser(live):
    viewer, page, _ = live
    assert viewer.scenario == 0
    page.get_by_label("Scenario", exact=True).click()
    page.get_by_role("option", name="1: transport seed 1").click()
    _wait(lambda: viewer.scenario == 1, 10, "the scenario picker to reach the server")
    viewer.set_time(10)
    np.testing.assert_allclose(viewer.vehicle_poses()[0], viewer.records[1].eta[10, :, :3], atol=1e-5)
    viewer.set_scenario(0)


def test_render_is_not_blank_and_follows_time(live):
    viewer, page, _ = live
    viewer.set_time(0)
    page.wait_for_timeout(1500)
    a = _shot(page)
    std, frac = _not_blank(a)
    assert std > 10 and frac > 0.005, f"3-D view looks blank (std {std:.1f}, {frac:.2%} non-background)"
    viewer.set_time(viewer.record.n_steps - 1)
    page.wait_for_timeout(1500)
    b = _shot(page)
    changed = (np.abs(a - b).sum(-1) > 30).mean()
    assert changed > 0.001, f"moving in time changed only {changed:.3%} of the 3-D view's pixels"
    RUNS.mkdir(exist_ok=True)
    viewer.set_time(60)
    page.wait_for_timeout(1500)
    page.screenshot(path=str(RUNS / "viewer_test_transport.png"))  # runs/viewer.png: the §7.3 demo


def test_no_page_errors(live):
    _, _, errors = live
    assert errors == [], errors


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args) -> None:
        pass


def _serve_dir(path):
    handler = functools.partial(_QuietHandler, directory=str(path))
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    return httpd


def test_static_export_plays_in_chromium(browser_context, tmp_path):
    out = export_static([transport_record(seed=0), transport_record(seed=1)], tmp_path / "site", speed=4.0)
    httpd = _serve_dir(out)
    try:
        base = f"http://127.0.0.1:{httpd.server_address[1]}/"
        page, errors = open_page(browser_context, base + "index.html")
        fetched = []
        page.on("response", lambda r: fetched.append((r.url, r.status)) if r.url.endswith(".viser") else None)
        page.get_by_role("link", name="transport seed 1").click()
        page.wait_for_selector("canvas", timeout=_CONNECT_S * 1e3)
        _wait(lambda: fetched, _CONNECT_S, "the .viser recording to be fetched")
        assert fetched[0][1] == 200 and fetched[0][0].endswith("scenario_001.viser"), fetched
        page.wait_for_timeout(2500)
        a = _shot(page)
        std, frac = _not_blank(a)
        assert std > 10 and frac > 0.005, f"static export looks blank (std {std:.1f}, {frac:.2%})"
        page.wait_for_timeout(1500)
        b = _shot(page)
        # The recording plays by itself: vehicles move between the two screenshots.
        assert (np.abs(a - b).sum(-1) > 30).mean() > 0.0005, "the static recording did not play"
        page.screenshot(path=str(tmp_path / "static.png"))
        page.close()
        assert errors == [], errors
    finally:
        httpd.shutdown()


@pytest.mark.parametrize("style", ["points", "hulls"])
def test_1000_vehicles_play_in_chromium(browser_context, style):
    """1000 playing vehicles in chromium: poses stream to the page, it keeps drawing, no errors.

    Functional only; how fast (frames/s) is a benchmark, not a test: python -m hippojax._bench.viewer
    (runs/viewer_fps.json, benchmarks/results/viewer-cpu-2core.json).
    """
    from hippojax._bench.viewer import measure

    r = measure(browser_context, style, n_vehicles=1000, window_s=2.0, warm_s=2.0)
    assert r["page_errors"] == [], r
    assert r["server_steps_per_s"] > 0, r  # the player advanced
    assert r["pose_updates_received_per_s"] > 0, r  # 1000-pose frames reached the page
    assert r["rendered_frames_per_s"] > 0, r  # and it drew while they arrived
    assert r["pose_frames_per_s"] > 0, r  # frames that showed the vehicles moved
    assert r["canvas_px"] == [1024, 640], r  # at the full viewport, pixel ratio 1


def test_noses_follow_the_browser_camera(browser_context):
    """A big swarm's nose points go to the vehicles nearest the camera the page reports."""
    from _records import swarm_record

    rec = swarm_record(n_vehicles=300, n_steps=5)
    with Viewer(rec) as viewer:
        page, errors = open_page(browser_context, viewer.url)
        client = _wait(lambda: next(iter(viewer.server.get_clients().values()), None), _CONNECT_S, "the page")
        page.wait_for_selector("text=Time step", timeout=_CONNECT_S * 1e3)
        far_n = rec.eta[0, :, :3].max(0) + np.array([5.0, 5.0, -5.0])  # beyond the swarm's NE corner, above it
        client.camera.position = tuple(ned_to_world(far_n))  # the page moves its camera and reports it back
        _wait(lambda: viewer._camera_n is not None and np.abs(viewer._camera_n - far_n).max() < 0.01, 30,
              "the page to report the moved camera")  # fmt: skip
        sc = viewer._scene
        d = np.linalg.norm(rec.eta[sc.index, :, :3] - far_n, axis=1)
        _wait(lambda: d[sc.near_idx].max() <= np.delete(d, sc.near_idx).min(), 10, "the noses to move")
        np.testing.assert_allclose(sc.vehicle_poses()[0], rec.eta[sc.index, :, :3], atol=1e-5)
        page.close()
        assert errors == [], errors
