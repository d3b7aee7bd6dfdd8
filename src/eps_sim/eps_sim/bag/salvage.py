"""scan_mcap: read an MCAP file record by record, check every byte that can be checked, and
resynchronise past damage.

The reader uses it to tell an intact file from a damaged one (:attr:`FileScan.problems`), the
recovery to learn what of a damaged file is intact.  What is checked:

* the magic at both ends; the footer; the summary section against the footer's CRC (a summary
  that checks out is *trusted*: its schema, channel and chunk index records are authoritative);
* the data section record by record: every chunk against the CRC of its records (a damaged
  header field around intact records is repaired, see :func:`._mcap.salvage_chunk`), schema,
  channel, metadata and message index records field by field (strict parsers), the message
  indexes against their chunk's records, and everything before DataEnd against its CRC;
* the summary against the data section (chunk indexes, statistics, schema and channel copies).

At a record that does not check out the scan looks for the next offset where a record does
(a chunk whose CRC matches, or a strictly valid schema/channel/metadata/message index record
followed by a plausible record header) and goes on from there; the bytes in between are one
:class:`Damage`.  Top-level Message records carry no CRC: after damage they are not trusted
again until the next verified chunk.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Tuple

from . import _mcap
from ._mcap import (DATA_END_SIZE, FOOTER_SIZE, MAGIC, ChannelRec, ChunkIndexRec, MessageRec, SalvagedChunk,
                    SchemaRec, StatisticsRec)
from .errors import BagCorruptError

#: where a schema/channel copy came from, most trustworthy first
RANK_TRUSTED_SUMMARY, RANK_IN_CHUNK, RANK_DATA, RANK_SUMMARY, RANK_RESYNC = range(5)

_KINDS = {_mcap.OP_HEADER: "header record", _mcap.OP_FOOTER: "footer", _mcap.OP_SCHEMA: "schema record",
          _mcap.OP_CHANNEL: "channel record", _mcap.OP_MESSAGE: "message record", _mcap.OP_CHUNK: "chunk",
          _mcap.OP_MESSAGE_INDEX: "message index", _mcap.OP_CHUNK_INDEX: "chunk index",
          _mcap.OP_ATTACHMENT: "attachment", _mcap.OP_ATTACHMENT_INDEX: "attachment index",
          _mcap.OP_STATISTICS: "statistics record", _mcap.OP_METADATA: "metadata record",
          _mcap.OP_METADATA_INDEX: "metadata index", _mcap.OP_SUMMARY_OFFSET: "summary offset",
          _mcap.OP_DATA_END: "DataEnd record"}
_SUMMARY_ONLY = {_mcap.OP_FOOTER, _mcap.OP_CHUNK_INDEX, _mcap.OP_ATTACHMENT_INDEX, _mcap.OP_STATISTICS,
                 _mcap.OP_METADATA_INDEX, _mcap.OP_SUMMARY_OFFSET}
#: offsets worth trying after damage: a chunk opcode, or a record opcode with a length < 4 GiB
_CANDIDATE = re.compile(rb"(?=\x06|[\x02-\x04\x07\x08\x0b-\x0f].{4}\x00\x00\x00\x00)", re.S)


@dataclass
class Damage:
    """Bytes ``[offset, end)`` of the data section that hold no intact record."""

    offset: int
    end: int
    what: str                                   # the kind its first byte names ("chunk", ...)
    chunk_times: Optional[Tuple[int, int]] = None   # a damaged chunk's header times (unverified)
    lost: Dict[int, int] = field(default_factory=dict)   # channel -> messages, from its message indexes
    lost_counted: bool = False                  # ``lost`` comes from the damaged chunk's message indexes


@dataclass
class SummaryInfo:
    start: int                                  # summary_start
    trusted: bool                               # the footer's CRC matches the summary
    schemas: Dict[int, SchemaRec] = field(default_factory=dict)
    channels: Dict[int, ChannelRec] = field(default_factory=dict)
    chunk_indexes: List[ChunkIndexRec] = field(default_factory=list)
    statistics: Optional[StatisticsRec] = None


@dataclass
class FileScan:
    size: int
    profile: str = "ros2"
    library: str = ""
    chunks: List[SalvagedChunk] = field(default_factory=list)
    loose: List[MessageRec] = field(default_factory=list)      # top-level Message records
    schemas: Dict[int, Tuple[int, SchemaRec]] = field(default_factory=dict)    # id -> (rank, record)
    channels: Dict[int, Tuple[int, ChannelRec]] = field(default_factory=dict)
    metadata: List[Tuple[str, Dict[str, str]]] = field(default_factory=list)
    damage: List[Damage] = field(default_factory=list)
    problems: List[str] = field(default_factory=list)          # what is wrong, first found first
    summary: Optional[SummaryInfo] = None
    truncated: bool = False                     # no footer at the end
    data_end: Optional[int] = None              # offset of the DataEnd record (None: not reached)
    indexes_regenerated: bool = False           # a kept chunk's message indexes were missing or wrong
    attachments: int = 0                        # Attachment records (recovery does not carry them over)
    lost_chunk_indexes: List[ChunkIndexRec] = field(default_factory=list)   # summary-listed, not intact
    lost_by_index: Dict[int, Dict[int, int]] = field(default_factory=dict)  # chunk offset -> channel -> n

    @property
    def intact(self) -> bool:
        return not self.problems

    @property
    def message_count(self) -> int:
        return sum(c.content.count for c in self.chunks) + len(self.loose)

    def add_schema(self, rank: int, rec: SchemaRec) -> None:
        if rec.id not in self.schemas or rank < self.schemas[rec.id][0]:
            self.schemas[rec.id] = (rank, rec)

    def add_channel(self, rank: int, rec: ChannelRec) -> None:
        if rec.id not in self.channels or rank < self.channels[rec.id][0]:
            self.channels[rec.id] = (rank, rec)


def _s_ns(ns: int) -> str:
    return f"{ns / 1e9:.9f} s"


def scan_mcap(buf, size: int) -> FileScan:
    """Scan ``buf[:size]`` (bytes or an mmap); raises :class:`BagCorruptError` only if it is not
    an MCAP file at all."""
    return _Scanner(buf, size).run()


class _Scanner:
    def __init__(self, buf, size: int):
        self.buf = buf
        self.size = size
        self.fs = FileScan(size)
        self.limit = size
        self.after_damage = False
        self.index_owner: Optional[object] = None   # the chunk (or Damage) the next message indexes belong to
        self.index_seen: Dict[int, List[Tuple[int, int]]] = {}
        self.unchunked = False
        self.data_copies: Dict[Tuple[str, int], Tuple[int, object]] = {}   # (kind, id) -> (offset, record)
        self.unindexed: List[SalvagedChunk] = []      # kept chunks not followed by message indexes

    # -- entry ---------------------------------------------------------------------------------
    def run(self) -> FileScan:
        buf, size, fs = self.buf, self.size, self.fs
        if size == 0:
            raise BagCorruptError("empty file (0 bytes), not an MCAP file")
        head = bytes(buf[:8])
        self._read_summary()
        header = self._header_at(8)
        if head != MAGIC:
            near = len(head) == 8 and sum(a != b for a, b in zip(head, MAGIC)) <= 2
            if not near and header is None and fs.summary is None:
                raise BagCorruptError("not an MCAP file (no MCAP magic at the start)")
            fs.problems.append("the MCAP magic at the start is damaged")
        pos = 8
        if header is not None:
            (fs.profile, fs.library), pos, damaged = header
            if damaged:
                fs.problems.append("the header record is damaged (its opcode or length)")
        else:
            q = self._resync(9)
            self._damaged(8, q, "header record")
            pos = q
        self._scan_data(pos)
        self._check_against_summary()
        self._check_data_crc()
        return fs

    # -- summary -------------------------------------------------------------------------------
    def _read_summary(self) -> None:
        buf, size, fs = self.buf, self.size, self.fs
        fpos = size - 8 - FOOTER_SIZE
        closing = size >= 16 and bytes(buf[size - 8:size]) == MAGIC
        if fpos < 8 or buf[fpos] != _mcap.OP_FOOTER or _mcap._U64.unpack_from(buf, fpos + 1)[0] != 20:
            fs.truncated = not closing
            fs.problems.append("ends without the MCAP footer (truncated: the recording was cut off)" if not closing
                               else "the footer record is damaged")
            return
        if not closing:
            fs.problems.append("the closing MCAP magic is damaged")
        footer = _mcap.parse_footer(buf, fpos + 9, fpos + FOOTER_SIZE)
        start = footer.summary_start or fpos
        offsets = footer.summary_offset_start or fpos
        if not 8 + DATA_END_SIZE <= start <= offsets <= fpos:
            fs.problems.append("the footer's summary offsets are damaged")
            return
        trusted = bool(footer.summary_crc) and _mcap.crc32_of(buf, start, fpos + 25) == footer.summary_crc
        if footer.summary_crc and not trusted:
            fs.problems.append("the summary section fails its CRC (a byte in the summary or the footer is damaged)")
        info = SummaryInfo(start=start, trusted=trusted)
        try:
            for _off, op, s, e in _mcap.iter_records(buf, start, offsets):
                if op == _mcap.OP_SCHEMA:
                    rec = _mcap.parse_schema(buf, s, e)
                    info.schemas[rec.id] = rec
                elif op == _mcap.OP_CHANNEL:
                    rec = _mcap.parse_channel(buf, s, e)
                    info.channels[rec.id] = rec
                elif op == _mcap.OP_CHUNK_INDEX:
                    info.chunk_indexes.append(_mcap.parse_chunk_index(buf, s, e))
                elif op == _mcap.OP_STATISTICS:
                    info.statistics = _mcap.parse_statistics(buf, s, e)
            for _off, op, s, e in _mcap.iter_records(buf, offsets, fpos):
                if op != _mcap.OP_SUMMARY_OFFSET:
                    raise ValueError(f"record 0x{op:02x} among the summary offsets")
                _mcap.parse_summary_offset(buf, s, e)
        except (ValueError, IndexError) as exc:
            if trusted:
                fs.problems.append(f"the summary section is malformed ({exc})")
            return
        data_end = start - DATA_END_SIZE
        at_data_end = buf[data_end] == _mcap.OP_DATA_END and _mcap._U64.unpack_from(buf, data_end + 1)[0] == 4
        if not (trusted or at_data_end):
            return                       # an unverified summary that does not line up: ignore it
        fs.summary = info
        self.limit = data_end
        rank = RANK_TRUSTED_SUMMARY if trusted else RANK_SUMMARY
        for rec in info.schemas.values():
            fs.add_schema(rank, rec)
        for rec in info.channels.values():
            fs.add_channel(rank, rec)

    # -- data section ----------------------------------------------------------------------------
    def _header_at(self, pos: int):
        """((profile, library), end, damaged) of the header record at ``pos`` -- also with a
        damaged opcode or length (then its two strings and the record after them must check out)."""
        buf = self.buf
        if pos + 9 > self.limit:
            return None
        length = _mcap._U64.unpack_from(buf, pos + 1)[0]
        try:
            if buf[pos] == _mcap.OP_HEADER and pos + 9 + length <= self.limit:
                return _mcap.parse_header(buf, pos + 9, pos + 9 + length), pos + 9 + length, False
        except ValueError:
            pass
        r = _mcap._Buf(buf, pos + 9, self.limit)
        try:
            fields = r.string(), r.string()
        except ValueError:
            return None
        return (fields, r.p, True) if self._plausible(r.p) else None

    def _plausible(self, pos: int) -> bool:
        """A record can start at ``pos`` (or the data section ends there)."""
        if pos == self.limit:
            return True
        if pos + 9 > self.limit:
            return False
        op, length = _mcap._REC.unpack_from(self.buf, pos)
        if op in _KINDS and (pos + 9 + length <= self.limit or self.fs.truncated and self.limit == self.size):
            return True                  # (a record the end of a cut-off file tears is still one)
        # a damaged opcode or length: a chunk whose records check out, or a record that parses as one of the data kinds
        if _mcap.salvage_chunk(self.buf, pos, self.limit) is not None:
            return True
        return pos + 9 + length <= self.limit and any(
            _parses(parse, self.buf, pos + 9, pos + 9 + length)
            for parse in (_mcap.parse_schema, _mcap.parse_channel, _mcap.parse_metadata, _mcap.parse_message_index))

    def _record_at(self, pos: int, op: int, resync: bool):
        """(opcode, parsed, end) if a record of opcode ``op`` checks out at ``pos``, else None.
        ``resync``: looking for a place to go on after damage (no Message or attachment records,
        and every record but a CRC-checked chunk must be followed by a plausible one)."""
        buf, limit = self.buf, self.limit
        if op == _mcap.OP_CHUNK:
            chunk = _mcap.salvage_chunk(buf, pos, limit)
            return (op, chunk, chunk.end) if chunk is not None else None
        length = _mcap._U64.unpack_from(buf, pos + 1)[0]
        s, e = pos + 9, pos + 9 + length
        if e > limit:
            return None
        try:
            if op == _mcap.OP_SCHEMA:
                parsed = _mcap.parse_schema(buf, s, e)
            elif op == _mcap.OP_CHANNEL:
                parsed = _mcap.parse_channel(buf, s, e)
            elif op == _mcap.OP_METADATA:
                parsed = _mcap.parse_metadata(buf, s, e)
            elif op == _mcap.OP_MESSAGE_INDEX:
                parsed = _mcap.parse_message_index(buf, s, e)
            elif op == _mcap.OP_DATA_END:
                if length != 4:
                    return None
                parsed = None
            elif op == _mcap.OP_MESSAGE:
                if resync and not self.unchunked:
                    return None
                parsed = _mcap.parse_message(bytes(buf[s:e]))
            elif op in (_mcap.OP_CHUNK_INDEX, _mcap.OP_STATISTICS, _mcap.OP_SUMMARY_OFFSET,
                        _mcap.OP_METADATA_INDEX):
                {_mcap.OP_CHUNK_INDEX: _mcap.parse_chunk_index, _mcap.OP_STATISTICS: _mcap.parse_statistics,
                 _mcap.OP_SUMMARY_OFFSET: _mcap.parse_summary_offset,
                 _mcap.OP_METADATA_INDEX: _parse_metadata_index}[op](buf, s, e)
                parsed = None
            elif op == _mcap.OP_ATTACHMENT and not resync:
                parsed = None
            else:
                return None
        except (ValueError, IndexError):
            return None
        if (resync or op not in _SUMMARY_ONLY and op != _mcap.OP_DATA_END) and not self._plausible(e):
            return None
        return op, parsed, e

    def _scan_data(self, pos: int) -> None:
        fs, buf = self.fs, self.buf
        if fs.summary is not None:
            fs.data_end = self.limit
        while pos < self.limit:
            if pos + 9 > self.limit:
                self._damaged(pos, self.limit, "record")
                break
            op = buf[pos]
            item = self._record_at(pos, op, resync=False)
            if item is None:                 # a damaged opcode: try the record kinds it could be
                for alt in (_mcap.OP_CHUNK, _mcap.OP_CHANNEL, _mcap.OP_SCHEMA, _mcap.OP_METADATA,
                            _mcap.OP_MESSAGE_INDEX):
                    if alt != op:
                        item = self._record_at(pos, alt, resync=True)
                        if item is not None:
                            if alt != _mcap.OP_CHUNK:
                                fs.problems.append(f"the {_KINDS[alt]} at offset {pos} has a damaged opcode")
                            break
            if item is None and op in (_mcap.OP_SCHEMA, _mcap.OP_CHANNEL, _mcap.OP_METADATA):
                item = self._past_damage(pos, op)
            if item is None:
                q = self._resync(pos + 1)
                self._damaged(pos, q, _KINDS.get(op, "record"))
                pos = q
                continue
            op, parsed, end = item
            if op == _mcap.OP_DATA_END or op in _SUMMARY_ONLY:
                if op != _mcap.OP_DATA_END:
                    fs.problems.append(f"the DataEnd record is missing (summary records from offset {pos})")
                self._close_indexes()
                self.limit = fs.data_end = pos
                return
            self._take(pos, _KINDS[op], parsed)
            pos = end
        self._close_indexes()

    def _past_damage(self, pos: int, op: int):
        """A schema/channel/metadata record with a damaged length or undecodable metadata text,
        read from its own fields (kept as a last-resort copy: rank RANK_RESYNC)."""
        try:
            parsed, end = _mcap.parse_past_damage(op, self.buf, pos + 9, self.limit)
        except (ValueError, IndexError):
            return None
        if not self._plausible(end):
            return None
        self.fs.problems.append(f"the {_KINDS[op]} at offset {pos} is damaged (its length or its metadata text); "
                                f"read from its own fields")
        self.after_damage = True
        return op, parsed, end

    def _take(self, pos: int, kind: str, parsed) -> None:
        fs = self.fs
        if kind == "message index":
            cid, entries = parsed
            owner = self.index_owner
            if isinstance(owner, SalvagedChunk):
                self.index_seen[cid] = entries
            elif isinstance(owner, Damage):
                owner.lost[cid] = owner.lost.get(cid, 0) + len(entries)
                owner.lost_counted = True
            return
        self._close_indexes()
        if kind == "chunk":
            chunk: SalvagedChunk = parsed
            fs.chunks.append(chunk)
            if chunk.repaired:
                fs.problems.append(f"chunk at offset {pos}: damaged header field(s): {', '.join(chunk.repaired)} "
                                   f"(its records are intact)")
            for rec in chunk.content.schemas:
                fs.add_schema(RANK_IN_CHUNK, rec)
            for rec in chunk.content.channels:
                fs.add_channel(RANK_IN_CHUNK, rec)
            self.index_owner = chunk
            self.after_damage = False
        elif kind in ("schema record", "channel record"):
            rank = RANK_RESYNC if self.after_damage else RANK_DATA
            (fs.add_schema if kind == "schema record" else fs.add_channel)(rank, parsed)
            self.data_copies.setdefault((kind.split()[0], parsed.id), (pos, parsed))
        elif kind == "metadata record":
            fs.metadata.append(parsed)
        elif kind == "message record":
            if not self.after_damage:
                fs.loose.append(parsed)
                self.unchunked = True
        elif kind == "attachment":
            fs.attachments += 1

    def _close_indexes(self) -> None:
        """The message indexes after a kept chunk end here: do they match its records?"""
        owner = self.index_owner
        if isinstance(owner, SalvagedChunk):
            seen = {c: sorted(v) for c, v in self.index_seen.items() if v}
            if not self.index_seen and owner.content.count:
                self.unindexed.append(owner)          # a problem if the summary says it has indexes
                self.fs.indexes_regenerated = True
            elif seen != owner.content.messages:
                self.fs.indexes_regenerated = True
                self.fs.problems.append(f"the message indexes of the chunk at offset {owner.offset} are "
                                        f"incomplete or do not match its records")
        self.index_owner = None
        self.index_seen = {}

    def _resync(self, pos: int) -> int:
        """The first offset from ``pos`` where a record checks out (or the end of the data section)."""
        for m in _CANDIDATE.finditer(self.buf, pos, self.limit):
            q = m.start()
            if self._record_at(q, self.buf[q], resync=True) is not None:
                return q
        return self.limit

    def _damaged(self, pos: int, end: int, what: str) -> None:
        self._close_indexes()
        fs, buf = self.fs, self.buf
        dmg = Damage(pos, end, what)
        tail = end >= self.limit and fs.truncated
        if what == "chunk" and pos + 25 <= self.size:
            start, stop = _mcap._U64.unpack_from(buf, pos + 9)[0], _mcap._U64.unpack_from(buf, pos + 17)[0]
            if start <= stop:
                dmg.chunk_times = (start, stop)
        fs.damage.append(dmg)
        declared_end = pos + 9 + _mcap._U64.unpack_from(buf, pos + 1)[0] if pos + 9 <= self.size else -1
        self.index_owner = dmg if what == "chunk" and declared_end == end else None
        self.after_damage = True
        where = f"offset {pos}" + (f" (log time {_s_ns(dmg.chunk_times[0])} to {_s_ns(dmg.chunk_times[1])})"
                                   if dmg.chunk_times else "")
        if tail:
            fs.problems.append(f"the {what} at {where} is cut off by the end of the file")
        elif what == "chunk":
            fs.problems.append(f"the chunk at {where} fails its CRC (its records are damaged)")
        else:
            fs.problems.append(f"the {what} at {where} is damaged ({end - pos} bytes skipped)")

    # -- cross-checks ----------------------------------------------------------------------------
    def _check_data_crc(self) -> None:
        buf, fs = self.buf, self.fs
        pos = self.limit
        if pos + DATA_END_SIZE > self.size:
            return
        if buf[pos] != _mcap.OP_DATA_END or _mcap._U64.unpack_from(buf, pos + 1)[0] != 4:
            if fs.summary is not None and fs.summary.trusted:
                fs.problems.append(f"the DataEnd record at offset {pos} is damaged")
            else:
                return
        crc = _mcap._U32.unpack_from(buf, pos + 9)[0]
        if crc and _mcap.crc32_of(buf, 0, pos) != crc:
            fs.problems.append("the data section fails its CRC (a byte before the summary is damaged)")

    def _check_against_summary(self) -> None:
        fs = self.fs
        info = fs.summary
        if info is None:
            return
        found = {c.offset: c for c in fs.chunks}
        listed = set()
        for ci in info.chunk_indexes:
            listed.add(ci.offset)
            chunk = found.get(ci.offset)
            if chunk is None:
                fs.lost_chunk_indexes.append(ci)
                fs.lost_by_index[ci.offset] = self._counts_from_indexes(ci)
                if not any(d.offset <= ci.offset < d.end for d in fs.damage):
                    fs.problems.append(f"the summary lists a chunk at offset {ci.offset} that is not there")
            elif chunk.end - chunk.offset != ci.length or (ci.start, ci.end) != (chunk.start, chunk.end_time):
                fs.problems.append(f"the summary's index of the chunk at offset {ci.offset} does not match it")
            elif chunk in self.unindexed and ci.message_index_offsets:
                fs.problems.append(f"the message indexes of the chunk at offset {ci.offset} are missing")
        if info.chunk_indexes:
            for c in fs.chunks:
                if c.offset not in listed:
                    fs.problems.append(f"the chunk at offset {c.offset} is missing from the summary")
        stats = info.statistics
        if stats is not None and not fs.damage and stats.message_count != fs.message_count:
            fs.problems.append(f"the statistics say {stats.message_count} messages, the chunks hold "
                               f"{fs.message_count}")
        for (what, i), (offset, rec) in sorted(self.data_copies.items(), key=lambda kv: kv[1][0]):
            copy = (info.schemas if what == "schema" else info.channels).get(i)
            if copy is not None and copy != rec:
                fs.problems.append(f"the {what} record {i} at offset {offset} differs from its copy in the summary"
                                   + (" (the summary's, which checks out, is used)" if info.trusted else ""))

    def _counts_from_indexes(self, ci: ChunkIndexRec) -> Dict[int, int]:
        out = {}
        for cid, off in ci.message_index_offsets.items():
            try:
                length = _mcap._U64.unpack_from(self.buf, off + 1)[0]
                got, entries = _mcap.parse_message_index(self.buf, off + 9, off + 9 + length)
            except (ValueError, IndexError, OverflowError):
                return {}
            if got != cid or self.buf[off] != _mcap.OP_MESSAGE_INDEX:
                return {}
            out[cid] = len(entries)
        return out


def _parses(parse, b, s: int, e: int) -> bool:
    try:
        parse(b, s, e)
    except (ValueError, IndexError):
        return False
    return True


def _parse_metadata_index(b, s: int, e: int) -> None:
    r = _mcap._Buf(b, s, e)
    r.u64(), r.u64(), r.string()
    r.done()
