"""Minimal MCAP (v0) record layer: encoders for the writer, strict decoders and a chunk salvage
for verification and recovery.

Only what rosbag2's ``ros2`` profile uses: Header, Schema, Channel, Message, Chunk, MessageIndex,
ChunkIndex, Metadata, MetadataIndex, Statistics, SummaryOffset, DataEnd, Footer (spec:
https://mcap.dev/spec).  All integers little endian; strings are ``uint32 length + utf-8``.
"""
from __future__ import annotations

import re
import struct
import zlib
from dataclasses import dataclass, field
from typing import Dict, Iterator, List, Optional, Tuple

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


#: chunk compressions by the name a user gives (the recorder's ``compression`` parameter, ``eps-sim run
#: --compression``) -> the MCAP chunk's compression field ("" = none, rosbag2's default)
CHUNK_COMPRESSIONS = {"none": "", "zstd": "zstd", "lz4": "lz4"}


def compress(compression: str, data: bytes) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        import zstandard
        return zstandard.ZstdCompressor(level=1).compress(data)
    if compression == "lz4":
        import lz4.frame
        return lz4.frame.compress(data)
    raise ValueError(f"unsupported MCAP chunk compression {compression!r} (use {sorted(CHUNK_COMPRESSIONS.values())})")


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
# Decoding: strict parsers (a record is accepted only if every field checks out and its body is
# used up exactly) and the chunk salvage that looks past a damaged chunk header
# ---------------------------------------------------------------------------------------------

KNOWN_COMPRESSIONS = ("", "zstd", "lz4")
#: topic, schema and encoding names: printable ASCII without blanks (a flipped byte usually is not)
_NAME = re.compile(r"[\x21-\x7e]+")
_ENCODING = re.compile(r"[A-Za-z0-9_.\-]*")
FOOTER_SIZE = 9 + 20                              # Footer record (opcode, length, 20-byte body)
DATA_END_SIZE = 9 + 4


class _Buf:
    """Reads the fields of one record body ``b[p:end]``; every read past ``end`` is a ValueError."""

    __slots__ = ("b", "p", "end")

    def __init__(self, b, p: int = 0, end: Optional[int] = None):
        self.b = b
        self.p = p
        self.end = len(b) if end is None else end

    def _take(self, n: int) -> int:
        p = self.p
        if p + n > self.end:
            raise ValueError("a field runs past the end of its record")
        self.p = p + n
        return p

    def u8(self) -> int:
        return self.b[self._take(1)]

    def u16(self) -> int:
        return _U16.unpack_from(self.b, self._take(2))[0]

    def u32(self) -> int:
        return _U32.unpack_from(self.b, self._take(4))[0]

    def u64(self) -> int:
        return _U64.unpack_from(self.b, self._take(8))[0]

    def raw(self, n: int) -> bytes:
        p = self._take(n)
        return bytes(self.b[p:p + n])

    def string(self) -> str:
        return self.raw(self.u32()).decode("utf-8")

    def name(self, what: str, pattern: "re.Pattern[str]" = _NAME) -> str:
        text = self.string()
        if not pattern.fullmatch(text):
            raise ValueError(f"{what} {text[:40]!r} is not a valid name")
        return text

    def str_map(self, lenient: bool = False) -> Dict[str, str]:
        """``lenient``: values that are not UTF-8 are read with replacement characters."""
        size = self.u32()
        end = self.p + size
        if end > self.end:
            raise ValueError("a map runs past the end of its record")
        out = {}
        while self.p < end:
            k = self.string()
            out[k] = self.raw(self.u32()).decode("utf-8", "replace") if lenient else self.string()
        if self.p != end:
            raise ValueError("a map entry runs past the map")
        return out

    def channel_map(self) -> Dict[int, int]:
        """A ``uint32 length`` + (uint16 channel id, uint64 value) map."""
        size = self.u32()
        if size % 10:
            raise ValueError("a channel map is not made of 10-byte entries")
        out = {}
        for _ in range(size // 10):
            cid = self.u16()
            out[cid] = self.u64()
        return out

    def done(self) -> None:
        if self.p != self.end:
            raise ValueError(f"{self.end - self.p} bytes left over at the end of the record")


@dataclass
class SchemaRec:
    id: int
    name: str
    encoding: str
    data: bytes

    def encode(self) -> bytes:
        return schema_record(self.id, self.name, self.encoding, self.data)


@dataclass
class ChannelRec:
    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: Dict[str, str]

    def encode(self) -> bytes:
        return channel_record(self.id, self.schema_id, self.topic, self.message_encoding, self.metadata)


@dataclass
class MessageRec:
    channel_id: int
    sequence: int
    log_time: int
    publish_time: int
    data: bytes


@dataclass
class ChunkIndexRec:
    start: int
    end: int
    offset: int
    length: int
    message_index_offsets: Dict[int, int]
    message_index_length: int
    compression: str
    compressed_size: int
    uncompressed_size: int


@dataclass
class StatisticsRec:
    message_count: int
    schema_count: int
    channel_count: int
    chunk_count: int
    start: int
    end: int
    channel_counts: Dict[int, int]


@dataclass
class FooterRec:
    summary_start: int
    summary_offset_start: int
    summary_crc: int


def parse_header(b, s: int = 0, e: Optional[int] = None) -> Tuple[str, str]:
    r = _Buf(b, s, e)
    profile, library = r.string(), r.string()
    r.done()
    return profile, library


def _schema(r: _Buf) -> SchemaRec:
    rec = SchemaRec(r.u16(), r.name("schema name"), r.name("schema encoding", _ENCODING), r.raw(r.u32()))
    if rec.id == 0:
        raise ValueError("schema id 0 is reserved")
    if rec.encoding.startswith("ros2"):
        rec.data.decode("utf-8")
    return rec


def _channel(r: _Buf, lenient: bool = False) -> ChannelRec:
    rec = ChannelRec(r.u16(), r.u16(), r.name("topic"), r.name("message encoding", _ENCODING), r.str_map(lenient))
    if not rec.message_encoding:
        raise ValueError("empty message encoding")
    return rec


def _metadata(r: _Buf) -> Tuple[str, Dict[str, str]]:
    return r.name("metadata name"), r.str_map()


def _exactly(read, b, s: int, e: Optional[int]):
    r = _Buf(b, s, e)
    rec = read(r)
    r.done()
    return rec


def parse_schema(b, s: int = 0, e: Optional[int] = None) -> SchemaRec:
    return _exactly(_schema, b, s, e)


def parse_channel(b, s: int = 0, e: Optional[int] = None) -> ChannelRec:
    return _exactly(_channel, b, s, e)


def parse_metadata(b, s: int = 0, e: Optional[int] = None) -> Tuple[str, Dict[str, str]]:
    return _exactly(_metadata, b, s, e)


def parse_past_damage(opcode: int, b, s: int, limit: int):
    """(record, end) of a schema, channel or metadata body at ``s`` whose record length is damaged
    (its length-prefixed fields say where it ends) -- or, for a channel, whose metadata map holds
    bytes that are not UTF-8 (QoS text, type hash: not needed to decode its messages).  The caller
    checks that a record can start at ``end``."""
    r = _Buf(b, s, limit)
    if opcode == OP_SCHEMA:
        return _schema(r), r.p
    if opcode == OP_CHANNEL:
        return _channel(r, lenient=True), r.p
    if opcode == OP_METADATA:
        return _metadata(r), r.p
    raise ValueError(f"record 0x{opcode:02x} cannot be read past damage")


def parse_message(body) -> MessageRec:
    if len(body) < 22:
        raise ValueError("message record shorter than its header")
    cid, seq, t_log, t_pub = struct.unpack_from("<HIQQ", body, 0)
    return MessageRec(cid, seq, t_log, t_pub, bytes(body[22:]))


def parse_message_index(b, s: int = 0, e: Optional[int] = None) -> Tuple[int, List[Tuple[int, int]]]:
    r = _Buf(b, s, e)
    cid, size = r.u16(), r.u32()
    if size % 16:
        raise ValueError("message index entries are not 16-byte pairs")
    p = r._take(size)
    r.done()
    flat = struct.unpack_from(f"<{size // 8}Q", b, p)
    return cid, list(zip(flat[0::2], flat[1::2]))


def parse_chunk_index(b, s: int = 0, e: Optional[int] = None) -> ChunkIndexRec:
    r = _Buf(b, s, e)
    start, end, offset, length = r.u64(), r.u64(), r.u64(), r.u64()
    rec = ChunkIndexRec(start, end, offset, length, r.channel_map(), r.u64(), r.name("compression", _ENCODING),
                        r.u64(), r.u64())
    r.done()
    return rec


def parse_statistics(b, s: int = 0, e: Optional[int] = None) -> StatisticsRec:
    r = _Buf(b, s, e)
    head = _STATS_HEAD.unpack_from(b, r._take(_STATS_HEAD.size))
    counts = r.channel_map()
    r.done()
    return StatisticsRec(head[0], head[1], head[2], head[5], head[6], head[7], counts)


def parse_summary_offset(b, s: int = 0, e: Optional[int] = None) -> Tuple[int, int, int]:
    r = _Buf(b, s, e)
    rec = r.u8(), r.u64(), r.u64()
    r.done()
    return rec


def parse_footer(b, s: int = 0, e: Optional[int] = None) -> FooterRec:
    r = _Buf(b, s, e)
    rec = FooterRec(r.u64(), r.u64(), r.u32())
    r.done()
    return rec


def iter_records(data, pos: int = 0, end: Optional[int] = None) -> Iterator[Tuple[int, int, int, int]]:
    """(offset, opcode, body start, body end) of each record in ``data[pos:end]``; raises
    ValueError at a record that runs past ``end``."""
    n = len(data) if end is None else end
    while pos < n:
        if pos + 9 > n:
            raise ValueError(f"record header at {pos} is cut off")
        opcode, length = _REC.unpack_from(data, pos)
        if pos + 9 + length > n:
            raise ValueError(f"record (opcode 0x{opcode:02x}) at {pos} is cut off")
        yield pos, opcode, pos + 9, pos + 9 + length
        pos += 9 + length


def crc32_of(buf, start: int, end: int, block: int = 1 << 22) -> int:
    """CRC-32 of ``buf[start:end]`` without copying it all at once."""
    crc = 0
    view = memoryview(buf)
    for p in range(start, end, block):
        crc = zlib.crc32(view[p:min(end, p + block)], crc)
    return crc


# ---------------------------------------------------------------------------------------------
# Chunks
# ---------------------------------------------------------------------------------------------

@dataclass
class ChunkContent:
    """What a chunk's uncompressed records hold."""

    messages: Dict[int, List[Tuple[int, int]]]    # channel id -> [(log time, offset in the records)]
    schemas: List[SchemaRec]
    channels: List[ChannelRec]
    count: int
    start: Optional[int]
    end: Optional[int]


def chunk_content(records: bytes) -> ChunkContent:
    """Decode a chunk's records (ValueError if any record is malformed)."""
    msgs: Dict[int, List[Tuple[int, int]]] = {}
    schemas: List[SchemaRec] = []
    channels: List[ChannelRec] = []
    start = end = None
    count = 0
    for off, op, s, e in iter_records(records):
        if op == OP_MESSAGE:
            if e - s < 22:
                raise ValueError(f"message record at {off} of the chunk is shorter than its header")
            cid, _seq, t = struct.unpack_from("<HIQ", records, s)
            msgs.setdefault(cid, []).append((t, off))
            start = t if start is None or t < start else start
            end = t if end is None or t > end else end
            count += 1
        elif op == OP_SCHEMA:
            schemas.append(parse_schema(records, s, e))
        elif op == OP_CHANNEL:
            channels.append(parse_channel(records, s, e))
        else:
            raise ValueError(f"record 0x{op:02x} at {off} does not belong in a chunk")
    for v in msgs.values():
        v.sort()
    return ChunkContent(msgs, schemas, channels, count, start, end)


def chunk_body(start: int, end: int, records: bytes, compression: str, data: bytes) -> bytes:
    """A Chunk record whose compressed ``data`` decompress to ``records`` (CRC filled in)."""
    return record(OP_CHUNK, b"".join((_CHUNK_HEAD.pack(start, end, len(records), zlib.crc32(records)),
                                      _s(compression), _U64.pack(len(data)), data)))


@dataclass
class SalvagedChunk:
    """A chunk whose records check out, with the header fields that did not (``repaired``)."""

    offset: int
    end: int                   # file offset right after the record
    compression: str
    data: bytes                # compressed records, as in the file
    records: bytes             # uncompressed
    content: ChunkContent
    header_start: int          # message_start_time / message_end_time as the header says
    header_end: int
    verified: bool             # True: CRC-checked; False: the writer stored no CRC
    repaired: Tuple[str, ...] = ()

    @property
    def start(self) -> int:
        return self.content.start if self.content.start is not None else self.header_start

    @property
    def end_time(self) -> int:
        return self.content.end if self.content.end is not None else self.header_end


def _decompress_any(compression: str, data: bytes) -> Optional[bytes]:
    """``data`` decompressed without trusting a size field; ``None`` unless it is exactly one
    complete compressed frame (a too long data length must not swallow the next records)."""
    if compression == "":
        return data
    try:
        if compression == "zstd":
            import zstandard
            d = zstandard.ZstdDecompressor().decompressobj()
        else:
            import lz4.frame
            d = lz4.frame.LZ4FrameDecompressor()
        raw = d.decompress(data)
        return raw if d.eof and not d.unused_data else None
    except ImportError:
        raise
    except Exception:          # noqa: BLE001 - any codec error means: not this layout
        return None


def _one_byte_apart(a: int, b: int) -> bool:
    x = a ^ b
    return x != 0 and sum(1 for k in range(4) if (x >> (8 * k)) & 0xFF) == 1


def salvage_chunk(buf, pos: int, limit: int) -> Optional[SalvagedChunk]:
    """Read ``buf[pos:]`` as a Chunk record whatever its opcode and length fields say.

    MCAP chunks carry a CRC of their uncompressed records; the header fields around the records
    (record length, compression name and its length, data length, uncompressed size, message
    times, the CRC itself) do not.  Each plausible layout -- as the fields read, as the record
    length implies, as the data length implies, for each known compression -- is decompressed and
    the first whose records match the CRC wins; a CRC that differs from the records' in exactly
    one byte (probability ~2e-7 for damaged records) is taken as a damaged CRC field.  Returns
    ``None`` if no layout checks out (damaged records, or not a chunk at all).
    """
    base = pos + 9
    if base + 40 > limit:
        return None
    declared = _U64.unpack_from(buf, pos + 1)[0]
    h_start, h_end, usize, ucrc = _CHUNK_HEAD.unpack_from(buf, base)
    comp_len = _U32.unpack_from(buf, base + 28)[0]
    as_read = None
    if comp_len <= 16 and base + 40 + comp_len <= limit:
        try:
            name = bytes(buf[base + 32:base + 32 + comp_len]).decode("ascii")
        except UnicodeDecodeError:
            name = None
        if name in KNOWN_COMPRESSIONS:
            as_read = (name, base + 40 + comp_len, _U64.unpack_from(buf, base + 32 + comp_len)[0])
    layouts = [as_read] if as_read else []
    for c in KNOWN_COMPRESSIONS:
        off = base + 40 + len(c)
        layouts.append((c, off, declared - 40 - len(c)))
        if off <= limit:
            layouts.append((c, off, _U64.unpack_from(buf, off - 8)[0]))
    tried = set()
    found = None
    consistent = as_read is not None and 40 + comp_len + as_read[2] == declared
    for layout in layouts:
        comp, off, n = layout
        if layout in tried or n < 0 or off + n > limit or (not ucrc and not (layout == as_read and consistent)):
            continue
        tried.add(layout)
        data = bytes(buf[off:off + n])
        raw = _decompress_any(comp, data)
        if raw is None:
            continue
        crc = zlib.crc32(raw)
        if crc == ucrc or not ucrc:
            found = (layout, data, raw)
            break
        if layout == as_read and consistent and usize == len(raw) and _one_byte_apart(crc, ucrc):
            found = (layout, data, raw)          # checked below: the records must decode
    if found is None:
        return None
    (comp, off, n), data, raw = found
    try:
        content = chunk_content(raw)
    except ValueError:
        return None
    if not ucrc and not content.count:
        return None                              # nothing to check and nothing to keep
    repaired = []
    if buf[pos] != OP_CHUNK:
        repaired.append("opcode")
    if declared != 40 + len(comp) + n:
        repaired.append("record length")
    if as_read is None or as_read[0] != comp:
        repaired.append("compression name")
    if _U64.unpack_from(buf, off - 8)[0] != n:
        repaired.append("data length")
    if usize != len(raw):
        repaired.append("uncompressed size")
    if ucrc and zlib.crc32(raw) != ucrc:
        repaired.append("CRC")
    if content.count and (h_start, h_end) != (content.start, content.end):
        repaired.append("message times")
    return SalvagedChunk(pos, off + n, comp, data, raw, content, h_start, h_end, bool(ucrc), tuple(repaired))
