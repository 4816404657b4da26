"""Command line: names, errors naming the bad input."""
import subprocess
import sys

import pytest

from cfgstts_ros.studies.__main__ import STUDIES, build_parser, main


def test_every_study_has_a_subcommand():
    ap = build_parser()
    for name in ("modal", "rated", "sweep", "backlash", "shaft-stiffness", "mesh-stiffness",
                 "phase", "calibrate", "report"):
        assert name in STUDIES
        assert ap.parse_args([name]).study == name


def test_bad_inputs_name_the_input(tmp_path, capsys):
    assert main(["modal", "--params", str(tmp_path / "missing.yaml")]) == 2
    assert "missing.yaml" in capsys.readouterr().err
    assert main(["sweep", "--n", "0", "--out", str(tmp_path)]) == 2
    assert "--n" in capsys.readouterr().err
    assert main(["modal", "--workers", "0"]) == 2
    assert "--workers" in capsys.readouterr().err
    assert main(["calibrate", "--fit", "mesh.nonsense", "--out", str(tmp_path)]) == 2
    assert "mesh.nonsense" in capsys.readouterr().err


def test_unknown_study_is_refused():
    r = subprocess.run([sys.executable, "-m", "cfgstts_ros.studies", "nonsense"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "nonsense" in r.stderr


@pytest.mark.parametrize("args", [["sweep", "--start", "3800", "--stop", "4200", "--n", "3",
                                   "--min-cycles", "30", "--max-cycles", "30",
                                   "--record-cycles", "8"]])
def test_sweep_cli_writes_figure_csv_and_wall_time(tmp_path, args, capsys):
    assert main(args + ["--out", str(tmp_path), "--workers", "1", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "s wall" in out
    assert (tmp_path / "sweep.csv").exists() and (tmp_path / "sweep.png").exists()
