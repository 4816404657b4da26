"""CDR encoding of the node's high-rate messages straight from numpy arrays.

rclpy's ``serialize_message`` converts nested messages (a MultiArrayLayout, a Header)
through Python and costs ~0.15-0.5 ms for one 400 x 11 table, while the node needs the
serialized bytes anyway, for the recording. So the per-chunk messages are encoded here
once, published with ``Publisher.publish`` of ``bytes`` (rclpy's raw publish) and written
to the MCAP unchanged. The encoding is ROS 2's: XCDR1 little endian (encapsulation
``00 01 00 00``), primitives aligned to their size relative to the end of the
encapsulation header, padding zeroed. Tests check that rclpy's deserializer reads every
encoding back as the message conversions.py builds. (rclpy's own serializer leaves
padding bytes uninitialized and may append a few spare bytes: only the fields compare.)
"""
from __future__ import annotations

import struct

import numpy as np

_HEADER = b"\x00\x01\x00\x00"
_U32 = struct.Struct("<I")
_I32 = struct.Struct("<i")


class CdrWriter:
    """Append-only XCDR1 little-endian writer; ``pos`` counts bytes after the header."""

    __slots__ = ("parts", "pos")

    def __init__(self) -> None:
        self.parts: list[bytes] = [_HEADER]
        self.pos = 0

    def _align(self, n: int) -> None:
        pad = (-self.pos) % n
        if pad:
            self.parts.append(b"\x00" * pad)
            self.pos += pad

    def u32(self, v: int) -> None:
        self._align(4)
        self.parts.append(_U32.pack(v))
        self.pos += 4

    def i32(self, v: int) -> None:
        self._align(4)
        self.parts.append(_I32.pack(v))
        self.pos += 4

    def string(self, s: str) -> None:
        b = s.encode("utf-8") + b"\x00"
        self.u32(len(b))
        self.parts.append(b)
        self.pos += len(b)

    def strings(self, items) -> None:
        self.u32(len(items))
        for s in items:
            self.string(s)

    def f64_seq(self, values: np.ndarray) -> None:
        """A float64[] sequence from any array (flattened, C order)."""
        a = np.ascontiguousarray(values, dtype="<f8").reshape(-1)
        self.u32(a.size)
        if a.size:
            self._align(8)
            self.parts.append(a.tobytes())
            self.pos += 8 * a.size

    def time(self, ns: int) -> None:
        """builtin_interfaces/Time from integer ns (>= 0)."""
        sec, nsec = divmod(int(ns), 1_000_000_000)
        self.i32(sec)
        self.u32(nsec)

    def getvalue(self) -> bytes:
        # Fast CDR pads the payload to a multiple of 4 (the encapsulation options say
        # how many bytes of padding; rclpy leaves them 0).
        self._align(4)
        return b"".join(self.parts)


def float64_multiarray(dims: list[tuple[str, int, int]], values: np.ndarray,
                       data_offset: int = 0) -> bytes:
    """std_msgs/Float64MultiArray: dims as (label, size, stride), then values flattened."""
    w = CdrWriter()
    w.u32(len(dims))
    for label, size, stride in dims:
        w.string(label)
        w.u32(size)
        w.u32(stride)
    w.u32(data_offset)
    w.f64_seq(values)
    return w.getvalue()


def table(t_s: np.ndarray, values: np.ndarray, label: str) -> bytes:
    """The batched table of cfgstts_ros.ros.conversions.table_message, encoded:
    (n, 1 + k) with column 0 = t_s (s). values: (n, k)."""
    n, k = values.shape
    buf = np.empty((n, k + 1), dtype="<f8")
    buf[:, 0] = t_s
    buf[:, 1:] = values
    return float64_multiarray([("sample", n, n * (k + 1)), (label, k + 1, k + 1)], buf)


class JointStateEncoder:
    """sensor_msgs/JointState for a fixed ``names`` list and ``frame_id``: their encoding
    (everything between the stamp and the arrays) is computed once."""

    def __init__(self, names, frame_id: str = "") -> None:
        w = CdrWriter()
        w.parts, w.pos = [], 8           # right after the 8-byte stamp
        w.string(frame_id)
        w.strings(list(names))
        self._middle, self._pos = b"".join(w.parts), w.pos

    def __call__(self, stamp_ns: int, position, velocity, effort) -> bytes:
        w = CdrWriter()
        w.time(stamp_ns)
        w.parts.append(self._middle)
        w.pos = self._pos
        w.f64_seq(position)
        w.f64_seq(velocity)
        w.f64_seq(effort)
        return w.getvalue()


def joint_state(stamp_ns: int, names, position, velocity, effort, frame_id: str = "") -> bytes:
    """sensor_msgs/JointState (one-off; use JointStateEncoder for a stream)."""
    return JointStateEncoder(names, frame_id)(stamp_ns, position, velocity, effort)


def clock(ns: int) -> bytes:
    """rosgraph_msgs/Clock."""
    w = CdrWriter()
    w.time(ns)
    return w.getvalue()
