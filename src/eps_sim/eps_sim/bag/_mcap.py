"""Minimal MCAP (v0) record layer: encoders for the writer, a truncation-tolerant scanner for recovery.

Only what rosbag2's ``ros2`` profile uses: Header, Schema, Channel, Message, Chunk, MessageIndex,
ChunkIndex, Metadata, MetadataIndex, Statistics, SummaryOffset, DataEnd, Footer (spec:
https://mcap.dev/spec).  All integers little endian; strings are ``uint32 length + utf-8``.
"""
from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass, field
from typing import BinaryIO, Dict, Iterator, List, Optional, Tuple

MAGIC = b"\x89MCAP0\r\n"

OP_HEADER = 0x01
OP_FOOTER = 0x02
OP_SCHEMA = 0x03
OP_CHANNEL = 0x04
OP_MESSAGE = 0x05
OP_CHUNK = 0x06
OP_MESSAGE_INDEX = 0x07
OP_CHUNK_INDEX = 0x08
OP_ATTACHMENT = 0x09
OP_ATTACHMENT_INDEX = 0x0A
OP_STATISTICS = 0x0B
OP_METADATA = 0x0C
OP_METADATA_INDEX = 0x0D
OP_SUMMARY_OFFSET = 0x0E
OP_DATA_END = 0x0F

#: opcode + record length + channel id + sequence + log time + publish time
MESSAGE_HEADER = struct.Struct("<BQHIQQ")
_REC = struct.Struct("<BQ")
_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_CHUNK_HEAD = struct.Struct("<QQQI")          # start, end, uncompressed size, uncompressed crc
_STATS_HEAD = struct.Struct("<QHIIIIQQ")


def _s(text: str) -> bytes:
    b = text.encode("utf-8")
    return _U32.pack(len(b)) + b


def _b32(data: bytes) -> bytes:
    return _U32.pack(len(data)) + data


def _map(items: Dict[str, str]) -> bytes:
    body = b"".join(_s(k) + _s(v) for k, v in sorted(items.items()))
    return _U32.pack(len(body)) + body


def record(opcode: int, body: bytes) -> bytes:
    return _REC.pack(opcode, len(body)) + body


def header_record(profile: str, library: str) -> bytes:
    return record(OP_HEADER, _s(profile) + _s(library))


def schema_record(schema_id: int, name: str, encoding: str, data: bytes) -> bytes:
    return record(OP_SCHEMA, _U16.pack(schema_id) + _s(name) + _s(encoding) + _b32(data))


def channel_record(channel_id: int, schema_id: int, topic: str, message_encoding: str,
                   metadata: Dict[str, str]) -> bytes:
    return record(OP_CHANNEL, _U16.pack(channel_id) + _U16.pack(schema_id) + _s(topic)
                  + _s(message_encoding) + _map(metadata))


def metadata_record(name: str, metadata: Dict[str, str]) -> bytes:
    return record(OP_METADATA, _s(name) + _map(metadata))


def metadata_index_record(offset: int, length: int, name: str) -> bytes:
    return record(OP_METADATA_INDEX, _U64.pack(offset) + _U64.pack(length) + _s(name))


def chunk_record(start: int, end: int, records: bytes, compression: str, crc: bool) -> Tuple[bytes, int]:
    """The Chunk record for ``records`` (uncompressed record bytes); returns (record, compressed size)."""
    ucrc = zlib.crc32(records) if crc else 0
    data = compress(compression, records)
    body = b"".join((_CHUNK_HEAD.pack(start, end, len(records), ucrc), _s(compression),
                     _U64.pack(len(data)), data))
    return record(OP_CHUNK, body), len(data)


def message_index_record(channel_id: int, flat_time_offset: List[int]) -> bytes:
    """``flat_time_offset`` = [t0, off0, t1, off1, ...] (sorted by time)."""
    n = len(flat_time_offset)
    return record(OP_MESSAGE_INDEX, _U16.pack(channel_id) + _U32.pack(8 * n)
                  + struct.pack(f"<{n}Q", *flat_time_offset))


def chunk_index_record(start: int, end: int, chunk_offset: int, chunk_length: int,
                       index_offsets: List[Tuple[int, int]], index_length: int, compression: str,
                       compressed_size: int, uncompressed_size: int) -> bytes:
    offs = b"".join(_U16.pack(c) + _U64.pack(o) for c, o in index_offsets)
    body = b"".join((_U64.pack(start), _U64.pack(end), _U64.pack(chunk_offset), _U64.pack(chunk_length),
                     _b32(offs), _U64.pack(index_length), _s(compression), _U64.pack(compressed_size),
                     _U64.pack(uncompressed_size)))
    return record(OP_CHUNK_INDEX, body)


def statistics_record(message_count: int, schema_count: int, channel_count: int, attachment_count: int,
                      metadata_count: int, chunk_count: int, start: int, end: int,
                      channel_counts: Dict[int, int]) -> bytes:
    counts = b"".join(_U16.pack(c) + _U64.pack(n) for c, n in sorted(channel_counts.items()))
    return record(OP_STATISTICS, _STATS_HEAD.pack(message_count, schema_count, channel_count,
                                                  attachment_count, metadata_count, chunk_count,
                                                  start, end) + _b32(counts))


def data_end_record(crc: int = 0) -> bytes:
    return record(OP_DATA_END, _U32.pack(crc))


def compress(compression: str, data: bytes) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        import zstandard
        return zstandard.ZstdCompressor(level=1).compress(data)
    if compression == "lz4":
        import lz4.frame
        return lz4.frame.compress(data)
    raise ValueError(f"unsupported MCAP chunk compression {compression!r} (use '', 'zstd' or 'lz4')")


def decompress(compression: str, data: bytes, size: int) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        import zstandard
        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        import lz4.frame
        return lz4.frame.decompress(data)
    raise ValueError(f"unsupported MCAP chunk compression {compression!r}")


# ---------------------------------------------------------------------------------------------
# Summary section (shared by the writer and recovery)
# ---------------------------------------------------------------------------------------------

@dataclass
class SummaryState:
    """Everything the summary section lists; the writer and the recovery scanner both fill it."""

    schemas: Dict[int, bytes] = field(default_factory=dict)          # id -> encoded Schema record
    channels: Dict[int, bytes] = field(default_factory=dict)         # id -> encoded Channel record
    chunk_indexes: List[bytes] = field(default_factory=list)         # encoded ChunkIndex records
    metadata_indexes: List[bytes] = field(default_factory=list)      # encoded MetadataIndex records
    channel_counts: Dict[int, int] = field(default_factory=dict)
    message_count: int = 0
    start: Optional[int] = None
    end: Optional[int] = None

    def add_message_times(self, start: int, end: int) -> None:
        if self.start is None or start < self.start:
            self.start = start
        if self.end is None or end > self.end:
            self.end = end


def summary_and_footer(state: SummaryState, summary_start: int) -> bytes:
    """DataEnd is *not* included: the bytes from ``summary_start`` (= file offset right after
    DataEnd) to the end of the file -- summary, summary offsets, footer, closing magic."""
    groups: List[Tuple[int, bytes]] = [
        (OP_SCHEMA, b"".join(state.schemas[k] for k in sorted(state.schemas))),
        (OP_CHANNEL, b"".join(state.channels[k] for k in sorted(state.channels))),
        (OP_CHUNK_INDEX, b"".join(state.chunk_indexes)),
        (OP_METADATA_INDEX, b"".join(state.metadata_indexes)),
        (OP_STATISTICS, statistics_record(state.message_count, len(state.schemas), len(state.channels), 0,
                                          len(state.metadata_indexes), len(state.chunk_indexes),
                                          state.start or 0, state.end or 0, state.channel_counts)),
    ]
    out = bytearray()
    offsets = bytearray()
    pos = summary_start
    for opcode, blob in groups:
        if blob:
            offsets += record(OP_SUMMARY_OFFSET, bytes([opcode]) + _U64.pack(pos) + _U64.pack(len(blob)))
            out += blob
            pos += len(blob)
    summary_offset_start = pos
    out += offsets
    footer_head = _REC.pack(OP_FOOTER, 20) + _U64.pack(summary_start) + _U64.pack(summary_offset_start)
    crc = zlib.crc32(footer_head, zlib.crc32(bytes(out)))
    out += footer_head + _U32.pack(crc) + MAGIC
    return bytes(out)


# ---------------------------------------------------------------------------------------------
# Decoding (recovery, tests)
# ---------------------------------------------------------------------------------------------

class _Buf:
    __slots__ = ("b", "p")

    def __init__(self, b: bytes, p: int = 0):
        self.b = b
        self.p = p

    def u8(self) -> int:
        v = self.b[self.p]
        self.p += 1
        return v

    def u16(self) -> int:
        v = _U16.unpack_from(self.b, self.p)[0]
        self.p += 2
        return v

    def u32(self) -> int:
        v = _U32.unpack_from(self.b, self.p)[0]
        self.p += 4
        return v

    def u64(self) -> int:
        v = _U64.unpack_from(self.b, self.p)[0]
        self.p += 8
        return v

    def raw(self, n: int) -> bytes:
        if self.p + n > len(self.b):
            raise ValueError("field runs past the end of its record")
        v = self.b[self.p:self.p + n]
        self.p += n
        return bytes(v)

    def string(self) -> str:
        return self.raw(self.u32()).decode("utf-8")

    def str_map(self) -> Dict[str, str]:
        end = self.p + self.u32()
        out = {}
        while self.p < end:
            k = self.string()
            out[k] = self.string()
        return out


@dataclass
class SchemaRec:
    id: int
    name: str
    encoding: str
    data: bytes


@dataclass
class ChannelRec:
    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: Dict[str, str]


@dataclass
class MessageRec:
    channel_id: int
    sequence: int
    log_time: int
    publish_time: int
    data: bytes


@dataclass
class ChunkRec:
    start: int
    end: int
    uncompressed_size: int
    uncompressed_crc: int
    compression: str
    data: bytes

    def records(self) -> bytes:
        """The chunk's uncompressed record bytes, CRC-checked (raises ValueError when corrupt)."""
        raw = decompress(self.compression, self.data, self.uncompressed_size)
        if len(raw) != self.uncompressed_size:
            raise ValueError(f"chunk decompresses to {len(raw)} bytes, header says {self.uncompressed_size}")
        if self.uncompressed_crc and zlib.crc32(raw) != self.uncompressed_crc:
            raise ValueError("chunk CRC mismatch")
        return raw


def parse_schema(body: bytes) -> SchemaRec:
    b = _Buf(body)
    return SchemaRec(b.u16(), b.string(), b.string(), b.raw(b.u32()))


def parse_channel(body: bytes) -> ChannelRec:
    b = _Buf(body)
    return ChannelRec(b.u16(), b.u16(), b.string(), b.string(), b.str_map())


def parse_message(body: bytes) -> MessageRec:
    cid, seq, t_log, t_pub = struct.unpack_from("<HIQQ", body, 0)
    return MessageRec(cid, seq, t_log, t_pub, bytes(body[22:]))


def parse_chunk(body: bytes) -> ChunkRec:
    b = _Buf(body)
    start, end, usize, ucrc = b.u64(), b.u64(), b.u64(), b.u32()
    comp = b.string()
    data = b.raw(b.u64())
    return ChunkRec(start, end, usize, ucrc, comp, data)


def parse_metadata(body: bytes) -> Tuple[str, Dict[str, str]]:
    b = _Buf(body)
    return b.string(), b.str_map()


def iter_records(data: bytes, pos: int = 0) -> Iterator[Tuple[int, int, bytes]]:
    """(offset, opcode, body) of each complete record in ``data`` from ``pos``; raises ValueError at
    a record that runs past the end."""
    n = len(data)
    while pos < n:
        if pos + 9 > n:
            raise ValueError(f"record header at {pos} is cut off")
        opcode, length = _REC.unpack_from(data, pos)
        if pos + 9 + length > n:
            raise ValueError(f"record (opcode 0x{opcode:02x}) at {pos} is cut off")
        yield pos, opcode, data[pos + 9:pos + 9 + length]
        pos += 9 + length


def read_record_at(f: BinaryIO, pos: int, file_size: int) -> Optional[Tuple[int, bytes]]:
    """(opcode, body) of the record at ``pos``, or ``None`` if it is cut off by the end of the file."""
    if pos + 9 > file_size:
        return None
    f.seek(pos)
    head = f.read(9)
    opcode, length = _REC.unpack(head)
    if pos + 9 + length > file_size:
        return None
    body = f.read(length)
    if len(body) != length:
        return None
    return opcode, body


def has_footer(f: BinaryIO, file_size: int) -> bool:
    """True if the file ends with a well-formed Footer record and the closing magic."""
    if file_size < 8 + 9 + 37:
        return False
    f.seek(file_size - 37)
    tail = f.read(37)
    return tail[-8:] == MAGIC and tail[0] == OP_FOOTER and _U64.unpack_from(tail, 1)[0] == 20
