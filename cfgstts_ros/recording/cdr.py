"""Minimal CDR decoders for the two payload types the re-simulation reads.

``std_msgs/msg/Float64MultiArray`` and ``std_msgs/msg/Float64``, as rclpy serializes
them (XCDR1 plain: a 4-byte encapsulation header, little or big endian, then the
fields with natural alignment counted from the end of that header). Decoding a
(400, 11) table is a ``numpy.frombuffer`` view, no per-element Python.
Tested against ``mcap_ros2``'s generic decoder.
"""

from __future__ import annotations

import struct
from typing import List, NamedTuple, Tuple

import numpy as np

from .errors import CdrError


class MultiArray(NamedTuple):
    """A decoded Float64MultiArray: flat ``data`` (float64, read-only view), the
    layout's ``dims`` as ``(label, size, stride)`` and ``data_offset``."""

    dims: Tuple[Tuple[str, int, int], ...]
    data_offset: int
    data: np.ndarray

    def table(self) -> np.ndarray:
        """``data`` as the (dim[0].size, dim[1].size) table the node publishes."""
        if len(self.dims) != 2 or self.data_offset != 0:
            raise CdrError(f"not a 2-D table: dims {self.dims}, data_offset {self.data_offset}")
        n, m = self.dims[0][1], self.dims[1][1]
        if n * m != self.data.size:
            raise CdrError(f"layout {n} x {m} does not match {self.data.size} values")
        return self.data.reshape(n, m)


def _endian(buf: bytes, what: str) -> str:
    if len(buf) < 4:
        raise CdrError(f"{what}: {len(buf)} bytes, shorter than the CDR header")
    kind = buf[1]
    if buf[0] != 0 or kind not in (0, 1):
        raise CdrError(f"{what}: unsupported CDR encapsulation {buf[:2].hex()}")
    return "<" if kind == 1 else ">"


def decode_float64(buf: bytes) -> float:
    """``std_msgs/msg/Float64`` CDR -> its ``data``."""
    e = _endian(buf, "Float64")
    if len(buf) < 12:
        raise CdrError(f"Float64: {len(buf)} bytes, expected 12")
    return struct.unpack_from(e + "d", buf, 4)[0]


def decode_float64_multi_array(buf: bytes) -> MultiArray:
    """``std_msgs/msg/Float64MultiArray`` CDR -> MultiArray (data is a view of buf)."""
    e = _endian(buf, "Float64MultiArray")
    pos = 4
    u32 = struct.Struct(e + "I")

    def align(p: int, n: int) -> int:
        return p + (-(p - 4)) % n

    try:
        (count,) = u32.unpack_from(buf, pos)
        pos += 4
        dims: List[Tuple[str, int, int]] = []
        for _ in range(count):
            pos = align(pos, 4)
            (length,) = u32.unpack_from(buf, pos)
            pos += 4
            raw = buf[pos:pos + length]
            if len(raw) != length:
                raise CdrError("Float64MultiArray: label runs past the end")
            label = raw[:-1].decode("utf-8") if length else ""
            pos = align(pos + length, 4)
            size, stride = struct.unpack_from(e + "II", buf, pos)
            pos += 8
            dims.append((label, size, stride))
        pos = align(pos, 4)
        (data_offset,) = u32.unpack_from(buf, pos)
        pos += 4
        (n,) = u32.unpack_from(buf, pos)
        pos = align(pos + 4, 8)
    except struct.error as exc:
        raise CdrError(f"Float64MultiArray: payload cut short ({len(buf)} bytes)") from exc
    if pos + 8 * n > len(buf):
        raise CdrError(f"Float64MultiArray: {n} values announced, {len(buf) - pos} bytes left")
    data = np.frombuffer(buf, dtype=np.dtype(np.float64).newbyteorder(e), count=n, offset=pos)
    return MultiArray(tuple(dims), data_offset, data)
