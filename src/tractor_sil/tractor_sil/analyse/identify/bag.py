"""A rosbag2 bag read into aligned :class:`Signals`.

Only what a real tractor's bag holds is used: the commands (``/tractor/cmd/drive`` [m/s],
``/tractor/cmd/steer`` [rad/s], at the controller's clock from the command log, else at the
times they were recorded: :func:`command_times`), ``/tractor/joint_states``
(the measured steering angle and the rear-wheel speed) and ``/tractor/odom`` (yaw and yaw
rate); never the ground truth.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tractor_common.errors import BagError
from tractor_sil.analyse.identify.signals import Servo, Signals

CLOCKS_APART = 3600.0  # [s] commands and joint stamps further apart than this are on different clocks


def signals_from_bag(bag: Path) -> Signals:
    """The aligned signals of ``bag``; :class:`BagError` naming the topic if one is missing."""
    from tractor_common.messages import (
        MessageError,
        command_record_from_msg,
        joint_names,
        joint_state_from_msg,
        odometry_from_msg,
        parameters_from_msg,
        status_from_msg,
    )
    from tractor_common.topics import TOPIC_BY_KEY
    from tractor_sil.analyse.metrics import PROGRAMME_STATUS, programme_end
    from tractor_sil.config.parameters import load_parameters
    from tractor_sil.record.bag import read_bag
    from tractor_sil.record.identity import bag_identity, resolve_bag

    bag = resolve_bag(bag)
    names = {key: TOPIC_BY_KEY[key].name
             for key in ("cmd_drive", "cmd_steer", "joint_states", "odom", "parameters", "command_log", "clock", "status")}
    opened = read_bag(bag, names.values())
    logged = names["command_log"] in opened.topic_types  # the commands on the controller's own clock
    for key in ("joint_states", "cmd_steer", "cmd_drive", "odom"):
        if names[key] not in opened.topic_types and not (logged and key.startswith("cmd_")):
            what = {"joint_states": "the measured steering angle and wheel speed",
                    "cmd_steer": "the steering commands", "cmd_drive": "the drive commands",
                    "odom": "the yaw rate and heading"}[key]
            raise BagError(f"{bag}: topic {names[key]} is missing; identify needs it ({what})")
    drive: list[tuple[int, float]] = []
    steer: list[tuple[int, float]] = []
    joints: list[tuple[int, float, float]] = []
    joint_messages: list[Any] = []
    odom: list[tuple[int, float, float]] = []
    records: list[tuple[int, float, float]] = []  # the command log's (controller clock, drive, steer)
    clock: list[tuple[int, int]] = []  # (the recorder's receive time, /clock's time)
    programme: list[tuple[float, float, float]] = []  # an excitation programme's statuses (metrics.programme_end)
    documents: dict[str, dict[str, Any]] = {}
    malformed = 0
    for message in opened.messages:
        topic, msg = message.topic, message.message
        try:
            if topic == names["cmd_drive"]:
                drive.append((message.log_time_ns, float(msg.data)))
            elif topic == names["cmd_steer"]:
                steer.append((message.log_time_ns, float(msg.data)))
            elif topic == names["command_log"]:
                record = command_record_from_msg(msg)
                records.append((record.receive_ns, record.command.drive, record.command.steer))
            elif topic == names["clock"]:
                clock.append((message.log_time_ns, int(msg.clock.sec) * 1_000_000_000 + int(msg.clock.nanosec)))
            elif topic == names["status"]:
                values = status_from_msg(msg, topic).values
                if "programme_ended" in values:  # an excitation programme's status
                    programme.append(tuple(float(values.get(key, math.nan)) for key in PROGRAMME_STATUS))
            elif topic == names["joint_states"]:
                joint_messages.append(msg)  # decoded below, by the controller's joint names
            elif topic == names["odom"]:
                o = odometry_from_msg(msg)
                odom.append((o.stamp_ns, o.yaw, o.yaw_rate))
            elif topic == names["parameters"]:
                document = parameters_from_msg(msg)
                documents.setdefault(document["node"], document)
        except (MessageError, AttributeError, TypeError, ValueError):
            malformed += 1
    names_of_joints = joint_names(documents.get("controller_node", {}).get("parameters", {}))
    for msg in joint_messages:
        try:
            j = joint_state_from_msg(msg, *names_of_joints)
            joints.append((j.stamp_ns, j.steer_angle, j.wheel_speed))
        except (MessageError, AttributeError, TypeError, ValueError):
            malformed += 1
    notes = list(opened.notes)
    end = programme_end(programme)
    at = f"{end['programme_time_s']:.1f} s" if end and end["programme_time_s"] is not None else "some time"
    if end and end["ended"] == "area bound":
        notes.append(f"the excitation programme stopped at its area bound after {at}: its later steps are not in "
                     "this bag (widen `area` in the programme file)")
    elif end and end["ended"] == "playing":
        notes.append(f"the excitation programme was still playing when the bag ends ({at} into it): its later "
                     "steps are not in this bag")
    drive, steer = command_times(drive, steer, records, clock, notes, opened.log_offset_ns)
    for key, rows in (("joint_states", joints), ("cmd_steer", steer), ("cmd_drive", drive), ("odom", odom)):
        if len(rows) < 10:
            raise BagError(f"{bag}: topic {names[key]} has {len(rows)} messages; identify needs at least 10")
    check_one_clock(bag, steer, joints, names["joint_states"])
    if malformed:
        notes.append(f"{malformed} messages could not be read and were left out")
    identity = bag_identity(documents, opened.custom_data, bag)
    defaults = load_parameters(None)
    dynamics = {**defaults["dynamics_node"], **identity.parameters.get("dynamics_node", {})}
    if "dynamics_node" not in identity.parameters:
        notes.append("the bag carries no dynamics_node parameters: wheel radius, wheelbase and the simulator's servos "
                     "are the default parameter file's")
    controller = {**defaults["controller_node"], **identity.parameters.get("controller_node", {})}
    mode = identity.parameters.get("controller_node", {}).get("controller")
    if mode is not None and mode != "excitation":
        notes.append(f"this bag is not an excitation run (its controller is '{mode}'): tracking moves the steering "
                     "and the speed too little and too smoothly to tell dead time, lag and play apart; record one with "
                     "`tractor-sil run --program steering` (docs/identification.md)")
    dynamic = str(dynamics.get("model", "dynamic")) == "dynamic"
    t0 = min(drive[0][0], steer[0][0])

    def seconds(values: Sequence[int]) -> np.ndarray:
        return (np.asarray(values, dtype=np.int64) - t0) / 1e9

    j = np.asarray(joints, dtype=float)
    o = np.asarray(odom, dtype=float)
    order_j, order_o = np.argsort(j[:, 0], kind="stable"), np.argsort(o[:, 0], kind="stable")
    d, s = np.asarray(drive, dtype=float), np.asarray(steer, dtype=float)
    return Signals(
        cmd_t=seconds([int(t) for t, _ in steer]), drive_cmd=_align_commands(d, s), steer_cmd=s[:, 1],
        joint_t=seconds([joints[i][0] for i in order_j]), steer_angle=j[order_j, 1],
        speed=j[order_j, 2] * float(dynamics["wheel_radius"]),
        odom_t=seconds([odom[i][0] for i in order_o]), yaw=np.unwrap(o[order_o, 1]), yaw_rate=o[order_o, 2],
        wheelbase=float(controller.get("wheelbase", dynamics["wheelbase"])),
        max_steer_rate=float(dynamics["max_steer_rate"]),
        steer_servo=Servo(float(dynamics["servo_k_sigma"]), float(dynamics["servo_ki_sigma"])) if dynamic else None,
        drive_servo=Servo(float(dynamics["servo_k_v"]), float(dynamics["servo_ki_v"])) if dynamic else None,
        notes=notes,
    )


def command_times(drive: list[tuple[int, float]], steer: list[tuple[int, float]], records: list[tuple[int, float, float]],
                  clock: list[tuple[int, int]], notes: list[str],
                  log_offset_ns: int = 0) -> tuple[list[tuple[int, float]], list[tuple[int, float]]]:
    """The commands, each at its time on the clock of the joints' and the odometry's stamps.

    ``std_msgs/Float64`` commands carry no stamp, so a bag gives only the times a recorder got
    them. The runner records them at the simulated instant they were sent; ``ros2 bag record``
    at its wall clock, while a graph on ``/clock`` stamps its joints and odometry in simulated
    time. The command log (each command with the controller's clock when it computed it) gives
    them on the stamps' clock either way, so it is used where the bag has it; otherwise the
    recorder's times are mapped onto ``/clock`` through the bag's clock messages (when the
    recorder got each), or taken as they are (a tractor's own clock) less ``log_offset_ns``, what
    the bag says its log times are ahead of its stamps (the runner's bags: a fixed epoch)."""
    if len(records) >= 10:
        records = sorted(records, key=lambda r: r[0])
        return [(t, d) for t, d, _ in records], [(t, s) for t, _, s in records]
    if len(clock) >= 2:
        received, simulated = (np.asarray(c, dtype=float) for c in zip(*sorted(clock)))
        if float(np.ptp(simulated)) > 0.0:

            def on_clock(rows: list[tuple[int, float]]) -> list[tuple[int, float]]:
                times = np.interp([t for t, _ in rows], received, simulated)
                return [(int(t), value) for t, (_, value) in zip(times, rows)]

            notes.append("the commands' times are the recorder's, mapped onto /clock (the bag has no command log): "
                         "their jitter is in the dead time's and the lag's intervals")
            return on_clock(drive), on_clock(steer)
    if log_offset_ns:
        return [(t - log_offset_ns, d) for t, d in drive], [(t - log_offset_ns, s) for t, s in steer]
    return drive, steer


def check_one_clock(bag: Path, steer: list[tuple[int, float]], joints: list[tuple[int, float, float]], topic: str) -> None:
    """:class:`BagError` if the commands' times and the joints' stamps cannot be on one clock
    (no overlap within an hour: e.g. a wall-clock recording of a graph on simulated time)."""
    commands = (min(t for t, _ in steer), max(t for t, _ in steer))
    stamps = (min(j[0] for j in joints), max(j[0] for j in joints))
    apart = CLOCKS_APART * 1e9
    if commands[0] > stamps[1] + apart or stamps[0] > commands[1] + apart:
        raise BagError(f"{bag}: the commands' times ({commands[0] / 1e9:.3f}-{commands[1] / 1e9:.3f} s) and the stamps "
                       f"of {topic} ({stamps[0] / 1e9:.3f}-{stamps[1] / 1e9:.3f} s) are on different clocks: record "
                       "/tractor/controller/command_log (or /clock) with them")


def _align_commands(drive: np.ndarray, steer: np.ndarray) -> np.ndarray:
    """The drive command in force at each steering command's time (they are published in pairs)."""
    index = np.searchsorted(drive[:, 0], steer[:, 0], side="right") - 1
    return np.where(index >= 0, drive[np.clip(index, 0, None), 1], 0.0)
