"""cfgstts_ros.recording stays pure: no rclpy, no message packages, no rerun."""

import subprocess

from recording_helpers import PYTHON, REPO, make_env


def test_recording_package_imports_no_ros():
    code = (
        "import sys\n"
        "import cfgstts_ros.recording, cfgstts_ros.recording.playback\n"
        "import cfgstts_ros.recording.resimulate, cfgstts_ros.recording.recorded_run\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rerun') or\n"
        "             m.split('.')[0].endswith('_msgs') or m.startswith('cfgstts_ros.ros'))\n"
        "print(bad)\n"
        "sys.exit(1 if bad else 0)\n")
    out = subprocess.run([PYTHON, "-c", code], env=make_env(0), cwd=REPO, capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr
