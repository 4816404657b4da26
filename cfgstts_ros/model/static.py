"""Static equilibrium under constant torques with mean stiffness and mean TE.

Solved in the vibration coordinates (the rigid rotation removed, MODEL.md section 5)
with an active set over the contact states: every mesh starts closed on the flank
its load sign asks for, and the set is updated until the states are consistent.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .excitation import BACK, FORWARD, GAP, load_sharing
from .params import ModelError, ModelParams
from .topology import N_MESH, TILT_DOFS, assemble


@dataclass(frozen=True)
class StaticSolution:
    q: np.ndarray               # (44,) displacements, m / rad
    contact_force_N: np.ndarray  # (10,)
    deformation_m: np.ndarray   # (10,) delta = G q - e_mean
    contact_state: np.ndarray   # (10,) int8
    lsc: np.ndarray             # (4,)
    residual: float             # max |generalised force| left, N or N m
    iterations: int


def vibration_load(p: ModelParams, torques_Nm, asm=None) -> np.ndarray:
    """Q minus its rigid-body inertial share (44,): the load the vibration sees."""
    a = asm or assemble(p)
    Q = a.B @ np.asarray(torques_Nm, float)
    return Q - a.m * a.phi * (a.phi @ Q) / a.rigid_inertia


def static_solution(p: ModelParams, input_torque_Nm=None, load_torque_Nm=None,
                    max_iter: int = 100) -> StaticSolution:
    """Static equilibrium: K_lin q + G^T F(q) = Q_vib, phi^T M q = 0, tilts = 0.

    The equilibrium minimises a convex potential (dead-zone mesh springs), so the
    active-set iteration is globalised by a backtracking line search on it: each
    step solves the linear problem of the current contact states and moves toward
    it only as far as the potential decreases, which cannot cycle (large backlash
    otherwise makes the idler states toggle). A gear whose meshes are all open is
    free within its backlash: a vanishing centring stiffness (1e-9 k0 on every mesh)
    makes the minimiser unique, the gear centred in its gap.
    """
    a = assemble(p)
    T_in = p.rated.input_torque_Nm if input_torque_Nm is None else input_torque_Nm
    T_ld = p.rated.load_torque_Nm if load_torque_Nm is None else load_torque_Nm
    Qv = vibration_load(p, list(T_in) + list(T_ld), a)
    e0, b, k0 = p.mesh.te_mean_m, a.b, a.k0
    keep = np.array([i for i in range(44) if i not in TILT_DOFS])
    Kl = np.diag(a.k_support) + a.K_shaft
    G = a.G

    def states(q):
        d = G @ q - e0
        return np.where(d >= b, FORWARD, np.where(d <= -b, BACK, GAP)).astype(np.int8)

    def energy(q):
        d = G @ q - e0
        stretch = np.maximum(np.abs(d) - b, 0.0)
        return (0.5 * q @ Kl @ q + 0.5 * k0 * (stretch @ stretch + _EPS * d @ d)
                - Qv @ q)

    # start: a contact-closed, backlash-free solution (every mesh on its load's flank)
    q = _solve(Kl, G, a, np.ones(N_MESH), np.zeros(N_MESH), Qv, keep, e0)
    state = np.where(G @ q - e0 >= 0, FORWARD, BACK).astype(np.int8)
    for it in range(1, max_iter + 1):
        target = _solve(Kl, G, a, (state != GAP).astype(float), state * b, Qv, keep, e0)
        new = states(target)
        if np.array_equal(new, state):
            # polish: centring only where a mesh is open (closed meshes exact)
            gap = (state == GAP).astype(float)
            q = _solve(Kl, G, a, 1.0 - gap, state * b, Qv, keep, e0, centre=gap)
            break
        step, e_now = target - q, energy(q)
        alpha = 1.0
        while alpha > 1e-6 and energy(q + alpha * step) > e_now:
            alpha *= 0.5
        q = q + alpha * step
        state = states(q)
    else:
        raise ModelError(f"static solution: contact states did not settle in {max_iter} "
                         f"iterations (last states {state.tolist()})")
    d = G @ q - e0
    F = np.where(d >= b, k0 * (d - b), np.where(d <= -b, k0 * (d + b), 0.0))
    res = Kl @ q + G.T @ F - Qv
    return StaticSolution(q=q, contact_force_N=F, deformation_m=d, contact_state=state,
                          lsc=load_sharing(F[None])[0], residual=float(np.abs(res).max()),
                          iterations=it)


_EPS = 1e-9


def _solve(Kl, G, a, closed, shift, Qv, keep, e0, centre=None):
    """Linear solve with closed meshes k0 (G q - e0 - shift) plus the centring
    stiffness on the meshes in `centre` (default all), constraint phi^T M q = 0."""
    k = a.k0 * closed
    kc = _EPS * a.k0 * (np.ones(len(closed)) if centre is None else centre)
    K = Kl + G.T @ ((k + kc)[:, None] * G)
    rhs = Qv + G.T @ (k * (e0 + shift) + kc * e0)
    Kr = K[np.ix_(keep, keep)]
    c = (a.m * a.phi)[keep]
    n = len(keep)
    A = np.zeros((n + 1, n + 1))
    A[:n, :n] = Kr
    A[:n, n] = c
    A[n, :n] = c
    x = np.linalg.lstsq(A, np.append(rhs[keep], 0.0), rcond=None)[0]
    q = np.zeros(44)
    q[keep] = x[:n]
    return q
