"""cfgstts_ros.health: the health-monitoring test bench (pure: numpy, scipy, yaml).

- ``teeth``: where each tooth is (tooth-window offsets from the mesh phases and Table 1).
- ``faults``: fault types with severities, translated into ``Simulator.set_condition``.
- ``sensors``: virtual accelerometers, tachometers/encoders, torque sensors.
- ``scenario``: YAML scenario files (validation, timelines) and ``ScenarioDriver``.
- ``indicators``: RMS, kurtosis, FM4, sideband energy ratio, TSA.

Never imports rclpy, mcap or rerun.
"""
from .faults import DEFAULTS, FAULT_TYPES, Fault, FaultError, build_condition, parse_fault
from .indicators import (condition_indicators, fm4, fm4_tsa, kurtosis, rms,
                         sideband_energy_ratio, tsa)
from .scenario import Scenario, ScenarioDriver, ScenarioError, load_scenario, scenario_from_dict
from .sensors import SensorConfig, SensorConfigError, VirtualSensors, parse_sensor_config
from .teeth import ToothMap

__all__ = [n for n in dir() if not n.startswith("_")]
