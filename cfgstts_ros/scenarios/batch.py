"""Dataset generation: run scenario files offline, one MCAP per scenario, in parallel.

The worker functions live here, not in ``__main__``: spawned workers import them by
module name.

    python -m cfgstts_ros.scenarios run config/scenarios/*.yaml -o recordings/dataset/
    python -m cfgstts_ros.scenarios check config/scenarios/*.yaml

``run`` validates every file first (nothing runs if one is bad), then simulates them
in ``--jobs`` worker processes (default: the machine's cores), with a progress bar on
stderr (sim seconds done over the total), and prints one line per finished recording.
Exit status: 0 all written, 1 a run failed, 2 a bad scenario file or argument.
"""
from __future__ import annotations

import multiprocessing as mp
import os
import sys
import time

from cfgstts_ros.health.scenario import ScenarioError, load_scenario


def _worker_init(queue) -> None:
    global _QUEUE
    _QUEUE = queue


def _work(args):
    path, out_dir = args
    from cfgstts_ros.scenarios.record import record_scenario
    sc = load_scenario(path)
    last = [0.0]

    def progress(t_s: float) -> None:
        if t_s - last[0] >= 0.1 or t_s >= sc.duration_s - 1e-9:
            _QUEUE.put((sc.name, t_s))
            last[0] = t_s

    try:
        return True, record_scenario(sc, out_dir, progress)
    except Exception as exc:   # reported per scenario; the others go on
        return False, {"name": sc.name, "error": f"{type(exc).__name__}: {exc}"}


class ProgressBar:
    """A one-line bar on a stream: sim seconds done / total, scenarios finished."""

    def __init__(self, totals: dict[str, float], stream=sys.stderr, width: int = 30) -> None:
        self.totals, self.done = totals, {k: 0.0 for k in totals}
        self.finished = 0
        self.stream, self.width = stream, width
        self.t0 = time.monotonic()
        self.tty = getattr(stream, "isatty", lambda: False)()
        self._last_print = 0.0

    def update(self, name: str, t_s: float) -> None:
        self.done[name] = max(self.done[name], t_s)
        self.draw()

    def draw(self, force: bool = False) -> None:
        now = time.monotonic()
        if not force and not self.tty and now - self._last_print < 2.0:
            return
        self._last_print = now
        tot = sum(self.totals.values())
        frac = sum(self.done.values()) / tot if tot else 1.0
        n = int(round(frac * self.width))
        el = now - self.t0
        line = (f"[{'#' * n}{'.' * (self.width - n)}] {100 * frac:5.1f}%  "
                f"{sum(self.done.values()):.1f}/{tot:.1f} sim s  "
                f"{self.finished}/{len(self.totals)} scenarios  {el:.0f} s")
        self.stream.write(("\r" if self.tty else "") + line + ("" if self.tty else "\n"))
        self.stream.flush()


def run(files: list[str], out_dir: str, jobs: int) -> int:
    scenarios = {}
    for f in files:
        try:
            sc = load_scenario(f)
        except ScenarioError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        if sc.name in scenarios:
            print(f"error: scenario name {sc.name!r} is used by {scenarios[sc.name][0]} and "
                  f"{f}: the recordings would overwrite each other", file=sys.stderr)
            return 2
        scenarios[sc.name] = (f, sc.duration_s)
    os.makedirs(out_dir, exist_ok=True)
    bar = ProgressBar({n: d for n, (_, d) in scenarios.items()})
    ctx = mp.get_context("spawn")      # no fork of a process with numba/threads in it
    queue = ctx.Queue()
    failed = 0
    with ctx.Pool(min(jobs, len(files)), initializer=_worker_init, initargs=(queue,)) as pool:
        results = pool.imap_unordered(_work, [(f, out_dir) for f, _ in scenarios.values()])
        pending = len(scenarios)
        it = iter(results)
        while pending:
            while not queue.empty():
                bar.update(*queue.get())
            try:
                ok, stats = it.next(timeout=0.2)
            except mp.TimeoutError:
                continue
            pending -= 1
            bar.finished += 1
            while not queue.empty():
                bar.update(*queue.get())
            if ok:
                bar.done[stats["name"]] = bar.totals[stats["name"]]
            bar.draw(force=True)
            if bar.tty:
                sys.stderr.write("\n")
            if ok:
                rtf = stats["sim_time_s"] / stats["wall_s"] if stats["wall_s"] > 0 else float("inf")
                print(f"wrote {stats['path']}: {stats['sim_time_s']:.3f} s sim in "
                      f"{stats['wall_s']:.1f} s wall ({rtf:.2f}x real time), "
                      f"{stats.get('messages', '?')} messages, {stats.get('bytes', '?')} bytes, "
                      f"{stats['status']}", flush=True)
            else:
                failed += 1
                print(f"FAILED {stats['name']}: {stats['error']}", flush=True)
    return 1 if failed else 0


