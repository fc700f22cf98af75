"""rosbag2 bags (MCAP storage, CDR, Jazzy types) written and read with ``rosbags``.

The layout is what ``ros2 bag record -s mcap`` writes on Jazzy: a directory with
``metadata.yaml`` (version 9) and ``<name>.mcap``; ``ros2 bag info``, ``ros2 bag play`` and
Foxglove read it.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tractor_common.errors import BagError
from tractor_common.topics import TOPICS, TopicSpec, qos_of

BAG_VERSION = 9


def typestore() -> Any:
    """The ROS 2 Jazzy typestore of rosbags (message classes and CDR serialisers)."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def rosbags_qos(topic: TopicSpec) -> Any:
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    spec = qos_of(topic)
    zero = QosTime(0, 0)
    return Qos(
        history=QosHistory.KEEP_LAST,
        depth=spec.depth,
        reliability=QosReliability.RELIABLE if spec.reliable else QosReliability.BEST_EFFORT,
        durability=QosDurability.TRANSIENT_LOCAL if spec.transient_local else QosDurability.VOLATILE,
        deadline=zero,
        lifespan=zero,
        liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=zero,
        avoid_ros_namespace_conventions=False,
    )


class BagRecorder:
    """Writes contract topics to a new bag directory; use as a context manager.

    The bag is closed (``metadata.yaml`` written, MCAP summary and footer written) when the
    ``with`` block ends for any reason, a ``KeyboardInterrupt`` included.
    """

    def __init__(self, path: Path, types: Any, topics: Iterable[TopicSpec] = TOPICS) -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer, WriterError

        path = Path(path)
        try:
            self._writer = Writer(path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        except WriterError as exc:
            raise BagError(f"{path}: cannot create bag: {exc}") from exc
        self.path = path
        self._types = types
        self._topics = tuple(topics)
        self._connections: dict[str, Any] = {}
        self.counts: dict[str, int] = {}
        self._serialize = types.serialize_cdr

    def __enter__(self) -> BagRecorder:
        self._writer.open()
        for topic in self._topics:
            self._connections[topic.name] = self._writer.add_connection(
                topic.name,
                topic.msgtype,
                typestore=self._types,
                offered_qos_profiles=[rosbags_qos(topic)],
            )
            self.counts[topic.name] = 0
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None  # type: ignore[assignment]

    def set_custom_data(self, key: str, value: str) -> None:
        """Store a string in the bag's metadata (``custom_data``), e.g. the run's parameters."""
        self._writer.set_custom_data(key, value)

    def write(self, topic: TopicSpec, stamp_ns: int, message: Any) -> None:
        """Serialise ``message`` (a rosbags typestore instance) and append it at ``stamp_ns``."""
        data = self._serialize(message, topic.msgtype)
        self._writer.write(self._connections[topic.name], stamp_ns, data)
        self.counts[topic.name] += 1


@dataclass(frozen=True)
class BagMessage:
    topic: str
    msgtype: str
    log_time_ns: int
    message: Any


@dataclass
class OpenBag:
    """A bag opened for reading: its topics and types, metadata custom data, and messages."""

    path: Path
    topic_types: dict[str, str]
    custom_data: dict[str, str]
    messages: Iterator[BagMessage]


def read_bag(path: Path, topics: Iterable[str] | None = None) -> OpenBag:
    """Open a rosbag2 bag for reading (messages are deserialised lazily, in log-time order).

    Raises:
        BagError: The directory is missing, has no ``metadata.yaml``, or cannot be read; also,
            while iterating, if a damaged file ends the messages early.
    """
    from rosbags.rosbag2 import Reader
    from rosbags.rosbag2.errors import ReaderError

    path = Path(path)
    if not path.exists():
        raise BagError(f"{path}: no such bag directory")
    if path.is_file():
        raise BagError(f"{path}: expected a rosbag2 bag directory (with metadata.yaml), got a file")
    if not (path / "metadata.yaml").exists():
        raise BagError(f"{path}: not a rosbag2 bag: metadata.yaml is missing")
    store = typestore()
    try:
        reader = Reader(path)
        reader.open()
    except (ReaderError, OSError, ValueError, KeyError) as exc:
        raise BagError(f"{path}: cannot open bag: {exc}") from exc
    topic_types = {c.topic: c.msgtype for c in reader.connections}
    wanted = set(topics) if topics is not None else None
    connections = [c for c in reader.connections if wanted is None or c.topic in wanted]

    def messages() -> Iterator[BagMessage]:
        try:
            for connection, timestamp, raw in reader.messages(connections=connections):
                yield BagMessage(
                    connection.topic,
                    connection.msgtype,
                    timestamp,
                    store.deserialize_cdr(raw, connection.msgtype),
                )
        except (ReaderError, OSError, ValueError, KeyError, IndexError, AssertionError) as exc:
            raise BagError(f"{path}: bag is damaged: {exc}") from exc
        finally:
            reader.close()

    return OpenBag(path, topic_types, _custom_data(path), messages())


def _custom_data(path: Path) -> dict[str, str]:
    """``custom_data`` of metadata.yaml (rosbag2 metadata version >= 6), or empty."""
    import yaml

    try:
        info = yaml.safe_load((path / "metadata.yaml").read_text(encoding="utf-8"))
        custom = info["rosbag2_bagfile_information"].get("custom_data") or {}
    except (OSError, yaml.YAMLError, KeyError, TypeError, AttributeError):
        return {}
    return {str(k): str(v) for k, v in custom.items()} if isinstance(custom, dict) else {}
