"""Mesh excitation (Eq. 1 and the TE of Sect. 3), contact law (Eq. 12) and LSC (Eq. 21).

Vectorised numpy versions used by outputs, statics and the scipy reference; the
compiled kernel (kernel.py) evaluates the same formulas inline.
"""
from __future__ import annotations

import numpy as np

from .params import ModelParams
from .topology import N_MESH

FORWARD, GAP, BACK = 1, 0, -1


def harmonic_tables(p: ModelParams) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(a, b) relative stiffness harmonics and (c, d) TE harmonics, each (nh,)."""
    m = p.mesh
    nh = max(len(m.stiffness_harmonics_rel), len(m.te_harmonics_m), 1)
    ka = np.zeros(nh); kb = np.zeros(nh); tc = np.zeros(nh); td = np.zeros(nh)
    for n, (a, b) in enumerate(m.stiffness_harmonics_rel):
        ka[n], kb[n] = a, b
    for n, (c, d) in enumerate(m.te_harmonics_m):
        tc[n], td[n] = c, d
    return ka, kb, tc, td


def excitation(p: ModelParams, phase: np.ndarray, theta_m: np.ndarray,
               theta_m_dot: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mesh stiffness k (N/m), unloaded TE e (m) and its rate (m/s), each (n, 10).

    theta_m: mesh phase Zp * pinion angle (n,), rad; theta_m_dot its rate (n,), rad/s.
    phase: per-mesh phase offsets (10,), rad.
    """
    ka, kb, tc, td = harmonic_tables(p)
    arg = np.asarray(theta_m, float)[:, None] - phase[None, :]
    wd = np.asarray(theta_m_dot, float)[:, None]
    k = np.ones_like(arg)
    e = np.full_like(arg, p.mesh.te_mean_m)
    ed = np.zeros_like(arg)
    for n in range(len(ka)):
        c, s = np.cos((n + 1) * arg), np.sin((n + 1) * arg)
        k += ka[n] * c + kb[n] * s
        e += tc[n] * c + td[n] * s
        ed += (n + 1) * wd * (-tc[n] * s + td[n] * c)
    return p.mesh.mean_stiffness_N_m * k, e, ed


def contact_force(k: np.ndarray, c: float, b: float, delta: np.ndarray,
                  delta_dot: np.ndarray, damping_in_gap: bool = False
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Contact force (N) and contact state (int8: 1 forward, 0 gap, -1 back flank).

    F = k (delta - b) + c delta_dot for delta >= b, k (delta + b) + c delta_dot for
    delta <= -b, 0 in the gap (c delta_dot with damping_in_gap). The paper's sign
    flip of the back-flank damping term would be negative damping: not used.
    """
    fwd = delta >= b
    back = delta <= -b
    F = np.where(fwd, k * (delta - b), np.where(back, k * (delta + b), 0.0))
    if damping_in_gap:
        F = F + c * delta_dot
    else:
        F = F + np.where(fwd | back, c * delta_dot, 0.0)
    state = np.where(fwd, FORWARD, np.where(back, BACK, GAP)).astype(np.int8)
    return F, state


# LSC groups (mesh indices): Eq. (21) over |F|.
LSC_FACE_LEFT = (0, 5)
LSC_FACE_RIGHT = (1, 6)
LSC_INPUTS = ((0, 5), (1, 6))     # pinion total loads |F6j| + |F7j|, j = 1, 2
LSC_IDLERS = (2, 3)


def _lsc(loads: np.ndarray) -> np.ndarray:
    """N max / sum over the last axis; NaN where every member carries no load."""
    tot = loads.sum(axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = loads.shape[-1] * loads.max(axis=-1) / tot
    return np.where(tot > 0, out, np.nan)


def load_sharing(F: np.ndarray) -> np.ndarray:
    """The four LSCs (n, 4) from contact forces F (n, 10), LSC_NAMES order."""
    A = np.abs(np.atleast_2d(F))
    inputs = np.stack([A[:, list(g)].sum(axis=1) for g in LSC_INPUTS], axis=1)
    return np.stack([_lsc(A[:, list(LSC_FACE_LEFT)]), _lsc(A[:, list(LSC_FACE_RIGHT)]),
                     _lsc(inputs), _lsc(A[:, list(LSC_IDLERS)])], axis=1)


assert N_MESH == 10
