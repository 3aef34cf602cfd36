"""What the world publishes of each vehicle every tick: the estimator's output, the
setpoints its loops are given, the estimator's health and origin. The world (plant and
flight controller) fills these records; PX4's streams (``sitl_mock.px4.telemetry``) read
them. Plain records: they import nothing of the mock."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class AttitudeSetpoint:
    """The attitude loop's input: q body->NED [w, x, y, z], body rates FRD [rad/s] (the
    setpoint's rates: feed-forward with an attitude target, the target itself in rate
    mode), collective thrust normalized 0..1 (|thrust_body| in PX4)."""

    q_wxyz: tuple[float, float, float, float]
    rates_frd: tuple[float, float, float]
    thrust_norm: float


@dataclass(frozen=True)
class PositionSetpointSample:
    """The position loop's input in the world (mission) NED frame: position [m] (NaN on an
    axis flown by velocity only), velocity feed-forward [m/s], yaw [rad]."""

    pos_ned: tuple[float, float, float]
    vel_ned: tuple[float, float, float]
    yaw_rad: float


@dataclass(frozen=True)
class EstimatorHealth:
    """ESTIMATOR_STATUS contents: innovation test ratios (1 = at the gate) and 1-sigma
    accuracies [m]."""

    vel_ratio: float = 0.0
    pos_horiz_ratio: float = 0.0
    pos_vert_ratio: float = 0.0
    pos_horiz_accuracy_m: float = 0.0
    pos_vert_accuracy_m: float = 0.0


_NO_ESTIMATOR_ERROR = EstimatorHealth()


@dataclass(frozen=True)
class EstimatorOrigin:
    """A vehicle's estimator origin: the point its local frame is measured from.

    ``ned_m`` is that point in the world (mission) NED frame [m], ``lla`` its geodetic
    position (lat deg, lon deg, alt m AMSL), published as GPS_GLOBAL_ORIGIN. The local
    frame is the world frame moved to ``ned_m`` (axes kept): over a swarm's extent this
    differs from the tangent plane at ``lla`` by |origin| * |offset| / R_earth, below a
    millimetre for a few hundred metres."""

    ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    lla: tuple[float, float, float] | None = None


@dataclass(frozen=True)
class TelemetrySample:
    """Everything one vehicle publishes at one tick (what PX4's estimator would output).

    Frames: NED position/velocity [m, m/s] in the world (mission) frame, attitude q
    body->NED [w, x, y, z], rates and IMU in FRD [rad/s, m/s^2 specific force]. Geodetic
    from the world's NED origin. A link publishes the position about the vehicle's
    :class:`EstimatorOrigin`.
    """

    t_us: int
    pos_ned: tuple[float, float, float]
    vel_ned: tuple[float, float, float]
    q_wxyz: tuple[float, float, float, float]
    rates_frd: tuple[float, float, float]
    accel_frd: tuple[float, float, float]
    gyro_frd: tuple[float, float, float]
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    rel_alt_m: float
    vel_frd: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Velocity in body FRD [m/s] (ODOMETRY's child frame), from the published attitude."""
    time_unix_us: int = 0
    """The world's simulated UTC [us since 1970] at ``t_us`` (SYSTEM_TIME.time_unix_usec):
    the same for every vehicle of the world (clock.py)."""
    att_sp: AttitudeSetpoint | None = None
    """What the attitude loop is given (ATTITUDE_TARGET); None with the motors off."""
    pos_sp: PositionSetpointSample | None = None
    """What the position loop is given (POSITION_TARGET_LOCAL_NED); None when it does not run."""
    estimator: EstimatorHealth = _NO_ESTIMATOR_ERROR
    """Test ratios and accuracies of the published estimate (ESTIMATOR_STATUS)."""


@dataclass
class SampleBlock:
    """Every vehicle's :class:`TelemetrySample` of one tick as columns: row i is vehicle
    i. The streams of a whole swarm are filled from these arrays at once
    (``sitl_mock.px4.stream_batch``); :meth:`sample` gives one vehicle's record for the
    messages filled one by one. Shapes (N, 3) unless noted; frames as in TelemetrySample."""

    t_us: int
    time_unix_us: int
    pos_ned: Any
    vel_ned: Any
    q_wxyz: Any
    """(N, 4)"""
    rates_frd: Any
    accel_frd: Any
    gyro_frd: Any
    lat_deg: Any
    """(N,), as lon_deg, alt_amsl_m and rel_alt_m"""
    lon_deg: Any
    alt_amsl_m: Any
    rel_alt_m: Any
    vel_frd: Any
    att_on: Any
    """(N,) bool: the attitude loop runs (TelemetrySample.att_sp is not None)."""
    att_q_wxyz: Any
    """(N, 4)"""
    att_rates_frd: Any
    att_thrust_norm: Any
    """(N,)"""
    pos_on: Any
    """(N,) bool: the position loop runs (TelemetrySample.pos_sp is not None)."""
    pos_sp_ned: Any
    """NaN on an axis flown by velocity only"""
    vel_sp_ned: Any
    yaw_sp_rad: Any
    """(N,)"""
    estimator: Any
    """(N, 5): EstimatorHealth's fields in order"""
    _rows: list[TelemetrySample | None] | None = None

    @property
    def n(self) -> int:
        """Number of vehicles."""
        return len(self.lat_deg)

    def sample(self, i: int) -> TelemetrySample:
        """Vehicle ``i``'s record (built once per block)."""
        if self._rows is None:
            self._rows = [None] * self.n
        row = self._rows[i]
        if row is None:
            att = (AttitudeSetpoint(_tuple(self.att_q_wxyz[i]), _tuple(self.att_rates_frd[i]),
                                    float(self.att_thrust_norm[i])) if self.att_on[i] else None)
            pos = (PositionSetpointSample(_tuple(self.pos_sp_ned[i]), _tuple(self.vel_sp_ned[i]),
                                          float(self.yaw_sp_rad[i])) if self.pos_on[i] else None)
            row = TelemetrySample(
                self.t_us, _tuple(self.pos_ned[i]), _tuple(self.vel_ned[i]), _tuple(self.q_wxyz[i]),
                _tuple(self.rates_frd[i]), _tuple(self.accel_frd[i]), _tuple(self.gyro_frd[i]),
                float(self.lat_deg[i]), float(self.lon_deg[i]), float(self.alt_amsl_m[i]),
                float(self.rel_alt_m[i]), _tuple(self.vel_frd[i]), self.time_unix_us, att, pos,
                EstimatorHealth(*self.estimator[i].tolist()))
            self._rows[i] = row
        return row

    def samples(self) -> list[TelemetrySample]:
        """Every vehicle's record, in order."""
        return [self.sample(i) for i in range(self.n)]


def _tuple(row: Any) -> tuple:
    return tuple(row.tolist())
