"""Constant-velocity Kalman filters on the target's world bearing and range.

Each channel is an independent 2-state filter ``x = [p, p']`` (white-noise acceleration model):

    F = [[1, dt], [0, 1]],   Q = q [[dt^3/3, dt^2/2], [dt^2/2, dt]],   H = [1, 0]
    predict:  x = F x,  P = F P F' + Q
    update:   y = z - H x (wrapped for the bearing),  S = H P H' + R,  K = P H' / S,
              x = x + K y,  P = (I - K H) P

The bearing is filtered in the world frame (``psi + bearing_body``), so the boat's own turns do not
look like target motion. Through missed frames the filters only predict, which is what lets
guidance coast for ``coast_s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from usvdash.types import wrap_angle


class CvKalman:
    """One constant-velocity channel, in plain floats (30 Hz x two channels; numpy would be slower)."""

    def __init__(self, accel_sigma: float, meas_sigma: float, *, angular: bool = False) -> None:
        self.q = accel_sigma**2
        self.r = meas_sigma**2
        self.angular = angular
        self.reset()

    def reset(self) -> None:
        self.initialised = False
        self.t_s = 0.0
        self.p = self.v = 0.0
        self.p11 = self.p12 = self.p22 = 0.0

    def init(self, z: float, t_s: float, v0: float = 0.0, v_sigma: float = 1.0) -> None:
        self.initialised, self.t_s = True, t_s
        self.p, self.v = z, v0
        self.p11, self.p12, self.p22 = self.r, 0.0, v_sigma**2

    def predict(self, t_s: float) -> None:
        dt = t_s - self.t_s
        if not self.initialised or dt <= 0:
            return
        self.p += self.v * dt
        if self.angular:
            self.p = wrap_angle(self.p)
        q = self.q
        p11 = self.p11 + 2 * dt * self.p12 + dt * dt * self.p22 + q * dt**3 / 3
        p12 = self.p12 + dt * self.p22 + q * dt * dt / 2
        p22 = self.p22 + q * dt
        self.p11, self.p12, self.p22, self.t_s = p11, p12, p22, t_s

    def update(self, z: float, t_s: float) -> None:
        if not self.initialised:
            self.init(z, t_s)
            return
        self.predict(t_s)
        y = wrap_angle(z - self.p) if self.angular else z - self.p
        s = self.p11 + self.r
        k1, k2 = self.p11 / s, self.p12 / s
        self.p += k1 * y
        if self.angular:
            self.p = wrap_angle(self.p)
        self.v += k2 * y
        p11, p12, p22 = self.p11, self.p12, self.p22
        self.p11 = (1 - k1) * p11
        self.p12 = (1 - k1) * p12
        self.p22 = p22 - k2 * p12

    def sigma_at(self, t_s: float) -> float:
        """One sigma of the position ``p`` predicted to ``t_s`` (``sqrt`` of ``F P F' + Q``'s first entry)."""
        dt = max(0.0, t_s - self.t_s)
        p11 = self.p11 + 2 * dt * self.p12 + dt * dt * self.p22 + self.q * dt**3 / 3
        return math.sqrt(max(p11, 0.0))

    def value_at(self, t_s: float) -> float:
        """The prediction at ``t_s`` without changing the filter."""
        p = self.p + self.v * max(0.0, t_s - self.t_s)
        return wrap_angle(p) if self.angular else p


@dataclass(frozen=True)
class TargetEstimate:
    """The filtered target: world bearing (CCW from east) and range, with their rates."""

    bearing_world_rad: float
    bearing_rate_rad_s: float
    range_m: float | None
    range_rate_m_s: float | None
    bearing_sigma_rad: float = 0.0
    """One sigma of the bearing now (the filter's own variance, grown by prediction)."""
    range_sigma_m: float | None = None


class TargetFilter:
    """World bearing + range of the target, each a CV Kalman; range may start later than bearing."""

    def __init__(
        self,
        *,
        bearing_sigma_rad: float = 0.01,
        bearing_accel_rad_s2: float = 0.2,
        range_sigma_m: float = 0.05,
        range_accel_m_s2: float = 0.5,
    ) -> None:
        self.bearing = CvKalman(bearing_accel_rad_s2, bearing_sigma_rad, angular=True)
        self.range = CvKalman(range_accel_m_s2, range_sigma_m)

    def reset(self) -> None:
        self.bearing.reset()
        self.range.reset()

    @property
    def initialised(self) -> bool:
        return self.bearing.initialised

    def update(self, t_s: float, bearing_world_rad: float | None, range_m: float | None) -> None:
        """Predict both channels to ``t_s`` and fuse whichever measurements are present."""
        if bearing_world_rad is not None and math.isfinite(bearing_world_rad):
            self.bearing.update(bearing_world_rad, t_s)
        else:
            self.bearing.predict(t_s)
        if range_m is not None and math.isfinite(range_m):
            self.range.update(range_m, t_s)
        else:
            self.range.predict(t_s)

    def estimate(self, t_s: float) -> TargetEstimate | None:
        if not self.bearing.initialised:
            return None
        has_range = self.range.initialised
        return TargetEstimate(
            bearing_world_rad=self.bearing.value_at(t_s),
            bearing_rate_rad_s=self.bearing.v,
            range_m=max(0.0, self.range.value_at(t_s)) if has_range else None,
            range_rate_m_s=self.range.v if has_range else None,
            bearing_sigma_rad=self.bearing.sigma_at(t_s),
            range_sigma_m=self.range.sigma_at(t_s) if has_range else None,
        )
