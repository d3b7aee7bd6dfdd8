"""Bags under faults (issue 10): damage anywhere, cut-off files, full disks, and what users see.

The reference for every fault is the intact bag as the ``mcap`` library reads it (chunk layout,
each chunk's messages and log-time range): after a flipped byte in any kind of MCAP record,
`eps-sim bag recover` must keep exactly the messages of every chunk whose records are intact
and report each lost chunk's log-time range and message count; after a cut, every chunk that
is complete.  The original is never changed (or is kept as a named backup), a full disk changes
nothing, and `bag info`, `analyze` and `replay` answer any damaged bag with one line, exit 2.

Full disks are real where the sandbox allows it: a tmpfs of a few hundred KiB mounted as root
(``mount -t tmpfs``). Elsewhere the process's RLIMIT_FSIZE stands in (a file cannot grow past
the limit: EFBIG instead of ENOSPC, the same write-error paths); never a skip.
"""
from __future__ import annotations

import errno
import hashlib
import os
import re
import resource
import shutil
import struct
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import pytest

from eps_sim import cli as eps_cli
from eps_sim.bag import (BagCorruptError, BagError, BagExistsError, BagTruncatedError, BagWriteError, BagWriter,
                         bag_summary, read_bag, read_messages, recover_bag)
from eps_sim.bag.reader import verify_file
from eps_sim.bag.recover import default_out

from helpers import make_msg, write_standard_bag, run_python_m

Msg = Tuple[str, int, bytes]                 # topic, log time, CDR bytes


# ---------------------------------------------------------------------------------------------
# The reference bag and its layout, as the mcap library sees it
# ---------------------------------------------------------------------------------------------

@dataclass
class ChunkRef:
    offset: int
    end: int                                 # end of the chunk record
    data_start: int                          # first byte of the (compressed) records
    start_ns: int
    end_ns: int
    messages: List[Msg]


@dataclass
class Layout:
    bag: Path
    data: bytes
    records: List[Tuple[int, int, int]]      # (offset, opcode, record length incl. its 9-byte head)
    chunks: List[ChunkRef]
    messages: List[Msg]
    summary_start: int

    def of(self, opcode: int, *, in_summary: bool = False) -> List[Tuple[int, int]]:
        return [(o, n) for o, op, n in self.records if op == opcode and (o >= self.summary_start) == in_summary]

    def lost_by(self, pos: int) -> Optional[ChunkRef]:
        """The chunk whose records hold byte ``pos`` (a flip there damages it)."""
        return next((c for c in self.chunks if c.data_start <= pos < c.end), None)


def mcap_messages(path: Path) -> List[Msg]:
    """Every message of an MCAP file, by the mcap library with CRC checks on (in file order, then sorted
    here: the library's own log-time merge of the chunks is a heap of Python tuples, most of this oracle's
    time, and gives the same set)."""
    from mcap.reader import make_reader
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        return sorted((ch.topic, m.log_time, bytes(m.data))
                      for _s, ch, m in reader.iter_messages(log_time_order=False))


def build_layout(bag: Path, compression: str = "") -> Layout:
    from mcap.reader import make_reader
    mcap = next(bag.glob("*.mcap"))
    data = mcap.read_bytes()
    with open(mcap, "rb") as f:
        summary = make_reader(f).get_summary()
    messages = mcap_messages(mcap)
    chunks = []
    for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        inside = [m for m in messages if ci.message_start_time <= m[1] <= ci.message_end_time]
        chunks.append(ChunkRef(ci.chunk_start_offset, ci.chunk_start_offset + ci.chunk_length,
                               ci.chunk_start_offset + 9 + 40 + len(compression), ci.message_start_time,
                               ci.message_end_time, inside))
    assert sum(len(c.messages) for c in chunks) == len(messages)       # chunks are disjoint in time
    records, pos = [], 8
    while pos < len(data) - 8:
        op, n = struct.unpack_from("<BQ", data, pos)
        records.append((pos, op, 9 + n))
        pos += 9 + n
    assert pos == len(data) - 8
    summary_start = struct.unpack_from("<Q", data, len(data) - 8 - 20)[0]
    return Layout(bag, data, records, chunks, messages, summary_start)


@pytest.fixture(scope="module")
def layout(tmp_path_factory) -> Layout:
    bag = tmp_path_factory.mktemp("faults") / "bag"
    write_standard_bag(bag)                   # 5 topics x 400 steps, 300 messages per chunk
    lay = build_layout(bag)
    assert len(lay.chunks) == 7 and len(lay.messages) == 2000
    return lay


@pytest.fixture(scope="module")
def zstd_layout(tmp_path_factory) -> Layout:
    bag = tmp_path_factory.mktemp("faults_zstd") / "bag"
    write_standard_bag(bag, compression="zstd")
    return build_layout(bag, "zstd")


def sha(path: Path) -> Dict[str, str]:
    """Name -> SHA-256 of every file in a directory (what 'unchanged' means)."""
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(path.iterdir())}


def damaged_copy(lay: Layout, where: Path, pos: int) -> Path:
    bag = where / "bag"
    shutil.copytree(lay.bag, bag)
    data = bytearray(lay.data)
    data[pos] ^= 0xFF
    (bag / "bag_0.mcap").write_bytes(bytes(data))
    return bag


# ---------------------------------------------------------------------------------------------
# A flipped byte in each kind of MCAP record
# ---------------------------------------------------------------------------------------------

def _spots(offset: int, length: int) -> List[int]:
    """Opcode, both ends of the length field, first / middle / last body byte."""
    return sorted({offset, offset + 1, offset + 8, offset + 9, offset + (9 + length) // 2, offset + length - 1})


def flip_positions(lay: Layout) -> Dict[str, List[int]]:
    size = len(lay.data)
    data_rec = {op: lay.of(op) for op in (0x01, 0x03, 0x04, 0x07, 0x0C, 0x0F)}
    summ = {op: lay.of(op, in_summary=True) for op in (0x03, 0x04, 0x08, 0x0B, 0x0C, 0x0D, 0x0E, 0x02)}
    second = lay.chunks[1]
    # the chunk header: opcode, record length, start, end, uncompressed size, CRC, compression, data length
    header = [0, 1, 4, 8, 9, 12, 16, 17, 24, 25, 32, 33, 40, 41, 42, 44, 45, 48]
    kinds = {
        "magic": [0, 3, 7],
        "header": _spots(*data_rec[0x01][0]),
        "metadata eps_sim.bag": _spots(*data_rec[0x0C][0]),
        "schema": _spots(*data_rec[0x03][2]),
        "channel": _spots(*data_rec[0x04][2]),
        "chunk header": [second.offset + k for k in header],
        "chunk payload": [p for c in lay.chunks for p in (c.data_start, (c.data_start + c.end) // 2, c.end - 1)],
        "message index": _spots(*data_rec[0x07][7]),
        "metadata rosbag2": _spots(*data_rec[0x0C][-1]),
        "data end": _spots(*data_rec[0x0F][0]),
        "summary schema": _spots(*summ[0x03][1]),
        "summary channel": _spots(*summ[0x04][1]),
        "chunk index": _spots(*summ[0x08][3]),
        "metadata index": _spots(*summ[0x0D][0]),
        "statistics": _spots(*summ[0x0B][0]),
        "summary offset": _spots(*summ[0x0E][2]),
        "footer": [size - 37 + k for k in (0, 1, 8, 9, 16, 17, 24, 25, 28)],
        "closing magic": [size - 8, size - 5, size - 1],
    }
    return kinds


KINDS = ["magic", "header", "metadata eps_sim.bag", "schema", "channel", "chunk header", "chunk payload",
         "message index", "metadata rosbag2", "data end", "summary schema", "summary channel", "chunk index",
         "metadata index", "statistics", "summary offset", "footer", "closing magic"]


def check_flip(lay: Layout, tmp: Path, pos: int) -> Tuple[int, int]:
    """Flip byte ``pos``, check detection and recovery; returns (messages lost, messages in the
    damaged chunk) -- (0, 0) when no chunk's records were hit."""
    bag = damaged_copy(lay, tmp, pos)
    before = sha(bag)
    with pytest.raises((BagCorruptError, BagTruncatedError),
                       match=re.escape(f"{bag / 'bag_0.mcap'}: ") + r"(damaged: |truncated \(no MCAP footer)"):
        verify_file(bag / "bag_0.mcap", bag)                      # the damage is seen ...
    report = recover_bag(bag, out=tmp / "fixed")
    assert sha(bag) == before                                       # ... the original is untouched
    got = mcap_messages(tmp / "fixed" / "fixed_0.mcap")
    hit = lay.lost_by(pos)
    intact = [m for c in lay.chunks if c is not hit for m in c.messages]
    assert got == sorted(intact), f"byte {pos}: kept {len(got)} messages, the intact chunks hold {len(intact)}"
    assert report.message_count == len(intact)
    if hit is None:
        assert report.lost == [] and report.messages_lost == 0, [str(e) for e in report.lost]
    else:
        (entry,) = report.lost
        assert (entry.start_ns, entry.end_ns, entry.messages) == (hit.start_ns, hit.end_ns, len(hit.messages))
        assert report.messages_lost == len(hit.messages)
        assert f"{hit.start_ns / 1e9:.9f} s" in str(report) and f"{len(hit.messages)} messages" in str(report)
    recovered = tmp / "fixed"
    assert bag_summary(recovered).message_count == len(intact)    # the repaired bag verifies
    assert recover_bag(recovered).already_complete
    return report.messages_lost, len(hit.messages) if hit else 0


@pytest.mark.parametrize("kind", KINDS)
def test_a_flipped_byte_in_each_kind_of_record_loses_only_a_damaged_chunk(layout, tmp_path, kind):
    positions = flip_positions(layout)[kind]
    assert positions
    for i, pos in enumerate(positions):
        lost, in_chunk = check_flip(layout, tmp_path / str(i), pos)
        assert lost == in_chunk
    if kind == "chunk payload":       # the oracle does tell damaged from intact chunks
        assert all(layout.lost_by(p) is not None for p in positions)
    elif kind == "chunk header":
        assert all(layout.lost_by(p) is None for p in positions)


def test_zstd_chunks_damaged_header_and_records(zstd_layout, tmp_path):
    c = zstd_layout.chunks[2]
    # opcode, record length, times, compression name length and name, each byte of the data length
    # (a longer one that still fits must not swallow the next records: zstd ignores trailing bytes)
    header = [0, 1, 20, 30, 37, 41] + list(range(45, 53))
    for i, pos in enumerate([c.offset + k for k in header] + [c.data_start + 5, (c.data_start + c.end) // 2]):
        lost, in_chunk = check_flip(zstd_layout, tmp_path / str(i), pos)
        assert lost == in_chunk and (in_chunk > 0) == (pos >= c.data_start)


def test_the_old_failure_of_the_issue_is_gone(layout, tmp_path):
    """Issue 10: one flipped byte in one chunk cut everything after it; one in a channel record left nothing."""
    third = layout.chunks[2]
    bag = damaged_copy(layout, tmp_path / "chunk", third.data_start + 100)
    report = recover_bag(bag, out=tmp_path / "chunk_fixed")
    assert report.message_count == len(layout.messages) - len(third.messages) == 1700
    channel_offset, channel_len = layout.of(0x04)[0]
    bag = damaged_copy(layout, tmp_path / "channel", channel_offset + channel_len // 2)
    assert recover_bag(bag, out=tmp_path / "channel_fixed").message_count == len(layout.messages)


# ---------------------------------------------------------------------------------------------
# Channel and schema records without a good copy
# ---------------------------------------------------------------------------------------------

#: spots in the /odom channel record (id 2): (offset in the record, what is kept without metadata.yaml)
CHANNEL_SPOTS = {"record length": (2, "all"), "channel id": (9, "all but /odom"), "schema id": (11, "undecodable"),
                 "topic name": (18, "all but /odom"), "QoS text": (None, "all"), "type hash": (-1, "all")}


@pytest.mark.parametrize("spot", list(CHANNEL_SPOTS))
def test_a_damaged_channel_of_a_cut_off_bag_keeps_its_messages_decodable(layout, tmp_path, spot):
    """No summary (cut off: the only copy is the data section's), one byte of the /odom channel
    record damaged.  The record is read past a damaged length or undecodable metadata text; a
    damaged id, topic or schema id is rebuilt from metadata.yaml's topic list (our bags: channel
    id k = its k-th topic) and the installed message definitions.  Without metadata.yaml nothing
    says what a channel with a damaged id or topic was: its messages are reported lost, counted."""
    offset, length = layout.of(0x04)[1]
    at, without = CHANNEL_SPOTS[spot]
    pos = offset + (length // 2 if at is None else at % length)
    record = layout.data[offset:offset + length]
    assert record[17:22] == b"/odom"                                   # the spots are where they say
    if spot == "QoS text":
        assert record.index(b"offered_qos_profiles") < pos - offset < record.index(b"topic_type_hash")
    cut = layout.chunks[-1].offset + 10
    kept = sorted(m for c in layout.chunks[:-1] for m in c.messages)
    for with_metadata in (True, False):
        where = tmp_path / str(with_metadata)
        bag = damaged_copy(layout, where, pos)
        (bag / "bag_0.mcap").write_bytes((bag / "bag_0.mcap").read_bytes()[:cut])
        if not with_metadata:
            (bag / "metadata.yaml").unlink()
        report = recover_bag(bag, out=where / "fixed")
        got = mcap_messages(where / "fixed" / "fixed_0.mcap")
        if with_metadata or without in ("all", "undecodable"):
            assert got == kept, (with_metadata, [str(e) for e in report.lost], report.notes)
        else:
            assert got == [m for m in kept if m[0] != "/odom"]
            (dropped,) = [e for e in report.lost if e.what.startswith("messages on channel 2")]
            assert dropped.messages == 360 and (dropped.start_ns, dropped.end_ns) == (0, 359_000_000)
        if with_metadata or without == "all":             # decodable: the types are known
            odom = [msg for topic, _t, msg in read_messages(where / "fixed") if topic == "/odom"]
            assert len(odom) == 360 and odom[5].header.frame_id == "odom"
        if with_metadata:                                  # and metadata.yaml is whole again
            (info,) = [t for t in bag_summary(where / "fixed").topics if t.name == "/odom"]
            (orig,) = [t for t in bag_summary(layout.bag).topics if t.name == "/odom"]
            assert (info.offered_qos_profiles, info.type_description_hash) == \
                (orig.offered_qos_profiles, orig.type_description_hash)
        elif without == "undecodable":
            assert any("no schema for /odom" in n for n in report.notes)


# ---------------------------------------------------------------------------------------------
# Truncation
# ---------------------------------------------------------------------------------------------

def truncation_points(lay: Layout) -> List[int]:
    size = len(lay.data)
    points = {1, 8, 9, 40, 71, 200, lay.chunks[0].offset - 1}
    for c in lay.chunks:
        points |= {c.offset, c.offset + 5, c.offset + 30, c.data_start + 1, (c.offset + c.end) // 2, c.end - 1,
                   c.end, c.end + 7}
    points |= {lay.summary_start - 13, lay.summary_start, lay.summary_start + 500, size - 37, size - 1}
    return sorted(p for p in points if 0 < p < size)


def test_truncation_at_many_offsets_keeps_every_complete_chunk(layout, tmp_path):
    points = truncation_points(layout)
    assert len(points) > 60
    for i, cut in enumerate(points):
        bag = tmp_path / str(i) / "bag"
        shutil.copytree(layout.bag, bag)
        (bag / "bag_0.mcap").write_bytes(layout.data[:cut])
        if i % 2:
            (bag / "metadata.yaml").unlink()                        # a crash before metadata.yaml
        seen = (r"no metadata\.yaml next to bag_0\.mcap: the recording was not closed" if i % 2
                else r"not an MCAP file" if cut < 8 else r"truncated \(no MCAP footer")
        with pytest.raises(BagError, match=seen):
            bag_summary(bag)
        if cut < 8:
            with pytest.raises(BagCorruptError, match="not an MCAP file"):
                recover_bag(bag, out=bag.parent / "fixed")
            continue
        report = recover_bag(bag, out=bag.parent / "fixed")
        complete = [c for c in layout.chunks if c.end <= cut]
        kept = sorted(m for c in complete for m in c.messages)
        assert mcap_messages(bag.parent / "fixed" / "fixed_0.mcap") == kept, cut
        lost = len(layout.messages) - len(kept)
        if i % 2 == 0:                                               # metadata.yaml says how many
            assert report.messages_lost == lost, (cut, [str(e) for e in report.lost])
        elif lost:
            assert report.messages_lost is None, cut                 # nothing says how many
        else:                                                        # (a torn tail may have hidden more)
            assert report.messages_lost in (0, None), cut
        if lost:
            (entry,) = report.lost
            last_kept = complete[-1].end_ns if complete else None
            assert entry.start_ns in (last_kept, layout.chunks[len(complete)].start_ns)
            assert f"{len(kept)} kept" in str(report)


# ---------------------------------------------------------------------------------------------
# In place: the original kept as a named backup
# ---------------------------------------------------------------------------------------------

def test_in_place_keeps_each_original_as_a_named_backup(layout, tmp_path):
    bag = damaged_copy(layout, tmp_path, layout.chunks[3].data_start + 7)
    damaged = (bag / "bag_0.mcap").read_bytes()
    old_meta = (bag / "metadata.yaml").read_bytes()
    report = recover_bag(bag)
    assert report.out == str(bag) and [Path(b).name for b in report.backups] == ["bag_0.mcap.bak",
                                                                                 "metadata.yaml.bak"]
    assert (bag / "bag_0.mcap.bak").read_bytes() == damaged and (bag / "metadata.yaml.bak").read_bytes() == old_meta
    assert "bag_0.mcap.bak" in str(report)
    assert sum(1 for _ in read_bag(bag)) == 1700
    assert recover_bag(bag).already_complete and not (bag / "bag_0.mcap.bak.1").exists()
    # damaged again: a second backup, the first one kept
    data = bytearray((bag / "bag_0.mcap").read_bytes())
    data[layout.chunks[0].data_start + 3] ^= 0xFF
    (bag / "bag_0.mcap").write_bytes(bytes(data))
    report = recover_bag(bag)
    assert (bag / "bag_0.mcap.bak.1").read_bytes() == bytes(data)
    assert (bag / "bag_0.mcap.bak").read_bytes() == damaged
    assert report.message_count == 1400
    # a bag writer may replace the directory later: backups count as bag files
    BagWriter(bag, overwrite=True).close()


# ---------------------------------------------------------------------------------------------
# Full disks
# ---------------------------------------------------------------------------------------------

class SmallDisk:
    """A directory that fills up at ``size`` bytes: a tmpfs mount as root (ENOSPC), else the
    process's RLIMIT_FSIZE (one file cannot grow past the limit: EFBIG)."""

    def __init__(self, path: Path, size: int):
        self.path = path
        self.size = size
        self.kind = ""
        self._filler: Optional[Path] = None
        self._rlimit = resource.getrlimit(resource.RLIMIT_FSIZE)

    def __enter__(self) -> "SmallDisk":
        self.path.mkdir(parents=True)
        mounted = os.geteuid() == 0 and shutil.which("mount") is not None and subprocess.run(
            ["mount", "-t", "tmpfs", "-o", f"size={self.size}", "tmpfs", str(self.path)],
            capture_output=True).returncode == 0
        self.kind = "tmpfs" if mounted else "rlimit"
        return self

    @property
    def error(self) -> str:
        return "no space left on device (ENOSPC)" if self.kind == "tmpfs" else "File too large"

    def limit(self, size: int) -> None:
        """rlimit: files (of this process and the children it starts now) stop growing at ``size``."""
        if self.kind == "rlimit":
            resource.setrlimit(resource.RLIMIT_FSIZE, (size, self._rlimit[1]))

    def fill(self, pid: int = 0) -> None:
        """No more room, from now on (rlimit: for process ``pid``, default this one)."""
        if self.kind == "tmpfs":
            self._filler = self.path / "filler"
            with open(self._filler, "wb", buffering=0) as f:
                for block in (1 << 16, 1 << 12, 1):
                    try:
                        while True:
                            f.write(b"\0" * block)
                    except OSError as exc:
                        assert exc.errno == errno.ENOSPC
        else:
            resource.prlimit(pid, resource.RLIMIT_FSIZE, (1, self._rlimit[1]))

    def unlimit(self) -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, self._rlimit)

    def free(self) -> None:
        """Room again."""
        if self._filler is not None:
            self._filler.unlink()
            self._filler = None
        self.unlimit()

    def __exit__(self, *exc) -> None:
        self.free()
        if self.kind == "tmpfs":
            subprocess.run(["umount", "-l", str(self.path)], check=True)


def test_recover_on_a_full_disk_changes_nothing(layout, tmp_path):
    with SmallDisk(tmp_path / "disk", 2 << 20) as disk:
        bag = damaged_copy(layout, disk.path, layout.chunks[1].data_start + 3)
        before = sha(bag)
        disk.fill()
        for out, in_place in ((None, True), (disk.path / "fixed", False)):
            with pytest.raises(BagError, match=re.escape(disk.error)) as exc:
                recover_bag(bag, out=out)
            assert "nothing was" in str(exc.value)
            assert sha(bag) == before                                # byte for byte, no temp files
            assert sorted(p.name for p in disk.path.iterdir()) == ["bag"] + (["filler"] if disk.kind == "tmpfs"
                                                                              else [])
        # the CLI says so in one line and exits 2
        rc, out, err = run_main(["bag", "recover", str(bag), "--in-place"])
        assert rc == 2 and err.count("\n") == 1 and disk.error in err and sha(bag) == before
        disk.free()                                                  # room again: the same call succeeds
        report = recover_bag(bag)
        assert report.message_count == 1700 and len(report.backups) == 2


def test_recover_into_an_unusable_place_changes_nothing(layout, tmp_path):
    bag = damaged_copy(layout, tmp_path, layout.chunks[1].data_start + 3)
    before = sha(bag)
    (tmp_path / "plainfile").write_text("x")
    with pytest.raises(BagError, match="cannot write the repaired bag"):
        recover_bag(bag, out=tmp_path / "plainfile" / "fixed")
    (tmp_path / "taken").mkdir()
    with pytest.raises(BagExistsError, match="exists already"):
        recover_bag(bag, out=tmp_path / "taken")
    assert sha(bag) == before and sorted(p.name for p in tmp_path.iterdir()) == ["bag", "plainfile", "taken"]


def test_writer_on_a_full_disk_leaves_a_recoverable_bag(tmp_path):
    with SmallDisk(tmp_path / "disk", 400 << 10) as disk:
        w = BagWriter(disk.path / "rec", flush_interval_messages=50, custom_data={"run": "full"})
        w.add_topic("/joint_states", "sensor_msgs/msg/JointState")
        from rclpy.serialization import serialize_message
        disk.limit(300 << 10)
        k = 0
        with pytest.raises(BagWriteError, match=re.escape(disk.error)) as exc:
            while k < 100_000:
                w.write("/joint_states", k * 1_000_000, serialize_message(make_msg("/joint_states", k)))
                k += 1
        on_disk = w.messages_on_disk
        assert on_disk > 0 and on_disk % 50 == 0 and f"the {on_disk} messages already on disk" in str(exc.value)
        disk.fill()                                                   # the summary does not fit either
        with pytest.raises(BagWriteError, match="bag recover"):
            w.close()
        assert not (disk.path / "rec" / "metadata.yaml").exists()
        disk.free()
        report = recover_bag(disk.path / "rec", out=tmp_path / "fixed")
        got = [(t, d) for _topic, t, d in mcap_messages(tmp_path / "fixed" / "fixed_0.mcap")]
        from rclpy.serialization import deserialize_message
        from sensor_msgs.msg import JointState
        assert [(t, deserialize_message(d, JointState)) for t, d in got] == \
            [(i * 1_000_000, make_msg("/joint_states", i)) for i in range(on_disk)]
        assert report.message_count == on_disk
        assert bag_summary(tmp_path / "fixed").custom_data == {"run": "full"}


FILL_TOPIC = "/eps_sim_fault/fill"


class Recorder:
    """The recorder node as its own process, recording FILL_TOPIC (~8 KB messages) into ``bag``."""

    def __init__(self, ros_context, ros_node, disk: SmallDisk, *, flush_messages: int, child_limit: int):
        from sensor_msgs.msg import JointState

        from eps_sim.lockstep import protocol
        from eps_sim.testing.domains import domain_env

        self.bag = disk.path / "bag"
        self.lines: List[str] = []        # its output, through a pipe (no file limit applies to it)
        cmd = [sys.executable, "-m", "eps_sim.recorder.node", "--ros-args",
               "-p", "scenario_file:=scenarios/step_steer.yaml", "-p", f"out:={self.bag}", "-p", "lockstep:=false",
               "-p", f"topics:=['{FILL_TOPIC}']", "-p", f"flush_interval_messages:={flush_messages}",
               "-p", "flush_interval_seconds:=1000.0"]
        disk.limit(child_limit)                                        # (rlimit: the child's limit)
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                     env=domain_env(ros_context.get_domain_id()))
        disk.unlimit()
        self.reader = threading.Thread(target=lambda: self.lines.extend(self.proc.stdout), daemon=True)
        self.reader.start()
        self.pub = ros_node.create_publisher(JointState, FILL_TOPIC, protocol.qos_lockstep_writer())
        self.msg = JointState()
        self.msg.name = ["big"]
        self.msg.position = [float(i) for i in range(1000)]
        self.k = 0

    def publish(self, until, timeout: float = 90.0) -> None:
        """Publish from step 0 once the recorder is matched (no late join: no history replay)."""
        deadline = time.monotonic() + timeout
        while self.pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        while self.proc.poll() is None and not until() and time.monotonic() < deadline:
            self.msg.header.stamp.sec, self.msg.header.stamp.nanosec = divmod(self.k * 1_000_000, 1_000_000_000)
            self.msg.position[0] = float(self.k)
            self.pub.publish(self.msg)
            self.k += 1
            time.sleep(0.002)

    def finish(self) -> Tuple[int, str, List[str]]:
        """(exit status, log, its error lines) once the process ended."""
        try:
            self.proc.wait(timeout=30)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
        self.reader.join(timeout=10)
        text = "".join(self.lines)
        return self.proc.returncode, text, [line for line in text.splitlines() if " error: " in line]


def readable(bag: Path, where: Path) -> Path:
    """The MCAP file of ``bag`` if it is intact (closing finalized it), else of what `bag recover`
    makes of it in ``where``."""
    try:
        bag_summary(bag)
    except BagError:
        recover_bag(bag, out=where)
        bag = where
    return next(bag.glob("*.mcap"))


@pytest.mark.ros
@pytest.mark.slow
def test_recorder_on_a_full_disk_exits_with_one_line_and_leaves_a_recoverable_bag(ros_context, ros_node,
                                                                                   tmp_path):
    """The disk fills while chunks are written: one error line, exit 2, and the chunks on disk
    are a bag (closing finalized it, or `bag recover` rebuilds it)."""
    with SmallDisk(tmp_path / "disk", 512 << 10) as disk:
        rec = Recorder(ros_context, ros_node, disk, flush_messages=20, child_limit=400 << 10)
        rec.publish(until=lambda: False)
        rc, log, errors = rec.finish()
        assert rc == 2 and "Traceback" not in log and len(errors) == 1, log
        assert disk.error in errors[0] and "bag write failed" in errors[0] and "bag recover" in errors[0]
        on_disk = int(re.search(r"the (\d+) messages already on disk", errors[0]).group(1))
        assert on_disk > 0 and on_disk % 20 == 0
        stamps = [t for _topic, t, _d in mcap_messages(readable(rec.bag, tmp_path / "fixed"))]
        assert len(stamps) == on_disk
        assert sorted(stamps) == list(range(min(stamps), min(stamps) + on_disk * 1_000_000, 1_000_000))   # no gap


@pytest.mark.ros
@pytest.mark.slow
def test_recorder_whose_disk_fills_before_it_closes_says_the_bag_is_not_finalized(ros_context, ros_node,
                                                                                 tmp_path):
    """Everything is still in the open chunk when the disk fills; SIGINT: closing cannot write it
    (one line, exit 2, not 0), and what is on disk is still a valid, empty bag after recovery."""
    import signal
    with SmallDisk(tmp_path / "disk", 1 << 20) as disk:
        rec = Recorder(ros_context, ros_node, disk, flush_messages=100_000, child_limit=1 << 20)
        rec.publish(until=lambda: rec.k >= 50)                       # ~400 KB: all in the open chunk
        time.sleep(1.0)
        disk.fill(pid=rec.proc.pid)
        rec.proc.send_signal(signal.SIGINT)
        rc, log, errors = rec.finish()
        assert rc == 2 and "Traceback" not in log and len(errors) == 1, log
        assert "bag not finalized" in errors[0] and disk.error in errors[0] and "bag recover" in errors[0]
        assert "0 messages are on disk, 50 could not be written" in errors[0]
        disk.free()
        assert mcap_messages(readable(rec.bag, tmp_path / "fixed")) == []
        assert bag_summary(tmp_path / "fixed").topics[0].name == FILL_TOPIC


@pytest.mark.ros
@pytest.mark.slow
def test_a_run_whose_bag_cannot_grow_names_the_recorder_and_the_bag_is_recoverable(tmp_path):
    """`eps-sim run` end to end.  Not a tmpfs here: the runner refuses an existing OUT/bag (a mount
    point), so the nodes inherit an RLIMIT_FSIZE that only the bag outgrows (the same write-error
    path, EFBIG instead of ENOSPC)."""
    from eps_sim.runner import run_scenario
    from eps_sim.scenario import load_scenario

    from helpers import DATA, isolated_env

    limit = 600 << 10
    saved = resource.getrlimit(resource.RLIMIT_FSIZE)
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, saved[1]))
    try:
        result = run_scenario(load_scenario(DATA / "short_step.yaml"), tmp_path / "run", env=isolated_env(),
                              wall_timeout_s=120, composition="processes")
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, saved)
    assert result.returncode != 0 and "recorder" in result.failed and "node recorder" in result.message
    log = (tmp_path / "run" / "logs" / "recorder.log").read_text()
    errors = [line for line in log.splitlines() if " error: " in line]
    assert len(errors) == 1 and "File too large" in errors[0] and "Traceback" not in log, log
    on_disk = int(re.search(r"the (\d+) messages already on disk", errors[0]).group(1))
    bag = tmp_path / "run" / "bag"
    assert (bag / "bag_0.mcap").stat().st_size <= limit
    per_topic: Dict[str, List[int]] = {}
    stamps = mcap_messages(readable(bag, tmp_path / "fixed"))
    for topic, t, _d in stamps:
        per_topic.setdefault(topic, []).append(t)
    assert len(stamps) == on_disk > 0 and len(per_topic) == 13
    for topic, ts in per_topic.items():                    # every topic from step 0, no gap
        assert ts == [k * 1_000_000 for k in range(len(ts))], topic


# ---------------------------------------------------------------------------------------------
# What users see: bag info, analyze, replay, recover on damaged bags
# ---------------------------------------------------------------------------------------------

def run_main(argv: List[str]) -> Tuple[int, str, str]:
    """``eps-sim ARGV`` in this process: (exit status, stdout, stderr); any exception fails the test."""
    import contextlib
    import io
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = eps_cli.main(argv)
    return rc, out.getvalue(), err.getvalue()


def corrupt_bags(lay: Layout, root: Path) -> Dict[str, Tuple[Path, str]]:
    """name -> (path given to the command, what its one line must say)."""
    bags: Dict[str, Tuple[Path, str]] = {}

    def copy(name: str) -> Path:
        path = root / name
        shutil.copytree(lay.bag, path)
        return path

    def flip(name: str, pos: int, says: str) -> None:
        path = copy(name)
        data = bytearray(lay.data)
        data[pos] ^= 0xFF
        (path / "bag_0.mcap").write_bytes(bytes(data))
        bags[name] = (path, says)

    flip("chunk_payload", lay.chunks[2].data_start + 11, "fails its CRC")
    flip("channel", lay.of(0x04)[0][0] + 20, "damaged")
    flip("schema_length", lay.of(0x03)[1][0] + 1, "damaged")
    flip("message_index", lay.of(0x07)[3][0] + 30, "message indexes")
    flip("statistics", lay.of(0x0B, in_summary=True)[0][0] + 12, "summary section fails its CRC")
    flip("footer", len(lay.data) - 20, "summary section fails its CRC")
    flip("chunk_crc", lay.chunks[0].offset + 9 + 24, "damaged header field")
    cut = copy("truncated")
    (cut / "bag_0.mcap").write_bytes(lay.data[:lay.chunks[4].offset + 999])
    bags["truncated"] = (cut, "truncated")
    nometa = copy("no_metadata")
    (nometa / "metadata.yaml").unlink()
    bags["no_metadata"] = (nometa, "no metadata.yaml")
    garbage = copy("garbage_mcap")
    (garbage / "bag_0.mcap").write_bytes(os.urandom(50_000))
    bags["garbage_mcap"] = (garbage, "not an MCAP file")
    empty = copy("empty_mcap")
    (empty / "bag_0.mcap").write_bytes(b"")
    bags["empty_mcap"] = (empty, "empty file")
    nomcap = copy("no_mcap")
    (nomcap / "bag_0.mcap").unlink()
    bags["no_mcap"] = (nomcap, "is missing")
    badyaml = copy("garbage_metadata")
    (badyaml / "metadata.yaml").write_text("rosbag2_bagfile_information: [unclosed\n")
    bags["garbage_metadata"] = (badyaml, "unreadable")
    count = copy("metadata_count")
    text = (count / "metadata.yaml").read_text()
    (count / "metadata.yaml").write_text(text.replace("message_count: 2000", "message_count: 2001", 1))
    bags["metadata_count"] = (count, "says 2001 messages")
    (root / "empty_dir").mkdir()
    bags["empty_dir"] = (root / "empty_dir", "not a bag")
    (root / "junk.bin").write_bytes(os.urandom(1000))
    bags["garbage_file"] = (root / "junk.bin", "not a bag")
    bags["missing"] = (root / "nope", "no such")
    return bags


def test_info_analyze_and_replay_on_any_damaged_bag_say_one_line_and_exit_2(layout, tmp_path):
    bags = corrupt_bags(layout, tmp_path / "bags")
    tried = 0
    for name, (path, says) in bags.items():
        for argv in (["bag", "info", str(path)], ["analyze", str(path), "--out", str(tmp_path / "a" / name)],
                     ["replay", str(path)]):
            rc, out, err = run_main(argv)
            tried += 1
            assert rc == 2 and out == "", (name, argv[0], rc, out, err)
            assert err.count("\n") == 1 and err.endswith("\n") and "Traceback" not in err, (name, err)
            assert says in err and (str(path) in err or path.name in err), (name, argv[0], err)
    assert tried == 3 * len(bags) == 3 * 17
    assert not (tmp_path / "a").exists()                              # analyze wrote nothing
    # the intact bag passes all of it (the checks can fail only on damage)
    rc, out, _ = run_main(["bag", "info", str(layout.bag)])
    assert rc == 0 and "Messages:          2000" in out


def test_cli_processes_on_a_damaged_bag_print_one_line(layout, tmp_path):
    """The same as real processes (console entry point, stderr, exit status)."""
    bag = damaged_copy(layout, tmp_path, layout.chunks[1].data_start + 5)
    for argv in (["bag", "info", str(bag)], ["analyze", str(bag), "--out", str(tmp_path / "a")],
                 ["replay", str(bag)]):
        p = run_python_m("eps_sim.cli", *argv, timeout=120)
        assert p.returncode == 2 and "Traceback" not in p.stderr and len(p.stderr.splitlines()) == 1, p.stderr
        assert "fails its CRC" in p.stderr and str(bag) in p.stderr


def test_bag_recover_cli_writes_beside_by_default_and_exits_1_on_loss(layout, tmp_path):
    bag = damaged_copy(layout, tmp_path, layout.chunks[5].data_start + 9)
    before = sha(bag)
    rc, out, err = run_main(["bag", "recover", str(bag)])
    fixed = default_out(bag)
    assert rc == 1 and err == "" and fixed == tmp_path / "bag_recovered"
    assert f"recovered into {fixed} (the original is unchanged)" in out
    chunk = layout.chunks[5]
    assert f"{chunk.start_ns} ns ({chunk.start_ns / 1e9:.9f} s) to {chunk.end_ns} ns" in out
    assert "300 messages (its message indexes)" in out and "1700 kept, 300 lost" in out
    assert sha(bag) == before and sum(1 for _ in read_bag(fixed)) == 1700
    rc, _out, err = run_main(["bag", "recover", str(bag)])                # the output exists now
    assert rc == 2 and "exists already" in err and err.count("\n") == 1
    rc, out, _ = run_main(["bag", "recover", str(fixed)])                  # intact: nothing to do
    assert rc == 0 and "intact, nothing to recover" in out and not default_out(fixed).exists()
    # a cut-off recording without metadata.yaml, repaired in place
    cut = tmp_path / "cut"
    shutil.copytree(layout.bag, cut)
    (cut / "metadata.yaml").unlink()
    (cut / "bag_0.mcap").write_bytes(layout.data[:-50])
    rc, out, _ = run_main(["bag", "recover", str(cut), "--in-place"])
    assert rc == 0 and "repaired in place (originals kept as bag_0.mcap.bak)" in out
    assert "2000 kept, 0 lost" in out and sum(1 for _ in read_bag(cut)) == 2000
    rc, out, _ = run_main(["bag", "recover", str(cut), "--in-place"])
    assert rc == 0 and "intact" in out
    p = run_python_m("eps_sim.cli", "bag", "recover", "--help", timeout=60)
    assert "DIR_recovered" in p.stdout and "--in-place" in p.stdout and "backup" in p.stdout
