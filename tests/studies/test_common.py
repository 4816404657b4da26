"""Steady-state machinery: period detection, synchronous sampling, and the steady
response of the linear (backlash-free, constant-stiffness) gearbox against the
closed-form frequency response."""
import math

import numpy as np
import pytest

from cfgstts_ros.model import load_params
from cfgstts_ros.model.modal import rk4_stability_limit_s
from cfgstts_ros.model.topology import assemble
from cfgstts_ros.studies.common import (StudyError, detect_period, parallel_map,
                                        run_steady, synchronous_simulator)


def _signal(period, n_cycles=40, n_s=10, drift=0.0, seed=0):
    rng = np.random.default_rng(seed)
    shape = rng.normal(size=(period, n_s, 3)) + 5.0
    x = np.tile(shape, (n_cycles // period + 1, 1, 1))[:n_cycles].reshape(-1, 3)
    return x * (1 + drift * np.arange(len(x))[:, None] / len(x))


@pytest.mark.parametrize("period", [1, 2, 3, 4, 7])
def test_detect_period_finds_the_smallest_period(period):
    p, res = detect_period(_signal(period), 10, tol=1e-9)
    assert p == period
    assert res[period - 1] < 1e-12
    # multiples match too, non-multiples do not
    assert res[2 * period - 1] < 1e-12 if 2 * period <= 8 else True
    assert all(res[k - 1] > 1e-3 for k in range(1, period))


def test_detect_period_rejects_drift_and_incommensurate_signals():
    assert detect_period(_signal(2, drift=0.05), 10, tol=1e-3)[0] is None
    t = np.arange(400) / 10.0                  # 10 samples/cycle, frequency sqrt(2) cycles
    assert detect_period(np.sin(2 * np.pi * math.sqrt(2) * t) + 2, 10, tol=1e-3)[0] is None
    p, res = detect_period(np.ones((5, 2)), 10)
    assert p is None and np.all(np.isnan(res))           # too short to judge


def test_synchronous_simulator_samples_whole_mesh_periods():
    p = load_params()
    for rpm in (250.0, 7600.0, 19000.0):
        sim = synchronous_simulator(p, rpm, 8)
        fm = rpm / 60 * p.geometry.pinion_teeth
        assert sim.output_rate_hz == pytest.approx(8 * fm, rel=1e-12)
        assert sim.dt_s <= 1 / fm / p.integrator.steps_per_mesh_period * (1 + 1e-9)
        assert sim.dt_s <= p.integrator.stability_fraction * rk4_stability_limit_s(p) * (1 + 1e-9)
        r = sim.step(3 / fm)
        # mesh phase advances exactly 1/8 cycle per sample
        d = np.diff(np.unwrap(r.mesh_phase_rad))
        assert np.allclose(d, 2 * np.pi / 8, rtol=1e-9)
    with pytest.raises(StudyError, match="speed_rpm"):
        synchronous_simulator(p, -5.0, 8)
    with pytest.raises(StudyError, match="samples_per_cycle"):
        synchronous_simulator(p, 1000.0, 0)


def _linear_response(p, rpm):
    """Closed-form steady DTE fluctuation (n_s samples of one cycle, 10 meshes) of the
    backlash-free gearbox with constant stiffness under the TE harmonic."""
    a = assemble(p)
    w = 2 * np.pi * rpm / 60 * a.zp
    C = a.c * a.G.T @ a.G
    amp = p.mesh.te_harmonics_m[0][0]
    E = amp * np.exp(-1j * a.phase)                          # e_i = amp cos(w t - ph_i)
    rhs = a.G.T @ ((a.k0 + 1j * w * a.c) * E)
    Q = np.linalg.solve(a.K - w ** 2 * np.diag(a.m) + 1j * w * C, rhs)
    return a.G @ Q, w


def test_steady_state_of_the_linear_gearbox_is_its_frequency_response():
    p = load_params().replace({"mesh": {"backlash_half_m": 0.0,
                                        "stiffness_harmonics_rel": []}})
    rpm = 3000.0
    # weakly damped modes (zeta ~ 1e-4) make the approach slow: thousands of cycles
    st = run_steady(p, rpm, samples_per_cycle=16, min_cycles=3000, max_cycles=3000,
                    tol=1e-4)
    assert st.settled and st.period_cycles == 1, st.describe()
    D, w = _linear_response(p, rpm)
    t = st.record.t_s
    expect = np.real(D[None, :] * np.exp(1j * w * t)[:, None])
    got = st.record.dte_m - st.record.dte_m.mean(axis=0)
    err = np.abs(got - expect).max() / np.abs(expect).max()
    assert err < 2e-4, err
    assert np.all(st.record.contact_state != 0)         # no gap without backlash


def test_run_steady_input_errors():
    p = load_params()
    with pytest.raises(StudyError, match="max_cycles"):
        run_steady(p, 7600.0, min_cycles=100, max_cycles=50)
    with pytest.raises(StudyError, match="record_cycles"):
        run_steady(p, 7600.0, record_cycles=0)


def test_run_steady_caps_and_says_so():
    st = run_steady(load_params(), 7600.0, samples_per_cycle=8, min_cycles=30,
                    max_cycles=30, tol=1e-9)
    assert not st.settled and st.period_cycles is None
    assert st.transient_cycles == 30 and "NOT settled" in st.describe()
    assert len(st.record.t_s) == 16 * 8


def _square(x):
    return x * x


def test_parallel_map_keeps_order_and_matches_serial():
    xs = list(range(7))
    assert parallel_map(_square, xs, workers=2, progress=False, warm=False) == \
        [x * x for x in xs]
    assert parallel_map(_square, xs, workers=1, progress=False, warm=False) == \
        [x * x for x in xs]
    with pytest.raises(StudyError, match="workers"):
        parallel_map(_square, xs, workers=0, progress=False)
