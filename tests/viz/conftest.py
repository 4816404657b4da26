"""Fixtures of the Rerun mirror tests: a real simulation run; a loopback-only ROS env."""

from __future__ import annotations

import pytest

import viz_helpers  # noqa: F401  (sets the ROS environment before anything imports rclpy)
from viz_helpers import CHUNKS_S


@pytest.fixture(scope="session")
def model_params():
    from cfgstts_ros.model import load_params
    return load_params()


@pytest.fixture(scope="session")
def sim_chunks(model_params):
    """A real rated-condition run from the static equilibrium: list of ChunkResults."""
    from cfgstts_ros.model import Simulator
    sim = Simulator(model_params)
    return [sim.step(dt) for dt in CHUNKS_S]
