"""An ArduPilot boat (Rover firmware, skid-steer) as the actuator, over MAVLink (pymavlink).

The autopilot keeps its own motor mixing and failsafes; we act like a ground station that
overrides the sticks: ``RC_CHANNELS_OVERRIDE`` on the steering (default CH1) and throttle
(default CH3) channels in MANUAL mode, resent at 20 Hz (ArduPilot drops an override after
``RC_OVERRIDE_TIME``, 3 s by default), plus a GCS ``HEARTBEAT`` at 1 Hz from system id 255
(REFERENCE.md 6). Our 0.5 s expiry sends neutral sticks when the loop stops sending.

Thrust to sticks, with ``T = max_thrust_n`` (ArduPilot steering is positive to the right, and
``T_L > T_R`` turns right):

    throttle = clip((T_L + T_R) / (2 T), -1, 1),   steering = clip((T_L - T_R) / (2 T), -1, 1)
    pwm = neutral_us + range_us * value            (1500 +- 400 us by default)
"""

from __future__ import annotations

import math
import time
from typing import Any

from usvdash.control.actuators.resend import CommandResender
from usvdash.errors import ConfigError
from usvdash.types import Thrust

IGNORE_CHANNEL = 65535  # RC_CHANNELS_OVERRIDE: UINT16_MAX leaves a channel alone


class MavlinkActuator:
    """Skid-steer thrust as RC overrides to an ArduPilot autopilot.

    Args:
        connection: a pymavlink connection string ("udpout:192.168.1.2:14550", "/dev/ttyACM0",
            "tcp:127.0.0.1:5760" for SITL).
        max_thrust_n: the thrust per side that full stick means (N).
        steer_channel, throttle_channel: RC channels (1..8) of steering and throttle.
        neutral_us, range_us: stick PWM centre and half-range in microseconds.
        target_system, target_component: the autopilot's MAVLink ids.
        source_system, source_component: ours (255/190: a ground station).
        baud: serial baud rate (serial connections only).
        resend_hz, expiry_s: resend rate; neutral sticks after this long without ``send()``.
        heartbeat_hz: GCS heartbeat rate.
    """

    def __init__(
        self,
        connection: str = "udpout:127.0.0.1:14550",
        *,
        max_thrust_n: float = 50.0,
        steer_channel: int = 1,
        throttle_channel: int = 3,
        neutral_us: int = 1500,
        range_us: int = 400,
        target_system: int = 1,
        target_component: int = 1,
        source_system: int = 255,
        source_component: int = 190,
        baud: int = 115200,
        resend_hz: float = 20.0,
        expiry_s: float = 0.5,
        heartbeat_hz: float = 1.0,
    ) -> None:
        try:
            from pymavlink import mavutil
        except ImportError as exc:
            raise ConfigError("actuator 'mavlink' needs pymavlink: pip install pymavlink") from exc
        channels = (("steer_channel", steer_channel), ("throttle_channel", throttle_channel))
        for field, value in channels:
            if not (isinstance(value, int) and 1 <= value <= 8):
                raise ConfigError(f"actuator mavlink.{field} must be 1..8, got {value!r}")
        if steer_channel == throttle_channel:
            raise ConfigError("actuator mavlink.steer_channel and throttle_channel must differ")
        for field, number in (
            ("max_thrust_n", max_thrust_n),
            ("resend_hz", resend_hz),
            ("expiry_s", expiry_s),
            ("heartbeat_hz", heartbeat_hz),
        ):
            if not (isinstance(number, int | float) and math.isfinite(number) and number > 0):
                raise ConfigError(f"actuator mavlink.{field} must be > 0, got {number!r}")
        if not (800 <= neutral_us - range_us and neutral_us + range_us <= 2200 and range_us > 0):
            raise ConfigError(
                f"actuator mavlink: neutral_us +- range_us must lie in 800..2200 us,"
                f" got {neutral_us} +- {range_us}"
            )
        self.max_thrust_n = float(max_thrust_n)
        self._channels = (steer_channel, throttle_channel)
        self._neutral_us, self._range_us = int(neutral_us), int(range_us)
        self._targets = (int(target_system), int(target_component))
        self._mavlink = mavutil.mavlink
        try:
            self._conn: Any = mavutil.mavlink_connection(
                connection,
                baud=baud,
                source_system=source_system,
                source_component=source_component,
                dialect="ardupilotmega",
            )
        except (OSError, ValueError) as exc:
            raise ConfigError(f"actuator mavlink: cannot open '{connection}': {exc}") from exc
        self._heartbeat_period_s = 1.0 / float(heartbeat_hz)
        self._last_heartbeat_s = -math.inf
        self.messages_sent = 0
        neutral = (self._neutral_us, self._neutral_us)
        self._resender: CommandResender[tuple[int, int]] = CommandResender(
            self._write, neutral, float(resend_hz), float(expiry_s), "mavlink-rc"
        )
        self._closed = False

    # ------------------------------------------------------------------ Actuator
    def send(self, thrust: Thrust) -> None:
        self._resender.set(self.pwm_for(thrust))

    def stop(self) -> None:
        """Neutral sticks now, and keep sending neutral until the next ``send``."""
        self._resender.stop_now()

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._resender.close()
        self._conn.close()

    # ------------------------------------------------------------------ helpers
    def pwm_for(self, thrust: Thrust) -> tuple[int, int]:
        """(steering_us, throttle_us) for ``thrust``; neutral for non-finite thrust."""
        left, right = float(thrust.left_n), float(thrust.right_n)
        if not (math.isfinite(left) and math.isfinite(right)):
            return (self._neutral_us, self._neutral_us)
        scale = 2.0 * self.max_thrust_n
        throttle = min(max((left + right) / scale, -1.0), 1.0)
        steering = min(max((left - right) / scale, -1.0), 1.0)
        return (
            int(round(self._neutral_us + self._range_us * steering)),
            int(round(self._neutral_us + self._range_us * throttle)),
        )

    @property
    def pwm_us(self) -> tuple[int, int]:
        """(steering_us, throttle_us) being sent now."""
        return self._resender.current()

    def _write(self, pwm: tuple[int, int]) -> None:
        now = time.monotonic()
        if now - self._last_heartbeat_s >= self._heartbeat_period_s:
            self._last_heartbeat_s = now
            mav = self._mavlink
            self._conn.mav.heartbeat_send(
                mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, mav.MAV_STATE_ACTIVE
            )
        channels = [IGNORE_CHANNEL] * 8
        channels[self._channels[0] - 1], channels[self._channels[1] - 1] = pwm
        self._conn.mav.rc_channels_override_send(*self._targets, *channels)
        self.messages_sent += 1
