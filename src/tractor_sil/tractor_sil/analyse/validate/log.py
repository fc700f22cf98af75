"""A bag read for validation: what the tractor was commanded, what it did, and when it was engaged.

Only what a real tractor's log holds is read: the steering command (``/tractor/cmd/ackermann``
angle targets or ``/tractor/cmd/steer`` rates: the one the bag's tractor obeyed), the drive
command (the Ackermann speed or ``/tractor/cmd/drive``; none: the logged speed is imposed), the
measured steering angle (``/tractor/joint_states``), the pose, speed and yaw rate
(``/tractor/odom``) and ``/tractor/engaged``; never the ground truth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tractor_common.errors import BagError

ANGLE, RATE = "angle", "rate"  # the two kinds of steering command validate plays
MIN_MESSAGES = 5  # fewer messages of a topic than this: the bag has none to speak of


@dataclass
class Series:
    """Samples of one signal: stamps [ns, the bag's clock] and values, in time order."""

    t_ns: np.ndarray  # int64
    values: dict[str, np.ndarray]

    def __len__(self) -> int:
        return int(self.t_ns.size)

    def at(self, name: str, t_ns: np.ndarray | int, origin_ns: int) -> np.ndarray:
        """``name`` linearly interpolated at ``t_ns`` (held beyond the ends)."""
        t = (np.asarray(t_ns, dtype=np.int64) - origin_ns) / 1e9
        return np.interp(t, (self.t_ns - origin_ns) / 1e9, self.values[name])


@dataclass
class ValidationLog:
    """What a bag says, for playing its commands through the simulated tractor."""

    bag: Path
    odom: Series  # x, y [m], yaw [rad, unwrapped], speed [m/s], yaw_rate [rad/s]
    joints: Series  # angle [rad] (the measured steering angle)
    steering: Series  # angle kind: target [rad], velocity [rad/s]; rate kind: rate [rad/s]
    steering_kind: str  # ANGLE | RATE
    steering_topic: str
    drive: Series | None  # speed [m/s] commanded; None: the logged speed is imposed
    drive_source: str  # what the drive is, in words
    engaged: list[tuple[int, int]] | None  # engaged intervals [ns]; None: the bag has no /tractor/engaged
    dynamics: dict[str, Any]  # the bag's tractor: its dynamics_node parameters (config/tractor.yaml's if none)
    origin_ns: int  # the bag's first stamp: times are printed as seconds from it
    notes: list[str] = field(default_factory=list)
    unscored: frozenset[str] = frozenset()  # of yaw_rate, heading, position: what the log does not have


def log_from_bag(bag: Path) -> ValidationLog:
    """The signals of ``bag`` validate needs; :class:`BagError` in one line naming the topic when
    one is missing (the steering command, the steering angle, the odometry)."""
    from tractor_common.messages import MessageError, odometry_from_msg, parameters_from_msg
    from tractor_common.topics import STEER_JOINT, TOPIC_BY_KEY
    from tractor_sil.record.bag import read_bag
    from tractor_sil.record.identity import bag_identity, resolve_bag

    bag = resolve_bag(bag)
    names = {key: TOPIC_BY_KEY[key].name for key in
             ("odom", "joint_states", "cmd_ackermann", "cmd_steer", "cmd_drive", "engaged", "parameters")}
    opened = read_bag(bag, names.values())
    offset = opened.log_offset_ns  # the unstamped topics' log times onto the stamps' clock (a runner bag's epoch)
    rows: dict[str, list[tuple[Any, ...]]] = {key: [] for key in names}
    joint_messages: list[Any] = []
    documents: dict[str, dict[str, Any]] = {}
    malformed = 0
    for message in opened.messages:
        topic, msg = message.topic, message.message
        try:
            if topic == names["odom"]:
                o = odometry_from_msg(msg)
                rows["odom"].append((o.stamp_ns, o.x, o.y, o.yaw, o.speed, o.yaw_rate))
            elif topic == names["joint_states"]:
                joint_messages.append(msg)  # decoded below, by the bag's steering joint's name
            elif topic == names["cmd_ackermann"]:  # at the time it was sent (log time), as the tractor got it
                drive = msg.drive
                rows["cmd_ackermann"].append((message.log_time_ns - offset, float(drive.steering_angle),
                                              float(drive.steering_angle_velocity), float(drive.speed)))
            elif topic in (names["cmd_steer"], names["cmd_drive"]):
                key = "cmd_steer" if topic == names["cmd_steer"] else "cmd_drive"
                rows[key].append((message.log_time_ns - offset, float(msg.data)))
            elif topic == names["engaged"]:
                rows["engaged"].append((message.log_time_ns - offset, bool(msg.data)))
            elif topic == names["parameters"]:
                document = parameters_from_msg(msg)
                documents.setdefault(document["node"], document)
        except (MessageError, AttributeError, TypeError, ValueError):
            malformed += 1
    identity = bag_identity(documents, opened.custom_data, bag)
    imported = identity.parameters.get("log_import", {})
    joint = str(identity.parameters.get("controller_node", {}).get("steering_joint", STEER_JOINT))
    for msg in joint_messages:
        try:
            rows["joint_states"].append((_stamp(msg), _joint_angle(msg, joint)))
        except (AttributeError, TypeError, ValueError, IndexError):
            malformed += 1
    notes = list(opened.notes)
    if malformed:
        notes.append(f"{malformed} messages could not be read and were left out")
    finite = {key: [r for r in values if all(math.isfinite(v) for v in r[1:] if isinstance(v, float))]
              for key, values in rows.items()}
    if len(finite["odom"]) < MIN_MESSAGES:
        raise BagError(f"{bag}: topic {names['odom']} has {len(finite['odom'])} messages; validate needs the logged "
                       "pose, heading and yaw rate from it")
    if len(finite["joint_states"]) < MIN_MESSAGES:
        raise BagError(f"{bag}: no steering angle: topic {names['joint_states']} has {len(finite['joint_states'])} "
                       f"messages with joint '{joint}'; validate compares the simulated steering angle with it")
    kind, topic_key = _steering_source(bag, identity.parameters, finite, names)
    dynamics = _tractor(identity.parameters, imported, notes)
    odom = _series(finite["odom"], ("x", "y", "yaw", "speed", "yaw_rate"))
    odom.values["yaw"] = np.unwrap(odom.values["yaw"])
    joints = _series(finite["joint_states"], ("angle",))
    if kind == ANGLE:
        steering = _series(finite["cmd_ackermann"], ("target", "velocity", "speed"))
        speed_logged = _speed_commanded(imported)
        drive = Series(steering.t_ns, {"speed": steering.values["speed"]}) if speed_logged else None
        source = "the Ackermann command's speed" if speed_logged else "the logged speed, imposed (the log has no speed command)"
    else:
        steering = _series(finite["cmd_steer"], ("rate",))
        logged = len(finite["cmd_drive"]) >= MIN_MESSAGES and _speed_commanded(imported)
        drive = _series(finite["cmd_drive"], ("speed",)) if logged else None
        source = f"{names['cmd_drive']}" if drive is not None else "the logged speed, imposed (the log has no drive command)"
    engaged = _engaged_intervals(finite["engaged"], max(int(odom.t_ns[-1]), int(joints.t_ns[-1])) + 1) \
        if finite["engaged"] else None
    origin = int(min(odom.t_ns[0], joints.t_ns[0], steering.t_ns[0]))
    unscored = _not_logged(imported)
    if unscored:
        notes.append(f"the log has no {', no '.join(sorted(unscored)).replace('_', ' ')} (import-log's signals_missing): "
                     "not scored")
    return ValidationLog(bag, odom, joints, steering, kind, names[topic_key], drive, source, engaged, dynamics, origin,
                         notes, unscored)


def _stamp(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def _joint_angle(msg: Any, joint: str) -> float:
    """The steering joint's position, found by its name (a log without wheel speeds has no wheel joint)."""
    return float(list(msg.position)[list(msg.name).index(joint)])


def _series(rows: list[tuple[Any, ...]], names: tuple[str, ...]) -> Series:
    rows = sorted(rows, key=lambda r: r[0])
    t = np.asarray([r[0] for r in rows], dtype=np.int64)
    keep = np.concatenate([[True], np.diff(t) > 0])  # one sample per stamp (a republished message)
    values = np.asarray([r[1:] for r in rows], dtype=float).reshape(len(rows), len(names))
    return Series(t[keep], {name: values[keep, i] for i, name in enumerate(names)})


def _steering_source(bag: Path, parameters: dict[str, dict[str, Any]], rows: dict[str, list[tuple[Any, ...]]],
                     names: dict[str, str]) -> tuple[str, str]:
    """(kind, topic key) of the steering command the bag's tractor obeyed: the simulated
    tractor's ``command_interface``, an imported log's ``steering_command_kind``, else the
    topic the bag has."""
    interface = parameters.get("dynamics_node", {}).get("command_interface")
    imported = parameters.get("log_import", {}).get("steering_command_kind")
    if interface in ("twist", "isobus"):
        raise BagError(f"{bag}: its tractor obeyed the {interface} interface (dynamics_node.command_interface); "
                       f"validate plays {names['cmd_ackermann']} angle targets or {names['cmd_steer']} rates")
    if interface == "ackermann" or imported in ("angle", "curvature"):
        key = "cmd_ackermann"
    elif interface == "float64" or imported == "rate":
        key = "cmd_steer"
    else:
        key = "cmd_ackermann" if len(rows["cmd_ackermann"]) >= MIN_MESSAGES else "cmd_steer"
    if len(rows[key]) < MIN_MESSAGES:
        raise BagError(f"{bag}: no steering commands: topic {names[key]} has {len(rows[key])} messages; validate "
                       "plays the log's own commands through the simulated tractor")
    return (ANGLE if key == "cmd_ackermann" else RATE), key


def _speed_commanded(imported: dict[str, Any]) -> bool:
    """Whether the drive command (an Ackermann command's speed, ``/tractor/cmd/drive``) was
    commanded: a simulated tractor's always; an imported log's unless its identity names the
    speed command among the signals it lacks (import-log then writes the measured speed there)."""
    if not imported:
        return True
    missing = imported.get("signals_missing", imported.get("missing", []))
    present = imported.get("signals_present", imported.get("signals", None))
    if isinstance(missing, (list, tuple)) and any("speed_command" in str(m) for m in missing):
        return False
    return not (isinstance(present, (list, tuple)) and not any("speed_command" in str(s) for s in present))


def _not_logged(imported: dict[str, Any]) -> frozenset[str]:
    """What an imported log's odometry only pretends to hold: a yaw rate it lacks (written as 0),
    a position it lacks, and a heading it lacks with its position (import-log takes the heading
    from the antenna's track when only the heading is missing)."""
    missing = {str(m) for m in imported.get("signals_missing", []) or []}
    out = {name for name in ("yaw_rate", "position") if name in missing}
    if {"heading", "position"} <= missing:
        out.add("heading")
    return frozenset(out)


def _tractor(parameters: dict[str, dict[str, Any]], imported: dict[str, Any], notes: list[str]) -> dict[str, Any]:
    """The bag's tractor: its dynamics node's parameters, else config/tractor.yaml's with an
    imported log's wheelbase."""
    from tractor_sil.config.parameters import load_parameters

    values = dict(load_parameters(None)["dynamics_node"])
    if "dynamics_node" in parameters:
        return values | {k: v for k, v in parameters["dynamics_node"].items() if k in values}
    wheelbase = imported.get("wheelbase", (imported.get("tractor") or {}).get("wheelbase"))
    if wheelbase is not None:
        values["wheelbase"] = float(wheelbase)
        notes.append(f"the simulated tractor is config/tractor.yaml's with the log's wheelbase {float(wheelbase):g} m "
                     "(masses, inertia and steering limits are not in a log)")
    else:
        notes.append("the bag carries no tractor parameters: the simulated tractor is config/tractor.yaml's")
    return values


def _engaged_intervals(events: list[tuple[Any, ...]], end_ns: int) -> list[tuple[int, int]]:
    """[start, end) of every engaged stretch, from the state at the start and at every change
    (not engaged before the first message: nothing says it was)."""
    intervals: list[tuple[int, int]] = []
    since: int | None = None
    for t, engaged in sorted(events, key=lambda e: e[0]):
        if engaged and since is None:
            since = int(t)
        elif not engaged and since is not None:
            intervals.append((since, int(t)))
            since = None
    if since is not None and since < end_ns:
        intervals.append((since, end_ns))
    return intervals
