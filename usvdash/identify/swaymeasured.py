"""The sway-yaw model fitted with the measured sway speed (a DVL's water track).

With ``v`` measured, the two equations of the hull (``usvdash.identify.swayyaw``) are fitted in
their own scale, the sway equation included:

    v' = -a11 v - kv |v| v - e u r                           a11 = d_v / m22, kv = d_vv / m22, e = m / m22
    r' = -h u v - a22 r - beta |r| r + b (T2 + a T1)(t - tau)      h = c / I

nine numbers: ``a11, kv, e`` from the sway equation, ``b, a22, h, beta, a`` and the thrust's
timing ``tau`` beyond the known lag (a few ms; the simulator's thrusters step at 100 Hz, a real
boat has latency) from the yaw equation; the coupling of the linear model at the zig-zag
speed ``U`` follows as ``g = e h U^2`` (so ``K = b a11 / (a11 a22 - g)`` and ``T`` as in ``swayyaw``). Each equation is
fitted by simulation error on its own state, the other state (measured) as its input: the sway
over the measured ``u r``, the yaw over the measured ``u v`` and the thrust. That keeps each fit
one stable first-order system (an unstable hull's coupled model diverges in open loop) with few
parameters, and the sway pole and the coupling, which ``r`` alone hardly shows, come from the
sway signal. A joint fit of both residuals, each weighted by its noise level (estimated from
the log), then refines the nine numbers on the coupled model (on every segment given: the
zig-zag 10/10, the speed step and, from the simulator, the gentle zig-zag). RK4 at the log's steps (inputs
linear between samples): Euler's ``h a / 2`` bias on the poles would be a percent, which near
the stability boundary (``det -> 0``) is many percent of ``K``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from usvdash.identify.fit import Estimate, YawFit
from usvdash.identify.swayyaw import MeasuredSway, SwayYawFit

SwaySegment = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]
"""``(t_s, T1_n, T2_n, r_rad_s, u_m_s, v_m_s)`` of one manoeuvre (``v`` through the water)."""

_BIG = 1e3


def noise_level(x: np.ndarray) -> float:
    """The white-noise sigma of a smooth signal sampled fast: the MAD of its second differences."""
    d2 = np.diff(x, 2)
    if d2.size == 0:
        return 1.0
    sigma = 1.4826 * float(np.median(np.abs(d2 - np.median(d2)))) / math.sqrt(6.0)
    return max(sigma, 1e-6)


def _mid(x: list[float]) -> list[float]:
    return [0.5 * (a + b) for a, b in zip(x[:-1], x[1:], strict=True)]


def _rk4_damped(t: np.ndarray, force: np.ndarray, lin: float, quad: float, x0: float) -> np.ndarray:
    """``x' = force(t) - lin x - quad |x| x`` by RK4 at the log's steps (the force linear between
    samples); a diverging run is cut to 1e6 so the least squares sees a large, finite residual."""
    f = force.tolist()
    fm, tt = _mid(f), t.tolist()
    out = [float(x0)]
    x = float(x0)
    for k in range(len(tt) - 1):
        h = tt[k + 1] - tt[k]
        f0, f1, f2 = f[k], fm[k], f[k + 1]
        k1 = f0 - lin * x - quad * abs(x) * x
        y = x + 0.5 * h * k1
        k2 = f1 - lin * y - quad * abs(y) * y
        y = x + 0.5 * h * k2
        k3 = f1 - lin * y - quad * abs(y) * y
        y = x + h * k3
        k4 = f2 - lin * y - quad * abs(y) * y
        x += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        if not -1e6 < x < 1e6:
            out.extend([1e6] * (len(tt) - 1 - k))
            break
        out.append(x)
    return np.asarray(out)


def simulate_sway(p: np.ndarray, seg: SwaySegment, v0: float) -> np.ndarray:
    """``v`` of ``v' = -a11 v - kv |v| v - e u r`` over the measured ``u r`` (``p = a11, kv, e``)."""
    a11, kv, e = (float(x) for x in p)
    t, _, _, r, u, _ = seg
    return _rk4_damped(t, -e * u * r, a11, kv, v0)


def simulate_yaw(p: np.ndarray, seg: SwaySegment, r0: float) -> np.ndarray:
    """``r`` of ``r' = -h u v - a22 r - beta |r| r + b (T2 + a T1)(t - tau)`` over the measured
    ``u v`` and thrust (``p = b, a22, h, beta, a, tau``)."""
    b, a22, hc, beta, a, tau = (float(x) for x in p)
    t, t1, t2, _, u, v = seg
    thrust = b * (t2 + a * t1)
    if tau != 0.0:
        thrust = np.interp(t - tau, t, thrust)
    return _rk4_damped(t, thrust - hc * u * v, a22, beta, r0)


def simulate_coupled(p: np.ndarray, seg: SwaySegment, v0: float, r0: float
                     ) -> tuple[np.ndarray, np.ndarray]:
    """``v, r`` of both equations together over the measured ``u`` and thrust
    (``p = a11, kv, e, b, a22, h, beta, a``)."""
    a11, kv, e, b, a22, hc, beta, a, tau = (float(x) for x in p)
    t, t1, t2, _, u, _ = seg
    thrust = b * (t2 + a * t1)
    if tau != 0.0:
        thrust = np.interp(t - tau, t, thrust)
    f = thrust.tolist()
    uu, tt = u.tolist(), t.tolist()
    fm, um = _mid(f), _mid(uu)
    vs, rs = [float(v0)], [float(r0)]
    v, r = float(v0), float(r0)

    def d(vv: float, rr: float, uk: float, fk: float) -> tuple[float, float]:
        return (-a11 * vv - kv * abs(vv) * vv - e * uk * rr,
                fk - hc * uk * vv - a22 * rr - beta * abs(rr) * rr)

    for k in range(len(tt) - 1):
        h = tt[k + 1] - tt[k]
        dv1, dr1 = d(v, r, uu[k], f[k])
        dv2, dr2 = d(v + 0.5 * h * dv1, r + 0.5 * h * dr1, um[k], fm[k])
        dv3, dr3 = d(v + 0.5 * h * dv2, r + 0.5 * h * dr2, um[k], fm[k])
        dv4, dr4 = d(v + h * dv3, r + h * dr3, uu[k + 1], f[k + 1])
        v += h / 6.0 * (dv1 + 2.0 * dv2 + 2.0 * dv3 + dv4)
        r += h / 6.0 * (dr1 + 2.0 * dr2 + 2.0 * dr3 + dr4)
        if not (-1e6 < r < 1e6 and -1e6 < v < 1e6):
            n = len(tt) - 1 - k
            vs.extend([1e6] * n)
            rs.extend([1e6] * n)
            break
        vs.append(v)
        rs.append(r)
    return np.asarray(vs), np.asarray(rs)


def _start(x: np.ndarray) -> float:
    """The first value, less noisy: the mean of the first five samples."""
    return float(np.mean(x[:5]))


def _solve(resid: Callable[[np.ndarray], np.ndarray], x0: list[float], lo: list[float],
           hi: list[float]) -> Any:
    x0 = [min(max(v, a + 1e-9), b - 1e-9) for v, a, b in zip(x0, lo, hi, strict=True)]

    def safe(p: np.ndarray) -> np.ndarray:
        with np.errstate(all="ignore"):
            out = resid(p)
        return np.nan_to_num(out, nan=_BIG, posinf=_BIG, neginf=-_BIG)

    return least_squares(safe, x0=x0, x_scale="jac", bounds=(lo, hi), ftol=1e-8, xtol=1e-8)


def _estimates(res: Any, n_obs: int) -> tuple[list[Estimate], np.ndarray]:
    """Each parameter with its 95% half-interval (``cov = s^2 (J'J)^-1``; the residuals are
    already scaled by their noise levels), and the covariance."""
    jac, fun = np.asarray(res.jac), np.asarray(res.fun)
    s2 = float(fun @ fun) / max(1, n_obs - jac.shape[1])
    cov = np.linalg.pinv(jac.T @ jac) * s2
    ci = 1.96 * np.sqrt(np.clip(np.diag(cov), 0.0, None))
    return [Estimate(float(v), float(c)) for v, c in zip(res.x, ci, strict=True)], cov


SWAY_BOUNDS = ([1e-3, 0.0, 0.0], [50.0, 1e3, 1.0])
YAW_BOUNDS = ([1e-5, 0.0, 0.0, 0.0, -0.5, -0.1], [10.0, 50.0, 500.0, 1e3, 0.5, 0.5])


def fit_measured(segments: list[SwaySegment], speed_m_s: float, first: YawFit) -> SwayYawFit:
    """The sway-yaw model from segments with the measured sway, started from the first-order fit
    ``first`` (module docstring): the sway and the yaw equation alone, then both together."""
    v0s = [_start(s[5]) for s in segments]
    r0s = [_start(s[3]) for s in segments]

    def res_v(p: np.ndarray) -> np.ndarray:
        return np.concatenate([simulate_sway(p, s, v0) - s[5] for s, v0 in zip(segments, v0s, strict=True)])

    def res_r(p: np.ndarray) -> np.ndarray:
        return np.concatenate([simulate_yaw(p, s, r0) - s[3] for s, r0 in zip(segments, r0s, strict=True)])

    alpha = 1.0 / first.t_s.value if first.t_s.value != 0 else 0.7
    b0 = first.k_rad_s_n.value * alpha if first.t_s.value != 0 else 0.03
    beta0 = max(0.0, first.n_s_rad.value * alpha)
    sway = min((_solve(res_v, x0, *SWAY_BOUNDS) for x0 in ([0.8, 10.0, 0.4], [3.0, 0.0, 0.8])),
               key=lambda res: float(res.cost))
    yaw = _solve(res_r, [b0, 0.5, 0.0, beta0, first.asymmetry.value, 0.0], *YAW_BOUNDS)
    sig_v = noise_level(np.concatenate([s[5] for s in segments]))
    sig_r = noise_level(np.concatenate([s[3] for s in segments]))

    def res_joint(p: np.ndarray) -> np.ndarray:
        out = []
        for s, v0, r0 in zip(segments, v0s, r0s, strict=True):
            vs, rs = simulate_coupled(p, s, v0, r0)
            out += [(vs - s[5]) / sig_v, (rs - s[3]) / sig_r]
        return np.concatenate(out)

    joint = _solve(res_joint, [*sway.x, *yaw.x], SWAY_BOUNDS[0] + YAW_BOUNDS[0],
                   SWAY_BOUNDS[1] + YAW_BOUNDS[1])
    n_obs = 2 * sum(s[0].size for s in segments)
    est, cov = _estimates(joint, n_obs)
    a11, kv, e, b, a22, hc, beta, a, tau = est
    u2 = speed_m_s * speed_m_s
    g = e.value * hc.value * u2
    grad = np.zeros(len(est))
    grad[2], grad[5] = hc.value * u2, e.value * u2
    g_ci = 1.96 * math.sqrt(max(0.0, float(grad @ cov @ grad)))
    fun = np.asarray(joint.fun)
    sway_part = np.concatenate([np.arange(o, o + s[0].size) for o, s in zip(
        np.cumsum([0] + [2 * s[0].size for s in segments[:-1]]), segments, strict=True)])
    yaw_part = np.setdiff1d(np.arange(fun.size), sway_part)
    return SwayYawFit(
        b, a11, a22, Estimate(g, g_ci), beta, a, speed_m_s=speed_m_s,
        rms_rad_s=float(np.sqrt(np.mean(fun[yaw_part] ** 2)) * sig_r),
        sway=MeasuredSway(kv, e, hc, tau, rms_m_s=float(np.sqrt(np.mean(fun[sway_part] ** 2)) * sig_v)))
