"""Modal study: the paper's Table 4 side by side with the model's distinct roots, and
mode-shape bar plots like Fig. 9 (one representative mode per class)."""
from __future__ import annotations

import json
import sys

import numpy as np

from cfgstts_ros.model import (PAPER_TABLE4_HZ, ModelParams, match_frequencies,
                               modal_analysis)

from .common import out_dir, print_table, pyplot, write_csv, write_json

PAPER_TABLE4_RPM = (983.4, 1944.1, 1950.0, 1959.8, 1974.0, 2009.3, 2320.4, 2719.5, 4069.0,
                    6990.0, 8070.7, 8149.2, 14204.6, 14282.6, 14370.7, 14564.3, 14877.2,
                    33050.3)


def modal_table(p: ModelParams, table_hz=PAPER_TABLE4_HZ) -> dict:
    """Distinct modes, each with its matched table entry where there is one.

    Returns {"modes": [dict per distinct mode, ascending], "rms_rel_error",
    "max_abs_rel_error", "unmatched": [model mode indices], "modal": ModalResult}."""
    m = modal_analysis(p)
    mr = match_frequencies(m.distinct_hz, table_hz)
    partner = {j: i for i, j in mr.pairs}
    modes = []
    for j, md in enumerate(m.modes):
        i = partner.get(j)
        modes.append({
            "index": j + 1, "frequency_hz": md.frequency_hz,
            "critical_speed_rpm": md.critical_speed_rpm, "kind": md.kind,
            "multiplicity": md.multiplicity,
            "translation_energy": md.translation_energy,
            "paper_order": None if i is None else i + 1,
            "paper_hz": None if i is None else float(table_hz[i]),
            "rel_error": None if i is None else float(mr.rel_error[i]),
        })
    return {"modes": modes, "rms_rel_error": mr.rms_rel_error,
            "max_abs_rel_error": float(np.max(np.abs(mr.rel_error))),
            "unmatched": [j + 1 for j in mr.unmatched_model], "modal": m}


def representative_modes(modal) -> dict:
    """kind -> index (into modal.modes) of its mode with the largest share of that kind."""
    best = {}
    for j, md in enumerate(modal.modes):
        score = md.translation_energy if md.kind == "translation" else (
            1 - md.translation_energy if md.kind == "torsion"
            else -abs(md.translation_energy - 0.5))
        if md.kind not in best or score > best[md.kind][0]:
            best[md.kind] = (score, j)
    return {k: v[1] for k, v in best.items()}


def plot_shapes(modal, path, table=None) -> None:
    """Fig. 9-style bars: each DOF's amplitude over the largest, for one mode per class."""
    plt = pyplot()
    reps = representative_modes(modal)
    kinds = [k for k in ("translation", "torsion", "coupled") if k in reps]
    fig, axes = plt.subplots(len(kinds), 1, figsize=(11, 2.8 * len(kinds)), sharex=True)
    axes = np.atleast_1d(axes)
    x = np.arange(1, 45)
    for ax, k in zip(axes, kinds):
        md = modal.modes[reps[k]]
        s = md.shape / np.abs(md.shape).max()
        ax.bar(x, s, color={"translation": "C0", "torsion": "C3", "coupled": "C2"}[k])
        title = f"{k}: {md.frequency_hz:.1f} Hz (x{md.multiplicity})"
        if table is not None:
            row = table["modes"][reps[k]]
            if row["paper_order"]:
                title += f", paper order {row['paper_order']} ({row['paper_hz']:.1f} Hz)"
        ax.set_title(title, fontsize=9)
        ax.set_ylabel("relative amplitude (-)")
        ax.set_ylim(-1.1, 1.1)
        ax.grid(alpha=0.3)
    axes[-1].set_xticks(x[::2])
    axes[-1].set_xlabel("DOF number, Eq. (4) order (1 = x1 ... 42 = θz7, 43, 44 = θ1p, θ2p)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_table(table, path, title="") -> None:
    """Model vs paper natural frequency, with the relative error per matched order."""
    plt = pyplot()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2))
    rows = [r for r in table["modes"] if r["paper_order"]]
    po = [r["paper_order"] for r in rows]
    a1.semilogy(po, [r["paper_hz"] for r in rows], "rs", mfc="none", label="paper Table 4")
    a1.semilogy(po, [r["frequency_hz"] for r in rows], "k.", label="model (matched)")
    a1.set_xlabel("Table 4 order (-)")
    a1.set_ylabel("natural frequency (Hz)")
    a1.legend()
    a1.grid(alpha=0.3)
    a2.bar(po, [100 * r["rel_error"] for r in rows], color="C0")
    a2.axhline(0, color="k", lw=0.6)
    a2.set_xlabel("Table 4 order (-)")
    a2.set_ylabel("model - paper (% of paper)")
    for ax in (a1, a2):
        ax.set_xticks(range(1, len(PAPER_TABLE4_HZ) + 1))
    a2.grid(alpha=0.3)
    fig.suptitle(title or f"Table 4: RMS {100 * table['rms_rel_error']:.2f} %")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def json_modes(table) -> list:
    keys = ("frequency_hz", "critical_speed_rpm", "kind", "multiplicity", "paper_order",
            "paper_hz", "rel_error")
    return [{k: r[k] for k in keys} for r in table["modes"]]


def save_modal(table, d, stem="modal", title="") -> dict:
    rows = [[r["index"], r["frequency_hz"], r["critical_speed_rpm"], r["kind"],
             r["multiplicity"], r["paper_order"] or "", r["paper_hz"] or "",
             "" if r["rel_error"] is None else 100 * r["rel_error"]]
            for r in table["modes"]]
    csv_path = write_csv(d / f"{stem}.csv", ["mode", "frequency_hz", "critical_speed_rpm",
                                             "kind", "multiplicity", "paper_order",
                                             "paper_hz", "error_percent"], rows)
    write_json(d / f"{stem}.json", json_modes(table))
    plot_table(table, d / f"{stem}_table4.png", title)
    plot_shapes(table["modal"], d / f"{stem}_shapes.png", table)
    return {"csv": csv_path, "table_png": d / f"{stem}_table4.png",
            "shapes_png": d / f"{stem}_shapes.png"}


def add_arguments(ap) -> None:
    ap.add_argument("--json", action="store_true",
                    help="print the modes as a JSON list on stdout and nothing else")


def main(args, p: ModelParams) -> int:
    table = modal_table(p)
    if args.json:
        json.dump(json_modes(table), sys.stdout, indent=1)
        sys.stdout.write("\n")
        return 0
    d = out_dir(args.out, "modal")
    out = save_modal(table, d)
    rows = []
    for r in table["modes"]:
        po = r["paper_order"]
        rows.append([po, r["paper_hz"], PAPER_TABLE4_RPM[po - 1] if po else None,
                     r["frequency_hz"], r["critical_speed_rpm"],
                     None if r["rel_error"] is None else 100 * r["rel_error"], r["kind"],
                     r["multiplicity"]])
    print_table(["order", "paper Hz", "paper rpm", "model Hz", "model rpm", "err %",
                 "kind", "mult"], rows)
    print(f"RMS error {100 * table['rms_rel_error']:.2f} % over {len(PAPER_TABLE4_HZ)} "
          f"orders, worst {100 * table['max_abs_rel_error']:.2f} %; model modes with no "
          f"Table 4 partner: {table['unmatched']} ({p.geometry.variant} variant)")
    print(f"wrote {out['csv']}, {out['table_png']}, {out['shapes_png']}")
    return 0
