"""Subscriber process for the replay tests (run as a script, never imported by pytest).

    probe_subscriber.py OUT.json TOPIC=TYPE[=COUNT] ... [--idle S] [--timeout S]

Subscribes with raw=True (the bytes as sent), reliable, keep_all; stamps every
arrival with time.monotonic_ns(); prints "ready" once subscriptions exist; ends when
every COUNT is reached (then waits --idle more seconds for extras), after --quiet-s
without messages once some arrived, or at --timeout;
writes {topic: [[arrival_ns, hex], ...]} to OUT.json.
"""
import argparse
import importlib
import json
import time

import rclpy
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy


def main():
    p = argparse.ArgumentParser()
    p.add_argument("out")
    p.add_argument("specs", nargs="+")
    p.add_argument("--idle", type=float, default=0.5)
    p.add_argument("--timeout", type=float, default=30.0)
    p.add_argument("--quiet-s", type=float, default=None,
                   help="also stop once something arrived and then nothing for this long")
    a = p.parse_args()
    rclpy.init()
    node = rclpy.create_node("probe_subscriber")
    got, want = {}, {}
    qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
    for spec in a.specs:
        parts = spec.split("=")
        topic, type_name = parts[0], parts[1]
        if len(parts) > 2:
            want[topic] = int(parts[2])
        pkg, sub, name = type_name.split("/")
        cls = getattr(importlib.import_module(f"{pkg}.{sub}"), name)
        got[topic] = []
        node.create_subscription(
            cls, topic, lambda data, t=topic: got[t].append([time.monotonic_ns(), data.hex()]),
            qos, raw=True)
    print("ready", flush=True)
    deadline = time.monotonic() + a.timeout
    done_at = None
    last = [None]
    while time.monotonic() < deadline:
        before = sum(len(v) for v in got.values())
        rclpy.spin_once(node, timeout_sec=0.01)
        if sum(len(v) for v in got.values()) != before:
            last[0] = time.monotonic()
        if a.quiet_s is not None and last[0] is not None and \
                time.monotonic() - last[0] > a.quiet_s:
            break
        if done_at is None and want and all(len(got[t]) >= n for t, n in want.items()):
            done_at = time.monotonic()
        if done_at is not None and time.monotonic() - done_at > a.idle:
            break
    with open(a.out, "w") as f:
        json.dump(got, f)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
