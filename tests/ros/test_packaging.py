"""Package metadata and docs agree with the code: versions, params file, README tables."""
import os
import re
import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml

import cfgstts_ros
from cfgstts_ros.ros import params as prm

REPO = Path(__file__).resolve().parents[2]


def test_versions_agree():
    xml_version = ET.parse(REPO / "package.xml").getroot().findtext("version")
    assert xml_version == cfgstts_ros.__version__
    out = subprocess.run(["python3", "setup.py", "--version"], cwd=REPO, capture_output=True,
                         text=True, timeout=60)
    assert out.stdout.strip().splitlines()[-1] == cfgstts_ros.__version__, out.stderr


def test_package_xml_declares_the_runtime_dependencies():
    root = ET.parse(REPO / "package.xml").getroot()
    assert root.get("format") == "3"
    deps = {e.text for e in root.findall("exec_depend")}
    assert {"rclpy", "std_msgs", "sensor_msgs", "rosgraph_msgs", "diagnostic_msgs",
            "std_srvs"} <= deps
    assert root.find("export/build_type").text == "ament_python"


def test_params_file_sets_every_parameter_to_its_declared_default():
    doc = yaml.safe_load((REPO / "config" / "gearbox.yaml").read_text())
    values = doc["/**/gearbox"]["ros__parameters"]
    # YAML 1.1 reads `off` as false; the node maps it back (test_node_params)
    assert set(values) == {s.name for s in prm.SPECS}
    for s in prm.SPECS:
        assert values[s.name] == s.default, s.name


def test_readme_documents_every_parameter_topic_and_service():
    text = (REPO / "README.md").read_text()
    rows = set(re.findall(r"^\| `([A-Za-z_]+)` \|", text, flags=re.M))
    assert {s.name for s in prm.SPECS} <= rows
    for name in ("~/contact_force", "~/dte", "~/lsc", "~/mesh_state", "~/operating_point",
                 "/clock", "/diagnostics", "~/cmd/input_torque", "~/cmd/load_torque",
                 "~/cmd/speed", "~/reset", "~/set_paused", "~/events"):
        assert f"`{name}`" in text, name
    assert "make run" in text and "make test" in text
    assert "<!-- model section: lead -->" in text or "## The model in Python" in text


def _fake(path: Path, code: int) -> None:
    path.write_text(f"#!/bin/sh\nexit {code}\n")
    path.chmod(0o755)


@pytest.mark.parametrize("code,expected", [(0, 0), (5, 1), (2, 2)])
def test_ci_run_fails_when_no_test_ran(tmp_path, code, expected):
    """.ci/run with `make` replaced by a stub exiting `code`."""
    (tmp_path / ".ci").mkdir()
    shutil.copy(REPO / ".ci" / "run", tmp_path / ".ci" / "run")
    bindir = tmp_path / "bin"
    bindir.mkdir()
    _fake(bindir / "make", code)
    env = dict(os.environ, PATH=f"{bindir}:{os.environ['PATH']}")
    r = subprocess.run(["bash", str(tmp_path / ".ci" / "run")], env=env, capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == expected, r.stdout + r.stderr


@pytest.mark.parametrize("code,expected", [(0, 0), (5, 1), (1, 1)])
def test_make_test_turns_pytest_exit_5_into_failure(tmp_path, code, expected):
    """The Makefile's test recipe, with the build taken as done and a stub interpreter."""
    shutil.copy(REPO / "Makefile", tmp_path / "Makefile")
    (tmp_path / "install").mkdir()
    (tmp_path / "install" / "setup.bash").write_text("true\n")
    (tmp_path / "venv" / "bin").mkdir(parents=True)
    _fake(tmp_path / "venv" / "bin" / "python", code)
    r = subprocess.run(["make", "-s", "-C", str(tmp_path), "-o", "build", "test",
                        f"VENV={tmp_path / 'venv'}"], capture_output=True, text=True, timeout=60)
    assert r.returncode == (0 if expected == 0 else 2), r.stdout + r.stderr  # make: 2 = failed
    if code == 5:
        assert "collected no tests" in r.stdout + r.stderr
