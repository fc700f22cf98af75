"""ROS 2 node: the tracking controller. Subscribes odometry, joints and the reference; publishes
the drive and steer commands at ``control_rate`` and its status at ``status_rate``."""

from __future__ import annotations

from collections.abc import Sequence

from tractor_common.messages import ros_message_types
from tractor_common.node_support import declare_parameters, guarded, qos_profile, spin_node
from tractor_common.topics import TOPIC_BY_KEY
from tractor_fuzzy_pid import controller_io
from tractor_fuzzy_pid.controller_logic import PARAMETERS, ControllerConfig, ControllerLogic


def make_node():  # noqa: ANN201 - rclpy types only exist on a ROS install
    from rclpy.node import Node

    class ControllerNode(Node):
        def __init__(self) -> None:
            super().__init__("controller_node")
            self.config = ControllerConfig.from_parameters(declare_parameters(self, PARAMETERS))
            self.logic = ControllerLogic(self.config)
            self.types = ros_message_types()
            topic = TOPIC_BY_KEY
            self.pubs = {
                key: self.create_publisher(self.types[topic[key].msgtype], topic[key].name, qos_profile(topic[key]))
                for key in ("cmd_drive", "cmd_steer", "status")
            }
            for key, handler in controller_io.SUBSCRIPTIONS.items():
                spec = topic[key]
                self.create_subscription(
                    self.types[spec.msgtype],
                    spec.name,
                    guarded(self, lambda msg, h=handler: h(self.logic, msg, self.now_ns()), spec.name),
                    qos_profile(spec),
                )
            self.create_timer(1.0 / self.config.control_rate, self.on_control_tick)
            self.create_timer(1.0 / self.config.status_rate, self.on_status_tick)
            self.get_logger().info(f"controller '{self.config.controller}' at {self.config.control_rate:g} Hz")

        def now_ns(self) -> int:
            return self.get_clock().now().nanoseconds

        def on_control_tick(self) -> None:
            drive, steer = controller_io.command_msgs(self.logic.tick(self.now_ns()), self.types)
            self.pubs["cmd_drive"].publish(drive)
            self.pubs["cmd_steer"].publish(steer)

        def on_status_tick(self) -> None:
            self.pubs["status"].publish(controller_io.status_msg(self.logic, self.now_ns(), self.types))

    return ControllerNode()


def main(args: Sequence[str] | None = None) -> int:
    return spin_node(make_node, args)


if __name__ == "__main__":
    raise SystemExit(main())
