"""Plausibility gate for what arrives from our own vehicle's sysid (pure: messages in, verdicts out).

The link passes on every frame that carries the autopilot's sysid and compid 1, and
anyone on the network can send such a frame: a spoofer, a corrupted frame whose CRC
happens to match, a buggy bridge. A message this gate refuses is a bad measurement:
counted by reason and dropped before it reaches the agent, never an exception. It checks:

- every float field the companion reads is finite, and within what a vehicle can report
  (``InputGateConfig``: position, speed, geodetic ranges);
- quaternions have unit norm (``quat_norm_tolerance``);
- HEARTBEAT: the identified autopilot and vehicle type, MAVLink version 3, the custom-mode
  flag set, a decodable PX4 mode with PX4's zero low 16 bits;
- COMMAND_ACK: a MAV_RESULT value;
- HOME_POSITION: once known, not moved by more than ``max_home_shift_m`` (PX4 sets home
  again when it arms, where it stands);
- SYSTEM_TIME: UTC within [``utc_min_s``, ``utc_max_s``]; once known, the UTC - boot offset
  does not move by more than ``max_utc_shift_s``;
- time per stream (HIGHRES_IMU, ATTITUDE_QUATERNION, LOCAL_POSITION_NED, SYSTEM_TIME):
  never backwards, and not more than ``max_forward_s`` ahead of the stream's last
  accepted sample. A vehicle whose clock really moved on (a link gap) is followed
  again after ``rejoin_samples`` consecutive samples, each at most ``rejoin_step_s``
  after the one before (spoofed or random times are not a sequence). Equal times pass
  (the mock's start-up hold repeats its t = 0 tick).

Rejected messages change nothing: no clock, no last value.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, fields

from companion.link.wire import MODE_FLAG_CUSTOM_MODE_ENABLED, Px4Mode
from companion.units import MS_PER_S

_MAV_RESULT_MAX = 9     # MAV_RESULT_COMMAND_UNSUPPORTED_MAV_FRAME, the largest in common.xml
_MAVLINK_VERSION = 3    # HEARTBEAT.mavlink_version of every MAVLink 2 stack


@dataclass(frozen=True)
class InputGateConfig:
    """Limits of what a vehicle can report; each with its source."""

    max_abs_position_m: float = 1.0e5
    """|local NED position| [m]: 100 km from the estimator origin, beyond any multirotor's range."""
    max_speed_m_s: float = 100.0
    """|velocity| [m/s]: racing quadrotors reach ~50 m/s; twice that is no airframe."""
    quat_norm_tolerance: float = 0.01
    """|norm - 1| of a float32 unit quaternion (companion.core.ekf uses the same)."""
    max_forward_s: float = 1.0
    """A stream's time may step ahead this much [s]: PX4 calls a 1 s silence a lost link."""
    rejoin_samples: int = 5
    """Consecutive self-consistent samples that re-anchor a stream's clock (0.1 s at 50 Hz)."""
    rejoin_step_s: float = 0.25
    """Largest step between the samples of a re-anchoring run [s] (PX4's slowest used stream, 5 Hz, is 0.2 s)."""
    max_home_shift_m: float = 5.0
    """A new HOME_POSITION may lie this far from the known one [m]: PX4 re-sets home at arming, on the spot."""
    utc_min_s: float = 1.4200704e9
    """Earliest plausible UTC [s]: 2015-01-01 (MAVLink 2's signing epoch)."""
    utc_max_s: float = 4.1024448e9
    """Latest plausible UTC [s]: 2100-01-01."""
    max_utc_shift_s: float = 1.0
    """Change of the UTC - boot offset accepted once known [s] (PX4 keeps it within ms)."""

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"InputGateConfig.{f.name} must be finite and > 0, got {v!r}")


class _StreamClock:
    """Time of one stream: monotonic, bounded steps, re-anchored by a consistent run."""

    def __init__(self, cfg: InputGateConfig) -> None:
        self.cfg = cfg
        self.last: float | None = None
        self._run: list[float] = []

    def check(self, t_s: float) -> str | None:
        """None when ``t_s`` is accepted (and the clock advanced), else the reason."""
        c = self.cfg
        if self.last is None or self.last <= t_s <= self.last + c.max_forward_s:
            self.last, self._run = t_s, []
            return None
        if self._run and self._run[-1] <= t_s <= self._run[-1] + c.rejoin_step_s:
            self._run.append(t_s)
        else:
            self._run = [t_s]
        if len(self._run) >= c.rejoin_samples:
            self.last, self._run = t_s, []
            return None
        return "time_backwards" if t_s < self.last else "time_jump"


class InputGate:
    """Checks each message from our vehicle's sysid; ``counts`` by reason of what it refused."""

    def __init__(self, autopilot: int | None = None, vehicle_type: int | None = None,
                 config: InputGateConfig | None = None) -> None:
        self.cfg = config or InputGateConfig()
        self.autopilot, self.vehicle_type = autopilot, vehicle_type
        self.counts: Counter[str] = Counter()
        self.accepted = 0
        self._clocks = {k: _StreamClock(self.cfg) for k in ("imu", "attitude", "position", "system_time")}
        self._home_ned_m: tuple[float, float, float] | None = None
        self._utc_offset_s: float | None = None

    @property
    def rejected(self) -> int:
        return sum(self.counts.values())

    def check(self, msg) -> bool:  # type: ignore[no-untyped-def]
        """True when ``msg`` may be used; otherwise counted under its reason."""
        reason = self._reason(msg)
        if reason is None:
            self.accepted += 1
            return True
        self.counts[reason] += 1
        return False

    # ------------------------------------------------------------ per type
    def _reason(self, msg) -> str | None:  # type: ignore[no-untyped-def]
        mtype = msg.get_type()
        c = self.cfg
        if mtype == "HIGHRES_IMU":
            if not _finite(msg.xacc, msg.yacc, msg.zacc, msg.xgyro, msg.ygyro, msg.zgyro):
                return "non_finite"
            return self._clocks["imu"].check(msg.time_usec / 1e6)
        if mtype == "ATTITUDE_QUATERNION":
            q = (msg.q1, msg.q2, msg.q3, msg.q4)
            if not _finite(*q, msg.rollspeed, msg.pitchspeed, msg.yawspeed):
                return "non_finite"
            if abs(math.sqrt(sum(v * v for v in q)) - 1.0) > c.quat_norm_tolerance:
                return "bad_quaternion"
            return self._clocks["attitude"].check(msg.time_boot_ms / MS_PER_S)
        if mtype == "LOCAL_POSITION_NED":
            p, v = (msg.x, msg.y, msg.z), (msg.vx, msg.vy, msg.vz)
            if not _finite(*p, *v):
                return "non_finite"
            if _norm(p) > c.max_abs_position_m or _norm(v) > c.max_speed_m_s:
                return "implausible"
            return self._clocks["position"].check(msg.time_boot_ms / MS_PER_S)
        if mtype == "HOME_POSITION":
            return self._home(msg)
        if mtype == "SYSTEM_TIME":
            return self._system_time(msg)
        if mtype == "HEARTBEAT":
            return self._heartbeat(msg)
        if mtype == "COMMAND_ACK":
            return None if 0 <= msg.result <= _MAV_RESULT_MAX else "implausible"
        return None

    def _home(self, msg) -> str | None:  # type: ignore[no-untyped-def]
        c = self.cfg
        p = (msg.x, msg.y, msg.z)
        if not _finite(*p):
            return "non_finite"
        lat, lon, alt_m = msg.latitude * 1e-7, msg.longitude * 1e-7, msg.altitude * 1e-3
        if abs(lat) > 90.0 or abs(lon) > 180.0 or not -1.0e3 <= alt_m <= 1.0e4 or _norm(p) > c.max_abs_position_m:
            return "implausible"  # altitude AMSL: the Dead Sea shore to above Everest
        if self._home_ned_m is not None and _norm(tuple(a - b for a, b in zip(p, self._home_ned_m))) > c.max_home_shift_m:
            return "implausible"
        self._home_ned_m = (float(p[0]), float(p[1]), float(p[2]))
        return None

    def _system_time(self, msg) -> str | None:  # type: ignore[no-untyped-def]
        c = self.cfg
        if msg.time_unix_usec == 0:
            return None  # PX4 sends 0 until it has a UTC source; the decoder skips it
        utc_s, boot_s = msg.time_unix_usec / 1e6, msg.time_boot_ms / MS_PER_S
        if not c.utc_min_s <= utc_s <= c.utc_max_s:
            return "implausible"
        offset = utc_s - boot_s
        if self._utc_offset_s is not None and abs(offset - self._utc_offset_s) > c.max_utc_shift_s:
            return "time_jump"
        reason = self._clocks["system_time"].check(boot_s)
        if reason is None:
            self._utc_offset_s = offset
        return reason

    def _heartbeat(self, msg) -> str | None:  # type: ignore[no-untyped-def]
        if self.autopilot is not None and msg.autopilot != self.autopilot:
            return "implausible"
        if self.vehicle_type is not None and msg.type != self.vehicle_type:
            return "implausible"
        if msg.mavlink_version != _MAVLINK_VERSION or not msg.base_mode & MODE_FLAG_CUSTOM_MODE_ENABLED:
            return "implausible"
        if msg.custom_mode & 0xFFFF:
            return "implausible"  # PX4 puts its modes in the upper 16 bits only
        try:
            Px4Mode.from_custom_mode(msg.custom_mode)
        except ValueError:
            return "implausible"
        return None


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def _norm(v: tuple[float, ...]) -> float:
    return math.sqrt(sum(x * x for x in v))
