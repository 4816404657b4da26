"""cfgstts_ros.commands: every rejection class, with messages naming reason, value, limit."""
import math

import numpy as np
import pytest

from cfgstts_ros.commands import (CommandError, CommandLimits, validate_command,
                                  validate_input_torque, validate_load_torque, validate_speed)

LIM = CommandLimits(max_input_torque_Nm=5000.0, max_load_torque_Nm=50000.0,
                    min_speed_rpm=100.0, max_speed_rpm=9000.0, speed_mode="prescribed")


def test_good_torques_come_back_as_float_arrays():
    out = validate_input_torque([2136, 2000.5], 5000.0)
    assert out.dtype == np.float64 and out.tolist() == [2136.0, 2000.5]
    assert validate_load_torque(np.array([-19530.0, 1130.0]), 50000.0).tolist() == [-19530.0, 1130.0]
    # the limit itself is allowed
    assert validate_input_torque([5000.0, -5000.0], 5000.0).tolist() == [5000.0, -5000.0]


@pytest.mark.parametrize("values,reason,words", [
    ([1.0], "length", ["1 values", "exactly 2"]),
    ([1.0, 2.0, 3.0], "length", ["3 values", "exactly 2"]),
    ([], "length", ["0 values"]),
    ([float("nan"), 1.0], "nonfinite", ["nan", "finite"]),
    ([1.0, float("inf")], "nonfinite", ["inf", "finite"]),
    ([5000.5, 0.0], "range", ["T_left", "5000.5", "-5000 .. 5000"]),
    ([0.0, -7000.0], "range", ["T_right", "-7000.0", "N·m"]),
])
def test_bad_input_torque_is_rejected_with_reason(values, reason, words):
    with pytest.raises(CommandError) as ei:
        validate_input_torque(values, 5000.0)
    assert ei.value.reason == reason
    for w in words:
        assert w in str(ei.value), (w, str(ei.value))


def test_load_torque_names_its_members():
    with pytest.raises(CommandError, match="T_upper_face_gear = 60000.0") as ei:
        validate_load_torque([60000.0, 0.0], 50000.0)
    assert ei.value.reason == "range"
    with pytest.raises(CommandError, match="T_tail"):
        validate_load_torque([0.0, -50001.0], 50000.0)


def test_wrong_kind_of_array_is_rejected_even_with_two_numbers():
    # a 2 x 1 matrix layout, an offset view, a 1-D layout of the wrong size
    for dims, off, needle in [([("rows", 2, 2), ("cols", 1, 1)], 0, "2-D"),
                              ([("x", 2, 2)], 1, "data_offset = 1"),
                              ([("x", 3, 3)], 0, "x=3")]:
        with pytest.raises(CommandError) as ei:
            validate_input_torque([1.0, 2.0], 5000.0, dims, off)
        assert ei.value.reason == "layout" and needle in str(ei.value), str(ei.value)
    # a correct 1-D layout passes
    assert validate_input_torque([1.0, 2.0], 5000.0, [("torque", 2, 2)], 0).tolist() == [1.0, 2.0]


def test_non_numeric_data_is_a_type_error():
    with pytest.raises(CommandError) as ei:
        validate_input_torque(["a", "b"], 5000.0)
    assert ei.value.reason == "type"
    with pytest.raises(CommandError) as ei:
        validate_input_torque([[1.0, 2.0]], 5000.0)
    assert ei.value.reason == "type"


def test_speed_checks_finite_range_and_mode():
    assert validate_speed(7600, 100.0, 9000.0) == 7600.0
    for v, reason, needle in [(float("nan"), "nonfinite", "nan"), (-math.inf, "nonfinite", "inf"),
                              (50.0, "range", "100 .. 9000 rpm"), (9000.1, "range", "9000.1")]:
        with pytest.raises(CommandError) as ei:
            validate_speed(v, 100.0, 9000.0)
        assert ei.value.reason == reason and needle in str(ei.value)
    with pytest.raises(CommandError) as ei:
        validate_speed(5000.0, 100.0, 9000.0, speed_mode="free")
    assert ei.value.reason == "mode" and "free" in str(ei.value)
    with pytest.raises(CommandError) as ei:
        validate_speed("fast", 100.0, 9000.0)
    assert ei.value.reason == "type"


def test_dispatch_and_determinism():
    """Re-simulation relies on the same verdict and message for the same input."""
    bad = [5001.0, 0.0]
    msgs = set()
    for _ in range(3):
        with pytest.raises(CommandError) as ei:
            validate_command("input_torque", bad, LIM)
        msgs.add(str(ei.value))
    assert len(msgs) == 1
    assert validate_command("load_torque", [1.0, 2.0], LIM).tolist() == [1.0, 2.0]
    assert validate_command("speed", 8000.0, LIM) == 8000.0
    with pytest.raises(ValueError, match="unknown command kind 'torque'"):
        validate_command("torque", [1.0, 2.0], LIM)


def test_limits_from_recorded_parameters_and_their_own_checks():
    lim = CommandLimits.from_params({"cmd_max_input_torque_Nm": 1.0, "cmd_max_load_torque_Nm": 2.0,
                                     "cmd_min_speed_rpm": 0.0, "cmd_max_speed_rpm": 3.0,
                                     "speed_mode": "governed", "other": 1})
    assert (lim.max_input_torque_Nm, lim.max_load_torque_Nm, lim.max_speed_rpm, lim.speed_mode) == \
        (1.0, 2.0, 3.0, "governed")
    with pytest.raises(ValueError, match="max_input_torque_Nm"):
        CommandLimits(max_input_torque_Nm=0.0)
    with pytest.raises(ValueError, match="speed range"):
        CommandLimits(min_speed_rpm=10.0, max_speed_rpm=5.0)
    with pytest.raises(ValueError, match="speed_mode"):
        CommandLimits(speed_mode="cruise")
