"""Load-sharing summaries shared by the rated and parameter studies (Figs. 14, 19-24).

The paper reads the face-gear LSC peaks of Figs. 20-24 in two windows of one mesh
period, 0.0275-0.0276 s and 0.0277-0.0278 s at 7600 rpm. Assuming its mesh phase
starts at zero at t = 0 (as ours does), those are fixed fractions of the mesh cycle,
so we read our steady response in the same phase windows.
"""
from __future__ import annotations

import numpy as np

from cfgstts_ros.model import LSC_NAMES, MESH_IDS

from .common import pyplot

PAPER_WINDOWS_S = ((0.0275, 0.0276), (0.0277, 0.0278))
FACE_LEFT = LSC_NAMES.index("face_gears_left")


def window_fractions(speed_rpm: float, zp: int, windows_s=PAPER_WINDOWS_S):
    """Mesh-phase fractions [0, 1) of the paper's time windows (may wrap past 1)."""
    fm = speed_rpm / 60.0 * zp
    out = []
    for a, b in windows_s:
        fa = (a * fm) % 1.0
        out.append((fa, fa + (b - a) * fm))
    return out


def _in_window(frac, win):
    a, b = win
    return ((frac >= a) & (frac <= b)) | ((frac + 1.0 >= a) & (frac + 1.0 <= b))


def window_peaks(rec, speed_rpm: float, zp: int, windows_s=PAPER_WINDOWS_S,
                 shift_s: float = 0.0) -> list:
    """Max face-gear LSC (left input) of a steady record in each time window (s, the
    paper's by default, optionally shifted by shift_s), read as mesh-phase windows."""
    frac = rec.mesh_phase_rad / (2 * np.pi)
    fl = rec.lsc[:, FACE_LEFT]
    out = []
    for w in window_fractions(speed_rpm, zp, [(a + shift_s, b + shift_s)
                                              for a, b in windows_s]):
        sel = _in_window(frac, w) & np.isfinite(fl)
        out.append(float(np.max(fl[sel])) if sel.any() else float("nan"))
    return out


def lsc_summary(rec, speed_rpm: float, zp: int) -> dict:
    """Face-gear (left input) LSC statistics of a steady record; its peaks in the paper's
    two windows (the max over every recorded cycle); input and idler LSC; gaps."""
    lsc = rec.lsc
    fl = lsc[:, FACE_LEFT]
    wins = window_fractions(speed_rpm, zp)
    peaks = window_peaks(rec, speed_rpm, zp)
    cs = rec.contact_state
    out = {"face_left_window_a_max": peaks[0], "face_left_window_b_max": peaks[1],
           "window_fractions": wins}
    for k, name in enumerate(LSC_NAMES):
        col = lsc[:, k]
        ok = np.isfinite(col)
        out[f"{name}_min"] = float(np.min(col[ok])) if ok.any() else float("nan")
        out[f"{name}_max"] = float(np.max(col[ok])) if ok.any() else float("nan")
        out[f"{name}_mean"] = float(np.mean(col[ok])) if ok.any() else float("nan")
        out[f"{name}_undefined_fraction"] = float(1 - ok.mean())
    out["gap_fraction_per_mesh"] = {int(m): float(np.mean(cs[:, i] == 0))
                                    for i, m in enumerate(MESH_IDS)}
    out["any_disengagement"] = bool(np.any(cs == 0))
    out["lsc_equal_2_fraction"] = float(np.mean(np.isclose(fl[np.isfinite(fl)], 2.0)))
    return out


def plot_period_lsc(cases, path, speed_rpm: float, zp, title: str,
                    paper_peaks=None) -> None:
    """Face-gear LSC (left input) over one response period for several cases.

    cases: [(label, SteadyState)]; zp: the pinion tooth number (one int for all, or a
    list: then one panel per case, as their mesh periods differ). The paper's windows
    are shaded; paper_peaks {label: (a, b)} are marked with stars."""
    plt = pyplot()
    zps = list(zp) if isinstance(zp, (list, tuple)) else None
    panels = [[c] for c in cases] if zps else [cases]
    fig, axes = plt.subplots(len(panels), 1, figsize=(10, 4.2 * len(panels) + 0.6),
                             squeeze=False)
    k0 = 0
    for j, (ax, group) in enumerate(zip(axes[:, 0], panels)):
        draw_period_lsc(ax, group, speed_rpm, zps[j] if zps else zp, paper_peaks, k0)
        k0 += len(group)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def draw_period_lsc(ax, cases, speed_rpm: float, zp: int, paper_peaks=None,
                    color0: int = 0) -> None:
    tm_ms = 1e3 * 60.0 / (speed_rpm * zp)
    nmax = min(4, max(st.period_cycles or 1 for _, st in cases))
    for k, (label, st) in enumerate(cases, start=color0):
        rec = st.record
        ncyc = nmax
        # start the plotted period at a mesh-cycle boundary of the record
        frac = rec.mesh_phase_rad / (2 * np.pi)
        start = int(np.argmin(frac[:st.samples_per_cycle]))
        n = ncyc * st.samples_per_cycle
        seg = rec.lsc[start:start + n, FACE_LEFT]
        t = (np.arange(len(seg)) / st.samples_per_cycle + frac[start]) * tm_ms
        ax.plot(t, seg, lw=1.2, color=f"C{k}",
                label=f"{label} (period {st.period_cycles or 'not found'})")
        if paper_peaks and paper_peaks.get(label):
            for w, pk in zip(window_fractions(speed_rpm, zp), paper_peaks[label]):
                if pk is not None:
                    ax.plot((w[0] + w[1]) / 2 * tm_ms, pk, marker="*", ms=11, ls="",
                            color=f"C{k}", mec="k")
    for c in range(nmax):
        for w, name in zip(window_fractions(speed_rpm, zp), "AB"):
            ax.axvspan((c + w[0]) * tm_ms, (c + w[1]) * tm_ms, color="0.85", zorder=0)
            if c == 0:
                ax.text((w[0] + w[1]) / 2 * tm_ms, 2.07, f"paper window {name}",
                        ha="center", fontsize=7)
    if paper_peaks:
        ax.plot([], [], "k*", ls="", label="paper's peaks (stars, windows A, B)")
    ax.set_xlabel(f"time within the response period (ms); mesh period {tm_ms:.3f} ms")
    ax.set_ylabel("face-gear LSC at the left input (-)")
    ax.set_ylim(0.95, 2.12)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
