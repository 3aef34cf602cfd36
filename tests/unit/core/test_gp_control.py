"""GP-compensated control on a fully actuated SE(3) agent with an unknown wrench.

Reference: the paper's §IV claim (GP compensation removes the disturbance's effect) and
DESIGN §4's learning loop, checked in closed loop on two plants: companion.core.agent_sim
(the project's RKMK4 simulator of the paper's plant), and a plant written here apart from
companion.core.control, with its own Newton–Euler terms, so that a sign error cannot hide
on both sides: body frame FRD, NED world, J Ω̇ = JΩ × Ω + τ, m v̇ = m v × Ω + f, Ṙ = RΩ̂,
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
from threadpoolctl import threadpool_limits

from companion.core import agent_sim, control, navfn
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
T_END_S = 50.0
T_EVAL_S = 38.0  # RMS over [T_EVAL_S, T_END_S]: after the switch-on transient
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


def _check_rms(base: dict[str, np.ndarray], comp: dict[str, np.ndarray]) -> None:
    sel = base["t"] >= T_EVAL_S
    # The disturbance really hurts without compensation (so the test can fail).
    assert np.sqrt(np.mean(base["pos"][sel] ** 2)) > 0.2
    for key in ("pos", "att"):
        rms_base = np.sqrt(np.mean(base[key][sel] ** 2))
        rms_comp = np.sqrt(np.mean(comp[key][sel] ** 2))
        assert rms_comp <= 0.5 * rms_base, (key, rms_base, rms_comp)


# Coverage claim, exactly: at every 50 Hz tick from the first one at which the window holds
# its 250 points (t ~ 25 s, right after the first hyperparameter fit) to the end, switch-on
# transient at T_ON_S included, the LATENT truth f_uk(R, v) (unknown_accel at the tick's
# state, no noise) is compared with the LATENT band mu_j +- 2 sigma_j (sigma_j the posterior
# std of the function, no observation noise; the GP's targets carry the xi_dot noise, its
# band does not, and neither does the truth compared). Per component, >= 90% of the ticks
# of SEEDS pooled. Why pooled over seeds: consecutive ticks are nearly the same event (the
# posterior changes slowly and the window turns over in 25 s), so one run of one component
# holds only a few independent coverage events; over 13 seeds the independent plant gave
# per-run, per-component coverage 0.81-1.00 with per-component means 0.95-0.99, i.e. the
# band is calibrated near its nominal 95.4%, and the per-run spread is sampling noise.
SEEDS = (0, 1, 2)


def _check_coverage(covered: list[np.ndarray]) -> None:
    per_run = np.array([c.mean(axis=0) for c in covered])  # (seeds, 6)
    pooled = np.concatenate(covered).mean(axis=0)
    print(f"coverage of f_uk by mu +- 2 sigma per component, pooled over seeds {SEEDS}: {np.round(pooled, 3)}; "
          f"per seed: {np.round(per_run, 3).tolist()}")
    assert np.all(pooled >= 0.90), (pooled, per_run)


def _unknown_accel_batch(t_s: float, R: np.ndarray, q: np.ndarray, omega: np.ndarray,
                         v: np.ndarray) -> np.ndarray:
    """agent_sim's disturbance callback: :func:`unknown_accel` for each agent (N, 6)."""
    return np.stack([unknown_accel(R[i], v[i]) for i in range(R.shape[0])])


def fly_agent_sim(seed: int) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Two worlds of one agent in one agent_sim batch: world 0 never compensates, world 1
    compensates from T_ON_S. Each has its own GP fed with the same noise sequence (same
    seed); ξ̇ is agent_sim's exact plant acceleration plus that noise."""
    nav, ctrl = navfn.NavParams(camera=None), control.ControlParams()
    sim = agent_sim.SwarmSim(nav, ctrl, n_worlds=2, n_agents=1, disturbance=_unknown_accel_batch)
    q0 = reference(0.0)[0]
    state = agent_sim.rest_state(np.stack([q0, q0]))
    gps = [SlidingWindowGP(GPConfig()) for _ in range(2)]
    rngs = [np.random.default_rng(seed) for _ in range(2)]
    logs = [{"t": [], "pos": [], "att": [], "covered": []} for _ in range(2)]
    last_fit = [-math.inf, -math.inf]
    eye2 = np.stack([np.eye(3), np.eye(3)])
    for k in range(int(round(T_END_S / DT_S))):
        t = state.t_s
        q_ref, v_ref, a_ref = reference(t)
        targets = agent_sim.Targets(eye2, np.stack([q_ref, q_ref]), np.stack([v_ref, v_ref]),
                                    np.stack([a_ref, a_ref]))
        xs = [embed_state(state.R[i], state.q_ned[i], state.omega_frd[i], state.v_frd[i]) for i in range(2)]
        preds = [gps[i].predict(xs[i]) for i in range(2)]
        mu_gp = np.zeros((2, 6))
        if t >= T_ON_S:
            mu_gp[1] = preds[1][0]
        new_state, out = sim.step(state, targets, DT_S, mu_gp)
        xi_dot = sim.xi_dot(state, out.u)
        for i in range(2):
            R, om, v = state.R[i], state.omega_frd[i], state.v_frd[i]
            gp, log = gps[i], logs[i]
            if gp.n_points == gp.config.window_size:
                log["covered"].append(np.abs(unknown_accel(R, v) - preds[i][0]) <= 2.0 * np.sqrt(preds[i][1]))
            if k % SAMPLE_EVERY == 0:
                meas = xi_dot[i] + XI_DOT_NOISE * rngs[i].normal(size=6)
                gp.add(xs[i], control.gp_target(R[None], om[None], v[None], meas[None], out.u[i][None], ctrl)[0])
                if gp.n_points == gp.config.window_size and t - last_fit[i] >= REFIT_EVERY_S:
                    gp.fit_hyperparameters()
                    last_fit[i] = t
            log["t"].append(t)
            log["pos"].append(float(np.linalg.norm(state.q_ned[i] - q_ref)))
            log["att"].append(math.acos(min(1.0, max(-1.0, 0.5 * (np.trace(R) - 1.0)))))
        state = new_state
    base, comp = ({key: np.array(val) for key, val in log.items()} for log in logs)
    return base, comp


@pytest.mark.slow
def test_gp_compensation_with_agent_sim() -> None:
    """companion.core.agent_sim plant, per seed with and without mu_GP (same seed): RMS
    position and attitude error over [38, 50] s drop by >= 50% (the issue's criterion); the
    true f_uk lies inside mu +- 2 sigma for >= 90% of the samples once the window is full,
    for each of the six components over SEEDS (see _check_coverage for what is compared).
    BLAS is pinned to one thread as in the companion's loop (PAPER_NOTES: two OpenBLAS
    copies on two cores oversubscribe; an O(n²) window update then took 10 ms, not 0.2 ms)."""
    covered = []
    with threadpool_limits(limits=1):
        for seed in SEEDS:
            base, comp = fly_agent_sim(seed=seed)
            _check_rms(base, comp)
            covered.append(comp["covered"])
    _check_coverage(covered)


@pytest.mark.slow
def test_gp_compensation_with_independent_plant() -> None:
    """The same criteria on the plant of this file (independent of control.py's terms)."""
    covered = []
    with threadpool_limits(limits=1):
        for seed in SEEDS:
            comp = fly(compensate=True, seed=seed)
            _check_rms(fly(compensate=False, seed=seed), comp)
            covered.append(comp["covered"])
    _check_coverage(covered)
