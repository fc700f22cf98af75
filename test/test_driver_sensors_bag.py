"""The raw sensors in a run's bag (driver_sensors: true): NavSatFix at 10 Hz, Imu and wheel
odometry at 50 Hz, /tf_static with the antenna; their values against the ground truth."""

import math

from rosbags.rosbag2 import Reader

from tractor_common.scenario import load_scenario
from tractor_common.topics import TOPICS
from tractor_common.wire import DECODE
from tractor_dynamics.driver_sensors import LocalTangentPlane, antenna_position
from tractor_sil.config.files import scenario_path
from tractor_sil.record.bag import typestore
from tractor_sil.run.runner import Simulation
from tractor_sil.run.session import prepare_parameters


def test_a_run_with_driver_sensors_records_them_and_they_agree_with_the_truth(tmp_path):
    parameters = prepare_parameters(None, scenario_path("curve"), controller="improved", feasible_blends=True,
                                    realism="rtk", seed=2)
    parameters["dynamics_node"]["driver_sensors"] = True
    Simulation(parameters, load_scenario(scenario_path("curve"))).run(tmp_path / "bag", 20.0)
    store = typestore()
    messages: dict[str, list] = {}
    with Reader(tmp_path / "bag") as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        for connection, _, raw in reader.messages():
            if connection.topic in ("/tractor/gps/fix", "/tractor/ground_truth/odom", "/tractor/imu/data", "/tf_static"):
                messages.setdefault(connection.topic, []).append(store.deserialize_cdr(raw, connection.msgtype))
    assert set(counts) == {t.name for t in TOPICS} | {"/tractor/gps/fix", "/tractor/imu/data", "/tractor/wheel/odometry", "/tf_static"}
    assert counts["/tractor/gps/fix"] == 201 and counts["/tractor/imu/data"] == counts["/tractor/wheel/odometry"] == 1001
    (static,) = messages["/tf_static"]
    assert [(t.header.frame_id, t.child_frame_id) for t in static.transforms] == [("base_link", "gps_link"), ("base_link", "imu_link")]
    antenna = (static.transforms[0].transform.translation.x, 0.0, static.transforms[0].transform.translation.z)
    truth = {DECODE["ground_truth"](m).stamp_ns: DECODE["ground_truth"](m) for m in messages["/tractor/ground_truth/odom"]}
    plane = LocalTangentPlane(52.0, 5.6, 10.0)
    errors = []
    for message in messages["/tractor/gps/fix"]:
        stamp, lat, lon, alt, status, variance = DECODE["gps_fix"](message)
        east, north, _ = plane.to_enu(lat, lon, alt)
        x, y, _ = antenna_position(truth[stamp], antenna)
        errors.append(math.hypot(east - x, north - y))
        assert status == 2 and variance == 0.01**2  # RTK fixed, the rtk profile's 1 cm
    assert max(errors) < 0.06 and 0.005 < sum(errors) / len(errors) < 0.02  # 1 cm (1 sigma) noise, nothing more
    yaws = [DECODE["imu"](m)[1] for m in messages["/tractor/imu/data"]]
    assert abs(yaws[0] - math.pi / 2) < 0.01  # ENU: heading north at the start
