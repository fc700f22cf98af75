"""rclpy helpers shared by the three nodes: parameters from :class:`ParamSpec` rows, QoS
profiles from the topic contract, and a ``main()`` that survives Ctrl-C.

This is adapter code: rclpy is imported inside the functions, so importing this module (and
everything else in ``tractor_common``) works without ROS.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

from tractor_common.params import ParamSpec, ParamValue
from tractor_common.topics import RECORDER_DEPTH, TopicSpec, qos_of


def descriptor(spec: ParamSpec) -> Any:
    """The ``ParameterDescriptor`` of a parameter row (description with unit, range)."""
    from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, ParameterType

    kinds = {
        bool: ParameterType.PARAMETER_BOOL,
        int: ParameterType.PARAMETER_INTEGER,
        float: ParameterType.PARAMETER_DOUBLE,
        str: ParameterType.PARAMETER_STRING,
    }
    result = ParameterDescriptor(
        name=spec.name,
        type=kinds[spec.kind],
        description=spec.full_description(),
        additional_constraints=f"expected {spec.expected()}",
        # A float parameter written as an integer (control_rate: 50) is what users write and
        # what the runner accepts; rclpy refuses it unless the type may vary. The value is
        # then checked and converted by the same ParamSpec.check as in the runner.
        dynamic_typing=spec.kind is float,
    )
    if spec.kind is float and (spec.min_value is not None or spec.max_value is not None):
        low = -math.inf if spec.min_value is None else spec.min_value
        high = math.inf if spec.max_value is None else spec.max_value
        result.floating_point_range = [FloatingPointRange(from_value=low, to_value=high, step=0.0)]
    return result


def declare_parameters(
    node: Any, specs: Sequence[ParamSpec], on_change: Callable[[dict[str, Any]], str | None] | None = None
) -> dict[str, ParamValue]:
    """Declare every parameter with its descriptor; return the values, validated.

    Values come from the parameter file (``--params-file``) or the defaults; a value out of
    range stops the node at start-up with a message naming the parameter. Changing a parameter
    while the node runs (``ros2 param set``) goes to ``on_change({name: value})``, which applies
    it and returns None, or returns the reason it is refused; without ``on_change`` every change
    is refused, because the node reads its parameters once.
    """
    import rclpy.exceptions
    from rcl_interfaces.msg import SetParametersResult

    values: dict[str, ParamValue] = {}
    where = f"node '{node.get_name()}'"
    refused = (rclpy.exceptions.InvalidParameterValueException, rclpy.exceptions.InvalidParameterTypeException)
    for spec in specs:
        try:
            parameter = node.declare_parameter(spec.name, spec.default, descriptor(spec))
        except refused:
            # Give the runner's message for the same value (rclpy's own names no range).
            override = getattr(node, "_parameter_overrides", {}).get(spec.name)
            if override is not None:
                spec.check(override.value, where)
            raise
        values[spec.name] = spec.check(parameter.value, where)

    names = {spec.name for spec in specs}

    def check_changes(parameters: list[Any]) -> Any:
        # The nodes allow undeclared parameters only so that a misspelt `ros2 param set` reaches
        # this check and gets its name and a "did you mean" (rclpy's own refusal names nothing).
        for parameter in parameters:
            if parameter.name not in names and not node.has_parameter(parameter.name):
                from tractor_common.params import unknown_parameter

                reason = str(unknown_parameter(parameter.name, sorted(names), where))
                return SetParametersResult(successful=False, reason=reason)
        changes = {parameter.name: parameter.value for parameter in parameters if parameter.name in names}
        if not changes:
            return SetParametersResult(successful=True)
        if on_change is None:
            reason: str | None = f"{next(iter(changes))} is read at start-up; restart the node to change it"
        else:
            reason = on_change(changes)
        return SetParametersResult(successful=reason is None, reason=reason or "")

    node.add_on_set_parameters_callback(check_changes)
    return values


def publish_parameters(node: Any, values: dict[str, ParamValue], types: Any, **extra: Any) -> Any:
    """Publish the node's parameters once on the latched /tractor/parameters (the bag's record
    of what ran); returns the publisher, which the node must keep."""
    from tractor_common.messages import parameters_to_msg
    from tractor_common.topics import TOPIC_BY_KEY, TOPICS

    # The contract topics this node reaches under another name (a remapping at launch, e.g. the
    # controller's odometry from robot_localization), so a bag says what each node really read.
    remapped = {t.name: node.resolve_topic_name(t.name) for t in TOPICS if node.resolve_topic_name(t.name) != t.name}
    if remapped:
        extra = {**extra, "remapped": remapped}
    topic = TOPIC_BY_KEY["parameters"]
    publisher = node.create_publisher(types[topic.msgtype], topic.name, qos_profile(topic))
    publisher.publish(parameters_to_msg(node.get_name(), values, types, **extra))
    return publisher


def qos_profile(topic: TopicSpec, *, publisher: bool = False) -> Any:
    """The rclpy ``QoSProfile`` the contract gives ``topic``; a ``publisher`` keeps
    ``RECORDER_DEPTH`` messages for a reader that falls behind (the recorder)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    spec = qos_of(topic)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=max(spec.depth, RECORDER_DEPTH) if publisher and not spec.transient_local else spec.depth,
        reliability=ReliabilityPolicy.RELIABLE if spec.reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if spec.transient_local else DurabilityPolicy.VOLATILE,
    )


def guarded(node: Any, callback: Callable[..., None], topic: str) -> Callable[..., None]:
    """Wrap a callback so that an unexpected error is logged and the node keeps running."""

    def run(*args: Any) -> None:
        try:
            callback(*args)
        except Exception as exc:  # noqa: BLE001 - a bad message must never crash a node
            node.get_logger().error(f"{topic}: dropped a message: {exc}", throttle_duration_sec=1.0)

    return run


def spin_node(node_factory: Callable[[], Any], args: Sequence[str] | None = None) -> int:
    """``rclpy.init``, build the node, spin until Ctrl-C (SIGINT or SIGTERM) or until the node
    is ``finished`` (the planner), then clean up; 0 on either, 2 on bad parameters.

    The stop is the node's own: a signal, whenever it comes (during start-up too), only asks
    for it. The spin loop ends after the callback in progress, the node's timers are cancelled,
    and only then are the node destroyed and the context shut down. rclpy's own handler shuts
    the context down at once instead, under a timer that is about to publish ("publisher's
    context is invalid", "failed to initialize wait set").
    """
    import signal
    import sys

    stop_requested = []

    def request_stop(signum: int, frame: Any) -> None:
        stop_requested.append(signum)

    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, request_stop)

    import rclpy
    import rclpy.exceptions
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from tractor_common.errors import TractorSilError

    bad_start = (TractorSilError, getattr(rclpy.exceptions, "ParameterException", TractorSilError))

    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    try:
        if not stop_requested:
            node = node_factory()
            executor = SingleThreadedExecutor()
            executor.add_node(node)
            while not stop_requested and not getattr(node, "finished", False) and rclpy.ok():
                executor.spin_once(timeout_sec=0.1)  # a signal is seen within 0.1 s
    except bad_start as exc:  # bad parameters or scenario: one clear line, no traceback
        print(f"error: {exc}", file=sys.stderr)
        return 2
    finally:
        # Stopping now: a further SIGINT (a launcher repeats it for nodes that were still
        # starting) must not kill the teardown, as Python's default handler would once it is
        # reinstated at exit.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        if node is not None:
            for timer in node.timers:
                timer.cancel()
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
