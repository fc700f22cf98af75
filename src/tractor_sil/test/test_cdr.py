"""The fast CDR encoders give rosbags' bytes exactly, and fall back when they do not apply."""

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from tractor_common import messages as m
from tractor_common.samples import (
    CommandRecord,
    DriveCommand,
    JointSample,
    OdometrySample,
    ReferenceSample,
    StatusReport,
)
from tractor_sil.record.cdr import ENCODERS, serializer

STORE = get_typestore(Stores.ROS2_JAZZY)
TYPES = STORE.types
RNG = np.random.default_rng(5)


def samples(count=50):
    for _ in range(count):
        stamp = int(RNG.integers(0, 10**12))
        a, b, c, d, e = RNG.normal(size=5) * 100
        yield (
            m.odometry_to_msg(OdometrySample(stamp, a, b, c, d, e), TYPES),
            m.joint_state_to_msg(JointSample(stamp, a / 100, b, c), TYPES),
            m.reference_to_msg(ReferenceSample(stamp, a, b, c), TYPES),
            m.reference_twist_to_msg(ReferenceSample(stamp, a, b, c, d, e / 100), TYPES),
            m.float64_to_msg(a, TYPES),
            m.clock_to_msg(stamp, TYPES),
            m.tf_to_msg(OdometrySample(stamp, a, b, c, d, e), TYPES),
            m.status_to_msg(StatusReport(stamp, ("ok", "warn", "error")[stamp % 3], "tracking the reference" * (stamp % 2),
                                         {"distance_kp": a, "mode": "tracking", "n": stamp % 7, "e": ""}), TYPES),
            m.command_record_to_msg(CommandRecord(DriveCommand(a, b), "odometry", stamp, stamp, stamp, -1, stamp), TYPES),
        )


def test_every_encoder_matches_rosbags_byte_for_byte():
    serialize = serializer(STORE)
    seen = set()
    for group in samples():
        for msg in group:
            msgtype = msg.__msgtype__
            fast = ENCODERS[msgtype](msg)
            assert fast is not None
            assert fast == bytes(STORE.serialize_cdr(msg, msgtype)), msgtype
            assert serialize(msg, msgtype) == fast
            seen.add(msgtype)
    assert seen == set(ENCODERS)


def test_other_frames_fall_back_to_rosbags():
    serialize = serializer(STORE)
    msg = m.odometry_to_msg(OdometrySample(1, 1.0, 2.0, 0.3, 0.0, 0.0), TYPES)
    msg.child_frame_id = "other_link"
    assert ENCODERS["nav_msgs/msg/Odometry"](msg) is None
    assert serialize(msg, "nav_msgs/msg/Odometry") == bytes(STORE.serialize_cdr(msg, "nav_msgs/msg/Odometry"))


@pytest.mark.parametrize("msgtype", ["nav_msgs/msg/Path"])
def test_variable_messages_use_rosbags(msgtype):
    assert msgtype not in ENCODERS
