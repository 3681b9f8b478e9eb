"""A small Cyclone DDS wrapper that speaks ROS 2: rosbags messages in, rosbags messages out.

egodist builds every message once, as a rosbags object from :func:`egodist.ros.types.typestore`;
:func:`to_dds` turns it into the Cyclone DDS sample of the same type through the CDR bytes rosbags
writes (so what goes on the wire is the reference serialiser's bytes), and :func:`from_dds` reverses it.

A :class:`Participant` keeps the publishers and subscribers it made (``publishers``, ``subscribers``):
:class:`egodist.ros.graph.GraphAnnouncer` reads their GIDs from there to tell the ROS 2 graph which
node owns them.
"""

from __future__ import annotations

import time
import uuid
from typing import Any

from egodist.ros.names import dds_topic, ros_type_name
from egodist.ros.types import check_distro, idl_type, typestore


def to_dds(msg: Any, ros_type: str | None = None, distro: str = "jazzy") -> Any:
    """The Cyclone DDS sample of a rosbags message (through rosbags' little-endian CDR bytes)."""
    name = ros_type or msg.__msgtype__
    data = typestore(distro).serialize_cdr(msg, name)
    return idl_type(name, distro).deserialize(data)


def from_dds(sample: Any, distro: str = "jazzy") -> Any:
    """The rosbags message of a Cyclone DDS sample made by :func:`egodist.ros.types.idl_type`."""
    from cyclonedds.idl._support import Endianness

    name = ros_type_name(type(sample).__idl_typename__)
    return typestore(distro).deserialize_cdr(sample.serialize(endianness=Endianness.Little), name)


GID_SIZES = {"jazzy": 16, "humble": 24}  # RMW_GID_STORAGE_SIZE: 24 up to Iron, 16 from Jazzy on


def gid_bytes(guid: uuid.UUID, distro: str = "jazzy") -> bytes:
    """The rmw GID of a DDS entity: its 16-byte GUID (prefix and entity id, as on the wire), zero-padded
    to the distro's ``RMW_GID_STORAGE_SIZE`` (what rmw_cyclonedds_cpp copies into ``rmw_gid_t``)."""
    raw = guid.bytes
    return raw + bytes(GID_SIZES[check_distro(distro)] - len(raw))


# Cyclone DDS matches a remote endpoint by its XTypes type information when it has some, asking the remote
# for the TypeObjects of a type that differs from its own. Fast DDS 3 (ROS 2 Kilted's rmw_fastrtps_cpp; vendor
# id 1.15, eProsima) sends type information, and Cyclone DDS rejects its TypeObjects as invalid: nothing but
# the simplest types (std_msgs/String) would match, so a Kilted camera driver's images, egodist's outputs and
# its ROS graph announcement would not cross. Ignoring that vendor's type information makes Cyclone DDS match
# by type name, as ROS 2 does between vendors (rmw_cyclonedds_cpp's and Fast DDS 2's endpoints, Humble and
# Jazzy, carry none). Found with the rclpy peer (tests/test_ros_rclpy.py).
COMPATIBILITY = "<Compatibility><IgnoreTypeInformation>1.15</IgnoreTypeInformation></Compatibility>"


def node_config(user: str | None = None) -> str:
    """The Cyclone DDS configuration of ``egodist ros``: :data:`COMPATIBILITY`, then ``user`` (the
    ``CYCLONEDDS_URI`` a user set: files or XML, comma-separated, as Cyclone DDS reads it; its settings win)."""
    own = f'<CycloneDDS><Domain id="any">{COMPATIBILITY}</Domain></CycloneDDS>'
    return own + ("," + user if user and user.strip() else "")


def loopback_config(allow_multicast: bool = False) -> str:
    """A Cyclone DDS configuration (the XML CYCLONEDDS_URI takes) that keeps DDS on 127.0.0.1 (with
    :data:`COMPATIBILITY`, so that Fast DDS 3 peers match)."""
    multicast = "true" if allow_multicast else "false"
    peers = "" if allow_multicast else '<Peers><Peer address="127.0.0.1"/></Peers>'
    return (
        '<CycloneDDS><Domain id="any"><General>'
        '<Interfaces><NetworkInterface address="127.0.0.1"/></Interfaces>'
        f"<AllowMulticast>{multicast}</AllowMulticast></General>"
        "<Discovery><ParticipantIndex>auto</ParticipantIndex>"
        f"<MaxAutoParticipantIndex>50</MaxAutoParticipantIndex>{peers}</Discovery>"
        f"{COMPATIBILITY}</Domain></CycloneDDS>"
    )


class Publisher:
    def __init__(self, writer: Any, ros_type: str, distro: str, topic: str = ""):
        self.writer, self.ros_type, self.distro, self.topic = writer, ros_type, distro, topic

    @property
    def guid(self) -> uuid.UUID:
        """The DDS GUID of this writer (what other participants discover)."""
        return self.writer.guid

    @property
    def gid(self) -> bytes:
        """The rmw GID of this writer in its distro (16 bytes in Jazzy, 24 in Humble)."""
        return gid_bytes(self.guid, self.distro)

    def publish(self, msg: Any) -> None:
        """Send a rosbags message."""
        self.writer.write(to_dds(msg, self.ros_type, self.distro))

    def matched(self) -> int:
        """How many readers this writer has discovered."""
        return len(self.writer.get_matched_subscriptions())


class Subscriber:
    def __init__(self, reader: Any, ros_type: str, distro: str, topic: str = ""):
        self.reader, self.ros_type, self.distro, self.topic = reader, ros_type, distro, topic

    @property
    def guid(self) -> uuid.UUID:
        """The DDS GUID of this reader."""
        return self.reader.guid

    @property
    def gid(self) -> bytes:
        """The rmw GID of this reader in its distro."""
        return gid_bytes(self.guid, self.distro)

    def take(self, timeout_s: float = 0.0, n: int = 1) -> list[Any]:
        """Up to ``n`` rosbags messages, waiting at most ``timeout_s`` for the first (never blocking longer)."""
        deadline = time.monotonic() + timeout_s
        while True:
            samples = [s for s in self.reader.take(N=n) if type(s).__name__ != "InvalidSample"]
            if samples or time.monotonic() >= deadline:
                return [from_dds(s, self.distro) for s in samples]
            time.sleep(0.005)

    def matched(self) -> int:
        """How many writers this reader has discovered."""
        return len(self.reader.get_matched_publications())


class Participant:
    """A DDS domain participant with ROS 2 naming: ``publisher("/topic", "pkg/msg/Type", qos)``.

    ``config`` is a Cyclone DDS XML configuration for this domain (e.g. :func:`loopback_config`);
    without it Cyclone reads CYCLONEDDS_URI as usual. ``enclave`` goes into the participant's USER_DATA
    as ``enclave=<enclave>;``, as rmw implementations put it (the ROS 2 graph reads it).
    """

    def __init__(self, domain_id: int = 0, distro: str = "jazzy", config: str | None = None, enclave: str = "/"):
        from cyclonedds.core import Policy
        from cyclonedds.domain import Domain, DomainParticipant
        from cyclonedds.qos import Qos

        self.distro = check_distro(distro)
        self.domain_id = domain_id
        self._domain = Domain(domain_id, config) if config is not None else None
        self.participant = DomainParticipant(domain_id, qos=Qos(Policy.Userdata(f"enclave={enclave};".encode())))
        self._topics: dict[str, Any] = {}
        self.publishers: list[Publisher] = []
        self.subscribers: list[Subscriber] = []

    @property
    def guid(self) -> uuid.UUID:
        """The DDS GUID of this participant."""
        return self.participant.guid

    @property
    def gid(self) -> bytes:
        """The rmw GID of this participant in its distro."""
        return gid_bytes(self.guid, self.distro)

    def raw_topic(self, dds_name: str, ros_type: str) -> Any:
        """The Cyclone DDS topic ``dds_name`` as is (no ``rt`` prefix: e.g. ``ros_discovery_info``)."""
        from cyclonedds.topic import Topic

        if dds_name not in self._topics:
            self._topics[dds_name] = Topic(self.participant, dds_name, idl_type(ros_type, self.distro))
        return self._topics[dds_name]

    def _topic(self, topic: str, ros_type: str) -> Any:
        return self.raw_topic(dds_topic(topic), ros_type)

    def publisher(self, topic: str, ros_type: str, qos: Any = None) -> Publisher:
        from cyclonedds.pub import DataWriter

        from egodist.ros.qos import default_qos

        writer = DataWriter(self.participant, self._topic(topic, ros_type), qos=qos or default_qos())
        pub = Publisher(writer, ros_type, self.distro, topic)
        self.publishers.append(pub)
        return pub

    def subscriber(self, topic: str, ros_type: str, qos: Any = None) -> Subscriber:
        from cyclonedds.sub import DataReader

        from egodist.ros.qos import default_qos

        reader = DataReader(self.participant, self._topic(topic, ros_type), qos=qos or default_qos())
        sub = Subscriber(reader, ros_type, self.distro, topic)
        self.subscribers.append(sub)
        return sub
