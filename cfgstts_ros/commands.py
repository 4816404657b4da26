"""Validation of gearbox commands: pure, deterministic, no ROS.

The node validates every command it receives with these functions before applying it,
and re-simulation runs the very same functions on the commands of a recording (with the
limits stored in the recording's parameters) to know which ones the node accepted. So:
no clocks, no randomness, no state; the same input always gives the same verdict and the
same message.

A command carries a flat ``data`` array plus, for ``std_msgs/Float64MultiArray``, a
layout (``dims`` as ``(label, size, stride)`` tuples and a ``data_offset``). Units: N·m
for torques, rpm of the input pinions for speed.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np

#: Speed modes of the simulator; a speed command means nothing in ``free`` mode.
SPEED_MODES = ("prescribed", "free", "governed")

#: Command kinds, one per command topic (``~/cmd/<kind>``).
COMMAND_KINDS = ("input_torque", "load_torque", "speed")


class CommandError(ValueError):
    """A command was rejected. ``reason`` is a short machine-readable class
    (``length``, ``nonfinite``, ``range``, ``layout``, ``type``, ``mode``) and the
    message says what was wrong, the value and what is allowed."""

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


@dataclass(frozen=True)
class CommandLimits:
    """Limits a command must respect (the node's ``cmd_*`` parameters).

    max_input_torque_Nm: largest |T| on each input shaft, N·m (> 0).
    max_load_torque_Nm: largest |T| on the upper face gear and on the tail, N·m (> 0).
    min_speed_rpm, max_speed_rpm: allowed pinion speed set-points, rpm.
    speed_mode: the simulator's speed mode (one of SPEED_MODES).
    """

    max_input_torque_Nm: float = 10000.0
    max_load_torque_Nm: float = 100000.0
    min_speed_rpm: float = 0.0
    max_speed_rpm: float = 12000.0
    speed_mode: str = "prescribed"

    def __post_init__(self) -> None:
        for name in ("max_input_torque_Nm", "max_load_torque_Nm"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"CommandLimits.{name} = {v!r}: must be a finite number > 0")
        lo, hi = self.min_speed_rpm, self.max_speed_rpm
        if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo <= hi):
            raise ValueError(
                f"CommandLimits speed range [{lo!r}, {hi!r}] rpm: must be finite with 0 <= min <= max")
        if self.speed_mode not in SPEED_MODES:
            raise ValueError(
                f"CommandLimits.speed_mode = {self.speed_mode!r}: allowed {', '.join(SPEED_MODES)}")

    @classmethod
    def from_params(cls, params: dict) -> "CommandLimits":
        """Build from a resolved node-parameter dict (as stored in a recording)."""
        return cls(
            max_input_torque_Nm=float(params["cmd_max_input_torque_Nm"]),
            max_load_torque_Nm=float(params["cmd_max_load_torque_Nm"]),
            min_speed_rpm=float(params["cmd_min_speed_rpm"]),
            max_speed_rpm=float(params["cmd_max_speed_rpm"]),
            speed_mode=str(params["speed_mode"]),
        )


def _fmt(values: np.ndarray) -> str:
    """Short, deterministic text of an array for messages (at most 6 values)."""
    head = ", ".join(repr(float(v)) for v in values[:6])
    return f"[{head}{', ...' if values.size > 6 else ''}]"


def check_layout(dims: Sequence[tuple[str, int, int]], data_offset: int, n_data: int,
                 expected: int) -> None:
    """Check a MultiArray layout describes a flat vector of ``expected`` values.

    An empty layout (the usual case: ``Float64MultiArray(data=[a, b])``) is accepted.
    Otherwise there must be exactly one dimension of size ``expected`` and
    ``data_offset`` must be 0: a 2-D array or an offset view is the wrong kind of array
    even if it happens to hold ``expected`` numbers.
    """
    if data_offset != 0:
        raise CommandError("layout", f"layout.data_offset = {data_offset}: must be 0")
    if len(dims) == 0:
        return
    sizes = [int(d[1]) for d in dims]
    if len(dims) != 1 or sizes[0] != expected:
        desc = " x ".join(f"{d[0] or '?'}={d[1]}" for d in dims)
        raise CommandError(
            "layout",
            f"layout describes a {len(dims)}-D array ({desc}) of {n_data} values: "
            f"allowed a flat vector of {expected} values (no layout, or one dim of size {expected})")


def _as_vector(values: Iterable[float], expected: int, what: str) -> np.ndarray:
    """Convert to a float64 vector of length ``expected`` or raise CommandError."""
    try:
        arr = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise CommandError("type", f"{what}: data is not an array of numbers ({exc})") from None
    if arr.ndim != 1:
        raise CommandError("type", f"{what}: data has shape {arr.shape}: allowed a flat vector")
    if arr.size != expected:
        raise CommandError(
            "length", f"{what}: {arr.size} values {_fmt(arr)}: allowed exactly {expected}")
    if not np.all(np.isfinite(arr)):
        raise CommandError("nonfinite", f"{what}: {_fmt(arr)} contains NaN or inf: allowed finite values")
    return arr


def _torque_pair(values, max_abs_Nm: float, what: str, names: tuple[str, str],
                 dims=(), data_offset: int = 0) -> np.ndarray:
    arr = _as_vector(values, 2, what)
    check_layout(dims, data_offset, arr.size, 2)
    for name, v in zip(names, arr):
        if abs(v) > max_abs_Nm:
            raise CommandError(
                "range", f"{what}: {name} = {float(v)!r} N·m out of range: allowed "
                f"-{max_abs_Nm:g} .. {max_abs_Nm:g} N·m")
    return arr


def validate_input_torque(values, max_abs_Nm: float, dims=(), data_offset: int = 0) -> np.ndarray:
    """Validate an input-torque command ``[T_left, T_right]`` (N·m).

    Returns the (2,) float64 array; raises CommandError naming the reason.
    """
    return _torque_pair(values, max_abs_Nm, "input_torque", ("T_left", "T_right"),
                        dims, data_offset)


def validate_load_torque(values, max_abs_Nm: float, dims=(), data_offset: int = 0) -> np.ndarray:
    """Validate a load-torque command ``[T_upper_face_gear, T_tail]`` (N·m).

    Returns the (2,) float64 array; raises CommandError naming the reason.
    """
    return _torque_pair(values, max_abs_Nm, "load_torque", ("T_upper_face_gear", "T_tail"),
                        dims, data_offset)


def validate_speed(value, min_rpm: float, max_rpm: float, speed_mode: str = "prescribed") -> float:
    """Validate a speed set-point (rpm of the input pinions).

    Returns it as float; raises CommandError naming the reason. A speed command is
    meaningless in ``free`` speed mode (speed follows the torques) and is rejected.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise CommandError("type", f"speed: {value!r} is not a number")
    v = float(value)
    if not math.isfinite(v):
        raise CommandError("nonfinite", f"speed: {v!r} rpm: allowed a finite value")
    if speed_mode == "free":
        raise CommandError(
            "mode", f"speed: {v!r} rpm ignored in speed_mode 'free': allowed in 'prescribed' or 'governed'")
    if not (min_rpm <= v <= max_rpm):
        raise CommandError("range", f"speed: {v!r} rpm out of range: allowed {min_rpm:g} .. {max_rpm:g} rpm")
    return v


def validate_command(kind: str, data, limits: CommandLimits, dims=(), data_offset: int = 0):
    """Validate one command of ``kind`` (one of COMMAND_KINDS) against ``limits``.

    ``data`` is the message's ``data`` (a sequence for the torques, a number for speed).
    Returns the validated value ((2,) array or float); raises CommandError.
    This is what re-simulation calls to reproduce the node's accept/reject verdicts.
    """
    if kind == "input_torque":
        return validate_input_torque(data, limits.max_input_torque_Nm, dims, data_offset)
    if kind == "load_torque":
        return validate_load_torque(data, limits.max_load_torque_Nm, dims, data_offset)
    if kind == "speed":
        return validate_speed(data, limits.min_speed_rpm, limits.max_speed_rpm, limits.speed_mode)
    raise ValueError(f"unknown command kind {kind!r}: allowed {', '.join(COMMAND_KINDS)}")
