"""The online learner: training pairs from the estimate at ~10 Hz, refits off the control path.

What a quadrotor behind PX4's attitude loop can observe (issue: the paper's six outputs):

- Force residuals (outputs 3-5, m/s^2, body FRD) are observed directly: the accelerometer
  measures the specific force f of every non-gravity force, so
      y_lin = f_meas - (0, 0, -T_cmd / m),
  T_cmd the collective thrust we asked for (through the model mass and MPC_THR_HOVER),
  which the rotors deliver along body -z whatever attitude the vehicle has reached. This
  is companion.core.control.gp_target for the linear block (R^T(a_ned - g e3) = v_dot -
  v x Omega - R^T g e3) with u the thrust applied. It holds a disturbance force, drag, a
  wrong mass or hover throttle. Measuring it against the commanded *attitude* instead
  would add the attitude loop's lag, which the compensation itself excites (each change of
  the mean tilts the vehicle): that closed a feedback loop that drove the mean away within
  seconds of switching compensation on. The law subtracts mu from its demand.
- Torque residuals (outputs 0-2, rad/s^2) are not observed: PX4 owns the torques. What a
  torque disturbance leaves visible is the attitude tracking error e = (R_sp^T R - R^T
  R_sp)^vee / 2 it causes against the setpoint we sent. Through PX4's attitude loop
  (proportional gain w_att = MC_ROLL_P) that error corresponds to an angular acceleration
  y_rot = w_att^2 e, which is what is learned. It can be compensated through the attitude
  setpoint (pre-rotated by -mu_rot / w_att^2, ``compensate_rotation``), off by default:
  the tracking error is mostly the loop's lag in manoeuvres, not a torque, and PX4's
  rate-loop integrator removes a steady torque by itself within about a second, so the
  rotational outputs see transients; they are logged with sigma and the bound like the
  others.

Both targets are averaged over the sample period (1 / sample_hz), as are the inputs' times,
which filters the 50 Hz noise and the one-tick setpoint lag.

Refits (hyperparameters by marginal likelihood) run in a worker thread on a snapshot of
the window; the control tick never waits for them. The fitted model is installed at the
first tick after the fit finished, with the points added meanwhile replayed into it
(a few window updates, O(n^2) each). With ``sync_refit`` (reproducible lockstep runs) the
install happens at a fixed vehicle time, ``install_delay_s`` after the snapshot, waiting
for the worker if it is not done yet: the vehicle clock is stopped in lockstep, so the
wait costs wall time only.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import numpy as np

from companion.core.gp import GPConfig, GPError, SlidingWindowGP, embed_state


@dataclass(frozen=True)
class LearnerConfig:
    """Online GP settings (mission ``controller.gp`` keys via companion.config)."""

    learn: bool = False  # collect training pairs and fit
    switch_on_s: float | None = None  # mission time compensation starts; -inf from the start; None never
    window_n: int = 250  # paper section V: n = 250
    sample_hz: float = 10.0  # PAPER_NOTES 14: ~10 Hz -> the window spans ~25 s
    ard: bool = False  # the paper's kernel is isotropic
    confidence_delta: float = 0.95  # Lemma 1's delta
    refit_period_s: float = 5.0  # vehicle time between hyperparameter refits
    attitude_p_1_s: float = 6.5  # PX4 MC_ROLL_P default; maps attitude error to angular acceleration
    sync_refit: bool = False
    compensate_rotation: bool = False  # pre-rotate the attitude setpoint by -mu_rot / w_att^2 (module docstring)
    fit_restarts: int = 0  # random optimizer starts beyond the current and the initial hyperparameters
    fit_max_iter: int = 60  # L-BFGS-B iterations per start; a warm start converges in far fewer
    install_delay_s: float = 1.0  # vehicle time from snapshot to install with sync_refit

    def __post_init__(self) -> None:
        if self.window_n < 2 or self.sample_hz <= 0 or self.refit_period_s <= 0:
            raise ValueError("need window_n >= 2, sample_hz > 0, refit_period_s > 0")
        if not 0.0 < self.confidence_delta < 1.0:
            raise ValueError("confidence_delta must be in (0, 1)")


@dataclass(frozen=True)
class Prediction:
    """GP output at the current state: mean and latent std (6,), rad/s^2 x3, m/s^2 x3."""

    mean: np.ndarray
    std: np.ndarray
    bound_cg: float  # Lemma 1's Delta-bar with the Chowdhury-Gopalan beta (nan before a fit)
    bound_printed: float  # the same with the printed (vacuous) beta


class Learner:
    """Window of training pairs, predictions for the law, refits in a worker thread."""

    def __init__(self, config: LearnerConfig) -> None:
        self.cfg = config
        # in flight a refit starts from the installed hyperparameters (the window slid by a
        # fifth since): two starts instead of the offline default's six
        self._gp_cfg = GPConfig(window_size=config.window_n, ard=config.ard, n_restarts=config.fit_restarts,
                                max_optimizer_iter=config.fit_max_iter)
        self.gp = SlidingWindowGP(self._gp_cfg)
        self._acc_t0: float | None = None
        self._acc = np.zeros(6)
        self._acc_n = 0
        self._since_snapshot: list[tuple[np.ndarray, np.ndarray]] = []
        self._worker: threading.Thread | None = None
        self._result: SlidingWindowGP | None = None
        self._snapshot_t: float | None = None
        self._last_refit_t: float | None = None
        self.fits = 0
        self.rejected_points = 0
        self.fit_failures = 0
        self._bound = (math.nan, math.nan)

    @staticmethod
    def features(R_ned_frd: np.ndarray, pos_ned_m: np.ndarray, omega_frd: np.ndarray, vel_ned_m_s: np.ndarray) -> np.ndarray:
        """GP input p = (R, q, Omega, v) embedded (companion.core.gp.embed_state), v in body FRD."""
        return embed_state(R_ned_frd, pos_ned_m, omega_frd, R_ned_frd.T @ vel_ned_m_s)

    def compensating(self, t_mission_s: float | None) -> bool:
        """True when the law should subtract the GP mean at mission time ``t_mission_s``."""
        on = self.cfg.switch_on_s
        if on is None or self.gp.n_points == 0:
            return False
        if on == -math.inf:
            return True
        return t_mission_s is not None and t_mission_s >= on

    def observe(self, t_s: float, x: np.ndarray, f_meas_frd: np.ndarray, a_cmd_frd: np.ndarray,
                att_err_frd_rad: np.ndarray) -> None:
        """One control tick's residual; every 1/sample_hz the mean becomes a training pair."""
        if not self.cfg.learn:
            return
        y = np.concatenate([self.cfg.attitude_p_1_s**2 * np.asarray(att_err_frd_rad),
                            np.asarray(f_meas_frd) - np.asarray(a_cmd_frd)])
        if not np.all(np.isfinite(y)) or not np.all(np.isfinite(x)):
            self.rejected_points += 1
            return
        if self._acc_t0 is None:
            self._acc_t0 = t_s
        self._acc += y
        self._acc_n += 1
        if t_s - self._acc_t0 >= 1.0 / self.cfg.sample_hz - 1e-9:
            y_mean = self._acc / self._acc_n
            self._acc[:] = 0.0
            self._acc_n = 0
            self._acc_t0 = None
            self._add(x, y_mean)
        self._poll(t_s)

    def _add(self, x: np.ndarray, y: np.ndarray) -> None:
        try:
            self.gp.add(x, y)
        except GPError:
            self.rejected_points += 1
            return
        if self._worker is not None:
            self._since_snapshot.append((x, y))

    def predict(self, x: np.ndarray) -> Prediction:
        mean, var = self.gp.predict(x)
        return Prediction(mean=mean, std=np.sqrt(var), bound_cg=self._bound[0], bound_printed=self._bound[1])

    # ----------------------------------------------------------------- refits
    def _poll(self, t_s: float) -> None:
        cfg = self.cfg
        if self._worker is not None:
            due = self._snapshot_t is not None and t_s - self._snapshot_t >= cfg.install_delay_s
            if cfg.sync_refit and due:
                self._worker.join()
            if not self._worker.is_alive():
                self._install()
            return
        if self.gp.n_points < self._gp_cfg.min_points_for_fit:
            return
        if self._last_refit_t is None or t_s - self._last_refit_t >= cfg.refit_period_s:
            self._last_refit_t = t_s
            self._snapshot_t = t_s
            x, y = self.gp.x_embedded.copy(), self.gp.y.copy()
            self._since_snapshot = []
            self._result = None
            self._worker = threading.Thread(target=self._fit, args=(x, y), daemon=True, name="gp-refit")
            self._worker.start()

    def _fit(self, x: np.ndarray, y: np.ndarray) -> None:
        """Worker: a fresh model on the snapshot, fitted (no shared state touched)."""
        try:
            g = SlidingWindowGP(self._gp_cfg)
            for xi, yi in zip(x, y):
                g.add(xi, yi)
            g.set_hyperparameters(self.gp.hyperparameters)
            g.fit_hyperparameters()
            self._result = g
        except (GPError, ValueError, np.linalg.LinAlgError):
            self._result = None

    def _install(self) -> None:
        self._worker = None
        g = self._result
        self._result = None
        if g is None:
            self.fit_failures += 1
            return
        for x, y in self._since_snapshot:
            try:
                g.add(x, y)
            except GPError:
                self.rejected_points += 1
        self._since_snapshot = []
        self.gp = g
        self.fits += 1
        try:
            rep = g.bound(self.cfg.confidence_delta, g.x_embedded[-1])
            self._bound = (float(rep.delta_bar_cg), float(rep.delta_bar_printed))
        except GPError:
            self._bound = (math.nan, math.nan)

    def close(self) -> None:
        if self._worker is not None:
            self._worker.join(timeout=5.0)
