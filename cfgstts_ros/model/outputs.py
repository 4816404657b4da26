"""Chunk outputs: everything a user reads, computed vectorised from recorded states."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from . import kernel
from .excitation import load_sharing
from .topology import SHAFT_DOF, dof


@dataclass(frozen=True)
class ChunkResult:
    """Output samples of one chunk (n samples, times t0 + k / fs, k = 1..n).

    Shapes and units: see docs/MODEL_API.md. contact_state is int8 (1 forward flank,
    0 gap, -1 back flank); lsc NaN where undefined; support_force_N is the force the
    gear exerts on its bearing (k_support x displacement), per x, y, z.
    """
    t_s: np.ndarray
    contact_force_N: np.ndarray
    dte_m: np.ndarray
    dte_rate_m_s: np.ndarray
    deformation_m: np.ndarray
    contact_state: np.ndarray
    mesh_stiffness_N_m: np.ndarray
    lsc: np.ndarray
    shaft_twist_rad: np.ndarray
    shaft_speed_rad_s: np.ndarray
    gear_speed_rad_s: np.ndarray
    gear_angle_rad: np.ndarray
    support_force_N: np.ndarray
    gear_accel_m_s2: np.ndarray
    input_torque_Nm: np.ndarray
    load_torque_Nm: np.ndarray
    mesh_phase_rad: np.ndarray
    status: Any

    def __len__(self) -> int:
        return len(self.t_s)


_TRANS = np.array([[dof(g, a) for a in "xyz"] for g in range(7)])   # (7, 3)
_TORS = np.array([dof(g, "theta_z") for g in range(7)])


def compute_outputs(sim, t, oq, ov, orig, otq, status) -> ChunkResult:
    """Outputs from recorded vibration states oq, ov (n, na), rigid [Theta, Omega, I]
    (n, 3) and applied torques (n, 4)."""
    a = sim.asm
    n = len(t)
    na = len(sim.active)
    pos = np.full(44, na)             # DOFs outside the kernel state read a zero column
    pos[sim.active] = np.arange(na)
    oq = np.concatenate([oq, np.zeros((n, 1))], axis=1)
    ov = np.concatenate([ov, np.zeros((n, 1))], axis=1)
    tr, to, sd = pos[_TRANS], pos[_TORS], pos[list(SHAFT_DOF)]
    theta, om = orig[:, 0], orig[:, 1]
    F = np.empty((n, 10)); dte = np.empty((n, 10)); rate = np.empty((n, 10))
    delta = np.empty((n, 10)); state = np.empty((n, 10), np.int8); k = np.empty((n, 10))
    kd = sim._k
    kernel.mesh_outputs(oq, ov, orig, float(a.zp), kd["gi"], kd["gv"], kd["ex"], kd["c"],
                        kd["b"], kd["gapdamp"], F, dte, rate, delta, state, k)
    qt = oq[:, tr.ravel()].reshape(n, 7, 3)
    ks = a.k_support[_TRANS]
    gen = (F @ a.G[:, _TRANS.ravel()]).reshape(n, 7, 3)     # G^T F on translations
    support = ks * qt
    acc = -(support + gen) / a.m[_TRANS]
    return ChunkResult(
        t_s=t, contact_force_N=F, dte_m=dte, dte_rate_m_s=rate, deformation_m=delta,
        contact_state=state, mesh_stiffness_N_m=k,
        lsc=load_sharing(F) if n else np.zeros((0, 4)),
        shaft_twist_rad=oq[:, sd] - oq[:, to[:2]],
        shaft_speed_rad_s=om[:, None] + ov[:, sd],
        gear_speed_rad_s=om[:, None] * a.phi[_TORS] + ov[:, to],
        gear_angle_rad=theta[:, None] * a.phi[_TORS] + oq[:, to],
        support_force_N=support, gear_accel_m_s2=acc,
        input_torque_Nm=otq[:, :2].copy(), load_torque_Nm=otq[:, 2:].copy(),
        mesh_phase_rad=np.mod(a.zp * theta, 2 * np.pi), status=status)
