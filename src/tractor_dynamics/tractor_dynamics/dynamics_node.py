"""ROS 2 node: the simulated tractor. Subscribes the commands, publishes odometry, joints, /tf, /clock.

With ``publish_clock`` (default) the node owns simulated time: a steady wall-clock timer
advances the plant by ``physics_dt`` every ``physics_dt / real_time_factor`` seconds and
publishes ``/clock``; the other nodes run with ``use_sim_time:=true``. Leave this node's own
``use_sim_time`` false (it would wait for the clock it publishes).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

from tractor_common.errors import ConfigError
from tractor_common.messages import (
    ACKERMANN_TYPES,
    SENSOR_TYPES,
    clock_to_msg,
    ros_message_types,
    static_transforms_to_msg,
)
from tractor_common.node_support import declare_parameters, guarded, publish_parameters, qos_profile, spin_node
from tractor_common.scenario import Pose2D, load_scenario
from tractor_common.topics import TOPIC_BY_KEY
from tractor_common.wire import encoded
from tractor_dynamics import dynamics_io
from tractor_dynamics.driver_sensors import SENSOR_TOPIC_KEYS, DriverSensors
from tractor_dynamics.dynamics_logic import PARAMETERS, DynamicsConfig, DynamicsLogic


def make_node():  # noqa: ANN201 - rclpy types only exist on a ROS install
    from rclpy.clock import Clock, ClockType
    from rclpy.node import Node

    class DynamicsNode(Node):
        def __init__(self) -> None:
            super().__init__("dynamics_node", allow_undeclared_parameters=True)  # a misspelt name: see declare_parameters
            values = declare_parameters(self, PARAMETERS)
            self.config = DynamicsConfig.from_parameters(values)
            pose, speed = Pose2D(0.0, 0.0, 1.5707963267948966), 0.0
            if self.config.scenario_file:
                scenario = load_scenario(self.config.scenario_file)
                pose, speed = scenario.initial_pose, scenario.start_speed  # start: off the line, rolling
            start_ns = 0 if self.config.publish_clock else self.get_clock().now().nanoseconds
            self.logic = DynamicsLogic(self.config, pose, start_ns, speed)
            interface = self.config.command_interface
            self.ecu_step = self.ecu_port = None
            if interface == "isobus":  # the steering ECU on the ISOBUS: guidance_bridge_node steers it
                self.ecu_step, self.ecu_port = self.open_ecu(values)
            self.types = ros_message_types(ACKERMANN_TYPES if interface == "ackermann" else ())
            topic = TOPIC_BY_KEY
            self.state_pubs = {
                key: self.create_publisher(self.types[topic[key].msgtype], topic[key].name,
                                           qos_profile(topic[key], publisher=True))
                for key in ("joint_states", "ground_truth", "tf", "odom")
            }
            self.parameters_pub = publish_parameters(self, values, self.types)
            self.sensors = None
            if self.config.driver_sensors is not None:  # a real tractor's raw sensors, for robot_localization
                self.sensors = DriverSensors(self.config.driver_sensors, self.config.driver_wheelbase)
                self.types.update(ros_message_types(SENSOR_TYPES))
                for key in SENSOR_TOPIC_KEYS:
                    spec = topic[key]
                    self.state_pubs[key] = self.create_publisher(self.types[spec.msgtype], spec.name, qos_profile(spec))
                self.state_pubs["tf_static"].publish(static_transforms_to_msg(start_ns, self.sensors.frames(), self.types))
            self.clock_pub = (
                self.create_publisher(self.types[topic["clock"].msgtype], topic["clock"].name, 10)
                if self.config.publish_clock
                else None
            )
            for key, handler in dynamics_io.SUBSCRIPTIONS_BY_INTERFACE[interface].items():
                spec = topic[key]
                self.create_subscription(
                    self.types[spec.msgtype],
                    spec.name,
                    guarded(self, lambda msg, h=handler: h(self.logic, msg, self.logic.time_ns), spec.name),
                    qos_profile(spec),
                )
            self.next_publish_ns = self.logic.time_ns
            wall_period = self.config.physics_dt / self.config.real_time_factor
            self.create_timer(wall_period, self.on_physics_tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
            self.get_logger().info(
                f"{self.config.plant.model} model, dt {self.config.physics_dt:g} s, "
                f"real-time factor {self.config.real_time_factor:g}, start pose {pose} at {speed:g} m/s, "
                f"commands: {interface}"
            )

        def open_ecu(self, values):  # noqa: ANN001, ANN202 - tractor_driver's types, imported here
            """A simulated steering ECU on the ISOBUS; (its step (now, measured angle) -> angle
            target or None, its bus)."""
            from tractor_driver.can_link import CanEndpoint, ecu_exchange
            from tractor_driver.guidance import GuidanceParams, SteeringEcu

            tractor = self.config.plant.tractor
            interface, channel, port = str(values["can_interface"]), str(values["can_channel"]), int(values["can_port"])
            try:
                bus = CanEndpoint.open(interface, channel, port)
            except Exception as exc:  # python-can's errors: the interface, the channel
                raise ConfigError(f"dynamics_node: can_interface {interface!r}, can_channel {channel!r}: cannot open "
                                  f"the ISOBUS ({exc})") from exc
            self.get_logger().info(f"simulated steering ECU on {interface}:{channel}" +
                                   (f" port {port}" if interface == "udp_multicast" else ""))
            ecu = SteeringEcu(GuidanceParams(self.config.driver_wheelbase, tractor.max_steer_angle, self.config.command_timeout))
            return (lambda now, angle: ecu_exchange(ecu, bus, now, angle)[0]), bus

        def destroy_node(self) -> None:
            if self.ecu_port is not None:
                self.ecu_port.close()
            super().destroy_node()

        def subscribers_ready(self) -> bool:
            needed = self.config.wait_for_subscribers
            if needed <= 0:
                return True
            ready = all(self.state_pubs[k].get_subscription_count() >= needed for k in ("odom", "joint_states"))
            # ... and the planner's reference has its subscribers too, so it starts with the clock,
            # and its publisher: the planner makes it once its timed path is built (seconds for a
            # large field), so the clock never runs while the planner cannot follow it yet.
            ready = ready and self.count_subscribers(TOPIC_BY_KEY["reference"].name) >= needed
            ready = ready and self.count_publishers(TOPIC_BY_KEY["reference"].name) >= 1
            if self.ecu_step is not None:  # isobus: and the guidance bridge, which publishes the joints, is up
                ready = ready and self.count_publishers(TOPIC_BY_KEY["joint_states"].name) >= 2  # its and this node's
            if ready:
                self.get_logger().info(f"{needed} subscribers on /tractor/odom, /tractor/joint_states, /tractor/reference "
                                       "and the planner's reference published: starting")
                self.config = replace(self.config, wait_for_subscribers=0)
            return ready

        def on_physics_tick(self) -> None:
            if not self.subscribers_ready():
                return
            now = self.logic.time_ns
            if self.clock_pub is not None:
                self.clock_pub.publish(clock_to_msg(now, self.types))
            if now >= self.next_publish_ns:
                self.next_publish_ns += self.config.publish_period_ns
                truth = dynamics_io.truth_samples(self.logic)
                for key, message in encoded(truth, self.types):
                    if self.ecu_step is None or key != "joint_states":  # isobus: the bridge publishes the joints
                        self.state_pubs[key].publish(message)
                if self.sensors is not None:
                    readings = self.sensors.samples(dict(truth)["ground_truth"], self.logic.state[3])
                    for key, message in encoded(readings, self.types):
                        self.state_pubs[key].publish(message)
            for sample in self.logic.localisation():  # delivered after the sensor's latency
                for key, message in encoded(dynamics_io.localisation_samples(sample, self.config.publish_odom_tf), self.types):
                    self.state_pubs[key].publish(message)
            if self.ecu_step is not None:
                target = self.ecu_step(now, self.logic.state[3])
                if target is not None:
                    self.logic.on_ecu_target(target, now)
            self.logic.step()

    return DynamicsNode()


def main(args: Sequence[str] | None = None) -> int:
    return spin_node(make_node, args)


if __name__ == "__main__":
    raise SystemExit(main())
