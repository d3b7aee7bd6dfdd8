"""recover_bag: rebuild a valid bag from everything intact in a damaged or cut-off one.

What it keeps.  Every MCAP file of the bag is scanned by :func:`.salvage.scan_mcap`, which
resynchronises past damage: every chunk whose records pass their CRC is kept, wherever it is
(a damaged chunk header around intact records is repaired; message indexes are regenerated).
Schema and channel records come from the most trustworthy copy -- the summary if its CRC checks
out, a copy inside a chunk, the data section, an unverified summary -- and, when every copy is
damaged, from ``metadata.yaml`` (or the bag's ``rosbag2`` metadata record) and the installed
message definitions (for our own bags, whose channel ids are the topics' order there).  What it
could not keep is reported exactly: for each lost chunk its log-time range (from the summary's
chunk index, or the chunk's own header when it is consistent, else between the neighbouring
intact chunks) and how many messages it held (from its message indexes, the summary's
statistics or metadata.yaml; "unknown" when nothing says).

Where it writes.  Never over the original without a backup:

* ``out=DIR`` (the CLI's default, ``DIR`` = ``<bag>_recovered``): a new bag directory; the
  original bag is not touched at all;
* ``out=None`` (the library default, CLI ``--in-place``): each repaired file replaces the
  original, which is kept under a backup name (``<file>.bak``, ``.bak.1``, ...; a hard link, so
  no copy) listed in the report; a replaced ``metadata.yaml`` likewise.

Either way the new files are written to temporary files in the target directory, fsynced and
renamed into place only when all of them are complete: a full disk, a permission error or any
other failure deletes the temporary files and leaves everything byte for byte as it was.  An
intact bag is left alone (only a missing or inconsistent ``metadata.yaml`` is written).
"""
from __future__ import annotations

import errno
import json
import mmap
import os
import re
import shutil
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Set, Tuple

import yaml

from . import _mcap
from ._yaml import LOADER
from ._mcap import ChannelRec, ChunkContent, SchemaRec
from .errors import BagCorruptError, BagError, BagExistsError, BagNotFoundError
from .metadata import FILENAME as METADATA_FILENAME
from .metadata import BagMetadata, FileInfo, TopicInfo, metadata_from_info, read_metadata, write_metadata
from .qos import parse as parse_qos, to_yaml_string
from .salvage import RANK_RESYNC, Damage, FileScan, scan_mcap
from .types import type_info
from .writer import LIBRARY, RECOVERY_RECORD

BACKUP_SUFFIX = ".bak"
TEMP_SUFFIX = ".recovering"
_LOOSE_PER_CHUNK = 10_000


@dataclass
class LostData:
    """Messages recovery could not keep, and where they were."""

    file: str
    offset: int                      # where the damage starts in the file
    length: int
    what: str                        # "chunk", "torn chunk", "messages on channel 7", ...
    start_ns: Optional[int]          # log-time range of what was lost (None: open)
    end_ns: Optional[int]
    bounds: str                      # where the range comes from
    messages: Optional[int]          # None = nothing says how many
    counted_by: str = ""
    exclusive: bool = False          # the range lies strictly between start_ns and end_ns

    def _bound(self, ns: Optional[int], end: bool) -> str:
        if ns is None:
            return "the end of the recording" if end else "the start of the recording"
        return f"{ns} ns ({ns / 1e9:.9f} s)"

    def __str__(self) -> str:
        lo, hi = self._bound(self.start_ns, False), self._bound(self.end_ns, True)
        span = (f"log time strictly between {lo} and {hi}" if self.exclusive else f"log time {lo} to {hi}")
        n = "an unknown number of messages" if self.messages is None else \
            f"{self.messages} message{'s' if self.messages != 1 else ''} ({self.counted_by})"
        return (f"{Path(self.file).name}: {self.what} at offset {self.offset} ({self.length} bytes): {span} "
                f"[{self.bounds}]: {n}")


@dataclass
class FileRecovery:
    """What recovery found and did for one MCAP file."""

    path: str                        # the original file
    out_path: str                    # the repaired file ('' = left as it was)
    size_before: int
    size_after: int
    bytes_discarded: int             # bytes of damaged or torn records
    complete_before: bool            # every check passed (the file was left unchanged)
    chunks: int                      # chunks kept
    chunks_lost: int
    messages_per_topic: Dict[str, int]
    problems: List[str]              # what was wrong, in file order
    regenerated_message_indexes: bool = False


@dataclass
class RecoveryReport:
    """Result of :func:`recover_bag`."""

    path: str
    out: str                         # the repaired bag directory (== path when in place)
    files: List[FileRecovery]
    messages_per_topic: Dict[str, int]
    message_count: int
    messages_lost: Optional[int]     # None: some loss of unknown size
    lost: List[LostData]
    bytes_discarded: int
    start_ns: int
    end_ns: int
    metadata_written: bool
    already_complete: bool
    backups: List[str] = field(default_factory=list)
    notes: List[str] = field(default_factory=list)

    def __str__(self) -> str:
        if self.already_complete:
            head = "intact, nothing to recover"
        elif self.out != self.path:
            head = f"recovered into {self.out} (the original is unchanged)"
        else:
            head = "repaired in place" + (f" (originals kept as {', '.join(Path(b).name for b in self.backups)})"
                                          if self.backups else "")
        lines = [f"{self.path}: {head}"]
        for f in self.files:
            state = "intact" if f.complete_before else (
                f"{f.chunks} chunk(s) kept, {f.chunks_lost} lost, {f.bytes_discarded} damaged bytes skipped"
                + (", message indexes regenerated" if f.regenerated_message_indexes else ""))
            lines.append(f"  {Path(f.path).name}: {state}")
            lines.extend(f"    problem: {p}" for p in f.problems[:20])
            if len(f.problems) > 20:
                lines.append(f"    ... and {len(f.problems) - 20} more problems")
        lost = "an unknown number" if self.messages_lost is None else str(self.messages_lost)
        lines.append(f"  messages: {self.message_count} kept, {lost} lost"
                     + (f"; kept from {self.start_ns / 1e9:.9f} s to {self.end_ns / 1e9:.9f} s"
                        if self.message_count else ""))
        for topic, n in self.messages_per_topic.items():
            lines.append(f"    {topic}: {n}")
        lines.extend(f"  lost: {entry}" for entry in self.lost)
        if self.metadata_written:
            lines.append(f"  wrote {Path(self.out) / METADATA_FILENAME}")
        lines.extend(f"  note: {n}" for n in self.notes)
        return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# reading
# ---------------------------------------------------------------------------------------------

def _natural_key(name: str):
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", name)]


def _why(exc: OSError) -> str:
    if exc.errno == errno.ENOSPC:
        return "no space left on device (ENOSPC)"
    return f"{exc.strerror or exc} (errno {exc.errno})" if exc.errno else str(exc)


class MappedFile:
    """A read-only view of a file (mmap; plain bytes for an empty file)."""

    def __init__(self, path: Path):
        self.path = path
        with open(path, "rb") as f:
            self.size = os.fstat(f.fileno()).st_size
            self.buf = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) if self.size else b""

    def close(self) -> None:
        if isinstance(self.buf, mmap.mmap):
            self.buf.close()

    def __enter__(self) -> "MappedFile":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def scan_file(path: Path) -> FileScan:
    """:func:`scan_mcap` of the file at ``path``; BagError names the file."""
    try:
        with MappedFile(path) as m:
            return scan_mcap(m.buf, m.size)
    except BagCorruptError as exc:
        raise BagCorruptError(f"{path}: {exc}") from None
    except OSError as exc:
        raise BagError(f"{path}: cannot read: {_why(exc)}") from None


def _bag_files(bag: Path, old: Optional[BagMetadata]) -> List[str]:
    names = [Path(f.path).name for f in old.files] if old else []
    names = [n for n in names if (bag / n).is_file()]
    if not names:
        names = sorted((p.name for p in bag.glob("*.mcap") if p.is_file()), key=_natural_key)
    return names


def _recorded_metadata(scans: List[FileScan]) -> Tuple[Optional[BagMetadata], Dict[str, str]]:
    """The last readable ``rosbag2`` metadata record, and the custom_data the writer recorded."""
    meta: Optional[BagMetadata] = None
    custom: Dict[str, str] = {}
    for scan in scans:
        for name, values in scan.metadata:
            try:
                if name == "rosbag2" and "serialized_metadata" in values:
                    info = yaml.load(values["serialized_metadata"], Loader=LOADER)
                    meta = metadata_from_info(info, "the bag's rosbag2 metadata record")
                elif name == RECOVERY_RECORD and "custom_data" in values:
                    custom = {str(k): str(v) for k, v in json.loads(values["custom_data"]).items()}
            except (BagError, ValueError, AttributeError, yaml.YAMLError):
                continue
    return meta, custom


# ---------------------------------------------------------------------------------------------
# what each repaired file holds
# ---------------------------------------------------------------------------------------------

@dataclass
class _Chunk:
    start: int
    end: int
    records: bytes
    compression: str
    data: bytes
    content: ChunkContent


@dataclass
class _Plan:
    """One repaired MCAP file: its records and what was lost."""

    scan: FileScan
    schemas: Dict[int, SchemaRec]
    channels: Dict[int, ChannelRec]
    chunks: List[_Chunk]
    counts: Dict[int, int]
    start: Optional[int]
    end: Optional[int]
    lost: List[LostData]
    notes: List[str]
    listed: Dict[str, TopicInfo]              # the bag's topic list (metadata.yaml / rosbag2 record)

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())


def _resolve_tables(scan: FileScan, topics: Optional[List[TopicInfo]], notes: List[str], file: str
                    ) -> Tuple[Dict[int, SchemaRec], Dict[int, ChannelRec]]:
    """Schemas and channels for every channel the kept messages use; missing ones rebuilt from
    the bag's topic list (our own bags: channel id = position in it) and the installed types."""
    schemas = {i: rec for i, (_rank, rec) in scan.schemas.items()}
    channels = {i: rec for i, (_rank, rec) in scan.channels.items()}
    for i, (rank, rec) in scan.channels.items():
        if rank == RANK_RESYNC:
            notes.append(f"{file}: channel {i} ({rec.topic}) comes from a damaged record or one found after damage")
    used = {c for ch in scan.chunks for c in ch.content.messages} | {m.channel_id for m in scan.loose}
    by_name = {t.name: t for t in topics or ()}
    # our bags: channel id k is the k-th topic of the topic list; a channel record that contradicts
    # a list most records agree with has a damaged id (or topic): the list wins
    ordered = False
    if topics is not None and scan.library.startswith("eps_sim.bag"):
        agree = {i for i, ch in channels.items() if i <= len(topics) and topics[i - 1].name == ch.topic}
        ordered = len(agree) * 2 > len(channels)
        if ordered:
            for i in sorted(set(channels) - agree):
                notes.append(f"{file}: channel record {i} ({channels.pop(i).topic}) contradicts the bag's "
                             f"topic list: dropped")

    def schema_for(type_name: str, wanted_id: int) -> int:
        for sid, s in schemas.items():
            if s.name == type_name:
                return sid
        try:
            full, encoding, text, _hash = type_info(type_name)
        except BagError:
            return 0
        sid = wanted_id if wanted_id and wanted_id not in schemas else max(schemas, default=0) + 1
        schemas[sid] = SchemaRec(sid, full, encoding, text.encode("utf-8"))
        notes.append(f"{file}: schema {sid} ({full}) rebuilt from the installed message definition")
        return sid

    for cid in sorted(used - set(channels)):
        if not ordered or cid > len(topics):
            continue
        t = topics[cid - 1]
        sid = schema_for(t.type, 0)
        channels[cid] = ChannelRec(cid, sid, t.name, t.serialization_format,
                                   {"offered_qos_profiles": to_yaml_string(t.offered_qos_profiles),
                                    "topic_type_hash": t.type_description_hash})
        notes.append(f"{file}: channel {cid} ({t.name}) rebuilt from the bag's topic list")
    for cid, ch in channels.items():
        if ch.schema_id and ch.schema_id not in schemas:
            t = by_name.get(ch.topic)
            type_name = t.type if t is not None else _known_topic_types().get(ch.topic)
            sid = schema_for(type_name, ch.schema_id) if type_name else 0
            if sid:
                channels[cid] = ChannelRec(cid, sid, ch.topic, ch.message_encoding, ch.metadata)
            else:
                notes.append(f"{file}: no schema for {ch.topic}: its messages are kept but cannot be decoded")
                channels[cid] = ChannelRec(cid, 0, ch.topic, ch.message_encoding, ch.metadata)
    used_schemas = {ch.schema_id for ch in channels.values()}
    return {i: s for i, s in schemas.items() if i in used_schemas}, channels


def _known_topic_types() -> Dict[str, str]:
    """The simulator's own topics and their types."""
    from ..nodes.topics import EVERY_TOPIC
    return {topic: type_name for topic, type_name, _ in EVERY_TOPIC}


def _without(records: bytes, drop: Set[int]) -> bytes:
    out = bytearray()
    for _off, op, s, e in _mcap.iter_records(records):
        if op == _mcap.OP_MESSAGE and struct.unpack_from("<H", records, s)[0] in drop:
            continue
        out += records[s - 9:e]
    return bytes(out)


def _plan_file(path: Path, scan: FileScan, topics: Optional[List[TopicInfo]], expected: Optional[FileInfo]
               ) -> _Plan:
    """What the repaired file holds; ``expected``: what metadata says the file held."""
    file = str(path)
    notes: List[str] = [f"{path.name}: {scan.attachments} attachment record(s) not carried over"] \
        if scan.attachments else []
    schemas, channels = _resolve_tables(scan, topics, notes, path.name)
    lost = _lost_data(file, scan, expected.starting_time_ns + expected.duration_ns
                      if expected is not None and expected.message_count else None)
    dropped: Dict[int, List[int]] = {}               # channel -> log times of its dropped messages
    chunks: List[_Chunk] = []
    for c in scan.chunks:
        drop = {cid for cid in c.content.messages if cid not in channels}
        if drop:
            for cid in drop:
                dropped.setdefault(cid, []).extend(t for t, _ in c.content.messages[cid])
            records = _without(c.records, drop)
            content = _mcap.chunk_content(records)
            if content.count:
                chunks.append(_Chunk(content.start, content.end, records, c.compression,
                                     _mcap.compress(c.compression, records), content))
        else:
            chunks.append(_Chunk(c.start, c.end_time, c.records, c.compression, c.data, c.content))
    loose = [m for m in scan.loose if m.channel_id in channels]
    for m in scan.loose:
        if m.channel_id not in channels:
            dropped.setdefault(m.channel_id, []).append(m.log_time)
    for i in range(0, len(loose), _LOOSE_PER_CHUNK):
        records = b"".join(_mcap.record(_mcap.OP_MESSAGE, struct.pack("<HIQQ", m.channel_id, m.sequence,
                                                                        m.log_time, m.publish_time) + m.data)
                           for m in loose[i:i + _LOOSE_PER_CHUNK])
        content = _mcap.chunk_content(records)
        chunks.append(_Chunk(content.start, content.end, records, "", records, content))
    for cid, times in sorted(dropped.items()):
        lost.append(LostData(file, 0, 0, f"messages on channel {cid} (no intact channel record, no topic list)",
                             min(times), max(times), "their log times", len(times), "counted"))
    counts: Dict[int, int] = {cid: 0 for cid in channels}
    start = end = None
    for c in chunks:
        for cid, v in c.content.messages.items():
            counts[cid] += len(v)
        if c.content.count:
            start = c.start if start is None or c.start < start else start
            end = c.end if end is None or c.end > end else end
    _count_unknown_losses(file, lost, scan, sum(counts.values()),
                          expected.message_count if expected is not None else None)
    for entry in [e for e in lost if e.messages == 0]:
        lost.remove(entry)
        notes.append(f"{entry.what} at offset {entry.offset} of {path.name}: no messages lost")
    return _Plan(scan, schemas, channels, chunks, counts, start, end, lost, notes, {t.name: t for t in topics or ()})


def _lost_data(file: str, scan: FileScan, expected_end: Optional[int]) -> List[LostData]:
    """One entry per damaged region that held (or may have held) messages, and one for a file
    that ends before its data section does."""
    out: List[LostData] = []
    kept = sorted(scan.chunks, key=lambda c: c.offset)
    placed: Set[int] = set()
    for d in scan.damage:
        listed = [ci for ci in scan.lost_chunk_indexes if d.offset <= ci.offset < d.end]
        for ci in listed:
            placed.add(ci.offset)
            out.append(_from_index(file, scan, ci, d))
        tail = scan.truncated and d.end >= scan.size
        if listed or not (d.what in ("chunk", "record") or d.lost or tail):
            continue
        before = [c for c in kept if c.offset < d.offset]
        after = [c for c in kept if c.offset >= d.end]
        lo = before[-1].end_time if before else None
        hi = after[0].start if after else None
        times = d.chunk_times
        plausible = times is not None and (lo is None or lo <= times[0]) and (hi is None or times[1] <= hi)
        length = d.end - d.offset
        if tail:               # what followed the torn record was never written (or was cut off)
            what = f"torn {d.what} and everything after it"
            if plausible:
                entry = LostData(file, d.offset, length, what, times[0], expected_end,
                                 "from the torn chunk's header to the recording's end", None)
            else:
                entry = LostData(file, d.offset, length, what, lo, expected_end,
                                 "after the last intact chunk", None, exclusive=True)
        elif plausible:
            entry = LostData(file, d.offset, length, d.what, times[0], times[1], "the chunk's header", None)
        else:
            entry = LostData(file, d.offset, length, d.what, lo, hi, "between the neighbouring intact chunks", None,
                             exclusive=True)
        if d.lost_counted and not tail:
            entry.messages, entry.counted_by = sum(d.lost.values()), "its message indexes"
        out.append(entry)
    for ci in scan.lost_chunk_indexes:
        if ci.offset not in placed:
            out.append(_from_index(file, scan, ci, None))
    if scan.truncated and scan.data_end is None and not any(d.end >= scan.size for d in scan.damage):
        out.append(LostData(file, scan.size, 0, "end of the file (cut off after a complete record)",
                            kept[-1].end_time if kept else None, expected_end, "after the last intact chunk", None,
                            exclusive=True))
    return out


def _from_index(file: str, scan: FileScan, ci, d: Optional[Damage]) -> LostData:
    counts = scan.lost_by_index.get(ci.offset) or (d.lost if d is not None and d.lost_counted else {})
    entry = LostData(file, ci.offset, ci.length, "chunk", ci.start, ci.end, "the summary's chunk index", None)
    if counts:
        entry.messages, entry.counted_by = sum(counts.values()), "its message indexes"
    return entry


def _count_unknown_losses(file: str, lost: List[LostData], scan: FileScan, kept: int,
                          expected: Optional[int]) -> None:
    """Give the one uncounted loss the difference between what the file held and what is kept."""
    unknown = [e for e in lost if e.messages is None]
    stats = scan.summary.statistics if scan.summary is not None and scan.summary.trusted else None
    if stats is not None:
        total, source = stats.message_count, "the summary's statistics minus the messages kept"
    elif expected is not None:
        total, source = expected, "metadata.yaml's count minus the messages kept"
    else:
        return
    missing = total - kept - sum(e.messages for e in lost if e.messages is not None)
    if len(unknown) == 1 and missing >= 0:
        unknown[0].messages, unknown[0].counted_by = missing, source
    elif not unknown and missing > 0:
        lost.append(LostData(file, 0, 0, "messages not found", None, None, "", missing, source))


# ---------------------------------------------------------------------------------------------
# writing
# ---------------------------------------------------------------------------------------------

class _Out:
    """Writes a file front to back, with its running CRC."""

    def __init__(self, fd: int):
        self.fd = fd
        self.pos = 0
        self.crc = 0

    def write(self, data: bytes) -> int:
        offset = self.pos
        view = memoryview(data)
        while view:
            n = os.write(self.fd, view)
            if n <= 0:
                raise OSError(errno.EIO, "write returned 0")
            view = view[n:]
        self.crc = _mcap.zlib.crc32(data, self.crc)
        self.pos += len(data)
        return offset


def _topics(plan: _Plan) -> List[TopicInfo]:
    out = []
    for cid in sorted(plan.channels):
        ch = plan.channels[cid]
        schema = plan.schemas.get(ch.schema_id)
        listed = plan.listed.get(ch.topic)
        type_hash = ch.metadata.get("topic_type_hash", "")
        try:
            profiles = parse_qos(ch.metadata.get("offered_qos_profiles", ""))
        except (ValueError, TypeError, yaml.YAMLError):
            profiles = listed.offered_qos_profiles if listed is not None else ()
            plan.notes.append(f"{ch.topic}: unreadable offered_qos_profiles, "
                              + ("taken from the topic list" if listed is not None else "left empty"))
        if "\ufffd" in type_hash and listed is not None:       # read past damage (replacement characters)
            type_hash = listed.type_description_hash
        out.append(TopicInfo(name=ch.topic, type=schema.name if schema else "",
                             serialization_format=ch.message_encoding, offered_qos_profiles=profiles,
                             type_description_hash=type_hash, message_count=plan.counts.get(cid, 0)))
    return out


def _write_mcap(fd: int, plan: _Plan, meta: BagMetadata, custom: Dict[str, str]) -> int:
    """The repaired file (records in the writer's order); returns its size."""
    out = _Out(fd)
    state = _mcap.SummaryState()
    scan = plan.scan
    out.write(_mcap.MAGIC + _mcap.header_record(scan.profile or "ros2", scan.library or LIBRARY))

    def metadata(name: str, values: Dict[str, str]) -> None:
        rec = _mcap.metadata_record(name, values)
        state.metadata_indexes.append(_mcap.metadata_index_record(out.write(rec), len(rec), name))

    metadata(RECOVERY_RECORD, {"custom_data": json.dumps(custom, sort_keys=True)})
    for sid in sorted(plan.schemas):
        state.schemas[sid] = plan.schemas[sid].encode()
        out.write(state.schemas[sid])
    for cid in sorted(plan.channels):
        state.channels[cid] = plan.channels[cid].encode()
        out.write(state.channels[cid])
        state.channel_counts[cid] = plan.counts.get(cid, 0)
    for c in plan.chunks:
        rec = _mcap.chunk_body(c.start, c.end, c.records, c.compression, c.data)
        offset = out.write(rec)
        index_offsets = []
        for cid in sorted(c.content.messages):
            index_offsets.append((cid, out.pos))
            out.write(_mcap.message_index_record(cid, [x for pair in c.content.messages[cid] for x in pair]))
        state.chunk_indexes.append(_mcap.chunk_index_record(
            c.start, c.end, offset, len(rec), index_offsets, out.pos - offset - len(rec), c.compression,
            len(c.data), len(c.records)))
        state.message_count += c.content.count
        if c.content.count:
            state.add_message_times(c.start, c.end)
    metadata("rosbag2", {"serialized_metadata": meta.serialized_metadata()})
    out.write(_mcap.data_end_record(out.crc))
    out.write(_mcap.summary_and_footer(state, out.pos))
    os.fsync(fd)
    return out.pos


def _write_new(path: Path, plan: _Plan, meta: BagMetadata, custom: Dict[str, str]) -> int:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
    try:
        return _write_mcap(fd, plan, meta, custom)
    finally:
        os.close(fd)


def _free_name(path: Path) -> Path:
    candidate = path.with_name(path.name + BACKUP_SUFFIX)
    k = 1
    while candidate.exists() or candidate.is_symlink():
        candidate = path.with_name(f"{path.name}{BACKUP_SUFFIX}.{k}")
        k += 1
    return candidate


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _commit_in_place(bag: Path, plans: Dict[str, _Plan], meta: BagMetadata, custom: Dict[str, str],
                     replace_metadata: bool) -> Tuple[List[str], Dict[str, int]]:
    """Write the repaired files as temporaries, then swap them in (originals kept as backups);
    on any failure undo everything.  Returns (backup paths, new sizes)."""
    temps: Dict[str, Path] = {}
    links: List[Tuple[Path, Path]] = []          # (original, backup) hard links made
    swapped: List[Tuple[Path, Path]] = []        # (original, backup) whose original was replaced
    sizes: Dict[str, int] = {}
    meta_tmp = bag / (METADATA_FILENAME + TEMP_SUFFIX)
    meta_written = False
    try:
        for name, plan in plans.items():
            temps[name] = bag / (name + TEMP_SUFFIX)
            if temps[name].exists():
                temps[name].unlink()               # left by a recovery that was killed
            sizes[name] = _write_new(temps[name], plan, meta, custom)
        if meta_tmp.exists():
            meta_tmp.unlink()
        _write_new_metadata(meta_tmp, meta)
        targets = [bag / name for name in plans] + ([bag / METADATA_FILENAME] if replace_metadata else [])
        for original in targets:
            backup = _free_name(original)
            os.link(original, backup)
            links.append((original, backup))
        for (original, backup), name in zip(links, plans):
            os.replace(temps[name], original)
            swapped.append((original, backup))
        os.replace(meta_tmp, bag / METADATA_FILENAME)
        meta_written = True
        _fsync_dir(bag)
    except OSError:
        if meta_written and not replace_metadata:
            (bag / METADATA_FILENAME).unlink()
        elif meta_written:
            swapped.append(links[-1])
        for original, backup in reversed(swapped):
            os.replace(backup, original)
        for original, backup in links:
            if (original, backup) not in swapped and backup.exists():
                backup.unlink()
        for p in list(temps.values()) + [meta_tmp]:
            if p.exists():
                p.unlink()
        raise
    return [str(b) for _o, b in links], sizes


def _write_new_metadata(path: Path, meta: BagMetadata) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
    try:
        out = _Out(fd)
        out.write(meta.dump().encode("utf-8"))
        os.fsync(fd)
    finally:
        os.close(fd)


def _commit_beside(out: Path, plans: Dict[str, _Plan], names: Dict[str, str], meta: BagMetadata,
                   custom: Dict[str, str]) -> Dict[str, int]:
    """Write the repaired bag into a temporary directory beside ``out``, then rename it to ``out``."""
    tmp = out.with_name(f".{out.name}{TEMP_SUFFIX}-{os.getpid()}")
    sizes: Dict[str, int] = {}
    try:
        tmp.mkdir()
    except OSError as exc:
        raise OSError(exc.errno, f"cannot create {tmp}: {exc.strerror}") from None
    try:
        for name, plan in plans.items():
            sizes[name] = _write_new(tmp / names[name], plan, meta, custom)
        write_metadata(tmp, meta)
        _fsync_dir(tmp)
        if out.exists():
            raise FileExistsError(errno.EEXIST, f"{out} appeared while recovering")
        os.rename(tmp, out)
        _fsync_dir(out.parent)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return sizes


# ---------------------------------------------------------------------------------------------
# the entry point
# ---------------------------------------------------------------------------------------------

def default_out(path) -> Path:
    """Where the CLI writes a repaired bag by default: ``<bag>_recovered`` beside it."""
    bag = Path(path)
    return bag.with_name(bag.name + "_recovered")


def recover_bag(path, *, out=None, force: bool = False) -> RecoveryReport:
    """Rebuild a valid bag from everything intact in ``path`` (see the module doc).

    :param out: write the repaired bag as this new directory (the original is not touched);
        ``None``: repair in place, keeping every replaced file as a named backup.
    :param force: rebuild even when every check passes (in place: only metadata.yaml is rewritten).
    :raises BagNotFoundError: no such directory / no MCAP file in it.
    :raises BagExistsError: ``out`` exists.
    :raises BagError: the file is not MCAP at all, or the repaired bag could not be written
        (then nothing was changed).
    """
    bag = Path(path)
    if not bag.is_dir():
        raise BagNotFoundError(f"{bag}: no such bag directory")
    out_dir = Path(out) if out is not None else None
    if out_dir is not None and (out_dir.exists() or out_dir.is_symlink()):
        raise BagExistsError(f"{out_dir} exists already; recovery writes a new bag directory (choose "
                             f"another --out, or remove it)")
    old: Optional[BagMetadata] = None
    old_error = ""
    if (bag / METADATA_FILENAME).is_file():
        try:
            old = read_metadata(bag)
        except BagError as exc:
            old_error = str(exc)
    names = _bag_files(bag, old)
    if not names:
        raise BagNotFoundError(f"{bag}: no .mcap file to recover")
    scans = {name: scan_file(bag / name) for name in names}

    recorded, recorded_custom = _recorded_metadata(list(scans.values())) if old is None else (None, {})
    custom = dict(old.custom_data) if old is not None and old.custom_data else (
        dict(recorded.custom_data) if recorded is not None and recorded.custom_data else recorded_custom)
    topics = old.topics if old is not None else (recorded.topics if recorded is not None else None)
    per_file = {Path(f.path).name: f for f in (old or recorded).files} if (old or recorded) is not None else {}
    plans = {name: _plan_file(bag / name, scan, topics, per_file.get(name)) for name, scan in scans.items()}

    out_names = {name: (f"{out_dir.name}_{i}.mcap" if out_dir is not None else name)
                 for i, name in enumerate(names)}
    meta = _bag_metadata(plans, out_names, custom)
    files_intact = all(s.intact for s in scans.values())
    metadata_ok = old is not None and old.message_count == meta.message_count and \
        sorted(t.name for t in old.topics) == sorted(t.name for t in meta.topics)
    notes = [n for p in plans.values() for n in p.notes]
    if old_error:
        notes.append(f"the old metadata.yaml is unreadable ({old_error})")

    already = files_intact and metadata_ok and not force
    backups: List[str] = []
    sizes: Dict[str, int] = {}
    if already:
        target = bag
    elif out_dir is not None:
        target = out_dir
        try:
            sizes = _commit_beside(out_dir, plans, out_names, meta, custom)
        except OSError as exc:
            raise BagError(f"{out_dir}: cannot write the repaired bag: {_why(exc)}; nothing was written "
                           f"and {bag} is unchanged") from None
    else:
        target = bag
        rewrite = {n: p for n, p in plans.items() if not scans[n].intact}
        try:
            backups, sizes = _commit_in_place(bag, rewrite, meta, custom,
                                              replace_metadata=(bag / METADATA_FILENAME).exists())
        except OSError as exc:
            raise BagError(f"{bag}: cannot write the repaired bag: {_why(exc)}; nothing was changed") from None

    file_reports = []
    for name, plan in plans.items():
        scan = plan.scan
        written = name in sizes
        file_reports.append(FileRecovery(
            path=str(bag / name), out_path=str(target / out_names[name]) if written else "",
            size_before=scan.size, size_after=sizes.get(name, scan.size),
            bytes_discarded=sum(d.end - d.offset for d in scan.damage), complete_before=scan.intact,
            chunks=len(scan.chunks), chunks_lost=sum(1 for e in plan.lost if "chunk" in e.what),
            messages_per_topic={plan.channels[c].topic: n for c, n in sorted(plan.counts.items())},
            problems=list(scan.problems), regenerated_message_indexes=scan.indexes_regenerated))
    lost = [e for p in plans.values() for e in p.lost]
    messages_lost = None if any(e.messages is None for e in lost) else sum(e.messages for e in lost)
    return RecoveryReport(
        path=str(bag), out=str(target), files=file_reports,
        messages_per_topic={t.name: t.message_count for t in meta.topics}, message_count=meta.message_count,
        messages_lost=messages_lost, lost=lost, bytes_discarded=sum(f.bytes_discarded for f in file_reports),
        start_ns=meta.starting_time_ns, end_ns=meta.end_time_ns, metadata_written=not already,
        already_complete=already, backups=backups, notes=notes)


def _bag_metadata(plans: Dict[str, _Plan], out_names: Dict[str, str], custom: Dict[str, str]) -> BagMetadata:
    topics: Dict[str, TopicInfo] = {}
    files: List[FileInfo] = []
    for name, plan in plans.items():
        for t in _topics(plan):
            if t.name in topics:
                topics[t.name].message_count += t.message_count
            else:
                topics[t.name] = t
        count = plan.message_count
        start = plan.start if count else 0
        files.append(FileInfo(out_names[name], start or 0, (plan.end - plan.start) if count else 0, count))
    counted = [f for f in files if f.message_count]
    start = min((f.starting_time_ns for f in counted), default=0)
    end = max((f.starting_time_ns + f.duration_ns for f in counted), default=0)
    return BagMetadata(topics=list(topics.values()), files=files, starting_time_ns=start, duration_ns=end - start,
                       message_count=sum(f.message_count for f in files), custom_data=custom)
