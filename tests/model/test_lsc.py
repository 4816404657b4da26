"""Load-sharing coefficients, Eq. (21), on hand-made forces."""
import numpy as np
import pytest

from cfgstts_ros.model import LSC_NAMES, contact_force, load_sharing


def test_lsc_definition():
    F = np.zeros((3, 10))
    F[0, [0, 5]] = 30e3, 10e3          # face gears at the left input: 2*30/40 = 1.5
    F[0, [1, 6]] = 20e3, 20e3          # right: 1.0
    F[0, [2, 3]] = 5e3, 15e3           # idlers: 2*15/20 = 1.5
    F[1, [0, 5]] = -30e3, 10e3         # on |F|
    F[2, :] = 0.0                      # nothing loaded: undefined
    L = load_sharing(F)
    assert LSC_NAMES == ("face_gears_left", "face_gears_right", "input_gears", "idlers")
    assert L[0, 0] == pytest.approx(1.5) and L[0, 1] == pytest.approx(1.0)
    # input gears: totals 40 kN vs 40 kN
    assert L[0, 2] == pytest.approx(1.0) and L[0, 3] == pytest.approx(1.5)
    assert L[1, 0] == pytest.approx(1.5)
    assert np.all(np.isnan(L[2]))
    # only one member loaded: N
    G = np.zeros((1, 10)); G[0, 2] = 1.0
    assert load_sharing(G)[0, 3] == pytest.approx(2.0)


def test_contact_law_flanks_and_gap():
    k, c, b = 1e8, 1000.0, 1e-5
    d = np.array([2e-5, 0.0, -2e-5])
    dd = np.array([0.1, 0.1, 0.1])
    F, s = contact_force(np.full(3, k), c, b, d, dd)
    assert F[0] == pytest.approx(k * 1e-5 + 100.0)
    assert F[1] == 0.0 and s[1] == 0
    assert F[2] == pytest.approx(-k * 1e-5 + 100.0) and s[2] == -1   # damping never negative
    F2, _ = contact_force(np.full(3, k), c, b, d, dd, damping_in_gap=True)
    assert F2[1] == pytest.approx(100.0)


def test_compiled_outputs_agree_with_the_numpy_formulas():
    """The per-sample outputs computed in the kernel equal the reference formulas of
    excitation.py / topology.py evaluated on the simulator's full state."""
    from cfgstts_ros.model import Simulator, excitation, load_params
    from cfgstts_ros.model.topology import assemble, dof
    p = load_params()
    sim = Simulator(p)
    res = sim.step(0.013)
    a = assemble(p)
    q, v = sim.full_state()
    th, om = sim._rig[0], sim._rig[1]
    k, e, ed = excitation(p, a.phase, np.array([a.zp * th]), np.array([a.zp * om]))
    d = a.G @ q - e[0]
    F, s = contact_force(k[0], a.c, a.b, d, a.G @ v - ed[0])
    assert np.allclose(res.contact_force_N[-1], F, rtol=1e-12, atol=1e-6)
    assert np.array_equal(res.contact_state[-1], s)
    assert np.allclose(res.dte_m[-1], a.G @ q, rtol=1e-12, atol=1e-18)
    assert np.allclose(res.lsc, load_sharing(res.contact_force_N), equal_nan=True)
    trans = np.array([[dof(g, x) for x in "xyz"] for g in range(7)])
    assert np.allclose(res.support_force_N[-1], a.k_support[trans] * q[trans])
    acc = -(a.k_support[trans] * q[trans] + (F @ a.G)[trans]) / a.m[trans]
    assert np.allclose(res.gear_accel_m_s2[-1], acc, rtol=1e-9, atol=1e-6)
    assert np.allclose(res.shaft_twist_rad[-1], q[[42, 43]] - q[[5, 11]])
    assert np.allclose(res.gear_speed_rad_s[-1], om * a.phi[[dof(g, "theta_z") for g in range(7)]]
                       + v[[dof(g, "theta_z") for g in range(7)]])
