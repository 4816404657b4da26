"""Child process of test_mirror_save: a save-mode mirror of a real run, then SIGKILL
of this process (not of the mirror's backend).

argv: RRD_PATH NPZ_PATH. Logs 40 chunks of 20 ms at about real time, writes what it
logged (sim time ns, left_input_upper force) to NPZ_PATH, waits until the backend has
taken every chunk, prints "ready" and sleeps until the parent kills it with SIGKILL.
"""

import sys
import time

import numpy as np

from cfgstts_ros.model import Simulator, load_params
from cfgstts_ros.viz import RerunMirror

sim = Simulator(load_params())
mirror = RerunMirror("save", rrd_path=sys.argv[1])
t, f = [], []
for _ in range(40):
    res = sim.step(0.02)
    mirror.log_chunk(res)
    t.append(np.rint(res.t_s * 1e9).astype(np.int64))
    f.append(res.contact_force_N[:, 0])
    time.sleep(0.02)
np.savez(sys.argv[2], t_ns=np.concatenate(t), force=np.concatenate(f))
deadline = time.monotonic() + 30        # until the backend has taken every chunk
while mirror.stats()["chunks_logged"] < 40 and time.monotonic() < deadline:
    time.sleep(0.02)
print("ready", flush=True)
time.sleep(60)
