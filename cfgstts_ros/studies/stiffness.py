"""Stiffness series (the paper's Sect. 4.2-4.3): input-shaft torsional stiffness
k_t 6e3..6e7 N m/rad (Fig. 22) and mean mesh stiffness 9e7..8e8 N/m (Fig. 23).

The mesh damping is held at its configured value (the paper's 1200 N s/m) while the
mesh stiffness changes; the RK4 step follows each case's own stability limit.
"""
from __future__ import annotations

from cfgstts_ros.model import ModelParams

from .common import StudyError
from .series import Case, series_main

SHAFT_KT = (6e3, 6e4, 6e5, 6e6, 6e7)
SHAFT_PAPER = {6e3: (1.98, None), 6e4: (2.0, None), 6e5: (1.85, None), 6e6: (1.87, None),
               6e7: (1.87, None)}
MESH_K = (9e7, 2e8, 4.1178e8, 6e8, 8e8)
MESH_PAPER = {9e7: (1.70, 1.90), 8e8: (1.90, 1.42)}


def shaft_cases(p: ModelParams, values=SHAFT_KT) -> list:
    return [Case(f"k_t = {v:.3g} N m/rad",
                 p.replace({"shaft": {"torsional_stiffness_Nm_rad": float(v)}}), None,
                 SHAFT_PAPER.get(float(v)), value=float(v)) for v in values]


def mesh_cases(p: ModelParams, values=MESH_K) -> list:
    return [Case(f"k_m = {v:.4g} N/m", p.replace({"mesh": {"mean_stiffness_N_m": float(v)}}),
                 None, MESH_PAPER.get(float(v)), value=float(v)) for v in values]


def add_arguments(ap, name: str) -> None:
    default = SHAFT_KT if name == "shaft-stiffness" else MESH_K
    unit = "N m/rad" if name == "shaft-stiffness" else "N/m"
    ap.add_argument("--values", type=float, nargs="+", default=list(default),
                    help=f"values to run, {unit}")


def main(args, p: ModelParams, name: str) -> int:
    if any(v <= 0 for v in args.values):
        raise StudyError(f"--values: got {args.values}, allowed: > 0")
    if name == "shaft-stiffness":
        series_main(args, name, shaft_cases(p, args.values),
                    "Fig. 22: input-shaft torsional stiffness", "shaft_stiffness")
    else:
        series_main(args, name, mesh_cases(p, args.values),
                    "Fig. 23: mean mesh stiffness", "mesh_stiffness")
    return 0
