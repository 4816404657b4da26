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
