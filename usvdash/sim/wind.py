"""Wind: a mean vector plus first-order Gauss-Markov gusts, and the quadratic force they make.

Gusts (VRX practice, time constant ``tau`` ~2 s), discretised exactly per horizontal axis:

    g[k+1] = g[k] exp(-dt/tau) + sigma sqrt(1 - exp(-2 dt/tau)) n[k],   n ~ N(0, 1)

so the stationary standard deviation is ``sigma``. Force on the hull (Fossen/Blendermann,
simplified to constant coefficients) from the relative wind ``V_r = V_wind - V_boat`` in body axes:

    X = 1/2 rho C_x A_front |V_r| V_rx,   Y = 1/2 rho C_y A_side |V_r| V_ry,
    N = 1/2 rho C_n A_side L |V_r| V_ry

The paper's wind [1.5, -5.0, 0] m/s gives about 5 N of side force on the reference boat.
"""

from __future__ import annotations

import math

import numpy as np

from usvdash.config import VehicleSettings, WindSettings


class Gusts:
    """Gauss-Markov gust vector (world x, y); normals drawn in seeded batches for speed."""

    _BATCH = 4096

    def __init__(self, sigma_m_s: float, tau_s: float, rng: np.random.Generator) -> None:
        self.sigma_m_s, self.tau_s = sigma_m_s, tau_s
        self._rng = rng
        self._buf: list[float] = []
        self._i = 0
        self.gx = self.gy = 0.0
        self._dt = -1.0
        self._a = self._b = 0.0

    def _normal(self) -> float:
        if self._i >= len(self._buf):
            self._buf = self._rng.standard_normal(self._BATCH).tolist()
            self._i = 0
        self._i += 1
        return self._buf[self._i - 1]

    def step(self, dt_s: float) -> None:
        if self.sigma_m_s <= 0.0:
            self.gx = self.gy = 0.0
            return
        if dt_s != self._dt:
            self._dt = dt_s
            self._a = math.exp(-dt_s / self.tau_s)
            self._b = math.sqrt(1.0 - self._a * self._a)
        s = self.sigma_m_s * self._b
        self.gx = self._a * self.gx + s * self._normal()
        self.gy = self._a * self.gy + s * self._normal()


class WindModel:
    """Mean wind + gusts; ``force_body`` gives (X_n, Y_n, N_n_m) on the hull."""

    def __init__(self, wind: WindSettings, vehicle: VehicleSettings, rng: np.random.Generator) -> None:
        self.mean_x, self.mean_y = float(wind.mean_m_s[0]), float(wind.mean_m_s[1])
        self.rho = wind.air_density_kg_m3
        self.gusts = Gusts(wind.gust_sigma_m_s, wind.gust_tau_s, rng)
        half_rho = 0.5 * self.rho
        self._kx = half_rho * vehicle.wind_cx * vehicle.windage_front_m2
        self._ky = half_rho * vehicle.wind_cy * vehicle.windage_side_m2
        self._kn = half_rho * vehicle.wind_cn * vehicle.windage_side_m2 * vehicle.length_m

    def velocity_m_s(self) -> tuple[float, float]:
        """Current wind over the world (mean + gust), x east, y north."""
        return self.mean_x + self.gusts.gx, self.mean_y + self.gusts.gy

    def force_body(self, psi_rad: float, u_m_s: float, v_m_s: float) -> tuple[float, float, float]:
        wx, wy = self.velocity_m_s()
        c, s = math.cos(psi_rad), math.sin(psi_rad)
        rx = wx * c + wy * s - u_m_s
        ry = -wx * s + wy * c - v_m_s
        vr = math.hypot(rx, ry)
        return self._kx * vr * rx, self._ky * vr * ry, self._kn * vr * ry
