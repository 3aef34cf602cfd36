"""Compiled hot loops of the mock: one physics step, the inner flight control, both fused
over the physics steps of a control tick, the position loop, and the pairwise closest
approach of the truth collision check.

A leaf: numpy and (optionally) numba, nothing of the mock. Scalar code over vehicles,
compiled by numba when it is installed (``COMPILED``; on-disk cache); without numba the same
functions are plain Python (used by the tests, never in the hot path). Each kernel
computes exactly what its vectorized numpy reference computes (``physics.step_numpy``,
the functions of ``flight_control``, ``collision.update``; tested to 1e-12).
Arrays are float64, C-contiguous, shaped (N, ...).

The constants of each kernel come as one typed record (a NamedTuple, which numba takes
as an argument), built once per airframe and step by ``physics.plant_constants``,
``flight_control.inner_constants`` and ``flight_control.position_constants``.
"""

from __future__ import annotations

from typing import Any, Callable, NamedTuple

import numpy as np

try:  # pragma: no cover - depends on the environment
    import numba

    COMPILED = True
    """numba is installed: the kernels below are compiled."""
except ImportError:  # pragma: no cover
    numba = None
    COMPILED = False


def njit(*args: Any, **kwargs: Any) -> Callable:
    """numba.njit(...) when numba is installed, else the identity decorator."""
    if COMPILED:
        return numba.njit(*args, **kwargs)
    if args and callable(args[0]):
        return args[0]
    return lambda f: f


def specialize(kernel: Callable, *example_args: Any) -> Callable:
    """``kernel`` compiled (or loaded from the cache) for the argument types of
    ``example_args``, as a function that skips numba's type dispatch on every call (which
    costs ~10 us per NamedTuple argument). Only for callers that always pass exactly these
    types (float64 / bool C-contiguous arrays of the same ndim, the same records): the
    entry point does not check them. Without numba, ``kernel`` itself."""
    if not COMPILED:
        return kernel
    return kernel.compile(tuple(numba.typeof(a) for a in example_args))


class PlantConsts(NamedTuple):
    """Constants of ``physics_kernel`` for one airframe and step, in its argument order."""

    alloc: np.ndarray      # (4, 4) rotor thrusts [N] -> (collective [N], torque FRD [N m])
    inv_j: np.ndarray      # (3,) 1 / diagonal inertia [1/(kg m^2)]
    gyro_c: np.ndarray     # (3,) Euler coefficients (J2 - J3) / J1, cyclic
    drag_c: np.ndarray     # (3,) FRD rotor drag at hover rotor speed [N s/m]
    t_max: float           # rotor max thrust [N]
    gain_up: float         # motor-lag gain 1 - exp(-dt / tau_up)
    gain_down: float       # motor-lag gain 1 - exp(-dt / tau_down)
    inv_mass: float        # 1 / mass [1/kg]
    grav: float            # gravity along +z NED [m/s^2]
    par_k: float           # parasitic drag 1/2 rho Cd A [kg/m]
    ratio_c: float         # 0.25 / sqrt(hover rotor thrust) [1/sqrt(N)]
    ge_on: float           # 1.0 with ground effect, else 0.0
    rotor_h: float         # rotor plane above the body origin [m]
    inv_r: float           # 1 / rotor radius [1/m]
    zr_min: float          # lower bound of (rotor height / radius) in ground effect


class InnerConsts(NamedTuple):
    """Constants of the attitude loop, rate loop and mixer for one airframe and step."""

    roll_p: float          # attitude P [1/s] (MC_ROLL_P)
    yaw_w: float           # yaw weight MC_YAW_P / MC_ROLL_P in [0, 1]
    rate_lim: np.ndarray   # (3,) body-rate limits [rad/s]
    p: np.ndarray          # (3,) rate P [1/s]
    i_dt: np.ndarray       # (3,) rate I x dt [1/s]
    d_dt: np.ndarray       # (3,) rate D / dt [1/s]
    ff: np.ndarray         # (3,) rate feed-forward [-]
    lim: np.ndarray        # (3,) |integral| limit [rad/s^2]
    inertia: np.ndarray    # (3,) diagonal inertia [kg m^2]
    b_inv: np.ndarray      # (4, 4) inverse of the allocation matrix
    t_max: float           # rotor max thrust [N]


class PositionConsts(NamedTuple):
    """Constants of ``position_kernel`` for one set of gains and control step."""

    pos_p: np.ndarray      # (3,) position P [1/s]
    vel_p: np.ndarray      # (3,) velocity P [1/s]
    vel_i_dt: np.ndarray   # (3,) velocity I x dt [1/s]
    vel_d_dt: np.ndarray   # (3,) velocity D / dt [1/s]
    int_lim: np.ndarray    # (3,) |velocity integral| limit [m/s^2]
    xy_vel_max: float      # [m/s]
    z_up: float            # max climb rate [m/s]
    z_dn: float            # max descent rate [m/s]
    xy_acc_max: float      # [m/s^2]
    cos_max: float         # cos of the tilt limit
    sin_max: float         # sin of the tilt limit
    thr_min: float         # normalized thrust bounds
    thr_max: float
    grav: float            # [m/s^2]


@njit(cache=True, inline="always")
def _dcm(w, x, y, z):  # pragma: no cover - compiled
    """Body -> NED rotation matrix of a unit quaternion [w, x, y, z], row by row."""
    return (w * w + x * x - y * y - z * z, 2.0 * (x * y - w * z), 2.0 * (x * z + w * y),
            2.0 * (x * y + w * z), w * w - x * x + y * y - z * z, 2.0 * (y * z - w * x),
            2.0 * (x * z - w * y), 2.0 * (y * z + w * x), w * w - x * x - y * y + z * z)


@njit(cache=True)
def physics_kernel(pos, vel, quat, omega, thrust, cmd, wind, fdist, tdist,
                   alloc, inv_j, gyro_c, drag_c, t_max, gain_up, gain_down, inv_mass, grav,
                   par_k, ratio_c, ge_on, rotor_h, inv_r, zr_min, dt,
                   pos_o, vel_o, quat_o, omega_o, thrust_o, ground_o, sf_o):  # pragma: no cover - compiled
    """The same step as ``physics.step_numpy``, one vehicle at a time in compiled code;
    writes the new state into the ``*_o`` arrays (which may be the inputs themselves).
    ``alloc`` .. ``zr_min`` are the fields of a ``PlantConsts`` in order (``*consts``)."""
    n = pos.shape[0]
    for i in range(n):
        # motors: exact first-order lag towards the saturated command
        f_tot = 0.0
        tx = 0.0
        ty = 0.0
        tz = 0.0
        root_sum = 0.0
        for r in range(4):
            u = cmd[i, r]
            if not u > 0.0:  # also NaN -> 0, as rotors.motor_step
                u = 0.0
            elif u > 1.0:
                u = 1.0
            d = u * t_max - thrust[i, r]
            t_new = thrust[i, r] + (gain_up * d if d > 0.0 else gain_down * d)
            thrust_o[i, r] = t_new
            f_tot += alloc[0, r] * t_new
            tx += alloc[1, r] * t_new
            ty += alloc[2, r] * t_new
            tz += alloc[3, r] * t_new
            root_sum += np.sqrt(t_new)
        k_ge = 1.0
        if ge_on > 0.0:
            zr = (rotor_h - pos[i, 2]) * inv_r
            if zr < zr_min:
                zr = zr_min
            ratio = 0.25 / zr
            k_ge = 1.0 / (1.0 - ratio * ratio)
        f_tot *= k_ge
        tx *= k_ge
        ty *= k_ge
        tz *= k_ge
        w, x, y, z = quat[i, 0], quat[i, 1], quat[i, 2], quat[i, 3]
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = _dcm(w, x, y, z)
        ax = vel[i, 0] - wind[i, 0]
        ay = vel[i, 1] - wind[i, 1]
        az = vel[i, 2] - wind[i, 2]
        bx = r00 * ax + r10 * ay + r20 * az
        by = r01 * ax + r11 * ay + r21 * az
        bz = r02 * ax + r12 * ay + r22 * az
        s_rot = root_sum * ratio_c
        fbx = -drag_c[0] * s_rot * bx
        fby = -drag_c[1] * s_rot * by
        fbz = -drag_c[2] * s_rot * bz - f_tot
        speed = np.sqrt(ax * ax + ay * ay + az * az)
        fx = r00 * fbx + r01 * fby + r02 * fbz - par_k * speed * ax + fdist[i, 0]
        fy = r10 * fbx + r11 * fby + r12 * fbz - par_k * speed * ay + fdist[i, 1]
        fz = r20 * fbx + r21 * fby + r22 * fbz - par_k * speed * az + fdist[i, 2]
        acx = fx * inv_mass
        acy = fy * inv_mass
        acz = fz * inv_mass + grav
        px = pos[i, 0] + (vel[i, 0] + acx * (0.5 * dt)) * dt
        py = pos[i, 1] + (vel[i, 1] + acy * (0.5 * dt)) * dt
        pz = pos[i, 2] + (vel[i, 2] + acz * (0.5 * dt)) * dt
        vx = vel[i, 0] + acx * dt
        vy = vel[i, 1] + acy * dt
        vz = vel[i, 2] + acz * dt
        # rotation: Heun on Euler's equations, exponential map of the mean rate
        alx = (tx + tdist[i, 0]) * inv_j[0]
        aly = (ty + tdist[i, 1]) * inv_j[1]
        alz = (tz + tdist[i, 2]) * inv_j[2]
        w0, w1, w2 = omega[i, 0], omega[i, 1], omega[i, 2]
        k1x = alx + gyro_c[0] * w1 * w2
        k1y = aly + gyro_c[1] * w2 * w0
        k1z = alz + gyro_c[2] * w0 * w1
        u0 = w0 + k1x * dt
        u1 = w1 + k1y * dt
        u2 = w2 + k1z * dt
        k2x = alx + gyro_c[0] * u1 * u2
        k2y = aly + gyro_c[1] * u2 * u0
        k2z = alz + gyro_c[2] * u0 * u1
        n0 = w0 + (k1x + k2x) * (0.5 * dt)
        n1 = w1 + (k1y + k2y) * (0.5 * dt)
        n2 = w2 + (k1z + k2z) * (0.5 * dt)
        th0 = (w0 + n0) * (0.5 * dt)
        th1 = (w1 + n1) * (0.5 * dt)
        th2 = (w2 + n2) * (0.5 * dt)
        ang = np.sqrt(th0 * th0 + th1 * th1 + th2 * th2)
        dw = np.cos(0.5 * ang)
        sc = np.sin(0.5 * ang) / (ang + 1e-300)
        dx, dy, dz = th0 * sc, th1 * sc, th2 * sc
        qw = w * dw - x * dx - y * dy - z * dz
        qx = w * dx + x * dw + y * dz - z * dy
        qy = w * dy - x * dz + y * dw + z * dx
        qz = w * dz + x * dy - y * dx + z * dw
        qn = 1.0 / np.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        qw *= qn
        qx *= qn
        qy *= qn
        qz *= qn
        sfx = acx
        sfy = acy
        sfz = acz - grav
        if pz >= 0.0:  # ground contact: stick, level, the normal force cancels gravity
            px = pos[i, 0]
            py = pos[i, 1]
            pz = 0.0
            vx = vy = vz = 0.0
            n0 = n1 = n2 = 0.0
            yaw = np.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
            qw = np.cos(0.5 * yaw)
            qx = 0.0
            qy = 0.0
            qz = np.sin(0.5 * yaw)
            sfx = 0.0
            sfy = 0.0
            sfz = -grav
            r00 = qw * qw - qz * qz
            r11 = r00
            r22 = qw * qw + qz * qz
            r01 = -2.0 * qw * qz
            r10 = -r01
            r02 = r12 = r20 = r21 = 0.0
            ground_o[i] = True
        else:
            ground_o[i] = False
        sf_o[i, 0] = r00 * sfx + r10 * sfy + r20 * sfz
        sf_o[i, 1] = r01 * sfx + r11 * sfy + r21 * sfz
        sf_o[i, 2] = r02 * sfx + r12 * sfy + r22 * sfz
        pos_o[i, 0] = px
        pos_o[i, 1] = py
        pos_o[i, 2] = pz
        vel_o[i, 0] = vx
        vel_o[i, 1] = vy
        vel_o[i, 2] = vz
        omega_o[i, 0] = n0
        omega_o[i, 1] = n1
        omega_o[i, 2] = n2
        quat_o[i, 0] = qw
        quat_o[i, 1] = qx
        quat_o[i, 2] = qy
        quat_o[i, 3] = qz


@njit(cache=True)
def attitude_kernel(quat, quat_sp, rate_ff, c, rate_o):  # pragma: no cover - compiled
    """flight_control.attitude_control (without the world yaw-rate feed-forward);
    ``c`` an InnerConsts."""
    roll_p, yaw_w, rate_lim = c.roll_p, c.yaw_w, c.rate_lim
    n = quat.shape[0]
    for i in range(n):
        w, x, y, z = quat[i, 0], -quat[i, 1], -quat[i, 2], -quat[i, 3]  # q^-1
        sw, sx, sy, sz = quat_sp[i, 0], quat_sp[i, 1], quat_sp[i, 2], quat_sp[i, 3]
        fw = w * sw - x * sx - y * sy - z * sz
        fx = w * sx + x * sw + y * sz - z * sy
        fy = w * sy - x * sz + y * sw + z * sx
        fz = w * sz + x * sy - y * sx + z * sw
        bx = 2.0 * (fx * fz + fw * fy)
        by = 2.0 * (fy * fz - fw * fx)
        bz = fw * fw - fx * fx - fy * fy + fz * fz
        red_w2 = 1.0 + bz
        norm = np.sqrt(red_w2 * red_w2 + bx * bx + by * by)
        if norm < 1e-300:
            norm = 1e-300
        rw = red_w2 / norm
        rx = -by / norm
        ry = bx / norm
        mix_w = rw * fw + rx * fx + ry * fy
        mix_z = rw * fz - rx * fy + ry * fx
        if mix_w < 0.0:
            mix_w = -mix_w
            mix_z = -mix_z
        if mix_w > 1.0:
            mix_w = 1.0
        if mix_z > 1.0:
            mix_z = 1.0
        elif mix_z < -1.0:
            mix_z = -1.0
        yc = np.cos(yaw_w * np.arccos(mix_w))
        ys = np.sin(yaw_w * np.arcsin(mix_z))
        ew = rw * yc
        ex = rx * yc + ry * ys
        ey = ry * yc - rx * ys
        ez = rw * ys
        if red_w2 < 2e-5:  # opposite thrust axes: full error, as PX4
            ew, ex, ey, ez = fw, fx, fy, fz
        gain = 2.0 * roll_p if ew >= 0.0 else -2.0 * roll_p
        r0 = gain * ex + rate_ff[i, 0]
        r1 = gain * ey + rate_ff[i, 1]
        r2 = gain * ez + rate_ff[i, 2]
        rate_o[i, 0] = min(max(r0, -rate_lim[0]), rate_lim[0])
        rate_o[i, 1] = min(max(r1, -rate_lim[1]), rate_lim[1])
        rate_o[i, 2] = min(max(r2, -rate_lim[2]), rate_lim[2])


@njit(cache=True)
def rate_mix_kernel(omega, rate_sp, integral, omega_prev, thrust_n, override, override_cmd,
                    c, cmd_o):  # pragma: no cover - compiled
    """flight_control.rate_control then flight_control.mix (``c`` an InnerConsts);
    updates integral and omega_prev in place; vehicles with ``override`` get
    ``override_cmd`` on every rotor."""
    p, i_dt, d_dt, ff, lim = c.p, c.i_dt, c.d_dt, c.ff, c.lim
    inertia, b_inv, t_max = c.inertia, c.b_inv, c.t_max
    n = omega.shape[0]
    tq = np.empty(3)
    base = np.empty(4)
    rp = np.empty(4)
    yw = np.empty(4)
    out = np.empty(4)
    for i in range(n):
        for a in range(3):
            err = rate_sp[i, a] - omega[i, a]
            integ = integral[i, a] + err * i_dt[a]
            integ = min(max(integ, -lim[a]), lim[a])
            integral[i, a] = integ
            alpha = err * p[a] + integ - (omega[i, a] - omega_prev[i, a]) * d_dt[a] + rate_sp[i, a] * ff[a]
            tq[a] = alpha * inertia[a]
            omega_prev[i, a] = omega[i, a]
        if override[i]:
            for r in range(4):
                cmd_o[i, r] = override_cmd[i]
            continue
        thr = thrust_n[i]
        saturated = False
        for r in range(4):
            base[r] = thr * b_inv[r, 0]
            rp[r] = tq[0] * b_inv[r, 1] + tq[1] * b_inv[r, 2]
            yw[r] = tq[2] * b_inv[r, 3]
            out[r] = (base[r] + rp[r] + yw[r]) / t_max
            if out[r] < 0.0 or out[r] > 1.0:
                saturated = True
        if not saturated:
            for r in range(4):
                cmd_o[i, r] = out[r]
            continue
        rp_max = max(rp[0], rp[1], rp[2], rp[3])
        rp_min = min(rp[0], rp[1], rp[2], rp[3])
        coll = min(base[0], base[1], base[2], base[3])
        k = min(1.0, coll / max(-rp_min, 1e-12), t_max / max(rp_max - rp_min, 1e-12))
        k = max(k, 0.0)
        shift = min(t_max - k * rp_max - max(base[0], base[1], base[2], base[3]), 0.0)
        k_yaw = 1.0
        for r in range(4):
            out[r] = base[r] + shift + k * rp[r]
            head = t_max - out[r] if yw[r] > 0.0 else out[r]
            k_yaw = min(k_yaw, max(head, 0.0) / max(abs(yw[r]), 1e-12))
        for r in range(4):
            cmd_o[i, r] = min(max((out[r] + k_yaw * yw[r]) / t_max, 0.0), 1.0)


@njit(cache=True)
def inner_loop_kernel(substeps, att_every,
                      pos, vel, quat, omega, thrust, ground, sf,
                      wind, fdist, tdist,
                      quat_sp, rate_ff, rate_direct, use_direct, thrust_n, override, override_cmd,
                      integral, omega_prev, rate_sp, ctrl, plant, dt):  # pragma: no cover - compiled
    """``substeps`` physics steps with the attitude loop every ``att_every`` steps (from
    the first) and rate loop + mixer every step; all state arrays updated in place.
    ``ctrl`` an InnerConsts, ``plant`` a PlantConsts."""
    n = pos.shape[0]
    cmd = np.empty((n, 4))
    for k in range(substeps):
        if k % att_every == 0:
            attitude_kernel(quat, quat_sp, rate_ff, ctrl, rate_sp)
            for i in range(n):
                if use_direct[i]:
                    for a in range(3):
                        rate_sp[i, a] = rate_direct[i, a]
        rate_mix_kernel(omega, rate_sp, integral, omega_prev, thrust_n, override, override_cmd,
                        ctrl, cmd)
        physics_kernel(pos, vel, quat, omega, thrust, cmd, wind, fdist, tdist,
                       plant.alloc, plant.inv_j, plant.gyro_c, plant.drag_c, plant.t_max,
                       plant.gain_up, plant.gain_down, plant.inv_mass, plant.grav, plant.par_k,
                       plant.ratio_c, plant.ge_on, plant.rotor_h, plant.inv_r, plant.zr_min, dt,
                       pos, vel, quat, omega, thrust, ground, sf)


@njit(cache=True)
def position_kernel(pos, vel, pos_sp, vel_ff, yaw, weight, hover, integral, vel_prev, c,
                    quat_o, thrust_o, integral_o):  # pragma: no cover - compiled
    """flight_control.position_control (numpy reference) per vehicle; ``c`` a PositionConsts."""
    pos_p, vel_p, vel_i_dt, vel_d_dt, int_lim = c.pos_p, c.vel_p, c.vel_i_dt, c.vel_d_dt, c.int_lim
    xy_vel_max, z_up, z_dn, xy_acc_max = c.xy_vel_max, c.z_up, c.z_dn, c.xy_acc_max
    cos_max, sin_max, thr_min, thr_max, grav = c.cos_max, c.sin_max, c.thr_min, c.thr_max, c.grav
    n = pos.shape[0]
    vsp = np.empty(3)
    acc = np.empty(3)
    for i in range(n):
        for a in range(3):
            vsp[a] = (pos_sp[i, a] - pos[i, a]) * weight[i, a] * pos_p[a] + vel_ff[i, a]
        vxy = np.sqrt(vsp[0] * vsp[0] + vsp[1] * vsp[1])
        sc = min(1.0, xy_vel_max / max(vxy, 1e-9))
        vsp[0] *= sc
        vsp[1] *= sc
        vsp[2] = min(max(vsp[2], -z_up), z_dn)
        for a in range(3):
            ev = vsp[a] - vel[i, a]
            integ = min(max(integral[i, a] + ev * vel_i_dt[a], -int_lim[a]), int_lim[a])
            integral_o[i, a] = integ
            acc[a] = ev * vel_p[a] + integ - (vel[i, a] - vel_prev[i, a]) * vel_d_dt[a]
        axy = np.sqrt(acc[0] * acc[0] + acc[1] * acc[1])
        sc = min(1.0, xy_acc_max / max(axy, 1e-9))
        acc[0] *= sc
        acc[1] *= sc
        nrm = np.sqrt(acc[0] * acc[0] + acc[1] * acc[1] + grav * grav)
        bx = -acc[0] / nrm
        by = -acc[1] / nrm
        bz = grav / nrm
        if bz < cos_max:
            h = np.sqrt(bx * bx + by * by)
            bx = bx / h * sin_max
            by = by / h * sin_max
            bz = cos_max
        thrust_z = acc[2] * (hover[i] / grav) - hover[i]
        thrust_o[i] = min(max(-thrust_z / bz, thr_min), thr_max)
        # attitude: ZYX with this body z and heading (flight_control.body_z_to_quat)
        cy, sy = np.cos(yaw[i]), np.sin(yaw[i])
        px = cy * bx + sy * by
        py = cy * by - sy * bx
        roll = -np.arcsin(min(max(py, -1.0), 1.0))
        pitch = np.arctan2(px, bz)
        cr, sr = np.cos(0.5 * roll), np.sin(0.5 * roll)
        cp, sp = np.cos(0.5 * pitch), np.sin(0.5 * pitch)
        ch, sh = np.cos(0.5 * yaw[i]), np.sin(0.5 * yaw[i])
        qw = cr * cp * ch + sr * sp * sh
        sign = -1.0 if qw < 0.0 else 1.0
        quat_o[i, 0] = sign * qw
        quat_o[i, 1] = sign * (sr * cp * ch - cr * sp * sh)
        quat_o[i, 2] = sign * (cr * sp * ch + sr * cp * sh)
        quat_o[i, 3] = sign * (cr * cp * sh - sr * sp * ch)


@njit(cache=True)
def aero_force_kernel(vel, quat, thrust, wind, drag_c, par_k, ratio_c, on_ground, out):  # pragma: no cover - compiled
    """The aerodynamic force physics_kernel applies (rotor drag, scaled by the mean rotor
    speed, and parasitic drag, in the air-relative velocity), in NED [N], without stepping
    anything; zero for a vehicle resting on the ground. ``drag_c``, ``par_k``, ``ratio_c``
    are those fields of the vehicle's ``PlantConsts``."""
    for i in range(vel.shape[0]):
        if on_ground[i]:
            out[i, 0] = 0.0
            out[i, 1] = 0.0
            out[i, 2] = 0.0
            continue
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = _dcm(quat[i, 0], quat[i, 1], quat[i, 2], quat[i, 3])
        ax = vel[i, 0] - wind[i, 0]
        ay = vel[i, 1] - wind[i, 1]
        az = vel[i, 2] - wind[i, 2]
        s_rot = (np.sqrt(thrust[i, 0]) + np.sqrt(thrust[i, 1]) + np.sqrt(thrust[i, 2])
                 + np.sqrt(thrust[i, 3])) * ratio_c
        fbx = -drag_c[0] * s_rot * (r00 * ax + r10 * ay + r20 * az)
        fby = -drag_c[1] * s_rot * (r01 * ax + r11 * ay + r21 * az)
        fbz = -drag_c[2] * s_rot * (r02 * ax + r12 * ay + r22 * az)
        speed = np.sqrt(ax * ax + ay * ay + az * az)
        out[i, 0] = r00 * fbx + r01 * fby + r02 * fbz - par_k * speed * ax
        out[i, 1] = r10 * fbx + r11 * fby + r12 * fbz - par_k * speed * ay
        out[i, 2] = r20 * fbx + r21 * fby + r22 * fbz - par_k * speed * az


@njit(cache=True)
def sensor_kernel(z, pos, vel, quat, omega, sf, gyro_b, accel_b, c,
                  pos_o, vel_o, q_o, rates_o, gyro_o, acc_o, vel_frd_o, est_o):  # pragma: no cover - compiled
    """What every vehicle publishes at one tick from its true state and the tick's standard
    normal draws ``z`` (8, N, 3) (sitl_mock.plant.sensors, white-noise position model):
    ``z[0:4]`` the IMU's (gyro and accelerometer bias walks, then their white noise: the
    biases ``gyro_b``, ``accel_b`` are advanced in place), ``z[4]`` position, ``z[5]``
    velocity, ``z[6]`` the attitude's body rotation vector, ``z[7]`` the rates'. ``c``:
    the scales (gyro and accel bias step, gyro and accel white-noise sigma, position,
    velocity, attitude and rate sigmas), then the estimator-status factors (1 / (velocity
    gate^2 sigma_v^2), 1 / (position gate^2 sigma_p^2), horizontal and vertical accuracy).
    Writes the noisy position, velocity, attitude (w >= 0), rates, IMU, the velocity in
    the published body frame and the five ESTIMATOR_STATUS figures."""
    for i in range(pos.shape[0]):
        for k in range(3):
            gyro_b[i, k] += z[0, i, k] * c[0]
            accel_b[i, k] += z[1, i, k] * c[1]
            gyro_o[i, k] = omega[i, k] + gyro_b[i, k] + z[2, i, k] * c[2]
            acc_o[i, k] = sf[i, k] + accel_b[i, k] + z[3, i, k] * c[3]
            pos_o[i, k] = pos[i, k] + c[4] * z[4, i, k]
            vel_o[i, k] = vel[i, k] + c[5] * z[5, i, k]
            rates_o[i, k] = omega[i, k] + c[7] * z[7, i, k]
        dx, dy, dz = c[6] * z[6, i, 0], c[6] * z[6, i, 1], c[6] * z[6, i, 2]
        angle = np.sqrt(dx * dx + dy * dy + dz * dz)
        rw = np.cos(0.5 * angle)
        sk = np.sin(0.5 * angle) / (angle + 1e-300)
        rx, ry, rz = dx * sk, dy * sk, dz * sk
        pw, px, py, pz = quat[i, 0], quat[i, 1], quat[i, 2], quat[i, 3]
        qw = pw * rw - px * rx - py * ry - pz * rz
        qx = pw * rx + px * rw + py * rz - pz * ry
        qy = pw * ry - px * rz + py * rw + pz * rx
        qz = pw * rz + px * ry - py * rx + pz * rw
        sign = -1.0 if qw < 0.0 else 1.0
        q_o[i, 0], q_o[i, 1], q_o[i, 2], q_o[i, 3] = sign * qw, sign * qx, sign * qy, sign * qz
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = _dcm(q_o[i, 0], q_o[i, 1], q_o[i, 2], q_o[i, 3])
        vx, vy, vz = vel_o[i, 0], vel_o[i, 1], vel_o[i, 2]
        vel_frd_o[i, 0] = r00 * vx + r10 * vy + r20 * vz
        vel_frd_o[i, 1] = r01 * vx + r11 * vy + r21 * vz
        vel_frd_o[i, 2] = r02 * vx + r12 * vy + r22 * vz
        ev = 0.0
        for k in range(3):
            e = vel_o[i, k] - vel[i, k]
            ev = max(ev, e * e)
        ex, ey, ez = pos_o[i, 0] - pos[i, 0], pos_o[i, 1] - pos[i, 1], pos_o[i, 2] - pos[i, 2]
        est_o[i, 0] = ev * c[8]
        est_o[i, 1] = max(ex * ex, ey * ey) * c[9]
        est_o[i, 2] = ez * ez * c[9]
        est_o[i, 3] = c[10]
        est_o[i, 4] = c[11]


@njit(cache=True)
def closest_approach_kernel(prev, pos, iu, ju, dist_o, frac_o, now_o):  # pragma: no cover - compiled
    """collision.update's pair loop: for each pair (iu[k], ju[k]) the distance now
    (``now_o``) and the closest approach over straight-line motion prev -> pos
    (``dist_o``, at fraction ``frac_o`` of the interval)."""
    for k in range(iu.shape[0]):
        i, j = iu[k], ju[k]
        d1x = pos[i, 0] - pos[j, 0]
        d1y = pos[i, 1] - pos[j, 1]
        d1z = pos[i, 2] - pos[j, 2]
        d0x = prev[i, 0] - prev[j, 0]
        d0y = prev[i, 1] - prev[j, 1]
        d0z = prev[i, 2] - prev[j, 2]
        rx, ry, rz = d1x - d0x, d1y - d0y, d1z - d0z
        a = rx * rx + ry * ry + rz * rz
        b = d0x * rx + d0y * ry + d0z * rz
        s = min(max(-b / max(a, 1e-300), 0.0), 1.0)
        cx, cy, cz = d0x + s * rx, d0y + s * ry, d0z + s * rz
        dist_o[k] = np.sqrt(cx * cx + cy * cy + cz * cz)
        frac_o[k] = s
        now_o[k] = np.sqrt(d1x * d1x + d1y * d1y + d1z * d1z)


def _warm_up_consts() -> tuple[PlantConsts, InnerConsts, PositionConsts]:
    """Records of the argument types the builders produce (values irrelevant, finite)."""
    v3, m4 = np.ones(3), np.eye(4)
    plant = PlantConsts(m4, v3, v3, v3, 8.0, 0.1, 0.1, 1.0, 9.8, 0.01, 0.1, 1.0, 0.05, 8.0, 0.5)
    inner = InnerConsts(6.5, 0.4, v3, v3, v3, v3, v3, v3, v3, m4, 8.0)
    pos = PositionConsts(v3, v3, v3, v3, v3, 12.0, 3.0, 1.5, 5.0, 0.7, 0.7, 0.1, 1.0, 9.8)
    return plant, inner, pos


def warm_up() -> None:
    """Compile (or load from numba's on-disk cache) every kernel once, on one vehicle, with
    the argument types the mock passes.

    The first compile in a fresh checkout takes seconds; a process that must answer
    quickly after start (the mock's MAVLink links) can call this before it starts
    serving. Without numba this is a cheap pure-Python call."""
    plant, inner, pc = _warm_up_consts()
    z3, z4, z1 = np.zeros((1, 3)), np.zeros((1, 4)), np.zeros(1)
    q = np.array([[1.0, 0.0, 0.0, 0.0]])
    no = np.zeros(1, dtype=np.bool_)
    physics_kernel(z3, z3, q, z3, z4, z4, z3, z3, z3, *plant, 0.002,
                   z3.copy(), z3.copy(), q.copy(), z3.copy(), z4.copy(), no.copy(), z3.copy())
    inner_loop_kernel(2, 1, z3.copy(), z3.copy(), q.copy(), z3.copy(), z4.copy(), no.copy(),
                      z3.copy(), z3, z3, z3, q, z3, z3, no, z1, no, z1, z3.copy(), z3.copy(),
                      z3.copy(), inner, plant, 0.002)
    position_kernel(z3, z3, z3, z3, z1, z3, z1, z3, z3, pc, q.copy(), z1.copy(), z3.copy())
    aero_force_kernel(z3, q, z4, z3, plant.drag_c, plant.par_k, plant.ratio_c, no, z3.copy())
    sensor_kernel(np.zeros((8, 1, 3)), z3, z3, q, z3, z3, z3.copy(), z3.copy(), np.zeros(12), z3.copy(),
                  z3.copy(), q.copy(), z3.copy(), z3.copy(), z3.copy(), z3.copy(), np.zeros((1, 5)))
    iu = np.zeros(1, dtype=np.int64)
    closest_approach_kernel(np.zeros((2, 3)), np.ones((2, 3)), iu, iu + 1, z1.copy(), z1.copy(),
                            z1.copy())
