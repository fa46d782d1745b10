"""A small, fast MCAP writer: vectorised message blocks, zstd chunks, flush on demand.

Why not ``mcap.writer.Writer`` for everything: it costs about 5 us of Python per message, and a
5-vehicle, 10-minute run at 50 Hz is 300k+ messages, several times the simulation's own wall time.
Here a block of K fixed-length messages on one channel becomes one NumPy structured array
(record header + payload) and one slice of the message index, so the cost is per block.

File layout (MCAP spec, https://mcap.dev/spec): magic, Header, then Schema/Channel/Metadata/
Attachment records written straight to the data section as they arrive (so a file cut short still
has them), Chunks each followed by their MessageIndex records, DataEnd, the summary section
(schemas, channels, statistics, chunk/attachment/metadata indexes), summary offsets, Footer, magic.
The non-hot records are serialised with ``mcap.records`` classes; only Message and MessageIndex
records, the hot ones, are packed here.

Inside a chunk, messages are grouped by channel, each group in time order; MCAP does not require a
chunk's records to be in log-time order across channels (indexed readers sort with the message
indexes), and grouping similar messages compresses better.

Messages are encoded in place into their records (``add_encoded``); a chunk is a list of views of
those records, streamed through zstd and the CRC without being joined. Compression, CRCs and file
writes run on one I/O thread, in submission order, so that zstd and zlib (which release the GIL)
overlap with the encoding and the simulation; ``flush`` waits for it.
"""

from __future__ import annotations

import functools
import os
import queue
import struct
import threading
import time
import zlib
from collections import defaultdict
from pathlib import Path

import numpy as np
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

__all__ = ["McapFile", "MAGIC"]

MAGIC = b"\x89MCAP0\r\n"
# opcode u8, record length u64, channel id u16, sequence u32, log time u64, publish time u64
_MSG_HEADER = struct.Struct("<BQHIQQ")
_MSG_HEADER_LEN = _MSG_HEADER.size  # 31
_MSG_FIXED = _MSG_HEADER_LEN - 9  # bytes of a Message record's body before its data


@functools.lru_cache(maxsize=256)
def _message_dtype(payload_len: int) -> np.dtype:
    # numpy structured dtypes are packed (no alignment padding) unless align=True: exactly MCAP's layout
    return np.dtype(
        [
            ("op", "u1"),
            ("len", "<u8"),
            ("ch", "<u2"),
            ("seq", "<u4"),
            ("log", "<u8"),
            ("pub", "<u8"),
            ("data", "u1", (payload_len,)),
        ]
    )


class McapFile:
    """Writes one MCAP file. Not thread-safe: the caller serialises access.

    Args:
      path: output file (created or truncated).
      profile: the MCAP header profile ("" or "ros2").
      library: the writer's name for the header.
      chunk_size: close the open chunk once its uncompressed records reach this many bytes.
      compression_level: zstd level of the chunks.
      fsync: also ``os.fsync`` after each chunk (survives power loss, not only a killed process).
    """

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        profile: str = "",
        library: str = "hippojax",
        chunk_size: int = 1 << 20,
        compression_level: int = 1,
        fsync: bool = False,
        io_thread: bool = True,
    ) -> None:
        self.path = Path(path)
        self._f = open(self.path, "wb")  # noqa: SIM115 - closed in finish()/close()
        self._pos = 0
        self._chunk_size = int(chunk_size)
        self._zstd = zstandard.ZstdCompressor(level=compression_level)
        self._fsync = fsync
        self._rb = RecordBuilder()
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._seq: dict[int, int] = defaultdict(int)
        self._counts: dict[int, int] = defaultdict(int)
        self._n_messages = 0
        self._t_min: int | None = None
        self._t_max = 0
        self._chunk_indexes: list[ChunkIndex] = []
        self._attachment_indexes: list[AttachmentIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._reset_chunk()
        self.pending_since: float | None = None  # time.monotonic() of the oldest message not yet in a written chunk
        self.finished = False
        self._write_raw(MAGIC)
        self._write_record(Header(profile=profile, library=library))
        self._error: BaseException | None = None
        self._queue: queue.Queue | None = None
        self._worker: threading.Thread | None = None
        if io_thread:
            # compression, CRCs and file writes run here, beside the encoding (zstd releases the GIL)
            self._queue = queue.Queue(maxsize=4)
            self._worker = threading.Thread(target=self._work, name="mcap-io", daemon=True)
            self._worker.start()

    # -- the I/O worker: every file write goes through _io, in submission order ------------------
    def _work(self) -> None:
        while True:
            fn = self._queue.get()
            try:
                if fn is None:
                    return
                if self._error is None:
                    fn()
            except BaseException as e:  # noqa: BLE001 - handed to the caller on its next call
                self._error = e
            finally:
                self._queue.task_done()

    def _io(self, fn) -> None:
        if self._error is not None:
            raise self._error
        if self._queue is None:
            fn()
        else:
            self._queue.put(fn)

    def _drain(self) -> None:
        if self._queue is not None:
            self._queue.join()
        if self._error is not None:
            raise self._error

    # -- low level -------------------------------------------------------------------------------
    def _write_raw(self, data: bytes | bytearray | memoryview) -> None:
        self._f.write(data)
        self._pos += len(data)

    def _write_record(self, record) -> tuple[int, int]:
        offset = self._pos
        record.write(self._rb)
        data = self._rb.end()
        self._write_raw(data)
        return offset, len(data)

    def _reset_chunk(self) -> None:
        self._parts: list[bytes] = []
        self._chunk_len = 0
        # channel id -> list of (log times, offsets in the uncompressed chunk) blocks
        self._index: dict[int, list[tuple[np.ndarray, np.ndarray]]] = defaultdict(list)
        self._chunk_t0: int | None = None
        self._chunk_t1 = 0

    # -- definitions -----------------------------------------------------------------------------
    def add_schema(self, name: str, encoding: str, data: bytes) -> int:
        sid = len(self._schemas) + 1
        schema = Schema(id=sid, name=name, encoding=encoding, data=data)
        self._schemas[sid] = schema
        self._io(lambda: self._write_record(schema))
        return sid

    def add_channel(
        self, topic: str, message_encoding: str, schema_id: int, metadata: dict[str, str] | None = None
    ) -> int:
        cid = len(self._channels) + 1
        channel = Channel(
            id=cid, topic=topic, message_encoding=message_encoding, schema_id=schema_id, metadata=dict(metadata or {})
        )
        self._channels[cid] = channel
        self._io(lambda: self._write_record(channel))
        return cid

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        record = Metadata(name=name, metadata=dict(data))

        def write() -> None:
            offset, length = self._write_record(record)
            self._metadata_indexes.append(MetadataIndex(offset=offset, length=length, name=name))

        self._io(write)

    def add_attachment(self, name: str, media_type: str, data: bytes, log_time: int = 0, create_time: int = 0) -> None:
        att = Attachment(create_time=create_time, log_time=log_time, name=name, media_type=media_type, data=data)
        self._io(lambda: self._write_attachment(att))

    def _write_attachment(self, att: Attachment) -> None:
        offset, length = self._write_record(att)
        create_time, log_time, name, media_type = att.create_time, att.log_time, att.name, att.media_type
        data = att.data
        self._attachment_indexes.append(
            AttachmentIndex(
                offset=offset,
                length=length,
                create_time=create_time,
                log_time=log_time,
                data_size=len(data),
                name=name,
                media_type=media_type,
            )
        )

    # -- messages --------------------------------------------------------------------------------
    def _note_times(self, t_min: int, t_max: int, n: int, channel_id: int) -> None:
        self._t_min = t_min if self._t_min is None else min(self._t_min, t_min)
        self._t_max = max(self._t_max, t_max)
        self._chunk_t0 = t_min if self._chunk_t0 is None else min(self._chunk_t0, t_min)
        self._chunk_t1 = max(self._chunk_t1, t_max)
        self._counts[channel_id] += n
        self._n_messages += n
        if self.pending_since is None:
            self.pending_since = time.monotonic()

    def add_messages(self, channel_id: int, log_times: np.ndarray, payloads: np.ndarray) -> None:
        """Adds K messages of one fixed length on one channel, split over chunks of ``chunk_size``.

        log_times: (K,) int64 ns, non-decreasing.  payloads: (K, L) uint8, one row per message.
        """
        k = int(np.shape(log_times)[0])
        if payloads.ndim != 2 or payloads.shape[0] != k or payloads.dtype != np.uint8:
            raise ValueError(f"payloads must be ({k}, L) uint8, got {payloads.shape} {payloads.dtype}")
        self.add_encoded(channel_id, log_times, payloads.shape[1], lambda out: out.__setitem__(Ellipsis, payloads))

    def add_encoded(self, channel_id: int, log_times: np.ndarray, length: int, fill) -> None:
        """Like ``add_messages``, with the payloads written in place: ``fill(out)`` fills the (K, length)
        uint8 view of the message records' data (strided), so no payload array is built and copied."""
        log_times = np.asarray(log_times, dtype=np.int64)
        k = int(log_times.shape[0])
        if k == 0:
            return
        rec = np.empty(k, dtype=_message_dtype(length))
        rec["op"] = int(Opcode.MESSAGE)
        rec["len"] = _MSG_FIXED + length
        rec["ch"] = channel_id
        seq0 = self._seq[channel_id]
        rec["seq"] = (seq0 + np.arange(k, dtype=np.int64)) & 0xFFFFFFFF
        self._seq[channel_id] = seq0 + k
        rec["log"] = log_times
        rec["pub"] = log_times
        fill(rec["data"])
        size = rec.dtype.itemsize
        # the records' bytes, viewed (not copied): the chunk is assembled once, on the I/O thread
        raw = rec.view(np.uint8)
        i = 0
        while i < k:
            room = max(1, (self._chunk_size - self._chunk_len) // size)
            j = min(k, i + room)
            offsets = np.arange(self._chunk_len, self._chunk_len + (j - i) * size, size, dtype=np.uint64)
            self._index[channel_id].append((log_times[i:j], offsets))
            self._parts.append(raw[i * size : j * size])
            self._chunk_len += (j - i) * size
            self._note_times(int(log_times[i:j].min()), int(log_times[i:j].max()), j - i, channel_id)
            if self._chunk_len >= self._chunk_size:
                self._close_chunk()
            i = j

    def add_message(self, channel_id: int, log_time: int, data: bytes) -> None:
        """Adds one message of any length."""
        log_time = int(log_time)
        seq = self._seq[channel_id] & 0xFFFFFFFF
        self._seq[channel_id] += 1
        offset = self._chunk_len
        rec = _MSG_HEADER.pack(int(Opcode.MESSAGE), _MSG_FIXED + len(data), channel_id, seq, log_time, log_time) + data
        self._index[channel_id].append((np.array([log_time], np.int64), np.array([offset], np.uint64)))
        self._parts.append(rec)
        self._chunk_len += len(rec)
        self._note_times(log_time, log_time, 1, channel_id)
        if self._chunk_len >= self._chunk_size:
            self._close_chunk()

    def flush(self) -> None:
        """Closes the open chunk (if any), writes it with its message indexes, and hands it to the OS.

        Waits for the I/O worker: when this returns, everything added so far is in the OS's hands.
        """
        self._close_chunk()
        self._drain()
        self._f.flush()
        if self._fsync:
            os.fsync(self._f.fileno())
        self.pending_since = None

    def _close_chunk(self) -> None:
        """Hands the open chunk to the I/O worker (``pending_since`` stays until ``flush``)."""
        if not self._chunk_len:
            return
        parts = self._parts
        index, t0, t1 = self._index, int(self._chunk_t0 or 0), int(self._chunk_t1)
        self._reset_chunk()
        self._io(lambda: self._write_chunk(parts, index, t0, t1))

    def _write_chunk(self, parts: list, index: dict, t0: int, t1: int) -> None:
        # the parts (bytes and uint8 views of message records) go straight through zstd's streaming
        # compressor and the CRC, without joining them: both release the GIL, so the encoding and the
        # simulation keep running on the other threads meanwhile
        size = sum(len(p) if isinstance(p, bytes) else p.nbytes for p in parts)
        cobj = self._zstd.compressobj(size=size)
        out = [cobj.compress(p) for p in parts]
        out.append(cobj.flush())
        compressed = b"".join(out)
        crc = 0
        for p in parts:
            crc = zlib.crc32(p, crc)
        chunk = Chunk(
            compression="zstd",
            data=compressed,
            message_start_time=t0,
            message_end_time=t1,
            uncompressed_crc=crc,
            uncompressed_size=size,
        )
        chunk_start, chunk_length = self._write_record(chunk)
        index_offsets: dict[int, int] = {}
        index_start = self._pos
        for cid in sorted(index):
            blocks = index[cid]
            times = np.concatenate([b[0] for b in blocks]).astype(np.uint64)
            offsets = np.concatenate([b[1] for b in blocks])
            order = np.argsort(times, kind="stable")
            pairs = np.stack([times[order], offsets[order]], axis=1).astype("<u8")
            body = pairs.tobytes()
            index_offsets[cid] = self._pos
            self._write_raw(struct.pack("<BQHI", int(Opcode.MESSAGE_INDEX), 2 + 4 + len(body), cid, len(body)) + body)
        self._chunk_indexes.append(
            ChunkIndex(
                message_start_time=chunk.message_start_time,
                message_end_time=chunk.message_end_time,
                chunk_start_offset=chunk_start,
                chunk_length=chunk_length,
                message_index_offsets=index_offsets,
                message_index_length=self._pos - index_start,
                compression="zstd",
                compressed_size=len(compressed),
                uncompressed_size=size,
            )
        )

    # -- end -------------------------------------------------------------------------------------
    @property
    def message_count(self) -> int:
        return self._n_messages

    def finish(self) -> None:
        """Writes the last chunk, the summary and the footer, and closes the file."""
        if self.finished:
            return
        self._close_chunk()
        self._io(self._write_summary)
        if self._queue is not None:
            self._queue.put(None)
            self._worker.join()
            self._queue = None
        self.finished = True
        self._f.close()
        if self._error is not None:
            raise self._error

    def _write_summary(self) -> None:
        self._write_record(DataEnd(data_section_crc=0))
        summary_start = self._pos
        rb = RecordBuilder()
        offsets: list[SummaryOffset] = []

        def group(opcode: Opcode, records) -> None:
            start = rb.count
            for r in records:
                r.write(rb)
            if rb.count > start:
                offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + start,
                                             group_length=rb.count - start))

        stats = Statistics(
            message_count=self._n_messages,
            schema_count=len(self._schemas),
            channel_count=len(self._channels),
            attachment_count=len(self._attachment_indexes),
            metadata_count=len(self._metadata_indexes),
            chunk_count=len(self._chunk_indexes),
            message_start_time=int(self._t_min or 0),
            message_end_time=int(self._t_max),
            channel_message_counts=dict(self._counts),
        )
        group(Opcode.SCHEMA, self._schemas.values())
        group(Opcode.CHANNEL, self._channels.values())
        group(Opcode.STATISTICS, [stats])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.ATTACHMENT_INDEX, self._attachment_indexes)
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        summary_offset_start = summary_start + rb.count
        for o in offsets:
            o.write(rb)
        summary = rb.end()
        crc = zlib.crc32(summary)
        crc = zlib.crc32(struct.pack("<BQQQ", int(Opcode.FOOTER), 20, summary_start, summary_offset_start), crc)
        self._write_raw(summary)
        Footer(summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=crc).write(self._rb)
        self._write_raw(self._rb.end())
        self._write_raw(MAGIC)
        self._f.flush()
        if self._fsync:
            os.fsync(self._f.fileno())

    def close_unfinished(self) -> None:
        """Closes the file without a summary (what a crash leaves, minus the open chunk); for tests and aborts."""
        if not self.finished:
            if self._queue is not None:
                self._queue.put(None)
                self._worker.join()
                self._queue = None
            self._f.close()
            self.finished = True
