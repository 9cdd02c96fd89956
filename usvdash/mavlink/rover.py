"""The ArduPilot Rover facts usvdash relies on (REFERENCE.md 6; ArduPilot's Rover mode numbers)."""

from __future__ import annotations

MODES: dict[str, int] = {"MANUAL": 0, "ACRO": 1, "STEERING": 3, "HOLD": 4, "LOITER": 5,
                         "AUTO": 10, "RTL": 11, "GUIDED": 15, "INITIALISING": 16}
"""Rover's ``custom_mode`` numbers by name."""
MODE_NAMES: dict[int, str] = {v: k for k, v in MODES.items()}

MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1

MAV_FRAME_BODY_NED = 8
"""``SET_POSITION_TARGET_LOCAL_NED``: velocities in the body frame (x forward, y right)."""

VELOCITY_YAW_RATE_MASK = 1 | 2 | 4 | 64 | 128 | 256 | 1024
"""``POSITION_TARGET_TYPEMASK``: ignore position (x, y, z), acceleration and yaw; use velocity and
yaw rate (1479)."""

GUIDED_TIMEOUT_S = 3.0
"""Rover stops when no new guided target came for this long."""


STARTING_STATES = (0, 1, 2)
"""``MAV_STATE`` UNINIT, BOOT, CALIBRATING: Rover sends these (with mode INITIALISING) while it
starts, and crashes in SITL when asked to arm then: no command goes out until it is past them."""


def starting(custom_mode: int, system_status: int) -> bool:
    """Whether the autopilot's heartbeat says it is still starting."""
    return int(custom_mode) == MODES["INITIALISING"] or int(system_status) in STARTING_STATES


def mode_name(custom_mode: int) -> str:
    return MODE_NAMES.get(int(custom_mode), f"mode {int(custom_mode)}")


def is_armed(base_mode: int) -> bool:
    return bool(int(base_mode) & MAV_MODE_FLAG_SAFETY_ARMED)
