"""cfgstts_ros.studies: the paper's results as commands (``python -m cfgstts_ros.studies
<name>``, ``ros2 run cfgstts_ros study <name>``) and as functions.

    from cfgstts_ros.studies import run_steady, run_sweep, modal_table, calibrate
"""
import os as _os
import sys as _sys

# The studies solve many 44x44 eigenproblems and run one simulator per process; a
# multi-threaded BLAS on such small matrices only adds contention (measured: 2.3x
# slower sweeps on 2 cores). Single-threaded BLAS unless the user asked otherwise;
# effective only if numpy is not loaded yet (python -m / ros2 run), harmless if it is.
if "numpy" not in _sys.modules:
    for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        _os.environ.setdefault(_v, "1")
from .calibrate import (DEFAULT_FIT, FitResult, Spectrum, calibrate, default_fit, read_targets,
                        write_model)
from .common import (SteadyState, StudyError, detect_period, parallel_map, run_steady,
                     synchronous_simulator)
from .modal import modal_table
from .rated import run_rated, summarize
from .sweep import PAPER_PEAKS_RPM, SweepResult, SweepSettings, find_rms_peaks, run_sweep

__all__ = [n for n in dir() if not n.startswith("_")]
