"""An ArduPilot boat (Rover firmware, skid-steer) as the actuator, over MAVLink (pymavlink).

Two ways to drive it (``mode``), both resent at ``resend_hz`` with our own 0.5 s expiry (the
loop stopped: zero), over the link the navigation source shares when given the same
connection string (``usvdash.mavlink.link``):

- ``guided`` (for autonomy): body-frame velocity and yaw-rate targets,
  ``SET_POSITION_TARGET_LOCAL_NED`` in ``MAV_FRAME_BODY_NED`` with the type mask that uses only
  ``vx`` and ``yaw_rate`` (1479), in GUIDED mode. The gated thrust becomes the speed and turn
  rate it would hold in steady state on the vehicle model (``vehicle``: drag, thruster arm):

      T_L + T_R = d_u u + d_uu |u| u,    (T_R - T_L) l = d_r r + d_rr |r| r
      vx = u (forward),                  yaw_rate_frd = -r (FRD turns clockwise)

  so zero thrust is "stop", and the autopilot's own speed and turn-rate loops do the rest.
- ``rc_override``: ``RC_CHANNELS_OVERRIDE`` on the steering (CH1) and throttle (CH3) channels
  in MANUAL mode, with ``T = max_thrust_n`` (ArduPilot steering is positive to the right):

      throttle = clip((T_L + T_R) / (2 T), -1, 1),   steering = clip((T_L - T_R) / (2 T), -1, 1)
      pwm = neutral_us + range_us * value            (1500 +- 400 us by default)

With ``manage_modes`` (default) the actuator also keeps the autopilot's mode and arming where
the supervisor wants them (``autopilot.AutopilotModes``: GUIDED/MANUAL and armed while driving,
HOLD otherwise, disarmed on e-stop), each command acknowledged or reported as ``fault``.

Thrust that would go nowhere is not sent: on a silent link (nothing from the autopilot for
``link_timeout_s``, or four of its usual gaps between messages if longer, up to 5 s: a frozen
or unplugged autopilot) and, with ``manage_modes``, while the autopilot is not yet armed in the drive mode,
``send`` sends zero and raises ``ThrustWithheld``, so the loop shows zero thrust and the reason.
That holds for manual thrust too (the gate passes it without navigation), and zero is what the
autopilot reads first when the link comes back.
"""

from __future__ import annotations

import math
import time
from typing import Literal

from usvdash.config import VehicleSettings
from usvdash.control.actuators.autopilot import AutopilotModes
from usvdash.control.actuators.resend import CommandResender
from usvdash.errors import ConfigError, ThrustWithheld
from usvdash.mavlink.link import MavlinkLink, open_link
from usvdash.mavlink.rover import MAV_FRAME_BODY_NED, VELOCITY_YAW_RATE_MASK
from usvdash.types import Thrust

IGNORE_CHANNEL = 65535  # RC_CHANNELS_OVERRIDE: UINT16_MAX leaves a channel alone
DriveMode = Literal["guided", "rc_override"]


def steady_rate(force: float, lin: float, quad: float) -> float:
    """The ``x`` with ``lin x + quad |x| x = force`` (the speed a force holds against drag)."""
    den = lin + math.sqrt(lin * lin + 4.0 * max(quad, 0.0) * abs(force))
    if den <= 0.0:
        return 0.0  # no drag at all: no steady speed to give
    return 2.0 * force / den  # the quadratic's root in the form that does not cancel


class MavlinkActuator:
    """Skid-steer thrust to an ArduPilot autopilot: guided targets or RC overrides.

    Args:
        connection: a pymavlink connection string ("udpout:192.168.1.2:14550", "/dev/ttyACM0",
            "tcp:127.0.0.1:5760" for SITL); the navigation source's, to share its link.
        mode: "guided" (velocity and yaw-rate targets) or "rc_override" (sticks).
        vehicle: the boat's model (drag, thruster arm; injected by the loop from ``vehicle``).
        max_speed_m_s, max_yaw_rate_rad_s: guided targets are clipped to these.
        manage_modes: keep the autopilot's mode and arming as the supervisor wants.
        max_thrust_n: the thrust per side that full stick means (N; rc_override).
        steer_channel, throttle_channel: RC channels (1..8) of steering and throttle.
        neutral_us, range_us: stick PWM centre and half-range in microseconds.
        target_system, target_component: the autopilot's MAVLink ids.
        source_system, source_component: ours (255/190: a ground station).
        baud: serial baud rate (serial connections only).
        resend_hz, expiry_s: resend rate; zero after this long without ``send()``.
        ack_timeout_s: how long to wait for each mode or arming ``COMMAND_ACK``.
        link_timeout_s: nothing from the autopilot for this long (at least) is a dead link.
        idle_hold_s: after driving, ``idle`` (keys let go) keeps the drive mode this long before HOLD.
    """

    def __init__(
        self,
        connection: str = "udpout:127.0.0.1:14550",
        *,
        mode: DriveMode = "rc_override",
        vehicle: VehicleSettings | None = None,
        max_speed_m_s: float = 3.0,
        max_yaw_rate_rad_s: float = 1.0,
        manage_modes: bool = True,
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
        ack_timeout_s: float = 1.5,
        link_timeout_s: float = 0.3,
        idle_hold_s: float = 2.0,
    ) -> None:
        if mode not in ("guided", "rc_override"):
            raise ConfigError(f"actuator mavlink.mode must be 'guided' or 'rc_override', got {mode!r}")
        channels = (("steer_channel", steer_channel), ("throttle_channel", throttle_channel))
        for field, value in channels:
            if not (isinstance(value, int) and 1 <= value <= 8):
                raise ConfigError(f"actuator mavlink.{field} must be 1..8, got {value!r}")
        if steer_channel == throttle_channel:
            raise ConfigError("actuator mavlink.steer_channel and throttle_channel must differ")
        for field, number in (
            ("max_thrust_n", max_thrust_n), ("resend_hz", resend_hz), ("expiry_s", expiry_s),
            ("max_speed_m_s", max_speed_m_s), ("max_yaw_rate_rad_s", max_yaw_rate_rad_s),
            ("ack_timeout_s", ack_timeout_s), ("link_timeout_s", link_timeout_s),
            ("idle_hold_s", idle_hold_s),
        ):
            if not (isinstance(number, int | float) and math.isfinite(number) and number > 0):
                raise ConfigError(f"actuator mavlink.{field} must be > 0, got {number!r}")
        if not (800 <= neutral_us - range_us and neutral_us + range_us <= 2200 and range_us > 0):
            raise ConfigError(
                f"actuator mavlink: neutral_us +- range_us must lie in 800..2200 us,"
                f" got {neutral_us} +- {range_us}"
            )
        self.mode: DriveMode = mode
        self.vehicle = vehicle or VehicleSettings()
        self.max_speed_m_s, self.max_yaw_rate_rad_s = float(max_speed_m_s), float(max_yaw_rate_rad_s)
        self.max_thrust_n = float(max_thrust_n)
        self.link_timeout_s = float(link_timeout_s)
        self._channels = (steer_channel, throttle_channel)
        self._neutral_us, self._range_us = int(neutral_us), int(range_us)
        self.link: MavlinkLink = open_link(
            connection, source_system=source_system, source_component=source_component,
            target_system=target_system, target_component=target_component, baud=baud,
        )
        self._targets = (int(target_system), int(target_component))
        self._t0 = time.monotonic()
        self.messages_sent = 0
        self.modes: AutopilotModes | None = AutopilotModes(
            self.link, drive_mode="GUIDED" if mode == "guided" else "MANUAL",
            ack_timeout_s=float(ack_timeout_s), idle_hold_s=float(idle_hold_s),
        ) if manage_modes else None
        zero: tuple[float, float] = (0.0, 0.0) if mode == "guided" else (
            float(self._neutral_us), float(self._neutral_us))
        write = self._write_guided if mode == "guided" else self._write_rc
        self._resender: CommandResender[tuple[float, float]] = CommandResender(
            write, zero, float(resend_hz), float(expiry_s), f"mavlink-{mode}"
        )
        self._closed = False

    # ------------------------------------------------------------------ Actuator
    def send(self, thrust: Thrust) -> None:
        withheld = self.withheld()
        if withheld is not None:
            self._resender.stop_now()
            if thrust.left_n != 0.0 or thrust.right_n != 0.0:
                raise ThrustWithheld(f"actuator: {withheld}")
            return
        if self.mode == "guided":
            self._resender.set(self.targets_for(thrust))
        else:
            steer, throttle = self.pwm_for(thrust)
            self._resender.set((float(steer), float(throttle)))

    def withheld(self) -> str | None:
        """Why thrust must not go out now (a silent link, an autopilot not ready), or None."""
        silence = self.link.silence_s()
        gap = self.link.typical_gap_s
        limit = max(self.link_timeout_s, min(4.0 * gap, 5.0)) if math.isfinite(gap) else self.link_timeout_s
        if silence > limit:
            if silence == math.inf:
                return "thrust zero: no message from the autopilot yet"
            return f"thrust zero: nothing from the autopilot for {silence:.2f} s (link lost)"
        return self.modes.not_ready() if self.modes is not None else None

    def stop(self) -> None:
        """Zero now (stop / neutral sticks), and keep sending it until the next ``send``."""
        self._resender.stop_now()

    def follow_supervisor(self, gate_mode: str) -> None:
        """The supervisor's decision of this period: the autopilot's mode and arming follow."""
        if self.modes is not None:
            self.modes.follow(gate_mode)

    @property
    def fault(self) -> str | None:
        """A refused or unacknowledged mode or arming command (None: as wanted)."""
        return self.modes.fault if self.modes is not None else None

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._resender.close()
        if self.modes is not None:
            self.modes.close()
        self.link.close()

    # ------------------------------------------------------------------ conversions
    def targets_for(self, thrust: Thrust) -> tuple[float, float]:
        """(forward speed m/s, yaw rate rad/s FLU: > 0 left) that ``thrust`` holds; zero if non-finite."""
        left, right = float(thrust.left_n), float(thrust.right_n)
        if not (math.isfinite(left) and math.isfinite(right)):
            return (0.0, 0.0)
        v = self.vehicle
        u = steady_rate(left + right, v.surge_drag_lin_n_s_m, v.surge_drag_quad_n_s2_m2)
        r = steady_rate((right - left) * v.thruster_arm_m, v.yaw_drag_lin_n_m_s, v.yaw_drag_quad_n_m_s2)
        return (min(max(u, -self.max_speed_m_s), self.max_speed_m_s),
                min(max(r, -self.max_yaw_rate_rad_s), self.max_yaw_rate_rad_s))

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
        """(steering_us, throttle_us) being sent now (rc_override)."""
        steer, throttle = self._resender.current()
        return (int(steer), int(throttle))

    @property
    def current_target(self) -> tuple[float, float]:
        """What is being sent now: (speed, yaw rate FLU) in guided mode, PWM in rc_override."""
        return self._resender.current()

    # ------------------------------------------------------------------ writers
    def _write_guided(self, target: tuple[float, float]) -> None:
        u_m_s, r_rad_s = target
        boot_ms = int((time.monotonic() - self._t0) * 1000) & 0xFFFFFFFF
        self.link.send(
            "set_position_target_local_ned", boot_ms, *self._targets, MAV_FRAME_BODY_NED,
            VELOCITY_YAW_RATE_MASK, 0.0, 0.0, 0.0, u_m_s, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
            -r_rad_s,
        )
        self.messages_sent += 1

    def _write_rc(self, pwm: tuple[float, float]) -> None:
        channels = [IGNORE_CHANNEL] * 8
        channels[self._channels[0] - 1], channels[self._channels[1] - 1] = int(pwm[0]), int(pwm[1])
        self.link.send("rc_channels_override", *self._targets, *channels)
        self.messages_sent += 1

