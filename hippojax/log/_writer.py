"""MCAP writers for hippojax runs: ``write_run`` (a whole RunRecord) and ``McapLogWriter`` (incremental).

What a file holds (every time is int ns; frames named below):

* Lossless topics, ``hippojax_msgs/msg/Series`` in CDR (exact float64, what ``read_run`` reads):
  ``/hippojax/eta`` (N*6 per row: NED pose [x y z phi theta psi] of each vehicle, m and rad),
  ``/hippojax/nu`` (N*6: body twist [u v w p q r], m/s and rad/s), ``/hippojax/body/<name>``
  ([x y z qw qx qy qz]: position in n, m, and n_q_body wxyz), ``/hippojax/sphere/<name>``
  ([x y z] centre in n, m; one row at the start for a fixed sphere), and
  ``/hippojax/series/<name>`` for controller and estimator internals. Each channel's metadata
  says what it is (``hippojax.kind``, names, columns, shapes) so a reader needs nothing else.
* Foxglove topics (default, JSON with the foxglove JSON schemas in the file): ``/tf``
  (``foxglove.FrameTransform``: ``world``->``ned``, ``ned``->each vehicle, body and moving
  sphere), ``/<vehicle>/pose`` (``foxglove.PoseInFrame`` in ``ned``), ``/scene``
  (``foxglove.SceneUpdate``: hulls, bodies, obstacles and influence spheres, frame-locked to
  their frames, repeated every ``scene_period_s`` so a seek finds them).
* ROS 2 topics (``ros2=True``, profile ``ros2``, every channel CDR with ``offered_qos_profiles``):
  ``/tf`` and ``/tf_static`` (``tf2_msgs/msg/TFMessage``), ``/<vehicle>/pose``
  (``geometry_msgs/msg/PoseStamped``), ``/<vehicle>/odom`` (``nav_msgs/msg/Odometry``, twist in
  the body frame), ``/<vehicle>/imu`` (``sensor_msgs/msg/Imu``).

Frames: ``ned`` is the fixed world frame n (x north, y east, z down). ``world`` is a z-up root
(x east, y north, z up) with the fixed transform world->ned (rotation of pi about (1, 1, 0)/sqrt 2)
so that Foxglove, which draws z up, shows NED the right way up. A vehicle's frame (its name) is its
body frame b (x forward, y starboard, z down, SNAME). Quaternions are wxyz inside hippojax and
written xyzw.

Durability: chunks are zstd-compressed and closed when they reach ``chunk_size`` bytes or when
their oldest message is ``flush_interval_s`` old (checked on every write and by a timer thread),
then handed to the OS, so a killed process loses at most that much. Definitions, metadata and the
config attachment are written first, outside chunks, so a file cut short still has them.
"""

from __future__ import annotations

import json
import math
import os
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from hippojax.log._encode import (
    CdrLayout,
    JsonTemplate,
    fit_digits,
    format_fixed,
    json_str,
    quat_wxyz_from_euler,
    time_fields,
)
from hippojax.log._mcapfile import McapFile
from hippojax.log._record import Body, RunRecord, Sphere
from hippojax.log._schemas import ROS2_MSGDEFS, SERIES_TYPE, foxglove_schema_bytes

__all__ = ["McapLogWriter", "write_run", "WORLD_FROM_NED_XYZW", "ros2_qos_profile"]

_S = 1_000_000_000
# world (x east, y north, z up) from ned: x_w = y_n, y_w = x_n, z_w = -z_n; pi about (1, 1, 0)/sqrt(2)
WORLD_FROM_NED_XYZW = (math.sqrt(0.5), math.sqrt(0.5), 0.0, 0.0)
_POS_DEC, _POS_INT = 6, 6  # positions to 1 um, up to 1000 km
_SEC_INT = 10
_QUAT_DEC = 9
_LIBRARY = "hippojax.log"
_COLORS = {
    "obstacle": (0.8, 0.3, 0.2, 0.8),
    "swarm": (0.9, 0.8, 0.2, 0.15),
    "vehicle_influence": (0.2, 0.5, 1.0, 0.15),
    "object_influence": (0.2, 0.9, 0.4, 0.15),
    "vehicle": (1.0, 0.85, 0.1, 1.0),
    "body": (0.6, 0.6, 0.65, 1.0),
}


def ros2_qos_profile(*, transient_local: bool = False) -> str:
    """The ``offered_qos_profiles`` channel metadata rosbag2 writes (YAML): reliable, keep-all history."""
    never = "    sec: 2147483647\n    nsec: 4294967295\n"
    return (
        "- history: 3\n  depth: 0\n  reliability: 1\n"
        f"  durability: {1 if transient_local else 2}\n"
        f"  deadline:\n{never}  lifespan:\n{never}  liveliness: 1\n  liveliness_lease_duration:\n{never}"
        "  avoid_ros_namespace_conventions: false\n"
    )


def _ns(t: Any) -> int:
    if isinstance(t, float):
        raise TypeError(f"log times are int nanoseconds, got the float {t!r}")
    return int(t)


def _time_json(prefix: str) -> JsonTemplate:
    return JsonTemplate().text(prefix + '"timestamp":{"sec":').number("sec", 0, _SEC_INT).text(',"nsec":').number(
        "nsec", 0, 9
    ).text("}")


def _vec_json(t: JsonTemplate, key: str, names: str, col: str, dec: int, nd: int) -> JsonTemplate:
    t.text(f',"{key}":{{')
    for i, a in enumerate(names):
        t.text(("," if i else "") + f'"{a}":').number(f"{col}{i}", dec, nd)
    return t.text("}")


def _frame_transform_template(parent: str, child: str) -> JsonTemplate:
    t = _time_json("{")
    t.text(f',"parent_frame_id":{json_str(parent)},"child_frame_id":{json_str(child)}')
    _vec_json(t, "translation", "xyz", "p", _POS_DEC, _POS_INT)
    _vec_json(t, "rotation", "xyzw", "q", _QUAT_DEC, 1)
    return t.text("}")


def _pose_in_frame_template(frame: str) -> JsonTemplate:
    t = _time_json("{")
    t.text(f',"frame_id":{json_str(frame)},"pose":{{"position":{{')
    for i, a in enumerate("xyz"):
        t.text(("," if i else "") + f'"{a}":').number(f"p{i}", _POS_DEC, _POS_INT)
    t.text('},"orientation":{')
    for i, a in enumerate("xyzw"):
        t.text(("," if i else "") + f'"{a}":').number(f"q{i}", _QUAT_DEC, 1)
    return t.text("}}}")


def _cols(t_ns: np.ndarray, p: np.ndarray, q_xyzw: np.ndarray) -> list[dict[str, np.ndarray]]:
    """Formatted JSON number fields of K steps of M frames: p (K, M, 3) in n, q (K, M, 4) xyzw.

    Formatting every number of a block in one call is what makes the JSON topics cheap; the
    fields are shared by /tf and /<vehicle>/pose.
    """
    k, m = p.shape[:2]
    sec, nsec = time_fields(t_ns)
    # integer digits sized to the block (at most _SEC_INT, _POS_INT): fewer bytes to build and compress
    fs = format_fixed(sec, 0, fit_digits(sec, 0, _SEC_INT))
    fn = format_fixed(nsec, 0, 9)
    fp = format_fixed(p.reshape(-1), _POS_DEC, fit_digits(p, _POS_DEC, _POS_INT)).reshape(k, m, 3, -1)
    fq = format_fixed(q_xyzw.reshape(-1), _QUAT_DEC, 1).reshape(k, m, 4, -1)
    out = []
    for j in range(m):
        cols = {"sec": fs, "nsec": fn}
        for i in range(3):
            cols[f"p{i}"] = fp[:, j, i]
        for i in range(4):
            cols[f"q{i}"] = fq[:, j, i]
        out.append(cols)
    return out


def _wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    return np.concatenate([q[..., 1:4], q[..., :1]], axis=-1)


def _series_layout(n: int) -> CdrLayout:
    return CdrLayout().time("t").sequence_f64("v", n)


class _SeriesChannel:
    def __init__(self, cid: int, n: int) -> None:
        self.cid = cid
        self.n = n
        self.layout = _series_layout(n)


class McapLogWriter:
    """Incremental MCAP writer for the runtime and for simulations; a context manager.

    Args:
      path: the .mcap file to create.
      vehicle_names: N names; topic prefixes and frame ids (``/auv0/pose``, frame ``auv0``).
      ros2: write the ROS 2 variant (profile ``ros2``) instead of the foxglove JSON one.
      chunk_size: bytes of uncompressed messages after which a chunk is closed.
      flush_interval_s: the oldest unwritten message is at most this old (wall clock) before its chunk
        is closed and handed to the OS: a killed writer loses at most about this much.
      timer: run a daemon thread that enforces ``flush_interval_s`` when no writes come.
      metadata: run metadata (str -> str), stored as the MCAP metadata record ``run``.
      config: the run's configuration (JSON-able), attached as ``config.json``.
      hull_size: (length, radius) of the cylinder drawn for each vehicle, m.
      compression_level: zstd level.  fsync: also fsync on each flush.
      scene_period_s: how often (log time) the scene entities are repeated.
      gravity: m/s^2, for the specific force in the ROS 2 Imu messages of ``write_record``.
      viz_rate_hz: write the vehicles' viewing topics (/tf, /<vehicle>/pose, odom, imu) at most this often
        (log time); None writes every state. The lossless /hippojax topics always keep every state.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        vehicle_names: list[str],
        *,
        ros2: bool = False,
        chunk_size: int = 1 << 20,
        flush_interval_s: float = 1.0,
        timer: bool = True,
        metadata: dict[str, str] | None = None,
        config: dict[str, Any] | None = None,
        hull_size: tuple[float, float] = (0.35, 0.105),
        compression_level: int = 1,
        fsync: bool = False,
        scene_period_s: float = 1.0,
        gravity: float = 9.81,
        viz_rate_hz: float | None = None,
    ) -> None:
        names = [str(n) for n in vehicle_names]
        if len(set(names)) != len(names) or not names:
            raise ValueError(f"vehicle_names must be non-empty and unique, got {names}")
        self.vehicle_names = names
        self.ros2 = bool(ros2)
        self.flush_interval_s = float(flush_interval_s)
        self.hull_size = tuple(float(x) for x in hull_size)
        self.scene_period_ns = int(scene_period_s * _S)
        self.gravity = float(gravity)
        self._viz_period_ns = 0 if not viz_rate_hz else int(round(_S / float(viz_rate_hz)))
        self._viz_t0 = 0  # viewing messages fall on multiples of the period in log time
        self._viz_last: int | None = None
        self._lock = threading.RLock()
        self._file = McapFile(
            path,
            profile="ros2" if self.ros2 else "",
            library=_LIBRARY,
            chunk_size=chunk_size,
            compression_level=compression_level,
            fsync=fsync,
        )
        self.path = self._file.path
        self._schema_ids: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._series: dict[str, _SeriesChannel] = {}
        self._templates: dict[tuple, Any] = {}
        self._bodies: dict[str, Body] = {}
        self._spheres: dict[str, Sphere] = {}
        self._next_scene_ns: int | None = None
        self._n_nu: bool | None = None
        self._closed = False
        self._file.add_metadata("run", {str(k): str(v) for k, v in (metadata or {}).items()})
        self._file.add_metadata(
            "hippojax.frames",
            {"world": "z up: x east, y north, z down->up", "ned": "fixed world n: x north, y east, z down",
             "vehicles": "body b: x forward, y starboard, z down (SNAME)", "quaternions": "xyzw in messages"},
        )
        if config is not None:
            self._file.add_attachment("config.json", "application/json", json.dumps(config, indent=2).encode())
        self._timer_stop = threading.Event()
        self._timer: threading.Thread | None = None
        if timer:
            self._timer = threading.Thread(target=self._timer_loop, name="mcap-flush", daemon=True)
            self._timer.start()

    # -- plumbing ----------------------------------------------------------------------------------
    def _timer_loop(self) -> None:
        period = max(0.01, self.flush_interval_s / 5)
        while not self._timer_stop.wait(period):
            with self._lock:
                if not self._closed:
                    self._maybe_flush(margin=2 * period)

    def _maybe_flush(self, margin: float = 0.0) -> None:
        since = self._file.pending_since
        if since is not None and time.monotonic() - since >= self.flush_interval_s - margin:
            self._file.flush()

    def _schema(self, name: str) -> int:
        sid = self._schema_ids.get(name)
        if sid is None:
            if self.ros2 or name.startswith("hippojax_msgs/") or "/msg/" in name:
                sid = self._file.add_schema(name, "ros2msg", ROS2_MSGDEFS[name].encode())
            else:
                sid = self._file.add_schema(name, "jsonschema", foxglove_schema_bytes(name))
            self._schema_ids[name] = sid
        return sid

    def _channel(self, topic: str, schema: str, metadata: dict[str, str] | None = None,
                 transient_local: bool = False) -> int:
        cid = self._channels.get(topic)
        if cid is None:
            md = dict(metadata or {})
            is_cdr = self.ros2 or schema.startswith("hippojax_msgs/")
            if self.ros2:
                md["offered_qos_profiles"] = ros2_qos_profile(transient_local=transient_local)
            cid = self._file.add_channel(topic, "cdr" if is_cdr else "json", self._schema(schema), md)
            self._channels[topic] = cid
        return cid

    def _series_channel(self, topic: str, n: int, metadata: dict[str, str]) -> _SeriesChannel:
        ch = self._series.get(topic)
        if ch is None:
            ch = _SeriesChannel(self._channel(topic, SERIES_TYPE, metadata), n)
            self._series[topic] = ch
        elif ch.n != n:
            raise ValueError(f"{topic}: rows of {n} values, but the channel has {ch.n}")
        return ch

    def _emit(self, cid: int, t: np.ndarray, enc: JsonTemplate | CdrLayout, cols: dict[str, np.ndarray]) -> None:
        """K messages of one template, encoded straight into the chunk's message records."""
        k = t.shape[0]
        size = enc.size if isinstance(enc, CdrLayout) else enc.size(cols)
        self._file.add_encoded(cid, t, size, lambda out: enc.encode(k, cols, out=out))

    def _write_series_rows(self, ch: _SeriesChannel, t: np.ndarray, rows: np.ndarray) -> None:
        self._emit(ch.cid, t, ch.layout, {"t": t, "v": rows})

    def _template(self, key: tuple, build) -> Any:
        tpl = self._templates.get(key)
        if tpl is None:
            tpl = self._templates[key] = build()
        return tpl

    def _write_frames(self, t: np.ndarray, frames: list[tuple[str, np.ndarray, np.ndarray]],
                      fields: list[dict[str, np.ndarray]] | None = None) -> None:
        """ned -> child transforms; frames: (child, p (K,3) in n, q (K,4) wxyz); fields: preformatted JSON."""
        if self.ros2:
            def build():
                lay = CdrLayout().u32(len(frames))
                for i, (child, _, _) in enumerate(frames):
                    lay.time("t").string("ned").string(child).f64s(f"p{i}", 3).f64s(f"q{i}", 4)
                return lay
            lay = self._template(("tf", tuple(f[0] for f in frames)), build)
            cols: dict[str, np.ndarray] = {"t": t}
            for i, (_, p, q) in enumerate(frames):
                cols[f"p{i}"] = p
                cols[f"q{i}"] = _wxyz_to_xyzw(q)
            self._emit(self._channel("/tf", "tf2_msgs/msg/TFMessage"), t, lay, cols)
            return
        cid = self._channel("/tf", "foxglove.FrameTransform")
        if fields is None:
            p = np.stack([f[1] for f in frames], axis=1)
            q = np.stack([_wxyz_to_xyzw(f[2]) for f in frames], axis=1)
            fields = _cols(t, p, q)
        for (child, _, _), cols in zip(frames, fields):
            tpl = self._template(("ft", "ned", child), lambda c=child: _frame_transform_template("ned", c))
            self._emit(cid, t, tpl, cols)

    def _write_static(self, t: np.ndarray) -> None:
        """world -> ned and (foxglove) the scene entities at the times t (K,): t0 and every scene period."""
        k = t.shape[0]
        q = np.tile(WORLD_FROM_NED_XYZW, (k, 1))
        if self.ros2:
            lay = self._template(
                ("tf_static",),
                lambda: CdrLayout().u32(1).time("t").string("world").string("ned").f64s("p", 3).f64s("q", 4),
            )
            cid = self._channel("/tf_static", "tf2_msgs/msg/TFMessage", transient_local=True)
            self._emit(cid, t, lay, {"t": t, "p": np.zeros((k, 3)), "q": q})
            return
        tpl = self._template(("ft", "world", "ned"), lambda: _frame_transform_template("world", "ned"))
        cid = self._channel("/tf", "foxglove.FrameTransform")
        self._emit(cid, t, tpl, _cols(t, np.zeros((k, 1, 3)), q[:, None])[0])
        # the scene differs between times only in its stamps: serialise once, substitute the stamps
        marker = '"sec":4294967295,"nsec":999999999'
        text = json.dumps(self.scene_update(4294967295 * _S + 999999999), separators=(",", ":"))
        cid = self._channel("/scene", "foxglove.SceneUpdate")
        for ti in t.tolist():
            sec, nsec = divmod(ti, _S)
            self._file.add_message(cid, ti, text.replace(marker, f'"sec":{sec},"nsec":{nsec}').encode())

    def _static_until(self, t_end: int) -> None:
        if self._next_scene_ns is None or self._next_scene_ns > t_end:
            return
        n = (t_end - self._next_scene_ns) // self.scene_period_ns + 1
        t = self._next_scene_ns + np.arange(n, dtype=np.int64) * self.scene_period_ns
        self._write_static(t)
        self._next_scene_ns = int(t[-1]) + self.scene_period_ns

    def _start(self, t0: int) -> None:
        if self._next_scene_ns is None:
            self._next_scene_ns = t0

    def _after_write(self) -> None:
        self._maybe_flush()

    # -- scene ---------------------------------------------------------------------------------------
    def scene_update(self, t_ns: int) -> dict[str, Any]:
        """The foxglove.SceneUpdate dict for the hulls, bodies and spheres known now."""
        sec, nsec = divmod(int(t_ns), _S)
        stamp = {"sec": sec, "nsec": nsec}

        def color(kind: str) -> dict[str, float]:
            r, g, b, a = _COLORS.get(kind, (0.7, 0.7, 0.7, 0.3))
            return {"r": r, "g": g, "b": b, "a": a}

        def pose(p=(0.0, 0.0, 0.0), q=(0.0, 0.0, 0.0, 1.0)):
            return {"position": dict(zip("xyz", map(float, p))), "orientation": dict(zip("xyzw", map(float, q)))}

        def entity(frame: str, eid: str, meta: dict[str, str], **prims) -> dict[str, Any]:
            e = {"timestamp": stamp, "frame_id": frame, "id": eid, "lifetime": {"sec": 0, "nsec": 0},
                 "frame_locked": True, "metadata": [{"key": k, "value": v} for k, v in meta.items()]}
            for kind in ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models"):
                e[kind] = prims.get(kind, [])
            return e

        along_x = (0.0, math.sqrt(0.5), 0.0, math.sqrt(0.5))  # foxglove cylinders lie along z; hulls along x
        length, radius = self.hull_size
        ents = []
        for name in self.vehicle_names:
            ents.append(entity(name, f"hull/{name}", {"kind": "vehicle"}, cylinders=[{
                "pose": pose(q=along_x), "size": {"x": 2 * radius, "y": 2 * radius, "z": length},
                "bottom_scale": 1.0, "top_scale": 1.0, "color": color("vehicle")}]))
        for b in self._bodies.values():
            s = [float(x) for x in b.size]
            prim: dict[str, Any] = {"pose": pose(), "color": color("body")}
            if b.shape == "sphere":
                prim["size"] = {"x": 2 * s[0], "y": 2 * s[0], "z": 2 * s[0]}
                prims = {"spheres": [prim]}
            elif b.shape == "cylinder":  # size (radius, length), axis along the body's z
                prim.update(size={"x": 2 * s[0], "y": 2 * s[0], "z": s[1]}, bottom_scale=1.0, top_scale=1.0)
                prims = {"cylinders": [prim]}
            else:
                prim["size"] = dict(zip("xyz", (s + [s[-1]] * 3)[:3]))
                prims = {"cubes": [prim]}
            ents.append(entity(b.name, f"body/{b.name}", {"kind": "body", "shape": b.shape}, **prims))
        for s in self._spheres.values():
            moving = np.asarray(s.center).ndim == 2
            frame = f"sphere/{s.name}" if moving else "ned"
            center = (0.0, 0.0, 0.0) if moving else np.asarray(s.center, dtype=float)
            d = 2 * float(s.radius)
            ents.append(entity(frame, f"sphere/{s.name}", {"kind": s.kind}, spheres=[{
                "pose": pose(center), "size": {"x": d, "y": d, "z": d}, "color": color(s.kind)}]))
        return {"deletions": [], "entities": ents}

    # -- public API ----------------------------------------------------------------------------------
    def add_body(self, name: str, *, shape: str = "box", size: tuple[float, ...] = (0.1, 0.1, 0.1),
                 parent_vehicle: int = -1) -> None:
        """Declares a rigid body (arm link, gripper, carried object); poses follow with ``write_body``."""
        with self._lock:
            self._bodies[name] = Body(name, np.zeros((0, 3)), np.zeros((0, 4)), int(parent_vehicle), shape,
                                      tuple(float(x) for x in size))
            self._series_channel(
                f"/hippojax/body/{name}", 7,
                {"hippojax.kind": "body", "name": name, "shape": shape, "size": json.dumps(list(size)),
                 "parent_vehicle": str(int(parent_vehicle)), "columns": json.dumps(["x", "y", "z", "qw", "qx", "qy",
                                                                                     "qz"])},
            )

    def add_sphere(self, name: str, radius: float, *, kind: str = "obstacle", center: np.ndarray | None = None,
                   t_ns: int = 0) -> None:
        """Declares a sphere in n; a fixed one with ``center`` (3,) m, else a moving one (``write_sphere``)."""
        with self._lock:
            moving = center is None
            self._spheres[name] = Sphere(name, np.zeros((0, 3)) if moving else np.asarray(center, float),
                                         float(radius), kind)
            ch = self._series_channel(
                f"/hippojax/sphere/{name}", 3,
                {"hippojax.kind": "sphere", "name": name, "radius": repr(float(radius)), "sphere_kind": kind,
                 "fixed": "0" if moving else "1", "columns": json.dumps(["x", "y", "z"])},
            )
            if not moving:
                t = np.array([_ns(t_ns)], np.int64)
                self._write_series_rows(ch, t, np.asarray(center, np.float64).reshape(1, 3))
            self._after_write()

    def write_states(self, t_ns: np.ndarray, eta: np.ndarray, nu: np.ndarray | None = None,
                     imu_accel: np.ndarray | None = None) -> None:
        """K steps of every vehicle.

        t_ns: (K,) int ns.  eta: (K, N, 6) NED poses.  nu: (K, N, 6) body twists or None.
        imu_accel: (K, N, 3) specific force in b, m/s^2 (ROS 2 Imu only; Imu is written when nu is given).
        """
        t = np.asarray(t_ns)
        if t.dtype.kind not in "iu":
            raise TypeError(f"t_ns must be int nanoseconds, got dtype {t.dtype}")
        t = t.astype(np.int64).reshape(-1)
        eta = np.asarray(eta, np.float64)
        n = len(self.vehicle_names)
        k = t.shape[0]
        if eta.shape != (k, n, 6):
            raise ValueError(f"eta must be ({k}, {n}, 6), got {eta.shape}")
        if nu is not None:
            nu = np.asarray(nu, np.float64)
            if nu.shape != (k, n, 6):
                raise ValueError(f"nu must be ({k}, {n}, 6), got {nu.shape}")
        if not np.isfinite(eta).all():
            raise ValueError("eta has non-finite values")
        with self._lock:
            if self._closed:
                raise ValueError("the writer is closed")
            if self._n_nu is None:
                self._n_nu = nu is not None
            elif self._n_nu != (nu is not None):
                raise ValueError("nu must be given on every write_states call or on none")
            if k == 0:
                return
            self._start(int(t[0]))
            self._static_until(int(t[0]))
            names = json.dumps(self.vehicle_names)
            ch = self._series_channel("/hippojax/eta", 6 * n, {"hippojax.kind": "eta", "vehicles": names})
            self._write_series_rows(ch, t, eta.reshape(k, 6 * n))
            if nu is not None:
                ch = self._series_channel("/hippojax/nu", 6 * n, {"hippojax.kind": "nu", "vehicles": names})
                self._write_series_rows(ch, t, nu.reshape(k, 6 * n))
            t_last = int(t[-1])
            if self._viz_period_ns:
                # at most one viewing message per vehicle and period; the lossless topics above keep every step
                b = (t - self._viz_t0) // self._viz_period_ns
                keep = np.concatenate([[b[0] != self._viz_last], b[1:] != b[:-1]])
                self._viz_last = int(b[-1])
                t, eta, k = t[keep], eta[keep], int(keep.sum())
                nu = None if nu is None else nu[keep]
                imu_accel = None if imu_accel is None else imu_accel[keep]
            if k:
                self._write_vehicle_views(t, eta, nu, imu_accel)
            self._static_until(t_last)
            self._after_write()

    def _write_vehicle_views(self, t, eta, nu, imu_accel) -> None:
        """/tf and /<vehicle>/pose (and the ROS 2 odom and imu) of K steps."""
        q = quat_wxyz_from_euler(eta[..., 3:6])
        fields = None if self.ros2 else _cols(t, eta[..., :3], _wxyz_to_xyzw(q))
        self._write_frames(t, [(name, eta[:, i, :3], q[:, i]) for i, name in enumerate(self.vehicle_names)],
                           fields)
        for i, name in enumerate(self.vehicle_names):
            self._write_pose(t, name, eta[:, i, :3], q[:, i], None if nu is None else nu[:, i],
                             None if imu_accel is None else imu_accel[:, i], None if fields is None else fields[i])

    def write_state(self, t_ns: int, eta: np.ndarray, nu: np.ndarray | None = None) -> None:
        """One step: eta (N, 6) NED poses, nu (N, 6) body twists or None."""
        eta = np.asarray(eta, np.float64)[None]
        self.write_states(np.array([_ns(t_ns)], np.int64), eta, None if nu is None else np.asarray(nu)[None])

    def _write_pose(self, t, name, p, q_wxyz, nu, accel, fields) -> None:
        k = t.shape[0]
        qx = _wxyz_to_xyzw(q_wxyz)
        if not self.ros2:
            tpl = self._template(("pose", name), lambda: _pose_in_frame_template("ned"))
            self._emit(self._channel(f"/{name}/pose", "foxglove.PoseInFrame"), t, tpl, fields)
            return
        lay = self._template(("ps", name), lambda: CdrLayout().time("t").string("ned").f64s("p", 3).f64s("q", 4))
        cid = self._channel(f"/{name}/pose", "geometry_msgs/msg/PoseStamped")
        self._emit(cid, t, lay, {"t": t, "p": p, "q": qx})
        if nu is None:
            return
        lay = self._template(("odom", name), lambda: CdrLayout().time("t").string("ned").string(name)
                             .f64s("p", 3).f64s("q", 4).f64_const(np.zeros(36))
                             .f64s("v", 3).f64s("w", 3).f64_const(np.zeros(36)))
        cid = self._channel(f"/{name}/odom", "nav_msgs/msg/Odometry")
        self._emit(cid, t, lay, {"t": t, "p": p, "q": qx, "v": nu[:, :3], "w": nu[:, 3:]})
        unknown = np.zeros(9)
        unknown[0] = -1.0  # sensor_msgs/Imu: covariance[0] = -1 means "not provided"
        lay = self._template(("imu", name, accel is None), lambda: CdrLayout().time("t").string(name)
                             .f64s("q", 4).f64_const(np.zeros(9)).f64s("w", 3).f64_const(np.zeros(9))
                             .f64s("a", 3).f64_const(unknown if accel is None else np.zeros(9)))
        cid = self._channel(f"/{name}/imu", "sensor_msgs/msg/Imu")
        a = np.zeros((k, 3)) if accel is None else accel
        self._emit(cid, t, lay, {"t": t, "q": qx, "w": nu[:, 3:], "a": a})

    def write_series(self, name: str, t_ns, values, columns: list[str] | None = None) -> None:
        """A controller or estimator internal: t_ns int or (K,), values (k,) or (K, ...) rows."""
        t = np.asarray(t_ns)
        if t.dtype.kind not in "iu":
            raise TypeError(f"t_ns must be int nanoseconds, got dtype {t.dtype}")
        v = np.asarray(values)
        if t.ndim == 0:
            t, v = t.reshape(1), v[None]
        t = t.astype(np.int64)
        if v.shape[0] != t.shape[0]:
            raise ValueError(f"series {name!r}: {t.shape[0]} times but {v.shape[0]} rows")
        row_shape = v.shape[1:]
        rows = v.reshape(t.shape[0], -1).astype(np.float64)
        md = {"hippojax.kind": "series", "name": name, "shape": json.dumps(list(row_shape)), "dtype": v.dtype.str}
        if columns is not None:
            md["columns"] = json.dumps(list(columns))
        with self._lock:
            ch = self._series_channel(f"/hippojax/series/{name.strip('/')}", rows.shape[1], md)
            self._write_series_rows(ch, t, rows)
            self._after_write()

    def write_body(self, name: str, t_ns, position, quat_wxyz) -> None:
        """Poses of a declared body: t_ns int or (K,), position (3,)/(K, 3) in n, quat_wxyz (4,)/(K, 4)."""
        t = np.atleast_1d(np.asarray(t_ns)).astype(np.int64)
        p = np.asarray(position, np.float64).reshape(-1, 3)
        q = np.asarray(quat_wxyz, np.float64).reshape(-1, 4)
        with self._lock:
            if name not in self._bodies:
                raise KeyError(f"body {name!r} was not declared with add_body")
            self._start(int(t[0]))
            self._static_until(int(t[0]))
            self._write_series_rows(self._series[f"/hippojax/body/{name}"], t, np.concatenate([p, q], axis=1))
            self._write_frames(t, [(name, p, q)])
            self._after_write()

    def write_sphere(self, name: str, t_ns, center) -> None:
        """Centres of a declared moving sphere: t_ns int or (K,), center (3,)/(K, 3) in n, m."""
        t = np.atleast_1d(np.asarray(t_ns)).astype(np.int64)
        c = np.asarray(center, np.float64).reshape(-1, 3)
        with self._lock:
            if name not in self._spheres:
                raise KeyError(f"sphere {name!r} was not declared with add_sphere")
            self._start(int(t[0]))
            self._static_until(int(t[0]))
            self._write_series_rows(self._series[f"/hippojax/sphere/{name}"], t, c)
            self._write_frames(t, [(f"sphere/{name}", c, np.tile([1.0, 0.0, 0.0, 0.0], (t.shape[0], 1)))])
            self._after_write()

    def write_record(self, record: RunRecord, *, block_steps: int | None = None) -> None:
        """Writes a whole RunRecord, in blocks of time steps of about one chunk each."""
        if list(record.vehicle_names) != self.vehicle_names:
            raise ValueError(f"record vehicles {record.vehicle_names} != writer vehicles {self.vehicle_names}")
        T = record.n_steps
        for b in record.bodies:
            self.add_body(b.name, shape=b.shape, size=b.size, parent_vehicle=b.parent_vehicle)
        for s in record.spheres:
            c = np.asarray(s.center, np.float64)
            if c.ndim == 1:
                self.add_sphere(s.name, s.radius, kind=s.kind, center=c, t_ns=int(record.t_ns[0]) if T else 0)
            else:
                self.add_sphere(s.name, s.radius, kind=s.kind)
        accel = None
        if self.ros2 and record.nu is not None and T >= 2:
            accel = specific_force(record.t_ns, record.eta, record.nu, self.gravity)
        if block_steps is None:
            # large blocks: the per-call costs are paid per block; McapFile cuts them into chunks
            block_steps = 8192
        for k0 in range(0, T, block_steps):
            sl = slice(k0, min(T, k0 + block_steps))
            t = record.t_ns[sl]
            self.write_states(t, record.eta[sl], None if record.nu is None else record.nu[sl],
                              None if accel is None else accel[sl])
            for b in record.bodies:
                self.write_body(b.name, t, np.asarray(b.position)[sl], np.asarray(b.quat_wxyz)[sl])
            for s in record.spheres:
                if np.asarray(s.center).ndim == 2:
                    self.write_sphere(s.name, t, np.asarray(s.center)[sl])
            for name, v in record.series.items():
                self.write_series(name, t, np.asarray(v)[sl], record.series_columns.get(name))

    def flush(self) -> None:
        """Closes the open chunk now and hands it to the OS."""
        with self._lock:
            if not self._closed:
                self._file.flush()

    def close(self) -> None:
        """Writes the summary and closes the file; safe to call twice."""
        if self._timer is not None:
            self._timer_stop.set()
            self._timer.join()
            self._timer = None
        with self._lock:
            if not self._closed:
                self._closed = True
                self._file.finish()

    @property
    def message_count(self) -> int:
        return self._file.message_count

    def __enter__(self) -> McapLogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def specific_force(t_ns: np.ndarray, eta: np.ndarray, nu: np.ndarray, gravity: float = 9.81) -> np.ndarray:
    """What an accelerometer in b reads: f_b = dv_b/dt + w_b x v_b - R^T [0, 0, g], (T, N, 3) m/s^2.

    dv_b/dt by finite differences of nu over t (np.gradient, second order inside).
    """
    t = np.asarray(t_ns, np.float64) * 1e-9
    v, w = nu[..., :3], nu[..., 3:6]
    dv = np.gradient(v, t, axis=0)
    phi, theta = eta[..., 3], eta[..., 4]
    # third row of R (n from b), i.e. R^T [0, 0, 1] = [-s_theta, c_theta s_phi, c_theta c_phi]
    down_b = np.stack([-np.sin(theta), np.cos(theta) * np.sin(phi), np.cos(theta) * np.cos(phi)], axis=-1)
    return dv + np.cross(w, v) - gravity * down_b


def write_run(
    path: str | os.PathLike,
    record: RunRecord,
    *,
    ros2: bool = False,
    chunk_size: int = 1 << 20,
    compression_level: int = 1,
    hull_size: tuple[float, float] = (0.35, 0.105),
    scene_period_s: float = 1.0,
    fsync: bool = False,
    viz_rate_hz: float | None = None,
) -> Path:
    """Writes one scenario of a run to an MCAP file (foxglove JSON topics, or ROS 2 with ``ros2=True``).

    The lossless ``/hippojax/*`` topics carry every array of ``record`` exactly; ``read_run`` gives it back.
    Returns the path written.
    """
    with McapLogWriter(
        path,
        record.vehicle_names,
        ros2=ros2,
        chunk_size=chunk_size,
        timer=False,
        metadata=record.metadata,
        config=record.config,
        hull_size=hull_size,
        compression_level=compression_level,
        fsync=fsync,
        scene_period_s=scene_period_s,
        viz_rate_hz=viz_rate_hz,
    ) as w:
        w.write_record(record)
    return Path(path)
