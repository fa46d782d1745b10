"""Vectorised message encoders: fixed-width foxglove JSON and fixed-layout ROS 2 CDR.

A run's messages on one channel all have the same shape, so each channel's K messages are
built as one (K, L) uint8 array with NumPy instead of K Python calls:

* JSON: a template with the constant text (keys, frame ids) and fixed-width number fields.
  Numbers are written in fixed point (positions to 1e-6 m, quaternions to 1e-9), right-aligned
  and padded with spaces, which JSON allows between tokens and zstd removes. These topics are
  for looking at; the exact float64 values travel in the lossless ``hippojax_msgs/msg/Series``
  topics, which ``read_run`` reads.
* CDR (little endian, the encapsulation ROS 2 uses): a layout with the alignment rules of
  XCDR1 computed once per channel; strings (frame ids) are constant per channel.

Frames: eta is the NED pose [x y z phi theta psi] (ZYX Euler, m and rad); the quaternion
n_q_b is wxyz here and is written xyzw in every message, as Foxglove and ROS expect.
"""

from __future__ import annotations

import functools
import json

import numpy as np

__all__ = ["quat_wxyz_from_euler", "format_fixed", "fit_digits", "JsonTemplate", "CdrLayout", "time_fields"]

_SPACE = ord(" ")
# "0000".."9999" as a (10000, 4) byte table: numbers are cut into 4-digit groups and looked up
_LUT4_U32 = np.frombuffer("".join(f"{i:04d}" for i in range(10000)).encode(), dtype="<u4")


def quat_wxyz_from_euler(rpy: np.ndarray) -> np.ndarray:
    """n_q_b (..., 4) wxyz from ZYX Euler angles rpy (..., 3) = [phi theta psi], rad (Fossen (1.3))."""
    h = 0.5 * np.asarray(rpy, dtype=np.float64)
    cr, sr = np.cos(h[..., 0]), np.sin(h[..., 0])
    cp, sp = np.cos(h[..., 1]), np.sin(h[..., 1])
    cy, sy = np.cos(h[..., 2]), np.sin(h[..., 2])
    return np.stack(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ],
        axis=-1,
    )


@functools.cache
def _adjust_table(decimals: int, int_digits: int) -> np.ndarray:
    """Byte offsets, added mod 256, that turn zero-padded digits into right-aligned, signed text.

    Row (nd - 1) * 2 + neg, for nd integer digits shown: leading "0" (0x30) -> " " (0x20), and the
    column before the first digit -> "-" (0x2D) when negative. One gather and one add per block.
    """
    width = 1 + int_digits + (1 + decimals if decimals else 0)
    table = np.zeros((2 * int_digits, width), dtype=np.uint8)
    for nd in range(1, int_digits + 1):
        first = 1 + int_digits - nd
        for neg in (0, 1):
            row = table[(nd - 1) * 2 + neg]
            row[1:first] = 0xF0  # -0x10
            if neg:
                row[first - 1] = (int(row[first - 1]) + 0x0D) % 256
    return table


@functools.cache
def _thresholds(decimals: int, int_digits: int) -> np.ndarray:
    """Scaled values at which one more integer digit is shown: 10, 100, ... times 10**decimals."""
    return np.array([10**k * 10**decimals for k in range(1, int_digits)], dtype=np.int64)


def format_fixed(values: np.ndarray, decimals: int, int_digits: int) -> np.ndarray:
    """Fixed-point decimal text of each value, right-aligned, space-padded.

    values: (M,) float.  Returns (M, 1 + int_digits + (decimals and 1 + decimals)) uint8, e.g.
    ``"   -12.500000"``. Raises ValueError on non-finite values or ones with more integer digits.
    """
    v = np.asarray(values, dtype=np.float64).ravel()
    if not np.isfinite(v).all():
        raise ValueError("cannot write a non-finite number into a JSON message")
    m = v.shape[0]
    scale = 10**decimals
    a = np.rint(np.abs(v) * scale).astype(np.int64)
    if (a >= 10**int_digits * scale).any():
        big = v[np.argmax(a >= 10**int_digits * scale)]
        raise ValueError(f"value {big!r} has more than {int_digits} integer digits")
    n_total = int_digits + decimals
    n_groups = -(-n_total // 4)
    groups = np.empty((m, n_groups), dtype="<u4")
    rest = a
    for g in range(n_groups - 1, -1, -1):
        groups[:, g] = _LUT4_U32[rest % 10000]
        if g:
            rest = rest // 10000
    digits = groups.view(np.uint8)[:, 4 * n_groups - n_total :]
    width = 1 + int_digits + (1 + decimals if decimals else 0)
    out = np.empty((m, width), dtype=np.uint8)
    out[:, 0] = _SPACE
    out[:, 1 : 1 + int_digits] = digits[:, :int_digits]
    if decimals:
        out[:, 1 + int_digits] = ord(".")
        out[:, 2 + int_digits :] = digits[:, int_digits:]
    # row of the adjust table: 2 * (integer digits shown - 1) + negative (no "-0.000000")
    idx = 2 * np.searchsorted(_thresholds(decimals, int_digits), a, side="right")
    idx += (v < 0) & (a != 0)
    out += _adjust_table(decimals, int_digits)[idx]
    return out


def fit_digits(values: np.ndarray, decimals: int, max_digits: int) -> int:
    """The fewest integer digits (>= 1, <= max_digits) that ``format_fixed`` needs for every value.

    Writers size a block's number fields with it: a 60 m position takes "  62.049126", not
    "      62.049126". Values beyond max_digits get max_digits (and ``format_fixed`` raises on them).
    """
    v = np.asarray(values, dtype=np.float64)
    if v.size == 0:
        return 1
    with np.errstate(invalid="ignore"):
        top = np.rint(np.nanmax(np.abs(v)) * 10**decimals) if np.isfinite(v).all() else np.inf
    if not np.isfinite(top):
        return max_digits
    return int(min(max_digits, 1 + np.searchsorted(_thresholds(decimals, max_digits), int(top), side="right")))


def time_fields(t_ns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(sec, nsec) of int ns times; raises on negative times (foxglove and ROS times are unsigned)."""
    t = np.asarray(t_ns, dtype=np.int64)
    if (t < 0).any():
        raise ValueError(f"log times must be >= 0 ns, got {int(t.min())}")
    return t // 1_000_000_000, t % 1_000_000_000


class JsonTemplate:
    """A JSON message with constant text and fixed-width number holes.

    Build with ``text(...)`` and ``number(name, decimals, int_digits)`` parts; ``encode(**cols)``
    takes one (M,) array per number and returns the (M, L) uint8 messages.
    """

    def __init__(self) -> None:
        self._parts: list[tuple[str, bytes | tuple[str, int, int]]] = []
        self._rows: dict[tuple[int, ...], tuple[np.ndarray, list]] = {}

    def text(self, s: str) -> JsonTemplate:
        self._parts.append(("text", s.encode()))
        return self

    def number(self, name: str, decimals: int, int_digits: int) -> JsonTemplate:
        self._parts.append(("num", (name, decimals, int_digits)))
        return self

    def _row(self, widths: tuple[int, ...]) -> tuple[np.ndarray, list[tuple[int, int, str, int, int]]]:
        """The constant text of a message with space-filled number holes, and the holes (cached per widths)."""
        hit = self._rows.get(widths)
        if hit is None:
            row, holes, it = bytearray(), [], iter(widths)
            for kind, item in self._parts:
                if kind == "text":
                    row += item
                else:
                    name, dec, nd = item
                    w = next(it)
                    holes.append((len(row), w, name, dec, nd))
                    row += b" " * w
            hit = self._rows[widths] = (np.frombuffer(bytes(row), dtype=np.uint8), holes)
        return hit

    @staticmethod
    def _width(c: np.ndarray, dec: int, nd: int) -> int:
        # a (M, W) uint8 column is already formatted (shared between templates)
        return c.shape[1] if c.dtype == np.uint8 and c.ndim == 2 else 1 + nd + (1 + dec if dec else 0)

    def widths(self, cols: dict[str, np.ndarray]) -> tuple[int, ...]:
        return tuple(self._width(cols[it[0]], it[1], it[2]) for kind, it in self._parts if kind == "num")

    def size(self, cols: dict[str, np.ndarray]) -> int:
        """The length of the messages that ``encode`` makes of ``cols``."""
        return self._row(self.widths(cols))[0].shape[0]

    def encode(self, m: int, cols: dict[str, np.ndarray], out: np.ndarray | None = None) -> np.ndarray:
        """The (M, L) uint8 messages; written into ``out`` (any (M, L) uint8 view) when given."""
        row, holes = self._row(self.widths(cols))
        if out is None:
            out = np.empty((m, row.shape[0]), dtype=np.uint8)
        out[...] = row  # the constant text, one broadcast copy
        for off, w, name, dec, nd in holes:
            c = cols[name]
            out[:, off : off + w] = c if c.dtype == np.uint8 and c.ndim == 2 else format_fixed(c, dec, nd)
        return out


def json_str(s: str) -> str:
    return json.dumps(s)


class CdrLayout:
    """A fixed CDR (little endian, XCDR1 alignment) message layout.

    Offsets are relative to the byte after the 4-byte encapsulation header, as in ROS 2.
    ``u32``/``i32``/``string`` parts may be constants; ``f64s(name, n)`` and ``time(name)`` are
    filled per message by ``encode``.
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self._cols: list[tuple[str, str, int, int]] = []  # (name, kind, offset, n)

    def _align(self, n: int) -> None:
        while len(self._buf) % n:
            self._buf.append(0)

    def u32(self, value: int) -> CdrLayout:
        self._align(4)
        self._buf += int(value).to_bytes(4, "little")
        return self

    def string(self, s: str) -> CdrLayout:
        b = s.encode() + b"\0"
        self.u32(len(b))
        self._buf += b
        return self

    def time(self, name: str) -> CdrLayout:
        """builtin_interfaces/Time: int32 sec, uint32 nanosec, from int ns column ``name``."""
        self._align(4)
        self._cols.append((name, "time", len(self._buf), 1))
        self._buf += bytes(8)
        return self

    def f64s(self, name: str, n: int) -> CdrLayout:
        """n float64 from column ``name`` of shape (M, n) (or a constant (n,) array)."""
        self._align(8)
        self._cols.append((name, "f64", len(self._buf), n))
        self._buf += bytes(8 * n)
        return self

    def f64_const(self, values) -> CdrLayout:
        self._align(8)
        self._buf += np.asarray(values, dtype="<f8").tobytes()
        return self

    def sequence_f64(self, name: str, n: int) -> CdrLayout:
        """float64[] of a fixed length n per channel."""
        self.u32(n)
        return self.f64s(name, n) if n else self

    @property
    def size(self) -> int:
        return 4 + len(self._buf)

    def encode(self, m: int, cols: dict[str, np.ndarray], out: np.ndarray | None = None) -> np.ndarray:
        """The (M, size) uint8 messages; written into ``out`` (any (M, size) uint8 view) when given."""
        if out is None:
            out = np.empty((m, 4 + len(self._buf)), dtype=np.uint8)
        out[:, :4] = (0, 1, 0, 0)  # CDR_LE encapsulation
        out[:, 4:] = np.frombuffer(bytes(self._buf), dtype=np.uint8)
        body = out[:, 4:]
        for name, kind, off, n in self._cols:
            if kind == "time":
                sec, nsec = time_fields(cols[name])
                if (sec > 0x7FFFFFFF).any():
                    raise ValueError("log time beyond int32 seconds")
                body[:, off : off + 4] = sec.astype("<i4").reshape(m, 1).view(np.uint8)
                body[:, off + 4 : off + 8] = nsec.astype("<u4").reshape(m, 1).view(np.uint8)
            else:
                v = np.ascontiguousarray(np.broadcast_to(np.asarray(cols[name], dtype="<f8"), (m, n)))
                body[:, off : off + 8 * n] = v.view(np.uint8).reshape(m, 8 * n)
        return out
