"""Navigation from an ArduPilot autopilot over MAVLink: attitude, speed, position and ranges.

Messages (REFERENCE.md 6) and what they give, converted once in ``usvdash.mavlink.frames``:

| message | fields | NavState |
|---|---|---|
| ``ATTITUDE`` | roll, pitch, yaw (NED), yawspeed | ``psi_rad``, ``r_rad_s``, roll, pitch (``attitude``) |
| ``LOCAL_POSITION_NED`` | x, y (N, E), vx, vy | ``x_m``, ``y_m`` (``position``); surge ``u_m_s`` (``speed``) |
| ``GLOBAL_POSITION_INT`` | lat, lon, vx, vy | the same without local position (from the EKF origin) |
| ``VFR_HUD`` | groundspeed | ``sog_m_s``; ``u_m_s`` when no velocity comes |
| ``DISTANCE_SENSOR`` | current_distance (cm), orientation 0 (forward) | ``range_m`` ahead (``range``) |
| ``OBSTACLE_DISTANCE`` | 72 sectors (cm) clockwise from ``angle_offset`` | ``obstacles`` (range, bearing), ``scan`` |
| ``HEARTBEAT`` | custom_mode, base_mode | ``autopilot`` (mode, armed) |

``scan`` is the same message as a ``LaserScan`` (one beam per sector, counter-clockwise, NaN where
a sector has no return; age group ``scan``), beside the sparse ``obstacles`` tuple.

It keeps each stream at the best rate the autopilot grants (``usvdash.mavlink.streams``: ask,
read the ACK and the rate that arrives, ask lower or again) and ages every group on arrival
(monotonic). A group is stale after three periods of the rate it arrives at, but never sooner
than ``stale_after_s`` nor later than three periods of ``min_rate_hz``, so a stream the autopilot
sends at 5 Hz does not flap and a frozen link is still caught in ``stale_after_s``. ``fault`` is
set, and the control loop gives no autonomous thrust, when attitude or speed is stale, attitude
arrives slower than ``min_rate_hz``, or the autopilot's heartbeat is older than
``heartbeat_timeout_s``.

Positions from ``GLOBAL_POSITION_INT`` (when ``LOCAL_POSITION_NED`` is stale) are measured from
the EKF origin (``usvdash.mavlink.origin``), so the two agree; without a known origin, or with
the lat = lon = 0 an autopilot sends before a fix, there is no position rather than a wrong one.

It is also ``GeoReferenced`` (``usvdash.pipeline.nav.base``) for the chart: ``latlon_deg()`` is the
newest ``GLOBAL_POSITION_INT``, ``datum_latlon_deg()`` the EKF origin the local metres start at,
and ``fence()`` the autopilot's own geofence (``usvdash.mavlink.fence``), shown, not enforced here.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from usvdash.errors import ConfigError
from usvdash.mavlink import frames
from usvdash.mavlink.fence import AutopilotFence, FenceReader
from usvdash.mavlink.link import MavlinkLink, open_link
from usvdash.mavlink.origin import EkfOrigin, valid_latlon
from usvdash.mavlink.rover import is_armed, mode_name
from usvdash.mavlink.streams import StreamRates
from usvdash.types import LaserScan, NavField, NavState

DEFAULT_RATES_HZ: dict[str, float] = {
    # Rover at SCHED_LOOP_RATE 50 denies 50 Hz and grants 40 Hz, asked next (streams.py)
    "ATTITUDE": 50.0, "LOCAL_POSITION_NED": 20.0, "GLOBAL_POSITION_INT": 5.0, "VFR_HUD": 10.0,
    "DISTANCE_SENSOR": 20.0, "OBSTACLE_DISTANCE": 10.0, "HEARTBEAT": 1.0,
}
log = logging.getLogger(__name__)
NO_OBSTACLE_CM = 65535  # OBSTACLE_DISTANCE: UINT16_MAX means "no information" in a sector
GLOBAL_STALE_S = 3.0  # an older GLOBAL_POSITION_INT is not shown on the chart


def scan_from_obstacle_distance(m: Any, t_s: float) -> LaserScan:
    """An ``OBSTACLE_DISTANCE`` message as a body-frame ``LaserScan`` stamped ``t_s``.

    Sector ``i`` looks ``angle_offset + i * increment`` degrees clockwise of the bow (FRD); here
    beams go counter-clockwise (> 0 left), so the order is reversed and the sign flipped. A full
    circle of sectors is turned to start at the first angle >= -180 deg. Distances of UINT16_MAX
    ("no information"), ``max_distance + 1`` ("nothing there") or outside ``[min, max]`` are NaN.
    """
    step_deg = float(m.increment_f) if m.increment_f > 0 else float(m.increment)
    if not step_deg > 0:
        raise ValueError(f"OBSTACLE_DISTANCE increment must be > 0, got {step_deg!r}")
    d = np.asarray(m.distances, dtype=np.float64)
    n = len(d)
    ok = (d < NO_OBSTACLE_CM) & (d >= m.min_distance) & (d <= m.max_distance)
    r = np.where(ok, d * 0.01, np.nan)[::-1]
    first_deg = -(float(m.angle_offset) + (n - 1) * step_deg)  # the reversed first beam
    if n * step_deg >= 360.0 - 1e-6:
        start = int(np.ceil((-180.0 - first_deg) / step_deg - 1e-9))  # first beam at >= -180 deg
        r = np.roll(r, -start)
        first_deg += start * step_deg
        first_deg -= 360.0 * math.floor((first_deg + 180.0) / 360.0)
    else:
        first_deg -= 360.0 * math.floor((first_deg + 180.0) / 360.0)
    return LaserScan(t_s, math.radians(first_deg), math.radians(step_deg), r.astype(np.float32),
                     float(m.min_distance) * 0.01, float(m.max_distance) * 0.01)


@dataclass(frozen=True)
class AutopilotState:
    """What the autopilot's last ``HEARTBEAT`` said, and how old it is."""

    mode: str
    armed: bool
    age_s: float


class MavlinkNav:
    """``NavSource`` on an ArduPilot link.

    Args:
        connection: pymavlink connection string; give the actuator the same one to share it.
        stale_after_s: attitude or speed older than this is a fault (no autonomy), at least;
            slower streams get three of their periods.
        min_rate_hz: attitude arriving slower than this is a fault; it also caps the staleness
            limit at three of its periods.
        range_stale_s: a range return older than this is dropped (``range_m`` None).
        heartbeat_timeout_s: the autopilot's heartbeat older than this is a fault.
        rates_hz: stream rates to ask for, by message name (defaults in ``DEFAULT_RATES_HZ``).
        target_system, target_component: the autopilot's ids.
        source_system, source_component: ours (a ground station, 255/190).
        baud: serial connections only.
    """

    def __init__(
        self,
        connection: str = "udpout:127.0.0.1:14550",
        *,
        stale_after_s: float = 0.3,
        min_rate_hz: float = 5.0,
        range_stale_s: float = 0.5,
        heartbeat_timeout_s: float = 3.0,
        rates_hz: dict[str, float] | None = None,
        target_system: int = 1,
        target_component: int = 1,
        source_system: int = 255,
        source_component: int = 190,
        baud: int = 115200,
    ) -> None:
        for field, value in (("stale_after_s", stale_after_s), ("range_stale_s", range_stale_s),
                             ("heartbeat_timeout_s", heartbeat_timeout_s),
                             ("min_rate_hz", min_rate_hz)):
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ConfigError(f"nav mavlink.{field} must be > 0, got {value!r}")
        rates = dict(DEFAULT_RATES_HZ)
        for name, hz in (rates_hz or {}).items():
            if name not in DEFAULT_RATES_HZ:
                raise ConfigError(f"nav mavlink.rates_hz: unknown message '{name}'; choose from: "
                                  + ", ".join(DEFAULT_RATES_HZ))
            if not (isinstance(hz, int | float) and hz > 0):
                raise ConfigError(f"nav mavlink.rates_hz.{name} must be > 0, got {hz!r}")
            rates[name] = float(hz)
        self.stale_after_s = float(stale_after_s)
        self.min_rate_hz = float(min_rate_hz)
        self.range_stale_s = float(range_stale_s)
        self.heartbeat_timeout_s = float(heartbeat_timeout_s)
        self.rates_hz = rates
        self.link: MavlinkLink = open_link(
            connection, source_system=source_system, source_component=source_component,
            target_system=target_system, target_component=target_component, baud=baud,
        )
        self._forward: tuple[Any, float] | None = None  # the newest forward DISTANCE_SENSOR
        self.link.add_listener(self._on_message)
        self.streams = StreamRates(self.link, rates)
        self.origin = EkfOrigin(self.link)
        self.fence_reader = FenceReader(self.link)
        self._stop = threading.Event()
        self._requester = threading.Thread(target=self._request_streams, name="mavlink-streams",
                                           daemon=True)
        self._requester.start()

    # ------------------------------------------------------------------ NavSource
    def read(self, now_s: float) -> NavState:
        now = time.monotonic()
        link = self.link
        ages: list[tuple[NavField, float]] = []
        psi = r = roll = pitch = 0.0
        att = link.latest("ATTITUDE")
        if att is not None:
            msg, t = att
            psi = frames.yaw_ned_to_psi(msg.yaw)
            r = frames.rate_frd_to_flu(msg.yawspeed)
            roll, pitch = frames.attitude_ned_to_flu(msg.roll, msg.pitch)
            ages.append(("attitude", now - t))
        x_m, y_m, vel, pos_age, speed_msg = self._position(now)
        if x_m is not None:
            ages.append(("position", pos_age))
        u = 0.0
        speed_age: float | None = None
        sog: float | None = None
        if vel is not None:
            (vx, vy), speed_age = vel
            u = frames.surge_from_enu(vx, vy, psi)
            sog = math.hypot(vx, vy)
        hud = link.latest("VFR_HUD")
        if hud is not None:
            sog = float(hud[0].groundspeed)
            hud_age = now - hud[1]
            if speed_age is None or (speed_age > self.stale_limit_s(speed_msg) and hud_age < speed_age):
                u, speed_age, speed_msg = sog, hud_age, "VFR_HUD"
        if speed_age is not None:
            ages.append(("speed", speed_age))
        ranged = self._range(now)
        range_m = None
        if ranged is not None:
            range_m = ranged[0]
            ages.append(("range", ranged[1]))
        scan = None
        got = link.latest("OBSTACLE_DISTANCE")
        if got is not None and now - got[1] <= self.range_stale_s:
            scan = scan_from_obstacle_distance(got[0], now_s - (now - got[1]))
            ages.append(("scan", now - got[1]))
        return NavState(
            t_s=now_s, psi_rad=psi, r_rad_s=r, roll_rad=roll, pitch_rad=pitch, u_m_s=u,
            sog_m_s=sog, x_m=x_m, y_m=y_m, range_m=range_m,
            range_bearing_rad=0.0 if range_m is not None else None,
            obstacles=self._obstacles(now), ages_s=tuple(ages), fault=self._fault(now, ages, speed_msg),
            scan=scan,
        )

    def close(self) -> None:
        if self._stop.is_set():
            return
        self._stop.set()
        self._requester.join(timeout=3.0)
        self.link.remove_listener(self._on_message)
        self.streams.close()
        self.origin.close()
        self.fence_reader.close()
        self.link.close()

    # ------------------------------------------------------------------ GeoReferenced (the chart)
    def latlon_deg(self) -> tuple[float, float] | None:
        """The newest ``GLOBAL_POSITION_INT`` (deg), None before a fix or when older than 3 s."""
        got = self.link.latest("GLOBAL_POSITION_INT")
        if got is None or time.monotonic() - got[1] > GLOBAL_STALE_S:
            return None
        lat, lon = got[0].lat * 1e-7, got[0].lon * 1e-7
        return (lat, lon) if valid_latlon(lat, lon) else None

    def datum_latlon_deg(self) -> tuple[float, float] | None:
        """The EKF origin: where ``x_m = y_m = 0`` is (None until the autopilot says)."""
        return self.origin.latlon_deg

    def fence(self) -> AutopilotFence | None:
        """The autopilot's fence as last read (None before the first read)."""
        return self.fence_reader.fence()

    @property
    def streams_acknowledged(self) -> set[str]:
        """Streams with a final answer (granted, or refused at every rate)."""
        return self.streams.acknowledged

    @property
    def streams_refused(self) -> set[str]:
        return self.streams.refused

    def stale_limit_s(self, msg_type: str) -> float:
        """How old ``msg_type`` may be: three periods of its received rate, within
        ``[stale_after_s, 3 / min_rate_hz]``."""
        hz = self.link.received_hz(msg_type)
        limit = 3.0 / hz if hz > 0 else self.stale_after_s
        return min(max(limit, self.stale_after_s), max(3.0 / self.min_rate_hz, self.stale_after_s))

    @property
    def autopilot(self) -> AutopilotState | None:
        """Mode and arming from the autopilot's last heartbeat (None before the first)."""
        hb = self.link.latest("HEARTBEAT")
        if hb is None:
            return None
        msg, t = hb
        return AutopilotState(mode_name(msg.custom_mode), is_armed(msg.base_mode),
                              time.monotonic() - t)

    # ------------------------------------------------------------------ pieces
    def _position(self, now: float) -> tuple[float | None, float | None,
                                             tuple[tuple[float, float], float] | None, float, str]:
        """(x_m, y_m, ((vx, vy) ENU, age), position age, message used): local, else global
        from the EKF origin."""
        local = self.link.latest("LOCAL_POSITION_NED")
        if local is not None and now - local[1] <= self.stale_limit_s("LOCAL_POSITION_NED"):
            m, t = local
            x, y, _ = frames.ned_to_enu(m.x, m.y, m.z)
            vx, vy, _ = frames.ned_to_enu(m.vx, m.vy, m.vz)
            return x, y, ((vx, vy), now - t), now - t, "LOCAL_POSITION_NED"
        glob = self.link.latest("GLOBAL_POSITION_INT")
        if glob is None:
            return None, None, None, 0.0, "LOCAL_POSITION_NED"
        m, t = glob
        vx, vy, _ = frames.ned_to_enu(m.vx * 0.01, m.vy * 0.01, m.vz * 0.01)
        xy = self.origin.local_enu(m.lat * 1e-7, m.lon * 1e-7)
        if xy is None:  # no fix, or no origin to measure from: velocity only
            return None, None, ((vx, vy), now - t), 0.0, "GLOBAL_POSITION_INT"
        return xy[0], xy[1], ((vx, vy), now - t), now - t, "GLOBAL_POSITION_INT"

    def _on_message(self, msg: Any) -> None:
        """Keep the forward rangefinder's reading apart from others (down, rear) on the same id."""
        kind = msg.get_type()
        if kind == "DISTANCE_SENSOR" and int(msg.orientation) == 0:  # ROTATION_NONE
            self._forward = (msg, time.monotonic())

    def _range(self, now: float) -> tuple[float, float] | None:
        """(range_m, age_s) of the forward rangefinder, or None (old, out of range, none)."""
        got = self._forward
        if got is None or now - got[1] > self.range_stale_s:
            return None
        m = got[0]
        if not (m.min_distance <= m.current_distance < m.max_distance):
            return None  # out of range: nothing ahead
        return float(m.current_distance) * 0.01, now - got[1]

    def _obstacles(self, now: float) -> tuple[tuple[float, float], ...]:
        got = self.link.latest("OBSTACLE_DISTANCE")
        if got is None or now - got[1] > self.range_stale_s:
            return ()
        m = got[0]
        step_deg = float(m.increment_f) if m.increment_f > 0 else float(m.increment)
        out = []
        for i, d_cm in enumerate(m.distances):
            if d_cm >= NO_OBSTACLE_CM or not (m.min_distance <= d_cm <= m.max_distance):
                continue
            bearing_frd = math.radians(float(m.angle_offset) + i * step_deg)
            out.append((float(d_cm) * 0.01, frames.bearing_frd_to_flu(bearing_frd)))
        return tuple(out)

    def _fault(self, now: float, ages: list[tuple[NavField, float]], speed_msg: str) -> str | None:
        got = dict(ages)
        problems = []
        for group, message, msg_type in (("attitude", "ATTITUDE", "ATTITUDE"),
                                         ("speed", "velocity", speed_msg)):
            age = got.get(group)  # type: ignore[call-overload]
            if age is None:
                problems.append(f"no {message} from the autopilot yet")
            elif age > self.stale_limit_s(msg_type):
                problems.append(f"no {message} for {age:.2f} s")
        slow = self._too_slow(now)
        if slow:
            problems.append(slow)
        hb_age = self.link.age_s("HEARTBEAT", now)
        if hb_age is not None and hb_age > self.heartbeat_timeout_s:
            problems.append(f"no autopilot heartbeat for {hb_age:.1f} s")
        return ("mavlink: " + "; ".join(problems)) if problems else None

    def _too_slow(self, now: float) -> str | None:
        """ATTITUDE arriving (over the last 3 s, at least 3 of them) slower than ``min_rate_hz``."""
        if self.link.count("ATTITUDE") < 3 or (self.link.age_s("ATTITUDE", now) or 0.0) > 3.0:
            return None
        hz = self.link.received_hz("ATTITUDE")
        if hz >= self.min_rate_hz:
            return None
        s = self.streams.state("ATTITUDE")
        return (f"ATTITUDE arrives at {hz:.1f} Hz (asked {s.asked_hz:g} Hz: {s.result}), under "
                f"{self.min_rate_hz:g} Hz: raise SCHED_LOOP_RATE or SRn_EXTRA1 / MAVn_EXTRA1 (docs/hardware.md)")

    def _request_streams(self) -> None:
        """Keep the streams at their rates and the EKF origin known, every 0.5 s until closed."""
        while not self._stop.is_set():
            try:
                self.streams.tick()
                self.origin.tick()
            except Exception:  # never let the requester die: the streams would stay at 1 Hz
                log.exception("mavlink stream requests failed")
            self._stop.wait(0.5)
