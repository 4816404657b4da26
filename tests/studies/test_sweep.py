"""Speed sweep: resonance peaks at the model's own critical speeds."""
import numpy as np
import pytest

from cfgstts_ros.model import load_params, modal_analysis
from cfgstts_ros.studies.sweep import (SweepSettings, find_rms_peaks, nearest, run_sweep,
                                       save_sweep)

SPEEDS = np.arange(3800.0, 4301.0, 50.0)       # around the 1559.7 Hz mode (4069 rpm)
FAST = SweepSettings(samples_per_cycle=8, min_cycles=60, max_cycles=300, block_cycles=40,
                     record_cycles=16, tol=1e-2)


def _critical_near(p, rpm):
    crit = np.array([m.critical_speed_rpm for m in modal_analysis(p).modes])
    return crit[np.argmin(np.abs(crit - rpm))]


def test_find_rms_peaks_on_a_synthetic_curve():
    s = np.linspace(0, 100, 201)
    r = 1 + 3 * np.exp(-((s - 30) / 2) ** 2) + 1 * np.exp(-((s - 70) / 2) ** 2)
    pk = find_rms_peaks(s, np.stack([r, 2 * r], axis=1))
    assert pk[0] == pytest.approx(30) and pk[1] == pytest.approx(70)
    assert len(find_rms_peaks(s, np.ones((201, 2)))) == 0
    assert nearest([29.0, 71.0], [30.0, 70.0]) == [(30.0, 29.0), (70.0, 71.0)]


@pytest.fixture(scope="module")
def linear_sweep():
    p = load_params().replace({"mesh": {"backlash_half_m": 0.0,
                                        "stiffness_harmonics_rel": []}})
    return p, run_sweep(p, SPEEDS, settings=FAST, workers=2, progress=False)


def test_linear_peak_is_at_the_critical_speed(linear_sweep):
    p, res = linear_sweep
    crit = _critical_near(p, 4050.0)
    assert abs(crit - 4069.0) < 5
    assert len(res.peaks_rpm) >= 1
    assert abs(res.peaks_rpm[0] - crit) <= 50.0 / 2 + 1e-9      # within half a step
    # every mesh peaks there together (the paper: "the ten curves change in synchronization")
    k = np.argmax(res.std_dte_m, axis=0)
    assert np.all(np.abs(SPEEDS[k] - crit) <= 50.0)
    assert np.all(res.gap_fraction == 0)


def test_backlash_softens_the_resonance(linear_sweep):
    """With backlash the meshes open near resonance: the peak moves below the linear
    critical speed (a softening nonlinearity) and the meshes disengage there."""
    p_lin, lin = linear_sweep
    p = load_params()
    res = run_sweep(p, SPEEDS, settings=FAST, workers=2, progress=False)
    crit = _critical_near(p, 4050.0)
    assert res.peaks_rpm[0] < crit
    assert abs(res.peaks_rpm[0] - crit) / crit < 0.05
    k = np.argmin(np.abs(SPEEDS - res.peaks_rpm[0]))
    assert res.gap_fraction[k] > 0


def test_outputs_written(linear_sweep, tmp_path):
    p, res = linear_sweep
    out = save_sweep(res, tmp_path)
    rows = np.genfromtxt(out["csv"], delimiter=",", names=True)
    assert len(rows) == len(SPEEDS)
    assert np.allclose(rows["rms_dte_61_m"], res.rms_dte_m[:, 0], rtol=1e-8)
    assert out["png"].stat().st_size > 10000
    assert res.rms_dte_m.shape == (len(SPEEDS), 10) and np.all(res.rms_dte_m > 0)
