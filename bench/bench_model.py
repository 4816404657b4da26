#!/usr/bin/env python3
"""Benchmark of the dynamics core against scipy's solve_ivp on the same model.

Prints a table and, as its last line, one JSON object (also written to
bench/results/model.json):
  rk4_steps_per_s          compiled RK4 steps per second, one core, no outputs
  rtf_rated                real-time factor at 7600 rpm, default step, all outputs
  speedup_vs_solve_ivp     wall-time ratio solve_ivp / ours over the same window at
                           equal (or better for scipy) contact-force accuracy
  seconds_for_200_mesh_cycles  wall time for 200 mesh cycles at rated, with outputs
The baseline runs in the same process on the same compiled right-hand side, so the
ratio measures the integrators, not Python against machine code.
"""
from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cfgstts_ros.model import Simulator, load_params  # noqa: E402
from cfgstts_ros.model.reference import forces_from_states, reference_solution  # noqa: E402


def _err(F, Fr):
    """Worst per-mesh RMS force error relative to the mesh's RMS force."""
    return float((np.sqrt(np.mean((F - Fr) ** 2, 0)) / np.sqrt(np.mean(Fr ** 2, 0))).max())


def kernel_rate(p, sim_s=2.0):
    sim = Simulator(p)
    sim.step(0.01)                                   # compile / load the cache
    from cfgstts_ros.model import outputs as O, simulator as S
    spent = [0.0]
    orig = S.compute_outputs

    def timed(*a):
        t0 = time.thread_time()
        r = orig(*a)
        spent[0] += time.thread_time() - t0
        return r
    S.compute_outputs = timed
    try:
        t0 = time.thread_time()        # CPU time of this thread: "one core"
        sim.step(sim_s)
        wall = time.thread_time() - t0
    finally:
        S.compute_outputs = orig
    steps = sim_s / sim.dt_s
    return steps / (wall - spent[0]), sim.dt_s, spent[0] / sim_s


def rtf_rated(p, sim_s=3.0, chunk_s=0.02):
    sim = Simulator(p)
    sim.step(chunk_s)
    n = int(round(sim_s / chunk_s))
    t0 = time.perf_counter()
    c0 = time.thread_time()
    keep = 0
    for _ in range(n):
        r = sim.step(chunk_s)
        keep += r.contact_force_N.size        # every output is materialised
    wall = time.perf_counter() - t0
    cpu = time.thread_time() - c0
    return sim_s / wall, sim_s / cpu


def vs_scipy(p, window_s=0.01):
    sim = Simulator(p)
    sim.step(0.5)                                    # past the start-up transient
    t, q, v, _ = reference_solution(sim, window_s, rtol=1e-11)
    Fr = forces_from_states(sim, t - sim.t_s, q, v)
    ours = Simulator(p)
    ours.step(0.5)
    t0 = time.perf_counter()
    F = ours.step(window_s).contact_force_N
    t_ours = time.perf_counter() - t0
    e_ours = _err(F, Fr)
    rows = {}
    for method in ("RK45", "DOP853"):
        best = None
        for rtol in (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8):
            t0 = time.perf_counter()
            ts, qs, vs, sol = reference_solution(sim, window_s, method=method, rtol=rtol,
                                                 atol=np.r_[np.full(len(sim._q), rtol * 1e-4),
                                                            np.full(len(sim._q), rtol * 1e-1)])
            wall = time.perf_counter() - t0
            e = _err(forces_from_states(sim, ts - sim.t_s, qs, vs), Fr)
            best = (rtol, wall, e, sol.nfev)
            print(f"  {method:6s} rtol={rtol:.0e}: {wall:7.3f} s, nfev={sol.nfev:8d}, "
                  f"force error {100 * e:.3f} %", file=sys.stderr)
            if e <= e_ours:
                break
        rows[method] = best
    return t_ours, e_ours, rows


def main():
    p = load_params()
    print("cfgstts_ros model benchmark (one core, rated condition 7600 rpm)", file=sys.stderr)
    rate, dt, out_cost = kernel_rate(p)
    print(f"RK4 kernel: {rate / 1e6:.3f} M steps/s at dt = {dt:.4g} s "
          f"(outputs cost {out_cost:.3f} s per sim s)", file=sys.stderr)
    rtf, rtf_cpu = rtf_rated(p)
    print(f"real-time factor at rated with all outputs: {rtf:.1f} wall, {rtf_cpu:.1f} per "
          f"CPU second (differ when the machine is busy)", file=sys.stderr)
    sim = Simulator(p)
    sim.step(0.01)
    tm = 60.0 / (7600 * 23)
    t0 = time.perf_counter()
    sim.step(200 * tm)
    t200 = time.perf_counter() - t0
    print(f"200 mesh cycles: {t200:.4f} s (the paper: about 300 s)", file=sys.stderr)
    t_ours, e_ours, rows = vs_scipy(p)
    ratios = {m: r[1] / t_ours for m, r in rows.items()}
    print(f"10 ms window: ours {t_ours * 1e3:.2f} ms at {100 * e_ours:.3f} % force error; "
          + ", ".join(f"{m} {rows[m][1]:.2f} s (rtol {rows[m][0]:.0e}, {100 * rows[m][2]:.3f} %)"
                      f" = {ratios[m]:.0f}x" for m in rows), file=sys.stderr)
    result = {
        "rk4_steps_per_s": rate,
        "dt_s": dt,
        "rtf_rated": rtf,
        "rtf_rated_per_cpu_s": rtf_cpu,
        "load_average_1min": os.getloadavg()[0],
        "speedup_vs_solve_ivp": min(ratios.values()),
        "speedup_vs_rk45": ratios["RK45"],
        "speedup_vs_dop853": ratios["DOP853"],
        "force_error_ours": e_ours,
        "seconds_for_200_mesh_cycles": t200,
        "paper_seconds_for_200_mesh_cycles": 300.0,
        "cpu": os.cpu_count(),
    }
    out = Path(__file__).resolve().parent / "results"
    out.mkdir(exist_ok=True)
    (out / "model.json").write_text(json.dumps(result, indent=2))
    print(json.dumps(result))


if __name__ == "__main__":
    main()
