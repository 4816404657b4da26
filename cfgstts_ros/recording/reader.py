"""RecordingReader: open a ROS 2 MCAP recording, complete or cut short.

A complete file (footer and summary present) is read through ``mcap``'s seeking
reader and its indexes. A file without a footer (the writer was killed) is scanned
record by record; with ``recover=True`` every chunk that is complete and passes
its CRC is returned, and reading stops at the first cut or damaged record. The
errors, all subclasses of :class:`RecordingError`:

* :class:`NotMcapError`: wrong magic bytes or an empty file;
* :class:`NotRos2ProfileError`: header profile not ``ros2``, or a channel that is
  not ``cdr`` with a ``ros2msg`` schema;
* :class:`TruncatedRecordingError`: cut inside its header or before its first
  complete chunk, so nothing can be recovered;
* :class:`IncompleteRecordingError`: no footer and ``recover=False``.

Timestamps are integer nanoseconds as recorded (``log_time_ns``, ``publish_time_ns``).
Messages come in log-time order (ties in file order).
"""

from __future__ import annotations

import heapq
import io
import os
import struct
from dataclasses import dataclass, field
from typing import Dict, Iterable, Iterator, List, NamedTuple, Optional, Tuple

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import Channel as McapChannel
from mcap.records import Chunk, Header, Message, Metadata, Schema
from mcap.stream_reader import breakup_chunk
from mcap.writer import CompressionType, IndexType, Writer

from .errors import (IncompleteRecordingError, NotMcapError, NotRos2ProfileError,
                     RecordingError, TruncatedRecordingError)
from .writer import MESSAGE_ENCODING, PROFILE, QOS_METADATA_KEY, SCHEMA_ENCODING

MAGIC = b"\x89MCAP0\r\n"
_FOOTER_LEN = 9 + 20  # opcode + length + (summary_start, summary_offset_start, crc)


class ChannelInfo(NamedTuple):
    """One recorded topic."""

    id: int
    topic: str
    msg_type: str          #: ``pkg/msg/Type`` (the schema name)
    qos_yaml: str          #: ``offered_qos_profiles`` text ('' if absent)
    message_count: int
    schema_text: str       #: the ``ros2msg`` definition


class RecordedMessage(NamedTuple):
    """One message: serialized CDR ``data`` and its integer-ns timestamps."""

    topic: str
    msg_type: str
    log_time_ns: int
    publish_time_ns: int
    sequence: int
    data: bytes
    channel_id: int


@dataclass
class _Scan:
    header: Header
    schemas: Dict[int, Schema] = field(default_factory=dict)
    channels: Dict[int, McapChannel] = field(default_factory=dict)
    metadata: Dict[str, Dict[str, str]] = field(default_factory=dict)
    chunks: List[Tuple[int, int, int]] = field(default_factory=list)  # (offset, start, end)
    counts: Dict[int, int] = field(default_factory=dict)
    valid_bytes: int = 0
    stop_reason: str = ""
    start_ns: int = 0
    end_ns: int = 0


def _has_footer(f, size: int) -> bool:
    if size < 2 * len(MAGIC) + _FOOTER_LEN:
        return False
    f.seek(size - len(MAGIC) - _FOOTER_LEN)
    tail = f.read(len(MAGIC) + _FOOTER_LEN)
    return tail[-8:] == MAGIC and tail[0] == Opcode.FOOTER and \
        struct.unpack_from("<Q", tail, 1)[0] == 20


def _read_header(f, path: str, size: int) -> Header:
    f.seek(0)
    magic = f.read(8)
    if not magic:
        raise NotMcapError(f"{path!r} is empty, not an MCAP file")
    if magic != MAGIC[: len(magic)]:
        raise NotMcapError(f"{path!r} is not an MCAP file (first bytes {magic!r}, "
                           f"expected {MAGIC!r})")
    head = f.read(9)
    if len(magic) < 8 or len(head) < 9:
        raise TruncatedRecordingError(f"{path!r} is cut inside its MCAP header "
                                      f"({size} bytes): nothing to recover")
    opcode, length = struct.unpack("<BQ", head)
    if opcode != Opcode.HEADER:
        raise NotMcapError(f"{path!r}: first record has opcode {opcode:#x}, not an MCAP header")
    body = f.read(length)
    if len(body) < length:
        raise TruncatedRecordingError(f"{path!r} is cut inside its MCAP header "
                                      f"({size} bytes): nothing to recover")
    return Header.read(ReadDataStream(io.BytesIO(body)))


def _scan(f, path: str, size: int) -> _Scan:
    """Walk records from the start; stop at the first cut or corrupt one."""
    scan = _Scan(header=_read_header(f, path, size))
    offset = f.tell()
    scan.valid_bytes = offset
    while True:
        head = f.read(9)
        if len(head) < 9:
            scan.stop_reason = f"file ends at byte {offset} inside a record header" \
                if head else f"file ends at byte {offset} without footer"
            break
        opcode, length = struct.unpack("<BQ", head)
        if offset + 9 + length > size:
            scan.stop_reason = (f"record at byte {offset} (opcode {opcode:#x}, {length} bytes) "
                                f"is cut at byte {size}")
            break
        body = f.read(length)
        stream = ReadDataStream(io.BytesIO(body))
        try:
            if opcode == Opcode.CHUNK:
                chunk = Chunk.read(stream)
                records = breakup_chunk(chunk, validate_crc=True)
                n = 0
                for rec in records:
                    if isinstance(rec, Schema):
                        scan.schemas[rec.id] = rec
                    elif isinstance(rec, McapChannel):
                        scan.channels[rec.id] = rec
                    elif isinstance(rec, Message):
                        scan.counts[rec.channel_id] = scan.counts.get(rec.channel_id, 0) + 1
                        n += 1
                if n:
                    if not scan.chunks:
                        scan.start_ns = chunk.message_start_time
                    scan.start_ns = min(scan.start_ns, chunk.message_start_time)
                    scan.end_ns = max(scan.end_ns, chunk.message_end_time)
                    scan.chunks.append((offset, chunk.message_start_time, chunk.message_end_time))
            elif opcode == Opcode.METADATA:
                meta = Metadata.read(stream)
                scan.metadata[meta.name] = dict(meta.metadata)
            elif opcode == Opcode.SCHEMA:
                rec = Schema.read(stream)
                scan.schemas[rec.id] = rec
            elif opcode == Opcode.CHANNEL:
                rec = McapChannel.read(stream)
                scan.channels[rec.id] = rec
            elif opcode in (Opcode.DATA_END, Opcode.FOOTER):
                scan.valid_bytes = offset + 9 + length
                scan.stop_reason = "data section complete, summary missing or cut"
                break
        except Exception as exc:  # noqa: BLE001 - any decode failure ends the good part
            scan.stop_reason = f"record at byte {offset} (opcode {opcode:#x}) is damaged: {exc}"
            break
        offset += 9 + length
        scan.valid_bytes = offset
    return scan


class RecordingReader:
    """Read a ROS 2 MCAP recording.

    :param path: the ``.mcap`` file.
    :param recover: read a file without footer up to its last complete chunk
        (default). ``False`` raises IncompleteRecordingError for such a file.

    Attributes: ``path``, ``profile``, ``library``, ``complete`` (footer present),
    ``recovered_bytes`` and ``stop_reason`` (for an incomplete file), ``metadata``
    (``{name: {key: value}}``), ``channels`` (``{topic: ChannelInfo}``),
    ``start_ns``/``end_ns`` (first and last log time), ``message_count``.
    """

    def __init__(self, path: str | os.PathLike, *, recover: bool = True) -> None:
        self.path = os.fspath(path)
        try:
            self._file = open(self.path, "rb")
        except OSError as exc:
            raise RecordingError(f"cannot open recording {self.path!r}: "
                                 f"{exc.strerror or exc}") from exc
        try:
            self._open(recover)
        except BaseException:
            self._file.close()
            raise

    def _open(self, recover: bool) -> None:
        f = self._file
        size = os.fstat(f.fileno()).st_size
        header = _read_header(f, self.path, size)
        if header.profile != PROFILE:
            raise NotRos2ProfileError(f"{self.path!r} has MCAP profile {header.profile!r}, "
                                      f"expected {PROFILE!r} (a ROS 2 recording)")
        self.profile, self.library = header.profile, header.library
        self.complete = _has_footer(f, size)
        self.recovered_bytes = size
        self.stop_reason = ""
        self._scan: Optional[_Scan] = None
        if self.complete:
            f.seek(0)
            self._seeking = SeekingReader(f)
            summary = self._seeking.get_summary()
            if summary is None:
                raise RecordingError(f"{self.path!r} has a footer but no summary section")
            schemas, channels = summary.schemas, summary.channels
            stats = summary.statistics
            counts = dict(stats.channel_message_counts) if stats else {}
            self.metadata = {m.name: dict(m.metadata) for m in self._seeking.iter_metadata()}
            self.start_ns = stats.message_start_time if stats else 0
            self.end_ns = stats.message_end_time if stats else 0
        else:
            scan = _scan(f, self.path, size)
            self.stop_reason = scan.stop_reason
            self.recovered_bytes = scan.valid_bytes
            if not scan.chunks:
                raise TruncatedRecordingError(
                    f"{self.path!r} is truncated beyond recovery: no complete chunk of "
                    f"messages ({scan.stop_reason}; {size} bytes)")
            if not recover:
                raise IncompleteRecordingError(
                    f"{self.path!r} is incomplete (writer killed?): {scan.stop_reason}; "
                    f"{len(scan.chunks)} complete chunks can be read with recover=True",
                    len(scan.chunks))
            self._scan = scan
            schemas, channels, counts = scan.schemas, scan.channels, scan.counts
            self.metadata = scan.metadata
            self.start_ns, self.end_ns = scan.start_ns, scan.end_ns
        self._schemas = schemas
        self._by_id: Dict[int, ChannelInfo] = {}
        for cid, ch in sorted(channels.items()):
            schema = schemas.get(ch.schema_id)
            if ch.message_encoding != MESSAGE_ENCODING or schema is None or \
                    schema.encoding != SCHEMA_ENCODING:
                raise NotRos2ProfileError(
                    f"{self.path!r}: topic {ch.topic} has message encoding "
                    f"{ch.message_encoding!r} and schema encoding "
                    f"{getattr(schema, 'encoding', None)!r}; expected {MESSAGE_ENCODING!r} "
                    f"and {SCHEMA_ENCODING!r}")
            self._by_id[cid] = ChannelInfo(
                id=cid, topic=ch.topic, msg_type=schema.name,
                qos_yaml=ch.metadata.get(QOS_METADATA_KEY, ""),
                message_count=int(counts.get(cid, 0)),
                schema_text=schema.data.decode("utf-8", "replace"))
        self.channels: Dict[str, ChannelInfo] = {c.topic: c for c in self._by_id.values()}
        self.message_count = sum(c.message_count for c in self._by_id.values())

    # ------------------------------------------------------------------ messages
    def iter_messages(self, topics: Optional[Iterable[str]] = None,
                      start_ns: Optional[int] = None,
                      end_ns: Optional[int] = None) -> Iterator[RecordedMessage]:
        """Messages with ``start_ns <= log_time_ns < end_ns`` on ``topics`` (None =
        all), in log-time order. Can be called any number of times."""
        wanted = None if topics is None else set(topics)
        if wanted is not None:
            unknown = wanted - set(self.channels)
            if unknown:
                raise RecordingError(f"{self.path!r} has no topic(s) {sorted(unknown)}; "
                                     f"it has {sorted(self.channels)}")
        if self._scan is None:
            source = ((ch.id, m) for _, ch, m in self._seeking.iter_messages(
                topics=None if wanted is None else sorted(wanted),
                starting_at=start_ns, ending_before=end_ns, log_time_order=True))
        else:
            source = self._iter_scanned(wanted, start_ns, end_ns)
        for cid, m in source:
            info = self._by_id[cid]
            yield RecordedMessage(info.topic, info.msg_type, m.log_time, m.publish_time,
                                  m.sequence, m.data, cid)

    def _iter_scanned(self, wanted, start_ns, end_ns):
        chunks = self._scan.chunks
        # Chunks may overlap in time: keep a heap and release a message only once no
        # later chunk can hold an earlier one (suffix minimum of chunk start times).
        later_start = [0] * len(chunks)
        running = None
        for i in range(len(chunks) - 1, -1, -1):
            later_start[i] = running if running is not None else 1 << 64
            running = chunks[i][1] if running is None else min(running, chunks[i][1])
        heap: List[Tuple[int, int, int, Message]] = []
        order = 0
        for i, (offset, _, _) in enumerate(chunks):
            self._file.seek(offset)
            _, length = struct.unpack("<BQ", self._file.read(9))
            chunk = Chunk.read(ReadDataStream(io.BytesIO(self._file.read(length))))
            for rec in breakup_chunk(chunk):
                if not isinstance(rec, Message):
                    continue
                if wanted is not None and self._by_id[rec.channel_id].topic not in wanted:
                    continue
                if start_ns is not None and rec.log_time < start_ns:
                    continue
                if end_ns is not None and rec.log_time >= end_ns:
                    continue
                heapq.heappush(heap, (rec.log_time, order, rec.channel_id, rec))
                order += 1
            while heap and heap[0][0] < later_start[i]:
                _, _, cid, rec = heapq.heappop(heap)
                yield cid, rec
        while heap:
            _, _, cid, rec = heapq.heappop(heap)
            yield cid, rec

    # ------------------------------------------------------------------ lifecycle
    def close(self) -> None:
        """Close the file. Idempotent."""
        if not self._file.closed:
            self._file.close()

    def __enter__(self) -> "RecordingReader":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def recover_recording(src: str | os.PathLike, dst: str | os.PathLike) -> dict:
    """Rewrite a cut-off recording ``src`` as a complete file ``dst``.

    Keeps everything up to the last complete chunk (schemas, channels with their
    QoS, metadata, messages with their timestamps and sequence numbers). Returns
    ``{"messages", "chunks", "stop_reason"}``. Raises the reader's errors.
    """
    with RecordingReader(src, recover=True) as reader:
        with open(dst, "wb") as out:
            writer = Writer(out, compression=CompressionType.ZSTD, index_types=IndexType.ALL)
            writer.start(profile=reader.profile, library=reader.library)
            for name, data in reader.metadata.items():
                writer.add_metadata(name, data)
            schema_ids: Dict[str, int] = {}
            channel_ids: Dict[int, int] = {}
            for info in sorted(reader.channels.values(), key=lambda c: c.id):
                if info.msg_type not in schema_ids:
                    schema_ids[info.msg_type] = writer.register_schema(
                        info.msg_type, SCHEMA_ENCODING, info.schema_text.encode("utf-8"))
                channel_ids[info.id] = writer.register_channel(
                    info.topic, MESSAGE_ENCODING, schema_ids[info.msg_type],
                    {QOS_METADATA_KEY: info.qos_yaml})
            n = 0
            for m in reader.iter_messages():
                writer.add_message(channel_ids[m.channel_id], log_time=m.log_time_ns,
                                   data=m.data, publish_time=m.publish_time_ns,
                                   sequence=m.sequence)
                n += 1
            writer.finish()
        chunks = len(reader._scan.chunks) if reader._scan is not None else None
        return {"messages": n, "chunks": chunks, "stop_reason": reader.stop_reason}
