"""RerunMirror: the gearbox model's outputs, live in Rerun or in an .rrd file.

A mirror owns one dedicated :class:`rerun.RecordingStream` (never the global one, so
several mirrors coexist) and one worker thread. ``log_chunk`` only copies references
into a bounded queue; the worker sends one ``send_columns`` per entity per batch on
the ``sim_time`` timeline (durations from integer nanoseconds). A batch is what
arrived within ``batch_wall_s`` of wall time (one chunk or a few): each send_columns
call costs ~0.1 ms however short, so coalescing a few 20 ms chunks divides the cost
while the viewer lags by at most a tenth of a second. Static data (series names and
colours, the 3D schematic, a units note) is logged once; the blueprint comes with
the sink. The schematic's mesh loads are window means of the contact force at
``schematic_rate_hz`` of sim time; ``series_rate_hz`` optionally thins the plotted
series (kept samples are exact; below twice the mesh frequency the plots alias).

Failures never reach the caller: a sink that cannot be opened, a viewer that goes
away, a stalled worker or a full queue disable the mirror (or drop the chunk) with
one clear log message, and the simulation keeps running. See :mod:`.layout` for the
entity tree and units.
"""

from __future__ import annotations

import atexit
import logging
import queue
import threading
import time
import weakref
from pathlib import Path

import numpy as np
import rerun as rr

from .blueprint import make_blueprint
from .layout import (LSC_NAMES, MESH_NAMES, OUTPUT_GEAR_INDEX, OUTPUTS, SCHEMATIC_LOADS,
                     SCHEMATIC_MESHES, SHAFT_SIDES, SIM_TIMELINE, GearboxGeometry, GridPick,
                     WindowMean, load_colors, lsc_path, mesh_path, ns_from_seconds, output_path,
                     reference_force_N, shaft_path)
from .sinks import DEFAULT_URL, SinkUnavailable, parse_loopback_url, port_open, spawn_viewer
from .static import log_static

MODES = ("off", "save", "spawn", "connect")
#: groups of series sharing one time base, and their fields
GROUPS = {"meshes": ("force", "dte", "contact_state"), "lsc": ("lsc",),
          "shafts": ("speed", "torque", "twist"), "outputs": ("speed", "torque")}
_STOP = object()
_MAX_BATCH_PARTS = 256   # series groups per batch (4 per chunk): bounds one batch's send time
_log = logging.getLogger("cfgstts_ros.viz")
_OPEN: "weakref.WeakSet[RerunMirror]" = weakref.WeakSet()


def _entity(group: str, field: str, i: int) -> str:
    if group == "meshes":
        return mesh_path(MESH_NAMES[i], field)
    if group == "lsc":
        return lsc_path(LSC_NAMES[i])
    if group == "shafts":
        return shaft_path(SHAFT_SIDES[i], field)
    return output_path(OUTPUTS[i], field)


class RerunMirror:
    """Mirror model chunks to Rerun without ever stalling the caller.

    :param mode: ``off`` (no-op), ``save`` (write ``rrd_path``), ``spawn`` (start a
        native viewer on 127.0.0.1 at the URL's port, or reuse one listening there)
        or ``connect`` (to a viewer/server at ``url``, loopback only).
    :param rrd_path: .rrd file for ``save``; its folder is created.
    :param url: ``rerun+http://127.0.0.1:PORT/proxy`` for ``spawn``/``connect``.
    :param params: ``cfgstts_ros.model.ModelParams`` for the schematic geometry and the
        load colour scale (None: the paper's geometry, 50 kN).
    :param recording_id: Rerun recording id (default: a fresh one).
    :param schematic_rate_hz: update rate of the 3D schematic, Hz of sim time.
    :param series_rate_hz: thin the plotted series to this rate, Hz of sim time
        (None: every sample).
    :param plot_window_s: sliding window of the fast plots in the blueprint, s.
    :param batch_wall_s: coalesce what arrives within this wall time into one send
        per entity, s (0: one send per entity per chunk).
    :param queue_chunks: chunks buffered for the worker; beyond that a chunk is dropped
        (counted in :meth:`stats`) unless ``lossless``.
    :param lossless: block instead of dropping when the queue is full (offline tools).
    :param stall_timeout_s: a worker busy this long on one batch (a sink that no longer
        drains) disables the mirror.
    :param logger: anything with ``info``/``warning``/``error`` (an rclpy logger too).
    """

    def __init__(self, mode: str = "save", rrd_path: str | Path | None = None,
                 url: str = DEFAULT_URL, params=None, *, recording_id: str | None = None,
                 application_id: str = "cfgstts_ros", schematic_rate_hz: float = 10.0,
                 series_rate_hz: float | None = None, plot_window_s: float | None = 0.05,
                 batch_wall_s: float = 0.1, queue_chunks: int = 256, lossless: bool = False,
                 stall_timeout_s: float = 3.0, probe_period_s: float = 1.0,
                 connect_timeout_s: float = 5.0, logger=None) -> None:
        if mode not in MODES:
            raise ValueError(f"mode={mode!r}: allowed {', '.join(MODES)}")
        if mode == "save" and not rrd_path:
            raise ValueError("mode='save' needs rrd_path (the .rrd file to write)")
        for name, value in (("schematic_rate_hz", schematic_rate_hz),
                            ("series_rate_hz", series_rate_hz or 1.0)):
            if not value > 0:
                raise ValueError(f"{name}={value!r}: must be > 0")
        self.mode = mode
        self.rrd_path = Path(rrd_path) if rrd_path else None
        self.url = url
        self._host, self._port = parse_loopback_url(url) if mode in ("spawn", "connect") \
            else (None, None)
        self._logger = logger or _log
        self._lossless = bool(lossless)
        self._batch_wall_s = max(0.0, float(batch_wall_s))
        self._stall_timeout_s = float(stall_timeout_s)
        self._probe_period_s = float(probe_period_s)
        self._connect_timeout_s = float(connect_timeout_s)
        self.geometry = GearboxGeometry.from_params(params)
        self._params = params
        self._f_ref = reference_force_N(params, self.geometry)
        self._window = WindowMean(int(round(1e9 / schematic_rate_hz)), 30)
        self._thin_ns = int(round(1e9 / series_rate_hz)) if series_rate_hz else None
        self._thin: dict = {}   # (group, fields) -> GridPick: one time base each
        self._blueprint = make_blueprint(plot_window_s)
        self._stats = {"chunks_logged": 0, "chunks_dropped": 0, "samples_logged": 0,
                       "send_columns": 0, "batches": 0, "worker_s": 0.0}
        self._disabled_reason = "mode off" if mode == "off" else ""
        self._closed = False
        self._busy_since: float | None = None
        self._viewer = None
        self._queue: queue.Queue = queue.Queue(maxsize=max(1, int(queue_chunks)))
        self._rec = None
        self._thread = None
        if mode == "off":
            return
        self._rec = rr.RecordingStream(application_id, recording_id=recording_id,
                                       make_default=False, make_thread_default=False)
        if mode == "save":
            try:
                self.rrd_path.parent.mkdir(parents=True, exist_ok=True)
                self._rec.save(str(self.rrd_path), default_blueprint=self._blueprint)
            except Exception as exc:  # unwritable folder, bad path: report, keep running
                self._disable(f"cannot write {self.rrd_path}: {exc}")
                return
        self._thread = threading.Thread(target=self._run, name="rerun-mirror", daemon=True)
        self._thread.start()
        _OPEN.add(self)

    # --- caller side: cheap, never blocks (unless lossless) ------------------------
    @property
    def enabled(self) -> bool:
        """True while the mirror accepts data."""
        return not self._disabled_reason and not self._closed

    @property
    def disabled_reason(self) -> str:
        """Why the mirror stopped ('' while enabled or closed normally)."""
        return self._disabled_reason

    @property
    def recording_id(self) -> str | None:
        """The Rerun recording id (None in mode off)."""
        return None if self._rec is None else self._rec.get_recording_id()

    def stats(self) -> dict:
        """Counters: chunks logged/dropped, samples, send_columns calls, worker wall s."""
        out = dict(self._stats)
        out.update(mode=self.mode, enabled=self.enabled, reason=self._disabled_reason,
                   queued=self._queue.qsize())
        return out

    def log_chunk(self, res) -> None:
        """Enqueue one model ChunkResult (fields: see docs/MODEL_API.md).

        Uses t_s (n,) s, contact_force_N, dte_m, contact_state (n, 10), lsc (n, 4),
        shaft_speed_rad_s, shaft_twist_rad, input_torque_Nm, load_torque_Nm (n, 2) and
        gear_speed_rad_s (n, 7); absent fields are skipped. Sim time becomes integer
        ns by rounding. Arrays are read later on the worker thread: do not modify them.
        """
        if not self.enabled:
            return
        t_ns = getattr(res, "t_ns", None)
        t_ns = ns_from_seconds(res.t_s) if t_ns is None else np.asarray(t_ns, np.int64)
        gear_speed = getattr(res, "gear_speed_rad_s", None)
        g = getattr
        self._enqueue([
            ("meshes", t_ns, {"force": g(res, "contact_force_N", None),
                              "dte": g(res, "dte_m", None),
                              "contact_state": g(res, "contact_state", None)}),
            ("lsc", t_ns, {"lsc": g(res, "lsc", None)}),
            ("shafts", t_ns, {"speed": g(res, "shaft_speed_rad_s", None),
                              "torque": g(res, "input_torque_Nm", None),
                              "twist": g(res, "shaft_twist_rad", None)}),
            ("outputs", t_ns, {"speed": None if gear_speed is None else
                               np.asarray(gear_speed)[:, list(OUTPUT_GEAR_INDEX)],
                               "torque": g(res, "load_torque_Nm", None)}),
        ])

    def log_group(self, group: str, t_ns, **fields) -> None:
        """Enqueue one group of series sharing t_ns (n,) int64 sim-time ns.

        ``meshes``: force (N), dte (m), contact_state, each (n, 10) MESH_NAMES order;
        ``lsc``: lsc (n, 4); ``shafts``: speed (rad/s), torque (N·m), twist (rad),
        each (n, 2) left/right; ``outputs``: speed, torque (n, 2) upper face gear, tail.
        """
        if group not in GROUPS or set(fields) - set(GROUPS[group]):
            raise ValueError(f"log_group({group!r}, {sorted(fields)}): allowed groups and "
                             f"fields {GROUPS}")
        if self.enabled:
            self._enqueue([(group, np.asarray(t_ns, dtype=np.int64), fields)])

    def close(self, timeout_s: float = 10.0) -> None:
        """Flush and finish the sink (an .rrd gets its footer). Idempotent.

        Waits at most timeout_s seconds for the worker; a worker stuck in a dead sink
        is abandoned (daemon thread) with a warning rather than blocking the caller.
        """
        if self._closed:
            return
        self._closed = True
        _OPEN.discard(self)
        if self._thread is None:
            return
        try:
            self._queue.put(_STOP, timeout=0.0 if self._stalled() else min(timeout_s, 1.0))
        except queue.Full:
            pass
        deadline = time.monotonic() + timeout_s
        while self._thread.is_alive() and time.monotonic() < deadline:
            self._thread.join(0.05)
            if self._stalled():
                break                          # stuck in one send: it will not come back
        if self._thread.is_alive():
            if not self._disabled_reason:
                self._disabled_reason = f"Rerun sink stalled: not finished within {timeout_s:g} s"
            # rerun's own exit handler would wait for this sink forever: drop it, so the
            # process can still exit (other mirrors are closed by _close_open_mirrors).
            rr.unregister_shutdown()
            self._warn(f"Rerun mirror ({self.mode}) could not finish its sink "
                       f"({self._disabled_reason}): abandoned, with rerun's exit-time flush "
                       f"turned off so that the process can exit")

    def __enter__(self) -> "RerunMirror":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _stalled(self) -> bool:
        """True when the worker has been inside one send for over stall_timeout_s (never
        in lossless mode, where a slow sink only slows the offline caller)."""
        busy = self._busy_since
        return (not self._lossless and busy is not None
                and time.monotonic() - busy > self._stall_timeout_s)

    def _enqueue(self, item: list) -> None:
        if self._stalled():
            self._disable(f"Rerun sink stalled for more than {self._stall_timeout_s:g} s")
            return
        try:
            if self._lossless:
                self._queue.put(item)
            else:
                self._queue.put_nowait(item)
        except queue.Full:
            self._stats["chunks_dropped"] += 1
            n = self._stats["chunks_dropped"]
            if n & (n - 1) == 0:  # 1, 2, 4, 8, ...: say so without flooding the log
                self._warn(f"Rerun mirror is behind: {n} chunk(s) dropped so far")

    def _disable(self, reason: str) -> None:
        if self._disabled_reason:
            return
        self._disabled_reason = reason
        self._error(f"Rerun mirror disabled ({self.mode}): {reason}; the simulation "
                    f"continues without it")

    def _warn(self, msg: str) -> None:
        getattr(self._logger, "warning", getattr(self._logger, "warn", print))(msg)

    def _error(self, msg: str) -> None:
        getattr(self._logger, "error", print)(msg)

    # --- worker side ---------------------------------------------------------------
    def _run(self) -> None:
        try:
            self._open_live_sink()
            log_static(self._rec, self.geometry, self._params, self._f_ref,
                       f"cfgstts_ros gearbox ({self.mode})")
        except SinkUnavailable as exc:
            self._disable(str(exc))
        except Exception as exc:
            self._disable(f"{type(exc).__name__}: {exc}")
        pending: list = []
        deadline = 0.0
        last_probe = time.monotonic()
        while True:
            now = time.monotonic()
            wait = max(0.0, deadline - now) if pending else self._probe_period_s
            try:
                item = self._queue.get(timeout=wait)
            except queue.Empty:
                item = None
            if item is _STOP:
                break
            if item is not None and not self._disabled_reason:
                if not pending:
                    deadline = time.monotonic() + self._batch_wall_s
                pending.extend(item)
                self._stats["chunks_logged"] += 1
            if pending and (time.monotonic() >= deadline or self._batch_wall_s == 0.0
                            or len(pending) >= _MAX_BATCH_PARTS):
                self._send_batch(pending)
                pending = []
            if self.mode in ("spawn", "connect") and not self._disabled_reason and \
                    time.monotonic() - last_probe >= self._probe_period_s:
                last_probe = time.monotonic()
                self._check_alive()
        if pending and not self._disabled_reason:
            self._send_batch(pending)
        self._finish()

    def _send_batch(self, parts: list) -> None:
        """Concatenate queued parts per group (runs of equal fields) and send them."""
        t0 = time.monotonic()
        self._busy_since = t0
        try:
            runs: list = []
            for group, t_ns, fields in parts:
                keys = tuple(k for k, v in fields.items() if v is not None)
                if not keys or len(t_ns) == 0:
                    continue
                for run in runs:
                    if run[0] == group and run[1] == keys:
                        run[2].append(t_ns)
                        run[3].append(fields)
                        break
                else:
                    runs.append((group, keys, [t_ns], [fields]))
            for group, keys, ts, fs in runs:
                t_ns = np.concatenate(ts)
                data = {k: np.concatenate([np.asarray(f[k]) for f in fs]) for k in keys}
                self._send_group(group, t_ns, data)
            self._stats["batches"] += 1
        except Exception as exc:
            self._disable(f"logging failed: {type(exc).__name__}: {exc}")
        finally:
            self._busy_since = None
            self._stats["worker_s"] += time.monotonic() - t0

    def _send_group(self, group: str, t_ns: np.ndarray, data: dict) -> None:
        if group == "meshes":
            if "force" in data:
                f = np.asarray(data["force"], dtype=np.float64)
                state = data.get("contact_state")
                contact = (np.abs(np.asarray(state, dtype=np.float64)) if state is not None
                           else (f != 0.0).astype(np.float64))
                self._send_schematic(*self._window.push(t_ns, np.hstack([f, np.abs(f), contact])))
            self._stats["samples_logged"] += len(t_ns)
        if self._thin_ns is not None:
            pick = self._thin.setdefault((group, tuple(data)), GridPick(self._thin_ns))
            keep = pick.select(t_ns)
            t_ns = t_ns[keep]
            data = {k: np.asarray(v)[keep] for k, v in data.items()}
            if len(t_ns) == 0:
                return
        index = [rr.TimeColumn(SIM_TIMELINE, duration=t_ns.astype("timedelta64[ns]"))]
        for field, arr in data.items():
            arr = np.asarray(arr, dtype=np.float64)
            for i in range(arr.shape[1]):
                self._rec.send_columns(_entity(group, field, i), indexes=index,
                                       columns=rr.Scalars.columns(
                                           scalars=np.ascontiguousarray(arr[:, i])))
                self._stats["send_columns"] += 1

    def _send_schematic(self, t_ns: np.ndarray, means: np.ndarray) -> None:
        """Mesh loads of m windows -> point radii/colours and load arrows, 10 per window."""
        m = len(t_ns)
        if m == 0:
            return
        f_mean, f_abs, contact = means[:, :10], means[:, 10:20], means[:, 20:30]
        frac = f_abs / self._f_ref
        colors = load_colors(frac, contact > 0.0).reshape(m * 10, 4)
        radii = (0.004 + 0.012 * np.clip(frac, 0.0, 1.5)).reshape(m * 10).astype(np.float32)
        vectors = f_mean[:, :, None] * (0.12 / self._f_ref) * \
            self.geometry.mesh_axial_direction()[None]   # 0.12 m at the reference force
        index = [rr.TimeColumn(SIM_TIMELINE, duration=t_ns.astype("timedelta64[ns]"))]
        self._rec.send_columns(SCHEMATIC_MESHES, indexes=index, columns=rr.Points3D.columns(
            radii=radii, colors=colors).partition([10] * m))
        self._rec.send_columns(SCHEMATIC_LOADS, indexes=index, columns=rr.Arrows3D.columns(
            vectors=vectors.reshape(m * 10, 3), colors=colors).partition([10] * m))
        self._stats["send_columns"] += 2

    def _open_live_sink(self) -> None:
        if self.mode == "spawn":
            self._viewer = spawn_viewer(self._port, timeout_s=self._connect_timeout_s)
        if self.mode in ("spawn", "connect"):
            # rerun's own connect blocks ~5 s and then back-pressures every send
            # when nobody listens: probe first, and fail fast with a clear reason.
            if not port_open(self._host, self._port, timeout_s=1.0):
                raise SinkUnavailable(f"no Rerun viewer or server listens at {self.url}")
            self._rec.connect_grpc(self.url, default_blueprint=self._blueprint)

    def _check_alive(self) -> None:
        if self._viewer is not None and self._viewer.poll() is not None:
            self._disable(f"the Rerun viewer exited (code {self._viewer.returncode})")
        elif not port_open(self._host, self._port, timeout_s=0.5):
            self._disable(f"the Rerun viewer at {self.url} went away")

    def _finish(self) -> None:
        if self._rec is None:
            return
        if not self._disabled_reason:
            try:
                self._send_schematic(*self._window.flush())
                self._rec.flush(timeout_sec=5.0)
            except Exception as exc:
                self._warn(f"Rerun mirror: final flush failed: {exc}")
        elif self.mode in ("spawn", "connect"):
            return  # the server is gone: disconnecting would wait for a reconnection
        try:
            self._rec.disconnect()
        except Exception as exc:
            self._warn(f"Rerun mirror: closing the sink failed: {exc}")


@atexit.register
def _close_open_mirrors() -> None:
    """At exit, before rerun's own handler (atexit runs last-registered first): close
    every mirror still open, each with a bounded wait."""
    for mirror in list(_OPEN):
        mirror.close(timeout_s=5.0)
