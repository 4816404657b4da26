"""Gear condition terms (faults, wear, degradation) at the kernel level."""
import math

import numpy as np
import pytest

from cfgstts_ros.model import ModelError, Simulator, load_params


@pytest.fixture(scope="module")
def params():
    return load_params()


def test_zero_severity_reproduces_healthy_bit_for_bit(params):
    a = Simulator(params).step(0.03)
    sim = Simulator(params)
    sim.set_condition(tooth_faults=[[0, 23, 5.0, 1.6, 0.0, 0.0], [7, 143, 40.0, 1.6, 0.0, 0.0]],
                      te_sinusoids=[[3, 23, 0.0, 0.3]])
    b = sim.step(0.03)
    for f in ("contact_force_N", "dte_m", "mesh_stiffness_N_m", "gear_accel_m_s2"):
        assert np.array_equal(getattr(a, f), getattr(b, f)), f


def test_tooth_window_dips_once_per_revolution_at_the_predicted_cycle(params):
    healthy = Simulator(params).step(0.05)
    sim = Simulator(params)
    period, offset, width, loss = 23, 5.0, 1.6, 0.3
    sim.set_condition(tooth_faults=[[0, period, offset, width, loss, 0.0]])
    r = sim.step(0.05)
    ratio = r.mesh_stiffness_N_m / healthy.mesh_stiffness_N_m
    assert np.allclose(ratio[:, 1:], 1.0)                      # other meshes untouched
    om = 7600 * 2 * math.pi / 60
    ph = sim.asm.phase[0]
    c = (23 * om * r.t_s - ph) / (2 * math.pi)                 # mesh cycles at mesh 61
    dip = ratio[:, 0] < 1 - 1e-9
    assert dip.any()
    # every dipped sample lies within half a width of cycle offset (mod period)
    u = (c[dip] - offset + period / 2) % period - period / 2
    assert np.abs(u).max() <= width / 2 + 1e-9
    # the deepest point reaches the full loss at the centre
    assert ratio[:, 0].min() == pytest.approx(1 - loss, abs=0.01)
    # and recurs with the revolution of the pinion: 23 mesh periods
    idx = np.flatnonzero(dip)
    groups = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)
    centres = np.array([c[g[np.argmin(ratio[g, 0])]] for g in groups])
    per_sample = 23 * 7600 / 60 / sim.output_rate_hz          # mesh cycles per sample
    assert len(centres) >= 6
    assert np.allclose(np.diff(centres), period, atol=per_sample)


def test_te_sinusoid_adds_a_once_per_rev_component(params):
    sim = Simulator(params)
    sim.set_condition(te_sinusoids=[[2, 23, 5e-6, 0.0]])
    r = sim.step(0.02)
    h = Simulator(params).step(0.02)
    de = (h.deformation_m - r.deformation_m)[:, 2]             # = the added TE
    om = 7600 * 2 * math.pi / 60
    c = (23 * om * r.t_s - sim.asm.phase[2]) / (2 * math.pi)
    expect = 5e-6 * np.cos(2 * math.pi * c / 23) + (h.dte_m - r.dte_m)[:, 2]
    assert np.allclose(de, expect, atol=1e-12)


def test_condition_changes_apply_at_the_next_chunk(params):
    sim = Simulator(params)
    first = sim.step(0.01)
    k = sim.condition()["support"]
    k[0:3] *= 0.5
    sim.set_condition(support=k)
    second = sim.step(0.01)
    ref = Simulator(params)
    a, b = ref.step(0.01), ref.step(0.01)
    assert np.array_equal(first.contact_force_N, a.contact_force_N)
    assert not np.array_equal(second.support_force_N, b.support_force_N)


@pytest.mark.parametrize("kw, word", [
    ({"k0": np.ones(9)}, "shape"),
    ({"backlash": -np.ones(10)}, "backlash"),
    ({"tooth_faults": [[12, 23, 0, 1.6, 0.2, 0]]}, "mesh index"),
    ({"tooth_faults": [[0, 23, 0, 1.6, 1.5, 0]]}, "stiffness_loss"),
    ({"gear_wobble": 1.0}, "unknown key"),
])
def test_bad_conditions_are_refused(params, kw, word):
    with pytest.raises(ModelError, match=word):
        Simulator(params).set_condition(**kw)


def test_condition_may_add_harmonics_beyond_the_configured_ones(params):
    import math as m
    sim = Simulator(params)
    te = sim.condition()["te_harmonics"]                       # (10, 1, 2)
    extra = np.zeros((10, 3, 2))
    extra[:, :1] = te
    extra[4, 2, 0] = 3e-6                                      # 3rd harmonic on mesh 65
    sim.set_condition(te_harmonics=extra)
    r = sim.step(0.01)
    h = Simulator(params).step(0.01)
    om = 7600 * 2 * m.pi / 60
    psi = 23 * om * r.t_s - sim.asm.phase[4]
    added = (h.deformation_m - r.deformation_m)[:, 4] - (h.dte_m - r.dte_m)[:, 4]
    assert np.allclose(added, 3e-6 * np.cos(3 * psi), atol=1e-12)
    assert np.allclose(r.deformation_m[:, :4] - r.dte_m[:, :4],
                       h.deformation_m[:, :4] - h.dte_m[:, :4], atol=1e-15)
