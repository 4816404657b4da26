"""Mesh-phase study (the paper's Sect. 4.3, Fig. 24): odd vs even pinion tooth number.

With an odd Zp the two pairs of one pinion are half a mesh period apart; with an even
Zp they are in phase (MODEL.md section 3; the phases are derived, not set). The even
case uses Zp = 24 with the same face gear; its upper-face-gear load is set so the
torques balance for the new ratio ((T1 + T2 - T_tail) Zg / Zp), as Table 3's do for 23.
"""
from __future__ import annotations

from cfgstts_ros.model import ModelParams

from .series import Case, series_main

PAPER = {"odd": (1.90, 1.42), "even": (1.40, 2.0)}


def phase_cases(p: ModelParams, even_teeth: int | None = None) -> list:
    zp = p.geometry.pinion_teeth
    other = even_teeth or (zp + 1)
    out = []
    for z in (zp, other):
        t_in = p.rated.input_torque_Nm
        t_tail = p.rated.load_torque_Nm[1]
        upper = (t_in[0] + t_in[1] - t_tail) * p.geometry.face_gear_teeth / z
        q = p if z == zp else p.replace({"geometry": {"pinion_teeth": int(z)},
                                         "rated": {"load_torque_Nm": [upper, t_tail]}})
        kind = "odd" if z % 2 else "even"
        out.append(Case(f"Zp = {z} ({kind})", q, None, PAPER[kind], value=float(z),
                        note=f"upper load {q.rated.load_torque_Nm[0]:.0f} N m"))
    return out


def add_arguments(ap) -> None:
    ap.add_argument("--other-teeth", type=int, default=None,
                    help="tooth number of the second case (default: Zp + 1)")


def main(args, p: ModelParams) -> int:
    series_main(args, "phase", phase_cases(p, args.other_teeth),
                "Fig. 24: odd vs even pinion tooth number", "phase")
    return 0
