"""Linear assembly: symmetry, rigid mode, phases, variants (MODEL.md sections 1-3)."""
import math
import subprocess
import sys

import numpy as np
import pytest

from cfgstts_ros.model import MESH_NAMES, load_params
from cfgstts_ros.model.topology import (SHAFT_DOF, UPPER, LOWER, assemble, dof,
                                        mean_stiffness_matrix, mesh_matrix, rigid_mode)

VARIANTS = ("paper", "opposed")


@pytest.fixture(scope="module")
def params():
    return load_params()


@pytest.mark.parametrize("variant", VARIANTS)
def test_K_symmetric_positive_semidefinite(params, variant):
    p = params.replace({"geometry": {"variant": variant}})
    K = mean_stiffness_matrix(p)
    assert np.abs(K - K.T).max() <= 1e-15 * np.abs(K).max()
    w = np.linalg.eigvalsh(K)
    assert w.min() > -1e-6 * w.max()
    # null space: the rigid rotation and the 14 tilts, nothing else
    assert np.sum(w < 1e-9 * w.max()) == 15


@pytest.mark.parametrize("variant", VARIANTS)
def test_rigid_rotation_leaves_every_mesh_undeformed(params, variant):
    p = params.replace({"geometry": {"variant": variant}})
    G, phi = mesh_matrix(p), rigid_mode(p)
    assert np.abs(G @ phi).max() < 1e-15
    assert np.abs(mean_stiffness_matrix(p) @ phi).max() < 1e-6
    # the rigid rotation turns the face gears at the tooth ratio
    a = assemble(p)
    assert phi[dof(UPPER, "theta_z")] == pytest.approx(a.zp / a.zg, rel=1e-15)


def test_paper_moment_arm_breaks_the_rigid_mode(params):
    """Eq. (3) as printed (R_g = m Zg/2 cos alpha) does not let a rigid rotation at
    the tooth ratio leave delta = 0: the reason for the tooth_ratio default."""
    p = params.replace({"geometry": {"face_gear_moment_arm": "paper"}})
    G = mesh_matrix(p)
    phi = np.zeros(44)
    for j in range(5):
        phi[dof(j, "theta_z")] = 1.0
    phi[dof(UPPER, "theta_z")] = phi[dof(LOWER, "theta_z")] = 23 / 143
    assert np.abs(G @ phi).max() > 1e-3


def test_mesh_rows_match_eqs_8_9(params):
    G = mesh_matrix(params)
    ca, sa = math.cos(math.radians(25)), math.sin(math.radians(25))
    g1 = math.radians(245.455)
    r = G[MESH_NAMES.index("left_input_upper")]
    assert r[dof(0, "x")] == pytest.approx(ca)
    assert r[dof(0, "y")] == pytest.approx(sa)
    assert r[dof(UPPER, "x")] == pytest.approx(-ca * math.cos(g1))
    assert r[dof(UPPER, "y")] == pytest.approx(ca * math.sin(g1))
    assert r[dof(UPPER, "z")] == pytest.approx(sa)
    assert r[dof(0, "theta_z")] == pytest.approx(0.043125)
    assert r[dof(UPPER, "theta_z")] == pytest.approx(-0.268125)
    r = G[MESH_NAMES.index("left_input_lower")]
    assert r[dof(LOWER, "y")] == pytest.approx(-ca * math.sin(g1))
    assert r[dof(LOWER, "z")] == pytest.approx(-sa)
    assert np.count_nonzero(G[:, list(SHAFT_DOF)]) == 0


def test_phase_groups_follow_from_angles_and_odd_tooth_count(params):
    ph = assemble(params).phase
    # distance of each mesh's phase to the 61 phase, folded to [0, pi]
    d = np.abs(np.angle(np.exp(1j * (ph - ph[0]))))
    same = {MESH_NAMES[i] for i in range(10) if d[i] < 0.1}
    opposite = {MESH_NAMES[i] for i in range(10) if abs(d[i] - math.pi) < 0.1}
    assert same == {"left_input_upper", "right_input_upper", "left_idler_upper",
                    "right_idler_upper", "tail_lower"}
    assert opposite == {"left_input_lower", "right_input_lower", "left_idler_lower",
                        "right_idler_lower", "tail_upper"}


def test_even_pinion_puts_upper_and_lower_in_phase(params):
    p = params.replace({"geometry": {"pinion_teeth": 24}})
    ph = assemble(p).phase
    assert np.allclose(np.cos(ph[:5] - ph[5:]), 1.0)


def test_opposed_variant_equal_loads_cancel_on_pinion_bearings(params):
    for variant, cancels in (("opposed", True), ("paper", False)):
        G = mesh_matrix(params.replace({"geometry": {"variant": variant}}))
        for j in range(5):
            F = np.zeros(10)
            F[j] = F[5 + j] = 1.0e4
            gen = -G.T @ F
            pin = gen[[dof(j, "x"), dof(j, "y"), dof(j, "z")]]
            assert (np.abs(pin).max() < 1e-9) == cancels, (variant, j)


def test_model_imports_no_ros_mcap_or_rerun():
    code = ("import sys, cfgstts_ros.model as m; m.Simulator(m.load_params()); "
            "bad = [x for x in ('rclpy', 'mcap', 'rerun') if x in sys.modules]; "
            "assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)
