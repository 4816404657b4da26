"""Condition indicators against closed-form values on synthetic signals."""
import numpy as np
import pytest

from cfgstts_ros.health import indicators as ind

FS = 20000.0
T = np.arange(int(2.0 * FS)) / FS


def test_health_rms_and_kurtosis_of_known_signals():
    rng = np.random.default_rng(0)
    assert ind.rms(3.0 * np.sin(2 * np.pi * 100 * T)) == pytest.approx(3 / np.sqrt(2), rel=1e-6)
    assert ind.kurtosis(np.sin(2 * np.pi * 100 * T)) == pytest.approx(1.5, rel=1e-6)
    assert ind.kurtosis(rng.standard_normal(200000)) == pytest.approx(3.0, abs=0.05)


@pytest.mark.parametrize("m", [0.05, 0.2, 0.5])
def test_health_sideband_ratio_of_an_amplitude_modulated_carrier(m):
    """(1 + m cos(2 pi fr t)) cos(2 pi fm t): two sidebands of amplitude m/2 each, so
    sideband / carrier power = 2 (m/2)^2 = m^2 / 2."""
    fm, fr = 2913.0, 126.5
    x = (1 + m * np.cos(2 * np.pi * fr * T)) * np.cos(2 * np.pi * fm * T)
    assert ind.sideband_energy_ratio(x, FS, fm, fr, harmonics=(1,)) == pytest.approx(m * m / 2, rel=0.02)
    # nothing at a spacing the signal does not have
    assert ind.sideband_energy_ratio(x, FS, fm, 50.0, harmonics=(1,)) < 1e-6


def test_health_fm4_sees_an_impulse_the_mesh_harmonics_hide():
    fm, fr = 2913.0, 126.5
    rng = np.random.default_rng(1)
    base = np.cos(2 * np.pi * fm * T) + 0.5 * np.cos(2 * np.pi * 2 * fm * T)
    noise = 0.01 * rng.standard_normal(T.size)
    healthy = base + noise
    faulty = healthy.copy()
    faulty[::int(FS / fr)] += 0.5                      # a once-per-rev impulse
    assert ind.fm4(healthy, FS, fm, fr) == pytest.approx(3.0, abs=0.2)   # residual = noise
    assert ind.fm4(faulty, FS, fm, fr) > 10


def test_health_tsa_averages_out_what_is_not_synchronous_and_fm4_tsa():
    rng = np.random.default_rng(2)
    f_rev, z = 126.5, 23
    pulses = np.arange(0.0, 2.0, 1 / f_rev)
    sync = np.cos(2 * np.pi * z * f_rev * T)
    x = sync + 0.5 * np.cos(2 * np.pi * 1234.5 * T) + 0.3 * rng.standard_normal(T.size)
    avg = ind.tsa(x, T, pulses, 256)
    expect = np.cos(2 * np.pi * z * np.arange(256) / 256)
    assert np.abs(avg - expect).max() < 0.15            # 250 revolutions: noise / sqrt(250)
    clean = expect + 0.02 * rng.standard_normal(256)
    spiky = clean.copy()
    spiky[40] += 1.0
    assert ind.fm4_tsa(clean, z) == pytest.approx(3.0, abs=1.0)
    assert ind.fm4_tsa(spiky, z) > 20
