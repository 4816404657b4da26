"""Parameter series at the rated point (the paper's Sect. 4): run cases in parallel,
summarise their load sharing, plot one response period each, compare with the
paper's stated LSC peaks in its two windows."""
from __future__ import annotations

from dataclasses import dataclass, field


from cfgstts_ros.model import ModelParams

from .common import out_dir, parallel_map, print_table, run_steady, write_csv, write_json
from .loadshare import lsc_summary, plot_period_lsc


@dataclass
class Case:
    label: str
    params: ModelParams
    condition: dict | None = None
    paper_peaks: tuple | None = None     # (window A, window B) face-gear LSC peaks, or None
    note: str = ""
    value: float | None = None           # the swept value, for tables


@dataclass
class SeriesResult:
    name: str
    speed_rpm: float
    cases: list
    states: list
    summaries: list = field(default_factory=list)


SERIES_STEADY = dict(samples_per_cycle=40, min_cycles=200, max_cycles=4000,
                     block_cycles=100, record_cycles=8, tol=2e-3)


def _job(args):
    case, speed, kw = args
    st = run_steady(case.params, speed, condition=case.condition, **kw)
    return st


def run_cases(name: str, cases: list, *, speed_rpm: float | None = None,
              workers: int | None = None, progress: bool = True,
              steady: dict | None = None) -> SeriesResult:
    """Each case to its steady state at speed_rpm (default: the first case's rated)."""
    speed = cases[0].params.rated.speed_rpm if speed_rpm is None else speed_rpm
    kw = dict(SERIES_STEADY, **(steady or {}))
    states = parallel_map(_job, [(c, speed, kw) for c in cases], workers=workers,
                          desc=name, progress=progress)
    sums = [lsc_summary(st.record, speed, c.params.geometry.pinion_teeth) | {
        "steady": st.describe(), "period_cycles": st.period_cycles, "settled": st.settled}
        for c, st in zip(cases, states)]
    return SeriesResult(name, speed, cases, states, sums)


def table_rows(res: SeriesResult) -> list:
    rows = []
    for c, s in zip(res.cases, res.summaries):
        pa, pb = c.paper_peaks or (None, None)
        rows.append([c.label, s["face_left_window_a_max"], pa, s["face_left_window_b_max"], pb,
                     s["face_gears_left_max"], s["face_gears_left_mean"],
                     100 * s["lsc_equal_2_fraction"], 100 * s["idlers_undefined_fraction"],
                     "yes" if s["any_disengagement"] else "no", s["steady"]])
    return rows


HEADER = ["case", "LSC peak A", "paper A", "LSC peak B", "paper B", "LSC max", "LSC mean",
          "LSC=2 %", "idler undef %", "gaps", "steady state"]


def save_series(res: SeriesResult, d, stem: str, title: str) -> dict:
    rows = table_rows(res)
    csv_path = write_csv(d / f"{stem}.csv", HEADER, rows)
    write_json(d / f"{stem}.json", [{"label": c.label, "value": c.value, "note": c.note,
                                     "paper_peaks": c.paper_peaks, **s}
                                    for c, s in zip(res.cases, res.summaries)])
    zps = [c.params.geometry.pinion_teeth for c in res.cases]
    peaks = {c.label: c.paper_peaks for c in res.cases if c.paper_peaks}
    png = d / f"{stem}.png"
    plot_period_lsc(list(zip([c.label for c in res.cases], res.states)), png,
                    res.speed_rpm, zps[0] if len(set(zps)) == 1 else zps, title, peaks)
    return {"csv": csv_path, "png": png}


def series_main(args, name: str, cases: list, title: str, stem: str) -> SeriesResult:
    res = run_cases(name, cases, workers=args.workers, progress=not args.quiet)
    d = out_dir(args.out, stem)
    out = save_series(res, d, stem, title)
    print(f"{title} at {res.speed_rpm:.0f} rpm ({cases[0].params.geometry.variant} variant)")
    print_table(HEADER, table_rows(res))
    print(f"wrote {out['csv']} and {out['png']}")
    return res
