"""The ROS-free runner: the three node logics in one process on a simulated clock.

Each node's logic is driven exactly as its rclpy node drives it: timers at the node's rates
on the simulated clock, subscriptions fed with the messages the other nodes publish (built
with the same conversion code, as rosbags typestore instances), every message recorded to the
bag. Nothing depends on the wall clock, so the same inputs give byte-identical messages.

Order of events at each physics step ``t`` (the ROS graph with zero transport latency):
``/clock`` -> planner publishes the reference -> dynamics publishes joints, ``/tf`` and
odometry -> the controller answers the odometry with its commands (event-driven) -> status
and watchdog timers -> the dynamics integrates to ``t + dt``.
"""

from __future__ import annotations

import contextlib
import functools
import gc
import heapq
import json
import math
import random
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tractor_common.angles import NS_PER_S, seconds_to_ns
from tractor_common.driver_commands import INTERFACE_TOPICS
from tractor_common.errors import ConfigError
from tractor_common.messages import MessageError, parameters_to_msg, static_transforms_to_msg
from tractor_common.samples import CommandRecord
from tractor_common.scenario import Scenario
from tractor_common.topics import STEER_JOINT, TOPIC_BY_KEY, TOPICS, WHEEL_JOINT, TopicSpec
from tractor_common.wire import AS_RECEIVED, DECODE, ENCODE
from tractor_dynamics import dynamics_io
from tractor_dynamics.driver_sensors import SENSOR_TOPIC_KEYS, DriverSensors
from tractor_dynamics.dynamics_logic import DynamicsConfig, DynamicsLogic
from tractor_fuzzy_pid import controller_io
from tractor_fuzzy_pid.controller_logic import ControllerConfig, ControllerLogic
from tractor_fuzzy_pid.live_parameters import change_parameters
from tractor_path_planner import planner_io
from tractor_path_planner.planner_logic import PlannerConfig, PlannerLogic
from tractor_sil.analyse.metrics import TraceBuilder
from tractor_sil.config.parameters import Parameters, check_consistency
from tractor_sil.config.programmes import EXCITATION_STOP_TIME
from tractor_sil.record.bag import RUNNER_LOG_EPOCH_NS, BagRecorder, typestore
from tractor_sil.run.actions import OperatorAction, check_actions, engaged_run_end, in_order
from tractor_sil.run.faults import FaultPlan

Handler = Callable[[Any, int], None]


@dataclass
class RunResult:
    """What a run produced (the bag, if any, is closed when this is returned)."""

    trace_builder: TraceBuilder
    sim_time_s: float
    wall_time_s: float
    interrupted: bool
    warnings: list[str]
    counts: dict[str, int] = field(default_factory=dict)
    dropped: int = 0
    loop_wall_time_s: float = 0.0  # the loop alone: without opening the bag and publishing the identity

    @property
    def loop_realtime_factor(self) -> float:
        return self.sim_time_s / self.loop_wall_time_s if self.loop_wall_time_s > 0 else float("inf")

    @property
    def realtime_factor(self) -> float:
        return self.sim_time_s / self.wall_time_s if self.wall_time_s > 0 else float("inf")


WIRES = ("messages", "samples")


NEVER_ENGAGED = ("the controller is never engaged for the planner's run (controller_node.engage_on_start is false): "
                 "give --engage-at SECONDS or --duration SECONDS")


class Bus:
    """Topic traffic in one process: record, then deliver to the subscribers, in publish order.

    Publishers hand over samples; subscribers (and the metrics' tracer) get what a ROS
    subscriber makes of the message (``tractor_common.wire.DECODE``). On the ``"messages"``
    wire each sample becomes its message (recorded, if there is a recorder) and is decoded
    again, as between ROS nodes; on the ``"samples"`` wire (unrecorded runs) no message is
    built: the value comes from ``AS_RECEIVED``, equal to the decoded message (tested), and
    nothing is computed for a topic nobody reads.

    With a :class:`FaultPlan`, messages of a topic may be dropped (for every subscriber, the
    recorder included) or delayed (delivered, and recorded, when they arrive).
    """

    def __init__(self, recorder: BagRecorder | None, tracer: TraceBuilder, faults: FaultPlan | None = None,
                 wire: str = "messages") -> None:
        if wire not in WIRES:
            raise ValueError(f"wire: expected one of {', '.join(WIRES)}, got {wire!r}")
        if wire == "samples" and recorder is not None:
            raise ValueError("wire: a recorded run needs the messages wire")
        self.recorder = recorder
        self.tracer = tracer
        self.on_samples = wire == "samples"
        self.types = typestore().types
        self.subscribers: dict[str, list[Handler]] = {}
        self.counts: dict[str, int] = {topic.name: 0 for topic in TOPIC_BY_KEY.values()}
        self.faults = faults or FaultPlan()
        self._rng = self.faults.rng()
        self._drop = {TOPIC_BY_KEY[k].name: v for k, v in self.faults.drop.items()}
        self._delay_ns = {TOPIC_BY_KEY[k].name: seconds_to_ns(v) for k, v in self.faults.delay.items()}
        self._faulty = bool(self._drop or self._delay_ns)
        self._direct = self.on_samples and not self._faulty  # publish's hot path: straight to the readers
        self.in_flight: list[tuple[int, int, TopicSpec, Any, bool]] = []  # (due, order, topic, payload, encoded)
        self._order = 0
        self._routes: dict[str, tuple[Callable[[Any], Any], list[Handler]]] = {}  # see _route
        self.dropped = 0

    def subscribe(self, topic: TopicSpec, handler: Handler) -> None:
        self.subscribers.setdefault(topic.name, []).append(handler)
        self._routes.clear()

    def publish(self, topic: TopicSpec, stamp_ns: int, sample: Any) -> None:
        """Publish a sample of ``topic`` (one ``tractor_common.wire.ENCODE`` takes)."""
        if self._direct:  # the hot path: _deliver's sample branch, inline (about 3 % of a run)
            name = topic.name
            self.counts[name] += 1
            as_received, sinks = self._routes.get(name) or self._route(topic)
            if sinks:
                value = as_received(sample)
                for sink in sinks:
                    sink(value, stamp_ns)
        elif self._faulty:
            self._send(topic, stamp_ns, sample, False)
        else:
            self._deliver(topic, stamp_ns, sample, False)

    def reads(self, topic: TopicSpec) -> bool:
        """Whether a sample of ``topic`` is needed: always on the messages wire (it becomes a
        message), on the samples wire only if the tracer or a subscriber reads the topic."""
        return not self.on_samples or bool((self._routes.get(topic.name) or self._route(topic))[1])

    def publish_message(self, topic: TopicSpec, stamp_ns: int, message: Any) -> None:
        """Publish a message built by the publisher itself (the planned path, the parameters)."""
        self._send(topic, stamp_ns, message, True)

    def release(self, now_ns: int) -> None:
        """Deliver the delayed messages that have arrived by ``now_ns``."""
        while self.in_flight and self.in_flight[0][0] <= now_ns:
            due, _, topic, payload, encoded = heapq.heappop(self.in_flight)
            self._deliver(topic, due, payload, encoded)

    def _send(self, topic: TopicSpec, stamp_ns: int, payload: Any, encoded: bool) -> None:
        fraction = self._drop.get(topic.name)
        if fraction is not None and self._rng.random() < fraction:
            self.dropped += 1
            return
        delay = self._delay_ns.get(topic.name)
        if delay:
            self._order += 1
            heapq.heappush(self.in_flight, (stamp_ns + delay, self._order, topic, payload, encoded))
            return
        self._deliver(topic, stamp_ns, payload, encoded)

    def _route(self, topic: TopicSpec) -> tuple[Callable[[Any], Any], list[Handler]]:
        """How a sample of ``topic`` reaches its readers on the sample wire (its value as
        received: ``AS_RECEIVED``, else the message round trip), and who reads it: the
        tracer's reader, then the subscribers."""
        key, types = topic.key, self.types
        as_received = AS_RECEIVED.get(key)
        if as_received is None:
            as_received = lambda sample: DECODE[key](ENCODE[key](sample, types))  # noqa: E731
        reader = self.tracer.reader(topic.name)
        sinks = ([reader] if reader is not None else []) + self.subscribers.get(topic.name, [])
        route = self._routes[topic.name] = (as_received, sinks)
        return route

    def _deliver(self, topic: TopicSpec, now_ns: int, payload: Any, encoded: bool) -> None:
        self.counts[topic.name] += 1
        as_received, sinks = self._routes.get(topic.name) or self._route(topic)
        if self.on_samples and not encoded:  # a sweep's runs: no message, one value for all readers
            if not sinks:
                return  # nobody reads it
            value = as_received(payload)
        else:
            message = payload if encoded else ENCODE[topic.key](payload, self.types)
            if self.recorder is not None:
                self.recorder.write(topic, now_ns, message)
            if not sinks:
                return
            try:
                value = DECODE[topic.key](message)
            except MessageError:  # the runner builds its messages, but a subscriber never crashes
                self.tracer.malformed += 1
                return
        for sink in sinks:
            sink(value, now_ns)


@contextlib.contextmanager
def _collector_paused() -> Iterator[None]:
    """Python's cyclic garbage collector is paused during the loop. The loop makes no reference
    cycles (its garbage goes by reference counting; tested), so the collector's runs would find
    nothing and only walk what the loop keeps: the heap set up before it (the typestore, numpy,
    shapely) and the samples kept for the metrics (named tuples, tracked for good: some 400 000
    on a 30 min field run): about 6 % of that run's time."""
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()


def check_can_reverse(planner: PlannerLogic, controller: ControllerLogic, source: str) -> None:
    """Refuse, before anything runs, a plan that reverses for a controller that cannot
    (the paper's and Stanley: docs/controller.md, "Reversing")."""
    segments = getattr(planner.trajectory, "segments", ())
    reverse = next((k for k, segment in enumerate(segments) if getattr(segment, "direction", 1) < 0), None)
    if reverse is None or getattr(controller.tracker, "reverses", False):
        return
    start = "at its start" if reverse == 0 else f"from segment {reverse}"
    raise ConfigError(f"{source}: the plan reverses {start}; controller '{controller.tracker.name}' cannot reverse "
                      "(--controller improved or pure_pursuit)")


class Simulation:
    """The closed loop: dynamics, planner and controller logic wired over a :class:`Bus`."""

    def __init__(self, parameters: Parameters, scenario: Scenario, faults: FaultPlan | None = None,
                 actions: Sequence[OperatorAction] = ()) -> None:
        self.parameters = parameters
        self.faults = faults or FaultPlan()
        self.actions = in_order(actions)  # engage / disengage / parameter changes (actions.py)
        self.scenario = scenario
        self.dynamics_config = DynamicsConfig.from_parameters(parameters["dynamics_node"])
        self.planner_config = PlannerConfig.from_parameters(parameters["planner_node"])
        self.controller_config = ControllerConfig.from_parameters(parameters["controller_node"])
        check_consistency(parameters, "parameters")
        joints = (self.controller_config.steering_joint, self.controller_config.wheel_joint)
        if joints != (STEER_JOINT, WHEEL_JOINT):  # the runner hands the joints over by value, not by name
            raise ConfigError(
                f"controller_node.steering_joint/wheel_joint: the simulated tractor publishes '{STEER_JOINT}' and "
                f"'{WHEEL_JOINT}', got {joints[0]!r} and {joints[1]!r} (other names are for a real tractor's driver)"
            )
        self.dynamics = DynamicsLogic(self.dynamics_config, scenario.initial_pose, initial_speed=scenario.start_speed)
        self.planner = PlannerLogic(scenario, self.planner_config)
        self.controller = ControllerLogic(self.controller_config, values=parameters["controller_node"])
        check_can_reverse(self.planner, self.controller, scenario.source)
        check_actions(self.actions, parameters["controller_node"])
        self.types = typestore().types

    @property
    def driver_topics(self) -> tuple[TopicSpec, ...]:
        """The driver topics this run uses beside the contract's (none with ``float64``)."""
        interfaces = {str(self.parameters[node].get("command_interface", "float64")) for node in ("controller_node", "dynamics_node")}
        keys = [key for i in sorted(interfaces) if i != "float64" for key in INTERFACE_TOPICS[i]]
        if self.dynamics_config.driver_sensors is not None:
            keys += SENSOR_TOPIC_KEYS
        return tuple(TOPIC_BY_KEY[key] for key in keys)

    @property
    def default_duration(self) -> float:
        """The planner's run: start delay + trajectory + settle_time, or its run_duration [s];
        with ``wait_for_engage``, counted while the controller is engaged; an excitation
        programme's run: the programme and a few seconds to stop."""
        programme = getattr(self.controller.tracker, "duration", None)
        if programme is not None:
            return programme + EXCITATION_STOP_TIME
        if not self.planner_config.wait_for_engage:
            return self.planner.run_duration
        end = engaged_run_end(self.actions, self.controller_config.engage_on_start, self.planner.run_duration)
        return math.inf if end is None else end  # never engaged long enough: only a given duration ends it

    @property
    def whole_run_duration(self) -> float:
        """The planner's whole run (start delay + trajectory + settle_time, engaged time where it
        waits for the engagement) [s]: a run this long or longer is checked for its goal."""
        if not self.planner_config.wait_for_engage:
            return self.planner.whole_run_duration
        end = engaged_run_end(self.actions, self.controller_config.engage_on_start, self.planner.whole_run_duration)
        return math.inf if end is None else end

    def run(
        self,
        bag_path: Path | None = None,
        duration: float | None = None,
        progress: Callable[[float], None] | None = None,
        stop_requested: Callable[[], bool] | None = None,
        wire: str | None = None,
        status_trace: bool = True,
    ) -> RunResult:
        """Run for ``duration`` simulated seconds (default :attr:`default_duration`).

        With ``bag_path`` every topic is recorded there. ``wire`` is how the nodes' traffic
        travels (:class:`Bus`): ``"messages"`` (always when recording) or ``"samples"`` (the
        default of an unrecorded run: the same commands and metrics, without the messages).
        ``status_trace`` False leaves the controller's status out of the trace (it feeds only
        the gain plots); on the samples wire the status is then not even produced. ``stop_requested`` is polled once per
        physics step (a signal handler sets it), so a run ends between two steps, never in the
        middle of writing a message; a ``KeyboardInterrupt`` ends it too. Either way the bag is
        closed and ``interrupted`` is set.
        """
        duration = self.default_duration if duration is None else duration
        if not math.isfinite(duration):
            raise ConfigError(NEVER_ENGAGED)
        tracer = TraceBuilder(status=status_trace)
        recorder = (BagRecorder(bag_path, typestore(), TOPICS + self.driver_topics, log_offset_ns=RUNNER_LOG_EPOCH_NS)
                    if bag_path is not None else None)
        start = time.perf_counter()
        with recorder if recorder is not None else contextlib.nullcontext():
            if recorder is not None:
                recorder.set_custom_data("tractor_sil.parameters", json.dumps(self.parameters, sort_keys=True))
                recorder.set_custom_data("tractor_sil.scenario", self.scenario.name)
                if self.faults.active:
                    recorder.set_custom_data("tractor_sil.faults", json.dumps(self.faults.__dict__, sort_keys=True))
            if wire is None:
                wire = "messages" if recorder is not None else "samples"
            bus = Bus(recorder, tracer, self.faults, wire)
            self._publish_identity(bus)
            with _collector_paused():
                loop_start = time.perf_counter()
                interrupted = self._loop(bus, duration, progress, stop_requested)
                loop_wall = time.perf_counter() - loop_start
        for name, n in bus.counts.items():  # the bus counts what the tracer was handed
            if n:
                tracer.count(name, n)
        wall = time.perf_counter() - start
        return RunResult(
            trace_builder=tracer,
            sim_time_s=self.dynamics.time_ns / NS_PER_S,
            wall_time_s=wall,
            interrupted=interrupted,
            warnings=self.planner.warnings,
            counts=dict(tracer.counts),
            dropped=bus.dropped,
            loop_wall_time_s=loop_wall,
        )

    def _publish_identity(self, bus: Bus) -> None:
        """/tractor/parameters: what each node publishes at start-up, and the runner's own."""
        now, types, topic = self.dynamics.time_ns, self.types, TOPIC_BY_KEY["parameters"]
        extras = {"planner_node": planner_io.identity(self.planner), "controller_node": controller_io.identity(self.controller)}
        for node, values in self.parameters.items():
            bus.publish_message(topic, now, parameters_to_msg(node, values, types, **extras.get(node, {})))
        runner: dict[str, Any] = {"faults": self.faults.__dict__ if self.faults.active else None}
        if self.actions:
            runner["actions"] = [{"time_s": a.time_s, "kind": a.kind, "changes": a.changes} for a in self.actions]
        bus.publish_message(topic, now, parameters_to_msg("tractor_sil", runner, types))

    def _loop(
        self,
        bus: Bus,
        duration: float,
        progress: Callable[[float], None] | None,
        stop_requested: Callable[[], bool] | None,
    ) -> bool:
        topic = TOPIC_BY_KEY
        dynamics, planner, controller = self.dynamics, self.planner, self.controller

        recording = bus.recorder is not None  # unrecorded, /tf and the command log have no reader
        with_tf = recording and self.dynamics_config.publish_odom_tf

        interface = str(self.parameters["controller_node"].get("command_interface", "float64"))
        creep = float(self.parameters["controller_node"].get("twist_creep_speed", 0.0))
        angle_from = str(self.parameters["controller_node"].get("angle_target_from", "measured"))

        def publish_commands(record: CommandRecord | None, now: int) -> None:
            if record is not None:
                for key, value in controller_io.command_samples(record, with_log=recording):
                    bus.publish(topic[key], now, value)
                driver = controller_io.driver_command(controller, record, interface, creep, angle_from)
                if driver is not None:  # a driver's form of the command (command_interface)
                    bus.publish(topic[driver[0]], now, driver[1])

        for key, accept in controller_io.ACCEPT.items():
            if key in controller_io.ANSWERED:
                bus.subscribe(topic[key], lambda value, now, a=accept: publish_commands(a(controller, value, now), now))
            else:
                bus.subscribe(topic[key], functools.partial(accept, controller))
        for key, accept in dynamics_io.ACCEPT_BY_INTERFACE[self.dynamics_config.command_interface].items():
            bus.subscribe(topic[key], functools.partial(accept, dynamics))
        sensors = None
        if self.dynamics_config.driver_sensors is not None:
            sensors = DriverSensors(self.dynamics_config.driver_sensors, self.dynamics_config.driver_wheelbase)
            bus.publish_message(topic["tf_static"], dynamics.time_ns,
                                static_transforms_to_msg(dynamics.time_ns, sensors.frames(), self.types))
        guidance, close_guidance = self._guidance_link(bus) if self.dynamics_config.command_interface == "isobus" else (None, None)

        end_ns = seconds_to_ns(duration)
        dt_ns = self.dynamics_config.physics_dt_ns
        state_period, reference_period = self.dynamics_config.publish_period_ns, self.planner_config.publish_period_ns
        control_period, status_period = self.controller_config.control_period_ns, self.controller_config.status_period_ns
        state_due = reference_due = control_due = status_due = 0
        clock_topic = topic["clock"] if self.dynamics_config.publish_clock else None
        status_topic = topic["status"]
        progress_every = max(1, (end_ns // dt_ns) // 100)
        bus.subscribe(topic["engaged"], lambda engaged, now: planner.on_engaged(engaged))
        actions = list(self.actions)
        step = 0
        now = dynamics.time_ns
        bus.publish(topic["engaged"], now, controller.engaged)  # latched: the controller's state at start-up
        planner.start(now)
        # a sample like the others: unrecorded, its message is never built (~70 000 poses on a field)
        bus.publish(topic["planned_path"], now, planner_io.planned_path_sample(planner, now))
        faults = self.faults
        noise = random.Random(faults.seed + 1) if (faults.odom_position_noise or faults.odom_yaw_noise) else None
        freezes = faults.freeze_start is not None
        last_odom: Any = None
        publish, localisation, step_plant = bus.publish, dynamics.localisation, dynamics.step  # the hot calls
        try:
            while True:
                if bus.in_flight:
                    bus.release(now)
                if clock_topic is not None:
                    publish(clock_topic, now, now)
                while actions and now >= actions[0].time_ns:
                    self._act(actions.pop(0), bus, now)
                if now >= reference_due:
                    reference_due += reference_period
                    for key, sample in planner_io.reference_samples(planner, now):
                        publish(topic[key], now, sample)
                if now >= state_due:
                    state_due += state_period
                    for key, sample in dynamics_io.truth_samples(dynamics):
                        if guidance is None or key != "joint_states":  # isobus: the bridge publishes the joints
                            publish(topic[key], now, sample)
                        if sensors is not None and key == "ground_truth":  # the raw sensors read the truth
                            for sensor_key, reading in sensors.samples(sample, dynamics.state[3]):
                                publish(topic[sensor_key], now, reading)
                for sample in localisation():
                    if noise is not None:
                        sample = dynamics_io.noisy_odometry(sample, noise, faults.odom_position_noise, faults.odom_yaw_noise)
                    for key, value in dynamics_io.localisation_samples(sample, with_tf):
                        if freezes and key == "odom":
                            if faults.frozen(now / NS_PER_S) and last_odom is not None:
                                value = last_odom  # a hung driver republishes its last message
                            last_odom = value
                        publish(topic[key], now, value)
                if now >= status_due:
                    status_due += status_period
                    bus.publish(status_topic, now, controller.status(now) if bus.reads(status_topic) else None)
                if now >= control_due:
                    control_due += control_period
                    publish_commands(controller.watchdog(now), now)
                if now >= end_ns:
                    break
                if stop_requested is not None and stop_requested():
                    return True
                if guidance is not None:
                    guidance(now)
                now = step_plant()
                step += 1
                if progress is not None and step % progress_every == 0:
                    progress(now / end_ns)
        except KeyboardInterrupt:
            return True
        finally:
            if close_guidance is not None:
                close_guidance()
        return False

    def _guidance_link(self, bus: Bus) -> tuple[Callable[[int], None], Callable[[], None]]:
        """``command_interface: isobus``: the controller's steering rate reaches the plant as
        ISO 11783-7 curvature commands through the guidance bridge, a virtual CAN bus and a
        simulated steering ECU; the ECU's estimated curvature comes back as the joints."""
        from tractor_driver.can_link import SimulatedGuidanceLink
        from tractor_driver.guidance import GuidanceParams

        dynamics, tractor = self.dynamics, self.dynamics_config.plant.tractor
        link = SimulatedGuidanceLink(GuidanceParams(self.dynamics_config.driver_wheelbase, tractor.max_steer_angle,
                                                    self.dynamics_config.command_timeout))
        joints_topic = TOPIC_BY_KEY["joint_states"]
        bus.subscribe(TOPIC_BY_KEY["cmd_steer"], link.bridge.on_steer)

        def step(now: int) -> None:
            joints, target = link.step(now, dynamics.state[3])
            for joint in joints:
                bus.publish(joints_topic, now, joint)
            if target is not None:
                dynamics.on_ecu_target(target, now)

        return step, link.close

    def _act(self, action: OperatorAction, bus: Bus, now: int) -> None:
        """An operator's action, as the rclpy node's service and parameter callbacks take it."""
        controller, topic = self.controller, TOPIC_BY_KEY
        if action.kind == "set":
            extras = change_parameters(controller, action.changes, now, action.origin)
            if extras is None:
                return  # the values it has already
            assert controller.values is not None
            bus.publish_message(topic["parameters"], now,
                                parameters_to_msg("controller_node", controller.values, self.types, **extras))
        elif controller.engage(action.kind == "engage"):
            bus.publish(topic["engaged"], now, controller.engaged)
