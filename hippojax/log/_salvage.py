"""Rescue an MCAP file cut short (a killed writer, a full disk): ``salvage(in_path, out_path)``.

A file without its summary cannot be opened by indexed readers. This reads it linearly
(``mcap.stream_reader.StreamReader``), keeps every record up to the last complete chunk, and
writes them with the mcap library's own writer into a new file with a summary, chunk indexes and
statistics. The header profile, schemas, channels (with their metadata), metadata records and
attachments are copied as they are; message times, sequence numbers and bytes are unchanged.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from mcap.records import Attachment, Channel, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from hippojax.log._reader import McapReadError, _check_magic

__all__ = ["salvage"]


def salvage(in_path: str | os.PathLike, out_path: str | os.PathLike, *, chunk_size: int = 1 << 20) -> dict[str, Any]:
    """Copies what is readable of ``in_path`` into a new, indexed ``out_path``.

    Returns counts: ``messages``, ``per_topic`` {topic: n}, ``schemas``, ``channels``, ``metadata``,
    ``attachments``, ``complete`` (the input had its footer), ``error`` (what stopped the read, or
    None), ``first_log_time_ns`` and ``last_log_time_ns`` (None without messages).
    Raises McapReadError when ``in_path`` is missing or not an MCAP file.
    """
    src, dst = Path(in_path), Path(out_path)
    if not src.is_file():
        raise McapReadError(f"{src}: no such file")
    if src.resolve() == dst.resolve():
        raise McapReadError(f"{src}: the output must be another file")
    _check_magic(src)
    counts: dict[str, Any] = {"messages": 0, "per_topic": {}, "schemas": 0, "channels": 0, "metadata": 0,
                              "attachments": 0, "complete": False, "error": None,
                              "first_log_time_ns": None, "last_log_time_ns": None}
    schema_map: dict[int, int] = {}
    channel_map: dict[int, int] = {}
    topics: dict[int, str] = {}
    pending_schemas: dict[int, Schema] = {}
    writer: Writer | None = None
    with open(src, "rb") as fin, open(dst, "wb") as fout:

        def start(profile: str = "") -> Writer:
            w = Writer(fout, chunk_size=chunk_size, compression=CompressionType.ZSTD)
            w.start(profile=profile, library="hippojax.log.salvage")
            return w

        records = iter(StreamReader(fin, validate_crcs=True).records)
        while True:
            # any error of the reader (torn record, bad CRC, zstd data corruption) ends the readable part;
            # errors of the writer below are real and propagate
            try:
                rec = next(records)
            except StopIteration:
                break
            except Exception as e:  # noqa: BLE001
                counts["error"] = f"{type(e).__name__}: {e}".strip()
                break
            if isinstance(rec, Header):
                if writer is None:
                    writer = start(rec.profile)
                continue
            if writer is None:
                writer = start()
            if isinstance(rec, Schema):
                if rec.id not in schema_map and rec.id != 0:
                    pending_schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                if rec.id in channel_map:
                    continue
                sid = 0
                if rec.schema_id:
                    if rec.schema_id not in schema_map:
                        s = pending_schemas[rec.schema_id]
                        schema_map[rec.schema_id] = writer.register_schema(s.name, s.encoding, s.data)
                        counts["schemas"] += 1
                    sid = schema_map[rec.schema_id]
                channel_map[rec.id] = writer.register_channel(rec.topic, rec.message_encoding, sid,
                                                              dict(rec.metadata))
                topics[rec.id] = rec.topic
                counts["channels"] += 1
            elif isinstance(rec, Message):
                if rec.channel_id not in channel_map:
                    continue  # a message before its channel: not valid MCAP, nothing to attach it to
                writer.add_message(channel_map[rec.channel_id], rec.log_time, rec.data, rec.publish_time,
                                   rec.sequence)
                counts["messages"] += 1
                topic = topics[rec.channel_id]
                counts["per_topic"][topic] = counts["per_topic"].get(topic, 0) + 1
                first = counts["first_log_time_ns"]
                counts["first_log_time_ns"] = rec.log_time if first is None else min(first, rec.log_time)
                last = counts["last_log_time_ns"]
                counts["last_log_time_ns"] = rec.log_time if last is None else max(last, rec.log_time)
            elif isinstance(rec, Metadata):
                writer.add_metadata(rec.name, dict(rec.metadata))
                counts["metadata"] += 1
            elif isinstance(rec, Attachment):
                writer.add_attachment(rec.create_time, rec.log_time, rec.name, rec.media_type, rec.data)
                counts["attachments"] += 1
            elif isinstance(rec, Footer):
                counts["complete"] = True
        if writer is None:
            writer = start()
        writer.finish()
    return counts
