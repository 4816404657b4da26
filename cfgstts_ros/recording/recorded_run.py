"""What a gearbox recording says about its run: metadata, chunking, commands, resets.

Re-simulation needs the inputs of the run, not its outputs: the node's parameters
and model configuration (metadata record ``cfgstts_ros``), the sim times at which
each chunk ended (from the chunk topics' time column, or /clock), the commands as
received with the sim time at which the node applied them (log time minus the
sim-time epoch), and resets (``~/events``). All sim times here are integer output
sample indices ``k`` (sim time = k / output_rate_hz), the node's own accounting.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from .cdr import decode_clock, decode_float64, decode_float64_multi_array
from .errors import MetadataError
from .reader import RecordingReader

METADATA_NAME = "cfgstts_ros"
SUMMARY_NAME = "cfgstts_ros_summary"
REQUIRED_KEYS = ("parameters", "model_config", "config_hash", "package_version",
                 "sim_time_epoch_ns")
TABLES = ("contact_force", "dte", "lsc")          # Float64MultiArray, one per chunk
COMMAND_KINDS = ("input_torque", "load_torque", "speed")
CLOCK_TOPIC = "/clock"


@dataclass(frozen=True)
class Command:
    """One recorded command: applied before the chunk starting at sample ``k``."""

    k: int
    kind: str              #: input_torque | load_torque | speed
    data: Any              #: float (speed) or float64 array (torques)
    dims: Tuple = ()
    data_offset: int = 0
    log_time_ns: int = 0
    sequence: int = 0


@dataclass
class RecordedRun:
    """The inputs of a recorded run (see module docstring)."""

    path: str
    params: Dict[str, Any]
    model_config: Dict[str, Any]
    config_hash: str
    package_version: str
    epoch_ns: int
    node: str                         #: fully qualified node name, e.g. /gearbox
    rate_hz: float
    monitor_dec: int
    summary: Optional[Dict[str, str]]
    chunk_ends: List[int] = field(default_factory=list)   #: k of each chunk's last sample
    commands: List[Command] = field(default_factory=list)
    resets: List[int] = field(default_factory=list)       #: k at which ~/reset ran
    chunk_source: str = ""

    def topic(self, name: str) -> str:
        """Absolute topic of a node-relative name (``dte`` -> ``/gearbox/dte``)."""
        return name if name.startswith("/") else f"{self.node.rstrip('/')}/{name}"

    def samples_to_ns(self, k) -> np.ndarray:
        """Global output-sample index -> sim time in integer ns, as the node computes it."""
        k = np.asarray(k, dtype=np.int64)
        ns_per = 1e9 / self.rate_hz
        if abs(ns_per - round(ns_per)) < 1e-9:
            return k * int(round(ns_per))
        return np.rint(k * ns_per).astype(np.int64)

    def ns_to_samples(self, ns) -> np.ndarray:
        """Sim time, integer ns -> nearest output-sample index."""
        return np.rint(np.asarray(ns, dtype=np.float64) * self.rate_hz / 1e9).astype(np.int64)


def _metadata(reader: RecordingReader) -> Dict[str, str]:
    meta = reader.metadata.get(METADATA_NAME)
    if meta is None:
        raise MetadataError(f"{reader.path!r} has no {METADATA_NAME!r} metadata record: not a "
                            f"gearbox recording (it has {sorted(reader.metadata)})")
    missing = [k for k in REQUIRED_KEYS if k not in meta]
    if missing:
        raise MetadataError(f"{reader.path!r}: metadata {METADATA_NAME!r} lacks {missing}")
    return meta


def _json(meta: Dict[str, str], key: str, path: str) -> Dict[str, Any]:
    try:
        value = json.loads(meta[key])
    except json.JSONDecodeError as exc:
        raise MetadataError(f"{path!r}: metadata {METADATA_NAME}.{key} is not JSON: {exc}") \
            from exc
    if not isinstance(value, dict):
        raise MetadataError(f"{path!r}: metadata {METADATA_NAME}.{key} must be a JSON object")
    return value


def load_run(reader: RecordingReader) -> RecordedRun:
    """Read the run's inputs from ``reader``. MetadataError names what is missing."""
    meta = _metadata(reader)
    params = _json(meta, "parameters", reader.path)
    model_config = _json(meta, "model_config", reader.path)
    for key in ("output_rate_hz", "monitor_rate_hz", "speed_mode", "speed_rpm",
                "input_torque_Nm", "load_torque_Nm", "dt_s", "ramp_s"):
        if key not in params:
            raise MetadataError(f"{reader.path!r}: recorded parameters lack {key!r}")
    try:
        epoch_ns = int(meta["sim_time_epoch_ns"])
    except ValueError as exc:
        raise MetadataError(f"{reader.path!r}: sim_time_epoch_ns "
                            f"{meta['sim_time_epoch_ns']!r} is not an integer") from exc
    rate = float(params["output_rate_hz"])
    run = RecordedRun(
        path=reader.path, params=params, model_config=model_config,
        config_hash=meta["config_hash"], package_version=meta["package_version"],
        epoch_ns=epoch_ns, node=meta.get("node") or _guess_node(reader), rate_hz=rate,
        monitor_dec=max(1, int(round(rate / float(params["monitor_rate_hz"])))),
        summary=reader.metadata.get(SUMMARY_NAME))
    _scan_inputs(reader, run)
    return run


def _guess_node(reader: RecordingReader) -> str:
    for topic in reader.channels:
        for name in TABLES:
            if topic.endswith("/" + name):
                return topic[: -len(name) - 1] or "/"
    raise MetadataError(f"{reader.path!r}: metadata has no 'node' and no chunk topic "
                        f"(*/contact_force, */dte, */lsc) to infer it from")


def _scan_inputs(reader: RecordingReader, run: RecordedRun) -> None:
    """One pass over the chunk-defining topic, the commands and the events."""
    chunk_topic = next((run.topic(t) for t in TABLES if run.topic(t) in reader.channels), None)
    if chunk_topic is None and CLOCK_TOPIC in reader.channels:
        chunk_topic = CLOCK_TOPIC
    if chunk_topic is None:
        raise MetadataError(
            f"{reader.path!r} records none of {[run.topic(t) for t in TABLES]} or /clock: "
            "the chunking of the run cannot be known")
    run.chunk_source = chunk_topic
    cmd_topics = {run.topic("cmd/" + k): k for k in COMMAND_KINDS}
    events = run.topic("events")
    wanted = [t for t in (chunk_topic, events, *cmd_topics) if t in reader.channels]
    for m in reader.iter_messages(topics=wanted):
        sim_ns = m.log_time_ns - run.epoch_ns
        if m.topic == chunk_topic:
            if chunk_topic == CLOCK_TOPIC:
                k_end = int(run.ns_to_samples(decode_clock(m.data)))
            else:
                table = decode_float64_multi_array(m.data).table()
                if table.shape[0] == 0:
                    continue
                k_end = int(np.rint(table[-1, 0] * run.rate_hz))
            if run.chunk_ends and k_end <= run.chunk_ends[-1]:
                raise MetadataError(f"{reader.path!r}: chunk ending at sample {k_end} on "
                                    f"{chunk_topic} is not after the previous one")
            run.chunk_ends.append(k_end)
        elif m.topic == events:
            try:
                event = json.loads(decode_string(m.data).decode("utf-8"))
            except (ValueError, UnicodeDecodeError):
                continue
            if event.get("event") == "reset":
                run.resets.append(int(run.ns_to_samples(int(event["sim_time_ns"]))))
        else:
            kind = cmd_topics[m.topic]
            k = int(run.ns_to_samples(sim_ns))
            if kind == "speed":
                run.commands.append(Command(k, kind, decode_float64(m.data),
                                            log_time_ns=m.log_time_ns, sequence=m.sequence))
            else:
                arr = decode_float64_multi_array(m.data)
                run.commands.append(Command(k, kind, np.array(arr.data), arr.dims,
                                            arr.data_offset, m.log_time_ns, m.sequence))
    run.commands.sort(key=lambda c: (c.log_time_ns, c.sequence))


def decode_string(buf: bytes) -> bytes:
    """``std_msgs/msg/String`` CDR -> the raw UTF-8 bytes."""
    if len(buf) < 8:
        return b""
    n = int.from_bytes(buf[4:8], "little" if buf[1] == 1 else "big")
    return buf[8:8 + max(0, n - 1)]
