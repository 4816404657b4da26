"""Configuration loading and validation."""
import pytest

from cfgstts_ros.model import ParameterError, load_params
from cfgstts_ros.model.params import yaml_load


def test_default_config_loads_with_provenance():
    p = load_params()
    assert p.geometry.pinion_teeth == 23 and p.geometry.face_gear_teeth == 143
    assert p.mesh.mean_stiffness_N_m == 4.1178e8
    assert p.rated.speed_rpm == 7600.0
    assert p.mesh_damping_N_s_m == 1200.0
    # damping from the ratio, Eq. (22): 1215.9 N s/m in the paper
    pr = p.replace({"mesh": {"damping_mode": "ratio"}})
    assert pr.mesh_damping_N_s_m == pytest.approx(1215.9, abs=0.1)


def test_round_trip_and_hash():
    p = load_params()
    q = p.replace({})
    assert q.to_dict() == p.to_dict() and q.config_hash() == p.config_hash()
    r = p.replace({"mesh": {"backlash_half_m": 0.0}})
    assert r.config_hash() != p.config_hash()


def test_yaml_reads_exponent_floats():
    assert yaml_load("a: 6.49e7\nb: 1e-5\nc: 3")["a"] == 6.49e7
    assert isinstance(yaml_load("b: 1e-5")["b"], float)


@pytest.mark.parametrize("override, words", [
    ({"inertia": {"pinion_mass_kg": -1.0}}, ["inertia.pinion_mass_kg", "-1.0", "> 0"]),
    ({"mesh": {"backlash_half_m": float("nan")}}, ["mesh.backlash_half_m", "finite"]),
    ({"geometry": {"variant": "mirror"}}, ["geometry.variant", "mirror", "paper", "opposed"]),
    ({"geometry": {"distribution_angle_deg": [0, 1]}}, ["distribution_angle_deg", "5"]),
    ({"rated": {"speed_rpm": "fast"}}, ["rated.speed_rpm", "fast"]),
    ({"mesh": {"stiffnes": 1}}, ["mesh", "unknown", "stiffnes"]),
    ({"bogus": {}}, ["unknown section", "bogus"]),
    ({"geometry": {"pinion_teeth": 23.5}}, ["geometry.pinion_teeth", "positive integer"]),
    ({"mesh": {"stiffness_harmonics_rel": [[0.1]]}}, ["stiffness_harmonics_rel[0]", "pair"]),
])
def test_bad_values_are_named(override, words):
    with pytest.raises(ParameterError) as e:
        load_params(overrides=override)
    msg = str(e.value)
    for w in words:
        assert w in msg, (w, msg)


def test_bad_yaml_file(tmp_path):
    f = tmp_path / "bad.yaml"
    f.write_text("geometry: [unclosed\n")
    with pytest.raises(ParameterError, match="not valid YAML"):
        load_params(f)
    with pytest.raises(ParameterError, match="cannot read"):
        load_params(tmp_path / "missing.yaml")
