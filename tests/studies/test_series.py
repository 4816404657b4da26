"""Parameter series: the Fig. 19 check, the odd/even phase rule, stiffness cases."""
import numpy as np
import pytest

from cfgstts_ros.model import load_params
from cfgstts_ros.model.topology import assemble
from cfgstts_ros.studies.backlash import five_cases, series_cases
from cfgstts_ros.studies.loadshare import window_fractions
from cfgstts_ros.studies.phase import phase_cases
from cfgstts_ros.studies.series import run_cases, save_series
from cfgstts_ros.studies.stiffness import mesh_cases, shaft_cases

FAST = dict(samples_per_cycle=20, min_cycles=150, max_cycles=1500, record_cycles=8)


@pytest.fixture(scope="module")
def backlash_pair():
    p = load_params()
    cases = [five_cases(p)[0], five_cases(p)[4]]          # (i) none, (v) all 20 um
    return run_cases("test", cases, workers=2, progress=False, steady=FAST)


def test_no_backlash_no_disengagement(backlash_pair):
    """Fig. 19: without backlash no mesh ever opens: every LSC is defined, never 2."""
    s = backlash_pair.summaries[0]
    rec = backlash_pair.states[0].record
    assert np.all(rec.contact_state != 0)
    assert np.all(np.isfinite(rec.lsc))
    assert not s["any_disengagement"] and s["lsc_equal_2_fraction"] == 0


def test_backlash_lets_the_idlers_disengage(backlash_pair):
    s = backlash_pair.summaries[1]
    assert s["any_disengagement"]
    assert s["idlers_undefined_fraction"] > 0                  # both idlers unloaded at once
    assert s["gap_fraction_per_mesh"][63] > 0


def test_case_conditions():
    p = load_params()
    cases = five_cases(p)
    assert all(c.params.mesh.backlash_half_m == 0 for c in cases)
    assert np.flatnonzero(cases[1].condition["backlash"]).tolist() == [0, 1, 5, 6]
    assert np.flatnonzero(cases[2].condition["backlash"]).tolist() == [2, 3, 7, 8]
    assert np.flatnonzero(cases[3].condition["backlash"]).tolist() == [4, 9]
    assert np.all(cases[4].condition["backlash"] == 10e-6)
    assert [c.params.mesh.backlash_half_m for c in series_cases(p)] == \
        pytest.approx([0, 10e-6, 20e-6, 30e-6, 40e-6])
    assert [c.params.shaft.torsional_stiffness_Nm_rad for c in shaft_cases(p)] == \
        [6e3, 6e4, 6e5, 6e6, 6e7]
    assert mesh_cases(p)[0].params.mesh.mean_stiffness_N_m == 9e7


def test_phase_rule_odd_vs_even():
    """Odd Zp: a pinion's two pairs half a mesh period apart; even Zp: in phase. The even
    case's loads still balance the input torques through the new ratio."""
    odd, even = phase_cases(load_params())
    for case, shift in ((odd, np.pi), (even, 0.0)):
        ph = assemble(case.params).phase
        d = np.mod(ph[5:] - ph[:5], 2 * np.pi)
        assert np.allclose(np.minimum(d, 2 * np.pi - d), shift, atol=1e-9)
    g, r = even.params.geometry, even.params.rated
    assert (sum(r.input_torque_Nm) - r.load_torque_Nm[1]) * g.face_gear_teeth / \
        g.pinion_teeth == pytest.approx(r.load_torque_Nm[0])


def test_paper_windows_are_phase_fractions():
    w = window_fractions(7600.0, 23)
    fm = 7600 / 60 * 23
    assert w[0][1] - w[0][0] == pytest.approx(1e-4 * fm)
    assert 0 <= w[0][0] < 1 and 0 <= w[1][0] < 1


def test_shaft_stiffness_sets_the_twist(tmp_path):
    p = load_params()
    cases = shaft_cases(p, (6e4, 6e6))
    res = run_cases("kt", cases, workers=2, progress=False, steady=FAST)
    T = p.rated.input_torque_Nm[0]
    for c, st in zip(cases, res.states):
        tw = st.record.shaft_twist_rad[:, 0].mean()
        assert tw == pytest.approx(T / c.value, rel=5e-3)
    out = save_series(res, tmp_path, "kt", "test")
    assert out["png"].stat().st_size > 10000 and out["csv"].exists()
