"""Fast CDR for the messages a recorder writes every control period.

Building a rosbags message object and serialising it costs ~50-70 us (nested dataclasses,
generic serialiser); ``/odom``, ``/tf``, ``/ground_truth/odom`` and ``/cmd`` are written 50
times a second, so the recorder uses a :class:`CdrTemplate` for them instead: the message
is built and serialised by rosbags once with sentinel values, the sentinels' byte offsets
are found, and each message is that buffer with the new values packed in (~5 us). Tested
byte for byte against rosbags' serialiser.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from typing import Any

from conesim.io import ros


class CdrTemplate:
    """One message type (with fixed strings) whose numeric fields change.

    Args:
        typename: the ROS 2 type.
        build: makes the message from keyword values (one per field).
        fields: ``name -> struct code`` (``d`` float64, ``f`` float32, ``i`` int32,
            ``I`` uint32) of every keyword ``build`` takes.

    Raises:
        ValueError: a sentinel's bytes are not found exactly once (the field does not
            reach the wire as one value).
    """

    def __init__(self, typename: str, build: Callable[..., Any], fields: dict[str, str]) -> None:
        sentinels = {
            name: (0x5EC0_0000 + i if code in "iI" else 1357.0 + 0.015625 * (i + 1))
            for i, (name, code) in enumerate(fields.items())
        }
        data = bytes(ros.typestore().serialize_cdr(build(**sentinels), typename))
        self._template = data
        self._slots: list[tuple[str, int, struct.Struct]] = []
        for name, code in fields.items():
            st = struct.Struct("<" + code)
            needle = st.pack(sentinels[name])
            if data.count(needle) != 1:
                raise ValueError(f"{typename}: field {name} not found once in the template")
            self._slots.append((name, data.index(needle), st))

    def fill(self, **values: float) -> bytes:
        """The serialised message with ``values``."""
        buf = bytearray(self._template)
        for name, off, st in self._slots:
            st.pack_into(buf, off, values[name])
        return bytes(buf)


def _time(sec: int, nanosec: int):
    return ros.T("builtin_interfaces/msg/Time")(sec=sec, nanosec=nanosec)


def _odometry_builder(frame: str, child: str):
    def build(sec, nanosec, x, y, qz, qw, v):
        msg = ros.odometry(0.0, frame, child, x, y, 0.0, v)
        msg.header.stamp = _time(sec, nanosec)
        msg.pose.pose.orientation = ros.T("geometry_msgs/msg/Quaternion")(x=0.0, y=0.0, z=qz, w=qw)
        return msg

    return build


_POSE_FIELDS = {"sec": "i", "nanosec": "I", "x": "d", "y": "d", "qz": "d", "qw": "d"}


def odometry_template(frame: str, child: str) -> CdrTemplate:
    """``nav_msgs/Odometry`` in ``frame`` of ``child``: stamp, x, y, yaw quaternion, speed."""
    return CdrTemplate(
        "nav_msgs/msg/Odometry", _odometry_builder(frame, child), {**_POSE_FIELDS, "v": "d"}
    )


def tf_template(parent: str, child: str) -> CdrTemplate:
    """``tf2_msgs/TFMessage`` with one planar transform ``parent -> child``."""

    def build(sec, nanosec, x, y, qz, qw):
        tf = ros.transform_stamped(0.0, parent, child, ros.pose2d_matrix(x, y, 0.0))
        tf.header.stamp = _time(sec, nanosec)
        tf.transform.rotation = ros.T("geometry_msgs/msg/Quaternion")(x=0.0, y=0.0, z=qz, w=qw)
        return ros.tf_message([tf])

    return CdrTemplate("tf2_msgs/msg/TFMessage", build, _POSE_FIELDS)


def ackermann_template() -> CdrTemplate:
    """``ackermann_msgs/AckermannDriveStamped`` in ``base_link``: steering angle, speed."""

    def build(sec, nanosec, steer, speed):
        msg = ros.ackermann(0.0, steer, speed)
        msg.header.stamp = _time(sec, nanosec)
        return msg

    fields = {"sec": "i", "nanosec": "I", "steer": "f", "speed": "f"}
    return CdrTemplate("ackermann_msgs/msg/AckermannDriveStamped", build, fields)


def pose_values(t_s: float, x_m: float, y_m: float, yaw_rad: float) -> dict[str, float]:
    """The stamp and planar pose keywords of :func:`odometry_template` / :func:`tf_template`."""
    ns = ros.to_ns(t_s)
    qz, qw = ros.yaw_zw(yaw_rad)
    return {
        "sec": ns // 1_000_000_000,
        "nanosec": ns % 1_000_000_000,
        "x": x_m,
        "y": y_m,
        "qz": qz,
        "qw": qw,
    }
