"""Rerun mirror of the gearbox: the only part of cfgstts_ros that imports rerun.

``RerunMirror`` streams model chunks live (spawn/connect, loopback) or to an .rrd
file; ``read_rrd`` reads such a file back; ``mcap2rerun`` converts a recording.
"""

from .layout import GearboxGeometry, SIM_TIMELINE
from .mirror import MODES, RerunMirror
from .rrd import RrdContents, read_rrd
from .sinks import DEFAULT_URL, SinkUnavailable

__all__ = ["RerunMirror", "MODES", "DEFAULT_URL", "SinkUnavailable", "GearboxGeometry",
           "SIM_TIMELINE", "read_rrd", "RrdContents"]
