"""Static export: ``.viser`` recordings plus viser's prebuilt client, no Python needed to watch.

Layout of ``out_dir``::

    index.html             links to each scenario's player
    scenario_000.viser     one recording per scenario (scene + timed pose updates)
    viser-client/          the client copied from the installed viser wheel

Serve the folder with any static file server (``python -m http.server --bind 127.0.0.1``)
and open ``index.html``; browsers refuse ``fetch`` from ``file://``, so double-clicking
does not work. The client's own scrub bar and play button drive the recording.
"""

from __future__ import annotations

import html
import shutil
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from hippojax.log._record import RunRecord

from ._quiet import quiet
from ._scene import SceneRecord, add_world, aim_camera

__all__ = ["export_static", "client_build_dir"]

CLIENT_DIR = "viser-client"


def client_build_dir() -> Path:
    """The prebuilt viser client shipped in the wheel (index.html + assets)."""
    import viser

    build = Path(viser.__file__).resolve().parent / "client" / "build"
    if not (build / "index.html").exists():
        raise FileNotFoundError(f"viser's prebuilt client is missing at {build}; reinstall viser from PyPI")
    return build


def export_static(
    records: RunRecord | Sequence[RunRecord],
    out_dir: str | Path,
    *,
    max_frames: int = 300,
    speed: float = 1.0,
) -> Path:
    """Write a browser-playable export of ``records`` into ``out_dir``; returns ``out_dir``.

    records: one RunRecord or one per scenario. max_frames: frames kept per scenario,
    evenly spaced in time (each frame carries every vehicle's pose). speed: playback
    rate relative to the run's time.
    """
    import viser

    from ._viewer import as_records

    recs = as_records(records)
    if max_frames < 1:
        raise ValueError(f"max_frames must be >= 1, got {max_frames}")
    if not speed > 0:
        raise ValueError(f"speed must be > 0, got {speed}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    client = out / CLIENT_DIR
    if client.exists():
        shutil.rmtree(client)
    shutil.copytree(client_build_dir(), client)
    names = []
    for k, rec in enumerate(recs):
        name = f"scenario_{k:03d}.viser"
        (out / name).write_bytes(_record_bytes(viser, rec, max_frames, speed))
        names.append((name, rec))
    (out / "index.html").write_text(_index_html(names), encoding="utf-8")
    return out


def _record_bytes(viser, rec: RunRecord, max_frames: int, speed: float) -> bytes:
    with quiet():
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        add_world(server, rec.n_vehicles)
        scene = SceneRecord(server, rec)
        aim_camera(server, scene)
        rel = (rec.t_ns - rec.t_ns[0]) * 1e-9
        frames = np.unique(np.searchsorted(rel, np.linspace(0.0, rel[-1], max_frames), side="left"))
        frames = frames[frames < rec.n_steps]
        ser = server.get_scene_serializer()
        prev = None
        for i in frames:
            if prev is not None:
                ser.insert_sleep(max(0.0, float(rel[i] - rel[prev])) / speed)
            scene.show(int(i))
            prev = i
        return ser.serialize()
    finally:
        with quiet():
            server.stop()


def _index_html(items: list[tuple[str, RunRecord]]) -> str:
    rows = []
    for name, rec in items:
        dur = (rec.t_ns[-1] - rec.t_ns[0]) * 1e-9
        label = rec.metadata.get("scenario") or rec.metadata.get("name") or name
        href = f"{CLIENT_DIR}/?playbackPath=../{name}"
        rows.append(
            f'<li><a href="{html.escape(href)}">{html.escape(label)}</a> ({rec.n_vehicles} vehicles, {dur:.1f} s)</li>'
        )
    first = html.escape(f"{CLIENT_DIR}/?playbackPath=../{items[0][0]}")
    return (
        "<!doctype html>\n<html><head><meta charset='utf-8'><link rel='icon' href='data:,'>"
        "<title>hippojax run</title></head><body>\n"
        "<h1>hippojax run</h1>\n<p>Static viser recordings; each link plays in the browser.</p>\n"
        f"<ul>\n{chr(10).join(rows)}\n</ul>\n<p><a href='{first}'>Open the first scenario</a></p>\n</body></html>\n"
    )
