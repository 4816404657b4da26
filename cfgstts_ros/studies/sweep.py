"""Speed sweep (the paper's Fig. 15): RMS DTE per mesh against input speed.

Every speed starts from the static equilibrium, runs to a periodic steady state
(or to the transient cap, reported) and records whole periods; samples are taken
synchronously with the mesh, a few per period, which is all an RMS needs.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.signal import find_peaks

from cfgstts_ros.model import MESH_IDS, MESH_NAMES, ModelParams, modal_analysis
from cfgstts_ros.model.modal import rk4_stability_limit_s

from .common import (StudyError, default_workers, out_dir, parallel_map, print_table,
                     pyplot, run_steady, write_csv, write_json)

PAPER_PEAKS_RPM = (993.0, 1986.0, 4021.0, 7097.0, 14244.0)


@dataclass(frozen=True)
class SweepSettings:
    samples_per_cycle: int = 8
    min_cycles: int = 60
    max_cycles: int = 1500
    block_cycles: int = 40
    record_cycles: int = 32
    tol: float = 2e-2


@dataclass
class SweepResult:
    speeds_rpm: np.ndarray          # (n,)
    rms_dte_m: np.ndarray           # (n, 10) RMS of the DTE (the paper's quantity)
    std_dte_m: np.ndarray           # (n, 10) RMS of its fluctuation about the mean
    period_cycles: np.ndarray       # (n,) 0 where not periodic by the cap
    transient_cycles: np.ndarray    # (n,)
    gap_fraction: np.ndarray        # (n,) share of mesh-samples in the backlash gap
    max_force_N: np.ndarray         # (n,)
    peaks_rpm: np.ndarray           # speeds of the RMS peaks found, by prominence
    critical_rpm: np.ndarray        # the model's own critical speeds (distinct modes)
    wall_s: float
    workers: int

    @property
    def n_settled(self) -> int:
        return int((self.period_cycles > 0).sum())


def _job(args):
    p, rpm, s, lim = args
    st = run_steady(p, rpm, samples_per_cycle=s.samples_per_cycle, min_cycles=s.min_cycles,
                    max_cycles=s.max_cycles, block_cycles=s.block_cycles,
                    record_cycles=s.record_cycles, tol=s.tol, stability_limit_s=lim)
    d = st.record.dte_m
    if st.blown_up or len(d) == 0:
        nan = np.full(10, np.nan)
        return rpm, nan, nan, 0, st.transient_cycles, np.nan, np.nan
    return (rpm, np.sqrt(np.mean(d ** 2, axis=0)), np.std(d, axis=0),
            st.period_cycles or 0, st.transient_cycles,
            float(np.mean(st.record.contact_state == 0)),
            float(np.abs(st.record.contact_force_N).max()))


def find_rms_peaks(speeds_rpm, rms, max_peaks: int = 8, rel_prominence: float = 0.03,
                   with_prominence: bool = False):
    """Speeds of the peaks of the mesh-averaged, median-normalised RMS curve, the most
    prominent first (at most max_peaks; prominence >= rel_prominence of the median).
    with_prominence: also return the prominences (fractions of the median level)."""
    r = np.asarray(rms, float)
    ok = np.all(np.isfinite(r), axis=1)
    if ok.sum() < 3:
        return (np.zeros(0), np.zeros(0)) if with_prominence else np.zeros(0)
    s = np.asarray(speeds_rpm, float)[ok]
    curve = np.mean(r[ok] / np.median(r[ok], axis=0), axis=1)
    idx, prop = find_peaks(curve, prominence=rel_prominence)
    order = np.argsort(prop["prominences"])[::-1][:max_peaks]
    if with_prominence:
        return s[idx[order]], prop["prominences"][order]
    return s[idx[order]]


def nearest_peaks(res: "SweepResult", targets=PAPER_PEAKS_RPM, rel_prominence=0.005):
    """For each target speed the nearest local peak of the RMS curve of any noticeable
    prominence: [(target, speed or None, prominence)]."""
    sp, pr = find_rms_peaks(res.speeds_rpm, res.rms_dte_m, max_peaks=1000,
                            rel_prominence=rel_prominence, with_prominence=True)
    out = []
    lo, hi = res.speeds_rpm.min(), res.speeds_rpm.max()
    for t in targets:
        if len(sp) == 0 or not lo <= t <= hi:        # nothing found, or not swept
            out.append((float(t), None, None))
            continue
        k = int(np.argmin(np.abs(sp - t)))
        out.append((float(t), float(sp[k]), float(pr[k])))
    return out


def run_sweep(p: ModelParams, speeds_rpm=None, *, settings: SweepSettings | None = None,
              workers: int | None = None, progress: bool = True) -> SweepResult:
    """The sweep over speeds_rpm (default 400 speeds, 200..20000 rpm)."""
    s = settings or SweepSettings()
    sp = np.linspace(200.0, 20000.0, 400) if speeds_rpm is None else np.asarray(speeds_rpm, float)
    if sp.ndim != 1 or len(sp) < 1 or not np.all(np.isfinite(sp)) or np.any(sp <= 0):
        raise StudyError(f"speeds_rpm: got {speeds_rpm!r}, allowed: a list of speeds > 0 rpm")
    lim = rk4_stability_limit_s(p)
    t0 = time.perf_counter()
    rows = parallel_map(_job, [(p, float(r), s, lim) for r in sp], workers=workers,
                        desc="sweep", progress=progress)
    wall = time.perf_counter() - t0
    rms = np.array([r[1] for r in rows])
    modal = modal_analysis(p)
    crit = np.array([m.critical_speed_rpm for m in modal.modes])
    return SweepResult(
        speeds_rpm=sp, rms_dte_m=rms, std_dte_m=np.array([r[2] for r in rows]),
        period_cycles=np.array([r[3] for r in rows]),
        transient_cycles=np.array([r[4] for r in rows]),
        gap_fraction=np.array([r[5] for r in rows]),
        max_force_N=np.array([r[6] for r in rows]),
        peaks_rpm=find_rms_peaks(sp, rms), critical_rpm=crit, wall_s=wall,
        workers=workers or default_workers())


def nearest(values, targets) -> list[tuple[float, float | None]]:
    """For each target, the nearest value (or None)."""
    v = np.asarray(values, float)
    return [(float(t), float(v[np.argmin(np.abs(v - t))]) if len(v) else None)
            for t in targets]


def plot_sweep(res: SweepResult, path, title: str = "") -> None:
    plt = pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(12, 10), sharex=True,
                             gridspec_kw={"height_ratios": [3, 3, 2]})
    lo, hi = res.speeds_rpm.min(), res.speeds_rpm.max()
    crit = [c for c in res.critical_rpm if lo <= c <= hi]
    pk_idx = [int(np.argmin(np.abs(res.speeds_rpm - pk))) for pk in res.peaks_rpm]

    def marks(ax, y):
        for c in crit:
            ax.axvline(c, color="0.6", lw=0.6, ls=":")
        ax.plot([], [], color="0.6", ls=":", label="model critical speeds")
        for k, pk in enumerate(PAPER_PEAKS_RPM):
            ax.axvline(pk, color="red", lw=0.9, ls="--", alpha=0.7,
                       label="paper's peaks (Fig. 15)" if k == 0 else None)
        ax.plot(res.speeds_rpm[pk_idx], y[pk_idx] * 1.15, "kv", ms=6, ls="",
                label="peaks found")
        ax.set_yscale("log")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.005, 1.0))

    for ax, sl, face in ((axes[0], slice(0, 5), "upper"), (axes[1], slice(5, 10), "lower")):
        for i in range(sl.start, sl.stop):
            ax.plot(res.speeds_rpm, res.rms_dte_m[:, i] * 1e6, lw=1.0,
                    label=f"δ{MESH_IDS[i]} {MESH_NAMES[i]}")
        marks(ax, np.nanmax(res.rms_dte_m[:, sl], axis=1) * 1e6)
        ax.set_ylabel("RMS of DTE (µm)")
        ax.set_title(f"gear pairs with the {face} face gear (RMS including the mean, as the "
                     "paper plots it)", fontsize=9)
    ac = np.nanmean(res.std_dte_m, axis=1) * 1e6
    axes[2].plot(res.speeds_rpm, ac, "k-", lw=1.0, label="mean over the 10 meshes")
    marks(axes[2], ac)
    axes[2].set_ylabel("RMS of the DTE\nfluctuation (µm)")
    axes[2].set_title("fluctuation about the mean (standard deviation), mesh-averaged",
                      fontsize=9)
    axes[2].set_xlabel("input pinion speed (rpm)")
    fig.suptitle(title or f"Speed sweep, {len(res.speeds_rpm)} speeds "
                 f"({res.n_settled} periodic), {res.wall_s:.1f} s wall")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def save_sweep(res: SweepResult, d, stem: str = "sweep", title: str = "") -> dict:
    header = (["speed_rpm", "period_cycles", "transient_cycles", "gap_fraction", "max_force_N"]
              + [f"rms_dte_{m}_m" for m in MESH_IDS] + [f"std_dte_{m}_m" for m in MESH_IDS])
    rows = [[res.speeds_rpm[k], int(res.period_cycles[k]), int(res.transient_cycles[k]),
             res.gap_fraction[k], res.max_force_N[k], *res.rms_dte_m[k], *res.std_dte_m[k]]
            for k in range(len(res.speeds_rpm))]
    csv_path = write_csv(d / f"{stem}.csv", header, rows)
    png = d / f"{stem}.png"
    plot_sweep(res, png, title)
    summary = {"wall_s": res.wall_s, "n_speeds": len(res.speeds_rpm),
               "n_periodic": res.n_settled, "peaks_rpm": res.peaks_rpm,
               "paper_peaks_rpm": PAPER_PEAKS_RPM,
               "nearest_found_to_paper": nearest(res.peaks_rpm, PAPER_PEAKS_RPM),
               "critical_rpm": res.critical_rpm}
    write_json(d / f"{stem}_summary.json", summary)
    return {"csv": csv_path, "png": png, "summary": summary}


def add_arguments(ap) -> None:
    ap.add_argument("--start", type=float, default=200.0, help="first speed, rpm")
    ap.add_argument("--stop", type=float, default=20000.0, help="last speed, rpm")
    ap.add_argument("--n", type=int, default=400, help="number of speeds")
    ap.add_argument("--samples-per-cycle", type=int, default=SweepSettings.samples_per_cycle)
    ap.add_argument("--min-cycles", type=int, default=SweepSettings.min_cycles)
    ap.add_argument("--max-cycles", type=int, default=SweepSettings.max_cycles,
                    help="transient cap, mesh cycles")
    ap.add_argument("--record-cycles", type=int, default=SweepSettings.record_cycles)
    ap.add_argument("--tol", type=float, default=SweepSettings.tol,
                    help="periodicity tolerance (relative)")


def main(args, p: ModelParams) -> int:
    if args.n < 1 or not (0 < args.start <= args.stop):
        raise StudyError(f"--start/--stop/--n: got {args.start}, {args.stop}, {args.n}; "
                         "allowed: 0 < start <= stop, n >= 1")
    s = SweepSettings(args.samples_per_cycle, args.min_cycles, args.max_cycles,
                      SweepSettings.block_cycles, args.record_cycles, args.tol)
    res = run_sweep(p, np.linspace(args.start, args.stop, args.n), settings=s,
                    workers=args.workers, progress=not args.quiet)
    d = out_dir(args.out, "sweep")
    out = save_sweep(res, d)
    print(f"sweep: {len(res.speeds_rpm)} speeds in {res.wall_s:.1f} s wall on "
          f"{res.workers} worker(s); {res.n_settled} periodic within "
          f"tol {s.tol:g}, the rest capped at {s.max_cycles} cycles")
    print_table(["paper peak (rpm)", "nearest local peak (rpm)", "diff (%)",
                 "prominence (%)"],
                [(t, f, None if f is None else 100 * (f - t) / t,
                  None if pr is None else 100 * pr) for t, f, pr in nearest_peaks(res)])
    print(f"peaks found (by prominence): {np.round(res.peaks_rpm).tolist()}")
    print(f"wrote {out['csv']} and {out['png']}")
    return 0
