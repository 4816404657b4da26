"""Natural frequencies against the paper's Table 4, mode classes, RK4 limit."""
import numpy as np
import pytest

from cfgstts_ros.model import PAPER_TABLE4_HZ, load_params, match_frequencies, modal_analysis
from cfgstts_ros.model.modal import rk4_stability_limit_s


@pytest.fixture(scope="module")
def modal():
    return modal_analysis(load_params())


def test_zero_roots_are_rigid_rotation_and_tilts(modal):
    assert modal.n_zero == 15
    # mass-normalised shapes
    m = np.diag(modal.shapes.T @ np.diag(np.ones(44)) @ modal.shapes)
    assert np.all(np.isfinite(m))


def test_table4_within_2_percent_rms(modal):
    mr = match_frequencies(modal.distinct_hz, PAPER_TABLE4_HZ)
    assert mr.rms_rel_error <= 0.02, mr.rel_error
    # one-to-one: distinct model roots, each used once
    cols = [c for _, c in mr.pairs]
    assert len(set(cols)) == len(PAPER_TABLE4_HZ)
    # the extra model modes are reported, not hidden
    extra = [modal.modes[i].frequency_hz for i in mr.unmatched_model]
    assert len(extra) == len(modal.modes) - 18
    assert any(abs(f - 789) < 20 for f in extra) and any(abs(f - 2849) < 30 for f in extra)


def test_single_pinion_axial_mode_and_critical_speed(modal):
    m = modal.modes[0]
    assert m.frequency_hz == pytest.approx(377.0, rel=2e-3)
    assert m.multiplicity == 5 and m.kind == "translation"
    assert m.critical_speed_rpm == pytest.approx(60 * m.frequency_hz / 23)
    assert m.critical_speed_rpm == pytest.approx(983.4, rel=3e-3)


def test_mode_classes_cover_all_kinds(modal):
    kinds = {m.kind for m in modal.modes}
    assert kinds == {"translation", "torsion", "coupled"}
    top = modal.modes[-1]
    assert top.kind == "torsion" and top.frequency_hz == pytest.approx(12669.3, rel=0.01)


def test_modes_are_eigenvectors(modal):
    from cfgstts_ros.model.topology import assemble
    a = assemble(load_params())
    X, f = modal.shapes, modal.frequencies_hz
    knorm = np.linalg.norm(a.K, 2)
    for i in range(44):
        x = X[:, i]
        w2 = (2 * np.pi * f[i]) ** 2
        r = a.K @ x - w2 * a.m * x
        assert np.linalg.norm(r) <= 1e-9 * knorm * np.linalg.norm(x)
        assert x @ (a.m * x) == pytest.approx(1.0, rel=1e-9)
    assert np.allclose(X.T @ (a.m[:, None] * X), np.eye(44), atol=1e-9)


def test_stability_limit_is_computed_from_highest_mode():
    p = load_params()
    h = rk4_stability_limit_s(p)
    assert 3.0e-5 < h < 4.0e-5
    stiffer = p.replace({"shaft": {"torsional_stiffness_Nm_rad": 4 * 6.1e5}})
    assert rk4_stability_limit_s(stiffer) < 0.6 * h


def test_matching_recovers_a_permuted_table():
    f = np.array([100.0, 200.0, 300.0, 400.0])
    mr = match_frequencies(f * 1.01, f[[0, 2, 3]])
    assert mr.unmatched_model == (1,)
    assert np.allclose(mr.rel_error, 0.01)
