"""The second-order yaw model: the linear sway-yaw subsystem with the nonlinear yaw drag, from ``r``.

The simulated hull (and Fossen 2011, 7.2) turns as

    m22 v' = -d_v v - m u r,      I r' = -c u v - d_r r - d_r2 |r| r + l (T2 + a T1)

and ``v`` is not measured, so its scale cannot be found: with ``w = (c U / I) v`` (``U`` the
zig-zag's mean speed, ``q = u / U`` from the measured surge) the model the fit integrates is

    w' = -a11 w - g q r,     r' = -q w - a22 r - beta |r| r + b (T2 + a T1)
    a11 = d_v / m22,  g = m c U^2 / (m22 I),  a22 = d_r / I,  beta = d_r2 / I,  b = l / I

six parameters, all identifiable from ``r`` (Nomoto's second-order model
``K (1 + T3 s) / ((1 + T1 s)(1 + T2 s))`` plus Norrbin's ``|r| r`` term: ``T3 = 1 / a11``,
``T1 T2 = 1 / det``, ``T1 + T2 = (a11 + a22) / det``, ``det = a11 a22 - g``; ``det < 0`` is a
straight-line unstable hull, held to a bounded turn by ``beta``). The first-order Nomoto model the
controllers use follows from them exactly as from the truth (``usvdash.control.design.nomoto``):
``K = b a11 / det`` (rad/s per newton of ``T2``), ``T = (a11 + a22) / det - 1 / a11``.

Fitted by simulation error on the zig-zag and the speed step (Euler at the log's steps, as
``usvdash.identify.fit``; the slow speed step every 5th sample), started from the first-order fit
(``g = 0`` is the first-order model) and from a coupled hull.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TypeVar

import numpy as np
from scipy.optimize import least_squares

from usvdash.identify.fit import Estimate, YawFit

Segment = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]
"""``(t_s, T1_n, T2_n, r_rad_s, u_m_s)`` of one manoeuvre."""


S = TypeVar("S", bound=tuple[np.ndarray, ...])


@dataclass(frozen=True)
class MeasuredSway:
    """What the fit with the measured sway adds (``usvdash.identify.swaymeasured``)."""

    kv_1_m: Estimate
    """Quadratic sway drag over the sway inertia, ``d_vv / m22``."""
    mass_ratio: Estimate
    """``e = m / m22`` (the rigid mass over the sway inertia)."""
    c_over_i_1_m2: Estimate
    """``h = c / I``; ``g = e h U^2``."""
    delay_s: Estimate
    """Thrust delay (< 0: it leads) beyond the thrusters' known lag."""
    rms_m_s: float


@dataclass(frozen=True)
class SwayYawFit:
    """The six parameters (module docstring) with 95% half-intervals, and what follows from them."""

    b_rad_s2_n: Estimate
    a11_1_s: Estimate
    a22_1_s: Estimate
    g_1_s2: Estimate
    beta_1_rad: Estimate
    asymmetry: Estimate
    speed_m_s: float
    rms_rad_s: float
    sway: MeasuredSway | None = None
    """Set when the sway was measured and fitted (then ``g = e h U^2``)."""

    @property
    def det_1_s2(self) -> float:
        return self.a11_1_s.value * self.a22_1_s.value - self.g_1_s2.value

    @property
    def k_rad_s_n(self) -> float:
        """First-order Nomoto ``K`` at ``speed_m_s`` (``b a11 / det``)."""
        return self.b_rad_s2_n.value * self.a11_1_s.value / _nonzero(self.det_1_s2)

    @property
    def t_s(self) -> float:
        """First-order Nomoto ``T`` (``(a11 + a22) / det - 1 / a11``)."""
        a11, a22 = self.a11_1_s.value, self.a22_1_s.value
        return (a11 + a22) / _nonzero(self.det_1_s2) - 1.0 / a11

    @property
    def n_s_rad(self) -> float:
        """The steady turn's ``r + n |r| r = K T2``: ``n = beta a11 / det``."""
        return self.beta_1_rad.value * self.a11_1_s.value / _nonzero(self.det_1_s2)

    def as_first_order(self) -> YawFit:
        """The equivalent first-order ``YawFit`` (``K, T, n`` above; no intervals)."""
        return YawFit(Estimate(self.k_rad_s_n, math.nan), Estimate(self.t_s, math.nan),
                      Estimate(self.n_s_rad, math.nan), self.asymmetry, self.rms_rad_s)


def _nonzero(x: float) -> float:
    return x if abs(x) > 1e-9 else math.copysign(1e-9, x if x != 0 else 1.0)


def simulate(p: np.ndarray, seg: Segment, speed_m_s: float) -> np.ndarray:
    """``r`` of the model over one segment, from its first sample (``w`` quasi-steady there)."""
    b, a11, a22, g, beta, a = (float(x) for x in p)
    t, t1, t2, r_meas, u = seg
    tt, f1, f2 = t.tolist(), t1.tolist(), t2.tolist()
    q = (u / max(speed_m_s, 1e-3)).tolist()
    rj = float(r_meas[0])
    wj = -g * q[0] * rj / a11
    out = [rj]
    for j in range(len(tt) - 1):
        h, qj = tt[j + 1] - tt[j], q[j]
        dw = -a11 * wj - g * qj * rj
        dr = -qj * wj - a22 * rj - beta * abs(rj) * rj + b * (f2[j] + a * f1[j])
        wj += h * dw
        rj += h * dr
        if not -1e6 < rj < 1e6:
            out.extend([1e6] * (len(tt) - 1 - j))
            break
        out.append(rj)
    return np.asarray(out)


def decimated(seg: S, every: int) -> S:
    """Every ``every``-th sample (a slow segment: Euler keeps the steady states exactly)."""
    return tuple(x[::every] for x in seg)  # type: ignore[return-value]


def fit_sway_yaw(segments: list[Segment], speed_m_s: float, first: YawFit) -> SwayYawFit:
    """``b, a11, a22, g, beta, a`` from the segments, started from the first-order fit."""

    def resid(p: np.ndarray) -> np.ndarray:
        with np.errstate(all="ignore"):
            out = np.concatenate([simulate(p, seg, speed_m_s) - seg[3] for seg in segments])
        return np.nan_to_num(out, nan=1e3, posinf=1e3, neginf=-1e3)

    alpha = 1.0 / first.t_s.value if first.t_s.value != 0 else 0.7
    b0 = first.k_rad_s_n.value * alpha if first.t_s.value != 0 else 0.03
    beta0 = max(0.0, first.n_s_rad.value * alpha)
    a0 = first.asymmetry.value
    starts = [[b0, 2.0, max(alpha, 0.05), 0.0, beta0, a0],
              [b0, 1.0, max(alpha, 0.05) + 1.0, 1.5, beta0, 0.0]]
    lo = [1e-5, 1e-2, 0.0, 0.0, 0.0, -0.5]
    hi = [10.0, 50.0, 50.0, 500.0, 1e3, 0.5]
    res = None
    for x0 in starts:
        x0 = [min(max(v, lo_ + 1e-9), hi_ - 1e-9) for v, lo_, hi_ in zip(x0, lo, hi, strict=True)]
        try:
            cand = least_squares(resid, x0=x0, x_scale="jac", bounds=(lo, hi), ftol=1e-6, xtol=1e-6)
        except ValueError:
            continue
        if np.all(np.isfinite(cand.fun)) and (res is None or cand.cost < res.cost):
            res = cand
    if res is None:
        raise ValueError("the sway-yaw fit diverged from every start; is the manoeuvre too short?")
    n_obs = sum(seg[0].size for seg in segments)
    jac = np.asarray(res.jac)
    s2 = float(res.fun @ res.fun) / max(1, n_obs - jac.shape[1])
    cov = np.linalg.pinv(jac.T @ jac) * s2
    ci = 1.96 * np.sqrt(np.clip(np.diag(cov), 0.0, None))
    b, a11, a22, g, beta, a = (Estimate(float(v), float(c)) for v, c in zip(res.x, ci, strict=True))
    return SwayYawFit(b, a11, a22, g, beta, a, speed_m_s=speed_m_s,
                      rms_rad_s=float(np.sqrt(np.mean(res.fun**2))))
