"""Backlash studies (the paper's Sect. 3.3 and 4.1, Figs. 19-21).

Five cases with 2b = 20 um on chosen pinions' pairs (the rest backlash-free), the
series 2b = 0..80 um on every pair, and the no-backlash check of Fig. 19 (no
disengagement anywhere: every LSC defined, never 2).
"""
from __future__ import annotations

import numpy as np

from cfgstts_ros.model import ModelParams

from .series import Case, series_main

# mesh indices (0..9) per pinion group
INPUT_MESHES = (0, 1, 5, 6)
IDLER_MESHES = (2, 3, 7, 8)
TAIL_MESHES = (4, 9)
# Fig. 20 / Fig. 21 peaks stated in the text (window A, window B); None: not stated.
FIVE_CASES = (
    ("(i) no backlash", (), (1.68, None)),
    ("(ii) input pairs 20 um", INPUT_MESHES, (1.86, None)),
    ("(iii) idler pairs 20 um", IDLER_MESHES, (1.68, None)),
    ("(iv) tail pairs 20 um", TAIL_MESHES, (1.68, None)),
    ("(v) all pairs 20 um", tuple(range(10)), (1.86, None)),
)
SERIES_2B_UM = (0.0, 20.0, 40.0, 60.0, 80.0)
SERIES_PAPER = {0.0: (1.65, 1.40), 20.0: (1.88, None), 40.0: (2.0, None),
                60.0: (2.0, None), 80.0: (2.0, 2.0)}


def five_cases(p: ModelParams, two_b_m: float = 20e-6) -> list:
    base = p.replace({"mesh": {"backlash_half_m": 0.0}})
    out = []
    for label, meshes, paper in FIVE_CASES:
        b = np.zeros(10)
        b[list(meshes)] = two_b_m / 2
        out.append(Case(label, base, {"backlash": b}, paper,
                        note=f"2b = {two_b_m * 1e6:g} um on meshes {list(meshes)}"))
    return out


def series_cases(p: ModelParams, two_b_um=SERIES_2B_UM) -> list:
    return [Case(f"2b = {v:g} um", p.replace({"mesh": {"backlash_half_m": v * 1e-6 / 2}}),
                 None, SERIES_PAPER.get(float(v)), value=v) for v in two_b_um]


def add_arguments(ap) -> None:
    ap.add_argument("--series", type=float, nargs="+", default=list(SERIES_2B_UM),
                    metavar="2B_UM", help="backlash values 2b for the series, um")


def main(args, p: ModelParams) -> int:
    five = series_main(args, "backlash cases", five_cases(p),
                       "Fig. 20: backlash on chosen pinions' pairs", "backlash_cases")
    series_main(args, "backlash series", series_cases(p, args.series),
                "Fig. 21: backlash 2b on every pair", "backlash_series")
    s0 = five.summaries[0]
    ok = not s0["any_disengagement"] and s0["lsc_equal_2_fraction"] == 0 \
        and s0["idlers_undefined_fraction"] == 0
    print(f"Fig. 19 check (no backlash): {'no disengagement, every LSC defined' if ok else 'DISENGAGEMENT FOUND'}")
    return 0
