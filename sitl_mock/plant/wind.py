"""Wind: mean + discrete 1-cos gusts + Dryden turbulence, one field shared by all vehicles.

- Discrete gust (MIL-F-8785C §3.7.3 shape): v(t) = V_m/2 (1 - cos(pi (t - t0) / d_m)) for
  t0 <= t <= t0 + d_m, then V_m for ``hold_s``, then the mirror-image 1-cos decay over
  ``decay_s``. The peak V_m is reached exactly at t0 + d_m.
- Dryden turbulence, MIL-F-8785C low-altitude form (h < 1000 ft, in feet):
  L_w = h, L_u = L_v = h / (0.177 + 0.000823 h)^1.2; sigma_w = 0.1 W20,
  sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4; shaping filters
  H_u = 1/(1 + (L_u/V) s), H_v,w = (1 + sqrt(3) (L/V) s)/(1 + (L/V) s)^2, discretized
  exactly (matrix exponential, Van Loan for the noise covariance) and scaled so each
  output's stationary variance is sigma^2 exactly (discrete Lyapunov equation). u is
  along the mean wind's horizontal direction (north if calm), v to its right, w down.
  The field is uniform in space: every vehicle sees the same wind (one altitude h and
  one speed V set the scales; V is the airspeed of the frozen-turbulence hypothesis,
  floored because it is ill-defined in hover).

Randomness comes from an injected np.random.Generator; turbulence advances on a fixed
grid of ``dt_s`` whatever the query times, so a seed gives the same field however often
it is sampled.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

_FT_PER_M = 1.0 / 0.3048  # exact (international foot)


@dataclass(frozen=True)
class Gust:
    """One discrete 1-cos gust."""

    start_s: float
    build_up_s: float          # d_m: time from start to peak [s]
    peak_m_s: float            # V_m [m/s]
    direction_ned: tuple[float, float, float] = (1.0, 0.0, 0.0)  # air-velocity direction (normalized)
    hold_s: float = math.inf   # time at the peak before decaying [s]
    decay_s: float | None = None  # 1-cos decay time [s]; None = build_up_s

    def __post_init__(self) -> None:
        if self.build_up_s <= 0.0:
            raise ValueError("gust build_up_s must be positive")
        if self.hold_s < 0.0 or (self.decay_s is not None and self.decay_s <= 0.0):
            raise ValueError("gust hold_s must be >= 0 and decay_s > 0")
        if np.linalg.norm(self.direction_ned) == 0.0:
            raise ValueError("gust direction must be non-zero")

    def speed_m_s(self, t_s: float) -> float:
        """Gust speed [m/s] at time t_s."""
        tau = t_s - self.start_s
        if tau <= 0.0:
            return 0.0
        if tau < self.build_up_s:
            return 0.5 * self.peak_m_s * (1.0 - math.cos(math.pi * tau / self.build_up_s))
        tau -= self.build_up_s
        if tau <= self.hold_s:
            return self.peak_m_s
        tau -= self.hold_s
        decay = self.build_up_s if self.decay_s is None else self.decay_s
        if tau >= decay:
            return 0.0
        return 0.5 * self.peak_m_s * (1.0 + math.cos(math.pi * tau / decay))

    def velocity_ned_m_s(self, t_s: float) -> np.ndarray:
        """(3,) gust air velocity [m/s] at time t_s."""
        d = np.asarray(self.direction_ned, dtype=float)
        return self.speed_m_s(t_s) * d / np.linalg.norm(d)


@dataclass(frozen=True)
class DrydenTurbulence:
    """Dryden turbulence intensity and scales (MIL-F-8785C low altitude)."""

    wind_speed_20ft_m_s: float        # W20, mean wind at 20 ft (6.1 m) [m/s]; 15 kt = light
    altitude_m: float = 10.0          # reference height for scales [m] (floored at 10 ft)
    airspeed_m_s: float = 5.0         # V for L/V; floored at min_airspeed_m_s
    min_airspeed_m_s: float = 1.0     # floor of V [m/s] (assumed; hover has V ~ 0)
    dt_s: float = 0.02                # turbulence update period [s] (bandwidth V/L << 25 Hz)

    def sigmas_m_s(self) -> np.ndarray:
        """(3,) sigma_u, sigma_v, sigma_w [m/s]."""
        h_ft = self._h_ft()
        sigma_w = 0.1 * self.wind_speed_20ft_m_s
        sigma_uv = sigma_w / (0.177 + 0.000823 * h_ft) ** 0.4
        return np.array([sigma_uv, sigma_uv, sigma_w])

    def scales_m(self) -> np.ndarray:
        """(3,) L_u, L_v, L_w [m]."""
        h_ft = self._h_ft()
        l_uv_ft = h_ft / (0.177 + 0.000823 * h_ft) ** 1.2
        return np.array([l_uv_ft, l_uv_ft, h_ft]) / _FT_PER_M

    def speed_m_s(self) -> float:
        """V used in the time scales [m/s]."""
        return max(self.airspeed_m_s, self.min_airspeed_m_s)

    def _h_ft(self) -> float:
        return min(max(self.altitude_m * _FT_PER_M, 10.0), 1000.0)


@dataclass(frozen=True)
class WindConfig:
    """Wind field: mean + gusts + optional turbulence."""

    mean_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gusts: tuple[Gust, ...] = ()
    turbulence: DrydenTurbulence | None = None


@dataclass(frozen=True)
class DiscreteShapingFilter:
    """x_{k+1} = A x_k + L n_k (n ~ N(0, I)), y = C x; stationary cov P, var(y) = sigma^2."""

    a: np.ndarray
    chol_q: np.ndarray
    c: np.ndarray
    p_stationary: np.ndarray


def _continuous_form(scale_m: float, speed: float, second_order: bool):
    t = scale_m / speed  # L / V [s]
    if not second_order:
        return np.array([[-1.0 / t]]), np.array([[1.0]]), np.array([[1.0]])
    a = np.array([[0.0, 1.0], [-1.0 / t**2, -2.0 / t]])
    b = np.array([[0.0], [1.0]])
    c = np.array([[1.0, math.sqrt(3.0) * t]]) / t**2
    return a, b, c


def shaping_filter(scale_m: float, sigma_m_s: float, speed_m_s: float, dt_s: float,
                   second_order: bool) -> DiscreteShapingFilter:
    """Exact discretization of one Dryden axis with stationary output variance sigma^2."""
    a, b, c = _continuous_form(scale_m, speed_m_s, second_order)
    n = a.shape[0]
    van_loan = np.zeros((2 * n, 2 * n))
    van_loan[:n, :n] = -a
    van_loan[:n, n:] = b @ b.T
    van_loan[n:, n:] = a.T
    e = scipy.linalg.expm(van_loan * dt_s)
    ad = e[n:, n:].T
    qd = ad @ e[:n, n:]
    qd = 0.5 * (qd + qd.T)
    p = scipy.linalg.solve_discrete_lyapunov(ad, qd)
    var = (c @ p @ c.T).item()
    scale = sigma_m_s / math.sqrt(var) if sigma_m_s > 0.0 else 0.0
    return DiscreteShapingFilter(ad, np.linalg.cholesky(qd), c * scale, p)


class WindField:
    """The shared wind of one world. ``at(t_s)`` returns the (3,) NED air velocity [m/s];
    query times must not decrease (turbulence is a random process advanced in time)."""

    def __init__(self, config: WindConfig, rng: np.random.Generator) -> None:
        self.config = config
        self._rng = rng
        self._mean = np.asarray(config.mean_ned_m_s, dtype=float)
        self._turb_steps = 0  # updates done; update k happens at t = k dt
        self._last_query_s = -math.inf
        self._turb_uvw = np.zeros(3)
        turb = config.turbulence
        if turb is not None:
            sig, scales, speed = turb.sigmas_m_s(), turb.scales_m(), turb.speed_m_s()
            filters = [shaping_filter(scales[k], sig[k], speed, turb.dt_s, second_order=k > 0)
                       for k in range(3)]
            # the three axes as one block-diagonal system (one matmul per update)
            self._a = scipy.linalg.block_diag(*[f.a for f in filters])
            self._chol_q = scipy.linalg.block_diag(*[f.chol_q for f in filters])
            self._c = scipy.linalg.block_diag(*[f.c for f in filters])
            p0 = scipy.linalg.block_diag(*[f.p_stationary for f in filters])
            self._x = np.linalg.cholesky(p0) @ rng.standard_normal(p0.shape[0])  # stationary start
            heading = math.atan2(self._mean[1], self._mean[0]) if np.hypot(*self._mean[:2]) > 0 else 0.0
            ch, sh = math.cos(heading), math.sin(heading)
            turb_to_ned = np.array([[ch, -sh, 0.0], [sh, ch, 0.0], [0.0, 0.0, 1.0]])
            self._c_ned = turb_to_ned @ self._c
            self._turb_uvw = self._c @ self._x

    def turbulence_uvw_m_s(self) -> np.ndarray:
        """(3,) current turbulence in (along-wind, cross-wind, down) axes [m/s]."""
        return self._turb_uvw.copy()

    def at(self, t_s: float) -> np.ndarray:
        """(3,) wind air velocity in NED [m/s] at sim time t_s (same for every vehicle)."""
        if t_s < self._last_query_s:
            raise ValueError(f"wind queried backwards in time: {t_s} < {self._last_query_s}")
        self._last_query_s = t_s
        wind = self._mean.copy()
        for gust in self.config.gusts:
            wind += gust.velocity_ned_m_s(t_s)
        turb = self.config.turbulence
        if turb is not None:
            due = math.floor(t_s / turb.dt_s + 1e-9)
            while self._turb_steps < due:
                self._x = self._a @ self._x + self._chol_q @ self._rng.standard_normal(self._x.shape[0])
                self._turb_steps += 1
            self._turb_uvw = self._c @ self._x
            wind += self._c_ned @ self._x
        return wind
