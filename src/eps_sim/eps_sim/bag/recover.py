"""recover_bag: turn the remains of a killed recording into a complete, valid bag.

A recorder killed with SIGKILL (or a power cut, or a full disk) leaves a bag directory with no
``metadata.yaml`` and an MCAP file with no summary and no footer, possibly ending in a torn chunk.
:func:`recover_bag` does what ``ros2 bag reindex`` does for such a bag, in place:

1. scan the file record by record from the start (the ``mcap`` library's readers are no help:
   the seeking reader needs the footer, and the streaming reader raises at the torn record
   without telling where the last good one ended); keep every complete record -- schemas,
   channels, metadata, and every chunk that is complete, decompresses and passes its CRC,
   together with the message indexes that follow it;
2. cut the file at the end of the last good record (everything after it is counted as
   discarded) and regenerate the message indexes of the last chunk if they were torn off;
3. append a ``rosbag2`` metadata record, DataEnd, the summary section (schemas, channels, chunk
   indexes, metadata indexes, statistics), the summary offsets and the footer;
4. write ``metadata.yaml`` (topics, QoS and type hashes from the channel records, counts and
   times from the recovered messages, ``custom_data`` from the writer's ``eps_sim.bag`` record).

In place means no second copy of a possibly huge bag and no free space needed (a full disk is a
common reason for the crash).  It is safe to interrupt and re-run: until the new footer is
written the file is just a longer recoverable prefix.  An already complete bag is left alone
(only a missing ``metadata.yaml`` is rewritten).
"""
from __future__ import annotations

import json
import os
import re
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import yaml

from . import _mcap
from .errors import BagError, BagNotFoundError
from .metadata import FILENAME as METADATA_FILENAME
from .metadata import BagMetadata, FileInfo, TopicInfo, read_metadata, write_metadata
from .qos import parse as parse_qos
from .writer import RECOVERY_RECORD

_DATA_OPS = {_mcap.OP_SCHEMA, _mcap.OP_CHANNEL, _mcap.OP_MESSAGE, _mcap.OP_CHUNK,
             _mcap.OP_MESSAGE_INDEX, _mcap.OP_METADATA, _mcap.OP_ATTACHMENT}
_SUMMARY_OPS = {_mcap.OP_FOOTER, _mcap.OP_CHUNK_INDEX, _mcap.OP_ATTACHMENT_INDEX, _mcap.OP_STATISTICS,
                _mcap.OP_METADATA_INDEX, _mcap.OP_SUMMARY_OFFSET}


@dataclass
class FileRecovery:
    """What recovery found and did for one MCAP file."""

    path: str
    size_before: int
    size_after: int
    bytes_discarded: int
    complete_before: bool                    # had a valid footer already (left unchanged)
    chunks: int
    messages_per_topic: Dict[str, int]
    stop_reason: str                         # why the scan stopped ("" = clean end)
    regenerated_message_indexes: bool = False


@dataclass
class RecoveryReport:
    """Result of :func:`recover_bag`."""

    path: str
    files: List[FileRecovery]
    messages_per_topic: Dict[str, int]
    message_count: int
    bytes_discarded: int
    start_ns: int
    end_ns: int
    metadata_written: bool
    already_complete: bool
    notes: List[str] = field(default_factory=list)

    def __str__(self) -> str:
        lines = [f"{self.path}: " + ("already complete" if self.already_complete else "recovered")]
        for f in self.files:
            state = "complete, unchanged" if f.complete_before else (
                f"repaired: {f.chunks} chunks kept, {f.bytes_discarded} bytes discarded"
                + (f" ({f.stop_reason})" if f.stop_reason else "")
                + (", message indexes of the last chunk regenerated" if f.regenerated_message_indexes else ""))
            lines.append(f"  {Path(f.path).name}: {state}")
        lines.append(f"  messages: {self.message_count}"
                     + (f" from {self.start_ns / 1e9:.9f} s to {self.end_ns / 1e9:.9f} s" if self.message_count else ""))
        for topic, n in self.messages_per_topic.items():
            lines.append(f"    {topic}: {n}")
        if self.metadata_written:
            lines.append(f"  wrote {METADATA_FILENAME}")
        lines.extend(f"  note: {n}" for n in self.notes)
        return "\n".join(lines)


@dataclass
class _PendingChunk:
    offset: int
    length: int
    compression: str
    compressed_size: int
    uncompressed_size: int
    start: int
    end: int
    idx: Dict[int, List[int]]                # channel id -> [t, off, ...] as they are in the chunk
    seen: Dict[int, int] = field(default_factory=dict)   # channel id -> offset of its MessageIndex
    index_end: int = 0

    @property
    def chunk_end(self) -> int:
        return self.offset + self.length

    def indexes_complete(self) -> bool:
        return {c for c, v in self.idx.items() if v} <= set(self.seen)


@dataclass
class _Scan:
    size: int
    state: _mcap.SummaryState = field(default_factory=_mcap.SummaryState)
    channels: Dict[int, _mcap.ChannelRec] = field(default_factory=dict)
    schemas: Dict[int, _mcap.SchemaRec] = field(default_factory=dict)
    metadata: List[Tuple[str, Dict[str, str]]] = field(default_factory=list)
    good_end: int = 0
    cut_candidate: Optional[int] = None      # start of an old rosbag2-metadata/DataEnd tail
    complete: bool = False
    stop_reason: str = ""
    chunks: int = 0
    last_chunk: Optional[_PendingChunk] = None
    regen: Optional[_PendingChunk] = None


def _natural_key(name: str):
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", name)]


def _commit_chunk(scan: _Scan, ch: _PendingChunk, *, final: bool) -> None:
    """Add ``ch`` to the summary (chunk index, counts); the last chunk with torn indexes is
    marked for index regeneration."""
    s = scan.state
    if ch.indexes_complete():
        offsets = sorted(ch.seen.items(), key=lambda kv: kv[1])
        index_length = ch.index_end - ch.chunk_end if ch.seen else 0
    elif final:
        scan.regen = ch
        return                                # indexed after regeneration
    else:
        offsets, index_length = [], 0
    s.chunk_indexes.append(_mcap.chunk_index_record(
        ch.start, ch.end, ch.offset, ch.length, offsets, index_length, ch.compression,
        ch.compressed_size, ch.uncompressed_size))


def _count_chunk(scan: _Scan, ch: _PendingChunk) -> None:
    s = scan.state
    n = 0
    for cid, v in ch.idx.items():
        k = len(v) // 2
        s.channel_counts[cid] = s.channel_counts.get(cid, 0) + k
        n += k
    s.message_count += n
    if n:
        s.add_message_times(ch.start, ch.end)
    scan.chunks += 1


def _add_schema(scan: _Scan, body: bytes, raw_record: bytes) -> None:
    rec = _mcap.parse_schema(body)
    if rec.id and rec.id not in scan.schemas:
        scan.schemas[rec.id] = rec
        scan.state.schemas[rec.id] = raw_record


def _add_channel(scan: _Scan, body: bytes, raw_record: bytes) -> None:
    rec = _mcap.parse_channel(body)
    if rec.id not in scan.channels:
        scan.channels[rec.id] = rec
        scan.state.channels[rec.id] = raw_record
        scan.state.channel_counts.setdefault(rec.id, 0)


def _parse_chunk(scan: _Scan, offset: int, body: bytes) -> _PendingChunk:
    chunk = _mcap.parse_chunk(body)
    raw = chunk.records()
    idx: Dict[int, List[int]] = {}
    start = end = None
    for off, op, rbody in _mcap.iter_records(raw):
        if op == _mcap.OP_MESSAGE:
            cid, _seq, t = struct.unpack_from("<HIQ", rbody, 0)
            if cid not in scan.channels:
                raise ValueError(f"message on unknown channel {cid}")
            idx.setdefault(cid, []).extend((t, off))
            start = t if start is None or t < start else start
            end = t if end is None or t > end else end
        elif op == _mcap.OP_SCHEMA:
            _add_schema(scan, rbody, _mcap.record(op, bytes(rbody)))
        elif op == _mcap.OP_CHANNEL:
            _add_channel(scan, rbody, _mcap.record(op, bytes(rbody)))
    for cid, v in idx.items():
        pairs = list(zip(v[0::2], v[1::2]))
        if any(pairs[i][0] > pairs[i + 1][0] for i in range(len(pairs) - 1)):
            pairs.sort()
            idx[cid] = [x for p in pairs for x in p]
    return _PendingChunk(offset, 9 + len(body), chunk.compression, len(chunk.data), chunk.uncompressed_size,
                         start if start is not None else chunk.start, end if end is not None else chunk.end, idx)


def _message_index_matches(ch: _PendingChunk, body: bytes) -> Optional[int]:
    cid = _mcap._U16.unpack_from(body, 0)[0]
    n = _mcap._U32.unpack_from(body, 2)[0]
    if len(body) != 6 + n or n % 16:
        return None
    entries = list(struct.unpack_from(f"<{n // 8}Q", body, 6))
    expected = ch.idx.get(cid)
    if expected is None:
        return cid if n == 0 else None         # an empty index for a channel not in the chunk
    return cid if sorted(zip(entries[0::2], entries[1::2])) == sorted(zip(expected[0::2], expected[1::2])) else None


def _scan_file(f, size: int) -> _Scan:
    scan = _Scan(size=size)
    f.seek(0)
    if f.read(8) != _mcap.MAGIC:
        raise BagError("not an MCAP file (bad magic)")
    head = _mcap.read_record_at(f, 8, size)
    if head is None or head[0] != _mcap.OP_HEADER:
        raise BagError("the MCAP header record is missing or cut off: nothing to recover")
    pos = 8 + 9 + len(head[1])
    scan.good_end = pos
    pending: Optional[_PendingChunk] = None

    def settle(final: bool = False) -> None:
        nonlocal pending
        if pending is not None:
            _count_chunk(scan, pending)
            _commit_chunk(scan, pending, final=final)
            scan.last_chunk = pending
            pending = None

    while True:
        if pos >= size:
            break
        rec = _mcap.read_record_at(f, pos, size)
        if rec is None:
            scan.stop_reason = f"record at offset {pos} is cut off by the end of the file"
            break
        op, body = rec
        end = pos + 9 + len(body)
        try:
            if op == _mcap.OP_MESSAGE_INDEX and pending is not None and pos == (pending.index_end or pending.chunk_end):
                cid = _message_index_matches(pending, body)
                if cid is None or cid in pending.seen:
                    scan.stop_reason = f"message index at offset {pos} does not match its chunk"
                    break
                pending.seen[cid] = pos
                pending.index_end = end
                scan.good_end = end
                pos = end
                continue
            if op == _mcap.OP_CHUNK:
                settle()
                try:
                    pending = _parse_chunk(scan, pos, body)
                except Exception as exc:      # zstd/lz4 errors, CRC, malformed records
                    scan.stop_reason = f"chunk at offset {pos} is corrupt ({exc})"
                    break
                scan.good_end = end
                scan.cut_candidate = None
            elif op == _mcap.OP_MESSAGE_INDEX:
                scan.good_end = end           # stray index (not right after its chunk): harmless
            elif op in (_mcap.OP_SCHEMA, _mcap.OP_CHANNEL):
                settle()
                (_add_schema if op == _mcap.OP_SCHEMA else _add_channel)(scan, body, _mcap.record(op, body))
                scan.good_end = end
                scan.cut_candidate = None
            elif op == _mcap.OP_MESSAGE:
                settle()
                m = _mcap.parse_message(body)
                if m.channel_id not in scan.channels:
                    scan.stop_reason = f"message at offset {pos} on unknown channel {m.channel_id}"
                    break
                s = scan.state
                s.channel_counts[m.channel_id] = s.channel_counts.get(m.channel_id, 0) + 1
                s.message_count += 1
                s.add_message_times(m.log_time, m.log_time)
                scan.good_end = end
                scan.cut_candidate = None
            elif op == _mcap.OP_METADATA:
                settle()
                name, meta = _mcap.parse_metadata(body)
                if name == "rosbag2" and scan.cut_candidate is None:
                    scan.cut_candidate = pos            # the tail of an earlier close/recovery
                scan.metadata.append((name, meta))
                scan.state.metadata_indexes.append(_mcap.metadata_index_record(pos, end - pos, name))
                scan.good_end = end
            elif op == _mcap.OP_DATA_END:
                settle(final=True)
                if scan.cut_candidate is None:
                    scan.cut_candidate = pos
                scan.complete = _mcap.has_footer(f, size) and _summary_ok(f, size, end)
                if not scan.complete:
                    scan.stop_reason = "summary section missing or torn"
                break
            elif op in _SUMMARY_OPS or op == _mcap.OP_HEADER:
                scan.stop_reason = f"unexpected record 0x{op:02x} at offset {pos}"
                break
            else:
                scan.good_end = end           # attachments, unknown records: keep, not indexed
        except (ValueError, IndexError, struct.error, UnicodeDecodeError) as exc:
            scan.stop_reason = f"record 0x{op:02x} at offset {pos} is corrupt ({exc})"
            break
        pos = end
    settle(final=True)
    return scan


def _summary_ok(f, size: int, summary_start_min: int) -> bool:
    """The footer's summary offsets point into the file and its CRC (if set) matches."""
    f.seek(size - 37)
    tail = f.read(37)
    summary_start, summary_offset_start, crc = struct.unpack_from("<QQI", tail, 9)
    if not summary_start_min <= summary_start <= summary_offset_start <= size - 37:
        return False
    if crc:
        f.seek(summary_start)
        blob = f.read(size - 37 - summary_start) + tail[:25]
        return zlib.crc32(blob) == crc
    return True


def _topics(scan: _Scan, notes: List[str]) -> List[TopicInfo]:
    out = []
    for cid in sorted(scan.channels):
        ch = scan.channels[cid]
        schema = scan.schemas.get(ch.schema_id)
        try:
            profiles = parse_qos(ch.metadata.get("offered_qos_profiles", ""))
        except (ValueError, TypeError, yaml.YAMLError):
            profiles = ()
            notes.append(f"{ch.topic}: unreadable offered_qos_profiles, left empty")
        out.append(TopicInfo(name=ch.topic, type=schema.name if schema else "",
                             serialization_format=ch.message_encoding, offered_qos_profiles=profiles,
                             type_description_hash=ch.metadata.get("topic_type_hash", ""),
                             message_count=scan.state.channel_counts.get(cid, 0)))
    return out


def _custom_data(scans: List[_Scan], old: Optional[BagMetadata]) -> Dict[str, str]:
    custom: Dict[str, str] = {}
    for scan in scans:
        for name, meta in scan.metadata:
            if name == RECOVERY_RECORD and "custom_data" in meta:
                try:
                    custom = {str(k): str(v) for k, v in json.loads(meta["custom_data"]).items()}
                except (ValueError, AttributeError):
                    pass
            elif name == "rosbag2" and "serialized_metadata" in meta:
                try:
                    doc = yaml.safe_load(meta["serialized_metadata"]) or {}
                    cd = doc.get("custom_data") or {}
                    if isinstance(cd, dict):
                        custom = {str(k): str(v) for k, v in cd.items()}
                except (yaml.YAMLError, AttributeError):
                    pass
    if old is not None and old.custom_data:
        custom = dict(old.custom_data)
    return custom


def _repair(path: Path, scan: _Scan, meta_for_file: BagMetadata) -> Tuple[int, int, bool]:
    """Cut and finalize ``path`` in place; returns (cut offset, new size, regenerated indexes)."""
    state = scan.state
    cut = scan.good_end
    if scan.cut_candidate is not None and scan.cut_candidate <= cut:
        cut = scan.cut_candidate          # an old, torn close/recovery tail
    ch = scan.regen
    if ch is not None:
        cut = min(cut, ch.chunk_end)      # the chunk's own indexes were torn off
    # forget metadata records that are cut off (an old tail's rosbag2 record)
    state.metadata_indexes[:] = [r for r in state.metadata_indexes if _mcap._U64.unpack_from(r, 9)[0] < cut]
    prefix = bytearray()
    regenerated = False
    if ch is not None:
        pos = ch.chunk_end
        offsets = []
        for cid in sorted(c for c, v in ch.idx.items() if v):
            rec = _mcap.message_index_record(cid, ch.idx[cid])
            offsets.append((cid, pos))
            prefix += rec
            pos += len(rec)
        state.chunk_indexes.append(_mcap.chunk_index_record(
            ch.start, ch.end, ch.offset, ch.length, offsets, len(prefix), ch.compression,
            ch.compressed_size, ch.uncompressed_size))
        regenerated = True
    start = cut + len(prefix)
    mrec = _mcap.metadata_record("rosbag2", {"serialized_metadata": meta_for_file.serialized_metadata()})
    state.metadata_indexes.append(_mcap.metadata_index_record(start, len(mrec), "rosbag2"))
    data_end = _mcap.data_end_record(0)
    tail = bytes(prefix) + mrec + data_end + _mcap.summary_and_footer(state, start + len(mrec) + len(data_end))
    fd = os.open(path, os.O_WRONLY)
    try:
        os.ftruncate(fd, cut)
        os.lseek(fd, cut, os.SEEK_SET)
        view = memoryview(tail)
        while view:
            view = view[os.write(fd, view):]
        os.fsync(fd)
    finally:
        os.close(fd)
    return cut, cut + len(tail), regenerated


def recover_bag(path, *, force: bool = False) -> RecoveryReport:
    """Rebuild a valid bag from what a killed recorder left in ``path`` (see module doc).

    :param force: rewrite metadata.yaml even when the bag is already complete.
    :raises BagNotFoundError: no such directory / no MCAP file in it.
    :raises BagError: the file is not MCAP or holds not even a complete header.
    """
    bag = Path(path)
    if not bag.is_dir():
        raise BagNotFoundError(f"{bag}: no such bag directory")
    old: Optional[BagMetadata] = None
    if (bag / METADATA_FILENAME).is_file():
        try:
            old = read_metadata(bag)
        except BagError:
            old = None
    names = [f.path for f in old.files] if old else []
    names = [Path(n).name for n in names if (bag / Path(n).name).is_file()]
    if not names:
        names = sorted((p.name for p in bag.glob("*.mcap")), key=_natural_key)
    if not names:
        raise BagNotFoundError(f"{bag}: no .mcap file to recover")

    scans: List[Tuple[str, _Scan]] = []
    for name in names:
        p = bag / name
        try:
            with open(p, "rb") as f:
                size = os.fstat(f.fileno()).st_size
                scan = _scan_file(f, size)
        except BagError as exc:
            raise BagError(f"{p}: {exc}") from None
        except OSError as exc:
            raise BagError(f"{p}: cannot read: {exc.strerror or exc}") from exc
        scans.append((name, scan))

    notes: List[str] = []
    custom = _custom_data([s for _, s in scans], old)
    file_reports: List[FileRecovery] = []
    all_topics: Dict[str, TopicInfo] = {}
    file_infos: List[FileInfo] = []
    for name, scan in scans:
        topics = _topics(scan, notes)
        st = scan.state
        count = st.message_count
        start = st.start if count and st.start is not None else 0
        duration = (st.end - st.start) if count and st.start is not None else 0
        finfo = FileInfo(name, start, duration, count)
        per_file_meta = BagMetadata(topics=topics, files=[finfo], starting_time_ns=start, duration_ns=duration,
                                    message_count=count, custom_data=custom)
        size_after = cut = scan.size
        regenerated = False
        if not scan.complete:
            try:
                cut, size_after, regenerated = _repair(bag / name, scan, per_file_meta)
            except OSError as exc:
                raise BagError(f"{bag / name}: cannot repair in place: {exc.strerror or exc}") from exc
        discarded = scan.size - cut
        file_reports.append(FileRecovery(
            path=str(bag / name), size_before=scan.size, size_after=size_after,
            bytes_discarded=discarded, complete_before=scan.complete, chunks=scan.chunks,
            messages_per_topic={t.name: t.message_count for t in topics},
            stop_reason=scan.stop_reason, regenerated_message_indexes=regenerated))
        file_infos.append(finfo)
        for t in topics:
            if t.name in all_topics:
                all_topics[t.name].message_count += t.message_count
            else:
                all_topics[t.name] = TopicInfo(t.name, t.type, t.serialization_format, t.offered_qos_profiles,
                                               t.type_description_hash, t.message_count)

    counted = [f for f in file_infos if f.message_count]
    total = sum(f.message_count for f in file_infos)
    start = min((f.starting_time_ns for f in counted), default=0)
    end = max((f.starting_time_ns + f.duration_ns for f in counted), default=0)
    meta = BagMetadata(topics=list(all_topics.values()), files=file_infos, starting_time_ns=start,
                       duration_ns=end - start, message_count=total, custom_data=custom)
    already = all(s.complete for _, s in scans) and old is not None
    wrote = False
    if not already or force:
        try:
            write_metadata(bag, meta)
        except OSError as exc:
            raise BagError(f"{bag}: cannot write {METADATA_FILENAME}: {exc.strerror or exc}") from exc
        wrote = True
    return RecoveryReport(path=str(bag), files=file_reports,
                          messages_per_topic={t.name: t.message_count for t in all_topics.values()},
                          message_count=total, bytes_discarded=sum(f.bytes_discarded for f in file_reports),
                          start_ns=start, end_ns=end, metadata_written=wrote, already_complete=already,
                          notes=notes)
