"""The Markdown of docs/REPRODUCTION.md from the results of report.run_all.

Every number comes from the run; the prose states the reasons that do not depend on
the numbers (missing data, modelling choices) and reads the comparisons off them.
"""
from __future__ import annotations

import datetime as _dt

import numpy as np

from cfgstts_ros.model import MESH_IDS, PAPER_TABLE4_HZ

from .calibrate import get_value
from .loadshare import window_peaks
from .modal import PAPER_TABLE4_RPM
from .rated import (PAPER_DTE_RANGE_M, PAPER_FACE_LSC, PAPER_IDLER_LSC_MEAN,
                    PAPER_INPUT_LSC_MEAN, PAPER_MEAN_FORCE_61_N, PAPER_PEAK_FORCE_N,
                    PAPER_TWIST_RAD)
from .sweep import SweepSettings

# Fig. 15: the paper's attribution of each peak to a Table 4 order.
PAPER_PEAK_ORDER = {993.0: 1, 1986.0: 5, 4021.0: 9, 7097.0: 10, 14244.0: 14}


def _n(v, fmt="{:.4g}"):
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return "–"
    return fmt.format(v)


def _pct(ours, paper):
    if ours is None or paper is None or paper == 0 or not np.isfinite(ours):
        return "–"
    return f"{100 * (ours - paper) / abs(paper):+.1f} %"


def paper_window_cycles(p) -> float:
    """Mesh cycles from the paper's t = 0 to its first LSC window (0.0275 s) at rated."""
    return 0.0275 * p.rated.speed_rpm / 60.0 * p.geometry.pinion_teeth


def modal_damping_ratio(p, mode) -> float:
    """zeta = phi^T C phi / (2 omega) of a mass-normalised mode, C = c G^T G."""
    from cfgstts_ros.model.topology import assemble
    a = assemble(p)
    g = a.G @ mode.shape
    return float(a.c * g @ g / (2 * 2 * np.pi * mode.frequency_hz))


def _disc_ratio(p) -> float:
    """Pinion polar inertia over a solid disc's, 0.5 m r_p^2 (plausibility of a fit)."""
    return p.inertia.pinion_polar_kg_m2 / (0.5 * p.inertia.pinion_mass_kg
                                           * p.geometry.pinion_arm_m ** 2)


def table(header, rows) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(out) + "\n"


def _fig(rel, name, alt):
    return f"![{alt}]({rel}/{name})\n"


def _modal_section(R, rel, gaps):
    mp, mo = R["modal"], R["modal_opposed"]
    by_order = {v: {r["paper_order"]: r for r in m["modes"] if r["paper_order"]}
                for v, m in (("p", mp), ("o", mo))}
    rows = []
    for i, (f, n) in enumerate(zip(PAPER_TABLE4_HZ, PAPER_TABLE4_RPM), start=1):
        a, b = by_order["p"][i], by_order["o"][i]
        rows.append([i, f, n, _n(a["frequency_hz"], "{:.1f}"), _n(100 * a["rel_error"], "{:+.2f}"),
                     a["kind"], _n(b["frequency_hz"], "{:.1f}"), _n(100 * b["rel_error"], "{:+.2f}")])
    worst = max(by_order["p"].values(), key=lambda r: abs(r["rel_error"]))
    gaps.append(("Table 4, worst order (paper variant)", f"{worst['paper_hz']:.1f} Hz",
                 f"{worst['frequency_hz']:.1f} Hz", abs(worst["rel_error"]),
                 "Table 2 is missing: 8 unknowns fitted to 18 frequencies; no exact fit exists"))
    un = [f"{mp['modes'][j - 1]['frequency_hz']:.1f} Hz ({mp['modes'][j - 1]['kind']})"
          for j in mp["unmatched"]]
    fp, fo, rc = R["fit_paper"], R["fit_opposed"], R["recovery"]
    s = ["## 1. Natural frequencies and critical speeds (Table 4, Fig. 9)\n",
         "The paper's Table 2 (inertias, bearing and shaft stiffnesses) is not in its text. "
         "The shipped parameters are an estimate fitted to Table 4 itself, so this table "
         "checks the fit, not a prediction. The `opposed` column uses the opposed-sign "
         "variant refitted to Table 4 from a cold start in this run.\n",
         table(["order", "paper Hz", "paper rpm", "ours Hz (paper)", "err %", "class",
                "ours Hz (opposed, refit)", "err %"], rows),
         f"RMS error: **{100 * mp['rms_rel_error']:.2f} %** (paper variant, shipped estimate), "
         f"worst {100 * mp['max_abs_rel_error']:.2f} %; opposed variant refitted: "
         f"**{100 * mo['rms_rel_error']:.2f} %** (with the paper variant's parameters it is "
         f"{100 * R['modal_opposed_unfitted']['rms_rel_error']:.0f} %). Model roots with no "
         f"Table 4 partner (paper variant): {', '.join(un) or 'none'}. The paper lists 18 "
         "distinct roots; the model has more, and the fit leaves two of them out: either "
         "the paper's Table 2 places them elsewhere or its table omitted them.\n",
         "**Calibration from a cold start** (random log-uniform starts inside the bounds "
         f"below, never the shipped values): Table 4, paper variant: **{100 * fp.rms_rel_error:.2f} % "
         f"RMS** (worst {100 * np.max(np.abs(fp.rel_error)):.2f} %, {fp.starts} local fits, "
         f"{fp.wall_s:.0f} s), the shipped estimate's quality; opposed variant: "
         f"{100 * fo.rms_rel_error:.2f} % RMS, with a pinion polar inertia "
         f"{_disc_ratio(fo.params):.2g} times a solid disc's (paper variant: "
         f"{_disc_ratio(fp.params):.2g}). Recovery of the model's own parameters from "
         f"its {rc['n_targets']} distinct roots: RMS {rc['rms']:.1e}, largest parameter "
         f"deviation {100 * rc['max_param_dev']:.2g} % over {len(rc['names'])} parameters. "
         "The Table 4 fit is not unique (different starts reach different parameter sets "
         "at similar RMS), so the estimate is one consistent gearbox, not the paper's.\n",
         "Fitted values (the report's fits hold k_t inside Fig. 11's twist range, "
         "3.5–3.7 mrad at 2136 N·m, and the gears' polar inertias within 0.2–5 times a "
         "solid disc of their mass at their moment arm; the other bounds are generic):\n",
         table(["parameter", "shipped estimate", "cold-start fit (paper)",
                "cold-start fit (opposed)", "bounds"],
               [[n, f"{get_value(R['params']['paper'], n):.4g}", f"{v:.4g}", f"{w:.4g}",
                 f"{R['fit_bounds'][n][0]:.3g} … {R['fit_bounds'][n][1]:.3g}"]
                for n, v, w in zip(fp.names, fp.values, fo.values)]),
         _fig(rel, "modal_table4.png", "Table 4 vs model"),
         _fig(rel, "modal_shapes.png", "mode shapes like Fig. 9"),
         "The pinion axial DOF z_j appears in no mesh row of Eqs. (8)/(9) as printed (nor in "
         "ours), so the 377 Hz single-pinion modes (x5) are pure bearing modes: the meshes "
         "neither excite nor damp them (relevant to Fig. 15's 993 rpm peak below).\n"]
    return "\n".join(s)


def _rated_section(R, rel, gaps):
    a, b, g = R["rated_paper"], R["rated_opposed"], R["rated_gapdamp"]
    rows = []
    for m in MESH_IDS:
        m = int(m)
        lo, hi = PAPER_DTE_RANGE_M[m]
        ra, rb = a["meshes"][m], b["meshes"][m]
        rows.append([m, ra["name"], f"{lo * 1e6:g} … {hi * 1e6:g}",
                     f"{ra['dte_min_m'] * 1e6:.1f} … {ra['dte_max_m'] * 1e6:.1f}",
                     f"{rb['dte_min_m'] * 1e6:.1f} … {rb['dte_max_m'] * 1e6:.1f}",
                     f"{PAPER_PEAK_FORCE_N[m] / 1e3:g}", f"{ra['peak_abs_force_N'] / 1e3:.1f}",
                     _pct(ra["peak_abs_force_N"], PAPER_PEAK_FORCE_N[m]),
                     f"{rb['peak_abs_force_N'] / 1e3:.1f}",
                     f"{100 * ra['gap_fraction']:.0f} / {100 * ra['back_flank_fraction']:.0f}"])
    for m in (61, 71, 63, 73, 65, 75):
        lo, hi = PAPER_DTE_RANGE_M[m]
        r = a["meshes"][m]
        dev = max(abs(r["dte_min_m"] - lo), abs(r["dte_max_m"] - hi)) / (hi - lo)
        gaps.append((f"Fig. 10 DTE range δ{m} (end-point error / paper span)",
                     f"{lo * 1e6:g} … {hi * 1e6:g} µm",
                     f"{r['dte_min_m'] * 1e6:.0f} … {r['dte_max_m'] * 1e6:.0f} µm", dev,
                     {63: "idler rattles across the backlash (Fig. 8 harmonics, Table 2)",
                      73: "idler rattle; ours signed (back flank), the text's positive"}.get(
                         m, "Fig. 8 harmonics and Table 2 missing")))
    for m in (61, 71, 63, 65, 75):
        gaps.append((f"Fig. 12 peak force F{m}", f"{PAPER_PEAK_FORCE_N[m] / 1e3:g} kN",
                     f"{a['meshes'][m]['peak_abs_force_N'] / 1e3:.1f} kN",
                     abs(a["meshes"][m]["peak_abs_force_N"] / PAPER_PEAK_FORCE_N[m] - 1),
                     "Fig. 8 harmonics and Table 2 missing; idlers rattle across the backlash"
                     if m in (63, 73) else "Fig. 8 harmonics and Table 2 missing"))
    flips = lambda s: [m for m, r in s["meshes"].items() if r["power_changes_sign"]]
    gaps.append(("Fig. 14 face-gear LSC max", f"{PAPER_FACE_LSC[1]}",
                 f"{a['face_gears_left_max']:.3f}", abs(a["face_gears_left_max"] / PAPER_FACE_LSC[1] - 1),
                 "a mesh of the pair fully unloads in ours (LSC = 2)"))
    gaps.append(("Fig. 14 face-gear LSC mean", f"{PAPER_FACE_LSC[2]}",
                 f"{a['face_gears_left_mean']:.3f}", abs(a["face_gears_left_mean"] / PAPER_FACE_LSC[2] - 1),
                 "as above"))
    gaps.append(("mean F61 (LPM)", "31.3 kN", f"{a['force_61_mean_N'] / 1e3:.1f} kN",
                 abs(a["force_61_mean_N"] / PAPER_MEAN_FORCE_61_N - 1),
                 "statics of the estimated supports split the input torque between 61 and 71"))
    lsc_rows = []
    for lab, s in (("paper variant", a), ("opposed (refit)", b), ("paper, damping in gap", g)):
        lsc_rows.append([lab, s["steady"], f"{s['twist_min_rad'] * 1e3:.3f} … {s['twist_max_rad'] * 1e3:.3f}",
                         f"{s['force_61_mean_N'] / 1e3:.1f}",
                         f"{s['face_gears_left_min']:.2f} … {s['face_gears_left_max']:.2f}",
                         f"{s['face_gears_left_mean']:.3f}", f"{s['input_gears_mean']:.4f}",
                         f"{s['idlers_mean']:.3f}", f"{100 * s['idlers_undefined_fraction']:.0f} %",
                         ", ".join(str(m) for m in flips(s)) or "none"])
    s = ["## 2. Rated condition (Figs. 10–14)\n",
         f"7600 rpm, Table 3 torques, from the static equilibrium to a periodic steady state "
         f"(paper variant: {a['steady']}; opposed: {b['steady']}). The paper's plots sit near "
         f"t = 0.0275 s, about {paper_window_cycles(R['params']['paper']):.0f} mesh cycles "
         "after its start, before the weakly damped modes of this model have settled; we "
         "compare steady states.\n",
         "**Figs. 10 and 12: DTE range and peak contact force per mesh** (gap / back-flank "
         "time in % for the paper variant; negative DTE and force: back flank, the face gear "
         "drives the pinion):\n",
         table(["mesh", "name", "paper DTE µm", "ours µm (paper)", "ours µm (opposed)",
                "paper peak kN", "ours kN", "diff", "ours kN (opposed)", "gap/back %"], rows),
         f"**Figs. 11, 13, 14** (paper: twist {PAPER_TWIST_RAD[0] * 1e3:g}–"
         f"{PAPER_TWIST_RAD[1] * 1e3:g} mrad, mean F61 31.3 kN, face-gear LSC "
         f"{PAPER_FACE_LSC[0]}–{PAPER_FACE_LSC[1]} mean {PAPER_FACE_LSC[2]} (ADAMS 1.398), "
         f"input LSC mean {PAPER_INPUT_LSC_MEAN}, idler LSC mean {PAPER_IDLER_LSC_MEAN}, "
         "power reverses only at mesh 65):\n",
         table(["run", "steady state", "twist mrad", "F61 mean kN", "face LSC", "mean",
                "input LSC mean", "idler LSC mean", "idler LSC undefined", "power reverses at"],
               lsc_rows),
         "Why they differ: the mean loads follow from statics (the twist is T/k_t and k_t "
         "was chosen from Fig. 11, so it agrees by construction; the 61/71 split depends on "
         "the estimated supports). The fluctuations depend on the mesh-stiffness harmonics "
         "of Fig. 8, which the text does not give (we assume a 10 % first harmonic), and on "
         "the estimated Table 2. " + _idler_sentence(R) + " Keeping mesh damping active "
         "in the gap (the paper's Eqs. 13–19) gives the last row. Signs: ours are signed "
         "(negative = back flank, the face gear driving the pinion). The text gives the "
         "tail–lower DTE as negative but all four idler ranges as positive, although by its "
         "own Fig. 13 the lower face gear drives the idlers as it drives the tail; our "
         "idler–lower meshes 73/74 are on the back flank like 75, so compare their "
         "magnitudes.\n",
         _fig(rel, "rated_paper_dte.png", "Fig. 10"),
         _fig(rel, "rated_paper_forces.png", "Fig. 12"),
         _fig(rel, "rated_paper_twist_lsc.png", "Figs. 11 and 14"),
         _fig(rel, "rated_opposed_forces.png", "Fig. 12, opposed variant"),
         _fig(rel, "rated_opposed_twist_lsc.png", "Figs. 11 and 14, opposed variant")]
    return "\n".join(s)


def _strong(near) -> str:
    hits = [f"{t:g}" for t, f, pr in near if pr is not None and pr >= 0.5]
    return (f"{len(hits)} ({', '.join(hits)} rpm)" if hits else "none")


def _check_sentence(R) -> str:
    tight, chk = R["sweep_check"]
    sp = R["sweep_paper"]
    d = np.abs(sp.rms_dte_m / chk.rms_dte_m - 1).max(axis=1)
    both = (sp.period_cycles > 0) & (chk.period_cycles > 0)
    k = int(np.argmax(d))
    return (f"Transient check: rerun with tolerance {tight.tol:g} and a {tight.max_cycles}-cycle "
            f"cap ({chk.wall_s:.1f} s, {chk.n_settled} periodic), the RMS per speed changes by "
            f"a median {100 * np.median(d):.2g} %, 95th percentile {100 * np.percentile(d, 95):.2g} %"
            + (f"; at speeds periodic in both runs at most {100 * d[both].max():.2g} %"
               if both.any() else "")
            + f". The largest change, {100 * d[k]:.0f} % at {sp.speeds_rpm[k]:.0f} rpm, is "
            + ("between two periodic responses (coexisting attractors)" if both[k]
               else "where the response is not periodic within the cap (chaotic or "
                    "slowly settling)") + ". " + _slow_sentence(R) + "\n")


def _slow_sentence(R) -> str:
    rpm, pts = R["slow"]
    p = R["params"]["paper"]
    z = [(m.frequency_hz, modal_damping_ratio(p, m)) for m in R["modal"]["modal"].modes]
    light = [(f, x) for f, x in z if 1e-9 < x < 2e-3]
    txt = ", ".join(f"{f:.0f} Hz ζ = {x:.1e}" for f, x in light)
    return (f"At {rpm:.0f} rpm the mesh-averaged DTE fluctuation after "
            + ", ".join(f"{n} cycles is {v * 1e6:.1f} µm" for n, v in pts)
            + ": the response there keeps changing over thousands of mesh cycles, so its "
            "RMS depends on the transient allowed. The meshes barely damp some modes of "
            f"this estimate ({txt}; bearings carry no damping in the paper's model), and "
            "the backlash nonlinearity can feed them slowly.")


def _idler_sentence(R) -> str:
    p = R["params"]["paper"]
    m = R["rated_paper"]["meshes"]
    te = p.mesh.te_harmonics_m[0][0] if p.mesh.te_harmonics_m else 0.0
    idl = [k for k in (63, 64, 73, 74) if m[k]["gap_fraction"] > 0]
    back = [k for k in (63, 64) if m[k]["back_flank_fraction"] > 0]
    if not idl:
        return "Our idlers never lose contact, unlike the paper's."
    txt = (f"With a {te * 1e6:g} µm TE harmonic against 2b = "
           f"{2e6 * p.mesh.backlash_half_m:g} µm of backlash our idler meshes "
           f"{', '.join(map(str, idl))} open for "
           f"{100 * max(m[k]['gap_fraction'] for k in idl):.0f} % of the time")
    if back:
        txt += (f" and the upper idler meshes {', '.join(map(str, back))} go on to the back "
                f"flank ({100 * max(m[k]['back_flank_fraction'] for k in back):.0f} %), "
                "where the paper's idlers only lose contact briefly: its excitation at the "
                "idlers must be smaller (harmonic content, phase) than ours")
    return txt + "."


def _sweep_section(R, rel, gaps):
    mp = {r["paper_order"]: r for r in R["modal"]["modes"] if r["paper_order"]}
    mo = {r["paper_order"]: r for r in R["modal_opposed"]["modes"] if r["paper_order"]}
    sp, so = R["sweep_paper"], R["sweep_opposed"]
    rows = []
    for (t, fa, pa), (_, fb, pb) in zip(R["sweep_paper_near"], R["sweep_opposed_near"]):
        o = PAPER_PEAK_ORDER[t]
        rows.append([f"{t:g}", f"n{o} = {PAPER_TABLE4_RPM[o - 1]:g}",
                     f"{mp[o]['critical_speed_rpm']:.0f}", _n(fa, "{:.0f}"), _pct(fa, t),
                     _n(None if pa is None else 100 * pa, "{:.1f} %"),
                     f"{mo[o]['critical_speed_rpm']:.0f}", _n(fb, "{:.0f}"), _pct(fb, t)])
        if fa is not None:
            gaps.append((f"Fig. 15 peak {t:g} rpm", f"{t:g} rpm", f"{fa:.0f} rpm",
                         abs(fa / t - 1), "see Sect. 3"))
    ss = SweepSettings()
    worst_o = max(PAPER_PEAK_ORDER.values(), key=lambda o: abs(mp[o]["rel_error"]))
    worst_txt = (f"of the peaks' orders, order {worst_o} is fitted worst, "
                 f"{100 * mp[worst_o]['rel_error']:+.1f} %")
    near9 = [fa for t, fa, _ in R["sweep_paper_near"] if PAPER_PEAK_ORDER[t] == 9][0]
    soft_txt = (f"{_n(near9, '{:.0f}')} rpm vs critical {mp[9]['critical_speed_rpm']:.0f} rpm")
    modal = R["modal"]["modal"]
    pp = R["params"]["paper"]
    idx = {r["paper_order"]: r["index"] - 1 for r in R["modal"]["modes"] if r["paper_order"]}
    z14 = modal_damping_ratio(pp, modal.modes[idx[14]])
    z9 = modal_damping_ratio(pp, modal.modes[idx[9]])
    lo = R["sweep_low"]
    lb = lo["base"].std_dte_m.mean(axis=1)
    lh = lo["h2"].std_dte_m.mean(axis=1)
    kb, kh = int(np.argmax(lb)), int(np.argmax(lh))
    s = ["## 3. Speed sweep (Fig. 15)\n",
         f"400 speeds 200–20 000 rpm in the paper; here {len(sp.speeds_rpm)} speeds, each run "
         f"from the static equilibrium until every mesh's DTE repeats after p mesh cycles "
         f"(p = 1..8) within {100 * ss.tol:g} % of its own peak-to-peak, or to a cap of "
         f"{ss.max_cycles} cycles, then {ss.record_cycles} recorded cycles at "
         f"{ss.samples_per_cycle} samples per mesh period. Wall time on this "
         f"machine: **{sp.wall_s:.1f} s** (paper variant), {so.wall_s:.1f} s (opposed), on "
         f"{sp.workers or 2} processes; {sp.n_settled} of {len(sp.speeds_rpm)} speeds "
         f"periodic (the rest chaotic, quasi-periodic or still settling at the cap; their RMS "
         f"is over the recorded window). The paper needed about 5 minutes per speed.\n",
         _check_sentence(R),
         "Peaks: the nearest local maximum of the mesh-averaged RMS curve to each of the "
         "paper's peaks, with its prominence (share of the median RMS):\n",
         table(["paper peak rpm", "paper's order", "our n (paper)", "our peak", "diff",
                "prominence", "our n (opposed)", "opposed peak", "diff"], rows),
         f"Prominent peaks of ours (paper variant, by prominence): "
         f"{', '.join(f'{x:.0f}' for x in sp.peaks_rpm)} rpm. The speed step is "
         f"{np.diff(sp.speeds_rpm).mean():.1f} rpm. Of the paper's five, "
         f"{_strong(R['sweep_paper_near'])} have a strong counterpart (prominence >= 50 %) "
         "in ours; a match with a prominence of a few % is a small bump near the paper's "
         "speed, weak evidence on its own.\n",
         "Why: a resonance peak sits at a critical speed of the model, so the peaks move "
         f"with the Table 4 fit ({worst_txt}); backlash softens the strong ones, moving them "
         f"below the critical speed (tested; order 9: peak {soft_txt}). The paper attributes "
         "993 rpm to its 1st order (377 Hz), but in "
         "the printed equations that mode has no mesh participation (Sect. 1), so no mesh "
         "excitation can drive it; 993 rpm is also half of 1986 rpm, i.e. twice the mesh "
         "frequency meets the 745–770 Hz group, a superharmonic resonance that needs "
         "second harmonics of stiffness or TE (Fig. 8). Check: adding a 5 % second "
         f"stiffness harmonic, the largest fluctuation between 800 and 1250 rpm moves from "
         f"{lo['base'].speeds_rpm[kb]:.0f} rpm ({lb[kb] * 1e6:.2f} µm) to "
         f"{lo['h2'].speeds_rpm[kh]:.0f} rpm ({lh[kh] * 1e6:.2f} µm). The meshes damp the "
         f"paper's 14 244 rpm group (order 14) with ζ = {z14:.3f} in ours, against "
         f"ζ = {z9:.4f} for order 9 (4021 rpm), which is why one is broad and the other "
         "sharp.\n",
         _fig(rel, "sweep_paper.png", "Fig. 15, paper variant"),
         _fig(rel, "sweep_opposed.png", "Fig. 15, opposed variant")]
    return "\n".join(s)


def _series_rows(R, name):
    rp, ro = R[f"{name}_paper"], R[f"{name}_opposed"]
    rows = []
    for c, s, so in zip(rp.cases, rp.summaries, ro.summaries):
        pa, pb = c.paper_peaks or (None, None)
        rows.append([c.label, _n(pa, "{:.2f}"), f"{s['face_left_window_a_max']:.2f}",
                     _n(pb, "{:.2f}"), f"{s['face_left_window_b_max']:.2f}",
                     f"{s['face_gears_left_max']:.2f}", f"{s['face_gears_left_mean']:.3f}",
                     "yes" if s["any_disengagement"] else "no", s["steady"],
                     f"{so['face_left_window_a_max']:.2f} / {so['face_left_window_b_max']:.2f}"])
    return rows


SERIES_HEADER = ["case", "paper A", "ours A", "paper B", "ours B", "ours max", "ours mean",
                 "gaps", "steady state (paper variant)", "opposed A / B"]


def _findings(R):
    f = []
    five = R["backlash_cases_paper"].summaries
    A = [s["face_left_window_a_max"] for s in five]
    mx = [s["face_gears_left_max"] for s in five]
    dev = {lab: abs(mx[k] - mx[0]) for k, lab in ((1, "input"), (2, "idler"), (3, "tail"))}
    f.append(f"Fig. 19 (no backlash, no disengagement): ours "
             f"{'holds' if not five[0]['any_disengagement'] and five[0]['idlers_undefined_fraction'] == 0 else 'fails'}"
             " (every LSC defined, no mesh in the gap).")
    f.append(f"Fig. 20, paper: (ii) ≈ (v) and (i) ≈ (iii) ≈ (iv), input-gear backlash matters "
             f"most. Ours, window-A peaks {', '.join(f'{x:.2f}' for x in A)}; the single group "
             f"whose backlash moves the LSC maximum most is the **{max(dev, key=dev.get)}** "
             f"group (changes: " + ", ".join(f"{k} {v:+.2f}" for k, v in dev.items()) + ").")
    ser = R["backlash_series_paper"]
    means = [s["face_gears_left_mean"] for s in ser.summaries]
    pa = [s["face_left_window_a_max"] for s in ser.summaries]
    mono = lambda v: "increasing" if np.all(np.diff(v) >= 0) else "not monotonic"
    f.append("Fig. 21, paper: the LSC grows with the backlash, peak A 1.65 → 1.88 → 2.0 (≥ 40 "
             f"µm). Ours over {', '.join(c.label for c in ser.cases)}: peak A "
             f"{' → '.join(f'{m:.2f}' for m in pa)} ({mono(pa)}), mean "
             f"{' → '.join(f'{m:.3f}' for m in means)} ({mono(means)}).")
    kt = R["shaft_stiffness_paper"]
    best = min(zip(kt.cases, kt.summaries), key=lambda cs: cs[1]["face_left_window_a_max"])
    peaks = ", ".join(f"{s['face_left_window_a_max']:.2f}" for s in kt.summaries)
    pk = [s["face_left_window_a_max"] for s in kt.summaries]
    f.append(f"Fig. 22, paper: an optimal k_t near 6e5 N·m/rad (smallest peak A: 1.98, 2.0, "
             f"1.85, 1.87, 1.87). Ours: peak A {peaks}, smallest at {best[0].label}; the "
             f"spread over four decades of k_t is {max(pk) - min(pk):.3f} (paper 0.15).")
    km = R["mesh_stiffness_paper"]
    flat = min(zip(km.cases, km.summaries),
               key=lambda cs: cs[1]["face_gears_left_max"] - cs[1]["face_gears_left_min"])
    f.append(f"Fig. 23, paper: the flattest LSC at 2e8 N/m. Ours: flattest at {flat[0].label}.")
    ph = R["phase_paper"].summaries
    odd_better = ph[0]["face_gears_left_max"] < ph[1]["face_gears_left_max"]
    f.append(f"Fig. 24, paper: the odd tooth number shares load better. Ours: LSC max odd "
             f"{ph[0]['face_gears_left_max']:.2f} vs even {ph[1]['face_gears_left_max']:.2f}, "
             f"mean {ph[0]['face_gears_left_mean']:.3f} vs {ph[1]['face_gears_left_mean']:.3f}: "
             + ("the same finding." if odd_better else "**the opposite** (with an even Zp "
                "both pairs of a pinion are excited in phase, so their loads rise and fall "
                "together instead of alternating)."))
    return f


def _phase_origin_sentence(R) -> str:
    """The paper does not state its mesh-phase origin: how well do its LSC peaks match
    ours with the windows as stated, and with one common time shift of both windows?"""
    pairs = []
    for name in ("backlash_cases", "backlash_series", "shaft_stiffness", "mesh_stiffness",
                 "phase"):
        res = R[f"{name}_paper"]
        for c, st in zip(res.cases, res.states):
            if c.paper_peaks:
                pairs.append((c, st, res.speed_rpm))
    tm = 60.0 / (R["params"]["paper"].rated.speed_rpm * R["params"]["paper"].geometry.pinion_teeth)

    def rms(shift):
        e = [ours - pk for c, st, sp in pairs
             for ours, pk in zip(window_peaks(st.record, sp, c.params.geometry.pinion_teeth,
                                              shift_s=shift), c.paper_peaks)
             if pk is not None and np.isfinite(ours)]
        return float(np.sqrt(np.mean(np.square(e)))) if e else float("nan"), len(e)

    shifts = np.linspace(0.0, tm, 60, endpoint=False)
    vals = [rms(x)[0] for x in shifts]
    k = int(np.nanargmin(vals))
    r0, n = rms(0.0)
    return (f"The paper does not state its time or phase origin. Over the {n} LSC peaks it "
            f"quotes (Figs. 20–24), ours differ by {r0:.2f} RMS with the windows as stated; "
            f"the best single time shift of both windows ({1e6 * shifts[k]:.0f} µs, "
            f"{shifts[k] / tm:.2f} of a mesh period) gives {vals[k]:.2f} RMS, the worst "
            f"{np.nanmax(vals):.2f}. A shift is not fitted anywhere else; it only bounds "
            "how much of the gap the unknown origin can explain.\n")


def _series_section(R, rel, gaps):
    s = ["## 4. Parameter studies (Figs. 19–24)\n",
         "Face-gear LSC at the left input over one response period. The paper quotes its "
         "peaks in two windows, 0.0275–0.0276 s (A) and 0.0277–0.0278 s (B); assuming its "
         "mesh phase starts at 0 at t = 0 as ours does, these are fixed fractions of the "
         "mesh cycle, and we take our maximum over those phase windows in every steady "
         "cycle. The paper's values come from a response about "
         f"{paper_window_cycles(R['params']['paper']):.0f} cycles after its start; a '–' "
         "means the text gives no value.\n"]
    for name, title, png in (("backlash_cases", "Fig. 20: five backlash cases", "backlash_cases.png"),
                             ("backlash_series", "Fig. 21: backlash series", "backlash_series.png"),
                             ("shaft_stiffness", "Fig. 22: input-shaft torsional stiffness", "shaft_stiffness.png"),
                             ("mesh_stiffness", "Fig. 23: mean mesh stiffness", "mesh_stiffness.png"),
                             ("phase", "Fig. 24: odd vs even pinion tooth number", "phase.png")):
        s.append(f"### {title}\n")
        s.append(table(SERIES_HEADER, _series_rows(R, name)))
        s.append(_fig(rel, png, title))
        for c, x in zip(R[f"{name}_paper"].cases, R[f"{name}_paper"].summaries):
            if c.paper_peaks and c.paper_peaks[0] is not None:
                gaps.append((f"{title.split(':')[0]} peak A, {c.label}", f"{c.paper_peaks[0]:.2f}",
                             f"{x['face_left_window_a_max']:.2f}",
                             abs(x["face_left_window_a_max"] / c.paper_peaks[0] - 1),
                             "unsettled paper response; Fig. 8 harmonics, Table 2"))
    s.append(_phase_origin_sentence(R))
    s.append("**The paper's findings, read off ours:**\n")
    s += [f"- {x}" for x in _findings(R)]
    s.append("\nWhy: the LSC peaks measure how close one of a pinion's two meshes comes to "
             "unloading; they depend on the excitation amplitudes and phases (Fig. 8, "
             "missing), the estimated Table 2 and on whether the response had settled. The "
             f"paper's cases were read ~{paper_window_cycles(R['params']['paper']):.0f} mesh "
             "cycles after start, ours at a steady state.\n")
    return "\n".join(s)


def render(R: dict, fig_rel: str = "figures") -> str:
    gaps: list = []
    parts = [_modal_section(R, fig_rel, gaps), _rated_section(R, fig_rel, gaps),
             _sweep_section(R, fig_rel, gaps), _series_section(R, fig_rel, gaps)]
    gaps.sort(key=lambda g: -g[3])
    head = ["# Reproduction of the paper: paper vs this model\n",
            f"Generated by `python -m cfgstts_ros.studies report` "
            f"({_dt.datetime.now(_dt.timezone.utc):%Y-%m-%d %H:%M} UTC, {R['wall_s']:.0f} s on "
            f"this machine{', QUICK mode' if R['quick'] else ''}); model configuration hash "
            f"`{R['config_hash']}`. Do not edit by hand: rerun the command.\n",
            "Each part has its own command (figures, CSV/JSON and a table; outputs in "
            "`studies_out/<name>/`): `python -m cfgstts_ros.studies modal | rated | sweep | "
            "backlash | shaft-stiffness | mesh-stiffness | phase | calibrate` (or `ros2 run "
            "cfgstts_ros study <name>`), with `--variant`, `--params`, `--workers`, `--out`; "
            "see `--help`.\n",
            "What cannot match by construction, and the choices made:\n",
            "- **Table 2 is missing** from the paper's text: inertias and bearing/shaft "
            "stiffnesses are estimated by fitting Table 4 (Sect. 1), so every dynamic number "
            "rests on one of many consistent estimates.\n"
            "- **Fig. 8's mesh-stiffness harmonics are not in the text**: we assume a first "
            "harmonic of 10 % of the mean. The fluctuating parts of Figs. 10–24 depend on it.\n"
            "- **Variants**: `paper` (the printed mesh signs, default) and `opposed` (a "
            "pinion between counter-rotating face gears: opposite contact normals). The "
            "opposed variant is refitted to Table 4 here and shown where it differs.\n"
            "- **Damping in the gap**: off by default (a gap transmits no force); the "
            "paper's Eqs. (13)–(19) keep it; its effect at the rated point is in Sect. 2.\n"
            "- **Steady state**: ours is a detected periodic steady state (period reported); "
            f"the paper's plotted windows are ~{paper_window_cycles(R['params']['paper']):.0f} "
            "mesh cycles after its start.\n",
            "## Largest gaps (paper variant)\n",
            table(["quantity", "paper", "ours", "rel. gap", "main reason"],
                  [[g[0], g[1], g[2], f"{100 * g[3]:.0f} %", g[4]] for g in gaps[:12]]),
            "What would close them: the paper's Table 2 (removes the estimate and its "
            "non-uniqueness), Fig. 8's harmonic amplitudes and phases (the fluctuations, "
            "the idler rattle and the superharmonic 993 rpm peak), and the paper's initial "
            "conditions and time span (its Figs. 20–24 read an unsettled response).\n"]
    return "\n".join(head + parts)
