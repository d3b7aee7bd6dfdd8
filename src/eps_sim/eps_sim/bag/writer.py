"""BagWriter: a rosbag2 (Jazzy, metadata version 9) MCAP bag from serialized CDR bytes.

What it writes is what ``ros2 bag record -s mcap`` writes in Jazzy:

* a bag directory ``<name>/`` with ``metadata.yaml`` (see :mod:`.metadata`) and one MCAP file
  ``<name>_0.mcap``;
* MCAP: profile ``ros2``; one ``ros2msg`` schema per type (full concatenated definition text,
  see :mod:`.types`); one channel per topic, message encoding ``cdr``, channel metadata
  ``offered_qos_profiles`` (YAML string, version-9 policy names) and ``topic_type_hash``
  (``RIHS01_...``); messages in chunks, each chunk followed by its message indexes; at close a
  ``rosbag2`` metadata record (``serialized_metadata``), then the summary section -- schemas,
  channels, chunk indexes, metadata index, statistics -- summary offsets and the footer.

Differences from rosbag2, all readable by every MCAP/rosbag2 reader: schema and channel records
go into the data section *outside* the chunks (written and flushed the moment a topic is added,
so a crashed file always has them); chunk CRCs are filled in (rosbag2 leaves them 0) so recovery
can tell a complete chunk from a torn one, and so is DataEnd's CRC of the data section (with the
footer's summary CRC every byte of a closed file is covered: the reader detects any damage);
messages carry a per-channel sequence number; an extra metadata record ``eps_sim.bag`` holds
``custom_data`` as soon as it is known so recovery can restore it.

**Crash-loss bound.**  Messages are buffered in memory in the open chunk; the chunk is written
to the file (one ``write`` of the chunk plus its message indexes) when it reaches ``chunk_size``
bytes, ``flush_interval_messages`` messages, or is ``flush_interval_seconds`` old (checked on
every :meth:`BagWriter.write` and :meth:`BagWriter.poll`), and on :meth:`flush`/:meth:`close`.
A SIGKILL therefore loses **at most one chunk**: the open one (at most ``flush_interval_messages``
messages, at most ``chunk_size`` bytes + one message, at most ``flush_interval_seconds`` of wall
time provided ``write`` or ``poll`` keeps being called), or -- if the kill lands in the middle of
writing a chunk -- that chunk, which recovery then discards (the next one had not started).
Written chunks are in the OS page cache at once, so they survive a process crash; with
``fsync=True`` they are also forced to the disk (survive power loss) at the cost of one fsync
per chunk.

**Errors.**  An existing path -> :class:`BagExistsError` (unless ``overwrite=True`` and it is a
bag).  An unwritable directory, a full disk (ENOSPC) or any I/O error -> :class:`BagWriteError`;
the torn bytes are cut off again (``ftruncate`` to the end of the last complete chunk), later
writes raise at once, and :meth:`close` still finalizes the file (summary + metadata.yaml) for
everything that reached the disk; if even that fails, ``eps-sim bag recover`` rebuilds it.

The writer is not thread-safe: call it from one thread (the recorder's executor thread).
"""
from __future__ import annotations

import errno as _errno
import json
import os
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Mapping, Optional, Sequence, Tuple

from . import _mcap
from .errors import BagError, BagExistsError, BagWriteError
from .metadata import FILENAME as METADATA_FILENAME
from .metadata import BagMetadata, TopicInfo, build_metadata, write_metadata
from .qos import QosLike, QosProfile, normalize as normalize_qos, to_yaml_string
from .types import type_info

PROFILE = "ros2"
LIBRARY = "eps_sim.bag 0.1 (rosbag2 Jazzy compatible)"
RECOVERY_RECORD = "eps_sim.bag"
#: mcap C++ writer default (McapWriterOptions::chunkSize), which rosbag2 uses
DEFAULT_CHUNK_SIZE = 768 * 1024
DEFAULT_FLUSH_MESSAGES = 10_000
DEFAULT_FLUSH_SECONDS = 1.0

# indirection so tests can inject I/O faults (ENOSPC) without a full disk
_os_write = os.write
_MSG = _mcap.MESSAGE_HEADER
_BAG_FILE_SUFFIXES = (".mcap", ".db3", ".db3-shm", ".db3-wal", ".zstd", ".tmp", ".recovering")


@dataclass
class _Channel:
    id: int
    topic: str
    type: str
    schema_id: int
    serialization_format: str
    qos: Tuple[QosProfile, ...]
    type_hash: str
    seq: int = 0
    count: int = 0                                  # messages on disk
    idx: List[int] = field(default_factory=list)    # open chunk: [t0, off0, t1, off1, ...]
    last_t: int = -1
    unsorted: bool = False


def _is_bag_entry(p: Path) -> bool:
    return p.is_file() and (p.name.startswith(METADATA_FILENAME + ".")     # .tmp, recovery's .bak/.recovering
                            or p.name == METADATA_FILENAME or any(s in p.name for s in _BAG_FILE_SUFFIXES))


def _prepare_dir(path: Path, overwrite: bool) -> None:
    if path.exists() or path.is_symlink():
        if not overwrite:
            raise BagExistsError(f"{path} exists already; not overwriting (pass overwrite=True to "
                                 f"replace a bag)")
        if not path.is_dir():
            raise BagExistsError(f"{path} exists and is not a directory; refusing to replace it")
        foreign = [p.name for p in path.iterdir() if not _is_bag_entry(p)]
        if foreign:
            raise BagExistsError(f"{path} is not a bag directory (it holds {sorted(foreign)[:5]}); "
                                 f"refusing to delete it even with overwrite=True")
        try:
            for p in path.iterdir():
                p.unlink()
        except OSError as exc:
            raise BagWriteError(f"cannot clear the old bag in {path}: {exc.strerror or exc}") from exc
        return
    try:
        path.mkdir(parents=True)
    except FileExistsError:
        raise BagExistsError(f"{path} exists already; not overwriting") from None
    except OSError as exc:
        raise BagWriteError(f"cannot create bag directory {path}: {exc.strerror or exc}") from exc


class BagWriter:
    """Write one rosbag2 bag (directory + metadata.yaml + one MCAP file).

    :param path: the bag directory to create (parents are created too).
    :param overwrite: replace an existing *bag* directory (anything else there -> refused).
    :param chunk_size: close a chunk at this many uncompressed bytes (default 768 KiB, as rosbag2).
    :param flush_interval_messages: ... or at this many messages.
    :param flush_interval_seconds: ... or when it is this old (wall clock; ``None`` = no limit).
    :param compression: chunk compression, ``""`` (rosbag2 default), ``"zstd"`` or ``"lz4"``.
    :param custom_data: ``metadata.yaml`` ``custom_data`` (str -> str).
    :param fsync: fsync each chunk (power-loss durability) -- default off.
    """

    def __init__(self, path, *, overwrite: bool = False, chunk_size: int = DEFAULT_CHUNK_SIZE,
                 flush_interval_messages: int = DEFAULT_FLUSH_MESSAGES,
                 flush_interval_seconds: Optional[float] = DEFAULT_FLUSH_SECONDS,
                 compression: str = "", custom_data: Optional[Mapping[str, str]] = None,
                 fsync: bool = False):
        if chunk_size < 1 or flush_interval_messages < 1:
            raise ValueError("chunk_size and flush_interval_messages must be >= 1")
        if flush_interval_seconds is not None and not flush_interval_seconds > 0:
            raise ValueError("flush_interval_seconds must be > 0 (or None)")
        if compression not in _mcap.CHUNK_COMPRESSIONS.values():
            raise ValueError(f"compression must be one of {sorted(_mcap.CHUNK_COMPRESSIONS.values())}, "
                             f"not {compression!r}")
        self.custom_data: Dict[str, str] = {}
        for k, v in (custom_data or {}).items():
            self._check_custom(k, v)
            self.custom_data[k] = v
        self.path = Path(path)
        self.chunk_size = int(chunk_size)
        self.flush_interval_messages = int(flush_interval_messages)
        self.flush_interval_seconds = float(flush_interval_seconds) if flush_interval_seconds else float("inf")
        self.compression = compression
        self.fsync = fsync
        self.file_name = f"{self.path.name}_0.mcap"
        self.mcap_path = self.path / self.file_name

        self._channels: Dict[str, _Channel] = {}      # every topic added
        self._live: Dict[str, _Channel] = {}          # what write() accepts (emptied on failure/close)
        self._schema_ids: Dict[str, int] = {}
        self._summary = _mcap.SummaryState()
        self._buf = bytearray()
        self._chunk_n = 0
        self._chunk_t0 = 0.0
        self._chunk_start: Optional[int] = None
        self._chunk_end: Optional[int] = None
        self._pos = 0
        self._crc = 0                                 # CRC of the data section written so far
        self._fd: Optional[int] = None
        self._closed = False
        self.error: Optional[BaseException] = None
        self.lost_messages = 0
        self.chunks_written = 0
        self.metadata: Optional[BagMetadata] = None

        _prepare_dir(self.path, overwrite)
        try:
            self._fd = os.open(self.mcap_path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        except OSError as exc:
            raise BagWriteError(f"cannot create {self.mcap_path}: {exc.strerror or exc}") from exc
        try:
            self._write_raw(_mcap.MAGIC + _mcap.header_record(PROFILE, LIBRARY))
            self._write_recovery_record()
        except BagWriteError as exc:
            os.close(self._fd)
            self._fd = None
            self._closed = True
            raise BagWriteError(f"cannot write {self.mcap_path}: {_why(exc.__cause__ or exc)}") from exc

    # -- public API -------------------------------------------------------------------------

    def add_topic(self, topic: str, msgtype: str, *, msgdef: Optional[str] = None,
                  msgdef_encoding: Optional[str] = None, type_hash: Optional[str] = None,
                  qos: Optional[QosLike | Sequence[QosLike]] = None,
                  serialization_format: str = "cdr") -> int:
        """Register ``topic`` (before its first :meth:`write`); returns the MCAP channel id.

        :param msgtype: ``pkg/msg/Type``.
        :param msgdef: schema text; default: built from the installed ``.msg`` files like rosbag2
            (see :func:`eps_sim.bag.types.message_definition`).
        :param type_hash: ``RIHS01_...``; default: from the installed type description.
        :param qos: offered profile(s): :class:`QosProfile`, rosbag2-style dicts or rclpy
            ``QoSProfile`` objects; default one :data:`~eps_sim.bag.qos.DEFAULT_OFFERED`.
        Adding the same topic again with the same type is a no-op.
        """
        self._check_open()
        if not isinstance(topic, str) or not topic:
            raise BagError(f"topic must be a non-empty string, not {topic!r}")
        full, encoding, text, rihs = type_info(msgtype, msgdef=msgdef, encoding=msgdef_encoding,
                                               type_hash_value=type_hash)
        old = self._channels.get(topic)
        if old is not None:
            if old.type != full:
                raise BagError(f"topic {topic} was added as {old.type}, cannot add it again as {full}")
            return old.id
        profiles = normalize_qos(qos)
        records = bytearray()
        schema_id = self._schema_ids.get(full)
        if schema_id is None:
            schema_id = len(self._schema_ids) + 1
            rec = _mcap.schema_record(schema_id, full, encoding, text.encode("utf-8"))
            records += rec
        channel_id = len(self._channels) + 1
        meta = {"offered_qos_profiles": to_yaml_string(profiles), "topic_type_hash": rihs}
        crec = _mcap.channel_record(channel_id, schema_id, topic, serialization_format, meta)
        records += crec
        self._write_raw(bytes(records))              # raises BagWriteError; then nothing registered
        if full not in self._schema_ids:
            self._schema_ids[full] = schema_id
            self._summary.schemas[schema_id] = rec
        self._summary.channels[channel_id] = crec
        self._summary.channel_counts[channel_id] = 0
        ch = _Channel(channel_id, topic, full, schema_id, serialization_format, profiles, rihs)
        self._channels[topic] = self._live[topic] = ch
        return channel_id

    def write(self, topic: str, log_time_ns: int, data, publish_time_ns: Optional[int] = None) -> None:
        """Append one serialized (CDR) message; ``log_time_ns`` = the message's sim time (ns)."""
        try:
            ch = self._live[topic]
        except KeyError:
            self._check_open()
            raise BagError(f"topic {topic!r} was not added to {self.path}; call add_topic() first") from None
        buf = self._buf
        off = len(buf)
        try:
            buf += _MSG.pack(5, 22 + len(data), ch.id, ch.seq,
                             log_time_ns, log_time_ns if publish_time_ns is None else publish_time_ns)
            buf += data
        except Exception as exc:
            del buf[off:]
            raise BagError(f"bad message for {topic}: the log time ({log_time_ns!r}) must be an int in "
                           f"[0, 2**64) ns and the data bytes ({type(data).__name__}): {exc}") from None
        ch.seq = (ch.seq + 1) & 0xFFFFFFFF
        ch.idx += (log_time_ns, off)
        if log_time_ns < ch.last_t:
            ch.unsorted = True
        ch.last_t = log_time_ns
        n = self._chunk_n
        if n:
            if log_time_ns < self._chunk_start:
                self._chunk_start = log_time_ns
            elif log_time_ns > self._chunk_end:
                self._chunk_end = log_time_ns
        else:
            self._chunk_start = self._chunk_end = log_time_ns
            self._chunk_t0 = time.monotonic()
        self._chunk_n = n = n + 1
        if (len(buf) >= self.chunk_size or n >= self.flush_interval_messages
                or time.monotonic() - self._chunk_t0 >= self.flush_interval_seconds):
            self._flush_chunk()

    def poll(self) -> bool:
        """Write the open chunk if it is older than ``flush_interval_seconds``; call it from a
        wall-clock timer (e.g. 1 Hz) so the time bound holds while no messages arrive."""
        if self._chunk_n and not self._closed and self.error is None \
                and time.monotonic() - self._chunk_t0 >= self.flush_interval_seconds:
            self._flush_chunk()
            return True
        return False

    def flush(self) -> None:
        """Write the open chunk now (everything written so far is then crash-safe)."""
        self._check_open()
        self._flush_chunk()

    def set_custom_data(self, key: str, value: str) -> None:
        """Set a ``custom_data`` entry (also recorded at once for recovery)."""
        self._check_open()
        self._check_custom(key, value)
        self.custom_data[key] = value
        self._write_recovery_record()

    @property
    def message_count(self) -> int:
        """Messages accepted so far (on disk + in the open chunk)."""
        return self._summary.message_count + self._chunk_n

    @property
    def messages_on_disk(self) -> int:
        """Messages in chunks that have been written to the file (what a crash cannot lose)."""
        return self._summary.message_count

    @property
    def topics(self) -> Dict[str, str]:
        return {t: c.type for t, c in self._channels.items()}

    @property
    def closed(self) -> bool:
        return self._closed

    def close(self) -> BagMetadata:
        """Write the open chunk, the summary and metadata.yaml; returns the metadata.

        After an earlier write error this finalizes what is on disk (and returns normally if
        that works).  Raises :class:`BagWriteError` if the bag cannot be finalized (then run
        ``eps-sim bag recover``).  Idempotent.
        """
        if self._closed:
            assert self.metadata is not None or self.error is not None
            if self.metadata is None:
                raise BagWriteError(f"{self.path} could not be finalized: {self.error}")
            return self.metadata
        self._closed = True
        self._live = {}
        finalize_error: Optional[BaseException] = None
        try:
            if self.error is None:
                try:
                    self._flush_chunk()
                except BagWriteError:
                    pass                                 # recorded in self.error; finalize the rest
            meta = self._build_metadata()
            try:
                self._write_tail(meta)
            except OSError as exc:
                finalize_error = exc
        finally:
            fd, self._fd = self._fd, None
            if fd is not None:
                try:
                    if finalize_error is None:
                        os.fsync(fd)
                except OSError as exc:
                    finalize_error = finalize_error or exc
                os.close(fd)
        if finalize_error is not None:
            self.error = self.error or finalize_error
            lost = f", {self.lost_messages} could not be written" if self.lost_messages else ""
            raise BagWriteError(
                f"{self.mcap_path}: could not write the MCAP summary ({_why(finalize_error)}); "
                f"{self._summary.message_count} messages are on disk{lost} -- run `eps-sim bag recover "
                f"{self.path}`") from finalize_error
        try:
            write_metadata(self.path, meta)
        except OSError as exc:
            self.error = self.error or exc
            raise BagWriteError(f"{self.path}: could not write {METADATA_FILENAME} ({_why(exc)}); the MCAP "
                                f"file is complete -- run `eps-sim bag recover {self.path}`") from exc
        self.metadata = meta
        return meta

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            try:
                self.close()
            except BagError:
                pass           # do not mask the original exception

    def __del__(self):
        fd = getattr(self, "_fd", None)
        if fd is not None:
            try:
                os.close(fd)
            except OSError:
                pass

    # -- internals --------------------------------------------------------------------------

    @staticmethod
    def _check_custom(key, value) -> None:
        if not isinstance(key, str) or not isinstance(value, str):
            raise BagError(f"custom_data keys and values must be str, got {key!r}: {value!r}")

    def _check_open(self) -> None:
        if self._closed:
            raise BagError(f"bag writer for {self.path} is closed")
        if self.error is not None:
            raise BagWriteError(f"writing {self.mcap_path} failed earlier ({_why(self.error)}); the "
                                f"{self._summary.message_count} messages already on disk stay readable (closing "
                                f"the bag finalizes them, or run `eps-sim bag recover {self.path}`)")

    def _write_raw(self, data: bytes, force: bool = False) -> None:
        if self.error is not None and not force:
            self._check_open()
        view = memoryview(data)
        try:
            while view:
                n = _os_write(self._fd, view)
                if n <= 0:
                    raise OSError(_errno.EIO, "write returned 0")
                view = view[n:]
            if self.fsync:
                os.fsync(self._fd)
        except OSError as exc:
            self.error = self.error or exc
            self._live = {}
            try:                                        # cut off the torn record again
                os.ftruncate(self._fd, self._pos)
                os.lseek(self._fd, self._pos, os.SEEK_SET)
            except OSError:
                pass
            raise BagWriteError(f"writing {self.mcap_path} failed: {_why(exc)}; the "
                                f"{self._summary.message_count} messages already on disk stay readable (closing "
                                f"the bag finalizes them, or run `eps-sim bag recover {self.path}`)") from exc
        self._pos += len(data)
        self._crc = zlib.crc32(data, self._crc)

    def _write_recovery_record(self) -> None:
        rec = _mcap.metadata_record(RECOVERY_RECORD, {"custom_data": json.dumps(self.custom_data, sort_keys=True)})
        offset = self._pos
        self._write_raw(rec)
        self._summary.metadata_indexes.append(_mcap.metadata_index_record(offset, len(rec), RECOVERY_RECORD))

    def _flush_chunk(self) -> None:
        n = self._chunk_n
        if not n:
            return
        records = bytes(self._buf)
        start, end = self._chunk_start, self._chunk_end
        chunk, csize = _mcap.chunk_record(start, end, records, self.compression, True)
        chunk_offset = self._pos
        pos = chunk_offset + len(chunk)
        parts = [chunk]
        offsets: List[Tuple[int, int]] = []
        touched: List[Tuple[_Channel, int]] = []
        for ch in self._channels.values():
            idx = ch.idx
            if not idx:
                continue
            if ch.unsorted:
                pairs = sorted(zip(idx[0::2], idx[1::2]))
                idx = [v for p in pairs for v in p]
                ch.unsorted = False
            rec = _mcap.message_index_record(ch.id, idx)
            offsets.append((ch.id, pos))
            parts.append(rec)
            pos += len(rec)
            touched.append((ch, len(idx) // 2))
            ch.idx = []
        self._buf = bytearray()
        self._chunk_n = 0
        try:
            self._write_raw(b"".join(parts))
        except BagWriteError:
            self.lost_messages += n
            raise
        s = self._summary
        s.chunk_indexes.append(_mcap.chunk_index_record(
            start, end, chunk_offset, len(chunk), offsets, pos - chunk_offset - len(chunk),
            self.compression, csize, len(records)))
        for ch, k in touched:
            ch.count += k
            s.channel_counts[ch.id] += k
        s.message_count += n
        s.add_message_times(start, end)
        self.chunks_written += 1

    def _topic_infos(self) -> List[TopicInfo]:
        return [TopicInfo(c.topic, c.type, c.serialization_format, c.qos, c.type_hash, c.count)
                for c in self._channels.values()]

    def _build_metadata(self) -> BagMetadata:
        s = self._summary
        return build_metadata(self.file_name, self._topic_infos(), s.start, s.end, self.custom_data)

    def _write_tail(self, meta: BagMetadata) -> None:
        """rosbag2 metadata record, DataEnd, summary, footer -- one write; on failure the file is
        cut back to the last chunk (still recoverable)."""
        s = self._summary
        mrec = _mcap.metadata_record("rosbag2", {"serialized_metadata": meta.serialized_metadata()})
        s.metadata_indexes.append(_mcap.metadata_index_record(self._pos, len(mrec), "rosbag2"))
        data_end = _mcap.data_end_record(zlib.crc32(mrec, self._crc))
        summary_start = self._pos + len(mrec) + len(data_end)
        tail = mrec + data_end + _mcap.summary_and_footer(s, summary_start)
        try:
            self._write_raw(tail, force=True)               # also after an earlier failure
        except BagWriteError as exc:
            s.metadata_indexes.pop()
            raise exc.__cause__ if isinstance(exc.__cause__, OSError) else exc


def _why(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.errno == _errno.ENOSPC:
        return "no space left on device (ENOSPC)"
    if isinstance(exc, OSError) and exc.strerror:
        return f"{exc.strerror} (errno {exc.errno})"
    return str(exc) or type(exc).__name__
