"""Shared helpers for the recording tests: ROS env, real serialized messages."""

from __future__ import annotations

import itertools
import os
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
PYTHON = str(REPO / ".venv" / "bin" / "python") if (REPO / ".venv").exists() else sys.executable

# Domain ids 80..99 belong to tests/recording (other test folders use other ranges).
_DOMAIN_IDS = itertools.count(80 + (os.getpid() % 5) * 4)


def ros_env(domain_id: int | None = None) -> dict:
    """Environment for a subprocess that may start rclpy: loopback only, own domain."""
    env = dict(os.environ)
    env.setdefault("AMENT_PREFIX_PATH", str(REPO / ".venv"))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(next_domain_id() if domain_id is None else domain_id)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    env["PYTHONUNBUFFERED"] = "1"
    return env


def next_domain_id() -> int:
    value = next(_DOMAIN_IDS)
    return 80 + (value - 80) % 20


def setup_test_process_env() -> None:
    """Make this (pytest) process safe before anything imports rclpy."""
    os.environ.setdefault("AMENT_PREFIX_PATH", str(REPO / ".venv"))
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.setdefault("ROS_DOMAIN_ID", "99")


def float64_multi_array(values, labels=("sample", "t,a,b")):
    """A real std_msgs/Float64MultiArray for a (n, m) array, serialized by rclpy."""
    import array

    import numpy as np
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension

    values = np.asarray(values, dtype=np.float64)
    msg = Float64MultiArray()
    n, m = values.shape
    msg.layout.dim = [MultiArrayDimension(label=labels[0], size=n, stride=n * m),
                      MultiArrayDimension(label=labels[1], size=m, stride=m)]
    msg.data = array.array("d", values.tobytes())
    return msg, serialize_message(msg)
