"""ROS 2 node: the tracking controller. Subscribes odometry, joints and the reference; answers
each odometry message with one drive and one steer command (and its command-log entry), runs
the watchdog at ``control_rate`` and publishes its status at ``status_rate``."""

from __future__ import annotations

from collections.abc import Sequence

from tractor_common.driver_commands import INTERFACE_TOPICS
from tractor_common.messages import ACKERMANN_TYPES, ros_message_types
from tractor_common.node_support import declare_parameters, guarded, publish_parameters, qos_profile, spin_node
from tractor_common.samples import CommandRecord
from tractor_common.topics import TOPIC_BY_KEY
from tractor_common.wire import ENCODE
from tractor_fuzzy_pid import controller_io
from tractor_fuzzy_pid.controller_logic import PARAMETERS, ControllerConfig, ControllerLogic


def make_node():  # noqa: ANN201 - rclpy types only exist on a ROS install
    from rclpy.node import Node

    class ControllerNode(Node):
        def __init__(self) -> None:
            super().__init__("controller_node")
            values = declare_parameters(self, PARAMETERS)
            self.config = ControllerConfig.from_parameters(values)
            self.logic = ControllerLogic(self.config)
            self.interface, self.creep_speed = str(values["command_interface"]), float(values["twist_creep_speed"])
            self.types = ros_message_types(ACKERMANN_TYPES if self.interface == "ackermann" else ())
            topic = TOPIC_BY_KEY
            driver_keys = INTERFACE_TOPICS[self.interface] if self.interface != "float64" else ()
            self.pubs = {
                key: self.create_publisher(self.types[topic[key].msgtype], topic[key].name, qos_profile(topic[key]))
                for key in ("cmd_drive", "cmd_steer", "command_log", "status", *driver_keys)
            }
            self.parameters_pub = publish_parameters(self, values, self.types)
            for key, handler in controller_io.SUBSCRIPTIONS.items():
                spec = topic[key]
                self.create_subscription(
                    self.types[spec.msgtype],
                    spec.name,
                    guarded(self, lambda msg, h=handler: self.publish(h(self.logic, msg, self.now_ns())), spec.name),
                    qos_profile(spec),
                )
            self.create_timer(1.0 / self.config.control_rate, self.on_watchdog_tick)
            self.create_timer(1.0 / self.config.status_rate, self.on_status_tick)
            self.get_logger().info(
                f"controller '{self.config.controller}': one command per odometry message, "
                f"watchdog at {self.config.control_rate:g} Hz, commands also as: {self.interface}"
            )

        def now_ns(self) -> int:
            return self.get_clock().now().nanoseconds

        def publish(self, record: CommandRecord | None) -> None:
            if record is not None:
                for key, message in controller_io.command_msgs(record, self.types):
                    self.pubs[key].publish(message)
                driver = controller_io.driver_command(self.logic, record, self.interface, self.creep_speed)
                if driver is not None:  # the command in the driver's form (command_interface)
                    self.pubs[driver[0]].publish(ENCODE[driver[0]](driver[1], self.types))

        def on_watchdog_tick(self) -> None:
            self.publish(self.logic.watchdog(self.now_ns()))

        def on_status_tick(self) -> None:
            self.pubs["status"].publish(controller_io.status_msg(self.logic, self.now_ns(), self.types))

    return ControllerNode()


def main(args: Sequence[str] | None = None) -> int:
    return spin_node(make_node, args)


if __name__ == "__main__":
    raise SystemExit(main())
