"""Compiled fixed-step RK4 of the vibration coordinates (numba).

The state is split as in MODEL.md section 5: a rigid rotation (pinion angle Theta,
speed Omega) advanced analytically with a constant acceleration per step, and the
vibration coordinates q, v (the 30 DOFs that carry stiffness: the 14 tilts are
exact constants and are left out) advanced by classic RK4.  Torques, the speed
set-point and the governor output are held per step; ramps are functions of the
integer step counter, so a run is bit-identical however it is cut into chunks.

Only cos/sin of the mesh phase is evaluated per stage (stages 2 and 3 share it);
every mesh's harmonics follow by the angle-addition formulas from precomputed
cos/sin of its phase offset.  No exceptions inside: the kernel returns a status.
"""
from __future__ import annotations

import math
import os
from pathlib import Path

if "NUMBA_CACHE_DIR" not in os.environ:      # a writable cache wherever we are installed
    os.environ["NUMBA_CACHE_DIR"] = str(Path.home() / ".cache" / "cfgstts_ros" / "numba")

import numba as nb
import numpy as np

OK, BLOWN_UP = 0, 1
MODE_PRESCRIBED, MODE_FREE, MODE_GOVERNED = 0, 1, 2


@nb.njit(cache=True, inline="always")
def _ramp(a0, a1, n, n0, nr):
    if nr <= 0 or n >= n0 + nr:
        return a1
    if n <= n0:
        return a0
    return a0 + (a1 - a0) * ((n - n0) / nr)


@nb.njit(cache=True, inline="always")
def _excite(th, ct, st, wdot, ex, kk, ee, eed):
    """Per-mesh stiffness kk (N/m), TE ee (m) and TE rate eed (m/s).

    th: mesh phase Zp * Theta (rad) with cos ct, sin st; wdot its rate (rad/s).
    ex: excitation tuple (see Simulator._excitation_data): per-mesh phase offsets
    (cos, sin of n * phase), per-mesh harmonics, mean stiffness and TE, and the
    condition terms: tooth-window faults and once-per-revolution TE sinusoids.
    """
    cph, sph, ka, kb, em, tc, td, k0, phase, tfi, tf, sfi, sf = ex
    nh = ka.shape[1]
    for i in range(kk.shape[0]):
        k = 1.0
        e = em[i]
        ed = 0.0
        cn, sn = ct, st              # cos, sin of n * theta_m by recurrence
        for h in range(nh):
            ci = cn * cph[i, h] + sn * sph[i, h]     # cos(n (theta - phase_i))
            si = sn * cph[i, h] - cn * sph[i, h]
            k += ka[i, h] * ci + kb[i, h] * si
            e += tc[i, h] * ci + td[i, h] * si
            ed += (h + 1) * wdot * (td[i, h] * ci - tc[i, h] * si)
            cn, sn = cn * ct - sn * st, sn * ct + cn * st
        kk[i] = k * k0[i]
        ee[i] = e
        eed[i] = ed
    # tooth-local faults: a raised-cosine window of `width` mesh cycles, centred
    # on the cycles in which the faulty tooth engages this mesh (once a revolution)
    for f in range(tfi.shape[0]):
        i = tfi[f]
        period, offset, width, depth, te_add = tf[f, 0], tf[f, 1], tf[f, 2], tf[f, 3], tf[f, 4]
        c = (th - phase[i]) / (2.0 * math.pi)
        u = (c - offset + 0.5 * width) % period
        if u < width:
            a = 2.0 * math.pi * u / width
            w = 0.5 * (1.0 - math.cos(a))
            kk[i] *= 1.0 - depth * w
            ee[i] += te_add * w
            eed[i] += te_add * 0.5 * math.sin(a) * (2.0 * math.pi / width) * wdot / (2.0 * math.pi)
    # once-per-revolution TE (eccentricity / run-out): amp cos(2 pi c / period + ph)
    for f in range(sfi.shape[0]):
        i = sfi[f]
        period, amp, ph = sf[f, 0], sf[f, 1], sf[f, 2]
        c = (th - phase[i]) / (2.0 * math.pi)
        arg = 2.0 * math.pi * c / period + ph
        ee[i] += amp * math.cos(arg)
        eed[i] -= amp * math.sin(arg) * wdot / period


@nb.njit(cache=True, inline="always")
def _accel(q, v, kk, ee, eed, out, f, minv, ks, gi, gv, shs, shp, kt, c, b, gapdamp, qv):
    """Vibration accelerations `out` (na,) for state (q, v) and mesh excitation."""
    na = q.shape[0]
    for d in range(na):
        f[d] = qv[d] - ks[d] * q[d]
    for s in range(shs.shape[0]):
        tw = q[shs[s]] - q[shp[s]]
        f[shs[s]] -= kt[s] * tw
        f[shp[s]] += kt[s] * tw
    for i in range(gi.shape[0]):
        dl = -ee[i]
        dd = -eed[i]
        for j in range(gi.shape[1]):
            dl += gv[i, j] * q[gi[i, j]]
            dd += gv[i, j] * v[gi[i, j]]
        if dl >= b[i]:
            F = kk[i] * (dl - b[i]) + c[i] * dd
        elif dl <= -b[i]:
            F = kk[i] * (dl + b[i]) + c[i] * dd
        else:
            F = c[i] * dd if gapdamp else 0.0
        for j in range(gi.shape[1]):
            f[gi[i, j]] -= gv[i, j] * F
    for d in range(na):
        out[d] = f[d] * minv[d]


@nb.njit(cache=True)
def run(q, v, rig, n_out, dec, h, n_start,
        mode, zp, theta_wrap, tq0, tq1, tq_n0, tq_nr, om0, om1, om_n0, om_nr,
        P, rvec, gov, minv, ks, gi, gv, shs, shp, kt, ex, c, b, gapdamp, qlim,
        out_q, out_v, out_rig, out_tq):
    """Advance n_out * dec RK4 steps of size h (s), recording every dec-th state.

    q, v: (na,) vibration state, updated in place. rig: [Theta, Omega, I_gov],
    updated in place. n_start: global step counter at entry (ramps use it).
    tq0 -> tq1 (4,) torques [T_left, T_right, T_upper, T_tail] ramped over tq_nr
    steps from step tq_n0; om0 -> om1 the speed set-point (rad/s) likewise.
    P (na, 4): vibration load per unit torque; rvec (4,): rigid acceleration per unit
    torque; gov: [kp, ki, max] of the PI governor.
    Returns (status, steps done).
    """
    na = q.shape[0]
    f = np.empty(na)
    qv = np.empty(na)
    acc = np.empty(na)
    vsum = np.empty(na)
    asum = np.empty(na)
    qs = np.empty(na)
    vs = np.empty(na)
    nm = gi.shape[0]
    kk1 = np.empty(nm); ee1 = np.empty(nm); ed1 = np.empty(nm)
    kk2 = np.empty(nm); ee2 = np.empty(nm); ed2 = np.empty(nm)
    kk3 = np.empty(nm); ee3 = np.empty(nm); ed3 = np.empty(nm)
    T = np.empty(4)
    Tp = np.full(4, np.nan)
    n = n_start
    th, om, ig = rig[0], rig[1], rig[2]
    for o in range(n_out):
        for _ in range(dec):
            for r in range(4):
                T[r] = _ramp(tq0[r], tq1[r], n, tq_n0, tq_nr)
            wset = _ramp(om0, om1, n, om_n0, om_nr)
            if mode == MODE_PRESCRIBED:
                a = (_ramp(om0, om1, n + 1, om_n0, om_nr) - wset) / h
                om = wset
            else:
                if mode == MODE_GOVERNED:
                    u = gov[0] * (wset - om) + gov[1] * ig
                    if u > gov[2]:
                        u = gov[2]
                    elif u < -gov[2]:
                        u = -gov[2]
                    else:
                        ig += h * (wset - om)
                    T[0] += 0.5 * u
                    T[1] += 0.5 * u
                a = 0.0
                for r in range(4):
                    a += rvec[r] * T[r]
            same = True
            for r in range(4):
                if T[r] != Tp[r]:
                    same = False
                Tp[r] = T[r]
            if not same:                       # the vibration load changes with T only
                for d in range(na):
                    s = 0.0
                    for r in range(4):
                        s += P[d, r] * T[r]
                    qv[d] = s
            # mesh phase and its rate at the stage times 0, h/2, h
            hh = 0.5 * h
            t1 = zp * th
            t2 = zp * (th + om * hh + 0.5 * a * hh * hh)
            t3 = zp * (th + om * h + 0.5 * a * h * h)
            w1 = zp * om
            w2 = zp * (om + a * hh)
            w3 = zp * (om + a * h)
            _excite(t1, math.cos(t1), math.sin(t1), w1, ex, kk1, ee1, ed1)
            _excite(t2, math.cos(t2), math.sin(t2), w2, ex, kk2, ee2, ed2)
            _excite(t3, math.cos(t3), math.sin(t3), w3, ex, kk3, ee3, ed3)
            _accel(q, v, kk1, ee1, ed1, acc, f, minv, ks, gi, gv, shs, shp, kt,
                   c, b, gapdamp, qv)
            for d in range(na):
                vsum[d] = v[d]
                asum[d] = acc[d]
                qs[d] = q[d] + hh * v[d]
                vs[d] = v[d] + hh * acc[d]
            _accel(qs, vs, kk2, ee2, ed2, acc, f, minv, ks, gi, gv, shs, shp, kt,
                   c, b, gapdamp, qv)
            for d in range(na):
                vsum[d] += 2.0 * vs[d]
                asum[d] += 2.0 * acc[d]
                qs[d] = q[d] + hh * vs[d]
                vs[d] = v[d] + hh * acc[d]
            _accel(qs, vs, kk2, ee2, ed2, acc, f, minv, ks, gi, gv, shs, shp, kt,
                   c, b, gapdamp, qv)
            for d in range(na):
                vsum[d] += 2.0 * vs[d]
                asum[d] += 2.0 * acc[d]
                qs[d] = q[d] + h * vs[d]
                vs[d] = v[d] + h * acc[d]
            _accel(qs, vs, kk3, ee3, ed3, acc, f, minv, ks, gi, gv, shs, shp, kt,
                   c, b, gapdamp, qv)
            h6 = h / 6.0
            for d in range(na):
                q[d] += h6 * (vsum[d] + vs[d])
                v[d] += h6 * (asum[d] + acc[d])
            # rigid rotation: exact for constant acceleration over the step
            th = th + om * h + 0.5 * a * h * h
            om = om + a * h
            if th > theta_wrap:
                th -= theta_wrap
            elif th < -theta_wrap:
                th += theta_wrap
            n += 1
        out_q[o, :] = q
        out_v[o, :] = v
        out_rig[o, 0] = th
        out_rig[o, 1] = om
        out_rig[o, 2] = ig
        out_tq[o, :] = T
        for d in range(na):
            x = q[d]
            if not (abs(x) <= qlim[d]) or not math.isfinite(v[d]):
                rig[0], rig[1], rig[2] = th, om, ig
                return BLOWN_UP, (o + 1) * dec
    rig[0], rig[1], rig[2] = th, om, ig
    return OK, n_out * dec


@nb.njit(cache=True)
def mesh_outputs(oq, ov, orig, zp, gi, gv, ex, c, b, gapdamp, F, dte, rate, delta,
                 state, kk):
    """Per-sample mesh quantities with the integrator's own formulas.

    oq, ov (n, na) vibration states; orig (n, 3) rigid [Theta, Omega, I]. Fills
    F (N), dte = G q (m), rate = G v (m/s), delta = dte - e (m), state (int8) and
    kk (N/m), each (n, 10).
    """
    nm = gi.shape[0]
    ee = np.empty(nm)
    eed = np.empty(nm)
    kr = np.empty(nm)
    for o in range(oq.shape[0]):
        t = zp * orig[o, 0]
        _excite(t, math.cos(t), math.sin(t), zp * orig[o, 1], ex, kr, ee, eed)
        for i in range(nm):
            g = 0.0
            r = 0.0
            for j in range(gi.shape[1]):
                g += gv[i, j] * oq[o, gi[i, j]]
                r += gv[i, j] * ov[o, gi[i, j]]
            dl = g - ee[i]
            dd = r - eed[i]
            if dl >= b[i]:
                f = kr[i] * (dl - b[i]) + c[i] * dd
                s = 1
            elif dl <= -b[i]:
                f = kr[i] * (dl + b[i]) + c[i] * dd
                s = -1
            else:
                f = c[i] * dd if gapdamp else 0.0
                s = 0
            F[o, i] = f
            dte[o, i] = g
            rate[o, i] = r
            delta[o, i] = dl
            state[o, i] = s
            kk[o, i] = kr[i]
