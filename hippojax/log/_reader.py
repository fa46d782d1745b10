"""Reading hippojax MCAP files back into NumPy: ``read_topics`` (any topic) and ``read_run`` (a RunRecord).

Both read a finished file through its summary and chunk indexes, and a file still being written
or cut short (no summary) by a linear pass over its complete chunks, stopping quietly at the torn
tail: that is how a viewer follows a live run.

Decoding: ``hippojax_msgs/msg/Series`` (CDR) is decoded for a whole channel at once with NumPy;
JSON messages with ``json.loads`` and flattened to dotted keys (``translation.x``); other ROS 2
messages with mcap-ros2-support's decoder (a test dependency, imported only when needed).
"""

from __future__ import annotations

import json
import os
import struct
from collections import defaultdict
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader, make_reader
from mcap.records import Channel, Message, Schema

from hippojax.log._mcapfile import MAGIC
from hippojax.log._record import Body, RunRecord, Sphere
from hippojax.log._schemas import SERIES_TYPE

__all__ = ["read_topics", "read_run", "McapReadError", "iter_messages", "has_summary"]

# what a cut-short file raises at its tail, besides mcap's own errors
_TAIL_ERRORS = (McapError, EOFError, struct.error, ValueError, OSError)


class McapReadError(ValueError):
    """The file is missing, not an MCAP file, or unreadable."""


def _check_magic(path: Path) -> None:
    if not path.is_file():
        raise McapReadError(f"{path}: no such file")
    with open(path, "rb") as f:
        head = f.read(len(MAGIC))
        op = f.read(1)
    if head != MAGIC:
        raise McapReadError(f"{path}: not an MCAP file (bad magic {head[:8]!r})")
    if op != b"\x01":  # the first record of every MCAP file is its Header
        raise McapReadError(f"{path}: corrupt MCAP file (no header record after the magic)")


def has_summary(path: str | os.PathLike) -> bool:
    """True when the file ends with a footer and magic (it was finished)."""
    p = Path(path)
    _check_magic(p)
    with open(p, "rb") as f:
        f.seek(0, os.SEEK_END)
        size = f.tell()
        if size < 2 * len(MAGIC) + 29:
            return False
        f.seek(size - len(MAGIC))
        return f.read(len(MAGIC)) == MAGIC


def iter_messages(path: str | os.PathLike, topics: list[str] | None = None
                  ) -> Iterator[tuple[Schema | None, Channel, Message]]:
    """(schema, channel, message) of every readable message, in log-time order when indexed."""
    p = Path(path)
    if has_summary(p):
        with open(p, "rb") as f:
            n = 0
            try:
                for item in make_reader(f).iter_messages(topics=topics):
                    n += 1
                    yield item
                return
            except Exception:  # noqa: BLE001 - a damaged summary or chunk
                if n:  # what came so far was good; a linear pass would repeat it
                    return
    with open(p, "rb") as f:
        reader = NonSeekingReader(f, validate_crcs=True)
        it = reader.iter_messages(topics=topics, log_time_order=False)
        while True:
            try:
                item = next(it)
            except StopIteration:
                return
            except Exception:  # noqa: BLE001 - any reader error marks the torn tail (zstd, CRC, short read)
                return
            yield item


def _flatten(prefix: str, obj: Any, out: dict[str, Any]) -> None:
    if isinstance(obj, dict):
        for k, v in obj.items():
            _flatten(f"{prefix}.{k}" if prefix else str(k), v, out)
    elif hasattr(obj, "__slots__") and not isinstance(obj, (str, bytes)):
        for k in obj.__slots__:
            _flatten(f"{prefix}.{k}" if prefix else k, getattr(obj, k), out)
    elif isinstance(obj, (list, tuple)) and obj and not all(isinstance(x, (int, float, bool)) for x in obj):
        out[prefix] = obj
    else:
        out[prefix] = obj


def _to_array(values: list[Any]) -> np.ndarray:
    try:
        a = np.asarray(values)
        if a.dtype.kind in "biufU":
            return a
    except ValueError:
        pass
    a = np.empty(len(values), dtype=object)
    a[:] = values
    return a


def _decode_series(datas: list[bytes], log_times: list[int]) -> dict[str, np.ndarray]:
    lengths = {len(d) for d in datas}
    out: dict[str, np.ndarray] = {"log_time_ns": np.asarray(log_times, np.int64)}
    if len(lengths) == 1:
        L = lengths.pop()
        raw = np.frombuffer(b"".join(datas), dtype=np.uint8).reshape(len(datas), L)
        sec = raw[:, 4:8].copy().view("<i4")[:, 0].astype(np.int64)
        nsec = raw[:, 8:12].copy().view("<u4")[:, 0].astype(np.int64)
        n = int(raw[0, 12:16].copy().view("<u4")[0])
        values = raw[:, 20 : 20 + 8 * n].copy().view("<f8") if n else np.zeros((len(datas), 0))
    else:  # rows of varying length (not written by hippojax): decode one by one, pad with NaN
        rows, sec_l, nsec_l = [], [], []
        for d in datas:
            s, ns, n = struct.unpack_from("<iII", d, 4)
            sec_l.append(s)
            nsec_l.append(ns)
            rows.append(np.frombuffer(d, "<f8", count=n, offset=20) if n else np.zeros(0))
        width = max(r.shape[0] for r in rows)
        values = np.full((len(rows), width), np.nan)
        for i, r in enumerate(rows):
            values[i, : r.shape[0]] = r
        sec, nsec = np.asarray(sec_l, np.int64), np.asarray(nsec_l, np.int64)
    out["stamp_ns"] = sec * 1_000_000_000 + nsec
    out["values"] = values
    return out


def read_topics(path: str | os.PathLike, topics: list[str] | None = None) -> dict[str, dict[str, np.ndarray]]:
    """NumPy arrays per topic: ``{topic: {"log_time_ns": (M,), field: (M, ...)}}``.

    Fields are dotted paths of the decoded message (``translation.x``, ``pose.pose.position.x``);
    Series topics give ``stamp_ns`` and ``values`` (M, n). Lists of objects become object arrays.
    """
    raw: dict[str, list[tuple[int, bytes]]] = defaultdict(list)
    kinds: dict[str, tuple[Schema | None, Channel]] = {}
    for schema, channel, message in iter_messages(path, topics):
        raw[channel.topic].append((message.log_time, message.data))
        kinds.setdefault(channel.topic, (schema, channel))
    out: dict[str, dict[str, np.ndarray]] = {}
    ros2_decoders: dict[int, Any] = {}
    for topic, msgs in raw.items():
        schema, channel = kinds[topic]
        log_times = [t for t, _ in msgs]
        datas = [d for _, d in msgs]
        if schema is not None and schema.name == SERIES_TYPE and channel.message_encoding == "cdr":
            out[topic] = _decode_series(datas, log_times)
            continue
        if channel.message_encoding == "json":
            objs = [json.loads(d) for d in datas]
        elif channel.message_encoding == "cdr" and schema is not None:
            dec = ros2_decoders.get(schema.id)
            if dec is None:
                try:
                    from mcap_ros2.decoder import DecoderFactory
                except ImportError as e:
                    raise McapReadError("decoding ROS 2 messages needs the mcap-ros2-support package") from e
                dec = ros2_decoders[schema.id] = DecoderFactory().decoder_for("cdr", schema)
            objs = [dec(d) for d in datas]
        else:
            out[topic] = {"log_time_ns": np.asarray(log_times, np.int64), "data": _to_array(datas)}
            continue
        fields: dict[str, list[Any]] = defaultdict(list)
        for o in objs:
            flat: dict[str, Any] = {}
            _flatten("", o, flat)
            for k, v in flat.items():
                fields[k].append(v)
        res = {"log_time_ns": np.asarray(log_times, np.int64)}
        for k, v in fields.items():
            if len(v) == len(objs):
                res[k] = _to_array(v)
        out[topic] = res
    return out


def _hold(t_src: np.ndarray, v: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Zero-order hold of rows v at times t_src onto times t (NaN before the first row)."""
    if t_src.shape == t.shape and np.array_equal(t_src, t):
        return v
    idx = np.searchsorted(t_src, t, side="right") - 1
    out = v[np.clip(idx, 0, None)].astype(np.float64, copy=True)
    out[idx < 0] = np.nan
    return out


def read_run(path: str | os.PathLike) -> RunRecord:
    """The RunRecord in a hippojax MCAP file, from its lossless ``/hippojax/*`` topics.

    Bodies, moving spheres and series logged at other times than the vehicles are sampled onto the
    vehicles' times by zero-order hold (a file from ``write_run`` needs none of that).
    """
    p = Path(path)
    raw: dict[str, list[tuple[int, bytes]]] = defaultdict(list)
    channels: dict[str, Channel] = {}
    for _, channel, message in iter_messages(p):
        if channel.topic.startswith("/hippojax/"):
            raw[channel.topic].append((message.log_time, message.data))
            channels[channel.topic] = channel
    if "/hippojax/eta" not in raw:
        raise McapReadError(f"{p}: no /hippojax/eta topic: not a hippojax run (or nothing readable in it)")
    dec = {topic: _decode_series([d for _, d in m], [t for t, _ in m]) for topic, m in raw.items()}
    eta_md = channels["/hippojax/eta"].metadata
    names = json.loads(eta_md["vehicles"])
    eta_d = dec["/hippojax/eta"]
    order = np.argsort(eta_d["stamp_ns"], kind="stable")
    t = eta_d["stamp_ns"][order]
    T, N = t.shape[0], len(names)

    def rows(topic: str) -> tuple[np.ndarray, np.ndarray]:
        d = dec[topic]
        o = np.argsort(d["stamp_ns"], kind="stable")
        return d["stamp_ns"][o], d["values"][o]

    eta = eta_d["values"][order].reshape(T, N, 6)
    nu = None
    if "/hippojax/nu" in dec:
        ts, v = rows("/hippojax/nu")
        nu = _hold(ts, v, t).reshape(T, N, 6)
    bodies, spheres, series, columns = [], [], {}, {}
    metadata: dict[str, str] = {}
    config: dict[str, Any] = {}
    for topic, ch in channels.items():
        md = ch.metadata
        kind = md.get("hippojax.kind")
        if kind == "body":
            ts, v = rows(topic)
            v = _hold(ts, v, t)
            bodies.append(Body(md["name"], v[:, :3], v[:, 3:7], int(md.get("parent_vehicle", "-1")),
                               md.get("shape", "box"), tuple(json.loads(md.get("size", "[]")))))
        elif kind == "sphere":
            ts, v = rows(topic)
            center = v[0].copy() if md.get("fixed") == "1" else _hold(ts, v, t)
            spheres.append(Sphere(md["name"], center, float(md["radius"]), md.get("sphere_kind", "obstacle")))
        elif kind == "series":
            ts, v = rows(topic)
            v = _hold(ts, v, t)
            arr = v.reshape((T, *json.loads(md["shape"]))) if "shape" in md else v
            if "dtype" in md:
                arr = arr.astype(np.dtype(md["dtype"]))
            series[md["name"]] = arr
            if "columns" in md:
                columns[md["name"]] = json.loads(md["columns"])
    with open(p, "rb") as f:
        reader = NonSeekingReader(f) if not has_summary(p) else make_reader(f)
        try:
            for m in reader.iter_metadata():
                if m.name == "run":
                    metadata = dict(m.metadata)
        except _TAIL_ERRORS:
            pass
    with open(p, "rb") as f:
        reader = NonSeekingReader(f) if not has_summary(p) else make_reader(f)
        try:
            for a in reader.iter_attachments():
                if a.name == "config.json":
                    config = json.loads(a.data)
        except _TAIL_ERRORS:
            pass
    return RunRecord(t_ns=t, vehicle_names=names, eta=eta, nu=nu, bodies=bodies, spheres=spheres, series=series,
                     series_columns=columns, metadata=metadata, config=config)
