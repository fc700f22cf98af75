"""``tractor-sil replay``: every command of a bag recomputed from the inputs it was computed from."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tractor_common.angles import NS_PER_S
from tractor_common.errors import BagError
from tractor_common.messages import (
    MessageError,
    command_record_from_msg,
    joint_state_from_msg,
    odometry_from_msg,
    parameters_from_msg,
    path_points_from_msg,
    reference_from_msgs,
    reference_twist_from_msg,
)
from tractor_common.samples import CommandRecord, JointSample, OdometrySample, ReferenceSample
from tractor_common.topics import TOPIC_BY_KEY
from tractor_fuzzy_pid.controller_logic import ControllerConfig, ControllerLogic
from tractor_fuzzy_pid.excitation import ExcitationTracker, programme_from_text
from tractor_sil.config.parameters import ConfigFiles, load_parameters
from tractor_sil.record.bag import identity_remaps, read_bag, remapped
from tractor_sil.record.identity import bag_identity, bag_parameters, resolve_bag


@dataclass(frozen=True)
class ReplayResult:
    """What ``replay`` compared: commands recomputed, the largest differences, and every
    command that could not be recomputed, by reason."""

    compared: int
    watchdog: int
    max_drive_diff: float
    max_steer_diff: float
    unpaired: dict[str, int]
    notes: list[str]
    cut_off: int = 0  # commands whose odometry came after the bag's last one (the recording stopped)


def replay_bag(bag: Path, *, config: ConfigFiles = None, remap: Mapping[str, str] | None = None) -> ReplayResult:
    """Recompute every command of a bag from the inputs it was computed from, and compare.

    Each ``/tractor/controller/command_log`` entry names the odometry it answers and the
    joints, reference and reference twist (by stamp) the controller had, so the replay does not
    depend on the order or times at which a recorder received the messages: a ``ros2 bag
    record`` bag of the live graph replays as exactly as the runner's own.
    """
    bag = resolve_bag(bag)
    remaps = identity_remaps(bag, remap or {})  # as the controller read it (a launch-time remapping)
    opened = remapped(read_bag(bag), remaps)
    topic = {key: spec.name for key, spec in TOPIC_BY_KEY.items()}
    if topic["command_log"] not in opened.topic_types:
        from tractor_sil.record.log_table import imported_log_hint

        raise BagError(
            f"{bag}: topic {topic['command_log']} is missing; replay pairs each command with its inputs through it"
            + imported_log_hint(bag)
        )
    odometry: dict[int, OdometrySample] = {}
    joints: dict[int, JointSample] = {}
    joint_messages: list[Any] = []
    poses: dict[int, ReferenceSample] = {}
    twists: dict[int, tuple[float, float]] = {}
    records: list[CommandRecord] = []
    path: list[tuple[float, float]] | None = None
    documents: dict[str, dict[str, Any]] = {}
    revisions: dict[int, dict[str, Any]] = {}
    drive_count = 0
    malformed = 0
    for message in opened.messages:
        name, msg = message.topic, message.message
        try:
            if name == topic["odom"]:
                sample = odometry_from_msg(msg)
                odometry.setdefault(sample.stamp_ns, sample)
            elif name == topic["joint_states"]:
                joint_messages.append(msg)  # decoded below, by the controller's joint names
            elif name == topic["reference"]:
                r = reference_from_msgs(msg)
                poses[r.stamp_ns] = r
            elif name == topic["reference_twist"]:
                speed, yaw_rate, stamp = reference_twist_from_msg(msg)
                twists[stamp] = (speed, yaw_rate)
            elif name == topic["command_log"]:
                records.append(command_record_from_msg(msg))
            elif name == topic["cmd_drive"]:
                drive_count += 1
            elif name == topic["planned_path"] and path is None:
                path = path_points_from_msg(msg)
            elif name == topic["parameters"]:
                document = parameters_from_msg(msg)
                documents.setdefault(document["node"], document)
                if document["node"] == "controller_node" and "parameters_revision" in document:
                    revisions[int(document["parameters_revision"])] = document  # a live change
        except (MessageError, TypeError, ValueError):
            malformed += 1
    identity = bag_identity(documents, opened.custom_data, bag)
    notes: list[str] = list(opened.notes)
    values = bag_parameters(identity, config, "controller_node", bag, notes)["controller_node"]
    controller_config = ControllerConfig.from_parameters(values)
    for msg in joint_messages:
        try:
            j = joint_state_from_msg(msg, controller_config.steering_joint, controller_config.wheel_joint)
            joints[j.stamp_ns] = j
        except (MessageError, TypeError, ValueError):
            malformed += 1
    programme_text = documents.get("controller_node", {}).get("excitation_program_yaml")
    tracker = None
    if controller_config.controller == "excitation" and programme_text and config is None:
        # The programme the bag was recorded with, not today's file of that name.
        tracker = ExcitationTracker(programme_from_text(
            programme_text, f"{bag}: /tractor/parameters excitation_program_yaml",
            max_steer_angle=controller_config.max_steer_angle, max_steer_rate=controller_config.max_steer_rate))
    logic = ControllerLogic(controller_config, tracker, values=values)
    revision_values = _revision_values(values, revisions, replace_base=config is not None)
    if path is not None:
        logic.on_planned_path(path)
    unpaired: dict[str, int] = {}
    compared = watchdog = 0
    max_drive = max_steer = 0.0
    last_odometry = max(odometry, default=-1)
    cut_off = 0
    gaps = _numbering_gaps(records)
    if gaps:
        lost = sum(count for _, count in gaps)
        where = ", ".join(f"{count} before #{sequence}" for sequence, count in gaps[:3])
        notes.append(f"{bag}: the command log misses {lost} of the controller's commands ({where}): "
                     "the controller's state after them is not the replay's")
    elif records and records[0].sequence < 0:
        notes.extend(_unanswered_before(bag, records, odometry))
    gap_starts = {sequence for sequence, _ in gaps}
    state_unknown = False
    for record in records:
        if record.source == "odometry" and record.odom_stamp_ns > last_odometry:
            cut_off += 1  # answered odometry the recorder did not get before it stopped
            continue
        state_unknown = state_unknown or record.sequence in gap_starts
        missing = _set_controller_state(logic, record, revision_values) or _set_recorded_inputs(
            logic, record, joints, poses, twists)
        if state_unknown:
            missing = missing or MISSED_COMMANDS
        if record.source == "odometry":
            sample = odometry.get(record.odom_stamp_ns)
            if sample is None:
                missing = missing or "its odometry message is not in the bag"
            if missing:
                unpaired[missing] = unpaired.get(missing, 0) + 1
                if sample is not None:
                    logic.answer_odometry(sample, record.receive_ns)  # keep the controller's state in step
                continue
            answer = logic.answer_odometry(sample, record.receive_ns)
            command = answer.command if answer is not None else None
            compared += 1
        else:
            command = logic.command_now(record.receive_ns)
            if missing:
                unpaired[missing] = unpaired.get(missing, 0) + 1
                continue
            watchdog += 1
        if command is None:
            unpaired["the controller now rejects its odometry"] = unpaired.get("the controller now rejects its odometry", 0) + 1
            continue
        max_drive = max(max_drive, abs(command.drive - record.command.drive))
        max_steer = max(max_steer, abs(command.steer - record.command.steer))
    if not records:
        raise BagError(f"{bag}: no {topic['command_log']} messages to compare with")
    if drive_count != len(records):
        notes.append(f"{bag}: {drive_count} {topic['cmd_drive']} messages but {len(records)} command-log entries")
    if malformed:
        notes.append(f"{bag}: {malformed} messages could not be read and were left out")
    switches = sum(1 for before, after in zip(records, records[1:]) if before.engaged != after.engaged)
    if revisions or switches:
        notes.append(f"{bag}: the controller followed the bag's {len(revisions)} live parameter change(s) and "
                     f"{switches} engage/disengage(s), each from the command that names it")
    return ReplayResult(compared, watchdog, max_drive, max_steer, unpaired, notes, cut_off)


def _revision_values(
    values: dict[str, Any], revisions: dict[int, dict[str, Any]], replace_base: bool
) -> dict[int, dict[str, Any]]:
    """The controller's parameter values under each live change (revision) the bag records:
    the values it published, or with ``replace_base`` (``replay --config``) the changes made
    on top of the given values."""
    result = {0: values}
    for number in sorted(revisions):
        document = revisions[number]
        if replace_base:
            result[number] = result.get(number - 1, values) | dict(document.get("changed", {}))
        else:
            result[number] = load_parameters(None)["controller_node"] | document["parameters"]
    return result


def _set_controller_state(logic: ControllerLogic, record: CommandRecord, revision_values: dict[int, dict[str, Any]]) -> str:
    """Put the controller in the state the record was computed in (engaged or not, the live
    parameter revision, the commanded steering angle), as the engage service and the parameter
    callback did; returns what is
    missing from the bag ('' if nothing)."""
    if record.parameters_revision != logic.parameters_revision:
        values = revision_values.get(record.parameters_revision)
        if values is None:
            return f"its parameter revision {record.parameters_revision} is not in the bag (/tractor/parameters)"
        logic.reconfigure(ControllerConfig.from_parameters(values), values, record.parameters_revision)
    if record.engaged != logic.engaged:
        logic.engage(record.engaged)
    if record.commanded_angle is not None:  # the one state that sums the whole history: restored
        logic.commanded_angle = record.commanded_angle
    return ""


MISSED_COMMANDS = "it follows commands of the controller that are not in the bag (its state is unknown)"


def _numbering_gaps(records: list[CommandRecord]) -> list[tuple[int, int]]:
    """(sequence number, commands missing before it) wherever the numbered command log skips:
    commands the controller computed (and whose state it kept) but the recorder never got."""
    gaps, expected = [], 0
    for record in records:
        if record.sequence < 0:
            continue
        if record.sequence > expected:
            gaps.append((record.sequence, record.sequence - expected))
        expected = max(expected, record.sequence + 1)
    return gaps


def _unanswered_before(bag: Path, records: list[CommandRecord], odometry: dict[int, OdometrySample]) -> list[str]:
    """For a command log without numbers: the odometry older than the first answered one. A
    controller answers every odometry message, so unless it started late, the bag misses its
    first commands and the state they left."""
    first = next((r.odom_stamp_ns for r in records if r.source == "odometry"), None)
    older = sum(1 for stamp in odometry if first is not None and stamp < first)
    if not older:
        return []
    return [f"{bag}: {older} odometry messages precede the one the first recorded command answers "
            f"(stamp {first / NS_PER_S:.3f} s): if the controller answered them, the recorder missed those "
            "commands and the state they left (this command log is not numbered, so the replay cannot tell)"]


def _set_recorded_inputs(
    logic: ControllerLogic,
    record: CommandRecord,
    joints: dict[int, JointSample],
    poses: dict[int, ReferenceSample],
    twists: dict[int, tuple[float, float]],
) -> str:
    """Give the controller the joints and reference the record says it had; returns what is
    missing from the bag ('' if nothing)."""
    if record.joints_stamp_ns >= 0:
        if record.joints_stamp_ns not in joints:
            return "its joint_states message is not in the bag"
        logic.joints = joints[record.joints_stamp_ns]
    if record.reference_stamp_ns >= 0:
        pose = poses.get(record.reference_stamp_ns)
        if pose is None:
            return "its reference message is not in the bag"
        speed, curvature = 0.0, 0.0
        if record.twist_stamp_ns >= 0:
            if record.twist_stamp_ns not in twists:
                return "its reference_twist message is not in the bag"
            speed, yaw_rate = twists[record.twist_stamp_ns]
            curvature = yaw_rate / speed if abs(speed) > 1e-9 else 0.0
        logic.reference = pose._replace(speed=speed, curvature=curvature)
        logic.twist_stamp_ns = record.twist_stamp_ns
    return ""
