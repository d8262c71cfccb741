"""rosserial (ROS 1) wire format: framing, an incremental decoder, and the AMIR 740 messages.

Frame layout (ROS wiki "rosserial/Overview/Protocol", protocol version 2, ROS Hydro+)::

    0xFF | 0xFE | len_lo len_hi | len_checksum | topic_lo topic_hi | payload | msg_checksum

with ``len_checksum = 255 - ((len_lo + len_hi) % 256)`` and
``msg_checksum = 255 - ((topic_lo + topic_hi + sum(payload)) % 256)``.

Topic ids 0..99 are reserved for the protocol (0 publisher TopicInfo / topic request,
1 subscriber TopicInfo, 10 time sync, 11 TX stop); device topics start at 100, and a
device numbers its publishers and its subscribers separately, so the direction of a frame
tells which table its id belongs to.

Payloads use ROS 1 serialisation, little-endian: ``float32[6]`` is a *fixed-size* array,
so it is written as 24 bytes with no length prefix (variable arrays and strings carry a
uint32 length prefix). Values on this wire keep the firmware's units (mrad, mrad/s);
conversion to radians happens in :mod:`drivers.hardware.arm_link`.

No I/O here: the link feeds bytes in and writes the bytes this module encodes.
"""

from __future__ import annotations

import dataclasses
import hashlib
import struct
from collections.abc import Sequence

SYNC_FLAG = 0xFF
PROTOCOL_VERSION = 0xFE
"""Second header byte of ROS Hydro and later."""
HEADER_SIZE = 7  # sync, version, len(2), len checksum, topic(2)
TRAILER_SIZE = 1

ID_PUBLISHER = 0
ID_SUBSCRIBER = 1
ID_SERVICE_SERVER = 2
ID_SERVICE_CLIENT = 4
ID_PARAMETER_REQUEST = 6
ID_LOG = 7
ID_TIME = 10
ID_TX_STOP = 11
FIRST_USER_TOPIC_ID = 100

DEFAULT_MAX_PAYLOAD = 512
"""Largest payload the decoder accepts, bytes (rosserial_arduino's default buffer size)."""

JOINT_COUNT = 6
"""Channels in jointCmd/jointSensor: J1..J5 and the gripper."""

JOINT_CMD_TOPIC = "/amir/jointCmd"
JOINT_CMD_TYPE = "amir_control/jointCmd"
JOINT_CMD_DEFINITION = "float32[6] vel\nfloat32[6] angle\nuint32 msg_ctr"
JOINT_SENSOR_TOPIC = "/amir/jointSensor"
JOINT_SENSOR_TYPE = "amir_control/jointSensor"
JOINT_SENSOR_DEFINITION = "float32[6] angle\nfloat32[6] vel"

_JOINT_CMD = struct.Struct("<6f6fI")
_JOINT_SENSOR = struct.Struct("<6f6f")
_TIME = struct.Struct("<II")
JOINT_CMD_SIZE = _JOINT_CMD.size
"""Serialised jointCmd payload, bytes (52)."""
JOINT_SENSOR_SIZE = _JOINT_SENSOR.size
"""Serialised jointSensor payload, bytes (48)."""


class RosserialError(ValueError):
    """A payload that does not deserialise as the expected message."""


def ros_md5(definition: str) -> str:
    """ROS 1 md5sum of a message made only of built-in fields and constants.

    genmsg hashes the definition with comments and blank lines removed, one
    ``type name`` per line, constants first, and no trailing newline.
    """
    constants, fields = [], []
    for raw in definition.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        type_, rest = line.split(None, 1)
        if "=" in rest:
            name, value = rest.split("=", 1)
            constants.append(f"{type_} {name.strip()}={value.strip()}")
        else:
            fields.append(f"{type_} {rest.strip()}")
    return hashlib.md5("\n".join(constants + fields).encode()).hexdigest()


JOINT_CMD_MD5 = ros_md5(JOINT_CMD_DEFINITION)
JOINT_SENSOR_MD5 = ros_md5(JOINT_SENSOR_DEFINITION)


@dataclasses.dataclass(frozen=True)
class Frame:
    """One decoded frame: topic id and raw payload bytes."""

    topic_id: int
    payload: bytes


def encode_frame(*, topic_id: int, payload: bytes = b"") -> bytes:
    """Wrap ``payload`` in a rosserial frame for ``topic_id``."""
    if not 0 <= topic_id <= 0xFFFF:
        raise ValueError(f"topic_id must fit in uint16, got {topic_id}")
    if len(payload) > 0xFFFF:
        raise ValueError(f"payload must be at most 65535 bytes, got {len(payload)}")
    length = struct.pack("<H", len(payload))
    topic = struct.pack("<H", topic_id)
    len_checksum = 255 - (sum(length) % 256)
    msg_checksum = 255 - ((sum(topic) + sum(payload)) % 256)
    return (
        bytes((SYNC_FLAG, PROTOCOL_VERSION))
        + length
        + bytes((len_checksum,))
        + topic
        + payload
        + bytes((msg_checksum,))
    )


TOPIC_REQUEST = encode_frame(topic_id=ID_PUBLISHER)
"""What a host sends to ask a device for its TopicInfo list (b'\\xff\\xfe\\x00\\x00\\xff\\x00\\x00\\xff')."""


@dataclasses.dataclass
class DecoderStats:
    """Counters of what the decoder accepted and threw away."""

    frames: int = 0
    garbage_bytes: int = 0
    bad_length_checksum: int = 0
    bad_message_checksum: int = 0
    oversize: int = 0


class FrameDecoder:
    """Incremental decoder: feed any chunking of the byte stream, get whole frames back.

    On any inconsistency (wrong version byte, bad length checksum, oversize length, bad
    message checksum) it drops only the first byte of the candidate frame and scans on, so
    a real frame hidden behind a false header inside garbage is still found.
    """

    def __init__(self, *, max_payload: int = DEFAULT_MAX_PAYLOAD) -> None:
        self.max_payload = max_payload
        self.stats = DecoderStats()
        self._buf = bytearray()

    def reset(self) -> None:
        """Forget any partial frame (after the link flushed its input)."""
        self._buf.clear()

    def feed(self, data: bytes) -> list[Frame]:
        """Append ``data`` and return every frame now complete, in order."""
        self._buf.extend(data)
        frames: list[Frame] = []
        buf = self._buf
        while True:
            start = buf.find(SYNC_FLAG)
            if start < 0:
                self.stats.garbage_bytes += len(buf)
                buf.clear()
                break
            if start:
                self.stats.garbage_bytes += start
                del buf[:start]
            if len(buf) < 2:
                break
            if buf[1] != PROTOCOL_VERSION:
                self._drop_one()
                continue
            if len(buf) < 5:
                break
            length = buf[2] | (buf[3] << 8)
            if (buf[2] + buf[3] + buf[4]) % 256 != 255:
                self.stats.bad_length_checksum += 1
                self._drop_one()
                continue
            if length > self.max_payload:
                self.stats.oversize += 1
                self._drop_one()
                continue
            total = HEADER_SIZE + length + TRAILER_SIZE
            if len(buf) < total:
                break
            body = buf[5:total]  # topic id, payload, checksum
            if sum(body) % 256 != 255:
                self.stats.bad_message_checksum += 1
                self._drop_one()
                continue
            frames.append(Frame(topic_id=buf[5] | (buf[6] << 8), payload=bytes(buf[HEADER_SIZE : total - 1])))
            self.stats.frames += 1
            del buf[:total]
        return frames

    def _drop_one(self) -> None:
        self.stats.garbage_bytes += 1
        del self._buf[:1]


def _pack_string(text: str) -> bytes:
    raw = text.encode("utf-8")
    return struct.pack("<I", len(raw)) + raw


def _unpack_string(data: bytes, offset: int) -> tuple[str, int]:
    if offset + 4 > len(data):
        raise RosserialError("TopicInfo truncated inside a string length")
    (n,) = struct.unpack_from("<I", data, offset)
    offset += 4
    if offset + n > len(data):
        raise RosserialError(f"TopicInfo string of {n} bytes runs past the {len(data)}-byte payload")
    return data[offset : offset + n].decode("utf-8", errors="replace"), offset + n


@dataclasses.dataclass(frozen=True)
class TopicInfo:
    """rosserial_msgs/TopicInfo: how a device announces one of its topics."""

    topic_id: int
    topic_name: str
    message_type: str
    md5sum: str
    buffer_size: int

    def serialize(self) -> bytes:
        """ROS 1 bytes: uint16 id, three length-prefixed strings, int32 buffer size."""
        return (
            struct.pack("<H", self.topic_id)
            + _pack_string(self.topic_name)
            + _pack_string(self.message_type)
            + _pack_string(self.md5sum)
            + struct.pack("<i", self.buffer_size)
        )

    @classmethod
    def deserialize(cls, data: bytes) -> TopicInfo:
        """Inverse of :meth:`serialize`; raises :class:`RosserialError` on a short payload."""
        if len(data) < 2:
            raise RosserialError(f"TopicInfo needs at least 2 bytes, got {len(data)}")
        (topic_id,) = struct.unpack_from("<H", data, 0)
        name, off = _unpack_string(data, 2)
        msg_type, off = _unpack_string(data, off)
        md5, off = _unpack_string(data, off)
        if off + 4 != len(data):
            raise RosserialError(
                f"TopicInfo expected 4 bytes of buffer_size at {off}, payload is {len(data)} bytes"
            )
        (buffer_size,) = struct.unpack_from("<i", data, off)
        return cls(
            topic_id=topic_id, topic_name=name, message_type=msg_type, md5sum=md5, buffer_size=buffer_size
        )


def serialize_time(*, secs: int, nsecs: int) -> bytes:
    """std_msgs/Time payload (uint32 secs, uint32 nsecs) for time sync on topic 10."""
    return _TIME.pack(secs & 0xFFFFFFFF, nsecs)


def deserialize_time(data: bytes) -> tuple[int, int]:
    """(secs, nsecs) of a time payload."""
    if len(data) != _TIME.size:
        raise RosserialError(f"Time expected {_TIME.size} bytes, got {len(data)}")
    secs, nsecs = _TIME.unpack(data)
    return secs, nsecs


def time_payload(seconds: float) -> bytes:
    """Time payload for a time in seconds."""
    secs = int(seconds)
    return serialize_time(secs=secs, nsecs=min(int((seconds - secs) * 1e9), 999_999_999))


def _six(values: Sequence[float], name: str) -> tuple[float, ...]:
    out = tuple(float(v) for v in values)
    if len(out) != JOINT_COUNT:
        raise ValueError(f"{name} needs {JOINT_COUNT} values (J1..J5, gripper), got {len(out)}")
    return out


@dataclasses.dataclass(frozen=True)
class JointCmd:
    """amir_control/jointCmd in firmware units.

    Attributes:
        vel_mradps: Speed per channel towards its target, mrad/s; 0 holds the joint.
        angle_mrad: Target angle per channel, mrad.
        msg_ctr: Sequence counter the firmware uses to detect missed messages.
    """

    vel_mradps: tuple[float, ...]
    angle_mrad: tuple[float, ...]
    msg_ctr: int

    def serialize(self) -> bytes:
        """52 bytes: 6 float32 vel, 6 float32 angle, uint32 counter."""
        return _JOINT_CMD.pack(
            *_six(self.vel_mradps, "vel_mradps"),
            *_six(self.angle_mrad, "angle_mrad"),
            self.msg_ctr & 0xFFFFFFFF,
        )

    @classmethod
    def deserialize(cls, data: bytes) -> JointCmd:
        """Inverse of :meth:`serialize`."""
        if len(data) != _JOINT_CMD.size:
            raise RosserialError(f"jointCmd expected {_JOINT_CMD.size} bytes, got {len(data)}")
        v = _JOINT_CMD.unpack(data)
        return cls(vel_mradps=v[0:6], angle_mrad=v[6:12], msg_ctr=v[12])


@dataclasses.dataclass(frozen=True)
class JointSensor:
    """amir_control/jointSensor in firmware units: angles (mrad) and speeds (mrad/s)."""

    angle_mrad: tuple[float, ...]
    vel_mradps: tuple[float, ...]

    def serialize(self) -> bytes:
        """48 bytes: 6 float32 angle, 6 float32 vel (field order as in the .msg)."""
        return _JOINT_SENSOR.pack(*_six(self.angle_mrad, "angle_mrad"), *_six(self.vel_mradps, "vel_mradps"))

    @classmethod
    def deserialize(cls, data: bytes) -> JointSensor:
        """Inverse of :meth:`serialize`."""
        if len(data) != _JOINT_SENSOR.size:
            raise RosserialError(f"jointSensor expected {_JOINT_SENSOR.size} bytes, got {len(data)}")
        v = _JOINT_SENSOR.unpack(data)
        return cls(angle_mrad=v[0:6], vel_mradps=v[6:12])
