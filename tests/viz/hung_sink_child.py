"""Child process of test_live: a 'viewer' that accepts TCP but never answers.

Logs real chunks at 200 Hz through a connect-mode mirror until the mirror reports the
stall (at most RUN_S seconds), then prints one JSON line (worst log_chunk time, mirror
state) and exits without closing the mirror when argv[1] == "noclose" (the at-exit
path). The parent checks the output and
that the process exits in bounded time.
"""

import json
import socket
import sys
import threading
import time

from cfgstts_ros.model import Simulator, load_params
from cfgstts_ros.viz import RerunMirror

RUN_S = 15.0

srv = socket.socket()
srv.bind(("127.0.0.1", 0))
srv.listen(16)
held = []
threading.Thread(target=lambda: [held.append(srv.accept()) for _ in iter(int, 1)],
                 daemon=True).start()

sim = Simulator(load_params())
chunks = [sim.step(0.02) for _ in range(10)]
mirror = RerunMirror("connect", url=f"rerun+http://127.0.0.1:{srv.getsockname()[1]}/proxy",
                     stall_timeout_s=1.0, probe_period_s=0.25)
worst, k = 0.0, 0
t_end = time.monotonic() + RUN_S
t_start = time.monotonic()
while time.monotonic() < t_end and mirror.enabled:
    t0 = time.perf_counter()
    mirror.log_chunk(chunks[k % len(chunks)])
    worst = max(worst, time.perf_counter() - t0)
    k += 1
    time.sleep(0.005)               # 4x real time: fills rerun's buffers sooner
close_s = None
if sys.argv[1:] != ["noclose"]:
    t0 = time.monotonic()
    mirror.close(timeout_s=3.0)
    close_s = time.monotonic() - t0
print(json.dumps({"worst_call_s": worst, "calls": k, "enabled": mirror.enabled,
                  "stall_after_s": time.monotonic() - t_start,
                  "reason": mirror.disabled_reason, "close_s": close_s,
                  "send_columns": mirror.stats()["send_columns"]}), flush=True)
