"""The ``gearbox`` node: the CFGSTTS model as a live virtual gearbox.

A loop thread steps the simulator in chunks (default 20 ms wall per chunk, sim advance
= chunk period x real-time factor, 0 = as fast as possible) and publishes every output
of docs INTERFACE.md per chunk, then /clock. Sim time never skips or repeats: the
model's output samples are exact multiples of the output period and the node only adds
a whole number of samples across resets. The executor thread only takes commands and
service calls; commands are queued and applied (validated, ramped) at the next chunk
start, which is also the sim time at which they are recorded.

Run: ``ros2 run cfgstts_ros gearbox --ros-args --params-file config/gearbox.yaml``.
"""
from __future__ import annotations

import collections
import dataclasses
import json
import os
import sys
import threading
import time

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rcl_interfaces.msg import SetParametersResult
from std_msgs.msg import Float64, Float64MultiArray
from std_srvs.srv import SetBool, Trigger

from cfgstts_ros import commands as cmds
from cfgstts_ros.ros import diagnostics as diag
from cfgstts_ros.ros import params as prm
from cfgstts_ros.ros.conversions import column_label, multiarray_layout
from cfgstts_ros.ros.outputs import DEFAULT_QOS, OutputError, OutputSink
from cfgstts_ros.ros.status import LoopWindow, summarize

RESET = "reset"   # queue entry of a ~/reset request, between the commands

COMMAND_TOPICS = (("input_torque", "~/cmd/input_torque", Float64MultiArray),
                  ("load_torque", "~/cmd/load_torque", Float64MultiArray),
                  ("speed", "~/cmd/speed", Float64))


class StartupError(RuntimeError):
    """The node cannot start; the message says which parameter or resource and why."""


class GearboxNode(Node):
    """The virtual gearbox. Construct, then ``start()``; ``finished`` is set when the run
    ends by itself (duration reached); ``shutdown()`` stops the loop and closes outputs."""

    def __init__(self, **kwargs) -> None:
        super().__init__("gearbox", **kwargs)
        try:
            self.values = prm.declare(self)
        except prm.ParamError as exc:
            raise StartupError(str(exc)) from None
        # -- health bench (cfgstts_ros.ros.health_io): the scenario sets model/initial --
        from cfgstts_ros.ros import health_io
        try:
            self.scenario = health_io.load_node_scenario(self.values)
            if self.scenario is not None:
                prm.validate(self.values)
        except (health_io.HealthSetupError, prm.ParamError) as exc:
            raise StartupError(str(exc)) from None
        # -- end health bench --
        v = self.values
        self._model_params, self.sim = _build_simulator(v)
        self.sim.step(0.0)  # compile / load the numba kernel now, not in the first chunk
        from cfgstts_ros.model import LSC_NAMES, MESH_NAMES
        self.mesh_names, self.lsc_names = list(MESH_NAMES), list(LSC_NAMES)
        self.labels = {"contact_force": column_label(MESH_NAMES),
                       "dte": column_label(MESH_NAMES), "lsc": column_label(LSC_NAMES)}
        self.limits = cmds.CommandLimits.from_params(v)
        self.rate_hz = self.sim.output_rate_hz
        ns_per = 1e9 / self.rate_hz
        self._ns_per_sample = int(round(ns_per)) if abs(ns_per - round(ns_per)) < 1e-9 else None
        self._monitor_dec = max(1, int(round(self.rate_hz / v["monitor_rate_hz"])))
        self._offset_samples = 0            # samples simulated before the last reset
        self.epoch_ns = time.time_ns()
        try:
            self.sink = OutputSink(self, v, self._model_params, self.epoch_ns)
        except OutputError as exc:
            raise StartupError(str(exc)) from None

        self._lock = threading.Lock()        # sim, counters and command state
        self._pending = collections.deque()  # (kind | RESET, msg, received_wall_ns)
        for kind, name, mtype in COMMAND_TOPICS:
            sub = self.create_subscription(
                mtype, name, lambda m, k=kind: self._pending.append((k, m, time.time_ns())),
                DEFAULT_QOS)
            self.sink.add_command_channel("cmd_" + kind, sub.topic_name, mtype, DEFAULT_QOS)
        # -- health bench: faults, scenario driver, virtual sensors --
        try:
            self.health = health_io.HealthIO(self, v, self.sim, self.sink, self.scenario)
        except health_io.HealthSetupError as exc:
            self.sink.close()
            raise StartupError(str(exc)) from None
        # -- end health bench --
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_service(SetBool, "~/set_paused", self._on_set_paused)
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self.rtf = float(v["real_time_factor"])
        self.paused = False
        self.finished = threading.Event()
        self._stop = threading.Event()
        self._wake = threading.Event()
        self.accepted = {k: 0 for k, _, _ in COMMAND_TOPICS}
        self.rejected = {k: 0 for k, _, _ in COMMAND_TOPICS}
        self.rejected_by_reason: dict[str, int] = {}
        self.rejected_window, self.last_rejection = 0, ""
        self.chunks = self.overruns_total = 0
        self.diag_window = LoopWindow(len(self.mesh_names), len(self.lsc_names))
        self.status_window = LoopWindow(len(self.mesh_names), len(self.lsc_names))
        self.exit_code = 0
        self._thread = threading.Thread(target=self._run, name="gearbox-loop", daemon=True)
        self.get_logger().info(
            f"model {self._model_params.source} (hash {self._model_params.config_hash()}), "
            f"speed_mode {v['speed_mode']}, dt {self.sim.dt_s:.4g} s, output "
            f"{self.rate_hz:g} Hz, chunk {v['chunk_period_s']:g} s, RTF {self.rtf:g}"
            + (f", duration {v['duration_s']:g} s" if v["duration_s"] else ""))

    # -- sim time --------------------------------------------------------------------
    def samples_to_ns(self, k) -> np.ndarray:
        """Global output-sample index (int or int64 array) -> sim time, integer ns."""
        k = np.asarray(k, dtype=np.int64)
        if self._ns_per_sample is not None:
            return k * self._ns_per_sample
        return np.rint(k * (1e9 / self.rate_hz)).astype(np.int64)

    def _model_samples(self) -> int:
        """Output samples of the simulator since its last reset (its t_s is exactly
        that many output periods)."""
        return self.sim.samples

    @property
    def sim_samples(self) -> int:
        """Output samples since start, across resets (sim time = this / output rate)."""
        return self._offset_samples + self._model_samples()

    @property
    def sim_ns(self) -> int:
        return int(self.samples_to_ns(self.sim_samples))

    # -- executor-thread callbacks ---------------------------------------------------
    def _on_reset(self, request, response):
        # Queued behind the commands received before it, so that "command, then reset"
        # ends in the initial state; the loop thread does it at a chunk boundary.
        done, box = threading.Event(), {}
        entry = (RESET, (done, box), time.time_ns())
        self._pending.append(entry)
        self._wake.set()
        end = time.monotonic() + 5.0
        while not done.wait(0.05):
            if self.paused and self._pending and self._pending[0] is not entry:
                response.success = True
                response.message = ("reset queued behind commands received before it: done "
                                    "one chunk after they take effect, once resumed")
                return response
            if self._stop.is_set() or time.monotonic() > end:
                response.success = False
                response.message = "reset not done: the node is stopping or its loop is stuck"
                return response
        response.success = True
        response.message = f"reset to the initial state at sim time {box['sim_time_ns'] / 1e9:.6f} s"
        self.get_logger().info(response.message)
        return response

    def _do_reset(self, request_wall_ns: int) -> int:
        """Back to the initial state, sim time going on (loop thread, lock held)."""
        self._offset_samples += self._model_samples()
        self.sim.reset()
        at = self.sim_ns
        self._emit_event({"event": "reset", "sim_time_ns": at}, request_wall_ns)
        return at

    def _on_set_paused(self, request, response):
        with self._lock:
            self.paused = bool(request.data)
            at = self.sim_ns
        self._wake.set()
        self._emit_event({"event": "paused" if request.data else "resumed", "sim_time_ns": at})
        response.success = True
        response.message = f"{'paused' if request.data else 'running'} at sim time {at / 1e9:.6f} s"
        return response

    def _on_set_parameters(self, parameters):
        for p in parameters:
            if p.name == "real_time_factor":
                self.rtf = float(p.value)
                self._wake.set()
        return SetParametersResult(successful=True)

    def _emit_event(self, event: dict, wall_ns: int | None = None) -> None:
        self.sink.publish_event(json.dumps(event, sort_keys=True), int(event["sim_time_ns"]),
                                wall_ns)

    # -- loop thread -----------------------------------------------------------------
    def start(self) -> None:
        self._thread.start()

    def shutdown(self, timeout_s: float = 2.0) -> dict | None:
        """Stop the loop, finalize recording and Rerun. Idempotent."""
        self._stop.set()
        self._wake.set()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(timeout_s)
        return self.sink.close({"sim_time_ns": str(self.sim_ns), "chunks": str(self.chunks),
                                "commands_accepted": json.dumps(self.accepted),
                                "commands_rejected": json.dumps(self.rejected)})

    def _run(self) -> None:
        try:
            self._loop()
        except Exception as exc:  # publishing after shutdown races are expected
            if self.context.ok() and not self._stop.is_set():
                self.get_logger().fatal(f"loop thread failed: {type(exc).__name__}: {exc}")
                self.finished.set()
                self.exit_code = 1
                raise

    def _loop(self) -> None:
        v = self.values
        period = float(v["chunk_period_s"])
        duration_samples = int(round(v["duration_s"] * self.rate_hz))
        anchor_wall, anchor_samples, anchor_rtf = time.monotonic(), self.sim_samples, self.rtf
        next_diag = time.monotonic() + v["diagnostics_period_s"]
        next_status = time.monotonic() + v["status_period_s"]
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_diag:
                next_diag = now + v["diagnostics_period_s"]
                self._publish_diagnostics(now)
            if v["status_period_s"] > 0 and now >= next_status:
                next_status = now + v["status_period_s"]
                self._print_status(now)
            if self.paused or self.sim.status.name != "RUNNING":
                with self._lock:   # paused: a reset at the head of the queue still applies;
                    # stopped (blown up): commands too, so a reset behind them can recover
                    self._apply_commands(self.sim_ns, resets_only=self.paused)
                self._wake.wait(0.05)
                self._wake.clear()
                anchor_wall, anchor_samples, anchor_rtf = time.monotonic(), self.sim_samples, self.rtf
                continue
            rtf = self.rtf
            if rtf != anchor_rtf:
                anchor_wall, anchor_samples, anchor_rtf = time.monotonic(), self.sim_samples, rtf
            chunk_s = period * rtf if rtf > 0 else period
            if rtf > 0:
                # Chunk i ends at sim (anchor + (i+1) x chunk): publish it no earlier
                # than the wall time at which real time reaches it.
                sim_ahead_s = (self.sim_samples - anchor_samples) / self.rate_hz
                deadline = anchor_wall + (sim_ahead_s + chunk_s) / rtf
                wait = deadline - time.monotonic()
                if wait > 0:
                    report = min(next_diag, next_status if v["status_period_s"] > 0 else next_diag)
                    if self._stop.wait(min(wait, max(0.0, report - time.monotonic()) + 1e-4)):
                        break
                    if time.monotonic() < deadline:
                        continue   # woke for diagnostics/status; keep waiting afterwards
                lag = time.monotonic() - deadline
                overrun = lag > period
                for w in (self.diag_window, self.status_window):
                    w.mark_lag(lag, overrun)
                if overrun:
                    # Behind real time: run slower, never drop or squeeze data; re-anchor so
                    # the backlog is not made up in a burst.
                    self.overruns_total += 1
                    anchor_wall, anchor_samples = time.monotonic(), self.sim_samples
            if self.paused:
                continue   # paused while waiting for this chunk's deadline
            if duration_samples:
                left = duration_samples - self.sim_samples
                if left <= 0:
                    self._finish()
                    return
                chunk_s = min(chunk_s, left / self.rate_hz)
            self._chunk(chunk_s)
            if duration_samples and self.sim_samples >= duration_samples:
                self._finish()
                return

    def _chunk(self, chunk_s: float) -> None:
        t0 = time.perf_counter()
        with self._lock:
            if self.paused:   # set under this lock: once ~/set_paused answered, no chunk
                return
            start_ns = self.sim_ns
            self._apply_commands(start_ns)
            self.health.before_chunk(chunk_s, start_ns)   # health bench: scenario, faults
            k0 = self.sim_samples
            res = self.sim.step(chunk_s)
            offset = self._offset_samples
            # contiguous: the chunk's samples are exactly the ones after k0
            assert self.sim_samples == k0 + len(res)
        n = len(res)
        if n:
            gk = offset + np.rint(res.t_s * self.rate_hz).astype(np.int64)
            if offset:
                res = dataclasses.replace(res, t_s=gk / self.rate_hz)
            mon = np.flatnonzero(gk % self._monitor_dec == 0)
            end_ns = int(self.samples_to_ns(gk[-1]))
            self.sink.publish_chunk(res, self.labels, end_ns, mon, self.samples_to_ns(gk[mon]),
                                    self.mesh_names)
            self.health.after_chunk(res, end_ns)           # health bench: virtual sensors
        summary = summarize(res, n / self.rate_hz)
        busy = time.perf_counter() - t0
        for w in (self.diag_window, self.status_window):
            w.add(summary, busy)
        self.chunks += 1
        if self.sim.status.name != "RUNNING":
            self.get_logger().error(f"simulator stopped: {self.sim.status_message}; "
                                    "call ~/reset to start again")
            self._publish_diagnostics(time.monotonic())

    def _apply_commands(self, apply_ns: int, resets_only: bool = False) -> None:
        """Apply the queue in arrival order at a chunk boundary (caller holds the lock).

        apply_ns: the sim time the commands take effect at (a reset does not move it).
        At one boundary a reset always comes first: a reset queued behind commands
        waiting for this boundary stays queued for the next one, so those commands are in
        force for one chunk and a recording never holds a command before a reset at the
        same sim time (re-simulation applies resets first). resets_only (paused): do a
        reset at the head of the queue, leave commands for the next chunk."""
        applied = 0
        while self._pending:
            kind = self._pending[0][0]
            if kind == RESET:
                if applied:
                    return
                _, (done, box), recv_ns = self._pending.popleft()
                box["sim_time_ns"] = self._do_reset(recv_ns)
                done.set()
                continue
            if resets_only:
                return
            kind, msg, recv_ns = self._pending.popleft()
            applied += 1
            try:
                if kind == "speed":
                    value = cmds.validate_command(kind, msg.data, self.limits)
                    self.sim.set_command(speed_rpm=value, ramp_s=self.values["ramp_s"])
                else:
                    dims, offset = multiarray_layout(msg)
                    value = cmds.validate_command(kind, np.frombuffer(msg.data, np.float64)
                                                  if len(msg.data) else [], self.limits, dims, offset)
                    self.sim.set_command(**{kind + "_Nm": value, "ramp_s": self.values["ramp_s"]})
                self.accepted[kind] += 1
            except cmds.CommandError as exc:
                self.rejected[kind] += 1
                self.rejected_by_reason[exc.reason] = self.rejected_by_reason.get(exc.reason, 0) + 1
                self.rejected_window += 1
                self.last_rejection = str(exc)
                self.get_logger().warning(f"rejected command on cmd/{kind}: {exc}; keeping the "
                                          "last good command", throttle_duration_sec=1.0)
            self.sink.record_command("cmd_" + kind, msg, apply_ns, recv_ns)

    def _finish(self) -> None:
        self.get_logger().info(f"duration reached: {self.sim_ns / 1e9:.6f} s of sim time")
        self._publish_diagnostics(time.monotonic())
        self.finished.set()

    # -- reporting -------------------------------------------------------------------
    def _sim_snapshot(self, now: float) -> dict:
        w = self.diag_window
        s = w.rates(now)
        return {"sim_time_s": self.sim_ns / 1e9, "rtf_target": self.rtf,
                "rtf_achieved": s["rtf_achieved"], "rtf_spare": s["rtf_spare"],
                "overruns": w.overruns, "overruns_total": self.overruns_total,
                "behind": w.behind, "lag_s": max(0.0, w.lag_s), "dt_s": self.sim.dt_s,
                "output_dt_s": self.sim.output_dt_s, "chunks": self.chunks,
                "sim_status": self.sim.status.name, "sim_message": self.sim.status_message,
                "paused": self.paused}

    def _publish_diagnostics(self, now: float) -> None:
        self.sink.check_disk()
        prefix = self.get_fully_qualified_name().lstrip("/")
        with self._lock:
            cmd = self.sim.commanded()
            c = {"input_torque_Nm": cmd["input_torque_Nm"], "load_torque_Nm": cmd["load_torque_Nm"],
                 "speed_rpm": cmd["speed_rpm"], "accepted": dict(self.accepted),
                 "rejected": dict(self.rejected), "rejected_by_reason": dict(self.rejected_by_reason),
                 "rejected_window": self.rejected_window, "last_rejection": self.last_rejection,
                 "queued": sum(1 for e in list(self._pending) if e[0] != RESET)}
            self.rejected_window = 0
        statuses = [
            diag.simulation_status(prefix, self._sim_snapshot(now)),
            diag.mesh_status(prefix, self.diag_window, self.mesh_names, self.lsc_names),
            diag.commands_status(prefix, c),
            diag.recording_status(prefix, self.sink.recording_stats(), self.values["rerun"],
                                  self.sink.rerun_error),
        ]
        self.diag_window.reset(now)
        self.sink.publish_diagnostics(diag.diagnostic_array(self.sim_ns, statuses), self.sim_ns)

    def _print_status(self, now: float) -> None:
        state = "paused" if self.paused else self.sim.status.name.lower()
        self.get_logger().info(self.status_window.status_line(
            now, self.sim_ns / 1e9, self.sink.recording_stats(), state))
        self.status_window.reset(now)


def _build_simulator(v: dict):
    """(ModelParams, Simulator) from the node parameters; StartupError names the parameter."""
    from cfgstts_ros.model import ModelError, Simulator, load_params
    overrides = {"geometry": {"variant": v["geometry"]}} if v["geometry"] else None
    try:
        mp = load_params(v["model_config"] or None, overrides=overrides)
    except ModelError as exc:
        raise StartupError(f"parameter 'model_config' = {v['model_config']!r} (geometry = "
                           f"{v['geometry']!r}) is invalid: {exc}") from None
    try:
        sim = Simulator(mp, speed_mode=v["speed_mode"], speed_rpm=v["speed_rpm"],
                        input_torque_Nm=tuple(v["input_torque_Nm"]),
                        load_torque_Nm=tuple(v["load_torque_Nm"]),
                        dt_s=v["dt_s"] or None, output_rate_hz=v["output_rate_hz"])
    except ModelError as exc:
        raise StartupError(f"the simulator refused the parameters (dt_s = {v['dt_s']!r}, "
                           f"output_rate_hz = {v['output_rate_hz']!r}, speed_rpm = "
                           f"{v['speed_rpm']!r}): {exc}") from None
    return mp, sim


def main(args=None, fast_exit: bool = True) -> int:
    """Entry point (``ros2 run cfgstts_ros gearbox``): exit 0 on Ctrl-C, SIGTERM or when
    ``duration_s`` is reached; 2 on a bad parameter; 1 on a failure while running.

    fast_exit: once everything is released (recording finalized, Rerun closed, node
    destroyed, context shut down), end the process with ``os._exit`` instead of
    returning: the interpreter's teardown of numba/llvmlite alone takes 0.3-0.6 s, which
    would break the one-second exit budget on SIGINT/SIGTERM. Pass False to get the
    exit code back instead (embedding, tests)."""
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = GearboxNode()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        node.start()
        while rclpy.ok() and not node.finished.is_set():
            try:
                executor.spin_once(timeout_sec=0.1)
            except ExternalShutdownException:
                break
            except Exception:
                if not rclpy.ok():   # SIGINT/SIGTERM shut the context down mid-call
                    break
                raise
        code = node.exit_code
    except StartupError as exc:
        print(f"[gearbox] cannot start: {exc}", file=sys.stderr, flush=True)
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            stats = node.shutdown()
            if stats:   # printed: after SIGINT the context (and /rosout) is already gone
                print(f"[gearbox] recording closed: {stats['path']} ({stats['bytes']} bytes, "
                      f"{stats['messages']} messages)", file=sys.stderr, flush=True)
            node.destroy_node()
        rclpy.try_shutdown()
    if fast_exit:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code


if __name__ == "__main__":
    sys.exit(main())
