"""resimulate: rebuild the model from a recording, re-run its inputs, compare its outputs.

    ros2 run cfgstts_ros resimulate FILE.mcap [-o OUT.mcap] [--rtol R] [--model-config YAML]
    python -m cfgstts_ros.recording.resimulate FILE.mcap ...

    from cfgstts_ros.recording.resimulate import resimulate
    report = resimulate("run.mcap", output="again.mcap")
    assert report.ok, report.text()

The Simulator is built from the recorded model configuration and node parameters
(speed mode, set-point, torques, step, output rate). The recorded commands are
validated again with :mod:`cfgstts_ros.commands` and the recorded limits; the
accepted ones are applied, with the recorded ramp time, at the chunk boundary where
the node applied them; resets are redone where ``~/events`` says. The chunking is
read from the recorded chunks themselves (column 0 of each table is sim time), so
the node's sim-time accounting is followed, whatever its real-time factor was.

Every recorded output is compared value by value: the tables (contact_force, dte,
lsc, time column included), ~/mesh_state and ~/operating_point (JointState), and
/clock. /diagnostics depend on the wall clock and are not compared. A topic passes
when, for each column, ``max |recorded - resimulated| <= rtol * max |recorded|``
(NaN equal to NaN). The model is deterministic, so on the same platform the
difference is exactly zero. When something differs the report says whether the
model configuration, the package version or the command verdicts differ from the
recorded run, i.e. whether the model or its inputs changed.

Exit status: 0 reproduced, 1 a difference beyond rtol, 2 a bad or foreign file.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass, field
from typing import Dict, List, Optional

import numpy as np

from .cdr import (decode_clock, decode_float64_multi_array, decode_joint_state, encode_clock,
                  encode_float64_multi_array, encode_joint_state)
from .errors import MetadataError, RecordingError
from .reader import RecordingReader
from .recorded_run import CLOCK_TOPIC, TABLES, RecordedRun, load_run
from .writer import McapRecorder

TABLE_FIELDS = {"contact_force": "contact_force_N", "dte": "dte_m", "lsc": "lsc"}
OPERATING_POINT_NAMES = ("left_input", "right_input", "upper_face_gear", "tail")


@dataclass
class TopicDiff:
    """Comparison of one topic. Per column: largest |diff| and largest |recorded|."""

    topic: str
    columns: List[str] = field(default_factory=list)
    messages: int = 0
    values: int = 0
    max_diff: Optional[np.ndarray] = None
    scale: Optional[np.ndarray] = None
    first_bad: str = ""
    unmatched: int = 0       #: recorded messages with no re-simulated counterpart

    def add(self, recorded: np.ndarray, resim: np.ndarray, where: str, columns) -> None:
        recorded = np.asarray(recorded, np.float64).reshape(-1, len(columns))
        resim = np.asarray(resim, np.float64).reshape(recorded.shape)
        if self.max_diff is None:
            self.columns = list(columns)
            self.max_diff = np.zeros(len(columns))
            self.scale = np.zeros(len(columns))
        both_nan = np.isnan(recorded) & np.isnan(resim)
        diff = np.where(both_nan, 0.0, np.abs(recorded - resim))
        diff = np.where(np.isnan(diff), np.inf, diff)  # NaN on one side only
        if recorded.size:
            self.max_diff = np.maximum(self.max_diff, diff.max(axis=0))
            self.scale = np.maximum(self.scale, np.nanmax(np.where(
                np.isfinite(recorded), np.abs(recorded), 0.0), axis=0))
            if not self.first_bad and np.any(diff > 0):
                row, col = np.argwhere(diff > 0)[0]
                self.first_bad = f"{where}, row {row}, column {self.columns[col]}"
        self.messages += 1
        self.values += recorded.size

    def ratio(self) -> float:
        """Largest per-column max|diff| / max|recorded| (0 when equal)."""
        if self.max_diff is None:
            return 0.0
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.where(self.max_diff == 0, 0.0,
                         self.max_diff / np.where(self.scale > 0, self.scale, np.finfo(float).tiny))
        return float(np.max(r)) if r.size else 0.0

    def max_abs(self) -> float:
        return 0.0 if self.max_diff is None or not self.max_diff.size else float(self.max_diff.max())

    def ok(self, rtol: float) -> bool:
        return self.unmatched == 0 and self.ratio() <= rtol


@dataclass
class ResimulationReport:
    """Outcome of :func:`resimulate`; ``text()`` is what the CLI prints."""

    path: str
    rtol: float
    topics: Dict[str, TopicDiff]
    chunks: int
    sim_time_s: float
    accepted: Dict[str, int]
    rejected: Dict[str, int]
    recorded_verdicts: Optional[Dict[str, Dict[str, int]]]
    config_hash: str
    recorded_config_hash: str
    package_version: str
    recorded_package_version: str
    output: Optional[str] = None
    not_compared: List[str] = field(default_factory=list)
    #: inputs of the recorded run that re-simulation does not replay (scenario, faults)
    not_replayed: List[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return bool(self.topics) and all(d.ok(self.rtol) for d in self.topics.values())

    def causes(self) -> List[str]:
        """What differs from the recorded run besides the outputs (empty = nothing)."""
        out = []
        if self.not_replayed:
            out.append("the run had inputs re-simulation does not replay: "
                       + ", ".join(self.not_replayed) + " (faults and scenarios are applied "
                       "by the health bench, not re-applied here)")
        if self.config_hash != self.recorded_config_hash:
            out.append(f"model configuration differs (hash {self.config_hash}, recorded "
                       f"{self.recorded_config_hash})")
        if self.package_version != self.recorded_package_version:
            out.append(f"package version differs ({self.package_version}, recorded "
                       f"{self.recorded_package_version}): the model code may have changed")
        rv = self.recorded_verdicts
        if rv is not None and (rv.get("accepted") != self.accepted or
                               rv.get("rejected") != self.rejected):
            out.append(f"command verdicts differ: accepted {self.accepted} rejected "
                       f"{self.rejected}, the node had accepted {rv.get('accepted')} "
                       f"rejected {rv.get('rejected')}: the inputs or their validation changed")
        return out

    def text(self) -> str:
        lines = [f"re-simulated {self.path}: {self.chunks} chunks, {self.sim_time_s:.6f} s of "
                 f"sim time; commands accepted {self.accepted}, rejected {self.rejected}",
                 f"{'topic':<34}{'messages':>9}{'values':>11}{'max |diff|':>13}"
                 f"{'rel. to max':>13}  verdict"]
        for topic, d in sorted(self.topics.items()):
            verdict = "equal" if d.max_abs() == 0 and not d.unmatched else \
                ("within rtol" if d.ok(self.rtol) else "DIFFERS")
            extra = f" (first at {d.first_bad})" if d.first_bad and not d.ok(self.rtol) else ""
            if d.unmatched:
                extra += f" ({d.unmatched} recorded messages not reproduced)"
            lines.append(f"{topic:<34}{d.messages:>9}{d.values:>11}{d.max_abs():>13.3g}"
                         f"{d.ratio():>13.3g}  {verdict}{extra}")
        if self.not_compared:
            lines.append("not compared (wall-clock dependent or inputs): "
                         + ", ".join(self.not_compared))
        if self.output:
            lines.append(f"wrote {self.output}")
        if self.ok:
            lines.append(f"REPRODUCED: every output within rtol {self.rtol:g}")
        else:
            causes = self.causes() or ["same model configuration, package version and "
                                       "command verdicts: the model's numerics changed "
                                       "(code, dependencies or platform)"]
            lines.append("DIFFERENT: " + "; ".join(causes))
        return "\n".join(lines)


class _Engine:
    """The Simulator driven chunk by chunk along the recorded boundaries."""

    def __init__(self, run: RecordedRun, model_params) -> None:
        from cfgstts_ros.commands import CommandLimits
        from cfgstts_ros.model import Simulator
        p = run.params
        self.run = run
        self.sim = Simulator(model_params, speed_mode=p["speed_mode"],
                             speed_rpm=p["speed_rpm"],
                             input_torque_Nm=tuple(p["input_torque_Nm"]),
                             load_torque_Nm=tuple(p["load_torque_Nm"]),
                             dt_s=p["dt_s"] or None, output_rate_hz=p["output_rate_hz"])
        self.limits = CommandLimits.from_params(p)
        self.ramp_s = float(p["ramp_s"])
        self.offset = 0
        self.next_chunk = 0
        self.next_cmd = 0
        self.next_reset = 0
        self.res = None
        self.k_start = self.k_end = 0
        self.accepted = {"input_torque": 0, "load_torque": 0, "speed": 0}
        self.rejected = dict(self.accepted)

    @property
    def samples(self) -> int:
        return self.offset + self.sim.samples

    def advance_to(self, k: int) -> bool:
        """Simulate recorded chunks until one holds sample ``k``; False if none does."""
        while self.k_end < k:
            if self.next_chunk >= len(self.run.chunk_ends):
                return False
            self._step(self.run.chunk_ends[self.next_chunk])
            self.next_chunk += 1
        return self.k_start < k <= self.k_end

    def _step(self, k_end: int) -> None:
        from cfgstts_ros.commands import CommandError, validate_command
        run = self.run
        k0 = self.samples
        while self.next_reset < len(run.resets) and run.resets[self.next_reset] <= k0:
            self.offset += self.sim.samples
            self.sim.reset()
            self.next_reset += 1
        while self.next_cmd < len(run.commands) and run.commands[self.next_cmd].k <= k0:
            c = run.commands[self.next_cmd]
            self.next_cmd += 1
            try:
                value = validate_command(c.kind, c.data, self.limits, c.dims, c.data_offset)
            except CommandError:
                self.rejected[c.kind] += 1
                continue
            self.accepted[c.kind] += 1
            if c.kind == "speed":
                self.sim.set_command(speed_rpm=value, ramp_s=self.ramp_s)
            else:
                self.sim.set_command(**{c.kind + "_Nm": value, "ramp_s": self.ramp_s})
        self.k_start = k0
        res = None
        n = k_end - self.samples
        if self.sim.status.name == "RUNNING" and n > 0:
            res = self.sim.step(n / self.sim.output_rate_hz)
        self.res, self.k_end = res, self.samples
        if res is not None and len(res.t_s):
            gk = self.k_start + 1 + np.arange(len(res.t_s))
            self.t_s = res.t_s if self.offset == 0 else gk / run.rate_hz


def operating_point(res):
    """(position, velocity, effort) of ~/operating_point over OPERATING_POINT_NAMES.

    The node's ``cfgstts_ros.ros.conversions.operating_point_arrays`` calls this (the
    pure side owns the formula): mean input-shaft twist (NaN for the output members),
    mean speeds over the chunk (rad/s), applied torques at the last sample (N·m).
    """
    sp, gs, tw = res.shaft_speed_rad_s, res.gear_speed_rad_s, res.shaft_twist_rad
    pos = np.array([tw[:, 0].mean(), tw[:, 1].mean(), np.nan, np.nan])
    vel = np.array([sp[:, 0].mean(), sp[:, 1].mean(), gs[:, 5].mean(), gs[:, 4].mean()])
    eff = np.array([res.input_torque_Nm[-1, 0], res.input_torque_Nm[-1, 1],
                    res.load_torque_Nm[-1, 0], res.load_torque_Nm[-1, 1]])
    return pos, vel, eff


def _table_columns(dims) -> List[str]:
    return dims[1][0].split(",") if len(dims) == 2 else []


def resimulate(path: str, output: Optional[str] = None, *, rtol: float = 1e-9,
               model_config: Optional[str] = None) -> ResimulationReport:
    """Re-simulate recording ``path``; optionally write the re-simulated run to ``output``.

    model_config: a model YAML to use instead of the recorded configuration (to see how
    a changed model departs from a recorded run). Raises RecordingError subclasses for
    bad files and MetadataError for a recording without the gearbox metadata.
    """
    import cfgstts_ros
    from cfgstts_ros.model import ModelError, load_params, params_from_dict
    if not rtol >= 0:
        raise RecordingError(f"rtol must be >= 0, got {rtol!r}")
    with RecordingReader(path) as reader:
        run = load_run(reader)
        try:
            mp = load_params(model_config) if model_config else \
                params_from_dict(run.model_config, source=f"{path} (recorded)")
        except ModelError as exc:
            raise MetadataError(f"{path!r}: the model configuration cannot be loaded: {exc}") \
                from exc
        engine = _Engine(run, mp)
        diffs: Dict[str, TopicDiff] = {}
        tables = {run.topic(t): t for t in TABLES}
        mesh_topic, op_topic = run.topic("mesh_state"), run.topic("operating_point")
        compared = set(tables) | {mesh_topic, op_topic, CLOCK_TOPIC}
        inputs = {run.topic("cmd/" + k) for k in ("input_torque", "load_torque", "speed")} | \
            {run.topic("events")}
        not_compared = sorted(t for t in reader.channels if t not in compared)
        not_replayed = []
        if run.params.get("scenario"):
            not_replayed.append(f"scenario {run.params['scenario']!r}")
        fault_topic = run.topic("cmd/fault")
        if fault_topic in reader.channels:
            n_fault = sum(1 for _ in reader.iter_messages(topics=[fault_topic]))
            if n_fault:
                not_replayed.append(f"{n_fault} fault command(s) on {fault_topic}")
        rec = None
        if output:
            rec = McapRecorder(output, metadata={**reader.metadata, "cfgstts_ros_resimulation": {
                "source": str(path), "rtol": repr(rtol)}})
            channels = {t: rec.add_channel(t, c.msg_type, c.qos_yaml)
                        for t, c in reader.channels.items() if t in compared or t in inputs}
        try:
            for m in reader.iter_messages(topics=[t for t in reader.channels
                                                  if t in compared or t in inputs]):
                if m.topic in inputs:
                    if rec is not None:
                        rec.write(channels[m.topic], m.data, m.log_time_ns, m.publish_time_ns)
                    continue
                d = diffs.setdefault(m.topic, TopicDiff(m.topic))
                data = _compare(engine, run, m, d, tables, mesh_topic, op_topic)
                if rec is not None and data is not None:
                    rec.write(channels[m.topic], data, m.log_time_ns, m.publish_time_ns)
        finally:
            if rec is not None:
                stats = rec.close()
                if stats["error"]:
                    raise RecordingError(f"writing {output!r} failed: {stats['error']}")
        summary = run.summary or {}
        verdicts = None
        if "commands_accepted" in summary and "commands_rejected" in summary:
            verdicts = {"accepted": json.loads(summary["commands_accepted"]),
                        "rejected": json.loads(summary["commands_rejected"])}
        return ResimulationReport(
            path=str(path), rtol=rtol, topics=diffs, chunks=engine.next_chunk,
            sim_time_s=engine.k_end / run.rate_hz, accepted=engine.accepted,
            rejected=engine.rejected, recorded_verdicts=verdicts,
            config_hash=mp.config_hash(), recorded_config_hash=run.config_hash,
            package_version=cfgstts_ros.__version__,
            recorded_package_version=run.package_version, output=output,
            not_compared=not_compared, not_replayed=not_replayed)


def _compare(engine: _Engine, run: RecordedRun, m, d: TopicDiff, tables, mesh_topic,
             op_topic) -> Optional[bytes]:
    """Compare one recorded output message; return the re-simulated payload (or None)."""
    where = f"log time {(m.log_time_ns - run.epoch_ns) / 1e9:.6f} s"
    if m.topic in tables:
        arr = decode_float64_multi_array(m.data)
        table = arr.table()
        if table.shape[0] == 0:
            return None
        ks = np.rint(table[:, 0] * run.rate_hz).astype(np.int64)
        if not engine.advance_to(int(ks[-1])) or engine.res is None or \
                ks[0] <= engine.k_start or ks[-1] > engine.k_end:
            d.unmatched += 1
            return None
        rows = ks - engine.k_start - 1
        res = engine.res
        values = getattr(res, TABLE_FIELDS[tables[m.topic]])
        full = np.empty((engine.k_end - engine.k_start, table.shape[1]))
        full[:, 0] = engine.t_s
        full[:, 1:] = values
        d.add(table, full[rows], where, _table_columns(arr.dims) or
              [f"c{i}" for i in range(table.shape[1])])
        if len(rows) != len(full):
            d.unmatched += 1  # a chunk recorded with fewer rows than simulated
        return encode_float64_multi_array(arr.dims, full.reshape(-1))
    if m.topic == CLOCK_TOPIC:
        ns = decode_clock(m.data)
        k = int(run.ns_to_samples(ns))
        if not engine.advance_to(k) or k != engine.k_end:
            d.unmatched += 1
            return None
        mine = int(run.samples_to_ns(engine.k_end))
        d.add(np.array([ns / 1e9]), np.array([mine / 1e9]), where, ["clock_s"])
        return encode_clock(mine)
    js = decode_joint_state(m.data)
    k = int(run.ns_to_samples(js.stamp_ns))
    if not engine.advance_to(k) or engine.res is None:
        d.unmatched += 1
        return None
    res, row = engine.res, k - engine.k_start - 1
    if m.topic == mesh_topic:
        if k % run.monitor_dec:
            d.unmatched += 1
            return None
        pos, vel, eff = res.dte_m[row], res.dte_rate_m_s[row], res.contact_force_N[row]
    else:
        if k != engine.k_end:
            d.unmatched += 1
            return None
        pos, vel, eff = operating_point(res)
    names = list(js.name)
    cols = [f"{f}[{n}]" for f in ("position", "velocity", "effort") for n in names]
    recorded = np.r_[js.position, js.velocity, js.effort]
    mine = np.r_[pos, vel, eff]
    stamp = int(run.samples_to_ns(k))
    if recorded.shape != mine.shape:
        d.unmatched += 1
        return None
    d.add(np.r_[recorded, js.stamp_ns / 1e9], np.r_[mine, stamp / 1e9], where,
          cols + ["stamp_s"])
    return encode_joint_state(stamp, names, pos, vel, eff, js.frame_id)


def main(argv: Optional[List[str]] = None) -> int:
    p = argparse.ArgumentParser(prog="resimulate", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("file", help="recording (.mcap) written by the gearbox node")
    p.add_argument("-o", "--output", help="write the re-simulated run to this .mcap")
    p.add_argument("--rtol", type=float, default=1e-9,
                   help="allowed max|diff| / max|recorded| per column (default 1e-9)")
    p.add_argument("--model-config", help="model YAML to use instead of the recorded one")
    p.add_argument("--json", action="store_true", help="also print the report as JSON")
    ns = p.parse_args(argv)
    try:
        report = resimulate(ns.file, ns.output, rtol=ns.rtol, model_config=ns.model_config)
    except RecordingError as exc:
        print(f"resimulate: {exc}", file=sys.stderr)
        return 2
    print(report.text())
    if ns.json:
        print(json.dumps({"ok": report.ok, "causes": report.causes(), "topics": {
            t: {"max_abs_diff": d.max_abs(), "max_rel_diff": d.ratio(), "messages": d.messages,
                "unmatched": d.unmatched} for t, d in report.topics.items()}}))
    return 0 if report.ok else 1


if __name__ == "__main__":
    sys.exit(main())
