"""The simulator's scene around ArduPilot SITL's boat: the closed loop through a real autopilot.

``SitlBackend`` is a ``SimBackend`` whose own ship is not integrated here: its pose is the one
the autopilot reports (``MavlinkNav``), thrust goes to the autopilot as GUIDED speed and turn-rate
targets (``MavlinkActuator``, with way on for turns: ``WayOnActuator``), and ArduPilot's own
speed and steering loops and its motorboat physics move it. The simulator keeps the target boat,
the sea and the camera, rendered from that pose, and the ground truth (the target's box, range
and clearances) comes from the same scene.

Frames: the scene is laid out around the boat's pose when the run starts (SITL's ENU position
``p0`` and heading ``psi0`` become the origin heading east, as every scenario assumes), so SITL's
ENU pose ``p, psi`` is ``R(-psi0) (p - p0), psi - psi0`` in the world; the loop sees that pose too.

Clock: the world's time is SITL's (``ATTITUDE.time_boot_ms``, extrapolated between messages on
the wall clock times ``speedup``). ``advance`` waits until SITL's clock has moved one control
period past the world, then steps the world by what SITL moved (at least the period), so the
target moves in the autopilot's time even when the loop falls behind; the late periods are
counted (``late_periods``, ``max_period_s``) so a run that could not keep up says so.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from typing import Any

from usvdash.config import Settings
from usvdash.control.actuators.mavlink import MavlinkActuator
from usvdash.errors import ConfigError
from usvdash.mavlink.link import CommandTimeout
from usvdash.mavlink.rover import MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MODES, is_armed, mode_name, starting
from usvdash.pipeline.nav.mavlink import MavlinkNav
from usvdash.sim.backend import SimBackend
from usvdash.types import NavState, Thrust, wrap_angle

log = logging.getLogger(__name__)
SERIAL0 = "tcp:127.0.0.1:5760"
"""SITL's first MAVLink port (SERIAL0), where ``rover.sh`` makes it listen."""
EXTRAPOLATE_MAX_S = 0.1
"""SITL's clock is extrapolated from its newest ATTITUDE at most this long (wall seconds)."""
STALL_S = 2.0
"""``advance`` waits at most this long (wall) for SITL's clock; then it steps anyway (a stall)."""
MAX_CATCH_UP_S = 1.0
"""One ``advance`` covers at most this much SITL time; a longer stall is lost, not replayed."""
STILL_M_S, STILL_RAD_S = 0.15, 0.05
"""The boat counts as stopped (ready for a run) under these speeds."""
TURNING_RAD_S = 0.05
"""A turn-rate target above this is a turn (``WayOnActuator``)."""
STEERING_OUTPUT = 26
"""ArduPilot's SERVOn_FUNCTION of a rudder (GroundSteering); a skid hull's output 1 is 73 (ThrottleLeft)."""


class WayOnActuator(MavlinkActuator):
    """GUIDED targets with the way on a turn needs: a turn rate ``r`` asked with a speed under

        u_turn = min(way_on_m_s, |r| / turn_per_speed_rad_m)

    (a pivot, or backing off while turning) goes out at ``u_turn`` ahead. Rover SITL's motorboat
    turns like a rudder boat, about ``1.1 u`` rad/s at full steering: nothing at zero speed and the
    wrong way astern (asked +0.5 rad/s at 0 m/s: -0.12 rad/s, drifting back at 0.08 m/s), where
    Rover's turn-rate loop, which does not know that, runs away (its integrator: 0.93-0.97 rad/s
    backing straight at 0.5 m/s, no turn asked). ``u_turn`` is the least speed that makes the
    turn with steering to spare (0.8 of 1.1), so backing off while the bow follows a turning target
    closes in only as fast as the turn needs. Seen in the 120 s triangle: 0.3 m/s for every turn
    came 3 m inside the stand-off at each corner (range RMS 1.71 m), ``u_turn`` 1.23 m; astern
    turns as asked lost the target 13 times, backing off straight 3 times (docs/hardware.md).

    With ``astern_turns`` (a hull on which Rover reverses the steering astern: ``SitlHull``) a turn
    asked while backing goes out astern, at ``u_turn`` or faster, so the boat can open the range
    while its bow follows the target."""

    def __init__(self, connection: str, *, way_on_m_s: float = 0.3, turn_per_speed_rad_m: float = 0.8,
                 astern_turns: bool = False, **kwargs: Any) -> None:
        if not (math.isfinite(turn_per_speed_rad_m) and turn_per_speed_rad_m > 0):
            raise ConfigError(f"sitl turn_per_speed_rad_m must be > 0, got {turn_per_speed_rad_m!r}")
        super().__init__(connection, **kwargs)
        self.way_on_m_s = float(way_on_m_s)
        self.turn_per_speed_rad_m = float(turn_per_speed_rad_m)
        self.astern_turns = bool(astern_turns)

    def targets_for(self, thrust: Thrust) -> tuple[float, float]:
        u, r = super().targets_for(thrust)
        if abs(r) > TURNING_RAD_S:
            u_turn = min(self.way_on_m_s, abs(r) / self.turn_per_speed_rad_m)
            u = min(u, -u_turn) if self.astern_turns and u < 0 else max(u, u_turn)
        return u, r


class WorldFrameNav:
    """The autopilot's navigation in the scene's frame (``R(-psi0) (p - p0)``, ``psi - psi0``), with
    the simulated LiDAR's target range, obstacle returns and sweep from the scene's geometry (a
    default Rover has no rangefinder, and the target exists only in the scene)."""

    def __init__(self, raw: MavlinkNav) -> None:
        self.raw = raw
        self.origin = (0.0, 0.0, 0.0)  # SITL ENU x, y, psi that is the scene's origin heading east
        self._world: Any = None
        self._lock: Any = None

    def attach(self, world: Any, lock: Any) -> None:
        """The scene whose LiDAR fills ``range_m``, ``obstacles`` and ``scan``."""
        self._world, self._lock = world, lock

    def rebase(self, x_m: float, y_m: float, psi_rad: float) -> None:
        self.origin = (x_m, y_m, psi_rad)

    def read(self, now_s: float) -> NavState:
        nav = self.pose(now_s)
        if self._world is None:
            return nav
        with self._lock:
            lidar, scan, t_s = self._world.lidar(), self._world.scan(), self._world.t_s
        ages = tuple(a for a in nav.ages_s if a[0] not in ("range", "scan"))
        return dataclasses.replace(
            nav, range_m=lidar.range_m, range_bearing_rad=lidar.bearing_rad, obstacles=lidar.obstacles,
            scan=scan, ages_s=(*ages, ("range", 0.0), ("scan", max(0.0, t_s - scan.t_s))))

    def pose(self, now_s: float) -> NavState:
        """The autopilot's navigation in the scene's frame, without the simulated LiDAR."""
        nav = self.raw.read(now_s)
        x0, y0, psi0 = self.origin
        c, s = math.cos(psi0), math.sin(psi0)
        x = y = None
        if nav.x_m is not None and nav.y_m is not None:
            dx, dy = nav.x_m - x0, nav.y_m - y0
            x, y = c * dx + s * dy, -s * dx + c * dy
        return dataclasses.replace(nav, x_m=x, y_m=y, psi_rad=wrap_angle(nav.psi_rad - psi0))

    def close(self) -> None:
        self.raw.close()

    def __getattr__(self, name: str) -> Any:  # autopilot, streams, link: the status reads them
        return getattr(self.raw, name)


class SitlBackend(SimBackend):
    """The simulator's scene, with the own ship's pose, physics and control in ArduPilot SITL.

    Args:
        settings: the trial's settings (scene, vehicle model for the thrust -> target conversion).
        seed, render: as ``SimBackend``.
        connection: SITL's MAVLink (``tcp:127.0.0.1:5760``, inside its namespace).
        speedup: SITL's ``--speedup``: its clock is extrapolated with it between messages, and the
            links' staleness limits (wall seconds) are stretched by ``1 / speedup``.
        ready_timeout_s: how long (SITL seconds) to wait for it to be armed in GUIDED and still.
        way_on_m_s: the least speed target while turning (``WayOnActuator``; 0: as asked).
        astern_turns: Rover reverses the steering astern on this hull (``SitlHull``).
    """

    is_simulated = True

    def __init__(self, settings: Settings, *, seed: int | None = None, render: bool = True,
                 connection: str = SERIAL0, speedup: float = 1.0, ready_timeout_s: float = 120.0,
                 way_on_m_s: float = 0.3, astern_turns: bool = False) -> None:
        if not (math.isfinite(speedup) and speedup > 0):
            raise ConfigError(f"sitl speedup must be > 0, got {speedup!r}")
        self.speedup = float(speedup)
        slow = 1.0 / self.speedup  # the links' limits are wall seconds: SITL's, at its pace
        raw = MavlinkNav(connection, stale_after_s=0.3 * slow, min_rate_hz=5.0 * self.speedup,
                         range_stale_s=0.5 * slow, heartbeat_timeout_s=3.0 * slow)
        actuator = WayOnActuator(connection, mode="guided", vehicle=settings.vehicle,
                                 link_timeout_s=0.3 * slow, expiry_s=0.5 * slow, way_on_m_s=way_on_m_s,
                                 astern_turns=astern_turns)
        self.world_nav = WorldFrameNav(raw)
        super().__init__(settings, seed=seed, render=render, nav=self.world_nav, actuator=actuator)
        self.world_nav.attach(self.world, self.lock)
        self.mav_actuator = actuator
        self.late_periods = 0
        self.stalls = 0
        self.periods = 0
        self.max_period_s = 0.0
        self._clock_s = -math.inf
        try:
            self._ready(ready_timeout_s)
            self._check_hull(astern_turns)
        except BaseException:
            self.close()
            raise
        self._t0: float | None = None  # SITL's clock at world time 0: set on the first advance

    # ------------------------------------------------------------------ the loop's side
    def advance(self, thrust: Thrust, dt_s: float) -> None:
        """Wait for SITL's clock to pass one period, move the scene as far, place the boat."""
        target = self.world.t_s + dt_s
        deadline = time.monotonic() + max(STALL_S, 4.0 * dt_s / self.speedup)
        elapsed = self._elapsed_s()
        while elapsed < target - 1e-4:
            if time.monotonic() > deadline:
                self.stalls += 1
                elapsed = target
                break
            time.sleep(min(0.002, max(target - elapsed, 0.0) / self.speedup))
            elapsed = self._elapsed_s()
        step = min(max(elapsed - self.world.t_s, dt_s), MAX_CATCH_UP_S)
        self.periods += 1
        self.max_period_s = max(self.max_period_s, step)
        if step > 1.5 * dt_s:
            self.late_periods += 1
        with self.lock:
            self.world.step(Thrust.zero(), step)  # the other boats; the own ship is SITL's
            self._place(self.world_nav.pose(self.world.t_s))

    def close(self) -> None:
        super().close()
        close = getattr(self.actuator, "close", None)
        if callable(close):
            close()

    def timing(self) -> dict[str, float]:
        """How well the loop kept up with SITL: periods, late ones (> 1.5 x), stalls, the longest."""
        return {"periods": float(self.periods), "late_periods": float(self.late_periods),
                "stalls": float(self.stalls), "max_period_s": self.max_period_s}

    # ------------------------------------------------------------------ pieces
    def _place(self, nav: NavState) -> None:
        usv = self.world.usv
        x = nav.x_m if nav.x_m is not None else usv.x_m  # position stale: keep the last one
        y = nav.y_m if nav.y_m is not None else usv.y_m
        self.world.place_usv(x, y, nav.psi_rad, nav.u_m_s, 0.0, nav.r_rad_s)

    def _sitl_time_s(self) -> float | None:
        """SITL's clock (s since its boot), monotonic, from its newest ATTITUDE."""
        got = self.world_nav.raw.link.latest("ATTITUDE")
        if got is None:
            return None
        msg, arrived = got
        ahead = min(max(time.monotonic() - arrived, 0.0), EXTRAPOLATE_MAX_S) * self.speedup
        self._clock_s = max(self._clock_s, float(msg.time_boot_ms) * 1e-3 + ahead)
        return self._clock_s

    def _elapsed_s(self) -> float:
        """SITL's seconds since the world's time 0 (the setup before the first period not counted)."""
        now = self._sitl_time_s()
        if now is None:
            return self.world.t_s
        if self._t0 is None:
            self._t0 = now - self.world.t_s
        return now - self._t0

    def _ready(self, timeout_s: float) -> None:
        """GUIDED, armed, navigation without fault and the boat still; then the scene is rebased
        on its pose. Raises ConfigError with the autopilot's last reason after ``timeout_s``."""
        link = self.world_nav.raw.link
        deadline = time.monotonic() + timeout_s / self.speedup  # in SITL seconds, as its boot
        why = "no heartbeat from the autopilot"
        next_ask = 0.0
        while time.monotonic() < deadline:
            time.sleep(0.2)
            hb = link.latest("HEARTBEAT")
            if hb is None:
                continue
            msg = hb[0]
            if starting(msg.custom_mode, msg.system_status):
                why = f"the autopilot is starting ({mode_name(msg.custom_mode)})"
                continue
            nav = self.world_nav.raw.read(0.0)
            if nav.fault is not None or nav.x_m is None or nav.y_m is None:
                why = nav.fault or "no position from the autopilot yet"
                continue
            mode, armed = mode_name(msg.custom_mode), is_armed(msg.base_mode)
            if mode != "GUIDED" or not armed:
                why = f"autopilot in {mode}, {'armed' if armed else 'disarmed'}"
                if time.monotonic() >= next_ask:
                    next_ask = time.monotonic() + 2.0
                    why = self._ask_guided_armed(mode) or why
                continue
            if abs(nav.u_m_s) > STILL_M_S or abs(nav.r_rad_s) > STILL_RAD_S:
                why = f"the boat is still moving ({nav.u_m_s:.2f} m/s)"
                continue
            self.world_nav.rebase(nav.x_m, nav.y_m, nav.psi_rad)
            with self.lock:
                self._place(self.world_nav.pose(0.0))
            return
        raise ConfigError(f"sitl: the autopilot was not ready in {timeout_s:g} s of its time: {why}")

    def _check_hull(self, astern_turns: bool) -> None:
        """The autopilot's first output must be the hull's (``SERVO1_FUNCTION``: 26 a rudder, 73 the
        left thruster): astern turns on a skid hull spin it. ConfigError on a mismatch."""
        function = self.world_nav.raw.link.read_param("SERVO1_FUNCTION", timeout_s=1.0 / self.speedup)
        if function is None:
            log.warning("sitl: SERVO1_FUNCTION unanswered; trusting --sitl-model")
            return
        rudder = int(function) == STEERING_OUTPUT
        if rudder != astern_turns:
            hull, other = ("motorboat", "motorboat-skid") if rudder else ("motorboat-skid", "motorboat")
            raise ConfigError(
                f"sitl: the autopilot drives a {hull} hull (SERVO1_FUNCTION {int(function)}) but --sitl-model"
                f" is {other}: pass --sitl-model {hull}, or start SITL with rover.sh --model {other} and its"
                " parameters (usvdash/sitl/*.parm; docs/hardware.md)")

    def _ask_guided_armed(self, mode: str) -> str | None:
        """GUIDED first, then arm; the refusal's reason (STATUSTEXT) or None."""
        link = self.world_nav.raw.link
        mav = link.mavlink
        try:
            if mode != "GUIDED":
                result = link.command(mav.MAV_CMD_DO_SET_MODE, float(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED),
                                      float(MODES["GUIDED"]), timeout_s=1.5)
                what = "GUIDED"
            else:
                result = link.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, timeout_s=1.5)
                what = "arming"
        except CommandTimeout as exc:
            return f"autopilot: {exc}"
        if result.accepted:
            return None
        time.sleep(0.1)  # a STATUSTEXT may follow its COMMAND_ACK
        reasons = [t.text for t in link.status_texts(time.monotonic() - 5.0)]
        return f"{what} refused ({result.result_name}): {'; '.join(reasons[-2:]) or 'no reason given'}"


__all__ = ["SERIAL0", "SitlBackend", "WayOnActuator", "WorldFrameNav"]
