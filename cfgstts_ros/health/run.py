"""Running a scenario offline: simulator, driver and sensors chunk by chunk (pure).

    for out in run_scenario(load_scenario("config/scenarios/x.yaml")):
        out.result      # ChunkResult of the chunk
        out.sensors     # {"accel" | "tacho" | "torque": (t_s (m,), values (m, k))}
        out.faults      # ground-truth dict when the condition changed, else None

Chunks are ``scenario.chunk_s`` long and also start at every breakpoint of the
scenario (profile corners, fault onsets), so steps and onsets fall on chunk starts.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator

import numpy as np

from .scenario import Scenario, ScenarioDriver
from .sensors import VirtualSensors


@dataclass
class ChunkOut:
    result: object
    sensors: dict
    faults: dict | None
    t0_s: float


def build_simulator(sc: Scenario, **overrides):
    """Simulator for a scenario's model section and initial condition."""
    from cfgstts_ros.model import Simulator, load_params
    mp = load_params(sc.model_config or None,
                     overrides={"geometry": {"variant": sc.geometry}} if sc.geometry else None)
    kw = dict(speed_mode=sc.speed_mode, speed_rpm=sc.initial_speed_rpm,
              input_torque_Nm=sc.initial_input_torque_Nm,
              load_torque_Nm=sc.initial_load_torque_Nm, output_rate_hz=sc.output_rate_hz)
    kw.update(overrides)
    return Simulator(mp, **kw)


def chunk_plan(sc: Scenario, rate_hz: float) -> list[tuple[int, int]]:
    """(first, last) output-sample indices of each chunk: chunk_s long, cut at the
    breakpoints. Sample k is at k / rate_hz; a chunk (a, b) covers samples a+1 .. b."""
    total = int(round(sc.duration_s * rate_hz))
    cuts = {int(round(p * rate_hz)) for p in sc.breakpoints()}
    step = max(1, int(round(sc.chunk_s * rate_hz)))
    edges = sorted(set(range(0, total, step)) | {c for c in cuts if 0 < c < total} | {total})
    return list(zip(edges[:-1], edges[1:]))


def run_scenario(sc: Scenario, sim=None, sensors: bool = True,
                 faults: bool = True) -> Iterator[ChunkOut]:
    """Yield every chunk of the scenario (see module doc). sensors=False skips the
    sensor chain; faults=False runs the scenario's timeline on a healthy gearbox."""
    sim = sim or build_simulator(sc)
    driver = ScenarioDriver(sim, sc)
    if not faults:
        driver.clear_faults()
    vs = VirtualSensors(sc.sensors, sim.output_rate_hz) if sensors else None
    rate = sim.output_rate_hz
    for a, b in chunk_plan(sc, rate):
        t0, dt = a / rate, (b - a) / rate
        changed = driver.before_chunk(t0, dt)
        gt = driver.ground_truth(t0) if changed else None
        res = sim.step(dt)
        sens = vs.process(res, driver.shaft_kt()) if vs is not None else {}
        yield ChunkOut(res, sens, gt, t0)
        if sim.status.name != "RUNNING":
            break


def collect(sc: Scenario, **kw) -> dict[str, np.ndarray]:
    """Run a whole scenario and concatenate: t_s, accel, tacho, torque, contact_force_N,
    mesh_stiffness_N_m (arrays over the run) and ``labels``."""
    parts: dict[str, list] = {k: [] for k in ("t_s", "contact_force_N", "mesh_stiffness_N_m",
                                              "accel", "tacho", "torque", "sensor_t_s")}
    for out in run_scenario(sc, **kw):
        r = out.result
        parts["t_s"].append(r.t_s)
        parts["contact_force_N"].append(r.contact_force_N)
        parts["mesh_stiffness_N_m"].append(r.mesh_stiffness_N_m)
        if out.sensors:
            parts["sensor_t_s"].append(out.sensors["accel"][0])
            for k in ("accel", "tacho", "torque"):
                parts[k].append(out.sensors[k][1])
    return {k: np.concatenate(v) if v else np.zeros(0) for k, v in parts.items()}
