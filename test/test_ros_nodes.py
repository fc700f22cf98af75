"""The rclpy nodes on a real ROS 2 install. Skipped, with the reason, where rclpy is absent:
the node logic they wrap is tested without ROS by every other test, through the same
``*_io`` modules the nodes call."""

import time

import pytest

rclpy = pytest.importorskip(
    "rclpy", reason="rclpy is not installed (needs a ROS 2 Jazzy install); the node logic is covered without ROS"
)

from tractor_sil.config.files import scenario_path  # noqa: E402


def test_three_nodes_close_the_loop_over_real_topics():
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import Float64

    from tractor_dynamics.dynamics_node import make_node as make_dynamics
    from tractor_fuzzy_pid.controller_node import make_node as make_controller
    from tractor_path_planner.planner_node import make_node as make_planner

    scenario = str(scenario_path("straight"))
    # All three nodes on wall time (the dynamics does not own the clock here).
    rclpy.init(args=["--ros-args", "-p", f"scenario_file:={scenario}", "-p", "publish_clock:=false"])
    nodes = []
    try:
        nodes = [make_dynamics(), make_planner(), make_controller()]
        probe = rclpy.create_node("probe")
        nodes.append(probe)
        odometry, drives = [], []
        probe.create_subscription(Odometry, "/tractor/odom", odometry.append, 10)
        probe.create_subscription(Float64, "/tractor/cmd/drive", lambda msg: drives.append(msg.data), 10)
        executor = SingleThreadedExecutor()
        for node in nodes:
            executor.add_node(node)
        deadline = time.monotonic() + 120.0  # a bound for a hung graph, not a speed (it ends when done)
        while time.monotonic() < deadline and not (len(odometry) > 100 and any(d > 0.1 for d in drives)):
            executor.spin_once(timeout_sec=0.05)
        assert len(odometry) > 100
        assert any(d > 0.1 for d in drives)
        assert odometry[-1].header.frame_id == "odom" and odometry[-1].child_frame_id == "base_link"
        assert nodes[0].get_parameter("physics_dt").value == 0.01
        refused = nodes[2].set_parameters([rclpy.parameter.Parameter("control_rate", value=10.0)])[0]
        assert not refused.successful and "restart" in refused.reason
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()


TUNED_GAINS = {
    "stanley": {"baseline_stanley_gain": 2.5, "baseline_stanley_softening": 1.25, "baseline_stanley_heading_gain": 0.5,
                "baseline_stanley_feedforward_gain": 0.25, "baseline_steer_gain": 12.0},
    "pure_pursuit": {"baseline_lookahead_min": 0.5, "baseline_lookahead_gain": 1.25, "baseline_steer_gain": 5.0,
                     "baseline_integral_gain": 0.2, "baseline_integral_zone": 0.15},
}


@pytest.mark.parametrize("controller", sorted(TUNED_GAINS))
def test_a_tuned_parameter_file_loads_in_the_controller_node_as_in_the_runner(tmp_path, controller):
    from tractor_fuzzy_pid.controller_logic import ControllerConfig
    from tractor_fuzzy_pid.controller_node import make_node as make_controller
    from tractor_sil.config.files import config_dir
    from tractor_sil.config.parameters import load_parameters
    from tractor_sil.study.tune.outputs import tuned_parameter_file
    from tractor_sil.study.tune.spec import load_tune_spec

    spec = load_tune_spec(config_dir() / "tuning" / f"{controller}.yaml")
    params = tmp_path / "tuned.yaml"
    gains = TUNED_GAINS[controller]
    params.write_text(tuned_parameter_file(spec, gains, ["tuned by a test"]))
    runner = ControllerConfig.from_parameters(load_parameters(params)["controller_node"])
    assert runner.controller == controller
    assert {name: getattr(runner.baseline, name.removeprefix("baseline_")) for name in gains} == gains
    rclpy.init(args=["--ros-args", "--params-file", str(params)])
    node = None
    try:
        node = make_controller()
        assert node.config == runner  # the node runs the tuned gains, exactly as the runner does
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


def test_a_float_parameter_given_as_an_integer_is_accepted_as_by_the_runner(tmp_path):
    from tractor_fuzzy_pid.controller_node import make_node as make_controller
    from tractor_sil.config.parameters import load_parameters

    params = tmp_path / "params.yaml"
    # As `ros2 param dump` writes it (leading slash) and as users write rates (an integer).
    params.write_text("/controller_node:\n  ros__parameters:\n    control_rate: 50\n    odom_timeout: 1\n")
    assert load_parameters(params)["controller_node"]["control_rate"] == 50.0  # the runner accepts it
    rclpy.init(args=["--ros-args", "--params-file", str(params)])
    node = None
    try:
        node = make_controller()
        assert node.config.control_rate == 50.0 and isinstance(node.config.control_rate, float)
        assert node.config.odom_timeout == 1.0
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


def test_a_value_out_of_range_gets_the_runners_message(tmp_path):
    from tractor_common.errors import ConfigError
    from tractor_fuzzy_pid.controller_node import make_node as make_controller

    params = tmp_path / "params.yaml"
    params.write_text("controller_node:\n  ros__parameters:\n    control_rate: 5000.0\n")
    rclpy.init(args=["--ros-args", "--params-file", str(params)])
    try:
        with pytest.raises(ConfigError, match=r"parameter 'control_rate': expected a number in \(0, 1000\] Hz, got 5000.0"):
            make_controller()
    finally:
        rclpy.try_shutdown()


def test_the_controller_node_plays_an_excitation_programme_without_a_planner(tmp_path):
    """controller: excitation on the rclpy node: the programme's steering steps, both ways, on
    the same command topic, with no reference at all."""
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import Float64

    from tractor_dynamics.dynamics_node import make_node as make_dynamics
    from tractor_fuzzy_pid.controller_node import make_node as make_controller

    programme = tmp_path / "short.yaml"
    programme.write_text("speed: 0.5\nsteer_rate: 0.3\narea: {ahead: 50, behind: 5, left: 10, right: 10}\n"
                         "segments:\n  - {steer_deg: 3.0, hold: 0.3}\n  - {steer_deg: -3.0, hold: 0.3}\n")
    rclpy.init(args=["--ros-args", "-p", "publish_clock:=false", "-p", "controller:=excitation",
                     "-p", f"excitation_program:={programme}"])
    nodes = []
    try:
        nodes = [make_dynamics(), make_controller()]
        probe = rclpy.create_node("probe")
        nodes.append(probe)
        steers = []
        probe.create_subscription(Float64, "/tractor/cmd/steer", lambda msg: steers.append(msg.data), 10)
        executor = SingleThreadedExecutor()
        for node in nodes:
            executor.add_node(node)
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and not (any(s > 0.2 for s in steers) and any(s < -0.2 for s in steers)):
            executor.spin_once(timeout_sec=0.05)
        assert any(s == pytest.approx(0.3) for s in steers) and any(s == pytest.approx(-0.3) for s in steers)
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()


@pytest.mark.parametrize("interface,topic", [("ackermann", "/tractor/cmd/ackermann"), ("twist", "/tractor/cmd/twist")])
def test_the_dynamics_obeys_a_drivers_interface_and_publishes_the_raw_sensors(interface, topic):
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import NavSatFix

    from tractor_common.messages import ACKERMANN_TYPES, ros_message_types
    from tractor_common.topics import TOPIC_BY_KEY
    from tractor_dynamics.dynamics_node import make_node as make_dynamics
    from tractor_fuzzy_pid.controller_node import make_node as make_controller
    from tractor_path_planner.planner_node import make_node as make_planner

    scenario = str(scenario_path("straight"))
    rclpy.init(args=["--ros-args", "-p", f"scenario_file:={scenario}", "-p", "publish_clock:=false",
                     "-p", f"command_interface:={interface}", "-p", "driver_sensors:=true"])
    nodes = []
    try:
        nodes = [make_dynamics(), make_planner(), make_controller()]
        probe = rclpy.create_node("probe")
        nodes.append(probe)
        odometry, commands, fixes = [], [], []
        types = ros_message_types(ACKERMANN_TYPES)
        spec = next(t for t in TOPIC_BY_KEY.values() if t.name == topic)
        probe.create_subscription(Odometry, "/tractor/ground_truth/odom", odometry.append, 10)
        probe.create_subscription(types[spec.msgtype], topic, commands.append, 10)
        probe.create_subscription(NavSatFix, "/tractor/gps/fix", fixes.append, 10)
        executor = SingleThreadedExecutor()
        for node in nodes:
            executor.add_node(node)
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and not (odometry and odometry[-1].twist.twist.linear.x > 0.3 and fixes):
            executor.spin_once(timeout_sec=0.05)
        assert commands, f"nothing on {topic}"
        assert odometry and odometry[-1].twist.twist.linear.x > 0.3  # it moves: it obeys the driver topic
        assert fixes and fixes[-1].header.frame_id == "gps_link" and abs(fixes[-1].latitude - 52.0) < 0.01
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()


def test_ros2_param_set_retunes_the_live_controller_and_the_engage_service_starts_and_stops_it():
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from std_msgs.msg import Bool, String
    from std_srvs.srv import SetBool

    from tractor_common.node_support import qos_profile
    from tractor_common.topics import ENGAGE_SERVICE, TOPIC_BY_KEY
    from tractor_fuzzy_pid.controller_node import make_node as make_controller

    rclpy.init(args=["--ros-args", "-p", "engage_on_start:=false"])
    nodes = []
    try:
        controller = make_controller()
        probe = rclpy.create_node("probe")
        nodes = [controller, probe]
        engaged, identities = [], []
        probe.create_subscription(Bool, "/tractor/engaged", lambda msg: engaged.append(msg.data), qos_profile(TOPIC_BY_KEY["engaged"]))
        probe.create_subscription(String, "/tractor/parameters", lambda msg: identities.append(msg.data),
                                  qos_profile(TOPIC_BY_KEY["parameters"]))
        client = probe.create_client(SetBool, ENGAGE_SERVICE)
        executor = SingleThreadedExecutor()
        for node in nodes:
            executor.add_node(node)

        def spin_until(condition, what):
            deadline = time.monotonic() + 10.0
            while time.monotonic() < deadline and not condition():
                executor.spin_once(timeout_sec=0.05)
            assert condition(), what

        spin_until(lambda: engaged == [False] and client.service_is_ready(), "the latched /tractor/engaged and the service")
        assert controller.logic.mode == "disengaged"
        accepted = controller.set_parameters([Parameter("distance_kp0", value=1.2), Parameter("heading_kp0", value=5)])
        assert all(result.successful for result in accepted)
        assert controller.logic.config.distance_loop.kp0 == 1.2 and controller.logic.config.heading_loop.kp0 == 5.0
        refused = controller.set_parameters([Parameter("controller", value="improved")])[0]
        assert not refused.successful
        assert "parameter 'controller' cannot change while the controller runs: the controller mode is chosen" in refused.reason
        refused = controller.set_parameters([Parameter("heading_error_range", value=0.0)])[0]
        assert not refused.successful and "expected a number in (0, 1e+06] rad, got 0.0" in refused.reason
        assert controller.get_parameter("controller").value == "paper"
        spin_until(lambda: sum('"parameters_revision"' in text for text in identities) == 2, "two revisions published")
        future = client.call_async(SetBool.Request(data=True))
        spin_until(future.done, "the engage service answers")
        assert future.result().success and future.result().message == "engaged"
        spin_until(lambda: engaged == [False, True], "/tractor/engaged true")
        assert controller.logic.engaged
        for data, message in ((True, "already engaged"), (False, "disengaged")):
            future = client.call_async(SetBool.Request(data=data))
            spin_until(future.done, "the engage service answers")
            assert future.result().success and future.result().message == message
        spin_until(lambda: engaged == [False, True, False], "/tractor/engaged false, once")
        assert controller.logic.mode == "disengaged"
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()


def test_the_guidance_bridge_node_sends_curvature_and_publishes_the_ecus_estimate():
    import importlib.util

    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64
    from tractor_driver.can_link import CanEndpoint
    from tractor_driver.guidance import GuidanceParams, SteeringEcu
    from tractor_driver.guidance_bridge_node import make_node as make_bridge

    channel = f"ros_bridge_test_{time.monotonic_ns()}"
    # can-j1939 (the address claim) is a PyPI package: where the ROS Python lacks it, raw frames.
    claim = "true" if importlib.util.find_spec("j1939") is not None else "false"
    rclpy.init(args=["--ros-args", "-p", "can_interface:=virtual", "-p", f"can_channel:={channel}",
                     "-p", f"address_claim:={claim}"])
    ecu_end = CanEndpoint.open("virtual", channel)
    ecu = SteeringEcu(GuidanceParams())
    nodes = []
    try:
        nodes = [make_bridge()]
        probe = rclpy.create_node("probe")
        nodes.append(probe)
        joints = []
        probe.create_subscription(JointState, "/tractor/joint_states", joints.append, 10)
        steer = probe.create_publisher(Float64, "/tractor/cmd/steer", 10)
        executor = SingleThreadedExecutor()
        for node in nodes:
            executor.add_node(node)
        deadline = time.monotonic() + 15.0  # the address claim takes 250 ms, frames every 100 ms
        while time.monotonic() < deadline and not (ecu.engaged(0) and joints):
            steer.publish(Float64(data=0.5))
            executor.spin_once(timeout_sec=0.02)
            for frame in ecu_end.receive():
                ecu.on_frame(*frame, 0)
            info = ecu.tick(time.monotonic_ns(), 0.1)
            if info is not None:
                ecu_end.send(info)
        assert ecu.engaged(0), "no Guidance System Command intended to steer reached the ECU"
        assert ecu.command.curvature > 0.05  # 0.1 rad plus a left rate: left, positive in REP-103
        assert joints and joints[-1].name[0] == "front_steer" and abs(joints[-1].position[0] - 0.1) < 1e-3
    finally:
        for node in nodes:
            node.destroy_node()
        ecu_end.close()
        rclpy.try_shutdown()


def _free_udp_port() -> int:
    import socket

    with socket.socket(socket.AF_INET6, socket.SOCK_DGRAM) as probe:
        probe.bind(("::1", 0))
        return probe.getsockname()[1]


def test_over_isobus_the_dynamics_ecu_follows_the_bridge_and_the_tractor_stops_when_commands_stop():
    """The dynamics node's simulated steering ECU and guidance_bridge_node on a udp_multicast
    bus (an interface-local group: this machine only): the steering follows the commanded rate,
    the joints come from the ECU's machine info, and when the commands stop the bridge stops
    intending to steer and the drive's watchdog stops the tractor."""
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64
    from tractor_driver.guidance_bridge_node import make_node as make_bridge

    from tractor_common.driver_commands import SIL_CAN_GROUP
    from tractor_dynamics.dynamics_node import make_node as make_dynamics

    scenario = str(scenario_path("straight"))
    rclpy.init(args=["--ros-args", "-p", f"scenario_file:={scenario}", "-p", "publish_clock:=false",
                     "-p", "command_interface:=isobus", "-p", "can_interface:=udp_multicast",
                     "-p", f"can_channel:={SIL_CAN_GROUP}", "-p", f"can_port:={_free_udp_port()}",
                     "-p", "address_claim:=false"])
    nodes = []
    try:
        dynamics, bridge = make_dynamics(), make_bridge()
        probe = rclpy.create_node("probe")
        nodes = [dynamics, bridge, probe]
        truth, joints = [], []
        probe.create_subscription(Odometry, "/tractor/ground_truth/odom", truth.append, 10)
        probe.create_subscription(JointState, "/tractor/joint_states", joints.append, 10)
        drive = probe.create_publisher(Float64, "/tractor/cmd/drive", 10)
        steer = probe.create_publisher(Float64, "/tractor/cmd/steer", 10)
        executor = SingleThreadedExecutor()
        for node in nodes:
            executor.add_node(node)

        def spin_until(condition, what, timeout=30.0, sending=False):
            deadline = time.monotonic() + timeout  # a bound for a hung graph, not a speed
            while time.monotonic() < deadline and not condition():
                if sending:
                    drive.publish(Float64(data=1.0))
                    steer.publish(Float64(data=0.2))  # left
                executor.spin_once(timeout_sec=0.01)
            assert condition(), what

        spin_until(lambda: truth and truth[-1].twist.twist.linear.x > 0.8 and dynamics.logic.state[3] > 0.15,
                   "the tractor drives and steers left through the bridge", sending=True)
        assert bridge.bridge.commanded_angle is not None  # the bridge is steering
        assert joints and all(j.name[0] == "front_steer" for j in joints)
        assert joints[-1].position[0] > 0.05  # the ECU's estimated curvature, left positive
        trips = dynamics.logic.watchdog_trips  # (at the start the drive may come before the ECU's first target)
        stopped_at = dynamics.logic.time_ns
        timeout_ns = round(dynamics.config.command_timeout * 1e9)
        spin_until(lambda: truth and abs(truth[-1].twist.twist.linear.x) < 0.01, "the tractor stops")
        assert dynamics.logic.watchdog_trips == trips + 1 and bridge.bridge.commanded_angle is None  # not intended to steer
        # Stopped by the driver side's timeout: within the timeout and the drive's own braking,
        # in the simulated time of the dynamics (whatever the machine's load).
        assert stopped_at + timeout_ns < dynamics.logic.time_ns < stopped_at + timeout_ns + 3 * 10**9
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()


def test_the_clock_waits_for_the_planners_reference_publisher_however_long_the_planner_takes():
    """The dynamics holds /clock until the controller's subscriptions exist and the planner has
    made its reference publisher, which it does only once its timed path is built: a field that
    takes the planner seconds to build never meets a clock that already runs."""
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    from tractor_dynamics.dynamics_node import make_node as make_dynamics

    rclpy.init(args=["--ros-args", "-p", f"scenario_file:={scenario_path('straight')}", "-p", "wait_for_subscribers:=1"])
    nodes = []
    try:
        dynamics = make_dynamics()
        controller = rclpy.create_node("controller_probe")  # the controller's subscriptions, no planner yet
        clocks = []
        controller.create_subscription(Odometry, "/tractor/odom", lambda msg: None, 10)
        controller.create_subscription(JointState, "/tractor/joint_states", lambda msg: None, 10)
        controller.create_subscription(PoseStamped, "/tractor/reference", lambda msg: None, 10)
        controller.create_subscription(Clock, "/clock", clocks.append, 10)
        nodes = [dynamics, controller]
        executor = SingleThreadedExecutor()
        for node in nodes:
            executor.add_node(node)
        # the controller's subscriptions are seen (discovery), and the clock still holds
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and dynamics.count_subscribers("/tractor/reference") < 1:
            executor.spin_once(timeout_sec=0.05)
        for _ in range(40):
            executor.spin_once(timeout_sec=0.05)
        assert dynamics.count_subscribers("/tractor/reference") >= 1 and not clocks
        planner = rclpy.create_node("planner_probe")  # the planner, its timed path built
        planner.create_publisher(PoseStamped, "/tractor/reference", 10)
        nodes.append(planner)
        executor.add_node(planner)
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and not clocks:
            executor.spin_once(timeout_sec=0.05)
        assert clocks and clocks[0].clock.sec == 0 and clocks[0].clock.nanosec < 50_000_000
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
