"""The health bench in the live node, over real DDS on loopback: a scenario run, runtime
fault commands (accepted and rejected), the latched ground truth, sensor topics, and
all of it in the node's recording (read back with mcap_ros2)."""
import json

import numpy as np
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray, String

NS = "/gearbox"

SCENARIO = """
name: node_short
duration_s: 2.5
load_torque:
  - {t_s: 0.5, type: step, value_Nm: [15000.0, 900.0]}
sensors:
  seed: 5
  rate_hz: 10000.0
  accelerometers: {gears: [left_input, tail], noise_m_s2: 0.2}
faults:
  - {type: root_crack, gear: left_input, tooth: 3, onset_s: 0.3, ramp_s: 0.5}
"""


def _read(path):
    msgs = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        for _, ch, m, d in reader.iter_decoded_messages():
            msgs.setdefault(ch.topic, []).append((m.log_time, d))
    return msgs, meta


def test_health_node_runs_a_scenario_takes_fault_commands_and_records_ground_truth(
        gearbox, ros_probe, tmp_path):
    (tmp_path / "s.yaml").write_text(SCENARIO)
    probe = ros_probe()
    acc = f"{NS}/sensors/accel"
    probe.subscribe(acc, Float64MultiArray)
    node = gearbox("-p", f"scenario:={tmp_path / 's.yaml'}", "-p", "real_time_factor:=1.0",
                   record=True)
    assert probe.wait_for(lambda: probe.count(acc) >= 5, 60), node.output()
    names = probe.messages(acc)[-1].layout.dim[1].label.split(",")
    assert names == ["t_s", "left_input.x", "left_input.y", "left_input.z", "tail.x", "tail.y", "tail.z"]

    cmd = probe.publisher(f"{NS}/cmd/fault", String)
    assert probe.wait_for(lambda: cmd.get_subscription_count() > 0, 10)
    cmd.publish(String(data="{type: spall, gear: tail, tooth: 99}"))            # rejected
    cmd.publish(String(data=json.dumps({"type": "spall", "gear": "tail", "tooth": 2,
                                        "name": "tail_spall"})))                 # accepted
    assert node.wait_output("rejected fault command", 10), node.output()
    assert "cmd/fault.tooth" in node.output() and "0..22" in node.output()
    assert node.wait_output("fault 'tail_spall'", 10), node.output()

    # a late joiner on the latched topic gets the current ground truth at once
    got = []
    qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
    probe.node.create_subscription(String, f"{NS}/faults", lambda m: got.append(m.data), qos)
    assert probe.wait_for(lambda: any("tail_spall" in g for g in got), 10)
    # removed by name: the latched state follows
    cmd.publish(String(data="{remove: tail_spall}"))
    assert probe.wait_for(lambda: got and "tail_spall" not in got[-1], 10), got[-1:]
    cmd.publish(String(data="{remove: no_such_fault}"))                       # rejected
    assert node.wait_output("no active fault named 'no_such_fault'", 10), node.output()

    assert node.wait(30) == 0, node.output()                  # stops at the scenario's end
    rec = sorted((tmp_path / "recordings").glob("*.mcap"))
    assert len(rec) == 1
    msgs, meta = _read(rec[0])
    params = json.loads(meta["cfgstts_ros"]["parameters"])
    assert params["scenario"].endswith("s.yaml") and params["duration_s"] == 2.5
    epoch = int(meta["cfgstts_ros"]["sim_time_epoch_ns"])
    for topic in ("sensors/accel", "sensors/tacho", "sensors/torque", "faults", "cmd/fault"):
        assert f"{NS}/{topic}" in msgs, topic
    # both commands recorded as received, the rejected one too
    assert [m.data for _, m in msgs[f"{NS}/cmd/fault"]][0].startswith("{type: spall")
    gts = [(t - epoch, json.loads(m.data)) for t, m in msgs[f"{NS}/faults"]]
    crack = [(t, g["faults"][0]["severity"]) for t, g in gts]
    assert crack[0] == (0, 0.0)
    assert max(s for _, s in crack) == 1.0
    assert any("tail_spall" in [f["name"] for f in g["faults"]] for _, g in gts)
    # sensor data contiguous over the whole run at the sensor rate
    a = np.concatenate([np.array(m.data).reshape(m.layout.dim[0].size, m.layout.dim[1].size)
                        for _, m in msgs[acc]])
    assert np.allclose(np.diff(a[:, 0]), 1e-4) and abs(a[-1, 0] - 2.5) < 1e-9
    # the scenario's load step reached the model: the applied torque in operating_point
    op = [(t - epoch, m.effort[2]) for t, m in msgs[f"{NS}/operating_point"]]
    assert all(e == 19530.0 for t, e in op if t <= 0.5e9) and op[-1][1] == 15000.0


def test_health_node_refuses_a_bad_scenario_naming_the_field(gearbox, tmp_path):
    (tmp_path / "bad.yaml").write_text("duration_s: 2\nspeed:\n  - {t_s: 1.0, rpm: 5000}\n"
                                       "  - {t_s: 0.5, rpm: 6000}\n")
    node = gearbox("-p", f"scenario:={tmp_path / 'bad.yaml'}")
    assert node.wait(60) == 2, node.output()
    out = node.output()
    assert "'scenario'" in out and "bad.yaml" in out and "speed[1].t_s" in out and "backwards" in out


def test_health_monitor_example_reports_indicators_of_a_cracked_pinion(gearbox, ros_probe, tmp_path):
    (tmp_path / "crack.yaml").write_text(
        "name: crack\nduration_s: 4.0\nsensors: {seed: 1, accelerometers: {gears: [left_input], "
        "gain: 1.0e-2, noise_m_s2: 1.0}}\n"
        "faults: [{type: root_crack, gear: left_input, tooth: 3}]\n")
    probe = ros_probe()
    topic = "/monitor_example/indicators"
    probe.subscribe(topic, String)
    import sys
    mon = gearbox("-p", "window_s:=1.0", "-p", "period_s:=0.5",
                  cmd=[sys.executable, "-m", "cfgstts_ros.ros.monitor_example"])
    node = gearbox("-p", f"scenario:={tmp_path / 'crack.yaml'}", "-p", "real_time_factor:=1.0")
    assert probe.wait_for(lambda: probe.count(topic) >= 2, 60), node.output() + mon.output()
    rep = json.loads(probe.messages(topic)[-1].data)
    assert rep["channel"] == "left_input.x" and rep["gear"] == "left_input"
    assert abs(rep["pinion_hz"] - 7600 / 60) < 0.5
    # the crack's sidebands at the pinion's rotation frequency (healthy: ~1e-4, test_health_scenario)
    assert rep["sideband_energy_ratio"] > 0.01, rep
    for k in ("rms", "kurtosis", "fm4"):
        assert np.isfinite(rep[k])
