"""Rated study: steady state found and the mean balances of a periodic response."""
import numpy as np
import pytest

from cfgstts_ros.model import load_params
from cfgstts_ros.studies.rated import plot_rated, run_rated, summarize


@pytest.fixture(scope="module")
def rated():
    p = load_params()
    st = run_rated(p, samples_per_cycle=20, max_cycles=3000)
    return p, st, summarize(st, p)


def test_periodic_steady_state_found(rated):
    p, st, s = rated
    assert st.settled and 1 <= st.period_cycles <= 8
    assert len(st.record.t_s) % (st.period_cycles * st.samples_per_cycle) == 0


def test_mean_moment_balance_over_whole_periods(rated):
    """Over whole periods the mean accelerations vanish: each input shaft carries its
    torque through k_t (twist = T / k_t) and each input pinion passes it on to its two
    meshes, r_p (F6j + F7j) = T."""
    p, st, s = rated
    rec = st.record
    T = np.array(p.rated.input_torque_Nm)
    kt = p.shaft.torsional_stiffness_Nm_rad
    assert np.allclose(rec.shaft_twist_rad.mean(axis=0), T / kt, rtol=2e-3)
    rp = p.geometry.pinion_arm_m
    F = rec.contact_force_N.mean(axis=0)
    assert rp * (F[0] + F[5]) == pytest.approx(T[0], rel=2e-3)
    assert rp * (F[1] + F[6]) == pytest.approx(T[1], rel=2e-3)
    # idlers carry no torque: their two meshes balance (to the same share of the force
    # an input torque puts through a pinion)
    assert F[2] + F[7] == pytest.approx(0.0, abs=2e-3 * T[0] / rp)
    assert F[3] + F[8] == pytest.approx(0.0, abs=2e-3 * T[0] / rp)
    # the tail delivers its load torque
    assert -rp * (F[4] + F[9]) == pytest.approx(p.rated.load_torque_Nm[1], rel=5e-3)


def test_power_flow_directions(rated):
    p, st, s = rated
    m = s["meshes"]
    for mesh in (61, 62):             # input pinions drive the upper face gear always
        assert m[mesh]["power_pinion_to_face_fraction"] == 1.0
    assert m[75]["back_flank_fraction"] == 1.0        # lower face gear drives the tail
    assert m[65]["power_changes_sign"]                # the paper's Fig. 13 reversal


def test_symmetric_branches_load_alike(rated):
    p, st, s = rated
    m = s["meshes"]
    assert m[61]["force_mean_N"] == pytest.approx(m[62]["force_mean_N"], rel=1e-3)
    assert s["input_gears_mean"] == pytest.approx(1.0, abs=0.01)


def test_figures(rated, tmp_path):
    p, st, s = rated
    figs = plot_rated(st, s, tmp_path)
    assert all(f.stat().st_size > 10000 for f in figs.values())
