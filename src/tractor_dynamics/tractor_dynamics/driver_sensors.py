"""A real tractor's raw sensors, made from the plant's true state (the realism layer's other
output beside the fused ``/tractor/odom``): what a GNSS receiver driver (nmea_navsat_driver),
an IMU driver and the wheel encoders publish, for robot_localization to fuse.

* :class:`GnssReceiver` -- ``sensor_msgs/NavSatFix`` at the receiver's rate from the true
  *antenna* position (an offset from ``base_link``, published as the static ``base_link ->
  gps_link`` transform), projected from the local ENU frame (``odom``) to latitude/longitude
  at a datum with pyproj (the tangent plane of WGS84 at the datum: what navsat_transform_node
  inverts with ``use_local_cartesian``). Its fix status and covariance follow the profile:
  RTK fixed (``STATUS_GBAS_FIX``, the profile's position noise), the RTK-float episode
  (``STATUS_SBAS_FIX``, the float noise), a dropout (no message).
* :class:`ImuSensor` -- ``sensor_msgs/Imu``: ENU yaw (0 = east, counter-clockwise) and yaw
  rate with the profile's heading noise and bias and yaw-rate noise.
* :func:`wheel_odometry` -- the wheels' twist: rear-wheel speed and v tan(phi) / L.

All seeded: the same parameters give the same numbers.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass
from typing import NamedTuple

from tractor_common.params import ParamSpec
from tractor_common.samples import OdometrySample

# sensor_msgs/NavSatStatus
STATUS_NO_FIX, STATUS_FIX, STATUS_SBAS_FIX, STATUS_GBAS_FIX = -1, 0, 1, 2
SERVICE_GPS = 1
GRAVITY = 9.80665  # [m/s^2]

DRIVER_SENSOR_PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec("driver_sensors", False, "Publish a real tractor's raw sensors: NavSatFix on /tractor/gps/fix, Imu on /tractor/imu/data, wheel odometry on /tractor/wheel/odometry, the static base_link -> gps_link and imu_link transforms"),
    ParamSpec("gnss_rate", 10.0, "Sensors: rate of the GNSS fixes", "Hz", 0.0, 100.0, min_exclusive=True),
    ParamSpec("gnss_antenna_x", 1.0, "Sensors: GNSS antenna ahead of base_link (the rear axle)", "m", -20.0, 20.0),
    ParamSpec("gnss_antenna_y", 0.0, "Sensors: GNSS antenna left of base_link", "m", -20.0, 20.0),
    ParamSpec("gnss_antenna_z", 2.5, "Sensors: GNSS antenna above base_link", "m", -5.0, 10.0),
    ParamSpec("datum_latitude", 52.0, "Sensors: latitude of the odom origin (WGS84)", "deg", -90.0, 90.0),
    ParamSpec("datum_longitude", 5.6, "Sensors: longitude of the odom origin (WGS84)", "deg", -180.0, 180.0),
    ParamSpec("datum_altitude", 10.0, "Sensors: ellipsoidal height of the odom origin", "m", -1000.0, 10000.0),
    ParamSpec("gnss_dropout_start", -1.0, "Sensors: start of a GNSS dropout, no fixes (negative: none)", "s", -1.0, 1e6),
    ParamSpec("gnss_dropout_duration", 0.0, "Sensors: length of the GNSS dropout", "s", 0.0, 1e6),
    ParamSpec("publish_odom_tf", True, "Publish odom -> base_link on /tf (false: a localisation, e.g. robot_localization's ekf_node, publishes it)"),
)


@dataclass(frozen=True)
class GnssParams:
    rate: float = 10.0  # [Hz]
    antenna: tuple[float, float, float] = (1.0, 0.0, 2.5)  # in base_link [m]
    datum: tuple[float, float, float] = (52.0, 5.6, 10.0)  # latitude, longitude [deg], height [m]
    position_noise: float = 0.0  # RTK fixed, 1 sigma [m]
    float_start: float = -1.0  # [s]; negative: none
    float_duration: float = 0.0  # [s]
    float_position_noise: float = 0.0  # [m]
    dropout_start: float = -1.0  # [s]; negative: none
    dropout_duration: float = 0.0  # [s]
    heading_noise: float = 0.0  # IMU yaw, 1 sigma [rad]
    heading_bias_walk: float = 0.0  # [rad/sqrt(s)]
    bias_time_constant: float = 60.0  # [s]
    yaw_rate_noise: float = 0.0  # [rad/s]
    speed_noise: float = 0.0  # wheel odometry [m/s]
    seed: int = 0

    @property
    def period_ns(self) -> int:
        return round(1e9 / self.rate)


class NavSatSample(NamedTuple):
    stamp_ns: int
    latitude: float  # [deg]
    longitude: float  # [deg]
    altitude: float  # [m]
    status: int  # STATUS_*
    horizontal_variance: float  # [m^2], east and north
    vertical_variance: float  # [m^2]


class ImuSample(NamedTuple):
    stamp_ns: int
    yaw: float  # ENU [rad]
    yaw_rate: float  # [rad/s]
    yaw_variance: float  # [rad^2]
    yaw_rate_variance: float  # [(rad/s)^2]


class WheelOdometrySample(NamedTuple):
    stamp_ns: int
    speed: float  # rear-wheel speed [m/s]
    yaw_rate: float  # v tan(phi) / L [rad/s]
    speed_variance: float
    yaw_rate_variance: float


def _in(t: float, start: float, duration: float) -> bool:
    return start >= 0.0 and start <= t < start + duration


class LocalTangentPlane:
    """ENU [m] at a datum <-> WGS84 latitude, longitude [deg] and ellipsoidal height [m]."""

    def __init__(self, latitude: float, longitude: float, altitude: float) -> None:
        from pyproj import Transformer

        self._transformer = Transformer.from_pipeline(
            "+proj=pipeline +step +proj=unitconvert +xy_in=deg +xy_out=rad +step +proj=cart +ellps=WGS84 "
            f"+step +proj=topocentric +lat_0={latitude!r} +lon_0={longitude!r} +h_0={altitude!r} +ellps=WGS84"
        )

    def to_geodetic(self, east: float, north: float, up: float) -> tuple[float, float, float]:
        longitude, latitude, height = self._transformer.transform(east, north, up, direction="INVERSE")
        return latitude, longitude, height

    def to_enu(self, latitude: float, longitude: float, height: float) -> tuple[float, float, float]:
        return self._transformer.transform(longitude, latitude, height)


def antenna_position(truth: OdometrySample, antenna: tuple[float, float, float]) -> tuple[float, float, float]:
    """The antenna in odom: base_link's position plus the offset rotated by the yaw (flat ground)."""
    c, s = math.cos(truth.yaw), math.sin(truth.yaw)
    ax, ay, az = antenna
    return truth.x + c * ax - s * ay, truth.y + s * ax + c * ay, az


class GnssReceiver:
    """Fixes at the receiver's rate; :meth:`fix` returns None between fixes and in a dropout."""

    def __init__(self, params: GnssParams) -> None:
        self.params = params
        self.plane = LocalTangentPlane(*params.datum)
        self._rng = random.Random(params.seed + 7919)  # apart from the localisation sensor's draws
        self._next_ns: int | None = None

    def fix(self, truth: OdometrySample) -> NavSatSample | None:
        p = self.params
        if self._next_ns is not None and truth.stamp_ns < self._next_ns:
            return None
        self._next_ns = (truth.stamp_ns if self._next_ns is None else self._next_ns) + p.period_ns
        t = truth.stamp_ns / 1e9
        if _in(t, p.dropout_start, p.dropout_duration):
            return None
        floating = _in(t, p.float_start, p.float_duration)
        sigma = p.float_position_noise if floating else p.position_noise
        east, north, up = antenna_position(truth, p.antenna)
        if sigma > 0.0:
            east += self._rng.gauss(0.0, sigma)
            north += self._rng.gauss(0.0, sigma)
            up += self._rng.gauss(0.0, 2.0 * sigma)
        latitude, longitude, height = self.plane.to_geodetic(east, north, up)
        # A receiver never reports zero: 1 mm at least (robot_localization inverts it).
        variance = max(sigma, 0.001) ** 2
        return NavSatSample(truth.stamp_ns, latitude, longitude, height, STATUS_SBAS_FIX if floating else STATUS_GBAS_FIX,
                            variance, 4.0 * variance)


class ImuSensor:
    """ENU yaw and yaw rate of the true state with the profile's noise and heading bias."""

    def __init__(self, params: GnssParams) -> None:
        self.params = params
        self._rng = random.Random(params.seed + 104729)
        self._bias = 0.0
        self._last_t: float | None = None

    def measure(self, truth: OdometrySample) -> ImuSample:
        p, gauss = self.params, self._rng.gauss
        t = truth.stamp_ns / 1e9
        dt = 0.0 if self._last_t is None else max(0.0, t - self._last_t)
        self._last_t = t
        if p.heading_bias_walk > 0.0:
            self._bias = self._bias * math.exp(-dt / p.bias_time_constant) + gauss(0.0, p.heading_bias_walk * math.sqrt(dt))
        yaw = truth.yaw + self._bias + (gauss(0.0, p.heading_noise) if p.heading_noise > 0.0 else 0.0)
        rate = truth.yaw_rate + (gauss(0.0, p.yaw_rate_noise) if p.yaw_rate_noise > 0.0 else 0.0)
        yaw_variance = max(p.heading_noise**2 + p.heading_bias_walk**2 * p.bias_time_constant / 2.0, 1e-6)
        return ImuSample(truth.stamp_ns, math.remainder(yaw, math.tau), rate, yaw_variance, max(p.yaw_rate_noise**2, 1e-8))


def wheel_odometry(truth: OdometrySample, steer_angle: float, wheelbase: float, params: GnssParams,
                   rng: random.Random) -> WheelOdometrySample:
    """The wheels' twist: the rear-wheel speed (with the profile's speed noise) and the yaw rate
    the steering angle gives it (eq. 1), in base_link."""
    speed = truth.speed + (rng.gauss(0.0, params.speed_noise) if params.speed_noise > 0.0 else 0.0)
    variance = max(params.speed_noise**2, 1e-4)
    return WheelOdometrySample(truth.stamp_ns, speed, speed * math.tan(steer_angle) / wheelbase, variance, 4.0 * variance)


SENSOR_TOPIC_KEYS = ("gps_fix", "imu", "wheel_odometry", "tf_static")


class DriverSensors:
    """The three raw sensors of a tractor, read at each publish tick of the dynamics."""

    def __init__(self, params: GnssParams, wheelbase: float) -> None:
        self.params = params
        self.wheelbase = wheelbase
        self.gnss = GnssReceiver(params)
        self.imu = ImuSensor(params)
        self._wheel_rng = random.Random(params.seed + 15485863)

    def frames(self) -> dict[str, tuple[float, float, float]]:
        """The static transforms base_link -> sensor frame (gps_link at the antenna, imu_link at base_link)."""
        return {"gps_link": self.params.antenna, "imu_link": (0.0, 0.0, 0.0)}

    def samples(self, truth: OdometrySample, steer_angle: float) -> tuple[tuple[str, object], ...]:
        """(topic key, sample) of the true state ``truth``: the fix when one is due, the IMU and
        the wheel odometry."""
        out: list[tuple[str, object]] = []
        fix = self.gnss.fix(truth)
        if fix is not None:
            out.append(("gps_fix", fix))
        out.append(("imu", self.imu.measure(truth)))
        out.append(("wheel_odometry", wheel_odometry(truth, steer_angle, self.wheelbase, self.params, self._wheel_rng)))
        return tuple(out)
