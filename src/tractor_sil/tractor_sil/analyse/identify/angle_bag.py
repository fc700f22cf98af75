"""A rosbag2 bag of an angle-commanded steering read into :class:`AngleSignals`: the target angle
of ``/tractor/cmd/ackermann`` (an imported log's curvature already an angle, its identity
says so), the measured angle of ``/tractor/joint_states`` (the steering joint alone: a log may
have no wheel speed) and the engaged spans of ``/tractor/engaged`` (the whole bag without it).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from tractor_common.errors import BagError
from tractor_sil.analyse.identify.signals import AngleSignals, Servo

MIN_SAMPLES = 10
GAP_STEPS = 5.0  # a gap in the measured angle longer than this many sample periods splits a span


def is_angle_bag(bag: Path) -> bool:
    """Whether ``bag``'s steering is commanded with an angle: it has ``/tractor/cmd/ackermann`` and
    either no rate command or a simulated tractor that obeyed the angle (its dynamics node's
    ``command_interface`` ackermann; the controller publishes both forms then)."""
    from tractor_common.messages import MessageError, parameters_from_msg
    from tractor_common.topics import TOPIC_BY_KEY
    from tractor_sil.record.bag import read_bag
    from tractor_sil.record.identity import bag_identity, resolve_bag

    bag = resolve_bag(bag)
    names = {key: TOPIC_BY_KEY[key].name for key in ("cmd_ackermann", "cmd_steer", "parameters", "command_log")}
    opened = read_bag(bag, [names["parameters"]])
    if names["cmd_ackermann"] not in opened.topic_types:
        return False
    if names["cmd_steer"] not in opened.topic_types and names["command_log"] not in opened.topic_types:
        return True
    documents: dict[str, dict[str, Any]] = {}
    for message in opened.messages:
        try:
            document = parameters_from_msg(message.message)
            documents.setdefault(document["node"], document)
        except (MessageError, ValueError, TypeError, AttributeError, KeyError):
            continue
    dynamics = bag_identity(documents, opened.custom_data, bag).parameters.get("dynamics_node", {})
    return str(dynamics.get("command_interface", "")) == "ackermann"


def angle_signals_from_bag(bag: Path) -> AngleSignals:
    """The aligned signals of ``bag``; :class:`BagError` naming the topic if one is missing."""
    from tractor_common.messages import (
        MessageError,
        ackermann_from_msg,
        command_record_from_msg,
        joint_names,
        parameters_from_msg,
        stamp_from_msg,
    )
    from tractor_common.topics import TOPIC_BY_KEY
    from tractor_sil.record.bag import read_bag
    from tractor_sil.record.identity import bag_identity, resolve_bag

    bag = resolve_bag(bag)
    names = {key: TOPIC_BY_KEY[key].name
             for key in ("cmd_ackermann", "joint_states", "engaged", "parameters", "command_log")}
    opened = read_bag(bag, names.values())
    offset = int(getattr(opened, "log_offset_ns", 0) or 0)  # a runner bag logs at its stamps plus this
    for key, what in (("cmd_ackermann", "the commanded steering angles"), ("joint_states", "the measured steering angle")):
        if names[key] not in opened.topic_types:
            raise BagError(f"{bag}: topic {names[key]} is missing; identify needs it ({what})")
    targets: list[tuple[int, float, float]] = []
    sent: dict[int, int] = {}  # the command log's: the odometry stamp answered -> when the command was sent
    joint_messages: list[Any] = []
    engaged: list[tuple[int, bool]] = []
    documents: dict[str, dict[str, Any]] = {}
    malformed = 0
    for message in opened.messages:
        topic, msg = message.topic, message.message
        try:
            if topic == names["cmd_ackermann"]:
                command = ackermann_from_msg(msg)
                stamp = command.stamp_ns or message.log_time_ns - offset  # an unstamped command: when it was recorded
                targets.append((stamp, command.steering_angle, abs(command.steering_angle_velocity)))
            elif topic == names["command_log"]:
                record = command_record_from_msg(msg)
                if record.source == "odometry":
                    sent[record.odom_stamp_ns] = record.receive_ns
            elif topic == names["joint_states"]:
                joint_messages.append(msg)
            elif topic == names["engaged"]:
                engaged.append((message.log_time_ns - offset, bool(msg.data)))  # unstamped: on the stamps' clock
            elif topic == names["parameters"]:
                document = parameters_from_msg(msg)
                documents.setdefault(document["node"], document)
        except (MessageError, AttributeError, TypeError, ValueError):
            malformed += 1
    notes: list[str] = []
    mode = documents.get("controller_node", {}).get("parameters", {}).get("controller")
    if sent and mode != "excitation":  # an excitation programme stamps its targets when it sends them
        targets = on_send_clock(targets, sent, notes)
    steering_joint = joint_names(documents.get("controller_node", {}).get("parameters", {}))[0]
    joints: list[tuple[int, float]] = []
    for msg in joint_messages:
        try:
            i = list(msg.name).index(steering_joint)
            joints.append((stamp_from_msg(msg.header.stamp), float(list(msg.position)[i])))
        except (MessageError, AttributeError, TypeError, ValueError, IndexError):
            malformed += 1
    for key, rows in (("cmd_ackermann", targets), ("joint_states", joints)):
        if len(rows) < MIN_SAMPLES:
            raise BagError(f"{bag}: topic {names[key]} has {len(rows)} messages with the "
                           f"{'steering angle' if key == 'cmd_ackermann' else steering_joint + ' joint'}; "
                           f"identify needs at least {MIN_SAMPLES}")
    notes = list(opened.notes) + notes
    if malformed:
        notes.append(f"{malformed} messages could not be read and were left out")
    identity = bag_identity(documents, opened.custom_data, bag)
    imported = documents.get("log_import", {})
    said = {**imported.get("parameters", {}), **imported}  # the import's identity, at its top or in its parameters
    kind = str(said.get("steering_command_kind", "angle"))
    if kind == "curvature":
        notes.append("the log's steering command is a curvature, turned into angles with the wheelbase "
                     f"{said.get('wheelbase', '?')} m by import-log")
    # The simulator's plant behind the servo: its PI velocity servo follows the servo's rate, so
    # the servo is fitted through it, as the profile will be replayed (a foreign log: the default
    # parameter file's plant, without its rate limit, which a real tractor's cylinder sets).
    from tractor_sil.config.parameters import load_parameters

    dynamics = identity.parameters.get("dynamics_node")
    values = {**load_parameters(None)["dynamics_node"], **(dynamics or {})}
    plant = (Servo(float(values["servo_k_sigma"]), float(values["servo_ki_sigma"]))
             if str(values.get("model", "dynamic")) == "dynamic" else None)
    plant_rate = float(values["max_steer_rate"]) if dynamics is not None else math.inf
    if dynamics is None and plant is not None:
        notes.append("the servo is fitted through the simulator's steering-rate servo of the default parameter file "
                     "(the bag carries no dynamics_node parameters), as identified.yaml will replay it")
    targets.sort(key=lambda row: row[0])
    joints.sort(key=lambda row: row[0])
    t0 = targets[0][0]
    c, j = np.asarray(targets, dtype=float), np.asarray(joints, dtype=float)
    target_t = (np.asarray([row[0] for row in targets], dtype=np.int64) - t0) / 1e9
    joint_t = (np.asarray([row[0] for row in joints], dtype=np.int64) - t0) / 1e9
    segments = split_at_gaps(engaged_spans(engaged, t0, float(min(target_t[0], joint_t[0])),
                                           float(max(target_t[-1], joint_t[-1]))), joint_t)
    if not engaged:
        notes.append(f"the bag has no {names['engaged']}: the servo is fitted on all of it")
    elif not segments:
        raise BagError(f"{bag}: topic {names['engaged']} says the steering was never engaged; identify fits the servo "
                       "on the engaged spans")
    else:
        notes.append(f"the servo is fitted on {len(segments)} engaged span(s), "
                     f"{sum(end - start for start, end in segments):.1f} s in all")
    tractor = {"wheelbase": float(said["wheelbase"])} if said.get("wheelbase") else {}  # the column map's tractor
    return AngleSignals(target_t, c[:, 1], c[:, 2], joint_t, j[:, 1], segments, plant, plant_rate, kind, notes, tractor)


def on_send_clock(targets: list[tuple[int, float, float]], sent: dict[int, int],
                  notes: list[str]) -> list[tuple[int, float, float]]:
    """The targets at the instants they were sent. This project's trackers stamp a command with the
    odometry it answers, which a localisation's latency delivered later: the command log says
    when each was computed and sent (the servo's dead time counts from then)."""
    moved = [(sent.get(stamp, stamp), angle, cap) for stamp, angle, cap in targets]
    found = sum(stamp in sent for stamp, _, _ in targets)
    if found < len(targets):
        notes.append(f"{len(targets) - found} of {len(targets)} steering targets are not in the command log: "
                     "taken at their stamps")
    return moved


def split_at_gaps(spans: list[tuple[float, float]], t: np.ndarray) -> list[tuple[float, float]]:
    """``spans`` split where the measured angle has a gap of more than GAP_STEPS sample periods
    (a log split into segments, a recorder that lost messages): the servo's state across it is
    unknown, so each part starts afresh."""
    if t.size < 2:
        return spans
    step = float(np.median(np.diff(t)))
    gaps = np.flatnonzero(np.diff(t) > GAP_STEPS * step)
    out = []
    for start, end in spans:
        for i in gaps[(t[gaps] >= start) & (t[gaps + 1] <= end)]:
            out.append((start, float(t[i])))
            start = float(t[i + 1])
        out.append((start, end))
    return out


def engaged_spans(engaged: list[tuple[int, bool]], t0_ns: int, start: float, end: float) -> list[tuple[float, float]]:
    """The spans [s from ``t0_ns``] in which the last engaged state said True; the whole of
    ``start``-``end`` without any state."""
    if not engaged:
        return [(start, end)]
    spans, since = [], None
    for stamp, state in sorted(engaged):
        t = (stamp - t0_ns) / 1e9
        if state and since is None:
            since = max(t, start)
        elif not state and since is not None:
            if t > since:
                spans.append((since, t))
            since = None
    if since is not None and end > since:
        spans.append((since, end))
    return spans
