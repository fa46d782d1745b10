"""The live viewer: a viser server that plays RunRecords in the browser.

``Viewer(records)`` draws one scenario at a time (a picker switches between the
scenarios of a batched run) with a time slider, play/pause, speed, visibility toggles
and per-vehicle plots of eta over time. ``follow(source)`` keeps it current while a
simulation or the runtime is still writing: it polls a callable that returns
RunRecords, or re-reads a growing MCAP through ``hippojax.log.read_run``.
Binds 127.0.0.1 unless asked otherwise (DESIGN.md reliability rules).
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from hippojax.log._record import RunRecord

from ._geometry import ned_to_world
from ._quiet import quiet
from ._scene import (
    BIG_SWARM_NEAR_M,
    DETAIL_MAX,
    LOW_POLY_HULLS_ABOVE,
    PATHS_SHOWN_MAX_VEHICLES,
    VEHICLE_STYLES,
    SceneRecord,
    add_world,
    aim_camera,
    check_record,
)

__all__ = ["Viewer", "serve", "as_records"]

_log = logging.getLogger(__name__)

# Playback ticks at most this often; a tick sends one frame of poses when the index changed. The same
# for big swarms: the page applies only the newest poses of each frame (viser merges the updates that
# queued up), so poses it cannot draw cost it only their decoding, and a lower rate would cap the
# frames that show motion below what the page can draw (at 30/s, below the 30 frames/s).
_TICK_HZ = 60.0
# Above LARGE_SWARM vehicles hulls are low-poly and the world's axes are lines (_scene).
LARGE_SWARM = LOW_POLY_HULLS_ABOVE
# While playing, the time slider and the clock follow at this rate, not every frame: each GUI update
# re-renders React panels in the page (~2-5 ms of its main thread on a slow CPU).
_GUI_FOLLOW_HZ = 4.0
# Plots keep at most this many samples per series (uPlot stays smooth well beyond).
_PLOT_POINTS = 2000
# Vehicle pickers become a slider past this many vehicles (a 1000-entry dropdown is unusable).
_DROPDOWN_MAX = 64
# "auto" draws hulls up to this many vehicles and points beyond (see _scene.VEHICLE_STYLES).
HULLS_AUTO_MAX_VEHICLES = 200
_SPEEDS = ("0.25", "0.5", "1", "2", "5", "10", "50")

RecordSource = Callable[[], "RunRecord | Sequence[RunRecord]"]


def as_records(records: RunRecord | Sequence[RunRecord]) -> list[RunRecord]:
    """One RunRecord or a sequence of them (one per scenario) -> a checked, non-empty list."""
    recs = [records] if isinstance(records, RunRecord) else list(records)
    if not recs:
        raise ValueError("records: need at least one RunRecord")
    for k, r in enumerate(recs):
        check_record(r, where=f"records[{k}]")
    return recs


class Viewer:
    """A viser server showing RunRecords.

    records: one RunRecord or a list of them, one per scenario of a batched run.
    host: interface to bind, 127.0.0.1 by default. port: None picks a free port.
    vehicle_style: "hulls" (batched meshes), "points" (a point per vehicle, and a lighter nose point;
    far cheaper to draw on software renderers), or "auto": hulls up to 200 vehicles, then points.
    The GUI's "Vehicles as" box switches at any time.
    Large swarms (more than 200 vehicles) are drawn for speed, and the GUI says so: only the 200
    vehicles nearest the camera (the camera a client moved last) get a hull or a nose, the others
    are one point each; hulls in 16 triangles with toon shading (``_geometry.hull_mesh_low``); the
    N/E/D axes as lines, the camera's near plane at 1.05 m (which
    skips a full-screen pass of viser's, ``_scene.BIG_SWARM_NEAR_M``); paths start hidden above 50.
    Whatever the count, poses go out up to 60 times a second and the slider and clock follow
    playback at 4 Hz. ``python -m hippojax._bench.viewer`` measures frames/s in chromium.
    The server runs in background threads; ``close()`` stops it (also on ``with``).
    """

    def __init__(
        self,
        records: RunRecord | Sequence[RunRecord],
        host: str = "127.0.0.1",
        port: int | None = None,
        *,
        title: str = "hippojax",
        verbose: bool = False,
        vehicle_style: str = "auto",
    ) -> None:
        import viser

        if vehicle_style not in (*VEHICLE_STYLES, "auto"):
            raise ValueError(f"vehicle_style must be one of {(*VEHICLE_STYLES, 'auto')}, got {vehicle_style!r}")
        self._records = as_records(records)
        if vehicle_style == "auto":
            vehicle_style = "hulls" if self._records[0].n_vehicles <= HULLS_AUTO_MAX_VEHICLES else "points"
        self._initial_style = vehicle_style
        self._lock = threading.RLock()
        self._closed = threading.Event()
        self._follow_thread: threading.Thread | None = None
        self._follow_stop = threading.Event()
        self._host = host
        # viser prints a banner whatever verbose says; keep stdout for our own one-line URL.
        with quiet(not verbose):
            self.server = viser.ViserServer(
                host=host, port=0 if port is None else int(port), label=title, verbose=verbose
            )
        self._verbose = verbose
        self.server.gui.configure_theme(control_width="large")
        self._scenario = 0
        self._play_t = 0.0  # playback clock, seconds since the record's first sample
        self._camera_n: np.ndarray | None = None  # the last camera a client moved, in n (picks the noses)
        self.server.on_client_connect(self._watch_camera)
        add_world(self.server, self._records[0].n_vehicles)
        self._scene: SceneRecord | None = None
        self._build_gui()
        self._load_scenario(0, reset_camera=True)
        self._player = threading.Thread(target=self._play_loop, name="hippojax-viz-play", daemon=True)
        self._player.start()

    # ----------------------------------------------------------------- public API
    @property
    def port(self) -> int:
        return int(self.server.get_port())

    @property
    def url(self) -> str:
        host = "127.0.0.1" if self._host in ("0.0.0.0", "") else self._host
        return f"http://{host}:{self.port}/"

    @property
    def records(self) -> list[RunRecord]:
        return list(self._records)

    @property
    def record(self) -> RunRecord:
        """The RunRecord of the scenario on screen."""
        return self._records[self._scenario]

    @property
    def scenario(self) -> int:
        return self._scenario

    @property
    def time_index(self) -> int:
        """The time step on screen."""
        return self._scene.index if self._scene is not None else 0

    @property
    def playing(self) -> bool:
        return bool(self._gui_playing.value)

    @property
    def speed(self) -> float:
        return float(self._gui_speed.value)

    def set_time(self, index: int) -> None:
        """Show time step ``index`` of the current scenario (clipped to [0, T-1])."""
        i = int(np.clip(int(index), 0, self.record.n_steps - 1))
        with self._lock:
            self._play_t = self._rel_s(i)
            if self._gui_time.value != i:
                self._gui_time.value = i  # its on_update calls _show
            else:
                self._show(i)

    def set_scenario(self, k: int) -> None:
        """Show scenario ``k`` (0-based) of a batched run."""
        if not 0 <= k < len(self._records):
            raise IndexError(f"scenario {k} out of range [0, {len(self._records)})")
        if self._gui_scenario is not None:
            self._gui_scenario.value = self._scenario_labels()[k]  # its on_update loads it
        else:
            self._load_scenario(k)

    def play(self, speed: float | None = None) -> None:
        """Start playback, at ``speed`` times real time if given."""
        if speed is not None:
            self._gui_speed.value = _nearest_speed(speed)
        self._gui_playing.value = True

    def pause(self) -> None:
        self._gui_playing.value = False

    def vehicle_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """What the server last sent for the vehicles: positions (N, 3) in n, m, and n_q_b (N, 4) wxyz."""
        assert self._scene is not None
        return self._scene.vehicle_poses()

    @property
    def vehicle_style(self) -> str:
        return str(self._gui_style.value)

    def set_vehicle_style(self, style: str) -> None:
        """Draw vehicles as "hulls" (batched meshes) or "points" (fast on software renderers)."""
        if style not in VEHICLE_STYLES:
            raise ValueError(f"vehicle_style must be one of {VEHICLE_STYLES}, got {style!r}")
        self._gui_style.value = style  # its on_update restyles the scene

    def update_records(self, records: RunRecord | Sequence[RunRecord], *, to_latest: bool | None = None) -> None:
        """Replace the records (a run that grew, or a new run) and redraw the current scenario.

        to_latest: jump to the last step; None follows the GUI's "Follow latest" box.
        """
        recs = as_records(records)
        with self._lock:
            old_i = self.time_index
            self._records = recs
            k = min(self._scenario, len(recs) - 1)
            if self._gui_scenario is not None:
                self._gui_scenario.options = self._scenario_labels()
            latest = self._gui_follow.value if to_latest is None else to_latest
            self._load_scenario(k, index=self.record.n_steps - 1 if latest else old_i)

    def follow(self, source: RecordSource | str | os.PathLike, interval_s: float = 0.5) -> None:
        """Poll ``source`` every ``interval_s`` and show what it has written so far.

        source: a callable returning a RunRecord or a list of them (a simulation hands
        its records), or the path of an MCAP being written (re-read with
        ``hippojax.log.read_run``). A read that fails (a file mid-write) is retried on
        the next poll. The "Follow latest" box keeps the time at the newest step.
        """
        if isinstance(source, str | os.PathLike):
            path = Path(source)

            def source() -> list[RunRecord]:
                from hippojax.log import read_run

                return read_run(path)

        self.stop_follow()
        self._follow_stop.clear()
        self._gui_follow.visible = True
        self._gui_follow.value = True
        poll = source

        def loop() -> None:
            last_key = None
            while not self._follow_stop.is_set() and not self._closed.is_set():
                try:
                    recs = as_records(poll())
                    key = tuple((r.n_steps, r.n_vehicles, int(r.t_ns[-1])) for r in recs)
                    if key != last_key:
                        self.update_records(recs)
                        last_key = key
                except Exception as e:  # a partial file or a racing writer: try again next poll
                    _log.debug("follow: source not readable yet: %s", e)
                self._follow_stop.wait(interval_s)

        self._follow_thread = threading.Thread(target=loop, name="hippojax-viz-follow", daemon=True)
        self._follow_thread.start()

    def stop_follow(self) -> None:
        self._follow_stop.set()
        if self._follow_thread is not None:
            self._follow_thread.join(timeout=5.0)
            self._follow_thread = None

    def close(self) -> None:
        """Stop playback, following and the server; frees the port."""
        if self._closed.is_set():
            return
        self._closed.set()
        self.stop_follow()
        self._player.join(timeout=2.0)
        with quiet(not self._verbose):
            self.server.stop()

    def __enter__(self) -> Viewer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------------ internals
    def _rel_s(self, i: int) -> float:
        t = self.record.t_ns
        return float(t[i] - t[0]) * 1e-9

    def _scenario_labels(self) -> list[str]:
        out = []
        for k, r in enumerate(self._records):
            name = r.metadata.get("scenario") or r.metadata.get("name")
            out.append(f"{k}: {name}" if name else f"scenario {k}")
        return out

    def _build_gui(self) -> None:
        gui = self.server.gui
        with gui.add_folder("Playback"):
            self._gui_time = gui.add_slider(
                "Time step", min=0, max=max(1, self.record.n_steps - 1), step=1, initial_value=0
            )
            self._gui_clock = gui.add_markdown("t = 0.000 s")
            self._gui_playing = gui.add_checkbox("Playing", initial_value=False)
            self._gui_speed = gui.add_dropdown("Speed (x real time)", options=_SPEEDS, initial_value="1")
            self._gui_loop = gui.add_checkbox("Loop", initial_value=True)
            self._gui_follow = gui.add_checkbox("Follow latest", initial_value=False, visible=False)
        self._gui_scenario = None
        if len(self._records) > 1:
            with gui.add_folder("Scenario"):
                labels = self._scenario_labels()
                self._gui_scenario = gui.add_dropdown("Scenario", options=labels, initial_value=labels[0])

            @self._gui_scenario.on_update
            def _(_) -> None:
                labels = self._scenario_labels()
                if self._gui_scenario.value in labels:
                    self._load_scenario(labels.index(self._gui_scenario.value))

        with gui.add_folder("Show"):
            self._gui_paths = gui.add_checkbox(
                "Paths", initial_value=self.record.n_vehicles <= PATHS_SHOWN_MAX_VEHICLES
            )
            self._gui_style = gui.add_dropdown("Vehicles as", options=VEHICLE_STYLES, initial_value=self._initial_style)
            self._gui_large = gui.add_markdown("", visible=False)
            self._gui_kinds: dict[str, object] = {}
            self._gui_show_folder = gui.add_folder("Spheres")
        with gui.add_folder("Plots"):
            self._plot_folder = gui.add_folder("eta of vehicle", expand_by_default=True)
        self._gui_vehicle = None
        self._plots: list = []

        @self._gui_time.on_update
        def _(_) -> None:
            with self._lock:
                i = int(self._gui_time.value)
                if self._scene is not None and i == self._scene.index:
                    self._gui_clock.content = f"t = {self._rel_s(i):.3f} s"  # playback drew it; the slider caught up
                    return
                self._show(i)

        @self._gui_playing.on_update
        def _(_) -> None:
            with self._lock:
                self._play_t = self._rel_s(self.time_index)
                if self._gui_playing.value and self.time_index >= self.record.n_steps - 1:
                    self._play_t = 0.0  # play from the start once at the end
                if not self._gui_playing.value and self._gui_time.value != self.time_index:
                    self._gui_time.value = self.time_index  # paused: the slider shows where playback stopped

        @self._gui_style.on_update
        def _(_) -> None:
            with self._lock:
                if self._scene is not None:
                    self._scene.set_vehicle_style(self._gui_style.value)

        @self._gui_paths.on_update
        def _(_) -> None:
            if self._scene is not None:
                self._scene.set_paths_visible(self._gui_paths.value)

    def _watch_camera(self, client) -> None:
        @client.camera.on_update
        def _(cam) -> None:
            with self._lock:
                self._camera_n = ned_to_world(np.asarray(cam.position, np.float64))  # world -> n: one half turn
                if self._scene is not None and self._scene.set_camera(self._camera_n) and not self.playing:
                    self._scene.show(self._scene.index)  # paused: move the noses now (playback does it anyway)

    def _show(self, i: int, *, gui: bool = True) -> None:
        with self._lock:
            if self._scene is None:
                return
            self._scene.show(i)
            if gui:
                self._gui_clock.content = f"t = {self._rel_s(self._scene.index):.3f} s"

    def _load_scenario(self, k: int, *, index: int = 0, reset_camera: bool = False) -> None:
        with self._lock, self.server.atomic():
            self._scenario = k
            rec = self._records[k]
            if self._scene is not None:
                self._scene.remove()
            self._scene = SceneRecord(
                self.server, rec, show_paths=bool(self._gui_paths.value), vehicle_style=self._gui_style.value
            )
            if reset_camera:
                aim_camera(self.server, self._scene)
            elif self._camera_n is not None:
                self._scene.set_camera(self._camera_n)
            i = int(np.clip(index, 0, rec.n_steps - 1))
            self._gui_time.max = max(1, rec.n_steps - 1)
            self._play_t = self._rel_s(i)
            self._rebuild_kind_toggles()
            self._rebuild_plots()
            self._gui_large.content = large_swarm_note(rec.n_vehicles)
            self._gui_large.visible = rec.n_vehicles > LARGE_SWARM
            if self._gui_time.value != i:
                self._gui_time.value = i
            self._show(i)

    def _rebuild_kind_toggles(self) -> None:
        kinds = [sg.kind for sg in self._scene.sphere_groups]
        self._gui_show_folder.visible = bool(kinds)  # no empty "Spheres" box
        for kind, box in list(self._gui_kinds.items()):
            if kind not in kinds:
                box.remove()
                del self._gui_kinds[kind]
        with self._gui_show_folder:
            for kind in kinds:
                if kind not in self._gui_kinds:
                    box = self.server.gui.add_checkbox(kind.replace("_", " "), initial_value=True)
                    self._gui_kinds[kind] = box

                    def cb(_, kind=kind, box=box) -> None:
                        if self._scene is not None:
                            self._scene.set_kind_visible(kind, box.value)

                    box.on_update(cb)
                self._scene.set_kind_visible(kind, self._gui_kinds[kind].value)

    def _rebuild_plots(self) -> None:
        rec = self.record
        names = list(rec.vehicle_names)
        gui = self.server.gui
        keep = self._gui_vehicle is not None and getattr(self, "_vehicle_names", None) == names
        if not keep:
            if self._gui_vehicle is not None:
                self._gui_vehicle.remove()
            with self._plot_folder:
                if len(names) <= _DROPDOWN_MAX:
                    self._gui_vehicle = gui.add_dropdown("Vehicle", options=names, initial_value=names[0], order=0)
                else:
                    self._gui_vehicle = gui.add_slider(
                        "Vehicle", min=0, max=len(names) - 1, step=1, initial_value=0, order=0
                    )
            self._vehicle_names = names
            self._gui_vehicle.on_update(lambda _: self._draw_plots())
        self._draw_plots()

    def _vehicle_index(self) -> int:
        v = self._gui_vehicle.value
        return self.record.vehicle_names.index(v) if isinstance(v, str) else int(v)

    def _draw_plots(self) -> None:
        import viser.uplot as up

        with self._lock:
            rec = self.record
            j = self._vehicle_index()
            step = max(1, rec.n_steps // _PLOT_POINTS)
            t = (rec.t_ns[::step] - rec.t_ns[0]) * 1e-9
            eta = rec.eta[::step, j]
            data_pos = (t, eta[:, 0], eta[:, 1], eta[:, 2])
            data_att = (t, *(np.degrees(eta[:, k]) for k in (3, 4, 5)))
            if len(self._plots) == 2:
                self._plots[0].data = data_pos
                self._plots[1].data = data_att
                return
            cols = ("#d62728", "#2ca02c", "#1f77b4")
            with self._plot_folder:
                self._plots = [
                    self.server.gui.add_uplot(
                        data_pos,
                        (
                            up.Series(label="t [s]"),
                            *(
                                up.Series(label=n, stroke=c, width=1.5)
                                for n, c in zip(("x N [m]", "y E [m]", "z D [m]"), cols)
                            ),
                        ),
                        title="position in n",
                        aspect=1.6,
                        scales={"x": {"time": False}},  # seconds since the start, not a wall-clock axis
                        order=1,
                    ),
                    self.server.gui.add_uplot(
                        data_att,
                        (
                            up.Series(label="t [s]"),
                            *(
                                up.Series(label=n, stroke=c, width=1.5)
                                for n, c in zip(("phi [deg]", "theta [deg]", "psi [deg]"), cols)
                            ),
                        ),
                        title="attitude (ZYX Euler)",
                        aspect=1.6,
                        scales={"x": {"time": False}},  # seconds since the start, not a wall-clock axis
                        order=2,
                    ),
                ]

    def _play_loop(self) -> None:
        last = time.perf_counter()
        last_gui = 0.0
        while not self._closed.wait(1.0 / self._tick_hz()):
            now = time.perf_counter()
            dt, last = now - last, now
            if not self._gui_playing.value:
                continue
            try:
                with self._lock:
                    rec = self.record
                    rel = (rec.t_ns - rec.t_ns[0]) * 1e-9
                    self._play_t += dt * self.speed
                    if self._play_t > rel[-1]:
                        if self._gui_loop.value and not self._gui_follow.value:
                            self._play_t = 0.0
                        else:
                            self._play_t = float(rel[-1])
                    i = int(np.searchsorted(rel, self._play_t, side="right") - 1)
                    if i != self.time_index:
                        self._show(i, gui=False)  # poses now; the slider and clock follow below
                    if now - last_gui >= 1.0 / _GUI_FOLLOW_HZ and self._gui_time.value != self.time_index:
                        last_gui = now
                        self._gui_time.value = self.time_index
                        self._gui_clock.content = f"t = {self._rel_s(self.time_index):.3f} s"
            except Exception:  # never let a bad frame kill the player thread
                _log.exception("playback tick failed")

    def _tick_hz(self) -> float:
        return _TICK_HZ


def large_swarm_note(n_vehicles: int) -> str:
    """The GUI's note on what the viewer trims for a big swarm, so nobody mistakes it for the data."""
    return (
        f"*Large swarm ({n_vehicles} > {LARGE_SWARM} vehicles), drawn for speed:* hulls in 16 triangles, "
        f"toon-shaded, for the {DETAIL_MAX} nearest the camera, the others 1 point each; points: 1 a vehicle, "
        f"a lighter nose on the {DETAIL_MAX} nearest the camera; "
        f"paths off above {PATHS_SHOWN_MAX_VEHICLES} (the box shows them); axes as lines; "
        f"nothing nearer the camera than {BIG_SWARM_NEAR_M} m is drawn; "
        f"poses sent {_TICK_HZ:.0f}/s, slider {_GUI_FOLLOW_HZ:.0f}/s while playing."
    )


def _nearest_speed(speed: float) -> str:
    vals = np.array([float(s) for s in _SPEEDS])
    return _SPEEDS[int(np.argmin(np.abs(np.log(vals) - np.log(max(speed, 1e-6)))))]


def serve(
    records: RunRecord | Sequence[RunRecord] | str | os.PathLike,
    host: str = "127.0.0.1",
    port: int | None = None,
    *,
    follow: bool | RecordSource | str | os.PathLike | None = None,
    block: bool = True,
    verbose: bool = False,
) -> Viewer:
    """Start a Viewer, print its URL, and (block=True) serve until Ctrl-C, then close it.

    records: RunRecords, or the path of an MCAP (read with ``hippojax.log.read_run``).
    follow: a source for ``Viewer.follow`` (a callable or an MCAP path), or True to
    follow the MCAP given as ``records`` while it grows (live runs).
    block=False returns the running Viewer; the caller closes it.
    """
    path = None
    if isinstance(records, str | os.PathLike):
        from hippojax.log import read_run

        path = Path(records)
        records = read_run(path)
    if follow is True:
        if path is None:
            raise ValueError("follow=True needs records given as an MCAP path; pass a callable to follow instead")
        follow = path
    viewer = Viewer(records, host=host, port=port, verbose=verbose)
    if follow:
        viewer.follow(follow)
    print(f"hippojax viewer: {viewer.url}", flush=True)
    if block:
        try:
            while True:
                time.sleep(3600)
        except KeyboardInterrupt:
            pass
        finally:
            viewer.close()
    return viewer
