"""One scenario -> one MCAP recording, offline, in the gearbox node's format.

The recording holds what the node records for the same run (topic names of a node
named ``gearbox``, types, QoS, CDR encoding by the node's own encoders
:mod:`cfgstts_ros.ros.cdr`, log time = epoch + sim time) plus the health bench's
topics: the sensor tables and the fault ground truth ``/gearbox/faults`` (latched).
/diagnostics (wall-clock health of a live loop) has no offline meaning and is left
out. No ROS graph and no rclpy: bytes go straight to :class:`McapRecorder`.

Metadata record ``cfgstts_ros``: package version, ``node`` = ``offline:scenarios``,
the scenario text and path, the resolved model configuration and its hash, the
sim-time epoch (ns), like the node's.
"""
from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Callable

import numpy as np

import cfgstts_ros
from cfgstts_ros.health.run import build_simulator, run_scenario
from cfgstts_ros.health.scenario import Scenario
from cfgstts_ros.recording import McapRecorder, QosSpec, qos_to_yaml
from cfgstts_ros.ros import cdr

NODE = "/gearbox"
F64MA = "std_msgs/msg/Float64MultiArray"
JOINT = "sensor_msgs/msg/JointState"
TABLE_QOS = qos_to_yaml([QosSpec(depth=50)])
DEFAULT_QOS = qos_to_yaml([QosSpec(depth=10)])
MONITOR_QOS = qos_to_yaml([QosSpec(depth=100)])
LATCHED_QOS = qos_to_yaml([QosSpec(depth=1, durability="transient_local")])

#: (key, topic, type, offered QoS YAML): the node's topics, then the health topics.
TOPICS = (
    ("contact_force", f"{NODE}/contact_force", F64MA, TABLE_QOS),
    ("dte", f"{NODE}/dte", F64MA, TABLE_QOS),
    ("lsc", f"{NODE}/lsc", F64MA, TABLE_QOS),
    ("mesh_state", f"{NODE}/mesh_state", JOINT, MONITOR_QOS),
    ("operating_point", f"{NODE}/operating_point", JOINT, DEFAULT_QOS),
    ("clock", "/clock", "rosgraph_msgs/msg/Clock", DEFAULT_QOS),
    ("accel", f"{NODE}/sensors/accel", F64MA, TABLE_QOS),
    ("tacho", f"{NODE}/sensors/tacho", F64MA, TABLE_QOS),
    ("torque", f"{NODE}/sensors/torque", F64MA, TABLE_QOS),
    ("faults", f"{NODE}/faults", "std_msgs/msg/String", LATCHED_QOS),
)
MONITOR_RATE_HZ = 200.0


def string_msg(text: str) -> bytes:
    """std_msgs/String, CDR."""
    w = cdr.CdrWriter()
    w.string(text)
    return w.getvalue()


def output_path(sc: Scenario, out_dir: str | os.PathLike) -> Path:
    return Path(out_dir) / f"{sc.name}.mcap"


def record_scenario(sc: Scenario, out_dir: str | os.PathLike,
                    progress: Callable[[float], None] | None = None,
                    epoch_ns: int | None = None) -> dict:
    """Run ``sc`` and write ``<out_dir>/<name>.mcap``. progress(sim_time_s) is called
    after every chunk. Returns the recorder's stats plus ``sim_time_s`` and ``wall_s``."""
    from cfgstts_ros.model import LSC_NAMES, MESH_NAMES
    from cfgstts_ros.ros.conversions import OPERATING_POINT_NAMES, column_label, operating_point_arrays
    t_wall = time.perf_counter()
    sim = build_simulator(sc)
    epoch = time.time_ns() if epoch_ns is None else int(epoch_ns)
    path = output_path(sc, out_dir)
    path.parent.mkdir(parents=True, exist_ok=True)
    meta = {"package_version": cfgstts_ros.__version__, "node": "offline:scenarios",
            "scenario": sc.text, "scenario_source": sc.source, "scenario_name": sc.name,
            "model_config": json.dumps(sim.params.to_dict(), sort_keys=True),
            "model_config_source": str(sim.params.source),
            "config_hash": sim.params.config_hash(), "sim_time_epoch_ns": str(epoch),
            "output_rate_hz": repr(sim.output_rate_hz), "sensor_rate_hz": repr(sc.sensors.rate_hz)}
    rec = McapRecorder(path, metadata={"cfgstts_ros": meta}, fsync=False)
    ch = {k: rec.add_channel(topic, typ, qos) for k, topic, typ, qos in TOPICS}
    labels = {"contact_force": column_label(MESH_NAMES), "dte": column_label(MESH_NAMES),
              "lsc": column_label(LSC_NAMES)}
    slabels = {k: column_label(v) for k, v in (("accel", sc.sensors.accel_labels),
                                                 ("tacho", sc.sensors.tacho_labels),
                                                 ("torque", sc.sensors.torque_labels))}
    mesh_enc = cdr.JointStateEncoder(MESH_NAMES)
    op_enc = cdr.JointStateEncoder(OPERATING_POINT_NAMES)
    rate = sim.output_rate_hz
    mon_dec = max(1, int(round(rate / MONITOR_RATE_HZ)))
    ns = lambda k: np.rint(np.asarray(k, np.int64) * (1e9 / rate)).astype(np.int64)  # noqa: E731
    sim_s = 0.0
    try:
        for out in run_scenario(sc, sim=sim):
            r = out.result
            if out.faults is not None:   # ground truth first: it holds from this chunk on
                at = int(ns(int(round(out.t0_s * rate))))
                rec.write(ch["faults"], string_msg(json.dumps(out.faults, sort_keys=True)),
                          epoch + at, time.time_ns())
            if not len(r):
                continue
            gk = np.rint(r.t_s * rate).astype(np.int64)
            end = int(ns(gk[-1]))
            wall = time.time_ns()
            log = epoch + end
            t = r.t_s
            rec.write(ch["contact_force"], cdr.table(t, r.contact_force_N, labels["contact_force"]), log, wall)
            rec.write(ch["dte"], cdr.table(t, r.dte_m, labels["dte"]), log, wall)
            rec.write(ch["lsc"], cdr.table(t, r.lsc, labels["lsc"]), log, wall)
            for i in np.flatnonzero(gk % mon_dec == 0):
                s_ns = int(ns(gk[i]))
                rec.write(ch["mesh_state"], mesh_enc(s_ns, r.dte_m[i], r.dte_rate_m_s[i],
                                                     r.contact_force_N[i]), epoch + s_ns, wall)
            op = operating_point_arrays(r)
            rec.write(ch["operating_point"], op_enc(end, op["position"], op["velocity"],
                                                    op["effort"]), log, wall)
            for k in ("accel", "tacho", "torque"):
                st, sv = out.sensors[k]
                if len(st):
                    rec.write(ch[k], cdr.table(st, sv, slabels[k]), log, wall)
            rec.write(ch["clock"], cdr.clock(end), log, wall)
            sim_s = float(t[-1])
            if progress is not None:
                progress(sim_s)
        status = sim.status_message
    finally:
        stats = rec.close()
    stats = dict(stats or {})
    stats.update(sim_time_s=sim_s, wall_s=time.perf_counter() - t_wall, status=status,
                 path=str(path), name=sc.name)
    return stats
