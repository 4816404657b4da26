"""Playback planning for replay: which topics, which time window, when to send.

Pure (no rclpy): :mod:`cfgstts_ros.ros.replay` owns the publishers and the clock;
this module turns a :class:`RecordingReader` and ``ros2 bag play``-like options
into a stream of ``(due_ns, out_topic, message)`` where ``due_ns`` is the wall-clock
delay (integer ns) from the start of a pass, ``(log_time - window_start) / rate``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, Iterator, Mapping, NamedTuple, Optional, Sequence, Tuple

from .errors import PlaybackError
from .reader import ChannelInfo, RecordedMessage, RecordingReader


@dataclass(frozen=True)
class PlaybackOptions:
    """Options as ``ros2 bag play`` names them. Times in seconds (CLI units).

    rate: playback speed factor (> 0). loop: repeat the window forever.
    start_offset_s: skip this much from the first message. duration_s: play this
    much of the recording (None = to the end). topics: only these (None = all).
    exclude_topics: never these. remap: ``{recorded_topic: published_topic}``.
    clock_hz: publish /clock at this rate from the log time (None = off).
    """

    rate: float = 1.0
    loop: bool = False
    start_offset_s: float = 0.0
    duration_s: Optional[float] = None
    topics: Optional[Tuple[str, ...]] = None
    exclude_topics: Tuple[str, ...] = ()
    remap: Mapping[str, str] = field(default_factory=dict)
    clock_hz: Optional[float] = None

    def __post_init__(self) -> None:
        if not (self.rate > 0 and self.rate < float("inf")):
            raise PlaybackError(f"--rate {self.rate!r}: must be a finite number > 0")
        if not self.start_offset_s >= 0:
            raise PlaybackError(f"--start-offset {self.start_offset_s!r}: must be >= 0 s")
        if self.duration_s is not None and not self.duration_s > 0:
            raise PlaybackError(f"--duration {self.duration_s!r}: must be > 0 s")
        if self.clock_hz is not None and not (0 < self.clock_hz < 1e6):
            raise PlaybackError(f"--clock {self.clock_hz!r}: must be a rate in Hz > 0")


class Route(NamedTuple):
    """A recorded channel and the topic it is published on."""

    channel: ChannelInfo
    out_topic: str


def parse_remaps(items: Sequence[str]) -> Dict[str, str]:
    """``["old:=new", ...]`` -> ``{old: new}``; PlaybackError names a bad item."""
    out: Dict[str, str] = {}
    for item in items:
        old, sep, new = item.partition(":=")
        if not sep or not old or not new:
            raise PlaybackError(f"--remap {item!r}: expected old_topic:=new_topic")
        out[old] = new
    return out


def routes(reader: RecordingReader, options: PlaybackOptions) -> Dict[str, Route]:
    """The recorded topics to publish, ``{recorded_topic: Route}``.

    Unknown names in ``topics``/``exclude_topics``/``remap`` are errors naming them
    and the topics the file has.
    """
    have = set(reader.channels)
    for what, names in (("--topics", options.topics or ()),
                        ("--exclude-topics", options.exclude_topics),
                        ("--remap", tuple(options.remap))):
        unknown = sorted(set(names) - have)
        if unknown:
            raise PlaybackError(f"{what}: {unknown} not in {reader.path!r}; "
                                f"it has {sorted(have)}")
    selected = set(options.topics) if options.topics is not None else have
    selected -= set(options.exclude_topics)
    out = {t: Route(reader.channels[t], options.remap.get(t, t)) for t in sorted(selected)}
    published = [r.out_topic for r in out.values()]
    dupes = sorted({t for t in published if published.count(t) > 1})
    if dupes:
        raise PlaybackError(f"--remap: several recorded topics would publish on {dupes}")
    return out


def window(reader: RecordingReader, options: PlaybackOptions) -> Tuple[int, int]:
    """``[start_ns, end_ns)`` of log times to play (end exclusive, except that a
    window reaching the last message includes it)."""
    start = reader.start_ns + int(round(options.start_offset_s * 1e9))
    if options.duration_s is None:
        end = reader.end_ns + 1
    else:
        end = min(reader.end_ns + 1, start + int(round(options.duration_s * 1e9)))
    if start > reader.end_ns:
        raise PlaybackError(
            f"--start-offset {options.start_offset_s} s is past the end of {reader.path!r} "
            f"({(reader.end_ns - reader.start_ns) / 1e9:.3f} s long)")
    return start, end


def schedule(reader: RecordingReader, options: PlaybackOptions,
             selected: Mapping[str, Route]) -> Iterator[Tuple[int, str, RecordedMessage]]:
    """One pass: ``(due_ns, out_topic, message)`` in log-time order, with
    ``due_ns = (log_time_ns - window_start) / rate`` (integer ns of wall time)."""
    start, end = window(reader, options)
    for msg in reader.iter_messages(topics=list(selected), start_ns=start, end_ns=end):
        due = int(round((msg.log_time_ns - start) / options.rate))
        yield due, selected[msg.topic].out_topic, msg
