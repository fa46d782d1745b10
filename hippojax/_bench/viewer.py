"""Benchmark: frames/s of the browser viewer with 1000 moving vehicles (issue 5: >= 30 frames/s).

Runs the real ``hippojax.viz.Viewer`` on a synthetic 1000-vehicle swarm (every vehicle moves
every step, 100 poses per second of playback), opens it in Debian's chromium, headless (software
WebGL: ANGLE on SwiftShader, as in tests/viz/test_browser.py, 1024x640 viewport, pixel ratio 1),
starts playback at 1x and counts, in the page:

* ``rendered_frames_per_s``: animation frames in which the page issued WebGL draw calls (the
  viewer renders on demand, so an idle page ticks requestAnimationFrame without drawing; those
  ticks are not counted), over a wall-clock window read from Python;
* ``pose_frames_per_s``: those of them that followed an upload of the vehicles' poses (a buffer
  or texture upload of at least 12 bytes a vehicle), i.e. frames that showed the vehicles moved.
  viser keeps rendering for 250 ms after each message, so a page can draw more frames than it
  gets poses; this count can never exceed the pose rate the viewer sends (``pose_rate_hz``);
* ``raf_per_s``: every requestAnimationFrame tick, drawn or not;
* ``draw_calls_per_frame`` and ``chromium_cpu_ms_per_frame`` (CPU time of every chromium process
  per drawn frame: what a frame costs; on 2 cores, 30 frames/s needs well under 66 ms);
* ``pose_updates_received_per_s``: websocket frames big enough to carry 1000 poses;
* ``server_steps_per_s``: time steps the player advanced (1x real time at 100 Hz data = 100);
* CPU cores used by chromium's GPU process (SwiftShader) and renderer, and the load average.

Style "none" hides the vehicles (poses still stream and trigger renders): the floor of a frame;
its ``pose_frames_per_s`` is 0 by construction (a hidden point cloud is not uploaded). On this
host a frame is latency-bound once the scene is light: in software compositing the page's main
thread waits, in a ReadPixels, for the GPU process to finish each frame before the next starts.

Not a timed test: run ``python -m hippojax._bench.viewer`` on an idle machine (the 2-core CI-like
host is shared; the load average is recorded beside each number) and repeat. Writes
runs/viewer_fps.json and benchmarks/results/viewer-cpu-2core.json.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import platform
import re
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

__all__ = ["run", "measure", "swarm_record"]

CHROMIUM = "/usr/bin/chromium"
# The flags of the browser tests (tests/viz/conftest.py): software WebGL through SwiftShader.
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]  # fmt: skip
VIEWPORT = {"width": 1024, "height": 640}
_PROFILE_TAG = "hippojax-viewer-bench-"

# Counts draw calls (any WebGL context) and, from the first frame on, rAF ticks, drawn ticks, and drawn
# ticks preceded by a pose upload: buffer or texture data of >= window.__hjPoseBytes bytes (every vehicle's
# position, as points or as a batched mesh's instance data) whose content changed since that array was last
# uploaded. (viser's label renderer re-uploads an unchanged 64 kB texture every frame; that is not a pose.)
_INIT_JS = r"""
(() => {
  window.__hj = {draws: 0, raf: 0, drawn: 0, fresh: 0, uploads: 0};
  const minBytes = () => window.__hjPoseBytes || Infinity;
  const sums = new WeakMap();
  const changed = (v) => {  // a sampled checksum per typed array: did its content change?
    const n = v.length, step = Math.max(1, Math.floor(n / 1024));
    let h = n;
    for (let i = 0; i < n; i += step) h = (h * 31 + v[i] * (1 + (i % 7))) % 1e15;
    const was = sums.get(v);
    sums.set(v, h);
    return was !== h;
  };
  for (const C of [window.WebGL2RenderingContext, window.WebGLRenderingContext]) {
    if (!C) continue;
    for (const m of ["drawElements", "drawArrays", "drawElementsInstanced", "drawArraysInstanced"]) {
      const f = C.prototype[m];
      if (f) C.prototype[m] = function (...a) { window.__hj.draws++; return f.apply(this, a); };
    }
    for (const m of ["bufferData", "bufferSubData", "texImage2D", "texSubImage2D"]) {
      const f = C.prototype[m];
      if (f) C.prototype[m] = function (...a) {
        const v = a.find((x) => ArrayBuffer.isView(x));
        if (v && v.byteLength >= minBytes() && changed(v)) window.__hj.uploads++;
        return f.apply(this, a);
      };
    }
  }
  let last = 0, lastUp = 0;
  function tick() {
    const s = window.__hj; s.raf++;
    if (s.draws !== last) { s.drawn++; last = s.draws; if (s.uploads !== lastUp) s.fresh++; }
    lastUp = s.uploads;
    requestAnimationFrame(tick);
  }
  requestAnimationFrame(tick);
})();
"""
_COUNTS_JS = "() => [window.__hj.raf, window.__hj.drawn, window.__hj.fresh, window.__hj.draws]"
_GL_JS = """() => { const g = document.createElement('canvas').getContext('webgl2'); if (!g) return 'no webgl2';
  const e = g.getExtension('WEBGL_debug_renderer_info'); return e ? g.getParameter(e.UNMASKED_RENDERER_WEBGL) : ''; }"""
_CANVAS_JS = "() => [...document.querySelectorAll('canvas')].map(c => [c.width, c.height]).filter(s => s[0] > 300)"


def swarm_record(n_vehicles: int = 1000, n_steps: int = 3000, dt_s: float = 0.01):
    """A grid of vehicles swimming north in waves, every vehicle moving every step (RunRecord)."""
    from hippojax.log._record import RunRecord

    side = int(np.ceil(np.sqrt(n_vehicles)))
    gx, gy = np.meshgrid(np.arange(side), np.arange(side))
    base = np.stack([gx.ravel()[:n_vehicles], gy.ravel()[:n_vehicles]], 1) * 0.8
    t = np.arange(n_steps) * dt_s
    eta = np.zeros((n_steps, n_vehicles, 6))
    eta[:, :, 0] = base[None, :, 0] + 0.5 * t[:, None]
    eta[:, :, 1] = base[None, :, 1] + 0.3 * np.sin(2 * t[:, None] + base[None, :, 0])
    eta[:, :, 2] = 3.0 + 0.3 * np.cos(2 * t[:, None] + base[None, :, 1])
    eta[:, :, 5] = 0.3 * np.cos(2 * t[:, None] + base[None, :, 0])
    names = [f"v{k}" for k in range(n_vehicles)]
    return RunRecord(t_ns=(t * 1e9).astype(np.int64), vehicle_names=names, eta=eta)


def _cpu_by_process_type() -> dict[str, float]:
    """CPU seconds used so far by this benchmark's chromium processes, by --type (gpu-process, renderer...)."""
    out: dict[str, float] = {}
    tck = os.sysconf("SC_CLK_TCK")
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            cmd = re.split(rb"[\0 ]", Path(f"/proc/{pid}/cmdline").read_bytes())
            if not any(_PROFILE_TAG.encode() in c for c in cmd):
                continue
            typ = next((c.decode().split("=", 1)[1] for c in cmd if c.startswith(b"--type=")), "browser")
            st = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
            out[typ] = out.get(typ, 0.0) + (int(st[11]) + int(st[12])) / tck
        except (OSError, ValueError, IndexError):
            continue  # a process that exited meanwhile
    return out


def measure(ctx, style: str, *, n_vehicles: int = 1000, window_s: float = 5.0, warm_s: float = 4.0,
            screenshot: Path | None = None) -> dict:  # fmt: skip
    """One measurement of the Viewer playing ``n_vehicles`` in ``style`` ("points" or "hulls").

    style "none": the same page and playback with the vehicles hidden (what the rest of a frame costs).
    """
    from hippojax.viz import Viewer

    rec = swarm_record(n_vehicles=n_vehicles)
    with Viewer(rec, vehicle_style="points" if style == "none" else style) as viewer:
        if style == "none":
            viewer._scene.vehicle_points.visible = False  # poses still stream and trigger renders
            viewer._scene.nose_points.visible = False
        pose_hz = viewer._tick_hz()
        page = ctx.new_page()
        page.set_default_timeout(120_000)
        errors: list[str] = []
        frames: list[tuple[float, int]] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.on("websocket", lambda ws: ws.on("framereceived", lambda p: frames.append((time.perf_counter(), len(p)))))
        # An upload of every vehicle's position (float32 x 3) or more is a pose upload.
        page.add_init_script(f"window.__hjPoseBytes = {n_vehicles * 3 * 4};")
        page.add_init_script(_INIT_JS)
        # Pixel ratio pinned to 1: viser otherwise lowers the drawing-buffer resolution when frames are
        # slow (AdaptiveDpr), which would make a slow scene look faster on a smaller canvas.
        page.goto(viewer.url + "?fixedDpr=1")
        page.wait_for_selector("text=Time step", timeout=120_000)
        viewer.play(speed=1.0)
        page.wait_for_timeout(warm_s * 1e3)  # shaders compiled, the first frames landed, steady playback
        load0 = os.getloadavg()[0]
        c0, (r0, d0, f0, g0), i0, t0, n0 = _cpu_by_process_type(), page.evaluate(_COUNTS_JS), viewer.time_index, \
            time.perf_counter(), len(frames)  # fmt: skip
        page.wait_for_timeout(window_s * 1e3)
        c1, (r1, d1, f1, g1), i1, t1 = _cpu_by_process_type(), page.evaluate(_COUNTS_JS), viewer.time_index, \
            time.perf_counter()  # fmt: skip
        viewer.pause()
        gl = page.evaluate(_GL_JS)
        canvas = page.evaluate(_CANVAS_JS)
        if screenshot is not None:
            screenshot.parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(screenshot))
        page.close()
    wall = t1 - t0
    i_adv = (i1 - i0) % rec.n_steps  # the player loops
    # A frame of 1000 poses carries >= 1000 * 3 float32; smaller websocket frames are GUI traffic.
    big = sum(1 for t, n in frames[n0:] if t <= t1 and n >= n_vehicles * 3 * 4)
    cpu = {k: round((c1.get(k, 0.0) - c0.get(k, 0.0)) / wall, 2) for k in sorted(c1)}
    drawn = d1 - d0
    return {
        "vehicle_style": style,
        "vehicles": n_vehicles,
        "rendered_frames_per_s": round(drawn / wall, 1),
        # Drawn frames that followed a pose upload: frames showing new poses (<= the pose rate).
        "pose_frames_per_s": round((f1 - f0) / wall, 1),
        "raf_per_s": round((r1 - r0) / wall, 1),
        "draw_calls_per_frame": round((g1 - g0) / max(drawn, 1), 1),
        "pose_rate_hz": pose_hz,
        "pose_updates_received_per_s": round(big / wall, 1),
        "server_steps_per_s": round(i_adv / wall, 1),
        "window_s": round(wall, 2),
        "cpu_cores": cpu,
        # Chromium's CPU time (all its processes) per drawn frame: what a frame costs, whatever the load.
        "chromium_cpu_ms_per_frame": round(1e3 * sum(cpu.values()) * wall / max(drawn, 1), 1),
        "canvas_px": canvas[0] if canvas else None,
        "webgl_renderer": gl,
        "page_errors": errors,
        "load_average_1min": [round(load0, 2), round(os.getloadavg()[0], 2)],
    }


def _launch(pw, args: list[str]):
    profile = tempfile.mkdtemp(prefix=_PROFILE_TAG)
    ctx = pw.chromium.launch_persistent_context(profile, executable_path=CHROMIUM, headless=True, args=args,
                                                viewport=VIEWPORT)  # fmt: skip
    return ctx, profile


def run(sizes=None, steps: int = 0, repeats: int = 3, *, styles=("points", "hulls"), window_s: float = 5.0,
        screenshots: Path | None = None) -> list[dict]:  # fmt: skip
    """bench.py's suite entry: ``repeats`` interleaved measurements per style at each size (default 1000).

    Returns one row per (style, size) with the median and every repeat.
    """
    from playwright.sync_api import sync_playwright

    if not os.path.exists(CHROMIUM):
        raise RuntimeError(f"chromium not found at {CHROMIUM}: apt-get install -y chromium")
    os.environ.setdefault("PLAYWRIGHT_SKIP_BROWSER_DOWNLOAD", "1")
    sizes = [1000] if not sizes or sizes == [1, 1000, 10000, 100000] else list(sizes)
    runs: dict[tuple[str, int], list[dict]] = {}
    with sync_playwright() as pw:
        ctx, profile = _launch(pw, CHROMIUM_ARGS)
        try:
            for rep in range(repeats):
                for n in sizes:
                    for style in styles:
                        shot = None
                        if screenshots is not None and rep == repeats - 1:
                            shot = screenshots / f"viewer_{n}_{style}.png"
                        r = measure(ctx, style, n_vehicles=n, window_s=window_s, screenshot=shot)
                        runs.setdefault((style, n), []).append(r)
                        print(f"  {style:6s} N={n}: {r['rendered_frames_per_s']:5.1f} frames/s rendered, "
                              f"{r['pose_frames_per_s']:5.1f} with new poses, "
                              f"{r['pose_updates_received_per_s']:5.1f} pose updates/s, "
                              f"{r['chromium_cpu_ms_per_frame']:5.1f} ms chromium CPU/frame, "
                              f"load {r['load_average_1min']}", file=sys.stderr, flush=True)  # fmt: skip
        finally:
            ctx.close()
            shutil.rmtree(profile, ignore_errors=True)
    rows = []
    for (style, n), rs in runs.items():
        fps = [r["rendered_frames_per_s"] for r in rs]
        rows.append(
            {
                "name": f"viewer/{style}",
                "batch": n,
                "steps": 0,
                "vehicle_style": style,
                "vehicles": n,
                "rendered_frames_per_s": statistics.median(fps),
                "rendered_frames_per_s_max": max(fps),
                "pose_frames_per_s": statistics.median(r["pose_frames_per_s"] for r in rs),
                "pose_rate_hz": rs[0]["pose_rate_hz"],
                "chromium_cpu_ms_per_frame": statistics.median(r["chromium_cpu_ms_per_frame"] for r in rs),
                "pose_updates_received_per_s": statistics.median(r["pose_updates_received_per_s"] for r in rs),
                "server_steps_per_s": statistics.median(r["server_steps_per_s"] for r in rs),
                "load_average_1min": [r["load_average_1min"] for r in rs],
                "page_errors": sum((r["page_errors"] for r in rs), []),
                "repeats": rs,
            }
        )
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--vehicles", default="1000", help="comma-separated vehicle counts")
    ap.add_argument("--styles", default="points,hulls,none", help="'none': vehicles hidden, the floor of a frame")
    ap.add_argument("--window", type=float, default=5.0, help="seconds counted per measurement")
    ap.add_argument("--out", default="benchmarks/results/viewer-cpu-2core.json")
    ap.add_argument("--runs-out", default="runs/viewer_fps.json")
    a = ap.parse_args(argv)
    uptime0 = _uptime()
    rows = run([int(x) for x in a.vehicles.split(",")], repeats=a.repeats, styles=tuple(a.styles.split(",")),
               window_s=a.window, screenshots=Path("runs"))  # fmt: skip
    meta = {"host": platform.node(), "cpus": os.cpu_count(), "python": platform.python_version(),
            "chromium": CHROMIUM, "chromium_args": CHROMIUM_ARGS, "viewport": VIEWPORT,
            "date": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"), "uptime_before": uptime0,
            "uptime_after": _uptime(), "command": " ".join(sys.argv)}  # fmt: skip
    for path in (Path(a.out), Path(a.runs_out)):
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps({"meta": meta, "rows": rows}, indent=1))
        print(f"wrote {path}", file=sys.stderr)
    for r in rows:
        print(f"{r['name']:14s} N={r['vehicles']}: {r['rendered_frames_per_s']:5.1f} frames/s rendered (median of "
              f"{len(r['repeats'])}, max {r['rendered_frames_per_s_max']}), {r['pose_frames_per_s']} with new poses "
              f"(poses sent {r['pose_rate_hz']:.0f}/s), "
              f"{r['pose_updates_received_per_s']} pose updates/s, load {r['load_average_1min']}")  # fmt: skip
    return 0


def _uptime() -> str:
    try:
        la = Path("/proc/loadavg").read_text().split()[:3]
        return "load average: " + ", ".join(la)
    except OSError:
        return ""


if __name__ == "__main__":
    raise SystemExit(main())
