"""rosbag2 bags (MCAP storage, CDR, Jazzy types) written and read with ``rosbags``.

The layout is what ``ros2 bag record -s mcap`` writes on Jazzy: a directory with
``metadata.yaml`` (version 9) and ``<name>.mcap``; ``ros2 bag info``, ``ros2 bag play`` and
Foxglove read it.
"""

from __future__ import annotations

import functools
import struct
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

from tractor_common.errors import BagError
from tractor_common.topics import TOPICS, TopicSpec, qos_of
from tractor_sil.record.cdr import serializer

BAG_VERSION = 9

# The runner's bags are logged at the simulated clock plus this (2000-01-01T00:00:00Z), so that
# `ros2 bag info` and Foxglove show a date rather than 1970, and the same run still gives the
# same bag, byte for byte; the header stamps and /clock keep the simulated clock from 0, as on a
# graph with use_sim_time that a recorder logs at its own clock. The offset is in the bag's
# custom_data under LOG_TIME_OFFSET_KEY: a reader that needs the log times on the stamps' clock
# subtracts it (none there: log times are taken to be on the stamps' clock).
RUNNER_LOG_EPOCH_NS = 946_684_800 * 1_000_000_000
LOG_TIME_OFFSET_KEY = "tractor_sil.log_time_offset_ns"


# Message definitions the Jazzy typestore of rosbags lacks, as their packages define them
# (ackermann_msgs 2.0.2): registered so that the runner can record the driver topics.
EXTRA_MESSAGE_DEFINITIONS = {
    "ackermann_msgs/msg/AckermannDrive": (
        "float32 steering_angle\nfloat32 steering_angle_velocity\nfloat32 speed\nfloat32 acceleration\nfloat32 jerk\n"
    ),
    "ackermann_msgs/msg/AckermannDriveStamped": "std_msgs/Header header\nAckermannDrive drive\n",
}


@functools.lru_cache(maxsize=1)
def _extra_types() -> dict[str, Any]:
    from rosbags.typesys import get_types_from_msg

    types: dict[str, Any] = {}
    for name, text in EXTRA_MESSAGE_DEFINITIONS.items():
        types.update(get_types_from_msg(text, name))
    return types


def typestore() -> Any:
    """The ROS 2 Jazzy typestore of rosbags (message classes and CDR serialisers), with
    :data:`EXTRA_MESSAGE_DEFINITIONS` registered."""
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    missing = {name: definition for name, definition in _extra_types().items() if name not in store.fielddefs}
    if missing:
        store.register(missing)
    return store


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

    def __init__(self, path: Path, types: Any, topics: Iterable[TopicSpec] = TOPICS, log_offset_ns: int = 0) -> None:
        """``log_offset_ns``: each message is logged at its ``stamp_ns`` plus this (said in the
        bag's custom_data, :data:`LOG_TIME_OFFSET_KEY`, when not 0)."""
        from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer, WriterError

        path = Path(path)
        try:
            self._writer = Writer(path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        except WriterError as exc:
            raise BagError(f"{path}: cannot create bag: {exc}") from exc
        # zstd inside the MCAP file, chunk by chunk (the storage's own compression, which ros2 bag,
        # Foxglove and the mcap library read as they are): a field run's bag shrinks about 5x, and
        # a killed recording still keeps every complete chunk.
        self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self.path = path
        self._types = types
        self._topics = tuple(topics)
        self._connections: dict[str, Any] = {}
        self.counts: dict[str, int] = {}
        self._serialize = serializer(types)
        self._append: Any = None  # the fast Writer.write, once the bag is open
        self.log_offset_ns = int(log_offset_ns)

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
        self._append = _record_appender(self._writer)
        if self.log_offset_ns:
            self.set_custom_data(LOG_TIME_OFFSET_KEY, str(self.log_offset_ns))
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None  # type: ignore[assignment]
            self._append = None  # nor the writer's storage through it (the bus that holds the recorder is cyclic)

    def set_custom_data(self, key: str, value: str) -> None:
        """Store a string in the bag's metadata (``custom_data``), e.g. the run's parameters."""
        self._writer.set_custom_data(key, value)

    def write(self, topic: TopicSpec, stamp_ns: int, message: Any) -> None:
        """Serialise ``message`` (a rosbags typestore instance) and append it, logged at
        ``stamp_ns`` plus the recorder's log offset."""
        data = self._serialize(message, topic.msgtype)
        if self._append is not None:
            self._append(self._connections[topic.name], stamp_ns + self.log_offset_ns, data)
        else:
            self._writer.write(self._connections[topic.name], stamp_ns + self.log_offset_ns, data)
        self.counts[topic.name] += 1


_MESSAGE_RECORD = struct.Struct("<BQHIQQ")  # opcode 0x05, record length, channel, sequence 0, log and publish time
_CHUNK_LIMIT = 2**20  # rosbags' McapWriter closes a chunk beyond this many bytes


def _record_appender(writer: Any) -> Any:
    """``append(connection, log_time_ns, data)``: what rosbags' ``Writer.write`` does for an MCAP
    bag compressed chunk by chunk, the same bytes and the same bookkeeping, in one ``struct``
    pack instead of a BytesIO and five writes a message (a field run records 300 000 messages
    every 600 s simulated); None (``Writer.write`` then) for a rosbags whose writer is not laid
    out as this expects. ``test_bag_writer.py`` holds the bags of both byte for byte equal."""
    from rosbags.rosbag2 import CompressionMode

    storage = getattr(writer, "storage", None)
    needed = ("chunk", "channel_stats", "message_start_time", "message_end_time", "close_chunk")
    if (type(storage).__name__ != "McapWriter" or not all(hasattr(storage, name) for name in needed)
            or writer.compression_mode == CompressionMode.MESSAGE
            or not all(hasattr(writer, name) for name in ("counts", "min_timestamp", "max_timestamp"))):
        return None
    pack, counts, channel_stats = _MESSAGE_RECORD.pack, writer.counts, storage.channel_stats

    def append(connection: Any, log_time_ns: int, data: bytes) -> None:
        chunk = storage.chunk
        if log_time_ns < storage.message_start_time:
            storage.message_start_time = log_time_ns
        if log_time_ns > storage.message_end_time:
            storage.message_end_time = log_time_ns
        channel = connection.id
        channel_stats[channel] += 1
        if log_time_ns < chunk.message_start_time:
            chunk.message_start_time = log_time_ns
        if log_time_ns > chunk.message_end_time:
            chunk.message_end_time = log_time_ns
        bio = chunk.bio
        chunk.msgs[channel].append((log_time_ns, bio.tell()))
        bio.write(pack(0x05, 22 + len(data), channel, 0, log_time_ns, log_time_ns))
        bio.write(data)
        if bio.tell() > _CHUNK_LIMIT:
            storage.close_chunk()
        counts[channel] += 1
        if log_time_ns < writer.min_timestamp:
            writer.min_timestamp = log_time_ns
        if log_time_ns > writer.max_timestamp:
            writer.max_timestamp = log_time_ns

    return append


class BagMessage(NamedTuple):
    """One message as a bag holds it (a named tuple: a field run's bag yields millions)."""

    topic: str
    msgtype: str
    log_time_ns: int
    message: Any  # the deserialised message, or its CDR payload (bytes) from read_bag(..., raw=True)


@dataclass
class OpenBag:
    """A bag opened for reading: its topics and types, metadata custom data, and messages.

    ``notes`` says what was repaired or could not be read (a reindexed bag, a truncated file).
    """

    path: Path
    topic_types: dict[str, str]
    custom_data: dict[str, str]
    messages: Iterator[BagMessage]
    notes: list[str]
    counts: dict[str, int] = field(default_factory=dict)  # messages per topic, all of them (also those not read)

    @property
    def log_offset_ns(self) -> int:
        """What the log times are ahead of the stamps' clock [ns]: the bag's
        :data:`LOG_TIME_OFFSET_KEY` (the runner's bags), else 0."""
        return log_time_offset_ns(self.custom_data, self.path)


def log_time_offset_ns(custom_data: Mapping[str, str], where: Path | str = "bag") -> int:
    """The log-time offset a bag's custom_data records (:data:`LOG_TIME_OFFSET_KEY`), else 0."""
    try:
        return int(custom_data.get(LOG_TIME_OFFSET_KEY, 0))
    except ValueError as exc:
        raise BagError(f"{where}: metadata custom_data '{LOG_TIME_OFFSET_KEY}': expected an integer [ns], got "
                       f"{custom_data[LOG_TIME_OFFSET_KEY]!r}") from exc


@dataclass
class McapScan:
    """What a sequential scan of an MCAP file found (the complete records only)."""

    topic_types: dict[str, str]
    counts: dict[str, int]
    hashes: dict[str, str]
    start_ns: int
    end_ns: int
    complete: bool  # the scan reached the footer
    problem: str


def _mcap_records(path: Path) -> Iterator[tuple[str, Any]]:
    """Schemas, channels and messages of an MCAP file in file order; a truncated or corrupt
    tail ends the iteration with ("error", reason) instead of raising."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Footer, Message, Schema
    from mcap.stream_reader import StreamReader

    with open(path, "rb") as stream:
        try:
            for record in StreamReader(stream, record_size_limit=1 << 30).records:
                if isinstance(record, Schema):
                    yield "schema", record
                elif isinstance(record, Channel):
                    yield "channel", record
                elif isinstance(record, Message):
                    yield "message", record
                elif isinstance(record, Footer):
                    yield "footer", record
        except (McapError, EOFError, struct.error, ValueError, OSError) as exc:
            yield "error", f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__


def scan_mcap(path: Path) -> McapScan:
    schemas: dict[int, str] = {}
    hashes: dict[str, str] = {}
    channels: dict[int, tuple[str, str]] = {}
    counts: dict[str, int] = {}
    start, end, complete, problem = 2**63 - 1, 0, False, ""
    for kind, record in _mcap_records(path):
        if kind == "schema":
            schemas[record.id] = record.name
        elif kind == "channel":
            topic = record.topic
            channels[record.id] = (topic, schemas.get(record.schema_id, ""))
            counts.setdefault(topic, 0)
            hashes[topic] = record.metadata.get("type_description_hash", "") if record.metadata else ""
        elif kind == "message" and record.channel_id in channels:
            counts[channels[record.channel_id][0]] += 1
            start, end = min(start, record.log_time), max(end, record.log_time)
        elif kind == "footer":
            complete = True
        elif kind == "error":
            problem = record
    return McapScan({t: m for t, m in channels.values()}, counts, hashes, start if counts else 0, end, complete, problem)


def reindex_bag(path: Path) -> McapScan:
    """Write ``metadata.yaml`` for a bag directory that has only its ``.mcap`` (what
    ``ros2 bag reindex`` does), from the complete records of the file."""
    import yaml

    files = sorted(Path(path).glob("*.mcap"))
    if not files:
        raise BagError(f"{path}: not a rosbag2 bag: no metadata.yaml and no .mcap file")
    scan = scan_mcap(files[0])
    total = sum(scan.counts.values())
    duration = scan.end_ns - scan.start_ns if total else 0
    topics = [
        {
            "topic_metadata": {
                "name": topic,
                "type": msgtype,
                "serialization_format": "cdr",
                "offered_qos_profiles": [],
                "type_description_hash": scan.hashes.get(topic, ""),
            },
            "message_count": scan.counts[topic],
        }
        for topic, msgtype in scan.topic_types.items()
    ]
    info = {
        "rosbag2_bagfile_information": {
            "version": BAG_VERSION,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": scan.start_ns},
            "message_count": total,
            "topics_with_message_count": topics,
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [files[0].name],
            "files": [
                {
                    "path": files[0].name,
                    "starting_time": {"nanoseconds_since_epoch": scan.start_ns},
                    "duration": {"nanoseconds": duration},
                    "message_count": total,
                }
            ],
            "custom_data": {"tractor_sil.reindexed": "true"},
            "ros_distro": "jazzy",
        }
    }
    (Path(path) / "metadata.yaml").write_text(yaml.safe_dump(info, sort_keys=False), encoding="utf-8")
    return scan


def _stream_messages(path: Path, store: Any, wanted: set[str] | None, raw: bool = False) -> Iterator[BagMessage]:
    """Messages of the complete records of an MCAP file, in file order (no index needed)."""
    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, str]] = {}
    for kind, record in _mcap_records(path):
        if kind == "schema":
            schemas[record.id] = record.name
        elif kind == "channel":
            channels[record.id] = (record.topic, schemas.get(record.schema_id, ""))
        elif kind == "message" and record.channel_id in channels:
            topic, msgtype = channels[record.channel_id]
            if wanted is None or topic in wanted:
                if raw:
                    yield BagMessage(topic, msgtype, record.log_time, bytes(record.data))
                    continue
                try:
                    message = store.deserialize_cdr(record.data, msgtype)
                except Exception as exc:  # noqa: BLE001 - a damaged payload ends the readable part
                    raise BagError(f"{path}: message on {topic} cannot be decoded: {exc}") from exc
                yield BagMessage(topic, msgtype, record.log_time, message)


def read_bag(path: Path, topics: Iterable[str] | None = None, raw: bool = False) -> OpenBag:
    """Open a rosbag2 bag for reading (messages are deserialised lazily; with ``raw`` not at
    all: each message is its CDR payload, for a reader that decodes it itself, ``cdr_decode``).

    A bag without ``metadata.yaml`` is reindexed first, and a ``.mcap`` without its summary
    (a recorder killed mid-run) is read record by record up to its last complete chunk; both
    are said in ``notes``.

    Raises:
        BagError: The directory is missing or holds no bag; also, while iterating, if a damaged
            message cannot be decoded.
    """
    from rosbags.rosbag2 import Reader
    from rosbags.rosbag2.errors import ReaderError

    path = Path(path)
    if not path.exists():
        raise BagError(f"{path}: no such bag directory")
    if path.is_file():
        raise BagError(f"{path}: expected a rosbag2 bag directory (with metadata.yaml), got a file")
    notes: list[str] = []
    scan: McapScan | None = None
    store = typestore()
    wanted = set(topics) if topics is not None else None
    if not (path / "metadata.yaml").exists():
        scan = reindex_bag(path)
        notes.append(f"{path}: metadata.yaml was missing; reindexed {sum(scan.counts.values())} messages")
        if scan.complete:  # read it record by record: the index rosbags wants is not rebuilt
            files = sorted(path.glob("*.mcap"))
            return OpenBag(path, scan.topic_types, _custom_data(path), _stream_messages(files[0], store, wanted, raw), notes,
                           dict(scan.counts))
    try:
        reader = Reader(path)
        reader.open()
    except (ReaderError, OSError, ValueError, KeyError) as exc:
        files = sorted(path.glob("*.mcap"))
        if not files:
            raise BagError(f"{path}: cannot open bag: {exc}") from exc
        if scan is None:  # a reindexed bag was scanned already
            scan = scan_mcap(files[0])
        if not scan.counts or not sum(scan.counts.values()):
            raise BagError(f"{path}: cannot open bag and no complete message in {files[0].name}: {exc}") from exc
        if not scan.complete:
            notes.append(
                f"{files[0]}: file ends early ({scan.problem or 'no footer'}); read the "
                f"{sum(scan.counts.values())} messages of its complete chunks"
            )
        return OpenBag(path, scan.topic_types, _custom_data(path), _stream_messages(files[0], store, wanted, raw), notes,
                       dict(scan.counts))
    topic_types = {c.topic: c.msgtype for c in reader.connections}
    connections = [c for c in reader.connections if wanted is None or c.topic in wanted]

    def messages() -> Iterator[BagMessage]:
        try:
            for connection, timestamp, data in reader.messages(connections=connections):
                yield BagMessage(
                    connection.topic,
                    connection.msgtype,
                    timestamp,
                    bytes(data) if raw else store.deserialize_cdr(data, connection.msgtype),
                )
        except (ReaderError, OSError, ValueError, KeyError, IndexError, AssertionError) as exc:
            raise BagError(f"{path}: bag is damaged: {exc}") from exc
        finally:
            reader.close()

    counts: dict[str, int] = {}
    for c in reader.connections:
        counts[c.topic] = counts.get(c.topic, 0) + int(c.msgcount)
    indexed = _indexed_payloads(path, {c.topic for c in connections}) if raw else None
    if indexed is not None:
        reader.close()
    return OpenBag(path, topic_types, _custom_data(path), messages() if indexed is None else indexed, notes, counts)


def _indexed_payloads(path: Path, topics: set[str]) -> Iterator[BagMessage] | None:
    """The CDR payloads of ``topics`` read chunk by chunk through the MCAP summary's chunk
    index (``mcap_read``: rosbags' order, several times faster), or None where rosbags' reader
    must read them (a bag split over files, an unchunked file, a compression not read there)."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader
    from zstandard import ZstdError

    from tractor_sil.record.mcap_read import READS, indexed_messages

    files = sorted(path.glob("*.mcap"))
    if len(files) != 1:
        return None
    try:
        with open(files[0], "rb") as stream:
            summary = make_reader(stream).get_summary()
    except (McapError, OSError, ValueError, struct.error):
        return None
    if summary is None or not summary.chunk_indexes or any(c.compression not in READS for c in summary.chunk_indexes):
        return None
    schemas = {k: schema.name for k, schema in summary.schemas.items()}
    channels = {k: (channel.topic, schemas.get(channel.schema_id, "")) for k, channel in summary.channels.items()}
    wanted = {k for k, (topic, _) in channels.items() if topic in topics}
    index = [(c.chunk_start_offset, c.message_start_time, c.message_end_time) for c in summary.chunk_indexes]

    def messages() -> Iterator[BagMessage]:
        try:
            for log_time, channel, data in indexed_messages(files[0], index, wanted):
                topic, msgtype = channels[channel]
                yield BagMessage(topic, msgtype, log_time, data)
        except (OSError, ValueError, struct.error, ZstdError) as exc:
            raise BagError(f"{path}: bag is damaged: {exc}") from exc

    return messages()


def _custom_data(path: Path) -> dict[str, str]:
    """``custom_data`` of metadata.yaml (rosbag2 metadata version >= 6), or empty."""
    import yaml

    try:
        info = yaml.safe_load((path / "metadata.yaml").read_text(encoding="utf-8"))
        custom = info["rosbag2_bagfile_information"].get("custom_data") or {}
    except (OSError, yaml.YAMLError, KeyError, TypeError, AttributeError):
        return {}
    return {str(k): str(v) for k, v in custom.items()} if isinstance(custom, dict) else {}


def parse_remaps(texts: Iterable[str] | None, option: str = "--remap") -> dict[str, str]:
    """``FROM:=TO`` topic renamings, as ROS spells them (``--ros-args -r /fix:=/tractor/odom``);
    a name without its leading slash is taken from the root, as a bag's topics are."""
    remaps: dict[str, str] = {}
    for text in texts or ():
        source, separator, target = text.partition(":=")
        if not separator or not source.strip() or not target.strip():
            raise BagError(f"{option} {text}: expected FROM:=TO, e.g. /gnss/odom:=/tractor/odom")
        source, target = ("/" + name.strip().lstrip("/") for name in (source, target))
        if source in remaps:
            raise BagError(f"{option} {text}: {source} is remapped twice")
        if target in remaps.values():
            raise BagError(f"{option} {text}: two topics are remapped to {target}")
        remaps[source] = target
    return remaps


def remapped(opened: OpenBag, remaps: Mapping[str, str], option: str = "--remap") -> OpenBag:
    """``opened`` with its topics renamed by ``remaps`` (FROM -> TO); every FROM must be in the
    bag. A TO the bag already has under that name (``/odometry/filtered:=/tractor/odom`` in a
    bag that also holds the dynamics' own ``/tractor/odom``) is replaced: the bag's own topic
    of that name is left out, as a remapped subscriber would never have seen it, and a note says so."""
    if not remaps:
        return opened
    for source, target in remaps.items():
        if source not in opened.topic_types:
            raise BagError(f"{opened.path}: {option} {source}:={target}: the bag has no topic {source} "
                           f"(it has {', '.join(sorted(opened.topic_types))})")
        if target in opened.topic_types and target not in remaps and opened.topic_types[target] != opened.topic_types[source]:
            raise BagError(f"{opened.path}: {option} {source}:={target}: {source} is {opened.topic_types[source]} but "
                           f"the bag's {target} is {opened.topic_types[target]}")
    hidden = {target for target in remaps.values() if target in opened.topic_types and target not in remaps}
    topic_types = {remaps.get(topic, topic): msgtype for topic, msgtype in opened.topic_types.items() if topic not in hidden}

    def messages() -> Iterator[BagMessage]:
        for message in opened.messages:
            if message.topic in hidden:
                continue
            target = remaps.get(message.topic)
            yield message if target is None else BagMessage(target, message.msgtype, message.log_time_ns, message.message)

    notes = [*opened.notes, "topics remapped: " + ", ".join(f"{s}:={t}" for s, t in remaps.items())]
    notes += [f"the bag's own {topic} is left out: {next(s for s, t in remaps.items() if t == topic)} is read "
              f"under that name" for topic in sorted(hidden)]
    counts = {remaps.get(topic, topic): n for topic, n in opened.counts.items() if topic not in hidden}
    return OpenBag(opened.path, topic_types, opened.custom_data, messages(), notes, counts)


def identity_remaps(path: Path, remaps: Mapping[str, str]) -> dict[str, str]:
    """The remaps to read a bag as its controller read it: every contract topic the controller
    node subscribed under another name (its ``remapped`` entry in ``/tractor/parameters``, e.g.
    ``/tractor/odom`` remapped to robot_localization's ``/odometry/filtered``) is read under its
    contract name; the user's own ``remaps`` win over them. A bag without ``metadata.yaml`` (a
    recording cut short) is read as it is: give ``--remap`` for it."""
    from tractor_common.messages import MessageError, parameters_from_msg
    from tractor_common.topics import TOPIC_BY_KEY

    found: dict[str, str] = {}
    if not (Path(path) / "metadata.yaml").exists():  # a cut recording: reading it here would reindex it first
        return dict(remaps)
    opened = read_bag(path, [TOPIC_BY_KEY["parameters"].name])
    for message in opened.messages:
        try:
            document = parameters_from_msg(message.message)
        except MessageError:
            continue
        if document["node"] == "controller_node" and isinstance(document.get("remapped"), dict):
            found = {str(v): str(k) for k, v in document["remapped"].items() if v in opened.topic_types}
            break
    taken = set(remaps) | set(remaps.values())
    return {**{s: t for s, t in found.items() if s not in taken and t not in taken}, **remaps}
