"""cfgstts_ros.studies: the paper's results as commands (``python -m cfgstts_ros.studies
<name>``, ``ros2 run cfgstts_ros study <name>``) and as functions.

    from cfgstts_ros.studies import run_steady, run_sweep, modal_table, calibrate
"""
from .calibrate import DEFAULT_FIT, FitResult, Spectrum, calibrate, read_targets, write_model
from .common import (SteadyState, StudyError, detect_period, parallel_map, run_steady,
                     synchronous_simulator)
from .modal import modal_table
from .rated import run_rated, summarize
from .sweep import PAPER_PEAKS_RPM, SweepResult, SweepSettings, find_rms_peaks, run_sweep

__all__ = [n for n in dir() if not n.startswith("_")]
