"""Heading from the compass and the gyro together: a complementary filter with a gyro-bias estimate.

The IMU's heading is unbiased but noisy from sample to sample; the gyro is smooth but biased.
Integrating the gyro and pulling the sum towards the heading reading,

    psi_hat' = (r - b_hat) + 2 w (psi - psi_hat),     b_hat' = -w^2 (psi - psi_hat)

(a critically damped second-order loop; ``e = psi - psi_hat`` wrapped), follows every turn without
lag (the gyro carries it) and averages the heading noise over ``~1 / w``. ``b_hat`` removes the
gyro's constant bias, so no steady offset is left. For white heading noise ``sigma_psi`` and white
gyro noise ``sigma_r``, sampled at the same rate, the estimate's own optimum is
``w = sigma_r / sigma_psi`` (the two noise densities cross there; Brown & Hwang 2012,
*Introduction to Random Signals and Applied Kalman Filtering*, 8.2). What reaches the hull is
different: guidance and the controller each run one (on different readings), the heading loop
follows their low-frequency disagreement fully and filters the white noise itself, so a lower
``w`` pays. ``heading_filter_rad_s`` takes half the optimum, ``w = 0.5 sigma_r / sigma_psi``,
0.2 rad/s for the simulated IMU (0.002 rad/s, 0.005 rad); measured on the line trial in calm
water (docs/control.md), the heading IAE was lowest there (w 0.1 / 0.15 / 0.2 / 0.3 / 0.4 rad/s:
PID 0.114 / 0.100 / 0.096 / 0.101 / 0.107 rad s).

Both guidance (the setpoint ``psi_d = psi_hat + bearing``) and the controllers (the heading they
regulate) use it, so the compass noise no longer enters the heading error twice, raw.
"""

from __future__ import annotations

import math

from usvdash.types import wrap_angle

DEFAULT_HEADING_NOISE_RAD = 0.005
"""The simulated IMU's heading noise (``sim.imu.yaw_noise_rad``), per reading."""
DEFAULT_GYRO_NOISE_RAD_S = 0.002
"""The simulated IMU's yaw-rate noise (``sim.imu.yaw_rate_noise_rad_s``), per reading."""


def heading_filter_rad_s(heading_noise_rad: float = DEFAULT_HEADING_NOISE_RAD,
                         gyro_noise_rad_s: float = DEFAULT_GYRO_NOISE_RAD_S) -> float:
    """``w = 0.5 sigma_r / sigma_psi``, in 0.05..5 rad/s (no heading noise: 5, nearly raw)."""
    if heading_noise_rad <= 0:
        return 5.0
    return min(5.0, max(0.05, 0.5 * gyro_noise_rad_s / heading_noise_rad))


class HeadingFilter:
    """``update(psi, r, dt_s) -> (psi_hat, r - b_hat)``; ``w <= 0`` passes the readings through."""

    MAX_GAP_S = 1.0
    """A longer gap between readings restarts the filter from the reading."""
    JUMP_RAD = 0.1
    """A reading this far from the prediction (20 sigma of the simulated compass) is a new heading
    (a compass re-initialised, a reading from another source), not noise: restart from it."""

    def __init__(self, w_rad_s: float) -> None:
        self.w_rad_s = float(w_rad_s)
        self.reset()

    def reset(self) -> None:
        self.psi_hat_rad: float | None = None
        self.bias_rad_s = 0.0
        self._r_prev = 0.0

    def update(self, psi_rad: float, r_rad_s: float, dt_s: float) -> tuple[float, float]:
        w = self.w_rad_s
        if w <= 0.0:
            return psi_rad, r_rad_s
        r_prev, self._r_prev = self._r_prev, r_rad_s
        if self.psi_hat_rad is None or not 0.0 <= dt_s <= self.MAX_GAP_S:
            self.psi_hat_rad = psi_rad
            return psi_rad, r_rad_s - self.bias_rad_s
        # Trapezoid: the heading moved by the mean of the two rates (Euler would lead by dt/2).
        predicted = self.psi_hat_rad + (0.5 * (r_prev + r_rad_s) - self.bias_rad_s) * dt_s
        e = wrap_angle(psi_rad - predicted)
        if abs(e) > self.JUMP_RAD:
            self.psi_hat_rad = psi_rad
            return psi_rad, r_rad_s - self.bias_rad_s
        k1 = min(0.5, 2.0 * w * dt_s)
        self.psi_hat_rad = wrap_angle(predicted + k1 * e)
        self.bias_rad_s -= min(0.25, w * w * dt_s) * e
        if not math.isfinite(self.psi_hat_rad + self.bias_rad_s):
            self.reset()
            return psi_rad, r_rad_s
        return self.psi_hat_rad, r_rad_s - self.bias_rad_s
