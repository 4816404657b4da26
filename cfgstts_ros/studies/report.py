"""Regenerate docs/REPRODUCTION.md and docs/figures/: every study, both variants.

    python -m cfgstts_ros.studies report [--docs DIR] [--quick]

Runs, in order (progress on stderr): modal analysis, cold-start calibrations (Table 4
for both variants, and the recovery of the model's own parameters), the rated point
(both variants and the damping-in-gap option), the speed sweeps, the parameter series,
then writes the Markdown (report_md.py). The `opposed` variant is refitted to Table 4
from a cold start first, so both variants are compared at their own best estimate.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from cfgstts_ros.model import ModelParams, modal_analysis

from . import backlash, phase, stiffness
from .calibrate import (DEFAULT_FIT, FIG11_KT_BOUNDS, calibrate, default_fit, get_value,
                        write_model)
from .modal import modal_table, save_modal
from .rated import plot_rated, run_rated, summarize
from .common import run_steady
from .series import run_cases, save_series
from .sweep import SweepSettings, nearest_peaks, run_sweep, save_sweep

DOCS = Path(__file__).resolve().parents[2] / "docs"


def _log(msg: str, quiet: bool) -> None:
    if not quiet:
        sys.stderr.write(f"[report] {msg}\n")
        sys.stderr.flush()


def run_all(p: ModelParams, fig_dir: Path, *, workers=None, quiet=False,
            quick=False) -> dict:
    """Every number and figure of the report; figures go to fig_dir."""
    t0 = time.perf_counter()
    prog = not quiet
    fig_dir.mkdir(parents=True, exist_ok=True)
    R: dict = {"quick": quick, "config_hash": p.config_hash()}
    cal_kw = dict(starts=4, screen=40, samples=2000, hops=1) if quick else {}

    _log("1/8 modal analysis and calibration (cold starts)", quiet)
    R["modal"] = modal_table(p)
    save_modal(R["modal"], fig_dir, "modal", "Table 4 vs the model (paper variant, shipped "
               "estimate)")
    # Table 4 fits with k_t held to Fig. 11's twist range (the paper's own data)
    fit = dict(default_fit(p), **{"shaft.torsional_stiffness_Nm_rad": FIG11_KT_BOUNDS})
    R["fit_bounds"] = fit
    R["fit_paper"] = calibrate(p, fit=fit, seed=0, workers=workers, progress=prog, **cal_kw)
    own = modal_analysis(p).distinct_hz
    rec = calibrate(p, own, seed=1, workers=workers, progress=prog, **cal_kw)
    R["recovery"] = {"names": rec.names, "rms": rec.rms_rel_error,
                     "max_param_dev": float(np.max(np.abs(
                         rec.values / np.array([get_value(p, n) for n in rec.names]) - 1))),
                     "n_targets": len(own)}
    po0 = p.replace({"geometry": {"variant": "opposed"}})
    R["modal_opposed_unfitted"] = modal_table(po0)
    R["fit_opposed"] = fo = calibrate(po0, fit=fit, seed=0, workers=workers, progress=prog,
                                      **cal_kw)
    po = fo.params
    write_model(fo, fig_dir / "opposed_fitted_model.yaml",
                "from Table 4 (opposed variant, cold start)")
    R["modal_opposed"] = modal_table(po)
    save_modal(R["modal_opposed"], fig_dir, "modal_opposed",
               "Table 4 vs the model (opposed variant, refitted)")
    R["params"] = {"paper": p, "opposed": po}

    _log("2/8 rated condition (both variants, damping-in-gap option)", quiet)
    mc = 1000 if quick else 6000
    for key, q in (("paper", p), ("opposed", po),
                   ("gapdamp", p.replace({"mesh": {"damping_in_gap": True}}))):
        st = run_rated(q, max_cycles=mc)
        R[f"rated_{key}"] = summarize(st, q)
        if key != "gapdamp":
            plot_rated(st, R[f"rated_{key}"], fig_dir, f"rated_{key}", f"{key} variant")

    _log("3/8 speed sweeps", quiet)
    n = 40 if quick else 400
    speeds = np.linspace(200.0, 20000.0, n)
    for key, q in (("paper", p), ("opposed", po)):
        res = run_sweep(q, speeds, workers=workers, progress=prog)
        save_sweep(res, fig_dir, f"sweep_{key}",
                   f"Fig. 15, {key} variant: {n} speeds, {res.n_settled} periodic, "
                   f"{res.wall_s:.1f} s wall")
        R[f"sweep_{key}"] = res
        R[f"sweep_{key}_near"] = nearest_peaks(res)
    # transient settings check: the same sweep, tighter tolerance and a longer cap
    tight = SweepSettings(tol=5e-3, max_cycles=4000)
    R["sweep_check"] = (tight, run_sweep(p, speeds, settings=tight, workers=workers,
                                         progress=prog))
    # the slowest speed to settle: the fluctuation after a short and a long transient
    slow = float(R["sweep_paper"].speeds_rpm[np.argmax(np.abs(
        R["sweep_paper"].rms_dte_m / R["sweep_check"][1].rms_dte_m - 1).max(axis=1))])
    R["slow"] = (slow, [(n, float(run_steady(p, slow, samples_per_cycle=8, min_cycles=n,
                                                max_cycles=n, record_cycles=64).record
                                     .dte_m.std(axis=0).mean())) for n in (300, 1500, 6000)])
    h2 = p.replace({"mesh": {"stiffness_harmonics_rel":
                             [list(p.mesh.stiffness_harmonics_rel[0]), [0.05, 0.0]]}})
    low = np.linspace(800.0, 1250.0, 16 if quick else 46)
    R["sweep_low"] = {key: run_sweep(q, low, workers=workers, progress=prog,
                                     settings=SweepSettings())
                      for key, q in (("base", p), ("h2", h2))}

    series = [("backlash_cases", backlash.five_cases, "Fig. 20: backlash on chosen pairs"),
              ("backlash_series", backlash.series_cases, "Fig. 21: backlash 2b on all pairs"),
              ("shaft_stiffness", stiffness.shaft_cases, "Fig. 22: input-shaft stiffness"),
              ("mesh_stiffness", stiffness.mesh_cases, "Fig. 23: mean mesh stiffness"),
              ("phase", phase.phase_cases, "Fig. 24: odd vs even pinion tooth number")]
    steady = dict(max_cycles=600, samples_per_cycle=20) if quick else None
    for k, (name, make, title) in enumerate(series):
        _log(f"{4 + k}/8 {title}", quiet)
        for key, q in (("paper", p), ("opposed", po)):
            res = run_cases(name, make(q), workers=workers, progress=prog, steady=steady)
            if key == "paper":
                save_series(res, fig_dir, name, title + " (paper variant)")
            R[f"{name}_{key}"] = res
    R["wall_s"] = time.perf_counter() - t0
    return R


def add_arguments(ap) -> None:
    ap.add_argument("--docs", metavar="DIR", default=None,
                    help=f"where REPRODUCTION.md and figures/ go (default {DOCS})")
    ap.add_argument("--quick", action="store_true",
                    help="reduced runs (fewer speeds, cycles and starts), for checks")


def main(args, p: ModelParams) -> int:
    from .report_md import render
    docs = Path(args.docs) if args.docs else DOCS
    fig = docs / "figures"
    R = run_all(p, fig, workers=args.workers, quiet=args.quiet, quick=args.quick)
    md = docs / "REPRODUCTION.md"
    md.write_text(render(R, fig_rel="figures"))
    print(f"wrote {md} and {len(list(fig.glob('*.png')))} figures in {fig} "
          f"({R['wall_s']:.0f} s)")
    return 0


__all__ = ["run_all", "main", "DEFAULT_FIT"]
