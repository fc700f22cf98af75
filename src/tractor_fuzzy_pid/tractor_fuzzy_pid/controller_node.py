"""ROS 2 node: the tracking controller. Subscribes odometry, joints and the reference; answers
each odometry message with one drive and one steer command (and its command-log entry), runs
the watchdog at ``control_rate`` and publishes its status at ``status_rate``. Offers the
``/tractor/controller/engage`` service (std_srvs/SetBool) and takes live gain changes
(``ros2 param set``, live_parameters.py)."""

from __future__ import annotations

from collections.abc import Sequence

from tractor_common.driver_commands import INTERFACE_TOPICS
from tractor_common.errors import ConfigError
from tractor_common.messages import ACKERMANN_TYPES, parameters_to_msg, ros_message_types
from tractor_common.node_support import declare_parameters, guarded, publish_parameters, qos_profile, spin_node
from tractor_common.samples import CommandRecord
from tractor_common.topics import ENGAGE_SERVICE, TOPIC_BY_KEY
from tractor_common.wire import ENCODE
from tractor_fuzzy_pid import controller_io
from tractor_fuzzy_pid.controller_logic import PARAMETERS, ControllerConfig, ControllerLogic
from tractor_fuzzy_pid.live_parameters import change_parameters


def make_node():  # noqa: ANN201 - rclpy types only exist on a ROS install
    from rclpy.clock import Clock, ClockType
    from rclpy.node import Node

    class ControllerNode(Node):
        def __init__(self) -> None:
            super().__init__("controller_node", allow_undeclared_parameters=True)  # a misspelt name: see declare_parameters
            values = declare_parameters(self, PARAMETERS, on_change=self.on_parameter_change)
            self.config = ControllerConfig.from_parameters(values)
            self.logic = ControllerLogic(self.config, values=values)
            self.interface, self.creep_speed = str(values["command_interface"]), float(values["twist_creep_speed"])
            self.angle_from = str(values["angle_target_from"])
            self.types = ros_message_types(ACKERMANN_TYPES if self.interface == "ackermann" else ())
            topic = TOPIC_BY_KEY
            driver_keys = INTERFACE_TOPICS[self.interface] if self.interface != "float64" else ()
            self.pubs = {
                key: self.create_publisher(self.types[topic[key].msgtype], topic[key].name,
                                           qos_profile(topic[key], publisher=True))
                for key in ("cmd_drive", "cmd_steer", "command_log", "status", "engaged", *driver_keys)
            }
            self.parameters_pub = publish_parameters(self, values, self.types, **controller_io.identity(self.logic))
            self.pubs["engaged"].publish(ENCODE["engaged"](self.logic.engaged, self.types))
            from std_srvs.srv import SetBool

            self.create_service(SetBool, ENGAGE_SERVICE, self.on_engage)
            for key in controller_io.SUBSCRIPTIONS:
                if key != "odom":
                    self.subscribe(key)
            self.answering = False  # odometry subscribed
            self.ready_timer = self.create_timer(0.01, self.check_subscribers, clock=Clock(clock_type=ClockType.STEADY_TIME))
            self.check_subscribers()
            self.create_timer(1.0 / self.config.control_rate, self.on_watchdog_tick)
            self.create_timer(1.0 / self.config.status_rate, self.on_status_tick)
            self.get_logger().info(
                f"controller '{self.config.controller}': one command per odometry message, "
                f"watchdog at {self.config.control_rate:g} Hz; {'engaged' if self.logic.engaged else 'disengaged'} "
                f"(service {ENGAGE_SERVICE}); commands also as: {self.interface}"
            )

        def on_parameter_change(self, changes: dict) -> str | None:
            """``ros2 param set``: checked like the file, applied from the next control step,
            and recorded on /tractor/parameters (the new revision); else the reason it is refused."""
            now = self.now_ns()
            try:
                extras = change_parameters(self.logic, changes, now, f"node '{self.get_name()}'")
            except ConfigError as exc:
                return str(exc)
            if extras is None:
                return None  # the values it has already
            self.parameters_pub.publish(parameters_to_msg(self.get_name(), self.logic.values, self.types, **extras))
            self.get_logger().info(f"parameters changed (revision {extras['parameters_revision']}): {extras['changed']}")
            return None

        def on_engage(self, request, response):  # noqa: ANN001, ANN202 - std_srvs/SetBool
            """``/tractor/controller/engage`` (std_srvs/SetBool): true engages, false disengages."""
            changed = self.logic.engage(bool(request.data))
            if changed:
                self.pubs["engaged"].publish(ENCODE["engaged"](self.logic.engaged, self.types))
            state = "engaged" if self.logic.engaged else "disengaged"
            response.success = True
            response.message = f"{state}" if changed else f"already {state}"
            self.get_logger().info(f"{ENGAGE_SERVICE}: {response.message}")
            return response

        def subscribe(self, key: str) -> None:
            spec, handler = TOPIC_BY_KEY[key], controller_io.SUBSCRIPTIONS[key]
            self.create_subscription(
                self.types[spec.msgtype],
                spec.name,
                guarded(self, lambda msg, h=handler: self.publish(h(self.logic, msg, self.now_ns())), spec.name),
                qos_profile(spec),
            )

        def check_subscribers(self) -> None:
            """Odometry is subscribed once the recorder has the commands' topics: the dynamics
            holds the clock until it has the controller's subscription, so every command
            the controller computes (and the state it leaves) is in the bag."""
            needed = self.config.wait_for_subscribers
            counts = {key: self.pubs[key].get_subscription_count() for key in ("cmd_drive", "cmd_steer", "command_log")}
            if needed > 0 and (counts["command_log"] < needed or min(counts["cmd_drive"], counts["cmd_steer"]) < needed + 1):
                return
            self.ready_timer.cancel()
            if self.answering:
                return
            self.answering = True
            self.subscribe("odom")
            if needed > 0:
                self.get_logger().info(f"{needed} subscribers on /tractor/controller/command_log: answering odometry")

        def now_ns(self) -> int:
            return self.get_clock().now().nanoseconds

        def publish(self, record: CommandRecord | None) -> None:
            if record is not None:
                for key, message in controller_io.command_msgs(record, self.types):
                    self.pubs[key].publish(message)
                driver = controller_io.driver_command(self.logic, record, self.interface, self.creep_speed,
                                                      self.angle_from)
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
