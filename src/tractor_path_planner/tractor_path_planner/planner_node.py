"""ROS 2 node: publishes the timed reference (eqs. 15-21) and the latched planned path."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

from tractor_common.errors import ScenarioError
from tractor_common.messages import ros_message_types
from tractor_common.node_support import declare_parameters, guarded, publish_parameters, qos_profile, spin_node
from tractor_common.scenario import load_scenario
from tractor_common.topics import TOPIC_BY_KEY
from tractor_common.wire import DECODE, encoded
from tractor_path_planner import planner_io
from tractor_path_planner.planner_logic import PARAMETERS, PlannerConfig, PlannerLogic


def make_node():  # noqa: ANN201 - rclpy types only exist on a ROS install
    from rclpy.clock import Clock, ClockType
    from rclpy.node import Node

    class PlannerNode(Node):
        def __init__(self) -> None:
            super().__init__("planner_node", allow_undeclared_parameters=True)  # a misspelt name: see declare_parameters
            values = declare_parameters(self, PARAMETERS)
            self.config = PlannerConfig.from_parameters(values)
            if not self.config.scenario_file:
                raise ScenarioError("planner_node: parameter 'scenario_file' is empty; expected a scenario YAML path")
            self.logic = PlannerLogic(load_scenario(self.config.scenario_file), self.config)
            for warning in self.logic.warnings:
                self.get_logger().warning(warning)
            self.types = ros_message_types()
            topic = TOPIC_BY_KEY
            # The planned path first (a field's is 10^5 poses, seconds to build in rclpy): the
            # reference's publisher comes after it, and the dynamics starts the clock only once
            # it exists, so the reference never falls behind a clock that already runs.
            path = self.create_publisher(self.types[topic["planned_path"].msgtype], topic["planned_path"].name,
                                         qos_profile(topic["planned_path"], publisher=True))
            path.publish(planner_io.planned_path_msg(self.logic, 0, self.types))  # latched; before the clock: 0
            self.publishers_by_key = {
                key: self.create_publisher(self.types[topic[key].msgtype], topic[key].name,
                                           qos_profile(topic[key], publisher=True))
                for key in ("reference", "reference_twist")
            }
            self.publishers_by_key["planned_path"] = path
            self.parameters_pub = publish_parameters(self, values, self.types, **planner_io.identity(self.logic))
            engaged = topic["engaged"]
            self.create_subscription(
                self.types[engaged.msgtype], engaged.name,
                guarded(self, lambda msg: self.logic.on_engaged(DECODE["engaged"](msg)), engaged.name),
                qos_profile(engaged),
            )
            self.finished = False  # spin_node returns when True
            self.create_timer(1.0 / self.config.publish_rate, self.on_tick)
            self.ready_timer = self.create_timer(0.01, self.check_subscribers, clock=Clock(clock_type=ClockType.STEADY_TIME))

        def check_subscribers(self) -> None:
            """On a wall-clock timer, so the planner is ready before simulated time starts."""
            needed = self.config.wait_for_subscribers
            keys = ("reference", "reference_twist")
            if needed > 0 and all(self.publishers_by_key[k].get_subscription_count() >= needed for k in keys):
                self.get_logger().info(f"{needed} subscribers on /tractor/reference(_twist): ready")
                self.config = replace(self.config, wait_for_subscribers=0)
                # The reference of the clock's start, as the runner's first tick gives it: the
                # controller has it when the first odometry comes (the timer's first tick on
                # simulated time comes a few physics steps later).
                for key, message in encoded(planner_io.reference_samples(self.logic, 0), self.types):
                    self.publishers_by_key[key].publish(message)
            if self.config.wait_for_subscribers <= 0:
                self.ready_timer.cancel()

        def on_tick(self) -> None:
            now = self.get_clock().now().nanoseconds
            if now == 0 or self.config.wait_for_subscribers > 0:
                return  # use_sim_time and no /clock yet, or the subscribers are not there yet
            if self.config.exit_when_done and self.logic.done(now):
                if not self.finished:
                    self.get_logger().info(f"run done after {self.logic.run_duration:.1f} s: exiting")
                self.finished = True
                return
            for key, message in encoded(planner_io.reference_samples(self.logic, now), self.types):
                self.publishers_by_key[key].publish(message)

    return PlannerNode()


def main(args: Sequence[str] | None = None) -> int:
    return spin_node(make_node, args)


if __name__ == "__main__":
    raise SystemExit(main())
