"""cfgstts_ros.health is pure: no rclpy, mcap or rerun, even after a full scenario run."""
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def test_health_package_imports_no_ros_mcap_or_rerun():
    code = ("import sys\n"
            "from cfgstts_ros.health import scenario_from_dict\n"
            "from cfgstts_ros.health.run import collect\n"
            "collect(scenario_from_dict({'duration_s': 0.02, 'faults': [{'type': 'spall', "
            "'gear': 'tail', 'tooth': 1}]}))\n"
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
            "('rclpy', 'mcap', 'rerun', 'std_msgs', 'mcap_ros2'))\n"
            "print(bad)\n")
    p = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True,
                       timeout=120, env={"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin",
                                         "HOME": str(Path.home())})
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip().splitlines()[-1] == "[]"
