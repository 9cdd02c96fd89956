"""Least-squares fits of the surge and yaw models from a manoeuvre's time series.

Surge (speed step, ``T1 = T_L + T_R``, ``u`` through the water when known):

    m u' = T1 - d1 u - d2 |u| u

Yaw (zig-zag, plus the speed step for the asymmetry), Nomoto's first-order model with the
nonlinear (Norrbin-type) term of the second-order model's steady-turn curve, and the thrust
mismatch ``a`` (``T_R (1 + a) - T_L (1 - a) = T2 + a T1``):

    T r' + r + n |r| r = K (T2 + a T1)

The commands are first passed through the thrusters' known first-order lag (``lagged``). Both are
fitted by simulation error (the model integrated over the recorded inputs, with forward
Euler at the log's own steps, compared with the measured ``u`` or ``r``) with
``scipy.optimize.least_squares``; that is unbiased under measurement noise, where an
equation-error fit on a differentiated ``r'`` is not. 95% intervals are ``1.96 sigma`` with
``cov = s^2 (J' J)^-1`` at the optimum; the residuals of a simulation-error fit are correlated,
so these intervals are optimistic (Ljung 1999, *System Identification*, ch. 9).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares


@dataclass(frozen=True)
class Estimate:
    """A fitted parameter with its 95% half-interval."""

    value: float
    ci95: float


@dataclass(frozen=True)
class SurgeFit:
    m_kg: Estimate
    d1_n_s_m: Estimate
    d2_n_s2_m2: Estimate
    rms_m_s: float


@dataclass(frozen=True)
class YawFit:
    k_rad_s_n: Estimate
    t_s: Estimate
    n_s_rad: Estimate
    asymmetry: Estimate
    rms_rad_s: float


def lagged(t_s: np.ndarray, command: np.ndarray, lag_s: float) -> np.ndarray:
    """The thrust a first-order thruster lag ``lag_s`` makes of a command series (exact ZOH)."""
    if lag_s <= 0:
        return command.astype(float)
    out = np.empty(command.size)
    out[0] = command[0]
    for k in range(command.size - 1):
        a = 1.0 - math.exp(-(t_s[k + 1] - t_s[k]) / lag_s)
        out[k + 1] = out[k] + a * (command[k] - out[k])
    return out


def _ci(res: object, n_obs: int) -> np.ndarray:
    jac = np.asarray(res.jac)  # type: ignore[attr-defined]
    fun = np.asarray(res.fun)  # type: ignore[attr-defined]
    dof = max(1, n_obs - jac.shape[1])
    s2 = float(fun @ fun) / dof
    try:
        cov = np.linalg.inv(jac.T @ jac) * s2
        return 1.96 * np.sqrt(np.clip(np.diag(cov), 0.0, None))
    except np.linalg.LinAlgError:
        return np.full(jac.shape[1], math.inf)


def _simulate_surge(p: np.ndarray, t: np.ndarray, t1: np.ndarray, u0: float,
                    vr: np.ndarray | None = None, rigid_fraction: float = 0.0) -> np.ndarray:
    m, d1, d2 = (float(x) for x in p)
    tt = t.tolist()
    f1 = (t1 if vr is None else t1 + rigid_fraction * m * vr).tolist()
    out = [float(u0)]
    uk = float(u0)
    for k in range(len(tt) - 1):
        uk = uk + (tt[k + 1] - tt[k]) * (f1[k] - d1 * uk - d2 * abs(uk) * uk) / m
        if not -1e6 < uk < 1e6:
            out.extend([1e6] * (len(tt) - 1 - k))
            break
        out.append(uk)
    return np.asarray(out)


def fit_surge(t_s: np.ndarray, t1_n: np.ndarray, u_m_s: np.ndarray,
              vr_m2_s2: np.ndarray | None = None, rigid_fraction: float = 0.0) -> SurgeFit:
    """``m, d1, d2`` of ``m u' = T1 - d1 u - d2 |u| u`` from one speed step (or more).

    With the measured ``v r`` (``vr_m2_s2``, a DVL's sway), the model has the centripetal term
    ``+ m_rigid v r`` too, ``m_rigid = rigid_fraction m`` (the prior's ratio: fitted freely it
    trades against the drag): a straight-line unstable hull turns and skids during the step,
    and without the term that force would be read as drag.
    """
    u0 = float(u_m_s[0])

    def resid(p: np.ndarray) -> np.ndarray:
        with np.errstate(all="ignore"):
            out = _simulate_surge(p, t_s, t1_n, u0, vr_m2_s2, rigid_fraction) - u_m_s
        return np.nan_to_num(out, nan=1e3, posinf=1e3, neginf=-1e3)

    res = least_squares(resid, x0=[40.0, 15.0, 5.0], bounds=([1.0, 0.0, 0.0], [1e4, 1e4, 1e4]),
                        x_scale="jac")
    ci = _ci(res, t_s.size)
    m, d1, d2 = (Estimate(float(v), float(c)) for v, c in zip(res.x, ci, strict=True))
    return SurgeFit(m, d1, d2, rms_m_s=float(np.sqrt(np.mean(res.fun**2))))


def _simulate_yaw(p: np.ndarray, t: np.ndarray, t1: np.ndarray, t2: np.ndarray,
                  r0: float) -> np.ndarray:
    b, alpha, beta, a = (float(x) for x in p)
    tt, f1, f2 = t.tolist(), t1.tolist(), t2.tolist()
    out = [float(r0)]
    rj = float(r0)
    for j in range(len(tt) - 1):
        rj = rj + (tt[j + 1] - tt[j]) * (b * (f2[j] + a * f1[j]) - alpha * rj - beta * abs(rj) * rj)
        if not -1e6 < rj < 1e6:  # diverged: the rest is as bad
            out.extend([1e6] * (len(tt) - 1 - j))
            break
        out.append(rj)
    return np.asarray(out)


def fit_yaw(segments: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]) -> YawFit:
    """``K, T, n, a`` from one or more ``(t_s, T1_n, T2_n, r_rad_s)`` segments (a zig-zag, a step).

    Fitted as ``r' = b (T2 + a T1) - alpha r - beta |r| r`` (well scaled whatever the hull), then
    ``K = b / alpha``, ``T = 1 / alpha``, ``n = beta / alpha``; ``alpha < 0`` (``K, T < 0``) is a
    straight-line unstable hull, kept bounded by ``beta``. Intervals by the delta method.
    """

    def resid(p: np.ndarray) -> np.ndarray:
        with np.errstate(all="ignore"):  # a diverging trial point: a large, finite residual
            out = np.concatenate([_simulate_yaw(p, t, t1, t2, float(r[0])) - r
                                  for t, t1, t2, r in segments])
        return np.nan_to_num(out, nan=1e3, posinf=1e3, neginf=-1e3)

    res = None
    for x0 in ([0.03, 0.7, 7.0, 0.0], [0.03, 0.1, 1.0, 0.0], [0.03, -0.3, 10.0, 0.0]):
        try:
            cand = least_squares(resid, x0=x0, x_scale="jac",
                                 bounds=([1e-5, -5.0, 0.0, -0.5], [10.0, 50.0, 1e3, 0.5]))
        except ValueError:
            continue
        if np.all(np.isfinite(cand.fun)) and (res is None or cand.cost < res.cost):
            res = cand
    if res is None:
        raise ValueError("the yaw fit diverged from every start; is the manoeuvre too short?")
    n_obs = sum(seg[0].size for seg in segments)
    b, alpha, beta, a = (float(v) for v in res.x)
    jac = np.asarray(res.jac)
    dof = max(1, n_obs - jac.shape[1])
    s2 = float(res.fun @ res.fun) / dof
    cov = np.linalg.pinv(jac.T @ jac) * s2
    # Delta method: gradients of K = b/alpha, T = 1/alpha, n = beta/alpha, a.
    grads = {
        "k": np.array([1.0 / alpha, -b / alpha**2, 0.0, 0.0]),
        "t": np.array([0.0, -1.0 / alpha**2, 0.0, 0.0]),
        "n": np.array([0.0, -beta / alpha**2, 1.0 / alpha, 0.0]),
        "a": np.array([0.0, 0.0, 0.0, 1.0]),
    }
    ci = {k: 1.96 * math.sqrt(max(0.0, float(g @ cov @ g))) for k, g in grads.items()}
    return YawFit(Estimate(b / alpha, ci["k"]), Estimate(1.0 / alpha, ci["t"]),
                  Estimate(beta / alpha, ci["n"]), Estimate(a, ci["a"]),
                  rms_rad_s=float(np.sqrt(np.mean(res.fun**2))))
