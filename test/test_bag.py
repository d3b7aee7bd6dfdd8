"""The bag library (eps_sim.bag): rosbag2 Jazzy MCAP bags written from CDR bytes, read, recovered.

Expectations come from outside the module under test: the metadata.yaml field list and types are
written here from rosbag2 Jazzy's ``rosbag2_storage/yaml.hpp`` / ``qos.cpp`` (metadata version 9:
QoS policies by name, ``offered_qos_profiles`` a YAML sequence); the schema text rule from
``rosbag2_cpp`` ``LocalMessageDefinitionSource``; the MCAP structure is checked with the ``mcap``
library and the bytes/values with rosbags' AnyReader and rclpy; type hashes are compared with
what rclpy's graph reports for a live publisher.
"""
from __future__ import annotations

import argparse
import errno
import hashlib
import io
import math
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from contextlib import redirect_stdout
from pathlib import Path

import pytest
import yaml

from eps_sim import bag as bagmod
from eps_sim.bag import (BagEmptyError, BagError, BagExistsError, BagNotFoundError, BagTruncatedError,
                         BagWriteError, BagWriter, add_bag_parser, bag_summary, format_info, read_bag,
                         read_messages, recover_bag)
from eps_sim.bag import writer as writer_mod

from helpers import DT, TOPICS, make_msg, write_standard_bag

from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

INF = {"sec": 9223372036, "nsec": 854775807}


@pytest.fixture(scope="module")
def standard_bag(tmp_path_factory):
    path = tmp_path_factory.mktemp("bags") / "run_2024_06_01-12_00_00"
    sent = write_standard_bag(path)
    return path, sent


def mcap_file(path: Path) -> Path:
    (f,) = sorted(path.glob("*.mcap"))
    return f


# ---------------------------------------------------------------------------------------------
# metadata.yaml: every field rosbag2 Jazzy writes, with its type
# ---------------------------------------------------------------------------------------------

# rosbag2_storage/include/rosbag2_storage/yaml.hpp, convert<BagMetadata>::encode (Jazzy, v9)
JAZZY_TOP_LEVEL = ["version", "storage_identifier", "duration", "starting_time", "message_count",
                   "topics_with_message_count", "compression_format", "compression_mode",
                   "relative_file_paths", "files", "custom_data", "ros_distro"]
JAZZY_TOPIC_METADATA = ["name", "type", "serialization_format", "offered_qos_profiles", "type_description_hash"]
# rosbag2_storage/src/rosbag2_storage/qos.cpp, convert<Rosbag2QoS>::encode (version 9 = names)
JAZZY_QOS = {"history": str, "depth": int, "reliability": str, "durability": str, "deadline": dict,
             "lifespan": dict, "liveliness": str, "liveliness_lease_duration": dict,
             "avoid_ros_namespace_conventions": bool}
# rmw_qos_*_policy_to_str (+ "unknown" as rosbag2 writes it)
POLICY_NAMES = {
    "history": {"system_default", "keep_last", "keep_all", "unknown"},
    "reliability": {"system_default", "reliable", "best_effort", "best_available", "unknown"},
    "durability": {"system_default", "transient_local", "volatile", "best_available", "unknown"},
    "liveliness": {"system_default", "automatic", "manual_by_topic", "best_available", "unknown"},
}


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def check_qos_list(profiles):
    assert isinstance(profiles, list) and profiles
    for p in profiles:
        assert list(p) == list(JAZZY_QOS)
        for key, typ in JAZZY_QOS.items():
            assert isinstance(p[key], typ) and (typ is not int or _is_int(p[key])), (key, p[key])
        for key, names in POLICY_NAMES.items():
            assert p[key] in names
        for key in ("deadline", "lifespan", "liveliness_lease_duration"):
            assert set(p[key]) == {"sec", "nsec"} and all(_is_int(v) for v in p[key].values())


def test_metadata_yaml_has_every_jazzy_field_with_its_type(standard_bag):
    path, sent = standard_bag
    doc = yaml.safe_load((path / "metadata.yaml").read_text())
    assert list(doc) == ["rosbag2_bagfile_information"]
    info = doc["rosbag2_bagfile_information"]
    assert list(info) == JAZZY_TOP_LEVEL
    assert info["version"] == 9 and _is_int(info["version"])
    assert info["storage_identifier"] == "mcap"
    assert info["ros_distro"] == "jazzy"
    assert info["compression_format"] == "" and info["compression_mode"] == ""
    n_total = sum(len(v) for v in sent.values())
    first = min(v[0][0] for v in sent.values())
    last = max(v[-1][0] for v in sent.values())
    assert info["message_count"] == n_total and _is_int(info["message_count"])
    assert info["starting_time"] == {"nanoseconds_since_epoch": first}
    assert info["duration"] == {"nanoseconds": last - first}
    (fname,) = info["relative_file_paths"]
    assert fname == f"{path.name}_0.mcap" and (path / fname).is_file()       # rosbag2's file naming
    (finfo,) = info["files"]
    assert list(finfo) == ["path", "starting_time", "duration", "message_count"]
    assert finfo == {"path": fname, "starting_time": {"nanoseconds_since_epoch": first},
                     "duration": {"nanoseconds": last - first}, "message_count": n_total}
    assert info["custom_data"] == {"scenario": "step_steer", "seed": "3", "flag": "true"}
    assert all(isinstance(v, str) for v in info["custom_data"].values())
    topics = info["topics_with_message_count"]
    assert [t["topic_metadata"]["name"] for t in topics] == list(TOPICS)
    for entry in topics:
        assert list(entry) == ["topic_metadata", "message_count"]
        tm = entry["topic_metadata"]
        assert list(tm) == JAZZY_TOPIC_METADATA
        assert tm["type"] == TOPICS[tm["name"]][0]
        assert tm["serialization_format"] == "cdr"
        assert tm["type_description_hash"].startswith("RIHS01_") and len(tm["type_description_hash"]) == 71
        check_qos_list(tm["offered_qos_profiles"])
        assert entry["message_count"] == len(sent[tm["name"]])


def test_custom_data_strings_survive_any_content(tmp_path):
    from rosbags.rosbag2 import Reader

    custom = {"scenario": "timing:\n  dt: 0.001  # s\nname: 'step'\n", "n": "3", "yes": "yes", "null": "~",
              "empty": "", "unicode": "Lenkwinkel δ = 5°", "quote": 'a "b" \\ c', "colon": "a: b"}
    with BagWriter(tmp_path / "b", custom_data=custom) as w:
        w.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        w.write("/clock", 0, serialize_message(make_msg("/clock", 0)))
    info = yaml.safe_load((tmp_path / "b" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["custom_data"] == custom
    assert bag_summary(tmp_path / "b").custom_data == custom
    with Reader(tmp_path / "b") as reader:                            # rosbags (ruamel) agrees
        assert reader.storage.metadata.custom == custom


def test_default_offered_qos_is_what_the_graph_reports_for_a_default_publisher(standard_bag):
    path, _ = standard_bag
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    qos = info["topics_with_message_count"][0]["topic_metadata"]["offered_qos_profiles"]
    assert qos == [{"history": "unknown", "depth": 0, "reliability": "reliable", "durability": "volatile",
                    "deadline": INF, "lifespan": INF, "liveliness": "automatic",
                    "liveliness_lease_duration": INF, "avoid_ros_namespace_conventions": False}]


# ---------------------------------------------------------------------------------------------
# MCAP structure, checked with the mcap library
# ---------------------------------------------------------------------------------------------

def share_text(pkg: str, name: str) -> str:
    for prefix in [*os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep), sys.prefix]:
        p = Path(prefix, "share", pkg, "msg", name + ".msg")
        if prefix and p.is_file():
            return p.read_text()
    pytest.skip(f"{pkg}/msg/{name}.msg not installed")


@pytest.fixture(scope="module")
def mcap_summary(standard_bag):
    """The summary section of the standard bag's MCAP file, as the mcap library reads it."""
    from mcap.reader import make_reader
    with open(mcap_file(standard_bag[0]), "rb") as f:
        return make_reader(f).get_summary()


def test_mcap_profile_is_ros2_and_the_rosbag2_metadata_record_is_there(standard_bag):
    from mcap.reader import make_reader

    path, _sent = standard_bag
    with open(mcap_file(path), "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        assert "serialized_metadata" in meta["rosbag2"]
        ser = yaml.safe_load(meta["rosbag2"]["serialized_metadata"])
        assert ser["version"] == 9 and ser["ros_distro"] == "jazzy"


def test_mcap_schemas_and_channels_carry_the_types_qos_and_type_hashes(mcap_summary):
    summary = mcap_summary
    assert summary is not None
    schemas = {s.name: s for s in summary.schemas.values()}
    assert set(schemas) == {t for t, _ in TOPICS.values()}
    assert all(s.encoding == "ros2msg" for s in schemas.values())
    for ch in summary.channels.values():
        assert ch.message_encoding == "cdr"
        assert summary.schemas[ch.schema_id].name == TOPICS[ch.topic][0]
        assert set(ch.metadata) == {"offered_qos_profiles", "topic_type_hash"}
        check_qos_list(yaml.safe_load(ch.metadata["offered_qos_profiles"]))       # YAML string
        assert ch.metadata["topic_type_hash"].startswith("RIHS01_")


def test_mcap_statistics_and_chunk_indexes_count_what_was_written(standard_bag, mcap_summary):
    _path, sent = standard_bag
    summary = mcap_summary
    st = summary.statistics
    assert st.message_count == sum(len(v) for v in sent.values())
    assert st.channel_count == len(TOPICS) and st.schema_count == len(TOPICS)
    by_topic = {summary.channels[c].topic: n for c, n in st.channel_message_counts.items()}
    assert by_topic == {t: len(v) for t, v in sent.items()}
    assert st.chunk_count == len(summary.chunk_indexes) > 1
    assert st.message_start_time == 0 and st.message_end_time == (len(sent["/clock"]) - 1) * DT
    for ci in summary.chunk_indexes:
        assert ci.message_index_offsets and ci.message_index_length > 0


def test_mcap_records_pass_their_crcs_with_a_message_index_per_chunk(standard_bag, mcap_summary):
    from mcap.records import Chunk, Footer, MessageIndex, Metadata
    from mcap.stream_reader import StreamReader

    path, _sent = standard_bag
    st = mcap_summary.statistics
    kinds = {}
    with open(mcap_file(path), "rb") as f:
        for rec in StreamReader(f, validate_crcs=True, emit_chunks=True).records:
            kinds[type(rec)] = kinds.get(type(rec), 0) + 1
    assert kinds[Chunk] == st.chunk_count
    assert kinds[MessageIndex] >= st.chunk_count
    assert kinds[Footer] == 1 and kinds[Metadata] >= 1


def test_schema_text_follows_rosbag2_local_message_definition_source(standard_bag):
    from mcap.reader import make_reader

    path, _ = standard_bag
    with open(mcap_file(path), "rb") as f:
        schemas = {s.name: s.data.decode() for s in make_reader(f).get_summary().schemas.values()}
    # root .msg verbatim, then "\n" + 80 '=' + "\nMSG: pkg/Type\n" + dependency verbatim
    sep = "\n" + "=" * 80 + "\n"
    assert schemas["rosgraph_msgs/msg/Clock"] == (share_text("rosgraph_msgs", "Clock") + sep
                                                  + "MSG: builtin_interfaces/Time\n"
                                                  + share_text("builtin_interfaces", "Time"))
    assert schemas["geometry_msgs/msg/WrenchStamped"] == (
        share_text("geometry_msgs", "WrenchStamped")
        + sep + "MSG: geometry_msgs/Wrench\n" + share_text("geometry_msgs", "Wrench")
        + sep + "MSG: geometry_msgs/Vector3\n" + share_text("geometry_msgs", "Vector3")
        + sep + "MSG: std_msgs/Header\n" + share_text("std_msgs", "Header")
        + sep + "MSG: builtin_interfaces/Time\n" + share_text("builtin_interfaces", "Time"))
    odom = [line for line in schemas["nav_msgs/msg/Odometry"].splitlines() if line.startswith("MSG: ")]
    assert odom == ["MSG: geometry_msgs/PoseWithCovariance", "MSG: geometry_msgs/Pose", "MSG: geometry_msgs/Point",
                    "MSG: geometry_msgs/Quaternion", "MSG: geometry_msgs/TwistWithCovariance",
                    "MSG: geometry_msgs/Twist", "MSG: geometry_msgs/Vector3", "MSG: std_msgs/Header",
                    "MSG: builtin_interfaces/Time"]
    # and rosbags parses them (its AnyReader registers types from these texts)
    from rosbags.typesys import get_types_from_msg
    for name, text in schemas.items():
        assert name in get_types_from_msg(text, name)


# ---------------------------------------------------------------------------------------------
# Reading back: rosbags AnyReader, mcap, read_bag -- identical bytes, original values
# ---------------------------------------------------------------------------------------------

def assert_same_values(rb, msg, topic):
    """A rosbags-deserialized message equals the rclpy original (field by field)."""
    def stamp(s):
        return (s.sec, s.nanosec)
    if topic == "/clock":
        assert stamp(rb.clock) == stamp(msg.clock)
        return
    assert stamp(rb.header.stamp) == stamp(msg.header.stamp) and rb.header.frame_id == msg.header.frame_id
    if topic == "/joint_states":
        assert rb.name == list(msg.name)
        for f in ("position", "velocity", "effort"):
            assert list(getattr(rb, f)) == list(getattr(msg, f))
    elif topic == "/odom":
        assert rb.child_frame_id == msg.child_frame_id
        assert rb.pose.pose.position.y == msg.pose.pose.position.y
        assert rb.pose.pose.orientation.z == msg.pose.pose.orientation.z
        assert list(rb.pose.covariance) == list(msg.pose.covariance)
        assert list(rb.twist.covariance) == list(msg.twist.covariance)
        assert rb.twist.twist.angular.z == msg.twist.twist.angular.z
    elif topic == "/tyre_fl/wrench":
        assert (rb.wrench.force.x, rb.wrench.force.y, rb.wrench.force.z, rb.wrench.torque.z) == (
            msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z, msg.wrench.torque.z)
    else:
        assert rb.orientation.w == msg.orientation.w and rb.angular_velocity.z == msg.angular_velocity.z
        assert list(rb.orientation_covariance) == list(msg.orientation_covariance)
        assert list(rb.linear_acceleration_covariance) == list(msg.linear_acceleration_covariance)


def test_read_back_with_rosbags_and_mcap_gives_identical_bytes_and_values(standard_bag):
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    path, sent = standard_bag
    expected = {t: [(ts, d) for ts, _m, d in v] for t, v in sent.items()}

    got_rosbags = {t: [] for t in TOPICS}
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == {t: v[0] for t, v in TOPICS.items()}
        assert reader.message_count == sum(len(v) for v in sent.values())
        for conn, ts, raw in reader.messages():
            got_rosbags[conn.topic].append((ts, bytes(raw)))
            k = len(got_rosbags[conn.topic]) - 1
            assert_same_values(reader.deserialize(raw, conn.msgtype), sent[conn.topic][k][1], conn.topic)
    assert got_rosbags == expected

    got_mcap = {t: [] for t in TOPICS}
    with open(mcap_file(path), "rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages(log_time_order=True):
            got_mcap[channel.topic].append((message.log_time, bytes(message.data)))
    assert got_mcap == expected

    got_ours = {t: [] for t in TOPICS}
    for topic, ts, msgtype, data in read_bag(path):
        assert msgtype == TOPICS[topic][0]
        got_ours[topic].append((ts, data))
    assert got_ours == expected
    for topic, v in sent.items():                              # rclpy round trip of the stored bytes
        cls = TOPICS[topic][1]
        assert [deserialize_message(d, cls) for _t, d in got_ours[topic]] == [m for _t, m, _d in v]


def test_read_messages_deserializes_and_filters_topics(standard_bag):
    path, sent = standard_bag
    out = list(read_messages(path, ["/odom", "/clock"]))
    assert {t for t, _ts, _m in out} == {"/odom", "/clock"}
    times = [ts for _t, ts, _m in out]
    assert times == sorted(times)                                      # log-time order
    odom = [m for t, _ts, m in out if t == "/odom"]
    assert len(odom) == len(sent["/odom"])
    for rb, (_ts, msg, _d) in zip(odom, sent["/odom"]):
        assert_same_values(rb, msg, "/odom")


@pytest.mark.ros
def test_type_hashes_equal_what_rclpy_reports_and_offered_qos_from_graph(standard_bag):
    import rclpy
    from eps_sim.testing.harness import isolated_context

    path, _ = standard_bag
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    ours = {t["topic_metadata"]["type"]: t["topic_metadata"]["type_description_hash"]
            for t in info["topics_with_message_count"]}
    with isolated_context() as ctx:
        node = rclpy.create_node("eps_sim_test_bag_hash", context=ctx)
        pubs = {typ: node.create_publisher(cls, f"/eps_sim_test_bag/{cls.__name__.lower()}", 10)
                for typ, cls in TOPICS.values()}
        reported = {}
        deadline = time.monotonic() + 10
        while len(reported) < len(pubs) and time.monotonic() < deadline:
            for typ, pub in pubs.items():
                infos = node.get_publishers_info_by_topic(pub.topic_name)
                if infos:
                    reported[typ] = (str(infos[0].topic_type_hash), bagmod.offered_qos_from_graph(node, pub.topic_name))
            time.sleep(0.05)
        node.destroy_node()
    assert set(reported) == set(ours)
    for typ, (rihs, offered) in reported.items():
        assert rihs == ours[typ] == bagmod.type_hash(typ), typ
        assert offered == (bagmod.DEFAULT_OFFERED,)        # what ros2 bag record would store
    # the MCAP channel metadata carries the same hash
    from mcap.reader import make_reader
    with open(mcap_file(path), "rb") as f:
        s = make_reader(f).get_summary()
        for ch in s.channels.values():
            assert ch.metadata["topic_type_hash"] == ours[s.schemas[ch.schema_id].name]


@pytest.mark.ros
def test_msgdef_of_an_external_type_from_its_publishers_type_description_service():
    """For a type not installed on the recorder's machine: the publisher node's
    ~/get_type_description service (type_sources) gives the same schema text rosbag2 builds
    from the installed .msg files."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from type_description_interfaces.srv import GetTypeDescription
    from eps_sim.testing.harness import isolated_context

    with isolated_context() as ctx:
        talker = rclpy.create_node("eps_sim_test_bag_talker", context=ctx)
        recorder = rclpy.create_node("eps_sim_test_bag_recorder", context=ctx)
        talker.create_publisher(Odometry, "/eps_sim_test_bag/typesrc", 10)
        deadline = time.monotonic() + 10
        infos = []
        while not infos and time.monotonic() < deadline:
            infos = recorder.get_publishers_info_by_topic("/eps_sim_test_bag/typesrc")
            time.sleep(0.05)
        (info,) = infos
        client = recorder.create_client(
            GetTypeDescription, f"{info.node_namespace.rstrip('/')}/{info.node_name}/get_type_description")
        assert client.wait_for_service(timeout_sec=10)
        future = client.call_async(GetTypeDescription.Request(
            type_name=info.topic_type, type_hash=str(info.topic_type_hash), include_type_sources=True))
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(talker)
        ex.add_node(recorder)
        ex.spin_until_future_complete(future, timeout_sec=10)
        response = future.result()
        ex.shutdown()
    assert response is not None and response.successful
    remote = bagmod.message_definition_from_type_sources(info.topic_type, response.type_sources)
    assert remote == bagmod.message_definition("nav_msgs/msg/Odometry")
    assert str(info.topic_type_hash) == bagmod.type_hash("nav_msgs/msg/Odometry")


def test_rclpy_qos_profile_conversion():
    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    q = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=7, reliability=ReliabilityPolicy.BEST_EFFORT,
                   durability=DurabilityPolicy.TRANSIENT_LOCAL, deadline=Duration(seconds=1, nanoseconds=5))
    p = bagmod.from_rclpy(q)
    assert p.to_dict() == {"history": "keep_last", "depth": 7, "reliability": "best_effort",
                           "durability": "transient_local", "deadline": {"sec": 1, "nsec": 5},
                           "lifespan": {"sec": 0, "nsec": 0}, "liveliness": "system_default",
                           "liveliness_lease_duration": {"sec": 0, "nsec": 0},
                           "avoid_ros_namespace_conventions": False}
    assert bagmod.QosProfile.from_dict(p.to_dict()) == p


def test_qos_and_custom_types_given_explicitly(tmp_path):
    from mcap.reader import make_reader
    from rosbags.typesys import get_types_from_msg
    from rosbags.typesys import Stores, get_typestore

    msgdef = "# a custom type\nfloat64 torque  # N m\nuint8 MODE_OFF=0\nuint8 mode\n"
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(msgdef, "eps_msgs/msg/Assist"))
    data = bytes(store.serialize_cdr(store.types["eps_msgs/msg/Assist"](torque=1.5, mode=2), "eps_msgs/msg/Assist"))
    qos = [bagmod.QosProfile(history="keep_last", depth=5, reliability="best_effort", durability="transient_local"),
           {"history": "keep_all", "depth": 0, "reliability": "reliable", "durability": "volatile",
            "deadline": {"sec": 0, "nsec": 0}, "lifespan": INF, "liveliness": "automatic",
            "liveliness_lease_duration": INF, "avoid_ros_namespace_conventions": False}]
    with BagWriter(tmp_path / "b") as w:
        w.add_topic("/assist", "eps_msgs/msg/Assist", msgdef=msgdef, qos=qos)
        w.write("/assist", 5, data)
    info = yaml.safe_load((tmp_path / "b" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    tm = info["topics_with_message_count"][0]["topic_metadata"]
    assert [q["reliability"] for q in tm["offered_qos_profiles"]] == ["best_effort", "reliable"]
    assert tm["offered_qos_profiles"][0]["depth"] == 5
    assert tm["type_description_hash"] == store.hash_rihs01("eps_msgs/msg/Assist")
    with open(mcap_file(tmp_path / "b"), "rb") as f:
        (schema,) = make_reader(f).get_summary().schemas.values()
    assert schema.data.decode() == msgdef and schema.encoding == "ros2msg"
    ((topic, t, m),) = list(read_messages(tmp_path / "b"))
    assert (topic, t, m.torque, m.mode) == ("/assist", 5, 1.5, 2)


def test_serialize_message_padding_is_kept_and_still_readable(tmp_path):
    """rclpy.serialization.serialize_message returns the *estimated* CDR size: a JointState ending
    in empty float64[] arrays carries trailing padding that strict rosbags deserialization rejects.
    The bytes are stored unchanged; read_messages still decodes them."""
    from rosbags.serde import SerdeError
    from rosbags.typesys import Stores, get_typestore

    m = JointState()
    m.name = ["a"]
    m.position = [1.0]
    data = serialize_message(m)
    with pytest.raises(SerdeError, match="CDR message size mismatch"):
        get_typestore(Stores.ROS2_JAZZY).deserialize_cdr(data, "sensor_msgs/msg/JointState")
    with BagWriter(tmp_path / "b") as w:
        w.add_topic("/js", "sensor_msgs/msg/JointState")
        w.write("/js", 1, data)
    ((_, _, _, raw),) = list(read_bag(tmp_path / "b"))
    assert raw == data and deserialize_message(raw, JointState) == m
    ((_, _, rb),) = list(read_messages(tmp_path / "b"))
    assert rb.name == ["a"] and list(rb.position) == [1.0] and len(rb.velocity) == len(rb.effort) == 0


@pytest.mark.parametrize("compression", ["zstd", "lz4"])
def test_compressed_chunks_read_and_recover(tmp_path, compression):
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader

    sent = write_standard_bag(tmp_path / "z", n=100, compression=compression, flush_interval_messages=100)
    expected = sorted((t, ts, d) for t, v in sent.items() for ts, _m, d in v)
    with AnyReader([tmp_path / "z"]) as reader:
        got = [(c.topic, ts, bytes(raw)) for c, ts, raw in reader.messages()]
    assert sorted(got) == expected
    with open(mcap_file(tmp_path / "z"), "rb") as f:
        got = [(c.topic, m.log_time, bytes(m.data)) for _s, c, m in make_reader(f).iter_messages()]
    assert sorted(got) == expected
    assert sorted((t, ts, bytes(d)) for t, ts, _type, d in read_bag(tmp_path / "z")) == expected
    chunks, counts = _chunk_layout(mcap_file(tmp_path / "z"))
    assert all(c.compression == compression and c.compressed_size < c.uncompressed_size for c in chunks)
    with open(mcap_file(tmp_path / "z"), "r+b") as f:                 # tear the last chunk
        f.truncate(chunks[-1].chunk_start_offset + chunks[-1].chunk_length - 10)
    (tmp_path / "z" / "metadata.yaml").unlink()
    assert recover_bag(tmp_path / "z").message_count == len(expected) - counts[-1]
    assert sum(1 for _ in read_bag(tmp_path / "z")) == len(expected) - counts[-1]


# ---------------------------------------------------------------------------------------------
# Safety: overwrite, unwritable directory, full disk
# ---------------------------------------------------------------------------------------------

def test_refuses_to_overwrite_unless_asked(tmp_path):
    path = tmp_path / "b"
    write_standard_bag(path, n=10)
    before = mcap_file(path).read_bytes()
    with pytest.raises(BagExistsError, match="exists already"):
        BagWriter(path)
    assert mcap_file(path).read_bytes() == before                     # untouched
    sent = write_standard_bag(path, n=20, overwrite=True)             # a bag may be replaced
    assert sum(1 for _ in read_bag(path)) == sum(len(v) for v in sent.values())
    # not a bag: never deleted, even with overwrite=True
    other = tmp_path / "notes"
    other.mkdir()
    (other / "thesis.tex").write_text("keep me")
    with pytest.raises(BagExistsError, match="not a bag directory"):
        BagWriter(other, overwrite=True)
    assert (other / "thesis.tex").read_text() == "keep me"
    (tmp_path / "file").write_text("x")
    with pytest.raises(BagExistsError, match="file exists and is not a directory"):
        BagWriter(tmp_path / "file", overwrite=True)


def test_unwritable_directory_raises_bag_write_error(tmp_path):
    (tmp_path / "plainfile").write_text("x")
    with pytest.raises(BagWriteError, match="cannot create bag directory"):
        BagWriter(tmp_path / "plainfile" / "bag")
    # a directory nobody may create one in, root included: sysfs refuses mkdir (EPERM; EROFS where /sys is
    # mounted read-only, as in Docker), so the refusal path runs as root here and in the image too
    with pytest.raises(BagWriteError, match="cannot create bag directory /sys/eps_sim_bag: "
                                            "(Operation not permitted|Read-only file system|Permission denied)"):
        BagWriter(Path("/sys/eps_sim_bag"))
    if os.geteuid() != 0:                                               # root ignores file modes
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        try:
            with pytest.raises(BagWriteError, match="Permission denied"):
                BagWriter(ro / "bag")
        finally:
            ro.chmod(0o700)


class FullDisk:
    """os.write replacement: ``budget`` more bytes fit, then ENOSPC (after a partial write)."""

    def __init__(self, budget: int, persistent: bool):
        self.budget = budget
        self.persistent = persistent
        self.failed = False

    def __call__(self, fd, data):
        if self.failed and not self.persistent:
            return os.write(fd, data)
        if len(data) <= self.budget:
            self.budget -= len(data)
            return os.write(fd, data)
        if self.budget > 0:                              # the kernel writes what fits ...
            n = os.write(fd, bytes(data[:self.budget]))
            self.budget = 0
            return n
        self.failed = True                               # ... and the next write fails
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def _fill_until_full(w: BagWriter):
    k = 0
    with pytest.raises(BagWriteError, match="ENOSPC") as exc:
        while True:
            w.write("/joint_states", k * DT, serialize_message(make_msg("/joint_states", k)))
            k += 1
    return k, exc


@pytest.mark.parametrize("persistent", [False, True], ids=["space-freed", "disk-stays-full"])
def test_full_disk_raises_and_what_was_written_stays_readable(tmp_path, monkeypatch, persistent):
    path = tmp_path / "b"
    w = BagWriter(path, flush_interval_messages=50)
    w.add_topic("/joint_states", "sensor_msgs/msg/JointState")
    monkeypatch.setattr(writer_mod, "_os_write", FullDisk(40_000, persistent))
    k, _ = _fill_until_full(w)
    on_disk = w.messages_on_disk
    assert on_disk > 0 and on_disk % 50 == 0 and k - on_disk < 50 and w.lost_messages == 50
    with pytest.raises(BagWriteError, match="failed earlier"):          # fails fast from now on
        w.write("/joint_states", k * DT, b"\x00\x01\x00\x00")
    if not persistent:
        meta = w.close()                                                 # finalizes what is on disk
        assert meta.message_count == on_disk
    else:
        with pytest.raises(BagWriteError, match="bag recover"):
            w.close()
        monkeypatch.setattr(writer_mod, "_os_write", os.write)          # space freed later
        report = recover_bag(path)
        assert report.message_count == on_disk
    got = [(ts, deserialize_message(d, JointState)) for _t, ts, _ty, d in read_bag(path)]
    assert got == [(i * DT, make_msg("/joint_states", i)) for i in range(on_disk)]


# ---------------------------------------------------------------------------------------------
# Flush policy
# ---------------------------------------------------------------------------------------------

def test_flush_policy_messages_seconds_bytes_and_poll(tmp_path):
    data = serialize_message(make_msg("/clock", 1))
    w = BagWriter(tmp_path / "a", flush_interval_messages=10, flush_interval_seconds=None, chunk_size=1 << 30)
    w.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    for k in range(25):
        w.write("/clock", k, data)
    assert (w.messages_on_disk, w.message_count, w.chunks_written) == (20, 25, 2)
    w.flush()
    assert w.messages_on_disk == 25
    w.close()

    w = BagWriter(tmp_path / "b", flush_interval_messages=10**9, flush_interval_seconds=0.05)
    w.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    w.write("/clock", 0, data)
    assert w.messages_on_disk == 0 and not w.poll()
    time.sleep(0.06)
    assert w.poll() and w.messages_on_disk == 1                      # the timer-driven flush
    w.write("/clock", 1, data)
    time.sleep(0.06)
    w.write("/clock", 2, data)                                       # ... or the next write
    assert w.messages_on_disk == 3
    w.close()

    w = BagWriter(tmp_path / "c", flush_interval_messages=10**9, flush_interval_seconds=None, chunk_size=1000)
    w.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    per = len(data) + 31
    for k in range(100):
        w.write("/clock", k, data)
        assert w.message_count - w.messages_on_disk <= math.ceil(1000 / per)
    w.close()


def test_writer_api_errors(tmp_path):
    w = BagWriter(tmp_path / "b")
    w.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    assert w.add_topic("/clock", "rosgraph_msgs/msg/Clock") == 1                 # idempotent
    with pytest.raises(BagError, match="cannot add it again"):
        w.add_topic("/clock", "std_msgs/msg/String")
    with pytest.raises(BagError, match="add_topic"):
        w.write("/nope", 0, b"\x00\x01\x00\x00")
    with pytest.raises(BagError, match="log time"):
        w.write("/clock", -1, b"\x00\x01\x00\x00")
    with pytest.raises(BagError, match="no message definition"):
        w.add_topic("/x", "no_such_pkg/msg/Nothing")
    with pytest.raises(BagError, match="custom_data"):
        w.set_custom_data("k", 3)
    w.write("/clock", 0, serialize_message(make_msg("/clock", 0)))
    meta = w.close()
    assert w.close() is meta                                                     # idempotent
    with pytest.raises(BagError, match="closed"):
        w.write("/clock", 1, b"")


# ---------------------------------------------------------------------------------------------
# Crash (SIGKILL) and recovery
# ---------------------------------------------------------------------------------------------

CHILD = textwrap.dedent("""
    import sys, time
    from rclpy.serialization import serialize_message
    sys.path.insert(0, {test_dir!r})
    from helpers import TOPICS, DT, make_msg
    from eps_sim.bag import BagWriter
    w = BagWriter(sys.argv[1], flush_interval_messages={flush_n}, flush_interval_seconds=None,
                  chunk_size=1 << 30, custom_data={{"run": "killed"}})
    for topic, (typ, _cls) in TOPICS.items():
        w.add_topic(topic, typ)
    topics = list(TOPICS)
    i = 0
    for k in range(10**6):
        for topic in topics:
            w.write(topic, k * DT, serialize_message(make_msg(topic, k)))
            i += 1
            print(i, w.messages_on_disk, flush=True)
        time.sleep(0.001)
""")


def expected_sequence(n: int):
    """The first n (topic, t, message) the child writes, in write order."""
    out = []
    k = 0
    while len(out) < n:
        for topic in TOPICS:
            out.append((topic, k * DT, make_msg(topic, k)))
        k += 1
    return out[:n]


def test_sigkill_then_recover_loses_at_most_one_chunk(tmp_path):
    from rosbags.highlevel import AnyReader

    flush_n = 60
    path = tmp_path / "killed"
    code = CHILD.format(test_dir=str(Path(__file__).parent), flush_n=flush_n)
    proc = subprocess.Popen([sys.executable, "-c", code, str(path)], stdout=subprocess.PIPE, text=True)
    written = on_disk = 0
    try:
        for line in proc.stdout:
            written, on_disk = map(int, line.split())
            if on_disk >= 4 * flush_n:
                os.kill(proc.pid, signal.SIGKILL)
                break
        else:
            pytest.fail(f"child ended early: rc={proc.wait()}")
        tail = proc.stdout.read().split()          # lines printed before the kill landed
        if len(tail) >= 2:
            written = int(tail[-2])
    finally:
        proc.kill()
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    assert not (path / "metadata.yaml").exists()
    with pytest.raises(BagTruncatedError, match="bag recover"):
        read_bag(path)

    report = recover_bag(path)
    n = report.message_count
    assert not report.already_complete and report.metadata_written
    assert on_disk <= n <= written + 1 and n % flush_n == 0           # whole chunks only
    assert written - n <= flush_n                                      # the documented bound: one chunk
    assert sum(report.messages_per_topic.values()) == n

    # every message up to the lost tail, valid, with its values (compared after deserializing:
    # serialize_message leaves CDR padding bytes uninitialized, so bytes differ run to run)
    got = [(topic, ts, deserialize_message(data, TOPICS[topic][1])) for topic, ts, _typ, data in read_bag(path)]
    assert sorted(got, key=lambda x: (x[1], list(TOPICS).index(x[0]))) == expected_sequence(n)
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert list(info) == JAZZY_TOP_LEVEL and info["message_count"] == n
    assert info["custom_data"] == {"run": "killed"}
    for entry in info["topics_with_message_count"]:
        check_qos_list(entry["topic_metadata"]["offered_qos_profiles"])
        assert entry["topic_metadata"]["type_description_hash"] == bagmod.type_hash(entry["topic_metadata"]["type"])
    with AnyReader([path]) as reader:
        assert reader.message_count == n
        assert sum(1 for _ in reader.messages()) == n
    again = recover_bag(path)
    assert again.already_complete and again.message_count == n


def _chunk_layout(mcap_path: Path):
    from mcap.reader import make_reader
    with open(mcap_path, "rb") as f:
        s = make_reader(f).get_summary()
    chunks = sorted(s.chunk_indexes, key=lambda c: c.chunk_start_offset)
    counts = []
    for c in chunks:
        counts.append(sum(1 for _ in _messages_in_chunk(mcap_path, c)))
    return chunks, counts


def _messages_in_chunk(mcap_path: Path, ci):
    from mcap.exceptions import EndOfFile
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader, breakup_chunk
    with open(mcap_path, "rb") as f:
        f.seek(ci.chunk_start_offset)
        data = f.read(ci.chunk_length)
    recs = []
    try:                                     # the streaming reader stops at the missing footer
        for r in StreamReader(io.BytesIO(data), skip_magic=True, emit_chunks=True).records:
            recs.append(r)
    except EndOfFile:
        pass
    (rec,) = recs
    assert isinstance(rec, Chunk)
    return [r for r in breakup_chunk(rec) if type(r).__name__ == "Message"]


@pytest.mark.parametrize("name", ["in-summary", "before-footer-magic", "in-last-message-index", "in-last-chunk",
                                  "chunk-header-only", "after-data"])
def test_truncated_file_recovers(tmp_path, standard_bag, name):
    src, sent = standard_bag
    total = sum(len(v) for v in sent.values())
    chunks, counts = _chunk_layout(mcap_file(src))
    last = chunks[-1]
    data_end = last.chunk_start_offset + last.chunk_length + last.message_index_length
    size = mcap_file(src).stat().st_size
    cut, n_expected = {
        "in-summary": (size - 100, total),                            # footer/summary torn: nothing lost
        "before-footer-magic": (size - 1, total),
        "in-last-message-index": (last.chunk_start_offset + last.chunk_length + 20, total),
        "in-last-chunk": (last.chunk_start_offset + last.chunk_length // 2, total - counts[-1]),
        "chunk-header-only": (last.chunk_start_offset + 5, total - counts[-1]),
        "after-data": (data_end + 3, total),
    }[name]
    expected_all = sorted((ts, list(TOPICS).index(t), d) for t, v in sent.items() for ts, _m, d in v)
    path = tmp_path / name
    shutil.copytree(src, path)
    for f in path.glob("*.mcap"):
        f.rename(path / f"{name}_0.mcap")                       # keep rosbag2's naming
    meta = path / "metadata.yaml"
    doc = yaml.safe_load(meta.read_text())
    doc["rosbag2_bagfile_information"]["relative_file_paths"] = [f"{name}_0.mcap"]
    doc["rosbag2_bagfile_information"]["files"][0]["path"] = f"{name}_0.mcap"
    meta.write_text(yaml.safe_dump(doc))
    with open(mcap_file(path), "r+b") as f:
        f.truncate(cut)
    with pytest.raises(BagTruncatedError, match="truncated"):
        read_bag(path)
    if name == "in-last-chunk":
        meta.unlink()                                               # crash before metadata.yaml
    report = recover_bag(path)
    assert report.message_count == n_expected, name
    got = sorted((ts, list(TOPICS).index(t), d) for t, ts, _ty, d in read_bag(path))
    assert got == expected_all[:n_expected], name                 # a prefix, bytes intact
    if name == "in-last-message-index":
        assert report.files[0].regenerated_message_indexes
    if name == "in-last-chunk":
        assert report.bytes_discarded == cut - last.chunk_start_offset
    info = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
    assert info["message_count"] == n_expected
    assert info["custom_data"] == {"scenario": "step_steer", "seed": "3", "flag": "true"}
    # indexes are complete again: mcap's indexed reader and rosbags both read it
    from mcap.reader import make_reader
    with open(mcap_file(path), "rb") as f:
        s = make_reader(f).get_summary()
        assert s.statistics.message_count == n_expected
        assert all(ci.message_index_length > 0 for ci in s.chunk_indexes)
    h = hashlib.sha256(mcap_file(path).read_bytes()).hexdigest()
    assert recover_bag(path).already_complete                     # idempotent
    assert hashlib.sha256(mcap_file(path).read_bytes()).hexdigest() == h


def test_recover_an_interrupted_recovery_and_a_bag_killed_before_the_first_chunk(tmp_path):
    # killed before any chunk reached the disk: a valid, empty bag with its topics
    w = BagWriter(tmp_path / "early")
    w.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    w.write("/clock", 1, serialize_message(make_msg("/clock", 1)))
    os.close(w._fd)
    w._fd = None                                                        # the process "dies"
    report = recover_bag(tmp_path / "early")
    assert report.message_count == 0 and report.messages_per_topic == {"/clock": 0}
    with pytest.raises(BagEmptyError, match="the bag holds no messages"):
        read_bag(tmp_path / "early")
    assert bag_summary(tmp_path / "early").topics[0].type == "rosgraph_msgs/msg/Clock"

    # a recovery interrupted while writing its tail is recovered again
    path = tmp_path / "twice"
    sent = write_standard_bag(path, n=50)
    total = sum(len(v) for v in sent.values())
    f = mcap_file(path)
    f.write_bytes(f.read_bytes()[:-200])
    (path / "metadata.yaml").unlink()
    assert recover_bag(path).message_count == total
    f.write_bytes(f.read_bytes()[:-150])                 # recovery itself died writing its tail
    (path / "metadata.yaml").unlink()
    assert recover_bag(path).message_count == total
    assert sum(1 for _ in read_bag(path)) == total
    from mcap.reader import make_reader
    with open(f, "rb") as fh:
        names = [m.name for m in make_reader(fh).iter_metadata()]
    assert names.count("rosbag2") == 1                   # the torn tail's record was cut off


# ---------------------------------------------------------------------------------------------
# Reader errors and `bag info`
# ---------------------------------------------------------------------------------------------

def test_reader_errors_are_clear(tmp_path, standard_bag):
    with pytest.raises(BagNotFoundError, match="no such bag directory"):
        read_bag(tmp_path / "missing")
    (tmp_path / "emptydir").mkdir()
    with pytest.raises(BagNotFoundError, match="not a bag"):
        read_bag(tmp_path / "emptydir")
    with BagWriter(tmp_path / "nomsgs") as w:
        w.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    with pytest.raises(BagEmptyError, match="no messages"):
        read_bag(tmp_path / "nomsgs")
    src, _ = standard_bag
    with pytest.raises(BagError, match="no topic"):
        read_bag(src, ["/nope"])
    cut = tmp_path / "cut"
    shutil.copytree(src, cut)
    with open(mcap_file(cut), "r+b") as f:
        f.truncate(1000)
    with pytest.raises(BagTruncatedError, match="eps-sim bag recover"):
        read_bag(cut)
    with pytest.raises(BagTruncatedError, match=r"truncated \(no MCAP footer"):
        bag_summary(cut)
    with pytest.raises(BagNotFoundError, match="no such bag directory"):
        recover_bag(tmp_path / "missing")


def run_cli(argv):
    parser = argparse.ArgumentParser(prog="eps-sim")
    sub = parser.add_subparsers(dest="command", required=True)
    add_bag_parser(sub)
    args = parser.parse_args(argv)
    out = io.StringIO()
    with redirect_stdout(out):
        rc = args.func(args)
    return rc, out.getvalue()


@pytest.fixture
def utc(monkeypatch):
    """ros2 bag info prints local time: pin the zone so the expected dates are fixed."""
    monkeypatch.setenv("TZ", "UTC")
    time.tzset()
    yield
    monkeypatch.undo()
    time.tzset()


def test_bag_info_prints_what_ros2_bag_info_prints(standard_bag, capsys, utc):
    path, sent = standard_bag
    rc, out = run_cli(["bag", "info", str(path)])
    assert rc == 0
    lines = out.splitlines()
    n = len(sent["/clock"])
    assert lines[0] == ""
    assert lines[1] == f"Files:             {path.name}_0.mcap"
    assert lines[2].startswith("Bag size:          ") and lines[2].endswith("KiB")
    assert lines[3:6] == ["Storage id:        mcap", "ROS Distro:        jazzy",
                          f"Duration:          0.{(n - 1):03d}s"]
    assert lines[6].startswith("Start:             Jan  1 1970 ") and lines[6].endswith(" (0.000)")
    assert lines[7].endswith(f".{n - 1:03d} (0.{n - 1:03d})")
    assert lines[8] == f"Messages:          {sum(len(v) for v in sent.values())}"
    topic_lines = [f"Topic: {t} | Type: {typ} | Count: {n} | Serialization Format: cdr"
                   for t, (typ, _c) in TOPICS.items()]
    assert lines[9] == "Topic information: " + topic_lines[0]
    assert lines[10:14] == [" " * 19 + t for t in topic_lines[1:]]
    assert lines[14:] == ["Service:           0", "Service information: "]
    assert format_info(bag_summary(path)) == out

    rc, _ = run_cli(["bag", "info", str(path.parent / "missing")])
    assert rc == 2 and "no such bag directory" in capsys.readouterr().err

