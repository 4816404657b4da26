"""Where the gearbox node's data goes: ROS publishers, the MCAP recording, the Rerun mirror.

``OutputSink`` is the one place that wires the node to ``cfgstts_ros.recording`` and
``cfgstts_ros.viz``. The loop thread calls it; nothing here blocks on I/O (the recorder
queues to its own writer thread).

Recording time convention (replay and re-simulation rely on it), integer ns:
- ``log_time_ns = sim_time_epoch_ns + sim time of the message``: for an output chunk the
  sim time of its last sample; for a command, the sim time at which the node applies it
  (the start of the next chunk), accepted or rejected alike.
- ``publish_time_ns`` = wall clock (``time.time_ns()``) when published / received.
- ``sim_time_epoch_ns`` = wall clock at node start, in the metadata record.
"""
from __future__ import annotations

import json
import os
import shutil
import time
from datetime import datetime, timezone
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String

import cfgstts_ros
from cfgstts_ros.ros import cdr
from cfgstts_ros.ros import conversions as conv

#: QoS of every output: reliable, volatile, keep-last. The tables are deep enough to ride
#: out a subscriber's scheduling hiccup of a second at 50 chunks/s.
TABLE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50,
                       reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
DEFAULT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
MONITOR_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                         reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)

# (key, relative name, type, qos)
OUTPUTS = (
    ("contact_force", "~/contact_force", Float64MultiArray, TABLE_QOS),
    ("dte", "~/dte", Float64MultiArray, TABLE_QOS),
    ("lsc", "~/lsc", Float64MultiArray, TABLE_QOS),
    ("mesh_state", "~/mesh_state", JointState, MONITOR_QOS),
    ("operating_point", "~/operating_point", JointState, DEFAULT_QOS),
    ("clock", "/clock", Clock, DEFAULT_QOS),
    ("diagnostics", "/diagnostics", DiagnosticArray, DEFAULT_QOS),
    # Resets and pauses as JSON ({"event": ..., "sim_time_ns": ...}) so that a recording
    # tells re-simulation about them.
    ("events", "~/events", String, DEFAULT_QOS),
)

_TYPE_NAMES = {Float64MultiArray: "std_msgs/msg/Float64MultiArray",
               JointState: "sensor_msgs/msg/JointState",
               Clock: "rosgraph_msgs/msg/Clock",
               DiagnosticArray: "diagnostic_msgs/msg/DiagnosticArray",
               String: "std_msgs/msg/String"}


class OutputError(RuntimeError):
    """Recording or Rerun asked for but unavailable: start-up must stop."""


def type_name(msg_type) -> str:
    """``pkg/msg/Type`` of a message class."""
    if msg_type in _TYPE_NAMES:
        return _TYPE_NAMES[msg_type]
    mod = msg_type.__module__.split(".")[0]
    return f"{mod}/msg/{msg_type.__name__}"


def qos_yaml(qos: QoSProfile) -> str:
    """rosbag2 ``offered_qos_profiles`` text of one publisher's QoS."""
    from cfgstts_ros.recording import QosSpec, qos_to_yaml
    return qos_to_yaml([QosSpec(
        history="keep_last" if qos.history == HistoryPolicy.KEEP_LAST else "keep_all",
        depth=int(qos.depth),
        reliability="reliable" if qos.reliability == ReliabilityPolicy.RELIABLE else "best_effort",
        durability="volatile" if qos.durability == DurabilityPolicy.VOLATILE else "transient_local",
    )])


def recording_stem(recording_dir: str, wall_ns: int) -> str:
    """``<dir>/gearbox_<YYYYmmdd_HHMMSS>`` (UTC) for a run started at ``wall_ns``."""
    stamp = datetime.fromtimestamp(wall_ns / 1e9, tz=timezone.utc).strftime("%Y%m%d_%H%M%S")
    return os.path.join(recording_dir, f"gearbox_{stamp}")


class OutputSink:
    """Publishers of every output, plus the optional recorder and Rerun mirror.

    node: the rclpy Node. values: resolved node parameters. model_params: ModelParams.
    epoch_ns: sim-time epoch (wall ns at start). All ``*_ns`` arguments are integer ns.
    """

    def __init__(self, node, values: dict[str, Any], model_params, epoch_ns: int) -> None:
        self._node = node
        self._log = node.get_logger()
        self._epoch_ns = int(epoch_ns)
        self.pubs = {key: node.create_publisher(t, name, qos) for key, name, t, qos in OUTPUTS}
        self._qos = {key: qos for key, _, _, qos in OUTPUTS}
        self._selected = self._topic_filter(values["record_topics"])
        self.recorder = None
        self._channels: dict[str, Any] = {}
        self.rerun = None
        self.rerun_error: str | None = None
        self._mesh_enc = None
        self._op_enc = cdr.JointStateEncoder(conv.OPERATING_POINT_NAMES)
        stem = recording_stem(values["recording_dir"], self._epoch_ns)
        self._dir = values["recording_dir"]
        self._min_free_bytes = float(values.get("recording_min_free_mb", 0.0)) * 1e6
        self.stopped_reason: str | None = None
        self._final_stats: dict | None = None
        if values["record"] or values["rerun"] == "save":
            os.makedirs(self._dir, exist_ok=True)
            free = self.free_bytes()
            if free < self._min_free_bytes:
                raise OutputError(
                    f"recording_dir {self._dir!r} has {free / 1e6:.0f} MB free, below "
                    f"recording_min_free_mb = {self._min_free_bytes / 1e6:g} MB: free some "
                    f"space, choose another recording_dir, lower recording_min_free_mb, or "
                    f"run with record:=false rerun:=off")
        if values["record"]:
            self._open_recorder(stem + ".mcap", values, model_params)
        self._rrd = values["rerun"] == "save"
        if values["rerun"] != "off":
            try:
                self._open_rerun(values, stem + ".rrd", model_params)
            except OutputError:
                self.close()
                raise

    # -- set-up ------------------------------------------------------------------------
    def _topic_filter(self, patterns: list[str]):
        if "all" in patterns:
            return lambda topic: True
        wanted = {self._node.resolve_topic_name(p if p.startswith("/") else "~/" + p)
                  for p in patterns}
        return lambda topic: topic in wanted

    def _open_recorder(self, path: str, values: dict, model_params) -> None:
        try:
            from cfgstts_ros.recording import McapRecorder
        except ImportError as exc:
            raise OutputError(f"record:=true but cfgstts_ros.recording cannot be imported "
                              f"({exc}); set record:=false to run without recording") from None
        os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
        meta = {
            "package_version": cfgstts_ros.__version__,
            "node": self._node.get_fully_qualified_name(),
            "parameters": json.dumps(values, sort_keys=True),
            "model_config": json.dumps(model_params.to_dict(), sort_keys=True),
            "model_config_source": str(model_params.source),
            "config_hash": model_params.config_hash(),
            "sim_time_epoch_ns": str(self._epoch_ns),
        }
        try:
            self.recorder = McapRecorder(path, metadata={"cfgstts_ros": meta})
        except Exception as exc:  # the library's errors name path and reason
            raise OutputError(f"cannot start recording {path!r}: {exc}") from None
        for key, pub in self.pubs.items():
            topic = pub.topic_name
            if self._selected(topic):
                self._channels[key] = self.recorder.add_channel(
                    topic, type_name(pub.msg_type), qos_yaml(self._qos[key]))
        self._log.info(f"recording to {path}")

    def add_command_channel(self, key: str, topic: str, msg_type, qos: QoSProfile) -> None:
        """Register a command topic (resolved name) for recording, if selected."""
        if self.recorder is not None and self._selected(topic):
            self._channels[key] = self.recorder.add_channel(topic, type_name(msg_type), qos_yaml(qos))

    # -- extra outputs (health bench, cfgstts_ros.ros.health_io) ----------------------
    def add_output(self, key: str, name: str, msg_type, qos: QoSProfile) -> None:
        """Create a publisher for an extra output and record it like the others."""
        pub = self._node.create_publisher(msg_type, name, qos)
        self.pubs[key], self._qos[key] = pub, qos
        if self.recorder is not None and self._selected(pub.topic_name):
            self._channels[key] = self.recorder.add_channel(
                pub.topic_name, type_name(msg_type), qos_yaml(qos))

    def emit_raw(self, key: str, data: bytes, sim_ns: int) -> None:
        """Publish serialized bytes on an output's topic and record them (sim time, ns)."""
        self._emit_raw(key, data, sim_ns)

    def _open_rerun(self, values: dict, rrd_path: str, model_params) -> None:
        try:
            from cfgstts_ros.viz import RerunMirror
        except ImportError as exc:
            raise OutputError(f"rerun:={values['rerun']} but cfgstts_ros.viz cannot be imported "
                              f"({exc}); set rerun:=off to run without Rerun") from None
        os.makedirs(os.path.dirname(rrd_path) or ".", exist_ok=True)
        try:
            self.rerun = RerunMirror(values["rerun"], rrd_path=rrd_path, url=values["rerun_url"],
                                     params=model_params)
        except Exception as exc:
            raise OutputError(f"cannot start the Rerun mirror (rerun:={values['rerun']}): {exc}") from None

    # -- per chunk -----------------------------------------------------------------------
    def _emit_raw(self, key: str, data: bytes, sim_ns: int, wall_ns: int | None = None) -> None:
        """Publish serialized bytes on ``key``'s topic and record the same bytes
        (publish time = wall_ns, default now)."""
        self.pubs[key].publish(data)
        ch, rec = self._channels.get(key), self.recorder   # the disk guard may stop it
        if ch is not None and rec is not None:
            rec.write(ch, data, self._epoch_ns + sim_ns,
                      time.time_ns() if wall_ns is None else int(wall_ns))

    def _emit(self, key: str, msg, sim_ns: int) -> None:
        """Publish a message object (serialized once, for the wire and the recording)."""
        self._emit_raw(key, serialize_message(msg), sim_ns)

    def publish_chunk(self, res, labels: dict[str, str], end_ns: int, monitor_idx, monitor_ns,
                      mesh_names) -> None:
        """Publish one chunk on every output topic, then /clock; record; mirror to Rerun.

        res: ChunkResult (t_s already in node sim time). labels: dim[1] labels of the
        tables. end_ns: sim time of the chunk's last sample, ns. monitor_idx (m,) /
        monitor_ns (m,): the decimated ~/mesh_state samples and their sim times, ns.
        """
        t = res.t_s
        self._emit_raw("contact_force", cdr.table(t, res.contact_force_N, labels["contact_force"]), end_ns)
        self._emit_raw("dte", cdr.table(t, res.dte_m, labels["dte"]), end_ns)
        self._emit_raw("lsc", cdr.table(t, res.lsc, labels["lsc"]), end_ns)
        if self._mesh_enc is None:
            self._mesh_enc = cdr.JointStateEncoder(mesh_names)
        for i, ns in zip(monitor_idx, monitor_ns):
            self._emit_raw("mesh_state", self._mesh_enc(
                int(ns), res.dte_m[i], res.dte_rate_m_s[i], res.contact_force_N[i]), int(ns))
        op = conv.operating_point_arrays(res)
        self._emit_raw("operating_point", self._op_enc(
            end_ns, op["position"], op["velocity"], op["effort"]), end_ns)
        self._emit_raw("clock", cdr.clock(end_ns), end_ns)
        if self.rerun is not None:
            try:
                self.rerun.log_chunk(res)
            except Exception as exc:  # the mirror is optional: report once, carry on
                self.rerun_error = f"{type(exc).__name__}: {exc}"
                self._log.error(f"Rerun mirror failed, disabling it: {self.rerun_error}")
                self._close_rerun()

    def publish_diagnostics(self, msg: DiagnosticArray, sim_ns: int) -> None:
        self._emit("diagnostics", msg, sim_ns)

    def publish_event(self, event_json: str, sim_ns: int, wall_ns: int | None = None) -> None:
        """~/events. A reset is recorded with the wall time its request was received as
        publish time, so that at one log time, publish time orders it among the commands
        (whose publish time is their receipt) exactly as the node applied them."""
        self._emit_raw("events", serialize_message(String(data=event_json)), sim_ns, wall_ns)

    def record_command(self, key: str, msg, apply_ns: int, received_wall_ns: int) -> None:
        """Record a command as received, at the sim time it is applied (accepted or not)."""
        ch, rec = self._channels.get(key), self.recorder
        if ch is not None and rec is not None:
            rec.write(ch, serialize_message(msg), self._epoch_ns + apply_ns,
                      received_wall_ns)

    def recording_stats(self) -> dict | None:
        """The recorder's stats; after a disk-guard stop, its final stats with the reason
        as ``error``; None when not recording."""
        if self.recorder is not None:
            return self.recorder.stats()
        if self._final_stats is not None:
            return dict(self._final_stats, error=self.stopped_reason)
        return None

    # -- disk guard ----------------------------------------------------------------------
    def free_bytes(self) -> int:
        return shutil.disk_usage(self._dir).free

    def check_disk(self) -> str | None:
        """Stop recording and the Rerun .rrd (finalized, readable) when the disk of
        recording_dir has less than recording_min_free_mb free. Returns the reason once
        stopped, else None. The simulation and the ROS outputs go on."""
        writing = self.recorder is not None or (self.rerun is not None and self._rrd)
        if self.stopped_reason is not None or not writing or self._min_free_bytes <= 0:
            return self.stopped_reason
        free = self.free_bytes()
        if free >= self._min_free_bytes:
            return None
        self.stopped_reason = (f"recording stopped: {free / 1e6:.0f} MB free in {self._dir!r}, "
                               f"below recording_min_free_mb = {self._min_free_bytes / 1e6:g} MB")
        self._log.error(self.stopped_reason + "; the simulation goes on")
        self._channels = {}
        if self._rrd and self.rerun is not None:
            self.rerun_error = self.stopped_reason
            self._close_rerun()
        self._final_stats = self.close({"stopped": self.stopped_reason}, rerun=False)
        return self.stopped_reason

    # -- shutdown ------------------------------------------------------------------------
    def _close_rerun(self) -> None:
        m, self.rerun = self.rerun, None
        if m is not None:
            try:
                m.close()
            except Exception as exc:
                self._log.warning(f"closing the Rerun mirror failed: {exc}")

    def close(self, summary: dict[str, str] | None = None, rerun: bool = True) -> dict | None:
        """Finalize the recording (with an optional summary metadata record) and, unless
        rerun=False, the Rerun mirror. Idempotent; returns the final recording stats or
        None."""
        if rerun:
            self._close_rerun()
        rec, self.recorder = self.recorder, None
        if rec is None:
            return None
        if summary:
            try:
                rec.add_metadata("cfgstts_ros_summary", summary)
            except Exception as exc:
                self._log.warning(f"could not add the summary to the recording: {exc}")
        return rec.close()
