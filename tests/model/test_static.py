"""Static equilibrium: the right-hand side vanishes, torques balance."""
import numpy as np
import pytest

from cfgstts_ros.model import Simulator, load_params, static_solution
from cfgstts_ros.model.topology import assemble


@pytest.fixture(scope="module")
def params():
    return load_params()


def test_residual_vanishes_and_torques_balance(params):
    st = static_solution(params)
    a = assemble(params)
    F = st.contact_force_N
    assert st.residual < 1e-6 * np.abs(F).max()
    T1, T2 = params.rated.input_torque_Nm
    TU, TO = params.rated.load_torque_Nm
    imbalance = (T1 + T2 - TO) * a.zg / a.zp - TU        # 5 N m of 19 530 (0.026 %)
    # input pinions carry their shaft torque, the upper face gear its load; the small
    # rated imbalance goes to the rigid rotation, shared by inertia
    assert a.rp * (F[0] + F[5]) == pytest.approx(T1, rel=5e-4)
    assert a.rp * (F[1] + F[6]) == pytest.approx(T2, rel=5e-4)
    assert a.Rg * F[:5].sum() == pytest.approx(TU, rel=5e-4)
    assert a.Rg * F[5:].sum() == pytest.approx(0.0, abs=abs(imbalance) + 1e-6)
    assert a.rp * (F[4] + F[9]) == pytest.approx(-TO, rel=1e-2)
    # output torque = input torque x ratio, exactly when the torques balance
    bal = params.replace({"rated": {"load_torque_Nm": [(T1 + T2 - TO) * a.zg / a.zp, TO]}})
    Fb = static_solution(bal).contact_force_N
    assert a.Rg * Fb[:5].sum() == pytest.approx((T1 + T2 - TO) * a.zg / a.zp, rel=1e-9)


def test_contact_states_consistent(params):
    st = static_solution(params)
    b = params.mesh.backlash_half_m
    d = st.deformation_m
    assert np.all((d >= b) == (st.contact_state == 1))
    assert np.all((d <= -b) == (st.contact_state == -1))
    # the tail gear is driven by the lower face gear: back flank in this sign convention
    assert st.contact_state[9] == -1 and st.contact_force_N[9] < 0
    assert st.lsc[2] == pytest.approx(1.0, abs=1e-4)      # inputs share equally


def test_static_state_is_an_equilibrium_of_the_dynamics(params):
    """With constant stiffness and TE, the simulator started at the static state
    stays there: the compiled right-hand side vanishes at it."""
    p = params.replace({"mesh": {"stiffness_harmonics_rel": [], "te_harmonics_m": []}})
    sim = Simulator(p)
    q0, _ = sim.full_state()
    res = sim.step(0.01)
    q1, v1 = sim.full_state()
    assert np.abs(q1 - q0).max() < 1e-9 * np.abs(q0).max()
    assert np.ptp(res.contact_force_N, axis=0).max() < 1e-3     # N, of 34 kN


@pytest.mark.parametrize("half_backlash_m", [30e-6, 40e-6, 60e-6])
def test_large_backlash_opens_the_idlers_and_still_converges(params, half_backlash_m):
    """With enough backlash the idlers carry no static load: both their meshes sit
    in the gap (the idler free, centred), the rest of the gearbox in equilibrium."""
    st = static_solution(params.replace({"mesh": {"backlash_half_m": half_backlash_m}}))
    F = st.contact_force_N
    assert np.abs(F[[2, 3, 7, 8]]).max() < 1e-4 * np.abs(F).max()      # < 4 N of 37 kN
    assert st.residual < 1e-6 * np.abs(F).max()
    b = half_backlash_m
    d = st.deformation_m[[2, 3]]
    assert np.all(np.abs(d) <= b * (1 + 1e-9))
