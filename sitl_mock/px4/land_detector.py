"""A multicopter land detector as PX4's judges: from thrust, commanded descent and motion.

Pure (no I/O, no clock): one :class:`LandInput` per control tick in, the landed state out.
Read from PX4's src/modules/land_detector/MulticopterLandDetector.cpp and LandDetector.cpp:

- ground contact: low thrust (at most MPC_THR_MIN + 30 % of the range up to the hover
  throttle), no vertical motion (|v_z| <= LNDMC_Z_VEL_MAX, 2.5 times that once maybe
  landed), no horizontal motion (|v_xy| <= LNDMC_XY_VEL_MAX) and, where the climb rate is
  controlled (position and auto modes), a commanded descent until maybe landed;
- maybe landed: ground contact held, minimal thrust (MPC_THR_MIN + 10 % of that range
  where the climb rate is controlled, MPC_MANTHR_MIN + 0.01 where it is not, as in an
  attitude offboard), no roll/pitch rotation above LNDMC_ROT_MAX (2.5 times that once
  maybe landed);
- landed: maybe landed held;
- each stage must hold for LNDMC_TRIG_TIME / 3 before the next is reached (staged
  hysteresis); any stage drops at once when its condition fails (a takeoff is seen on
  the first tick of thrust);
- disarmed, a multicopter counts as landed (and in contact) at once.

PX4's distance-to-ground check is skipped, as PX4 skips it without a distance sensor
(the SITL iris has none).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

ParamGetter = Callable[[str, float], float]

ROTATION_WIDEN = 2.5
"""Factor on the vertical-speed and rotation limits once maybe landed
(MulticopterLandDetector.cpp: "use wider threshold if currently in maybe landed")."""
LOW_THRUST_SHARE = 0.3
"""Ground contact: thrust below MPC_THR_MIN + this share of (hover - MPC_THR_MIN) (PX4's
value without a valid hover-thrust estimate; the mock has none)."""
MIN_THRUST_SHARE = 0.1
"""Maybe landed, climb rate controlled: thrust below MPC_THR_MIN + this share of the range."""
MANUAL_MIN_THRUST_MARGIN = 0.01
"""Maybe landed, climb rate not controlled: thrust below MPC_MANTHR_MIN + this."""


@dataclass(frozen=True)
class LandInput:
    """What the land detector sees at one tick (NED, FRD, SI)."""

    armed: bool
    thrust_norm: float
    """Collective thrust commanded to the motors this tick, normalized 0..1."""
    climb_rate_controlled: bool
    """True in position and auto modes (a position or velocity setpoint is flown)."""
    descent_commanded: bool
    """True when the flown setpoint asks to go down (auto landing, or a downward velocity)."""
    vel_ned_m_s: tuple[float, float, float]
    rates_frd_rad_s: tuple[float, float, float]


class _Stage:
    """One hysteresis stage: true once its condition held for ``hold_s``, false at once."""

    def __init__(self, state: bool) -> None:
        self.state = state
        self._since: float | None = None

    def update(self, condition: bool, t_s: float, hold_s: float) -> bool:
        if not condition:
            self.state = False
            self._since = None
        elif not self.state:
            if self._since is None:
                self._since = t_s
            if t_s - self._since >= hold_s - 1e-9:
                self.state = True
        return self.state

    def force(self, state: bool) -> None:
        self.state = state
        self._since = None


class MulticopterLandDetector:
    """Ground contact -> maybe landed -> landed, each stage held LNDMC_TRIG_TIME / 3."""

    def __init__(self, params: ParamGetter) -> None:
        self._param = params
        self.ground_contact = _Stage(True)
        self.maybe_landed = _Stage(True)
        self.landed_stage = _Stage(True)

    @property
    def landed(self) -> bool:
        return self.landed_stage.state

    def update(self, t_s: float, inp: LandInput) -> bool:
        """Advance one tick; returns landed."""
        if not inp.armed:
            for stage in (self.ground_contact, self.maybe_landed, self.landed_stage):
                stage.force(True)
            return True
        p = self._param
        hold_s = p("LNDMC_TRIG_TIME", 1.0) / 3.0
        thr_min = p("MPC_THR_MIN", 0.12)
        hover = p("MPC_THR_HOVER", 0.5)
        maybe = self.maybe_landed.state
        z_max = p("LNDMC_Z_VEL_MAX", 0.25) * (ROTATION_WIDEN if maybe else 1.0)
        vn, ve, vd = inp.vel_ned_m_s
        low_thrust = inp.thrust_norm <= thr_min + (hover - thr_min) * LOW_THRUST_SHARE
        contact = (low_thrust and abs(vd) <= z_max
                   and math.hypot(vn, ve) <= p("LNDMC_XY_VEL_MAX", 1.5))
        if inp.climb_rate_controlled and not (maybe or self.landed):
            contact = contact and inp.descent_commanded
        self.ground_contact.update(contact, t_s, hold_s)

        if inp.climb_rate_controlled:
            min_thrust = thr_min + (hover - thr_min) * MIN_THRUST_SHARE
        else:
            min_thrust = p("MPC_MANTHR_MIN", 0.08) + MANUAL_MIN_THRUST_MARGIN
        rot_max = math.radians(p("LNDMC_ROT_MAX", 20.0)) * (ROTATION_WIDEN if maybe else 1.0)
        p_rate, q_rate, _ = inp.rates_frd_rad_s
        maybe_cond = (inp.thrust_norm <= min_thrust and math.hypot(p_rate, q_rate) <= rot_max
                      and self.ground_contact.state)
        self.maybe_landed.update(maybe_cond, t_s, hold_s)
        return self.landed_stage.update(self.maybe_landed.state, t_s, hold_s)
