"""The controller against a plant driven through a driver's command interface (Ackermann,
Twist): figures within 10 % of the Float64 interface, bags that hold the driver's topic, the
default graph unchanged, and a driver side that stops the tractor when commands stop."""

import math

import pytest
from rosbags.rosbag2 import Reader

from tractor_common.driver_commands import AckermannCommand, TwistCommand
from tractor_common.errors import ConfigError
from tractor_common.samples import DriveCommand
from tractor_common.scenario import Pose2D, load_scenario
from tractor_common.topics import DRIVER_TOPICS, TOPICS
from tractor_common.wire import AS_RECEIVED, DECODE, ENCODE
from tractor_dynamics.dynamics_logic import DynamicsConfig, DynamicsLogic
from tractor_sil.analyse.metrics import compute_metrics
from tractor_sil.config.files import scenario_path
from tractor_sil.config.parameters import check_consistency, load_parameters
from tractor_sil.record.bag import typestore
from tractor_sil.run.runner import Simulation
from tractor_sil.run.session import prepare_parameters

INTERFACES = ("float64", "ackermann", "twist")


def parameters_for(interface, scenario="curve", controller="paper", realism=None):
    parameters = prepare_parameters(None, scenario_path(scenario), controller=controller, feasible_blends=True,
                                    realism=realism, seed=1)
    for node in ("controller_node", "dynamics_node"):
        parameters[node]["command_interface"] = interface
    return parameters


def run(interface, scenario="curve", controller="paper", realism=None, bag=None, duration=None):
    loaded = load_scenario(scenario_path(scenario))
    simulation = Simulation(parameters_for(interface, scenario, controller, realism), loaded)
    result = simulation.run(bag, duration)
    return compute_metrics(result.trace_builder.build(), goal=loaded.waypoints[-1]), result, simulation


@pytest.mark.parametrize("key,sample", [
    ("cmd_ackermann", AckermannCommand(1_500_000_000, 1.25, -0.1234567891, 0.3)),
    ("cmd_twist", TwistCommand(2_000_000_001, -0.5, 0.0321)),
])
def test_driver_messages_round_trip_through_the_typestore_as_the_sample_wire_says(key, sample):
    types = typestore().types
    message = ENCODE[key](sample, types)
    topic = next(t for t in DRIVER_TOPICS if t.key == key)
    raw = typestore().serialize_cdr(message, topic.msgtype)
    back = DECODE[key](typestore().deserialize_cdr(raw, topic.msgtype))
    assert back == AS_RECEIVED[key](sample)
    assert back.stamp_ns == sample.stamp_ns and back.speed == pytest.approx(sample.speed, rel=1e-7)
    if key == "cmd_ackermann":  # float32 fields: rounded, not equal
        assert back.steering_angle != sample.steering_angle and back.steering_angle == pytest.approx(sample.steering_angle, rel=1e-7)


@pytest.mark.parametrize("controller,realism", [("paper", None), ("improved", "rtk")])
def test_figures_through_ackermann_and_twist_are_within_10_percent_of_float64(controller, realism):
    figures = {}
    for interface in INTERFACES:
        metrics, _, simulation = run(interface, "curve", controller, realism)
        assert metrics["reached_goal"], interface
        assert simulation.dynamics.watchdog_trips == 0, interface
        figures[interface] = metrics["path_error"]
    for interface in ("ackermann", "twist"):
        for key in ("max_after_10s", "rms_after_10s", "max", "rms"):
            assert figures[interface][key] == pytest.approx(figures["float64"][key], rel=0.10), (interface, key)


def test_the_bag_holds_the_driver_topic_and_the_default_bag_only_the_contract(tmp_path):
    _, result, _ = run("float64", bag=tmp_path / "float64", duration=5.0)
    with Reader(tmp_path / "float64") as reader:
        assert sorted(c.topic for c in reader.connections) == sorted(t.name for t in TOPICS)
    for interface, topic in (("ackermann", "/tractor/cmd/ackermann"), ("twist", "/tractor/cmd/twist")):
        bag = tmp_path / interface
        run(interface, bag=bag, duration=5.0)
        store = typestore()
        with Reader(bag) as reader:
            counts = {c.topic: c.msgcount for c in reader.connections}
            assert set(counts) == {t.name for t in TOPICS} | {topic}
            assert counts[topic] == counts["/tractor/cmd/drive"] > 200
            connection = next(c for c in reader.connections if c.topic == topic)
            messages = [store.deserialize_cdr(raw, connection.msgtype) for _, _, raw in reader.messages([connection])]
        assert any(abs(DECODE[DRIVER_TOPICS[0 if interface == "ackermann" else 1].key](m).speed) > 0.1 for m in messages)


def test_both_nodes_must_speak_the_same_interface():
    parameters = load_parameters()
    parameters["controller_node"]["command_interface"] = "ackermann"
    with pytest.raises(ConfigError, match="command_interface: controller_node publishes 'ackermann' but dynamics_node obeys 'float64'"):
        check_consistency(parameters, "tractor.yaml")


def _plant(interface):
    values = load_parameters()["dynamics_node"] | {"command_interface": interface}
    return DynamicsLogic(DynamicsConfig.from_parameters(values), Pose2D(0.0, 0.0, math.pi / 2))


def _send(logic, interface, now_ns):
    """One command: 1 m/s, steering left at 0.2 rad/s (as the controller would send it)."""
    if interface == "float64":
        logic.on_drive(1.0, now_ns)
        logic.on_steer(0.2, now_ns)
    elif interface == "ackermann":
        logic.on_ackermann(AckermannCommand(now_ns, 1.0, logic.state[3] + 0.2 * 0.02, 0.2), now_ns)
    else:
        target = logic.state[3] + 0.2 * 0.02
        logic.on_twist(TwistCommand(now_ns, 1.0, math.tan(target) / 2.0), now_ns)


@pytest.mark.parametrize("interface", INTERFACES)
def test_a_plant_that_stops_receiving_commands_stops_within_its_timeout(interface):
    logic = _plant(interface)
    timeout_ns = round(logic.config.command_timeout * 1e9)
    while logic.time_ns < 5_000_000_000:  # 5 s of commands at 50 Hz
        if logic.time_ns % 20_000_000 == 0:
            _send(logic, interface, logic.time_ns)
        logic.step()
    moving = logic.odometry()
    assert moving.speed > 0.9 and logic.state[3] > 0.1 and logic.watchdog_trips == 0
    last = logic.last_drive_ns
    while logic.time_ns <= last + timeout_ns:  # silence: the commands still stand until the timeout
        assert logic.effective_command(logic.time_ns)[0] == 1.0
        logic.step()
    assert logic.effective_command(logic.time_ns) == (0.0, 0.0) and logic.watchdog_trips == 1
    angle = logic.state[3]
    for _ in range(300):  # 3 s after the timeout: stopped, the wheels where they were
        logic.step()
    assert abs(logic.odometry().speed) < 0.01 and logic.state[3] == pytest.approx(angle, abs=0.02)


@pytest.mark.parametrize("interface", ["ackermann", "twist"])
def test_a_driver_command_moves_the_wheels_to_its_target_and_holds_them(interface):
    logic = _plant(interface)
    target = 0.1
    if interface == "ackermann":
        logic.on_ackermann(AckermannCommand(0, 1.0, target, 0.5), 0)
    else:
        logic.on_twist(TwistCommand(0, 1.0, math.tan(target) / 2.0), 0)
    for _ in range(45):  # 0.45 s, within the command timeout
        logic.step()
    assert logic.state[3] == pytest.approx(target, abs=0.005)
    assert logic.on_ackermann(AckermannCommand(0, math.nan, 0.0, 0.0), 0) is False and logic.rejected == 1


def test_a_zero_twist_at_standstill_straightens_the_wheels_as_ros2_controllers_does():
    logic = _plant("twist")
    logic.on_twist(TwistCommand(0, 0.5, math.tan(0.2) * 0.5 / 2.0), 0)
    for _ in range(30):
        logic.step()
    assert logic.state[3] == pytest.approx(0.2, abs=0.01)
    logic.on_twist(TwistCommand(0, 0.0, 0.0), logic.time_ns)
    for _ in range(40):
        logic.step()
    assert abs(logic.state[3]) < 0.01


def test_the_controller_sends_the_rate_command_as_an_angle_target_from_the_measured_angle():
    from tractor_common.samples import CommandRecord, JointSample
    from tractor_fuzzy_pid import controller_io
    from tractor_fuzzy_pid.controller_logic import ControllerConfig, ControllerLogic

    values = load_parameters()["controller_node"]
    logic = ControllerLogic(ControllerConfig.from_parameters(values))
    logic.on_joints(JointSample(0, 0.25, 0.0, 0.0), 0)
    record = CommandRecord(DriveCommand(0.8, -0.5), "odometry", 10, 10)
    key, command = controller_io.driver_command(logic, record, "ackermann")
    assert key == "cmd_ackermann" and command == AckermannCommand(10, 0.8, pytest.approx(0.25 - 0.5 / 50.0), 0.5)
    key, twist = controller_io.driver_command(logic, record, "twist")
    assert key == "cmd_twist" and twist.yaw_rate == pytest.approx(0.8 * math.tan(0.25 - 0.01) / 2.0)
    assert controller_io.driver_command(logic, record, "float64") is None


# --- ISOBUS: the Float64 commands through the guidance bridge, CAN and a steering ECU ---------


def test_figures_through_the_isobus_bridge_are_within_10_percent_of_float64():
    """Both controllers on the curve, the improved one under rtk told nothing of the link: the
    bridge sends the angle the rates ask for at the middle of the ECU's 100 ms hold, and the
    improved mode's Smith predictor counts the 10 Hz machine info's age (docs/real_tractor.md)."""
    for controller, realism in (("paper", None), ("improved", "rtk")):
        figures = {}
        for interface in ("float64", "isobus"):
            loaded = load_scenario(scenario_path("curve"))
            simulation = Simulation(parameters_for(interface, "curve", controller, realism), loaded)
            metrics = compute_metrics(simulation.run().trace_builder.build(), goal=loaded.waypoints[-1])
            assert metrics["reached_goal"] and simulation.dynamics.watchdog_trips == 0, (controller, interface)
            figures[interface] = metrics["path_error"]
        print(controller, {k: (round(figures["isobus"][k], 4), round(figures["float64"][k], 4)) for k in figures["isobus"]})
        for key in ("max_after_10s", "rms_after_10s"):  # the project's targets are after the first 10 s
            assert figures["isobus"][key] <= 1.10 * figures["float64"][key], (controller, key)
        if controller == "paper":
            assert figures["isobus"]["max"] == pytest.approx(figures["float64"]["max"], rel=0.10)
        else:
            assert figures["isobus"]["max_after_10s"] <= 0.05 and figures["isobus"]["rms_after_10s"] <= 0.02


def test_the_improved_mode_over_isobus_in_the_ideal_world_counts_the_links_own_delay():
    """Told no delay of the tractor (the ideal world), the improved mode still adds the ISOBUS
    link's half period: without it the steering swung at full rate and the goal was missed."""
    from tractor_fuzzy_pid.controller_logic import ControllerConfig

    assert ControllerConfig.from_parameters(parameters_for("isobus", controller="improved")["controller_node"]) \
        .improved.actuation_delay == pytest.approx(0.05)
    assert ControllerConfig.from_parameters(parameters_for("float64", controller="improved")["controller_node"]) \
        .improved.actuation_delay == 0.0
    metrics, _, simulation = run("isobus", controller="improved")
    assert metrics["reached_goal"] and simulation.dynamics.watchdog_trips == 0
    assert metrics["path_error"]["max_after_10s"] < 0.01


def test_an_isobus_run_records_the_bridges_joints_at_10_hz(tmp_path):
    run("isobus", bag=tmp_path / "bag", duration=5.0)
    with Reader(tmp_path / "bag") as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert sorted(counts) == sorted(t.name for t in TOPICS)  # no new topic: the frames are on the CAN bus
    assert counts["/tractor/joint_states"] == 50 and counts["/tractor/odom"] == 251  # 10 Hz from the ECU's machine info


def test_an_isobus_tractor_stops_when_the_controller_stops():
    from tractor_driver.can_link import SimulatedGuidanceLink
    from tractor_driver.guidance import GuidanceParams

    logic = _plant("isobus")
    tractor = logic.config.plant.tractor
    link = SimulatedGuidanceLink(GuidanceParams(2.0, tractor.max_steer_angle, logic.config.command_timeout))
    try:
        def step(sending):
            now = logic.time_ns
            if sending and now % 20_000_000 == 0:
                logic.on_drive(1.0, now)
                link.bridge.on_steer(0.2, now)
            _, target = link.step(now, logic.state[3])
            if target is not None:
                logic.on_ecu_target(target, now)
            logic.step()

        while logic.time_ns < 3_000_000_000:
            step(True)
        assert logic.odometry().speed > 0.9 and logic.state[3] > 0.1 and link.ecu.engaged(logic.time_ns)
        last = logic.last_drive_ns
        while logic.time_ns <= last + round(logic.config.command_timeout * 1e9) + 100_000_000:
            step(False)
        # The bridge says 'not intended to steer' once the controller's commands are 0.5 s old:
        # the ECU disengages (the wheels hold); the drive's watchdog stops the tractor.
        assert not link.ecu.engaged(logic.time_ns) and logic.effective_command(logic.time_ns) == (0.0, 0.0)
        angle = logic.state[3]
        for _ in range(300):
            step(False)
        assert abs(logic.odometry().speed) < 0.01 and logic.state[3] == pytest.approx(angle, abs=0.02)
    finally:
        link.close()


def test_the_steering_ecu_stops_the_wheels_on_its_target_through_the_valves_dead_time_and_lag():
    """The ECU closes its position loop on the wheel angle: a new target every 100 ms while the
    valve (rtk: 50 ms dead time, 0.1 s lag) still carries the last move ends on the target; a
    move planned from the angle alone overshoots by what is in flight."""
    from tractor_sil.config.files import realism_path
    from tractor_sil.config.realism import load_realism

    values = load_parameters()["dynamics_node"] | load_realism(realism_path("rtk"))["dynamics_node"]
    values |= {"command_interface": "isobus", "steer_sensor_noise": 0.0, "steer_sensor_resolution": 0.0}
    ends = {}
    for planned_from in ("in_flight", "angle"):
        logic = DynamicsLogic(DynamicsConfig.from_parameters(values), Pose2D(0.0, 0.0, math.pi / 2))
        limit, peak = logic.config.plant.tractor.max_steer_rate, 0.0
        for k in range(20):  # a ramp of targets at 0.5 rad/s, one per 100 ms, then held
            now = logic.time_ns
            logic.on_drive(0.0, now)
            target = min(0.05 * (k + 1), 0.3)
            if planned_from == "in_flight":
                logic.on_ecu_target(target, now)
            else:
                logic.on_steering_target(target, limit, now)
            for _ in range(10):
                logic.step()
                peak = max(peak, logic.state[3])
        ends[planned_from] = (logic.state[3], peak, logic.actuators.steer_in_flight())
    angle, peak, in_flight = ends["in_flight"]
    assert angle == pytest.approx(0.3, abs=2e-3) and peak < 0.3 + 2e-3 and in_flight == pytest.approx(0.0, abs=1e-4)
    _, peak, _ = ends["angle"]
    assert peak > 0.3 + 0.02  # each new target overshot by the valve's pending move
