"""A real tractor's raw sensors from the true state: the GNSS antenna's fix in WGS84 (pyproj,
the tangent plane at the datum), its status and covariance through the profile's episodes, the
ENU IMU and the wheel odometry."""

import math
import random

import pytest
from pyproj import Geod

from tractor_common.samples import OdometrySample
from tractor_dynamics.driver_sensors import (
    STATUS_GBAS_FIX,
    STATUS_SBAS_FIX,
    DriverSensors,
    GnssParams,
    GnssReceiver,
    ImuSensor,
    LocalTangentPlane,
    antenna_position,
    wheel_odometry,
)

DATUM = (52.0, 5.6, 10.0)


def truth(t, x=0.0, y=0.0, yaw=math.pi / 2, speed=1.0, yaw_rate=0.0):
    return OdometrySample(round(t * 1e9), x, y, yaw, speed, yaw_rate)


def test_the_tangent_plane_round_trips_and_keeps_distances_and_directions():
    plane = LocalTangentPlane(*DATUM)
    lat, lon, h = plane.to_geodetic(300.0, 400.0, 0.0)
    assert plane.to_enu(lat, lon, h) == pytest.approx((300.0, 400.0, 0.0), abs=1e-6)
    azimuth, _, distance = Geod(ellps="WGS84").inv(DATUM[1], DATUM[0], lon, lat)
    assert distance == pytest.approx(500.0, abs=0.01)  # ENU metres are ground metres near the datum
    assert azimuth == pytest.approx(math.degrees(math.atan2(300.0, 400.0)), abs=1e-4)  # east of north


def test_the_fix_is_the_antenna_ahead_of_the_rear_axle_heading_north():
    receiver = GnssReceiver(GnssParams(antenna=(1.0, 0.0, 2.5), datum=DATUM))
    fix = receiver.fix(truth(0.0))  # base_link at the datum, heading north (ENU yaw pi/2)
    east, north, up = receiver.plane.to_enu(fix.latitude, fix.longitude, fix.altitude)
    assert (east, north, up) == pytest.approx((0.0, 1.0, 2.5), abs=1e-6)
    assert fix.latitude > DATUM[0] and fix.longitude == pytest.approx(DATUM[1], abs=1e-12)
    assert antenna_position(truth(0.0, yaw=0.0), (1.0, 0.5, 0.0)) == pytest.approx((1.0, 0.5, 0.0))  # east: x ahead, y left


def test_fixes_at_10_hz_with_the_status_and_covariance_of_the_profile_and_a_dropout():
    params = GnssParams(datum=DATUM, position_noise=0.01, float_start=2.0, float_duration=1.0, float_position_noise=0.2,
                        dropout_start=4.0, dropout_duration=0.5, seed=3)
    receiver = GnssReceiver(params)
    fixes = [f for k in range(250) if (f := receiver.fix(truth(k * 0.02, y=k * 0.02))) is not None]  # 5 s at 50 Hz
    stamps = [f.stamp_ns / 1e9 for f in fixes]
    assert len(fixes) == 45  # 10 Hz, less the 0.5 s dropout
    assert not any(4.0 <= t < 4.5 for t in stamps)
    fixed = [f for f in fixes if f.status == STATUS_GBAS_FIX]
    floating = [f for f in fixes if f.status == STATUS_SBAS_FIX]
    assert len(floating) == 10 and all(2.0 <= f.stamp_ns / 1e9 < 3.0 for f in floating)
    assert fixed and all(f.horizontal_variance == pytest.approx(1e-4) for f in fixed)
    assert all(f.horizontal_variance == pytest.approx(0.04) and f.vertical_variance == pytest.approx(0.16) for f in floating)
    errors = []
    for f in floating:
        east, north, _ = receiver.plane.to_enu(f.latitude, f.longitude, f.altitude)
        t = f.stamp_ns / 1e9
        errors.append(math.hypot(east, north - (t + 1.0)))
    assert 0.05 < max(errors) < 1.0  # decimetre noise while floating


def test_the_imu_reports_enu_yaw_and_rate_with_the_profiles_noise():
    exact = ImuSensor(GnssParams()).measure(truth(0.0, yaw=math.pi / 2, yaw_rate=0.1))
    assert (exact.yaw, exact.yaw_rate) == (pytest.approx(math.pi / 2), 0.1)
    noisy = ImuSensor(GnssParams(heading_noise=0.002, yaw_rate_noise=0.01, seed=1))
    samples = [noisy.measure(truth(k * 0.02, yaw=0.3)) for k in range(2000)]
    spread = (sum((s.yaw - 0.3) ** 2 for s in samples) / len(samples)) ** 0.5
    assert spread == pytest.approx(0.002, rel=0.1) and samples[0].yaw_variance == pytest.approx(0.002**2)


def test_wheel_odometry_is_the_speed_and_the_yaw_rate_of_the_steering_angle():
    sample = wheel_odometry(truth(0.0, speed=2.0), 0.2, 2.0, GnssParams(), random.Random(0))
    assert sample.speed == 2.0 and sample.yaw_rate == pytest.approx(2.0 * math.tan(0.2) / 2.0)


def test_the_sensors_at_a_publish_tick_and_their_static_frames():
    sensors = DriverSensors(GnssParams(antenna=(1.2, 0.0, 2.0)), 2.0)
    keys = [key for key, _ in sensors.samples(truth(0.0), 0.0)]
    assert keys == ["gps_fix", "imu", "wheel_odometry"]
    assert [key for key, _ in sensors.samples(truth(0.02), 0.0)] == ["imu", "wheel_odometry"]
    assert sensors.frames() == {"gps_link": (1.2, 0.0, 2.0), "imu_link": (0.0, 0.0, 0.0)}
