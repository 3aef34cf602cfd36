"""GP-compensated control on a fully actuated SE(3) agent with an unknown wrench.

Reference: the paper's §IV claim (GP compensation removes the disturbance's effect) and
DESIGN §4's learning loop, checked in closed loop. The plant is written here, apart from
companion.core.control, with its own Newton–Euler terms, so a sign error cannot hide on
both sides: body frame FRD, NED world, J Ω̇ = JΩ × Ω + τ, m v̇ = m v × Ω + f, Ṙ = RΩ̂,
q̇ = Rv, gravity along +z (down). The unknown wrench is a drag in a steady wind (depends on
R and v) plus the torque of a centre-of-gravity offset (depends on R) and a constant yaw
torque. The law is companion.core.control.control_law; the GP learns its target
control.gp_target from ξ̇ with IMU-like noise, sampled at 10 Hz into the 250-point window
(PAPER_NOTES 14), and compensation switches on at t_on as in the paper (at 80 s there).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.core import control, navfn
from companion.core.gp import GPConfig, SlidingWindowGP, embed_state
from companion.units import G0_M_S2

J_KG_M2 = np.diag(control.ControlParams().inertia_kg_m2)  # paper §V airframe
J_INV = np.linalg.inv(J_KG_M2)
MASS_KG = control.ControlParams().mass_kg
WIND_NED_M_S = np.array([3.0, -1.5, 0.0])  # steady wind, within the paper's "gusts up to 5 m/s"
DRAG_N_S_M = 0.4  # linear drag coefficient of a ~1.3 kg quadrotor, order of RotorPy's values
CG_OFFSET_FRD_M = np.array([0.004, -0.003, 0.0])  # CG offset: torque r x (m g) ~ 0.06 N m
YAW_TORQUE_NM = 0.01
XI_DOT_NOISE = np.array([0.3, 0.3, 0.3, 0.1, 0.1, 0.1])  # rad/s², m/s²: filtered gyro diff / IMU
DT_S = 0.02  # 50 Hz control tick (DESIGN §2)
SUBSTEPS = 4  # plant integration substeps per tick (5 ms, ≪ the 1/15 s attitude time constant)
SAMPLE_EVERY = 5  # ticks per GP sample: 10 Hz (PAPER_NOTES 14)
T_ON_S = 30.0  # compensation on (window full at 25 s)
T_END_S = 60.0
T_EVAL_S = 40.0  # RMS over [T_EVAL_S, T_END_S]: after the switch-on transient
REFIT_EVERY_S = 10.0


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _exp_so3(w: np.ndarray) -> np.ndarray:
    th = math.sqrt(float(w @ w))
    K = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    if th < 1e-9:
        return np.eye(3) + K
    return np.eye(3) + math.sin(th) / th * K + (1.0 - math.cos(th)) / th**2 * (K @ K)


def unknown_accel(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    """f_uk as a body acceleration (rad/s², m/s²) = 𝕀♯ of the unknown wrench."""
    force_ned = DRAG_N_S_M * (WIND_NED_M_S - R @ v)
    torque = _cross(CG_OFFSET_FRD_M, R.T @ np.array([0.0, 0.0, MASS_KG * G0_M_S2]))
    torque = torque + np.array([0.0, 0.0, YAW_TORQUE_NM])
    return np.concatenate([J_INV @ torque, R.T @ force_ned / MASS_KG])


def plant_xi_dot(R: np.ndarray, omega: np.ndarray, v: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Newton–Euler in the body frame with gravity and the unknown wrench."""
    w = u + unknown_accel(R, v)
    om_dot = J_INV @ _cross(J_KG_M2 @ omega, omega) + w[:3]
    v_dot = _cross(v, omega) + R.T @ np.array([0.0, 0.0, G0_M_S2]) + w[3:]
    return np.concatenate([om_dot, v_dot])


def reference(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A 3 m circle at 5 m altitude with a vertical wobble, period 20 s (NED)."""
    w, r = 2 * math.pi / 20.0, 3.0
    p = np.array([r * math.cos(w * t), r * math.sin(w * t), -5.0 - 0.5 * math.sin(2 * w * t)])
    vel = np.array([-r * w * math.sin(w * t), r * w * math.cos(w * t), -w * math.cos(2 * w * t)])
    acc = np.array([-r * w * w * math.cos(w * t), -r * w * w * math.sin(w * t), 2 * w * w * math.sin(2 * w * t)])
    return p, vel, acc


def fly(compensate: bool, seed: int) -> dict[str, np.ndarray]:
    """Closed loop; returns per-tick time, position/attitude error and ±2σ coverage flags."""
    rng = np.random.default_rng(seed)
    nav = navfn.NavParams(camera=None)
    ctrl = control.ControlParams()
    gp = SlidingWindowGP(GPConfig())
    R, omega, v = np.eye(3), np.zeros(3), np.zeros(3)
    q = reference(0.0)[0].copy()
    far_nbr, nbr_vel = np.full((1, 1, 3), 1e3), np.zeros((1, 1, 3))  # alone in the sky
    t_log, pos_err, att_err, covered = [], [], [], []
    last_fit = -math.inf
    for k in range(int(round(T_END_S / DT_S))):
        t = k * DT_S
        q_ref, v_ref, a_ref = reference(t)
        x = embed_state(R, q, omega, v)
        mu, var = gp.predict(x)
        mu_gp = mu[None] if compensate and t >= T_ON_S else None
        u = control.control_law(R[None], q[None], omega[None], v[None], np.eye(3)[None], q_ref[None],
                                far_nbr, nbr_vel, nav, ctrl, mu_gp=mu_gp, ref_vel_ned=v_ref[None],
                                ref_acc_ned=a_ref[None]).u[0]
        if gp.n_points == gp.config.window_size:
            covered.append(np.abs(unknown_accel(R, v) - mu) <= 2.0 * np.sqrt(var))
        if k % SAMPLE_EVERY == 0:
            xi_dot = plant_xi_dot(R, omega, v, u) + XI_DOT_NOISE * rng.normal(size=6)
            gp.add(x, control.gp_target(R[None], omega[None], v[None], xi_dot[None], u[None], ctrl)[0])
            if gp.n_points == gp.config.window_size and t - last_fit >= REFIT_EVERY_S:
                gp.fit_hyperparameters()
                last_fit = t
        t_log.append(t)
        pos_err.append(float(np.linalg.norm(q - q_ref)))
        att_err.append(math.acos(min(1.0, max(-1.0, 0.5 * (np.trace(R) - 1.0)))))
        h = DT_S / SUBSTEPS
        for _ in range(SUBSTEPS):
            xd = plant_xi_dot(R, omega, v, u)
            q = q + h * (R @ v)
            R = R @ _exp_so3(h * omega)
            omega, v = omega + h * xd[:3], v + h * xd[3:]
    return {"t": np.array(t_log), "pos": np.array(pos_err), "att": np.array(att_err),
            "covered": np.array(covered)}


@pytest.mark.slow
def test_gp_compensation_halves_tracking_error_and_covers_truth() -> None:
    """Same seed, with and without μ_GP: RMS position and attitude error over [40, 60] s
    drop by ≥ 50% (the issue's criterion); the true f_uk lies inside μ ± 2σ for ≥ 90% of
    the samples (all six components pooled) once the window is full."""
    base = fly(compensate=False, seed=0)
    comp = fly(compensate=True, seed=0)
    sel = base["t"] >= T_EVAL_S
    # The disturbance really hurts without compensation (so the test can fail).
    assert np.sqrt(np.mean(base["pos"][sel] ** 2)) > 0.2
    for key in ("pos", "att"):
        rms_base = np.sqrt(np.mean(base[key][sel] ** 2))
        rms_comp = np.sqrt(np.mean(comp[key][sel] ** 2))
        assert rms_comp <= 0.5 * rms_base, (key, rms_base, rms_comp)
    coverage = comp["covered"].mean()
    assert coverage >= 0.90, (coverage, comp["covered"].mean(axis=0))
