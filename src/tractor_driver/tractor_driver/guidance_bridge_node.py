"""ROS 2 node: the ISOBUS guidance bridge. Subscribes ``/tractor/cmd/steer`` (the controller's
steering rate), sends ISO 11783-7 Guidance System Commands (curvature, PGN 44288) every 100 ms
on a CAN bus, and publishes the steering ECU's estimated curvature (Guidance Machine Info,
PGN 44032) as the ``front_steer`` joint on ``/tractor/joint_states``.

On a tractor: ``can_interface: socketcan``, ``can_channel: can0``; the bridge claims its
address with can-j1939 first. The drive speed does not travel on the guidance messages: the
tractor's own speed control takes ``/tractor/cmd/drive``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from tractor_common.driver_commands import can_bus_parameters
from tractor_common.node_support import declare_parameters, guarded, publish_parameters, qos_profile, spin_node
from tractor_common.params import ParamSpec, tractor_parameter
from tractor_driver.guidance import BRIDGE_ADDRESS, ECU_ADDRESS, GuidanceParams

PARAMETERS: tuple[ParamSpec, ...] = (
    *can_bus_parameters("socketcan", "can0"),
    ParamSpec("address_claim", True, "Claim the bridge's address with can-j1939 before sending (false: send raw frames)"),
    ParamSpec("bridge_address", BRIDGE_ADDRESS, "The bridge's source address on the bus", "", 0, 253),
    ParamSpec("ecu_address", ECU_ADDRESS, "The steering ECU's address (SAE J1939: 19, steering controller)", "", 0, 253),
    ParamSpec("command_timeout", 0.5, "Controller commands older than this: 'not intended to steer'", "s", 0.0, 60.0, min_exclusive=True),
    tractor_parameter("wheelbase"),
    tractor_parameter("max_steer_angle"),
)


def make_node():  # noqa: ANN201 - rclpy types only exist on a ROS install
    from rclpy.node import Node

    from tractor_common.messages import ros_message_types
    from tractor_common.topics import TOPIC_BY_KEY
    from tractor_common.wire import DECODE, ENCODE
    from tractor_driver.can_link import CanEndpoint, J1939Port, bridge_receive, bridge_send
    from tractor_driver.guidance import GuidanceBridge

    class GuidanceBridgeNode(Node):
        def __init__(self) -> None:
            super().__init__("guidance_bridge_node", allow_undeclared_parameters=True)  # a misspelt name: see declare_parameters
            values = declare_parameters(self, PARAMETERS)
            self.bridge = GuidanceBridge(GuidanceParams(
                float(values["wheelbase"]), float(values["max_steer_angle"]), float(values["command_timeout"]),
                int(values["bridge_address"]), int(values["ecu_address"])))
            interface, channel, port = str(values["can_interface"]), str(values["can_channel"]), int(values["can_port"])
            self.port = (J1939Port(interface, channel, int(values["bridge_address"]), port=port) if values["address_claim"]
                         else CanEndpoint.open(interface, channel, port))
            self.types = ros_message_types()
            topic = TOPIC_BY_KEY
            self.joints_pub = self.create_publisher(self.types[topic["joint_states"].msgtype], topic["joint_states"].name,
                                                    qos_profile(topic["joint_states"]))
            self.parameters_pub = publish_parameters(self, values, self.types)
            steer = topic["cmd_steer"]
            decode = DECODE["cmd_steer"]
            self.create_subscription(
                self.types[steer.msgtype], steer.name,
                guarded(self, lambda msg: self.bridge.on_steer(decode(msg), self.now_ns()), steer.name), qos_profile(steer))
            self.encode_joints = ENCODE["joint_states"]
            self.create_timer(0.01, self.on_tick)  # frames are due every 100 ms; the logic says when
            self.get_logger().info(f"ISOBUS guidance bridge on {interface}:{channel}, address {values['bridge_address']:#x} "
                                   f"-> steering ECU {values['ecu_address']:#x}")

        def now_ns(self) -> int:
            return self.get_clock().now().nanoseconds

        def on_tick(self) -> None:
            now = self.now_ns()
            bridge_send(self.bridge, self.port, now)
            for joint in bridge_receive(self.bridge, self.port, now):
                if math.isfinite(joint.steer_angle):
                    self.joints_pub.publish(self.encode_joints(joint, self.types))

        def destroy_node(self) -> None:
            self.port.close()
            super().destroy_node()

    return GuidanceBridgeNode()


def main(args: Sequence[str] | None = None) -> int:
    return spin_node(make_node, args)


if __name__ == "__main__":
    raise SystemExit(main())
