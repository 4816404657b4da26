"""``monitor_example``: an example condition-monitoring consumer of the gearbox's sensors.

Subscribes to ``/gearbox/sensors/accel`` (one column, by label) and
``/gearbox/sensors/tacho`` (the input shaft's once-per-rev pulses give the speed), keeps
the last ``window_s`` of samples, and every ``period_s`` of sim time computes the
classic indicators of cfgstts_ros.health.indicators (RMS, kurtosis, FM4, sideband
energy ratio around the mesh harmonics at the watched gear's rotation frequency, and the
kurtosis and FM4 of the time-synchronous average over that gear's revolutions when its
tacho is available), publishes them as JSON on ``~/indicators`` (std_msgs/String) and logs them.

    ros2 run cfgstts_ros monitor_example --ros-args -p channel:=left_input.x -p gear:=left_input

Parameters: ``accel_topic``, ``tacho_topic``, ``channel`` (accel column label), ``gear``
(whose rotation the sidebands and TSA follow: a GEAR_NAMES entry), ``window_s``,
``period_s`` (s of sim time).
"""
from __future__ import annotations

import json
import sys

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray, String

from cfgstts_ros.health import indicators as ind
from cfgstts_ros.model.topology import GEAR_NAMES

ZP, ZG = 23, 143      # tooth counts of the shipped gearbox (mesh frequency = Zp x pinion)


class MonitorExample(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("monitor_example", **kwargs)
        p = {n: self.declare_parameter(n, d).value for n, d in (
            ("accel_topic", "/gearbox/sensors/accel"), ("tacho_topic", "/gearbox/sensors/tacho"),
            ("channel", "left_input.x"), ("gear", "left_input"), ("window_s", 1.0),
            ("period_s", 1.0))}
        if p["gear"] not in GEAR_NAMES:
            raise ValueError(f"parameter 'gear' = {p['gear']!r}: allowed one of {', '.join(GEAR_NAMES)}")
        if not (p["window_s"] > 0 and p["period_s"] > 0):
            raise ValueError("parameters 'window_s' and 'period_s' must be > 0 s")
        self.p = p
        self.ratio = 1.0 if GEAR_NAMES.index(p["gear"]) < 5 else ZP / ZG
        self._t = np.zeros(0)
        self._x = np.zeros(0)
        self._pulses: list[float] = []          # input-shaft pulse times (s)
        self._gear_pulses: list[float] = []     # the watched gear's pulse times, if any
        self._next = None
        qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
        self.pub = self.create_publisher(String, "~/indicators", 10)
        self.create_subscription(Float64MultiArray, p["accel_topic"], self._on_accel, qos)
        self.create_subscription(Float64MultiArray, p["tacho_topic"], self._on_tacho, qos)

    @staticmethod
    def _table(msg):
        names = msg.layout.dim[1].label.split(",")
        a = np.frombuffer(msg.data, np.float64).reshape(msg.layout.dim[0].size, msg.layout.dim[1].size)
        return names, a

    def _on_tacho(self, msg) -> None:
        names, a = self._table(msg)
        for col, store in (("left_input_shaft.pulse_time_s", self._pulses),
                           (f"{self.p['gear']}.pulse_time_s", self._gear_pulses)):
            if col in names:
                v = a[:, names.index(col)]
                store.extend(v[np.isfinite(v)].tolist())
                del store[:-1000]

    def _on_accel(self, msg) -> None:
        names, a = self._table(msg)
        if self.p["channel"] not in names:
            self.get_logger().error(f"channel {self.p['channel']!r} not in {names[1:]}",
                                    throttle_duration_sec=5.0)
            return
        t, x = a[:, 0], a[:, names.index(self.p["channel"])]
        if len(self._t) and len(t) and t[0] <= self._t[-1]:      # sim time went back: restart
            self._t, self._x, self._pulses[:], self._gear_pulses[:] = np.zeros(0), np.zeros(0), [], []
            self._next = None
        self._t = np.r_[self._t, t]
        self._x = np.r_[self._x, x]
        keep = self._t >= self._t[-1] - self.p["window_s"]
        self._t, self._x = self._t[keep], self._x[keep]
        if self._next is None:
            self._next = self._t[0] + self.p["window_s"]
        if self._t[-1] >= self._next:
            self._next += self.p["period_s"]
            self._report()

    def _report(self) -> None:
        pulses = np.array(self._pulses)
        pulses = pulses[pulses >= self._t[0]]
        if len(pulses) < 3:
            return
        f_pin = 1.0 / np.mean(np.diff(pulses))
        fs = 1.0 / np.mean(np.diff(self._t))
        f_rot = f_pin * self.ratio
        out = ind.condition_indicators(self._x, fs, ZP * f_pin, f_rot)
        gp = [g for g in self._gear_pulses if g >= self._t[0]]
        if len(gp) >= 3:
            avg = ind.tsa(self._x, self._t, gp)
            out["tsa_kurtosis"] = ind.kurtosis(avg)
            out["tsa_fm4"] = ind.fm4_tsa(avg, ZP if self.ratio == 1.0 else ZG)
        out.update(sim_time_s=float(self._t[-1]), pinion_hz=float(f_pin), rotation_hz=float(f_rot),
                   channel=self.p["channel"], gear=self.p["gear"])
        self.pub.publish(String(data=json.dumps(out, sort_keys=True)))
        self.get_logger().info(
            f"t={out['sim_time_s']:.2f} s {self.p['channel']}: RMS {out['rms']:.3g} m/s^2, "
            f"kurtosis {out['kurtosis']:.2f}, FM4 {out['fm4']:.2f}, "
            f"SER({self.p['gear']} {f_rot:.1f} Hz) {out['sideband_energy_ratio']:.3g}")


def main(args=None) -> int:
    rclpy.init(args=args)
    node = None
    try:
        node = MonitorExample()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as exc:
        print(f"[monitor_example] cannot start: {exc}", file=sys.stderr)
        return 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
