"""An indexed MCAP file's messages of some channels, as (log time, channel id, CDR payload).

rosbags' reader builds a record object per message and merges every chunk through a heap
(about 5 us a message): on a whole field's bag that was a fifth of ``report``'s time. This
reads each chunk once (its summary's chunk index says where), walks its message records with
``struct`` and keeps the wanted channels' payloads, in rosbags' order: by log time, the file's
order among equal times (each chunk sorted by log time, stably; chunks merged by log time,
the earlier chunk first among equal times, which is the chunks' file order when they do not
overlap in time, as a recorder writes them).
"""

from __future__ import annotations

import heapq
import struct
from collections.abc import Iterable, Iterator
from pathlib import Path

_OP_CHUNK, _OP_MESSAGE = 0x06, 0x05
_RECORD = struct.Struct("<BQ")  # opcode, length
_MESSAGE = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
_CHUNK_HEAD = struct.Struct("<QQQI")  # start, end, uncompressed size, crc


def _chunk_messages(stream, offset: int, channels: set[int]) -> list[tuple[int, int, bytes]]:
    """The wanted messages of the chunk record at ``offset``, sorted by log time (stably)."""
    import zstandard

    stream.seek(offset)
    opcode, length = _RECORD.unpack(stream.read(_RECORD.size))
    if opcode != _OP_CHUNK:
        raise ValueError(f"no chunk record at offset {offset}")
    body = stream.read(length)
    _, _, size, _ = _CHUNK_HEAD.unpack_from(body, 0)
    pos = _CHUNK_HEAD.size
    (name_length,) = struct.unpack_from("<I", body, pos)
    compression = body[pos + 4:pos + 4 + name_length].decode()
    pos += 4 + name_length + 8  # the compressed size follows the name
    records = body[pos:]
    if compression == "zstd":
        records = zstandard.ZstdDecompressor().decompress(records, max_output_size=size)
    elif compression:
        raise ValueError(f"unsupported chunk compression {compression!r}")
    out: list[tuple[int, int, bytes]] = []
    pos, end, unpack_record, unpack_message = 0, len(records), _RECORD.unpack_from, _MESSAGE.unpack_from
    ordered, last = True, -1
    while pos < end:
        opcode, length = unpack_record(records, pos)
        pos += 9
        if opcode == _OP_MESSAGE:
            channel, _, log_time, _ = unpack_message(records, pos)
            if channel in channels:
                out.append((log_time, channel, records[pos + 22:pos + length]))
                ordered = ordered and log_time >= last
                last = log_time
        pos += length
    if not ordered:
        out.sort(key=lambda m: m[0])
    return out


READS = ("zstd", "")  # the chunk compressions read here (rosbags' reader reads the others)


def indexed_messages(path: Path, chunk_index: Iterable[tuple[int, int, int]], channels: set[int]) -> Iterator[tuple[int, int, bytes]]:
    """(log time, channel id, payload) of ``channels``' messages, from the chunks at the
    ``chunk_index`` rows (chunk offset, first and last log time)."""
    chunks = sorted(chunk_index)
    with open(path, "rb") as stream:
        apart = all(later[1] >= earlier[2] for earlier, later in zip(chunks, chunks[1:]))
        if apart:  # a recorder's chunks, one after the other: merging is concatenating
            for offset, _, _ in chunks:
                yield from _chunk_messages(stream, offset, channels)
            return
        # overlapping chunks: merged by log time, the earlier chunk first (rosbags' order);
        # every chunk is read up front here (they are few: a recording rewritten out of order)
        lists = [[(m[0], k, m[1], m[2]) for m in _chunk_messages(stream, offset, channels)]
                 for k, (offset, _, _) in enumerate(chunks)]
    for log_time, _, channel, data in heapq.merge(*lists):
        yield log_time, channel, data
