"""Write ROS 2 messages (CDR) into an MCAP file, as rosbag2 does.

Each topic's channel carries the ``offered_qos_profiles`` metadata the MCAP
``ros2`` profile requires (rosbag2's YAML, its numeric form, which every
distribution reads): reliable, volatile, keep last 10; latched topics
(``/tf_static``, ``/robot_description``) transient local, keep last 1, so that
``ros2 bag play`` offers them to late subscribers. Messages are plain dicts
shaped like the ROS message (arrays as lists), serialized by
``mcap-ros2-support``; chunks are zstd-compressed.
"""

from __future__ import annotations

from typing import IO

from paddlecatch.exceptions import MissingDependency
from paddlecatch.export.ros2_msgdefs import schema_text

INSTALL = "pip install 'paddlecatch[ros]'"
_VOLATILE, _TRANSIENT_LOCAL = 2, 1  # rmw durability policies
_QOS = """- history: 1
  depth: {depth}
  reliability: 1
  durability: {durability}
  deadline:
    sec: 0
    nsec: 0
  lifespan:
    sec: 0
    nsec: 0
  liveliness: 1
  liveliness_lease_duration:
    sec: 0
    nsec: 0
  avoid_ros_namespace_conventions: false"""


def qos_profile(latched: bool) -> str:
    """rosbag2's ``offered_qos_profiles`` YAML of a topic."""
    if latched:
        return _QOS.format(depth=1, durability=_TRANSIENT_LOCAL)
    return _QOS.format(depth=10, durability=_VOLATILE)


def import_mcap():
    """The ``mcap`` writer module and mcap-ros2-support's CDR encoder factory.

    Raises:
        MissingDependency: either package is not installed.
    """
    try:
        from mcap import writer
    except ImportError:
        raise MissingDependency("mcap", INSTALL) from None
    try:
        from mcap_ros2._dynamic import serialize_dynamic
    except ImportError:
        raise MissingDependency("mcap-ros2-support", INSTALL) from None
    return writer, serialize_dynamic


class Ros2McapWriter:
    """An MCAP stream of ROS 2 topics: :meth:`add_topic`, :meth:`write`, :meth:`finish`."""

    def __init__(self, stream: IO[bytes], library: str = "paddlecatch") -> None:
        writer, self._serialize = import_mcap()
        self._writer = writer.Writer(stream, compression=writer.CompressionType.ZSTD)
        self._writer.start(profile="ros2", library=library)
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, tuple[int, object]] = {}
        self._sequence: dict[str, int] = {}

    def add_topic(self, topic: str, msgtype: str, latched: bool = False) -> None:
        """Register ``topic`` of type ``msgtype`` (``package/msg/Type``)."""
        if msgtype not in self._schemas:
            text = schema_text(msgtype)
            self._schemas[msgtype] = self._writer.register_schema(
                name=msgtype, encoding="ros2msg", data=text.encode())
        encoder = self._serialize(msgtype, schema_text(msgtype))[msgtype]
        channel = self._writer.register_channel(
            topic=topic, message_encoding="cdr", schema_id=self._schemas[msgtype],
            metadata={"offered_qos_profiles": qos_profile(latched)})
        self._channels[topic] = (channel, encoder)
        self._sequence[topic] = 0

    def write(self, topic: str, message: dict, t_ns: int) -> None:
        """Append one message, logged and published at ``t_ns`` [ns]."""
        channel, encoder = self._channels[topic]
        self._writer.add_message(channel_id=channel, log_time=t_ns, publish_time=t_ns,
                                 sequence=self._sequence[topic], data=encoder(message))
        self._sequence[topic] += 1

    def finish(self) -> None:
        """Write the summary (statistics, indexes); the stream is complete after it."""
        self._writer.finish()
