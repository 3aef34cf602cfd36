"""The disturbances and the GP that learns them, against truth.

When the mission schedules the first disturbance, when truth first shows one, and when each
companion switches GP compensation on (:func:`mission.report.phase_bounds` splits a run into
phases by them); the GP's estimates (mu +- 2 sigma, the bound) against the true disturbance in the
GP's units: truth torque / inertia, and the injected wrench plus the aerodynamic drag truth logs,
over mass, in body FRD (:func:`gp_metrics`: report.json's ``gp_coverage_2sigma``, ``gp_rmse``,
``gp_bound_coverage``, ``gp_samples`` and ``gp_truth``, defined in :data:`mission.report.DEFINITIONS`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mission.model import Mission
from mission.report_rotations import quat_to_matrix
from mission.runlogs import CompanionLog, RunLogs, Truth

__all__ = [
    "GP_OUTPUTS", "disturbance_onset_truth_sim_s", "disturbance_start_schedule_s", "gp_metrics", "gp_on_mission_s",
    "gp_truth_terms", "true_disturbance_gp_units",
]

GP_OUTPUTS = ("wx", "wy", "wz", "ax", "ay", "az")
"""The GP's six outputs: angular acceleration [rad/s^2] and linear acceleration [m/s^2], body FRD."""


def disturbance_start_schedule_s(mission: Mission) -> float | None:
    """Mission time the file schedules the first disturbance at (0 for steady wind or turbulence)."""
    w = mission.disturbances.wind
    starts = [g.start_s for g in w.gusts if g.peak_m_s > 0]
    starts += [x.start_s for x in mission.disturbances.wrenches
               if any(abs(c) > 0 for c in (*x.force_ned_n, *x.torque_frd_nm))]
    if any(abs(c) > 0 for c in w.mean_ned_m_s) or (w.turbulence is not None and w.turbulence.intensity_m_s > 0):
        starts.append(0.0)
    return min(starts) if starts else None


def disturbance_onset_truth_sim_s(truth: Truth) -> float | None:
    """First sim time with a non-zero applied force or torque in truth (any vehicle)."""
    nz = (np.nan_to_num(np.abs(truth.fdist_ned_n)).sum(axis=(1, 2))
          + np.nan_to_num(np.abs(truth.tdist_frd_nm)).sum(axis=(1, 2))) > 0
    k = np.flatnonzero(nz)
    return float(truth.t_s[k[0]]) if k.size else None


def gp_on_mission_s(c: CompanionLog) -> float | None:
    """Mission time of the companion's first row with GP compensation on."""
    if "gp_on" not in c.numeric:
        return None
    k = np.flatnonzero((c.col("gp_on") > 0.5) & np.isfinite(c.col("t_mission_s")))
    return float(c.col("t_mission_s")[k[0]]) if k.size else None


def true_disturbance_gp_units(logs: RunLogs, sysid: int, k: np.ndarray) -> np.ndarray:
    """(len(k), 6): truth torque / inertia [rad/s^2] and force / mass rotated into body FRD
    [m/s^2]. The force is the injected wrench plus the aerodynamic force truth logs (what
    the wind does acts through drag, and the companion's model has no drag, so the GP
    learns both); a truth log without the aero columns gives the wrench alone
    (:func:`gp_truth_terms` says which)."""
    truth = logs.truth
    i = truth.column(sysid)
    frame = logs.mission.vehicle(sysid).airframe
    kk = np.where(k >= 0, k, 0)
    r = quat_to_matrix(truth.quat[kk, i])
    f_ned = truth.fdist_ned_n[kk, i]
    if truth.faero_ned_n is not None:
        f_ned = f_ned + truth.faero_ned_n[kk, i]
    f_frd = np.einsum("kji,kj->ki", r, f_ned) / frame.mass_kg
    w = truth.tdist_frd_nm[kk, i] / np.asarray(frame.inertia_kg_m2)
    out = np.concatenate([w, f_frd], axis=1)
    out[k < 0] = np.nan
    return out


def gp_truth_terms(logs: RunLogs) -> str:
    """What the GP's estimates are compared against (report.json ``gp_truth``)."""
    return ("injected wrench + aerodynamic force" if logs.truth.faero_ned_n is not None
            else "injected wrench only (truth.csv has no faero_* columns)")


def gp_metrics(logs: RunLogs) -> dict[str, Any]:
    """Coverage of mu +- 2 sigma, RMS prediction error and bound coverage against the true disturbance."""
    inside: list[np.ndarray] = []
    err: list[np.ndarray] = []
    bound_ok: list[np.ndarray] = []
    for s, c in logs.companions.items():
        names = [f"gp_mu_{o}" for o in GP_OUTPUTS] + [f"gp_sigma_{o}" for o in GP_OUTPUTS]
        if not all(n in c.numeric for n in names):
            continue
        mu = np.stack([c.col(f"gp_mu_{o}") for o in GP_OUTPUTS], axis=-1)
        sd = np.stack([c.col(f"gp_sigma_{o}") for o in GP_OUTPUTS], axis=-1)
        k = logs.truth.index_of(c.t_s)
        y = true_disturbance_gp_units(logs, s, k)
        airborne = np.nan_to_num(logs.truth.landed[np.where(k >= 0, k, 0), logs.truth.column(s)], nan=1.0) < 0.5
        rows = (np.isfinite(mu).all(axis=1) & np.isfinite(sd).all(axis=1) & np.isfinite(y).all(axis=1)
                & airborne & (k >= 0))
        inside.append(np.abs(y[rows] - mu[rows]) <= 2.0 * sd[rows])
        err.append(y[rows] - mu[rows])
        if "gp_bound_cg" in c.numeric:
            b = c.col("gp_bound_cg")[rows]
            ok = np.isfinite(b)
            bound_ok.append(np.linalg.norm((y[rows] - mu[rows])[ok], axis=1) <= b[ok])
    n = int(sum(x.shape[0] for x in inside))
    if n == 0:
        return {"gp_coverage_2sigma": None, "gp_rmse": None, "gp_bound_coverage": None, "gp_samples": 0,
                "gp_truth": gp_truth_terms(logs)}
    ins, e = np.concatenate(inside), np.concatenate(err)
    bnd = np.concatenate(bound_ok) if bound_ok else np.zeros(0, dtype=bool)
    return {"gp_coverage_2sigma": {o: float(ins[:, j].mean()) for j, o in enumerate(GP_OUTPUTS)},
            "gp_rmse": {o: float(np.sqrt(np.mean(e[:, j] ** 2))) for j, o in enumerate(GP_OUTPUTS)},
            "gp_bound_coverage": float(bnd.mean()) if bnd.size else None, "gp_samples": n,
            "gp_truth": gp_truth_terms(logs)}
