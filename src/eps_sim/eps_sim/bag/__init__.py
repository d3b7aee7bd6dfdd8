"""rosbag2 (Jazzy, MCAP storage) bags without ros2cli: write, read, recover, info.

* :class:`BagWriter` (:mod:`.writer`) -- serialized CDR bytes + type name in, a bag that
  ``ros2 bag info/play``, rosbags and the mcap tools read; bounded loss on a crash.
* :func:`recover_bag` (:mod:`.recover`) -- rebuild a valid bag from everything intact in a
  damaged or cut-off one (:mod:`.salvage` checks and scans the MCAP files).
* :func:`read_bag`, :func:`read_messages`, :func:`bag_summary` (:mod:`.reader`).
* :mod:`.qos` -- offered-QoS records; :mod:`.types` -- schema texts and RIHS01 type hashes.
* :func:`add_bag_parser` (:mod:`.cli`) -- ``eps-sim bag recover|info DIR``.

ROS-light: nothing here imports rclpy (rclpy objects are accepted by duck typing).
"""
from .errors import (  # noqa: F401
    BagCorruptError, BagEmptyError, BagError, BagExistsError, BagNotFoundError, BagTruncatedError, BagWriteError,
)
from .qos import DEFAULT_OFFERED, QosProfile, from_rclpy, offered_qos_from_graph  # noqa: F401
from .types import message_definition, message_definition_from_type_sources, type_hash  # noqa: F401
from .metadata import BagMetadata, read_metadata  # noqa: F401
from ._mcap import CHUNK_COMPRESSIONS  # noqa: F401
from .writer import BagWriter  # noqa: F401
from .reader import BagSummary, bag_summary, format_info, read_bag, read_messages  # noqa: F401
from .recover import RecoveryReport, recover_bag  # noqa: F401
from .cli import add_bag_parser  # noqa: F401
