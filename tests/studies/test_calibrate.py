"""Calibration: recovering known parameters, Table 4 from a cold start, file round trip."""
import numpy as np
import pytest

from cfgstts_ros.model import load_params, modal_analysis
from cfgstts_ros.studies.calibrate import (DEFAULT_FIT, Spectrum, StudyError, get_value,
                                           calibrate, read_targets, with_values,
                                           write_model)


def test_fast_spectrum_equals_modal_analysis():
    p = load_params()
    names = list(DEFAULT_FIT) + ["mesh.mean_stiffness_N_m", "inertia.pinion_mass_kg"]
    sp = Spectrum(p, names)
    assert sp.linear
    rng = np.random.default_rng(5)
    for _ in range(3):
        v = np.array([get_value(p, n) for n in names]) * np.exp(rng.uniform(-1, 1, len(names)))
        ref = modal_analysis(with_values(p, names, v)).distinct_hz
        assert np.allclose(sp(v), ref, rtol=1e-10)


def test_nonlinear_parameter_falls_back_to_modal_analysis():
    p = load_params()
    sp = Spectrum(p, ["geometry.pressure_angle_deg"])
    assert not sp.linear
    assert np.allclose(sp([20.0]), modal_analysis(
        p.replace({"geometry": {"pressure_angle_deg": 20.0}})).distinct_hz)


def test_recovers_known_parameters_from_its_own_frequencies():
    """Frequencies the model produced at known values are fitted back exactly. (Known
    limitation, not tested: frequencies alone cannot tell two modes apart that cross
    near the truth, e.g. pinion_z = 2e7 puts the x5 pinion-axial root between two
    coupled roots at 573 and 598 Hz, and a swapped minimum at 0.15 % RMS appears.)"""
    p = load_params()
    truth = {"support.pinion_z_N_m": 1.3e7, "support.face_gear_z_N_m": 6.0e8,
             "inertia.face_gear_polar_kg_m2": 1.5, "shaft.torsional_stiffness_Nm_rad": 8e5}
    target = modal_analysis(with_values(p, list(truth), list(truth.values()))).distinct_hz
    fit = {n: DEFAULT_FIT[n] for n in truth}
    r = calibrate(p, target, fit, starts=4, screen=24, samples=1000, hops=1, seed=3,
                  workers=2, progress=False)
    assert r.rms_rel_error < 1e-9
    assert np.allclose(r.values, list(truth.values()), rtol=1e-8)


def test_table4_from_a_cold_start_within_two_percent(tmp_path):
    """The shipped estimate's quality (<= 2 % RMS) from random starts, never from it."""
    p = load_params()
    r = calibrate(p, starts=6, screen=100, samples=4000, hops=1, seed=0, workers=2,
                  progress=False)
    assert r.rms_rel_error <= 0.02
    assert np.max(np.abs(r.rel_error)) < 0.08
    path = write_model(r, tmp_path / "fit.yaml")
    q = load_params(path)
    for n, v in zip(r.names, r.values):
        assert get_value(q, n) == pytest.approx(v, rel=1e-12)
    assert modal_analysis(q).distinct_hz == pytest.approx(modal_analysis(r.params).distinct_hz)


def test_read_targets(tmp_path):
    f = tmp_path / "t.csv"
    f.write_text("order,frequency_hz\n1,377.0\n2,745.2\n")
    assert read_targets(f).tolist() == [377.0, 745.2]
    f.write_text("# measured\n400\n800.5\n")
    assert read_targets(f).tolist() == [400.0, 800.5]
    f.write_text("frequency_hz\n400\nabc\n")
    with pytest.raises(StudyError, match="row"):
        read_targets(f)
    f.write_text("frequency_hz\n-3\n")
    with pytest.raises(StudyError, match="> 0 Hz"):
        read_targets(f)


def test_bad_fit_requests_name_the_field():
    p = load_params()
    with pytest.raises(StudyError, match="support.nonsense"):
        calibrate(p, fit={"support.nonsense": (1, 2)}, progress=False)
    with pytest.raises(StudyError, match="geometry.variant"):
        calibrate(p, fit={"geometry.variant": (1, 2)}, progress=False)
    with pytest.raises(StudyError, match="bounds"):
        calibrate(p, fit={"support.pinion_z_N_m": (5.0, 1.0)}, progress=False)
    with pytest.raises(StudyError, match="distinct"):
        calibrate(p, target_hz=np.arange(1, 40) * 100.0, progress=False)


def test_default_bounds_hold_inertias_near_a_solid_disc():
    from cfgstts_ros.studies.calibrate import default_fit
    p = load_params()
    b = default_fit(p)
    disc = 0.5 * p.inertia.pinion_mass_kg * p.geometry.pinion_arm_m ** 2
    assert b["inertia.pinion_polar_kg_m2"] == pytest.approx((0.2 * disc, 5 * disc))
    for n, (lo, hi) in b.items():                  # the shipped estimate is admissible
        assert lo < get_value(p, n) < hi, n
