"""Pierson-Moskowitz wave field (VRX/MBZIRC style) and the hull's heave/roll/pitch response.

Three components at ``w_n = w_p 1.1^n`` (n = -1, 0, 1), directions ``mean + 0.4 n`` rad, with

    S(w) = a g^2 / w^5 exp(-5/4 (w_p / w)^4),   a = 0.0081,   A_n = gain sqrt(2 S(w_n) dw_n)
    eta(x, y, t) = sum_n A_n cos(k_n (d_n . p) - w_n t + phi_n),   k_n = w_n^2 / g (deep water)

Such waves tilt a small boat by only 1-2 degrees, so roll and pitch follow the local slope
through a 2nd-order filter (natural period ~1 s, damping ~0.2), scaled by a severity factor:

    theta'' + 2 zeta w0 theta' + w0^2 theta = w0^2 severity slope
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from usvdash.config import SeaSettings

G_M_S2 = 9.81
PM_ALPHA = 0.0081


@dataclass(frozen=True)
class SeaState:
    """A named sea: PM gain and peak period (MBZIRC: state 1 = gain 0.3, state 2 = gain 0.5)."""

    gain: float
    period_s: float
    description: str


SEA_STATES: dict[str, SeaState] = {
    "calm": SeaState(0.1, 3.0, "ripples, almost flat"),
    "moderate": SeaState(0.5, 5.0, "MBZIRC sea state 2 (gain 0.5, period 5 s)"),
    "rough": SeaState(1.5, 7.0, "long swell, visible roll and pitch"),
}


def pm_spectrum(w_rad_s: float, wp_rad_s: float) -> float:
    """Pierson-Moskowitz spectral density ``S(w)`` in m^2 s."""
    return PM_ALPHA * G_M_S2**2 / w_rad_s**5 * math.exp(-1.25 * (wp_rad_s / w_rad_s) ** 4)


class WaveField:
    """The 3-component PM field: elevation and slope anywhere (floats; called every step)."""

    def __init__(self, gain: float, period_s: float, direction_rad: float, phases: tuple[float, ...]) -> None:
        wp = 2.0 * math.pi / period_s
        self.gain, self.period_s = gain, period_s
        self.components: list[tuple[float, float, float, float, float, float]] = []
        for i, n in enumerate((-1, 0, 1)):
            w = wp * 1.1**n
            dw = wp * (1.1 ** (n + 0.5) - 1.1 ** (n - 0.5))
            amp = gain * math.sqrt(2.0 * pm_spectrum(w, wp) * dw)
            k = w * w / G_M_S2
            th = direction_rad + 0.4 * n
            self.components.append((amp, k * math.cos(th), k * math.sin(th), w, phases[i], k))

    @classmethod
    def from_settings(cls, sea: SeaSettings, phases: tuple[float, ...]) -> WaveField:
        spec = SEA_STATES[sea.state]
        gain = spec.gain if sea.gain is None else sea.gain
        period = spec.period_s if sea.period_s is None else sea.period_s
        return cls(gain, period, sea.wave_direction_rad, phases)

    def elevation_slope(self, x_m: float, y_m: float, t_s: float) -> tuple[float, float, float]:
        """``(eta_m, d eta/dx, d eta/dy)`` at a world point."""
        eta = sx = sy = 0.0
        for amp, kx, ky, w, ph, _ in self.components:
            arg = kx * x_m + ky * y_m - w * t_s + ph
            eta += amp * math.cos(arg)
            s = -amp * math.sin(arg)
            sx += s * kx
            sy += s * ky
        return eta, sx, sy

    @property
    def amplitude_m(self) -> float:
        """Sum of component amplitudes: the highest crest the field can make."""
        return sum(c[0] for c in self.components)


class HullMotion:
    """Heave, roll and pitch of a hull riding the field (2nd-order filters on the slope)."""

    def __init__(self, sea: SeaSettings) -> None:
        self.severity = sea.severity
        self.w0 = 2.0 * math.pi / sea.roll_period_s
        self.zeta = sea.roll_damping
        self.reset()

    def reset(self) -> None:
        self.heave_m = 0.0
        self.roll_rad = self.roll_rate = 0.0
        self.pitch_rad = self.pitch_rate = 0.0

    def step(self, field: WaveField, x_m: float, y_m: float, psi_rad: float, t_s: float, dt_s: float) -> None:
        """Semi-implicit Euler of both filters; heave follows the elevation with the same filter."""
        eta, sx, sy = field.elevation_slope(x_m, y_m, t_s)
        c, s = math.cos(psi_rad), math.sin(psi_rad)
        slope_fwd = sx * c + sy * s  # rise along the bow
        slope_left = -sx * s + sy * c  # rise to port
        w0, z = self.w0, self.zeta
        # Bow up on a rising slope ahead means nose-up pitch; in ZYX angles nose-up is negative.
        pitch_ref = -math.atan(slope_fwd) * self.severity
        roll_ref = math.atan(slope_left) * self.severity  # port side up = positive roll
        self.pitch_rate += dt_s * (w0 * w0 * (pitch_ref - self.pitch_rad) - 2 * z * w0 * self.pitch_rate)
        self.pitch_rad += dt_s * self.pitch_rate
        self.roll_rate += dt_s * (w0 * w0 * (roll_ref - self.roll_rad) - 2 * z * w0 * self.roll_rate)
        self.roll_rad += dt_s * self.roll_rate
        self.heave_m += dt_s * 4.0 * (eta - self.heave_m)
