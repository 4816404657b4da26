"""Modal analysis with mean mesh stiffness (Eq. 23) and matching to a frequency table.

The paper's Table 4 lists distinct ("heavy roots deleted") non-zero natural
frequencies; `match_frequencies` pairs model roots with such a table one to one.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from scipy.optimize import linear_sum_assignment

from .params import ModelParams
from .topology import DOF_NAMES, TORSION_DOFS, TRANSLATION_DOFS, assemble

# Table 4 of the paper (orders 1..18), Hz.
PAPER_TABLE4_HZ = (377.0, 745.2, 747.5, 751.3, 756.6, 770.2, 889.5, 1042.5, 1559.8,
                   2679.5, 3093.8, 3123.9, 5445.1, 5475.0, 5508.7, 5583.0, 5702.9,
                   12669.3)


@dataclass(frozen=True)
class Mode:
    frequency_hz: float
    critical_speed_rpm: float      # n = 60 f / Zp (input pinion speed)
    multiplicity: int              # number of (numerically) repeated roots
    kind: str                      # translation | torsion | coupled
    translation_energy: float      # share of modal kinetic energy in translations
    shape: np.ndarray              # (44,) mass-normalised, first root of the cluster


@dataclass(frozen=True)
class ModalResult:
    frequencies_hz: np.ndarray     # (44,) every root, ascending (zeros included)
    shapes: np.ndarray             # (44, 44) mass-normalised columns
    n_zero: int                    # zero (rigid + tilt) roots
    modes: tuple                   # distinct non-zero modes (Mode)
    dof_names: tuple = DOF_NAMES

    @property
    def distinct_hz(self) -> np.ndarray:
        return np.array([m.frequency_hz for m in self.modes])

    @property
    def highest_omega_rad_s(self) -> float:
        return float(2 * np.pi * self.frequencies_hz[-1])


def modal_analysis(p: ModelParams, *, stiffness_scale: float = 1.0,
                   rel_tol: float = 2e-5, zero_hz: float = 1e-3) -> ModalResult:
    """Eigen-solution of K phi = w^2 M phi with mean (times stiffness_scale) mesh stiffness.

    Roots within rel_tol of each other are one distinct mode (the paper deletes
    "heavy roots" equal at its printed 0.1 Hz precision); roots below zero_hz
    are zero modes (the rigid rotation and the 14 unloaded tilts).
    """
    a = assemble(p)
    K = np.diag(a.k_support) + stiffness_scale * a.k0 * (a.G.T @ a.G) + a.K_shaft
    w2, X = scipy.linalg.eigh(K, np.diag(a.m))
    w2 = np.clip(w2, 0.0, None)
    f = np.sqrt(w2) / (2 * np.pi)
    zero = f < zero_hz
    f[zero] = 0.0
    modes = []
    i, n = int(zero.sum()), len(f)
    trans = np.array(TRANSLATION_DOFS)
    tors = np.array(TORSION_DOFS)
    while i < n:
        j = i + 1
        while j < n and f[j] - f[i] <= rel_tol * f[i]:
            j += 1
        ke = a.m[:, None] * X[:, i:j] ** 2           # kinetic energy distribution
        et = ke[trans].sum() / ke.sum()
        er = ke[tors].sum() / ke.sum()
        kind = "translation" if et >= 0.8 else ("torsion" if er >= 0.8 else "coupled")
        modes.append(Mode(frequency_hz=float(f[i:j].mean()),
                          critical_speed_rpm=float(60.0 * f[i:j].mean() / a.zp),
                          multiplicity=j - i, kind=kind, translation_energy=float(et),
                          shape=X[:, i].copy()))
        i = j
    return ModalResult(frequencies_hz=f, shapes=X, n_zero=int(zero.sum()), modes=tuple(modes))


@dataclass(frozen=True)
class MatchResult:
    pairs: tuple            # (table index, model mode index)
    model_hz: np.ndarray    # matched model frequency per table entry
    rel_error: np.ndarray   # (model - table) / table per table entry
    rms_rel_error: float
    unmatched_model: tuple  # model mode indices with no partner in the table


def match_frequencies(model_hz, table_hz=PAPER_TABLE4_HZ) -> MatchResult:
    """One-to-one matching of distinct model roots to a table (min. sum of squared
    log-frequency distances; Hungarian assignment)."""
    mh = np.asarray(model_hz, float)
    th = np.asarray(table_hz, float)
    if len(mh) < len(th):
        raise ValueError(f"{len(mh)} model modes cannot match {len(th)} table entries")
    cost = (np.log(th)[:, None] - np.log(mh)[None, :]) ** 2
    rows, cols = linear_sum_assignment(cost)
    order = np.argsort(rows)
    rows, cols = rows[order], cols[order]
    rel = (mh[cols] - th[rows]) / th[rows]
    un = tuple(sorted(set(range(len(mh))) - set(cols.tolist())))
    return MatchResult(pairs=tuple(zip(rows.tolist(), cols.tolist())), model_hz=mh[cols],
                       rel_error=rel, rms_rel_error=float(np.sqrt(np.mean(rel ** 2))),
                       unmatched_model=un)


_STABILITY_CACHE: dict = {}


def rk4_stability_limit_s(p: ModelParams) -> float:
    """Largest RK4 step for the undamped highest mode, at peak mesh stiffness, s.

    RK4's stability region reaches 2 sqrt(2) on the imaginary axis. Cached per
    configuration (a sweep builds hundreds of simulators of one gearbox).
    """
    key = p.config_hash()
    if key not in _STABILITY_CACHE:
        if len(_STABILITY_CACHE) > 256:
            _STABILITY_CACHE.clear()
        _STABILITY_CACHE[key] = _stability_limit(p)
    return _STABILITY_CACHE[key]


def _stability_limit(p: ModelParams) -> float:
    peak = 1.0 + sum(abs(a) + abs(b) for a, b in p.mesh.stiffness_harmonics_rel)
    w = modal_analysis(p, stiffness_scale=peak).highest_omega_rad_s
    return 2.0 * np.sqrt(2.0) / w
