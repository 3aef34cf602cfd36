"""PX4-like navigator for the AUTO and position-hold modes (pure, fake-clock testable).

Turns a mode and the vehicle state into a moving position setpoint (position +
velocity feed-forward + yaw) for the position controller:
- AUTO.TAKEOFF: climb at MPC_TKO_SPEED to MIS_TAKEOFF_ALT above home (or the
  command's AMSL altitude), then hold there (the commander switches to AUTO.LOITER).
- AUTO.LAND (and a mission's or a return's landing): descend at the entry position until
  landed, at PX4's height-scheduled speed (:func:`land_speed_m_s`: MPC_Z_VEL_MAX_DN above
  MPC_LAND_ALT1, MPC_LAND_SPEED below MPC_LAND_ALT2).
- AUTO.LOITER / POSCTL / ALTCTL: hold the position at mode entry (idle when landed).
- AUTO.RTL: climb to the return height (:func:`return_height_m`, PX4's cone rule), fly
  home at MPC_XY_CRUISE, descend at MPC_Z_V_AUTO_DN to RTL_DESCEND_ALT when higher, land.
- AUTO.MISSION: fly the mission items (global frames, converted to local NED with
  pymap3d from the world's geodetic origin); MISSION_ITEM_REACHED events and the
  current item are exposed for the shell to publish.
Parameter defaults in ``get(name, default)`` calls are PX4's defaults (PX4 parameter
reference) used only when the param server lacks the parameter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np
import pymap3d

from companion.link.wire import (
    MODE_ALTCTL,
    MODE_LAND,
    MODE_LOITER,
    MODE_MISSION,
    MODE_POSCTL,
    MODE_RTL,
    MODE_STABILIZED,
    MODE_TAKEOFF,
    Px4Mode,
)
from companion.units import DEGE7_PER_DEG

ParamGetter = Callable[[str, float], float]
MissionSource = Callable[[], Sequence[Any]]
"""Returns the current mission items (MISSION_ITEM_INT fields: x, y in degE7, z in m)."""

LAND_OVERSHOOT_M = 1.0
"""The landing setpoint keeps descending this far below ground so touchdown is firm."""
REACHED_ALT_M = 0.3
"""Vertical acceptance for takeoff and waypoint altitudes (PX4 NAV_MC_ALT_RAD is 0.8 m; tighter here)."""

# MAV_CMD / MAV_FRAME numbers used in missions (MAVLink common.xml).
CMD_WAYPOINT, CMD_LOITER_UNLIM, CMD_LOITER_TIME, CMD_RTL, CMD_LAND, CMD_TAKEOFF = 16, 17, 19, 20, 21, 22
FRAME_GLOBAL, FRAME_GLOBAL_REL, FRAME_GLOBAL_INT, FRAME_GLOBAL_REL_INT = 0, 3, 5, 6
NAV_COMMANDS = {CMD_WAYPOINT, CMD_LOITER_UNLIM, CMD_LOITER_TIME, CMD_RTL, CMD_LAND, CMD_TAKEOFF}


def return_height_m(dist_m: float, height_m: float, params: ParamGetter) -> float:
    """Height above home that AUTO.RTL returns at, from the horizontal distance to home and
    the height now [m]: PX4's RTL::calculate_return_alt_from_cone_half_angle
    (src/modules/navigator/rtl.cpp) with home as the destination.

    - RTL_CONE_ANG 0: RTL_RETURN_ALT, or the height now if higher.
    - Within NAV_ACC_RAD of home: twice the distance (no climb straight above home).
    - Within RTL_MIN_DIST: the height of the cone of half-angle RTL_CONE_ANG over home at
      this distance, capped at RTL_RETURN_ALT; outside NAV_ACC_RAD never below
      2 NAV_ACC_RAD (so the way home does not graze the ground).
    - Never below the height now: RTL does not descend before it is home.
    """
    ret = max_ret = params("RTL_RETURN_ALT", 60.0)
    cone_deg = params("RTL_CONE_ANG", 45.0)
    if cone_deg > 0.0:
        acc = params("NAV_ACC_RAD", 10.0)
        if dist_m <= acc:
            ret = 2.0 * dist_m
        else:
            if dist_m <= params("RTL_MIN_DIST", 10.0):
                cone = math.radians(min(max(cone_deg, 1.0), 89.0))
                ret = min(dist_m / math.tan(cone), max_ret)
            ret = max(ret, 2.0 * acc)
    return max(ret, height_m)


def land_speed_m_s(height_m: float, params: ParamGetter) -> float:
    """Descent speed of an automatic landing at ``height_m`` above the ground [m/s]: PX4's
    FlightTaskAuto::_prepareLandSetpoints, ``math::interpolate(dist_to_ground, MPC_LAND_ALT2,
    MPC_LAND_ALT1, MPC_LAND_SPEED, MPC_Z_VEL_MAX_DN)``: MPC_LAND_SPEED up to ALT2, the
    maximum descent speed from ALT1 up, linear between (ALT1 is raised to ALT2 when set
    below it, as FlightTaskAuto's updateParams does). Without a distance sensor PX4 never
    slows to MPC_LAND_CRWL, and the mock has none."""
    alt2 = params("MPC_LAND_ALT2", 5.0)
    alt1 = max(params("MPC_LAND_ALT1", 10.0), alt2)
    slow, fast = params("MPC_LAND_SPEED", 0.7), params("MPC_Z_VEL_MAX_DN", 1.5)
    if height_m <= alt2:
        return slow
    if height_m >= alt1:
        return fast
    return slow + (fast - slow) * (height_m - alt2) / (alt1 - alt2)


@dataclass(frozen=True)
class NavSetpoint:
    """Position setpoint in local NED [m], velocity feed-forward [m/s], yaw [rad]."""

    pos_ned: tuple[float, float, float]
    vel_ned: tuple[float, float, float]
    yaw_rad: float


@dataclass
class _Segment:
    """Uniform straight-line motion from p0 to p1 starting at t0 taking duration_s."""

    p0: np.ndarray
    p1: np.ndarray
    t0: float
    duration_s: float

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        if self.duration_s <= 0.0 or t >= self.t0 + self.duration_s:
            return self.p1, np.zeros(3)
        u = max(0.0, (t - self.t0) / self.duration_s)
        vel = (self.p1 - self.p0) / self.duration_s
        return self.p0 + u * (self.p1 - self.p0), vel

    def done(self, t: float) -> bool:
        return t >= self.t0 + self.duration_s


class _Descent:
    """An automatic landing's setpoint: straight down from ``p0`` to ``p1`` (below the
    ground), advanced tick by tick at :func:`land_speed_m_s` of the vehicle's height above
    ``ground_z`` (PX4 schedules on the estimate's distance to ground), with that speed as
    the velocity feed-forward."""

    def __init__(self, p0: np.ndarray, p1: np.ndarray, t0: float, ground_z: float,
                 params: ParamGetter) -> None:
        self.p0, self.p1 = p0, p1
        self._p = p0.copy()
        self._t = t0
        self._ground_z = ground_z
        self._param = params
        self.vehicle_z = float(p0[2])
        """The vehicle's NED z now [m] (the navigator sets it each tick)."""

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        if self.done(t):
            return self.p1, np.zeros(3)
        speed = land_speed_m_s(self._ground_z - self.vehicle_z, self._param)
        if t > self._t:
            self._p = self._p.copy()
            self._p[2] = min(float(self.p1[2]), float(self._p[2]) + speed * (t - self._t))
            self._t = t
        return self._p, np.array([0.0, 0.0, speed])

    def done(self, t: float) -> bool:
        return float(self._p[2]) >= float(self.p1[2])


class Navigator:
    """Setpoint generation for the non-offboard modes of one vehicle."""

    def __init__(self, params: ParamGetter, mission: MissionSource,
                 origin_lla: tuple[float, float, float]) -> None:
        self._param = params
        self._mission = mission
        self.origin_lla = origin_lla
        self.home_ned = np.zeros(3)
        self.home_yaw_rad = 0.0
        self._home_lla = origin_lla
        self._takeoff_amsl: float | None = None
        self._seg: _Segment | _Descent | None = None
        self._yaw = 0.0
        self._hold_idle = False
        self._phase = ""
        self.current_seq = 0
        self.reached: list[int] = []
        """Mission items reached since the shell last drained this list."""
        self._item_done_at: float | None = None
        self._item_seq_started = -1
        self.mission_finished = False

    # ------------------------------------------------------------------ config
    def set_home(self, pos_ned: np.ndarray, yaw_rad: float) -> None:
        """Home = this position (PX4 sets home at arming)."""
        self.home_ned = np.array(pos_ned, dtype=float)
        self.home_yaw_rad = yaw_rad
        self._home_lla = self.ned_to_lla(self.home_ned)

    def home_lla(self) -> tuple[float, float, float]:
        """Home as (lat_deg, lon_deg, alt_m AMSL)."""
        return self._home_lla

    def ned_to_lla(self, pos_ned: np.ndarray) -> tuple[float, float, float]:
        """Local NED -> geodetic through pymap3d (WGS-84)."""
        lat0, lon0, h0 = self.origin_lla
        lat, lon, h = pymap3d.ned2geodetic(float(pos_ned[0]), float(pos_ned[1]), float(pos_ned[2]),
                                           lat0, lon0, h0)
        return float(lat), float(lon), float(h)

    def lla_to_ned(self, lat_deg: float, lon_deg: float, alt_amsl_m: float) -> tuple[float, float, float]:
        """Geodetic (WGS-84, AMSL) -> local NED about the world's origin, through pymap3d."""
        n, e, d = pymap3d.geodetic2ned(lat_deg, lon_deg, alt_amsl_m, *self.origin_lla)
        return float(n), float(e), float(d)

    def set_takeoff_altitude_amsl(self, alt_amsl_m: float | None) -> None:
        """NAV_TAKEOFF param7 (AMSL); None = MIS_TAKEOFF_ALT above home."""
        self._takeoff_amsl = alt_amsl_m

    def takeoff_height_m(self) -> float:
        """Takeoff height above home [m]."""
        if self._takeoff_amsl is not None:
            return self._takeoff_amsl - self.home_lla()[2]
        return self._param("MIS_TAKEOFF_ALT", 2.5)

    # ------------------------------------------------------------------ mission
    def has_mission(self) -> bool:
        """True when a non-empty mission is loaded."""
        return len(self._mission()) > 0

    def mission_count(self) -> int:
        """Number of items of the loaded mission."""
        return len(self._mission())

    def set_current(self, seq: int) -> bool:
        """Make ``seq`` the current mission item (DO_SET_MISSION_CURRENT)."""
        if not 0 <= seq < len(self._mission()):
            return False
        self.current_seq = seq
        self._item_seq_started = -1
        self.mission_finished = False
        return True

    def _item_ned(self, item: Any, pos_ned: np.ndarray) -> np.ndarray:
        """Local NED of a stored item (x, y in degE7 for every global frame, as stored)."""
        frame = int(item.frame)
        lat, lon = item.x / DEGE7_PER_DEG, item.y / DEGE7_PER_DEG
        if frame in (FRAME_GLOBAL_REL, FRAME_GLOBAL_REL_INT):
            alt = self.home_lla()[2] + float(item.z)
        else:
            alt = float(item.z)
        if lat == 0.0 and lon == 0.0:  # "current position" in PX4 missions
            _, _, d = pymap3d.geodetic2ned(*self.origin_lla[:2], alt, *self.origin_lla)
            return np.array([float(pos_ned[0]), float(pos_ned[1]), float(d)])
        n, e, d = pymap3d.geodetic2ned(lat, lon, alt, *self.origin_lla)
        return np.array([float(n), float(e), float(d)])

    # ------------------------------------------------------------------ modes
    def enter(self, mode: Px4Mode, pos_ned: np.ndarray, yaw_rad: float, t_s: float) -> None:
        """Start ``mode`` from the current position and heading."""
        p = np.array(pos_ned, dtype=float)
        self._yaw = yaw_rad
        self._hold_idle = False
        self._phase = ""
        if mode == MODE_TAKEOFF:
            target = p.copy()
            target[2] = self.home_ned[2] - self.takeoff_height_m()
            self._seg = self._segment(p, target, t_s, self._param("MPC_TKO_SPEED", 1.5))
        elif mode == MODE_LAND:
            self._start_land(p, t_s)
        elif mode == MODE_RTL:
            self._phase = "climb"
            target = p.copy()
            dist = float(np.hypot(*(p[:2] - self.home_ned[:2])))
            target[2] = self.home_ned[2] - return_height_m(dist, float(self.home_ned[2] - p[2]), self._param)
            self._seg = self._segment(p, target, t_s, self._param("MPC_Z_V_AUTO_UP", 3.0))
        elif mode == MODE_MISSION:
            self._item_seq_started = -1
            self._seg = _Segment(p, p, t_s, 0.0)
        else:
            self._seg = _Segment(p, p, t_s, 0.0)
            self._hold_idle = mode in (MODE_LOITER, MODE_POSCTL, MODE_ALTCTL, MODE_STABILIZED)

    def _segment(self, p0: np.ndarray, p1: np.ndarray, t0: float, speed_m_s: float) -> _Segment:
        dist = float(np.linalg.norm(p1 - p0))
        return _Segment(p0, p1, t0, dist / max(speed_m_s, 1e-3))

    def _start_land(self, p: np.ndarray, t_s: float) -> None:
        self._phase = "land"
        target = p.copy()
        target[2] = self.home_ned[2] + LAND_OVERSHOOT_M
        target[2] = max(target[2], LAND_OVERSHOOT_M)
        self._seg = _Descent(p, target, t_s, float(self.home_ned[2]), self._param)

    def descending(self) -> bool:
        """True while an RTL or landing descent is under way."""
        return self._phase == "land"

    def setpoint(self, mode: Px4Mode, t_s: float, pos_ned: np.ndarray, vel_ned: np.ndarray,
                 landed: bool) -> NavSetpoint | None:
        """Setpoint for this tick, or None for motors at idle (on the ground)."""
        if self._seg is None:
            self.enter(mode, pos_ned, self._yaw, t_s)
        if mode == MODE_MISSION:
            self._mission_step(t_s, np.asarray(pos_ned), landed)
        elif mode == MODE_RTL:
            self._rtl_step(t_s)
        if landed and (self._hold_idle or self._phase == "land" or self.mission_finished):
            return None
        assert self._seg is not None
        if isinstance(self._seg, _Descent):
            self._seg.vehicle_z = float(pos_ned[2])
        p, v = self._seg.at(t_s)
        return NavSetpoint((float(p[0]), float(p[1]), float(p[2])),
                           (float(v[0]), float(v[1]), float(v[2])), self._yaw)

    def reposition(self, lat_deg: float | None, lon_deg: float | None, alt_amsl_m: float | None,
                   yaw_rad: float | None, pos_ned: np.ndarray, t_s: float) -> None:
        """Fly from ``pos_ned`` to the given point at MPC_XY_CRUISE and hold there (None
        keeps the current coordinate / heading)."""
        p = np.array(pos_ned, dtype=float)
        cur_lat, cur_lon, cur_alt = self.ned_to_lla(p)
        lat = cur_lat if lat_deg is None else lat_deg
        lon = cur_lon if lon_deg is None else lon_deg
        alt = cur_alt if alt_amsl_m is None else alt_amsl_m
        n, e, d = pymap3d.geodetic2ned(lat, lon, alt, *self.origin_lla)
        target = np.array([float(n), float(e), float(d)])
        if yaw_rad is not None:
            self._yaw = yaw_rad
        self._seg = self._segment(p, target, t_s, self._param("MPC_XY_CRUISE", 5.0))
        self._hold_idle = True
        self._phase = ""

    def hold_at_target(self, t_s: float) -> None:
        """Hold at the end of the current segment (AUTO.LOITER after a takeoff)."""
        target = self._seg.p1 if self._seg is not None else self.home_ned
        self._seg = _Segment(target, target, t_s, 0.0)
        self._hold_idle = True
        self._phase = ""

    def takeoff_done(self, t_s: float, pos_ned: np.ndarray) -> bool:
        """True when the takeoff climb finished and the altitude is within REACHED_ALT_M."""
        if self._seg is None:
            return False
        return self._seg.done(t_s) and abs(float(pos_ned[2]) - float(self._seg.p1[2])) < REACHED_ALT_M

    def _rtl_step(self, t_s: float) -> None:
        assert self._seg is not None
        if not self._seg.done(t_s):
            return
        p = self._seg.p1
        if self._phase == "climb":
            self._phase = "return"
            target = np.array([self.home_ned[0], self.home_ned[1], p[2]])
            self._seg = self._segment(p, target, t_s, self._param("MPC_XY_CRUISE", 5.0))
        elif self._phase == "return":
            # RtlDirect: descend to RTL_DESCEND_ALT above home first when higher (at the
            # auto descent speed), then land (RTL_LAND_DELAY 0: at once)
            descend_z = self.home_ned[2] - self._param("RTL_DESCEND_ALT", 30.0)
            if p[2] < descend_z - 1e-6:
                self._phase = "descend"
                target = np.array([p[0], p[1], descend_z])
                self._seg = self._segment(p, target, t_s, self._param("MPC_Z_V_AUTO_DN", 1.5))
            else:
                self._start_land(p, t_s)
        elif self._phase == "descend":
            self._start_land(p, t_s)

    def _mission_step(self, t_s: float, pos_ned: np.ndarray, landed: bool) -> None:
        items = self._mission()
        if self.mission_finished or not items:
            return
        if self.current_seq >= len(items):
            self.mission_finished = True
            return
        item = items[self.current_seq]
        cmd = int(item.command)
        assert self._seg is not None
        if self._item_seq_started != self.current_seq:
            self._item_seq_started = self.current_seq
            self._item_done_at = None
            start = self._seg.at(t_s)[0]
            if cmd not in NAV_COMMANDS:
                self._advance(t_s, reached=False)
                return
            if cmd == CMD_RTL:
                target = np.array([self.home_ned[0], self.home_ned[1], start[2]])
            else:
                target = self._item_ned(item, pos_ned)
            if cmd == CMD_TAKEOFF:
                target[:2] = start[:2]
                speed = self._param("MPC_TKO_SPEED", 1.5)
            else:
                speed = self._param("MPC_XY_CRUISE", 5.0)
            if cmd == CMD_LAND or cmd == CMD_RTL:
                target_hover = target.copy()
                target_hover[2] = start[2]
                self._seg = self._segment(start, target_hover, t_s, speed)
                self._phase = "to_land"
            else:
                self._seg = self._segment(start, target, t_s, speed)
                self._phase = ""
            if math.isfinite(float(item.param4)) and cmd == CMD_WAYPOINT:
                self._yaw = math.radians(float(item.param4))
            return
        if self._phase == "to_land":
            if self._seg.done(t_s):
                self._start_land(self._seg.p1, t_s)
            return
        if self._phase == "land":
            if landed:
                self._advance(t_s, reached=True)
                self.mission_finished = True
            return
        if not self._seg.done(t_s):
            return
        err = pos_ned - self._seg.p1
        radius = float(item.param2) if cmd == CMD_WAYPOINT and float(item.param2) > 0 else \
            self._param("NAV_ACC_RAD", 2.0)
        if self._item_done_at is None:
            if float(np.linalg.norm(err[:2])) <= radius and abs(float(err[2])) <= max(REACHED_ALT_M, radius):
                self._item_done_at = t_s
                self.reached.append(self.current_seq)
            else:
                return
        if cmd == CMD_LOITER_UNLIM:
            return
        hold = float(item.param1) if cmd in (CMD_WAYPOINT, CMD_LOITER_TIME) else 0.0
        if not math.isfinite(hold):
            hold = 0.0
        if t_s - self._item_done_at >= hold:
            self._advance(t_s, reached=False)

    def _advance(self, t_s: float, reached: bool) -> None:
        if reached:
            self.reached.append(self.current_seq)
        if self.current_seq + 1 < len(self._mission()):
            self.current_seq += 1
        else:
            self.mission_finished = True
