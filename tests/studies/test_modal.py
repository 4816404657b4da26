"""Modal study: Table 4 matching, the JSON list, figures."""
import json
import subprocess
import sys

import numpy as np

from cfgstts_ros.model import PAPER_TABLE4_HZ, load_params
from cfgstts_ros.studies.modal import (PAPER_TABLE4_RPM, json_modes, modal_table,
                                       representative_modes, save_modal)


def test_table4_matched_one_to_one_within_the_estimate():
    t = modal_table(load_params())
    orders = [r["paper_order"] for r in t["modes"] if r["paper_order"]]
    assert sorted(orders) == list(range(1, 19))                 # each order exactly once
    assert t["rms_rel_error"] < 0.02
    for r in t["modes"]:
        assert r["critical_speed_rpm"] == np.float64(60 * r["frequency_hz"] / 23)
        if r["paper_order"]:
            assert r["rel_error"] == (r["frequency_hz"] - r["paper_hz"]) / r["paper_hz"]
    assert len(t["unmatched"]) == len(t["modes"]) - 18


def test_paper_critical_speeds_are_its_frequencies_over_the_tooth_number():
    # Table 4's own rule n = 60 f / Zp (checks our transcription of both columns)
    for f, n in zip(PAPER_TABLE4_HZ, PAPER_TABLE4_RPM):
        assert abs(60 * f / 23 - n) / n < 2e-3


def test_opposed_variant_fits_table4_worse():
    paper = modal_table(load_params())["rms_rel_error"]
    opposed = modal_table(load_params(overrides={"geometry": {"variant": "opposed"}}))
    assert opposed["rms_rel_error"] > 2 * paper


def test_figures_and_files(tmp_path):
    t = modal_table(load_params())
    out = save_modal(t, tmp_path)
    for k in ("csv", "table_png", "shapes_png"):
        assert out[k].stat().st_size > 1000
    reps = representative_modes(t["modal"])
    assert set(reps) <= {"translation", "torsion", "coupled"} and len(reps) >= 2
    assert json.loads((tmp_path / "modal.json").read_text()) == json.loads(
        json.dumps(json_modes(t)))


def test_cli_modal_json_prints_only_json():
    r = subprocess.run([sys.executable, "-m", "cfgstts_ros.studies", "modal", "--json"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    modes = json.loads(r.stdout)
    f = [m["frequency_hz"] for m in modes]
    assert f == sorted(f) and all(x > 0 for x in f)
    for m in modes:
        assert {"frequency_hz", "critical_speed_rpm", "kind", "paper_hz", "paper_order"} <= set(m)
    matched = [m for m in modes if m["paper_hz"] is not None]
    assert sorted(m["paper_hz"] for m in matched) == sorted(PAPER_TABLE4_HZ)
