"""Rated condition at steady state (the paper's Sect. 3.2, Figs. 10-14).

From the static equilibrium the response is run until it repeats (period found in
mesh cycles, reported) and whole periods are recorded. Reported: DTE range per mesh
(Fig. 10), shaft twist (Fig. 11), contact forces over four mesh periods (Fig. 12),
power-flow direction per mesh (Fig. 13), LSCs (Fig. 14), time in the gap / on the
back flank, each beside the paper's value where the text gives one.
"""
from __future__ import annotations

import numpy as np

from cfgstts_ros.model import LSC_NAMES, MESH_IDS, MESH_NAMES, ModelParams

from .common import SteadyState, out_dir, print_table, pyplot, run_steady, write_json
from .loadshare import lsc_summary

# Fig. 10 DTE ranges stated in the text, m (min, max).
PAPER_DTE_RANGE_M = {61: (5e-5, 15e-5), 62: (5e-5, 15e-5), 71: (1e-5, 8e-5),
                     72: (1e-5, 8e-5), 63: (0.0, 4e-5), 64: (0.0, 4e-5), 73: (0.0, 4e-5),
                     74: (0.0, 4e-5), 65: (-4e-5, 2e-5), 75: (-8e-5, -3e-5)}
# Fig. 12 peak |contact force| stated in the text, N.
PAPER_PEAK_FORCE_N = {61: 48e3, 62: 48e3, 71: 30e3, 72: 30e3, 63: 13e3, 64: 13e3,
                      73: 13e3, 74: 13e3, 65: 15e3, 75: 31e3}
PAPER_MEAN_FORCE_61_N = 31.3e3
PAPER_TWIST_RAD = (3.5e-3, 3.7e-3)
PAPER_FACE_LSC = (1.1, 1.86, 1.44)      # min, max, mean (Fig. 14 / Fig. 18 LPM mean)
PAPER_INPUT_LSC_MEAN = 1.0099
PAPER_IDLER_LSC_MEAN = 1.035


def run_rated(p: ModelParams, *, samples_per_cycle: int = 40, min_cycles: int = 200,
              max_cycles: int = 6000, tol: float = 2e-3, record_cycles: int = 8,
              condition=None, speed_rpm: float | None = None) -> SteadyState:
    """Steady response at the rated point (or speed_rpm) of p."""
    return run_steady(p, p.rated.speed_rpm if speed_rpm is None else speed_rpm,
                      samples_per_cycle=samples_per_cycle, min_cycles=min_cycles,
                      max_cycles=max_cycles, block_cycles=100, record_cycles=record_cycles,
                      tol=tol, condition=condition)


def summarize(st: SteadyState, p: ModelParams) -> dict:
    rec = st.record
    F, d, cs = rec.contact_force_N, rec.dte_m, rec.contact_state
    meshes = {}
    for i, m in enumerate(MESH_IDS):
        flank = cs[:, i][cs[:, i] != 0]
        meshes[int(m)] = {
            "name": MESH_NAMES[i],
            "dte_min_m": float(d[:, i].min()), "dte_max_m": float(d[:, i].max()),
            "paper_dte_range_m": PAPER_DTE_RANGE_M[m],
            "force_mean_N": float(F[:, i].mean()), "force_min_N": float(F[:, i].min()),
            "force_max_N": float(F[:, i].max()),
            "peak_abs_force_N": float(np.abs(F[:, i]).max()),
            "paper_peak_force_N": PAPER_PEAK_FORCE_N[m],
            "gap_fraction": float(np.mean(cs[:, i] == 0)),
            "back_flank_fraction": float(np.mean(cs[:, i] == -1)),
            # Power goes pinion -> face gear on the forward flank, back on the back flank.
            "power_pinion_to_face_fraction": float(np.mean(cs[:, i] == 1)),
            "power_changes_sign": bool(len(flank) and flank.min() < 0 < flank.max()),
        }
    tw = rec.shaft_twist_rad
    out = {"speed_rpm": st.speed_rpm, "period_cycles": st.period_cycles,
           "settled": st.settled, "transient_cycles": st.transient_cycles,
           "residuals": st.residuals, "steady": st.describe(),
           "variant": p.geometry.variant, "meshes": meshes,
           "twist_min_rad": float(tw.min()), "twist_max_rad": float(tw.max()),
           "twist_mean_rad": tw.mean(axis=0), "paper_twist_rad": PAPER_TWIST_RAD,
           "force_61_mean_N": float(F[:, 0].mean()),
           "paper_force_61_mean_N": PAPER_MEAN_FORCE_61_N}
    out.update(lsc_summary(rec, st.speed_rpm, p.geometry.pinion_teeth))
    return out


def plot_rated(st: SteadyState, s: dict, d, stem: str = "rated", label: str = "") -> dict:
    plt = pyplot()
    rec = st.record
    n4 = 4 * st.samples_per_cycle
    t_ms = (rec.t_s[:n4] - rec.t_s[0]) * 1e3
    tag = f" ({label})" if label else ""
    # Fig. 10: DTE per mesh with the paper's ranges
    fig, axes = plt.subplots(5, 2, figsize=(11, 11), sharex=True)
    order = [0, 5, 1, 6, 2, 7, 3, 8, 4, 9]          # the paper's panel order a..j
    for ax, i in zip(axes.ravel(), order):
        m = MESH_IDS[i]
        ax.plot(t_ms, rec.dte_m[:n4, i] * 1e6, "k-", lw=1)
        lo, hi = PAPER_DTE_RANGE_M[m]
        ax.axhspan(lo * 1e6, hi * 1e6, color="red", alpha=0.12, label="paper's range")
        ax.set_title(f"δ{m} {MESH_NAMES[i]}", fontsize=9)
        ax.set_ylabel("DTE (µm)")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("time in the steady window (ms)")
    fig.suptitle(f"Fig. 10: DTE over four mesh periods{tag}; {st.describe()}")
    fig.tight_layout()
    fig.savefig(d / f"{stem}_dte.png", dpi=100)
    plt.close(fig)
    # Fig. 11 + Fig. 14: twist and LSCs
    fig, axes = plt.subplots(3, 1, figsize=(10, 8.5), sharex=True)
    for k in range(2):
        axes[0].plot(t_ms, rec.shaft_twist_rad[:n4, k] * 1e3, lw=1.2,
                     label=("left", "right")[k] + " input shaft")
    axes[0].axhspan(PAPER_TWIST_RAD[0] * 1e3, PAPER_TWIST_RAD[1] * 1e3, color="red",
                    alpha=0.12, label="paper's range (Fig. 11)")
    axes[0].set_ylabel("shaft twist (mrad)")
    axes[0].legend(fontsize=7)
    for k in (0, 1):
        axes[1].plot(t_ms, rec.lsc[:n4, k], lw=1.2, label=LSC_NAMES[k])
    axes[1].axhspan(PAPER_FACE_LSC[0], PAPER_FACE_LSC[1], color="red", alpha=0.12,
                    label="paper's range 1.1-1.86")
    axes[1].axhline(PAPER_FACE_LSC[2], color="red", ls="--", lw=0.8, label="paper's mean 1.44")
    axes[1].set_ylabel("face-gear LSC (-)")
    axes[1].legend(fontsize=7)
    for k in (2, 3):
        axes[2].plot(t_ms, rec.lsc[:n4, k], lw=1.2, label=LSC_NAMES[k] + " (gaps: undefined)")
    axes[2].axhline(1.0, color="red", ls="--", lw=0.8, label="paper: about 1.0")
    axes[2].set_ylabel("LSC (-)")
    axes[2].legend(fontsize=7)
    axes[2].set_xlabel("time in the steady window (ms)")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(f"Figs. 11 and 14: shaft twist and load sharing{tag}")
    fig.tight_layout()
    fig.savefig(d / f"{stem}_twist_lsc.png", dpi=100)
    plt.close(fig)
    # Fig. 12: contact forces, four periods
    fig, axes = plt.subplots(2, 1, figsize=(10, 7), sharex=True)
    for ax, sl, face in ((axes[0], range(5), "upper"), (axes[1], range(5, 10), "lower")):
        for i in sl:
            m = MESH_IDS[i]
            ax.plot(t_ms, rec.contact_force_N[:n4, i] / 1e3, lw=1.1, color=f"C{i % 5}",
                    label=f"F{m} {MESH_NAMES[i]}")
            sgn = 1.0 if rec.contact_force_N[:, i].mean() >= 0 else -1.0
            ax.axhline(sgn * PAPER_PEAK_FORCE_N[m] / 1e3, color=f"C{i % 5}", ls=":", lw=0.9)
        ax.axhline(0, color="k", lw=0.5)
        ax.set_ylabel("contact force (kN)")
        ax.set_title(f"{face} face gear; dotted: the paper's stated peak |F| (on the "
                     "side of the mean)", fontsize=9)
        ax.legend(fontsize=7, ncol=3)
        ax.grid(alpha=0.3)
    axes[1].set_xlabel("time in the steady window (ms)")
    fig.suptitle(f"Fig. 12: contact forces over four mesh periods{tag} "
                 "(negative: back flank, power face gear -> pinion)")
    fig.tight_layout()
    fig.savefig(d / f"{stem}_forces.png", dpi=100)
    plt.close(fig)
    return {"dte": d / f"{stem}_dte.png", "twist_lsc": d / f"{stem}_twist_lsc.png",
            "forces": d / f"{stem}_forces.png"}


def print_summary(s: dict) -> None:
    print(f"rated {s['speed_rpm']:.0f} rpm, {s['variant']} variant: {s['steady']}")
    rows = []
    for m, r in s["meshes"].items():
        lo, hi = r["paper_dte_range_m"]
        rows.append([m, r["name"], r["dte_min_m"] * 1e6, r["dte_max_m"] * 1e6,
                     f"{lo * 1e6:g}..{hi * 1e6:g}", r["peak_abs_force_N"] / 1e3,
                     r["paper_peak_force_N"] / 1e3, r["force_mean_N"] / 1e3,
                     100 * r["gap_fraction"], 100 * r["back_flank_fraction"],
                     "yes" if r["power_changes_sign"] else "no"])
    print_table(["mesh", "name", "DTE min um", "DTE max um", "paper um", "|F| peak kN",
                 "paper kN", "F mean kN", "gap %", "back %", "power flips"], rows)
    print(f"shaft twist {s['twist_min_rad']:.4g}..{s['twist_max_rad']:.4g} rad (paper "
          f"{PAPER_TWIST_RAD[0]:g}..{PAPER_TWIST_RAD[1]:g}); F61 mean "
          f"{s['force_61_mean_N'] / 1e3:.1f} kN (paper 31.3)")
    print(f"face-gear LSC (left) {s['face_gears_left_min']:.3f}..{s['face_gears_left_max']:.3f}"
          f" mean {s['face_gears_left_mean']:.3f} (paper 1.1..1.86, mean 1.44); input LSC "
          f"mean {s['input_gears_mean']:.4f} (paper 1.0099); idler LSC mean "
          f"{s['idlers_mean']:.3f} (paper 1.035), undefined "
          f"{100 * s['idlers_undefined_fraction']:.1f} % of the time")


def add_arguments(ap) -> None:
    ap.add_argument("--speed", type=float, default=None, help="speed, rpm (default: rated)")
    ap.add_argument("--max-cycles", type=int, default=6000, help="transient cap, mesh cycles")
    ap.add_argument("--tol", type=float, default=2e-3, help="periodicity tolerance")


def main(args, p: ModelParams) -> int:
    st = run_rated(p, max_cycles=args.max_cycles, tol=args.tol, speed_rpm=args.speed)
    s = summarize(st, p)
    d = out_dir(args.out, "rated")
    figs = plot_rated(st, s, d)
    write_json(d / "rated.json", s)
    print_summary(s)
    print(f"wrote {d / 'rated.json'} and {', '.join(str(v) for v in figs.values())}")
    return 0
