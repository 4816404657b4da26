"""The health bench inside the gearbox node: scenario, runtime faults, sensor topics.

The node calls three hooks (a delimited block in gearbox.py):

- ``load_node_scenario(values)`` right after the parameters are declared: reads the
  ``scenario`` file (validated; a bad file stops start-up naming file, field, value and
  what is allowed) and lets its ``model`` and ``initial`` sections set the simulator's
  parameters (``speed_mode``, ``speed_rpm``, torques, ``output_rate_hz``, and
  ``model_config``/``geometry`` when given), and its ``duration_s`` the run's duration
  when ``duration_s`` is 0. The values recorded in the MCAP are the resolved ones.
- ``HealthIO.before_chunk(chunk_s)`` in the chunk, under the node's lock, after the
  commands: applies queued fault commands, then the scenario's set-points and the
  faults' severities at the chunk start (model sim time: a reset restarts the
  scenario; runtime faults stay), and publishes the ground truth when it changed.
- ``HealthIO.after_chunk(res, end_ns)``: the virtual sensors of the chunk.

Topics (all recorded by the node's recorder, like its other outputs):

| topic | type | QoS | data |
|---|---|---|---|
| ``~/faults`` | std_msgs/String | reliable, transient_local, depth 1 | JSON ground truth (faults, severities, tooth engagement, rotation frequency), on every change |
| ``~/cmd/fault`` | std_msgs/String | reliable | YAML/JSON: one fault spec (added or replaced by name; onset defaults to now), ``{remove: name}`` or ``{clear: true}`` |
| ``~/sensors/accel`` | Float64MultiArray | as the tables | t_s, <gear>.<axis> (m/s^2) |
| ``~/sensors/tacho`` | Float64MultiArray | as the tables | t_s, <member>.angle_rad, <member>.pulse_time_s (NaN = no pulse) |
| ``~/sensors/torque`` | Float64MultiArray | as the tables | t_s, left/right input shaft torque (N m) |

A rejected fault command logs a warning with its reason (the field, value and allowed
values), is counted, and is still recorded.
"""
from __future__ import annotations

import json
from collections import deque
import time

import yaml
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64MultiArray, String

from cfgstts_ros.health.faults import FaultError
from cfgstts_ros.health.scenario import ScenarioDriver, ScenarioError, load_scenario
from cfgstts_ros.health.sensors import SensorConfig, SensorConfigError, VirtualSensors
from cfgstts_ros.ros import cdr
from cfgstts_ros.ros.conversions import column_label
from cfgstts_ros.ros.outputs import DEFAULT_QOS, TABLE_QOS

LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
SENSOR_TOPICS = (("accel", "~/sensors/accel"), ("tacho", "~/sensors/tacho"),
                 ("torque", "~/sensors/torque"))


class HealthSetupError(RuntimeError):
    """The scenario or sensor set-up is invalid; the message says what and why."""


def load_node_scenario(values: dict):
    """Load ``values['scenario']`` (None if empty) and resolve the parameters it sets
    (see module doc); ``values`` is updated in place."""
    path = values.get("scenario", "")
    if not path:
        return None
    try:
        sc = load_scenario(path)
    except ScenarioError as exc:
        raise HealthSetupError(f"parameter 'scenario' = {path!r} is invalid: {exc}") from None
    values.update(speed_mode=sc.speed_mode, speed_rpm=sc.initial_speed_rpm,
                  input_torque_Nm=list(sc.initial_input_torque_Nm),
                  load_torque_Nm=list(sc.initial_load_torque_Nm),
                  output_rate_hz=sc.output_rate_hz)
    if sc.model_config:
        values["model_config"] = sc.model_config
    if sc.geometry:
        values["geometry"] = sc.geometry
    if not values.get("duration_s"):
        values["duration_s"] = sc.duration_s
    return sc


class HealthIO:
    """Scenario driver, runtime faults and virtual sensors of one gearbox node."""

    def __init__(self, node, values: dict, sim, sink, scenario=None) -> None:
        self._node, self._sim, self._sink = node, sim, sink
        self._log = node.get_logger()
        self.scenario = scenario
        self.driver = ScenarioDriver(sim, scenario)
        self.sensors_on = bool(values.get("sensors", True))
        cfg = scenario.sensors if scenario is not None else SensorConfig(
            rate_hz=float(values.get("sensor_rate_hz", sim.output_rate_hz)))
        try:
            self._make_sensors = lambda: VirtualSensors(cfg, sim.output_rate_hz)
            self.sensors = self._make_sensors() if self.sensors_on else None
        except SensorConfigError as exc:
            raise HealthSetupError(f"parameter 'sensor_rate_hz' / scenario sensors: {exc}") from None
        self._pending: deque = deque()
        self.accepted = self.rejected = 0
        self.last_rejection = ""
        self._last_model_t = -1.0
        sink.add_output("faults", "~/faults", String, LATCHED_QOS)
        if self.sensors is not None:
            self._labels = {k: column_label(v) for k, v in self.sensors.labels.items()}
            for key, name in SENSOR_TOPICS:
                sink.add_output("sensor_" + key, name, Float64MultiArray, TABLE_QOS)
        sub = node.create_subscription(
            String, "~/cmd/fault", lambda m: self._pending.append((m, time.time_ns())), DEFAULT_QOS)
        sink.add_command_channel("cmd_fault", sub.topic_name, String, DEFAULT_QOS)
        if scenario is not None:
            self._log.info(f"scenario {scenario.name} ({scenario.source}): "
                           f"{scenario.duration_s:g} s, {len(self.driver.faults)} fault(s)")

    # -- loop thread, under the node's lock ----------------------------------------------
    def before_chunk(self, chunk_s: float, start_ns: int) -> None:
        """Apply fault commands, the scenario and the faults for the coming chunk."""
        t_model = self._sim.t_s
        if t_model < self._last_model_t and self.sensors is not None:   # the node was reset
            self.sensors = self._make_sensors()
        self._last_model_t = t_model
        while self._pending:
            msg, recv_ns = self._pending.popleft()
            self._fault_command(msg.data, t_model)
            self._sink.record_command("cmd_fault", msg, start_ns, recv_ns)
        if self.driver.before_chunk(t_model, chunk_s):
            gt = self.driver.ground_truth(t_model)
            self._sink.emit_raw("faults", serialize_message(String(data=json.dumps(gt, sort_keys=True))),
                                start_ns)

    def _fault_command(self, text: str, t_model: float) -> None:
        try:
            try:
                spec = yaml.safe_load(text)
            except yaml.YAMLError as exc:
                raise FaultError(f"not YAML/JSON: {exc}") from None
            if isinstance(spec, dict) and set(spec) == {"remove"}:
                self.driver.remove_fault(str(spec["remove"]))
                what = f"removed fault {spec['remove']!r}"
            elif isinstance(spec, dict) and set(spec) == {"clear"} and spec["clear"] is True:
                self.driver.clear_faults()
                what = "cleared every fault"
            else:
                f = self.driver.add_fault(spec, t_model, where="cmd/fault")
                what = f"fault {f.name!r} from {f.onset_s:.3f} s (severity {f.severity:g}, ramp {f.ramp_s:g} s)"
            self.accepted += 1
            self._log.info(f"cmd/fault: {what}")
        except (FaultError, TypeError, ValueError) as exc:
            self.rejected += 1
            self.last_rejection = str(exc)
            self._log.warning(f"rejected fault command: {exc}")   # rare, human-issued: never throttled

    def after_chunk(self, res, end_ns: int) -> None:
        """Publish (and record) the sensor tables of a chunk (res.t_s in node sim time)."""
        if self.sensors is None or not len(res):
            return
        out = self.sensors.process(res, self.driver.shaft_kt())
        for key, _ in SENSOR_TOPICS:
            t, v = out[key]
            if len(t):
                self._sink.emit_raw("sensor_" + key, cdr.table(t, v, self._labels[key]), end_ns)
