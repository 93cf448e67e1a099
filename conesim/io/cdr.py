"""Fast CDR for the messages a recorder writes every control period.

Building a rosbags message object and serialising it costs ~50-70 us (nested dataclasses,
generic serialiser); ``/odom``, ``/tf``, ``/ground_truth/odom`` and ``/cmd`` are written 50
times a second, so the recorder uses a :class:`CdrTemplate` for them instead: the message
is built and serialised by rosbags once with sentinel values, the sentinels' byte offsets
are found, and each message is that buffer with the new values packed in (~5 us). Tested
byte for byte against rosbags' serialiser.
"""

from __future__ import annotations

import operator
import struct
from collections.abc import Callable
from functools import lru_cache
from typing import Any

import numpy as np

from conesim.io import ros

#: one piece of a :class:`Packer`'s record: constant bytes, or ``(i, code)``: the ``i``-th
#: value, packed with struct code ``code``
Piece = bytes | tuple[int, str]


class Packer:
    """A record of fixed layout (constant bytes and values in between) packed by one
    ``struct`` call: :meth:`pack` / :meth:`pack_into` take the values, in their order,
    as one tuple.

    Args:
        pieces: the record, in wire order (:data:`Piece`); a value may appear more than
            once.
    """

    def __init__(self, pieces: list[Piece]) -> None:
        self.pieces = [p for p in pieces if not isinstance(p, bytes) or p]
        consts = [p for p in self.pieces if isinstance(p, bytes)]
        fmt, where, k = ["<"], [], 0
        for p in self.pieces:
            if isinstance(p, bytes):
                fmt.append(f"{len(p)}s")
                where.append(k)
                k += 1
            else:
                fmt.append(p[1])
                where.append(len(consts) + p[0])
        self.struct = struct.Struct("".join(fmt))
        self.size = self.struct.size
        self.consts = tuple(consts)
        #: ``consts + values`` -> the struct's arguments
        self.get = operator.itemgetter(*where) if len(where) > 1 else lambda t: (t[where[0]],)

    def args(self, values: tuple) -> tuple:
        """The ``struct`` arguments of ``values`` (the constants in between)."""
        return self.get(self.consts + values)

    def pack(self, values: tuple) -> bytes:
        return self.struct.pack(*self.get(self.consts + values))

    def pack_into(self, buf: bytearray, offset: int, values: tuple) -> None:
        self.struct.pack_into(buf, offset, *self.get(self.consts + values))


def shift(pieces: list[Piece], k: int) -> list[Piece]:
    """``pieces`` with every value index moved on by ``k`` (``k`` values in front)."""
    return [p if isinstance(p, bytes) else (p[0] + k, p[1]) for p in pieces]


def _pieces(data: bytes, slots: list[tuple[int, int, str]]) -> list[Piece]:
    """The pieces of ``data`` with ``(value index, offset, code)`` slots packed in."""
    out: list[Piece] = []
    pos = 0
    for i, off, code in sorted(slots, key=lambda s: s[1]):
        if off < pos:
            raise ValueError("overlapping fields")
        out.append(data[pos:off])
        out.append((i, code))
        pos = off + struct.calcsize("<" + code)
    out.append(data[pos:])
    return out


class CdrTemplate:
    """One message type (with fixed strings) whose numeric fields change.

    Args:
        typename: the ROS 2 type.
        build: makes the message from keyword values (one per field).
        fields: ``name -> struct code`` (``d`` float64, ``f`` float32, ``i`` int32,
            ``I`` uint32) of every keyword ``build`` takes.
        times: how often a field's value is in the message, where not once.

    Raises:
        ValueError: a sentinel's bytes are not found exactly ``times`` (1) times (the
            field does not reach the wire as that many values).
    """

    def __init__(
        self,
        typename: str,
        build: Callable[..., Any],
        fields: dict[str, str],
        times: dict[str, int] | None = None,
    ) -> None:
        sentinels = _sentinels(fields, 0)
        data = bytes(ros.typestore().serialize_cdr(build(**sentinels), typename))
        self._template = data
        self.fields = list(fields)
        slots = []
        for i, (name, code) in enumerate(fields.items()):
            needle = struct.pack("<" + code, sentinels[name])
            want = (times or {}).get(name, 1)
            if data.count(needle) != want:
                raise ValueError(f"{typename}: field {name} not found {want} times in the template")
            off = -1
            for _ in range(want):
                off = data.index(needle, off + 1)
                slots.append((i, off, code))
        #: the message as pieces: its values are the fields, in ``fields``' order
        self.pieces = _pieces(data, slots)
        self.packer = Packer(self.pieces)
        self.size = len(data)

    def fill(self, **values: float) -> bytes:
        """The serialised message with ``values``."""
        return self.packer.pack(tuple(values[name] for name in self.fields))

    def pack(self, *values: float) -> bytes:
        """The serialised message with the fields' ``values``, in ``fields``' order."""
        return self.packer.pack(values)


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


def joint_state_template() -> CdrTemplate:
    """``sensor_msgs/JointState`` of :func:`conesim.io.ros.wheel_odometry`: stamp,
    steering angle, wheel speed."""

    def build(sec, nanosec, steer, speed):
        msg = ros.wheel_odometry(0.0, speed, steer)
        msg.header.stamp = _time(sec, nanosec)
        return msg

    fields = {"sec": "i", "nanosec": "I", "steer": "d", "speed": "d"}
    return CdrTemplate("sensor_msgs/msg/JointState", build, fields)


def navsat_template(frame_id: str = "gnss") -> CdrTemplate:
    """``sensor_msgs/NavSatFix`` of :func:`conesim.io.ros.navsat_fix` (values:
    :func:`navsat_values`)."""

    def build(sec, nanosec, lat, lon, var_xy, var_z):
        msg = ros.navsat_fix(0.0, 0.0, 0.0, 1.0, frame_id)
        msg.header.stamp = _time(sec, nanosec)
        msg.latitude, msg.longitude = lat, lon
        msg.position_covariance = np.diag([var_xy, var_xy, var_z]).reshape(9)
        return msg

    fields = {"sec": "i", "nanosec": "I", "lat": "d", "lon": "d", "var_xy": "d", "var_z": "d"}
    return CdrTemplate("sensor_msgs/msg/NavSatFix", build, fields, times={"var_xy": 2})


def navsat_values(t_s: float, x_m: float, y_m: float, std_m: float) -> dict[str, float]:
    """The keywords of :func:`navsat_template` for a fix at ``x_m, y_m`` (``map``)."""
    sec, nanosec = ros.sec_nanosec(t_s)
    lat, lon = ros.xy_to_latlon(x_m, y_m)
    return {
        "sec": sec,
        "nanosec": nanosec,
        "lat": lat,
        "lon": lon,
        "var_xy": std_m**2,
        "var_z": (2.0 * std_m) ** 2,
    }


@lru_cache(maxsize=4)
def _cloud_template(frame_id: str) -> CdrTemplate:
    def build(sec, nanosec, width, row_step):
        msg = ros.cloud_msg(np.zeros((0, 3), np.float32), [], [], [], frame_id)
        msg.header.stamp = _time(sec, nanosec)
        msg.width, msg.row_step = width, row_step
        return msg

    fields = {"sec": "i", "nanosec": "I", "width": "I", "row_step": "I"}
    tpl = CdrTemplate("sensor_msgs/msg/PointCloud2", build, fields)
    tail = tpl.pieces[-1]
    assert isinstance(tail, bytes) and tail.endswith(b"\0\0\0\0\x01"), (
        "PointCloud2 no longer ends in data, is_dense"
    )
    return tpl


def cloud_size(n: int, frame_id: str = "velodyne") -> int:
    """The bytes of :func:`cloud_cdr` of ``n`` points."""
    return _cloud_template(frame_id).size + n * ros.VELODYNE_DTYPE.itemsize


def cloud_into(
    buf: bytearray, offset: int, xyz_m, intensity, ring, t_s, frame_id: str = "velodyne"
) -> None:
    """:func:`cloud_cdr` written into ``buf[offset : offset + cloud_size(n)]`` (which
    must be there)."""
    t0 = ros.cloud_stamp_s(t_s)
    n = len(xyz_m)
    nbytes = n * ros.VELODYNE_DTYPE.itemsize
    sec, nanosec = ros.sec_nanosec(t0)
    tpl = _cloud_template(frame_id)
    # the template of an empty cloud ends in the data's length (uint32 0) and is_dense
    k = tpl.size - 5
    tpl.packer.pack_into(buf, offset, (sec, nanosec, n, nbytes))
    struct.pack_into("<I", buf, offset + k, nbytes)
    pts = np.frombuffer(buf, ros.VELODYNE_DTYPE, count=n, offset=offset + k + 4)
    ros.fill_points(pts, t0, xyz_m, intensity, ring, t_s)
    del pts  # the buffer is exported while a view lives
    buf[offset + k + 4 + nbytes] = 1  # is_dense


def cloud_cdr(
    xyz_m, intensity, ring, t_s, frame_id: str = "velodyne", out: bytearray | None = None
) -> bytearray:
    """:func:`conesim.io.ros.cloud_msg` serialised (the same bytes): the template of an
    empty cloud, whose last fields are the data's length (uint32 0) and ``is_dense``,
    with the points filled in between, in place: into ``out`` (resized; returned) if
    given, else a new buffer."""
    size = cloud_size(len(xyz_m), frame_id)
    if out is None:
        out = bytearray(size)
    elif len(out) > size:
        del out[size:]
    else:
        out.extend(bytes(size - len(out)))
    cloud_into(out, 0, xyz_m, intensity, ring, t_s, frame_id)
    return out


def pose_values(t_s: float, x_m: float, y_m: float, yaw_rad: float) -> dict[str, float]:
    """The stamp and planar pose keywords of :func:`odometry_template` / :func:`tf_template`."""
    sec, nanosec = ros.sec_nanosec(t_s)
    qz, qw = ros.yaw_zw(yaw_rad)
    return {
        "sec": sec,
        "nanosec": nanosec,
        "x": x_m,
        "y": y_m,
        "qz": qz,
        "qw": qw,
    }


# -- messages that end in a sequence ----------------------------------------------------------
#: up to this many elements a sequence is packed element by element, beyond with numpy
ROWS_MAX = 64
_NP_CODES = {"d": "<f8", "f": "<f4", "i": "<i4", "I": "<u4"}


def _sentinels(fields: dict[str, str], start: int) -> dict[str, float]:
    return {
        name: (0x5EC0_0000 + i if code in "iI" else 1357.0 + 0.015625 * (i + 1))
        for i, (name, code) in enumerate(fields.items(), start)
    }


def _slots(data: bytes, fields: dict[str, str], values: dict[str, float], what: str):
    out = []
    for name, code in fields.items():
        needle = struct.pack("<" + code, values[name])
        if data.count(needle) != 1:
            raise ValueError(f"{what}: field {name} not found once in the template")
        out.append((name, data.index(needle), code))
    return out


class CdrSeqTemplate:
    """A message whose last field is a sequence of one element type (fixed strings);
    the message's numeric fields and each element's change.

    The message is serialised by rosbags with sentinel values and 0, 1, ... 11 elements.
    CDR aligns each 8-byte value to its offset, so an element's padding can depend on
    where it starts: after ``lead`` elements (0-2, packed one by one) the elements repeat
    in blocks of ``k`` (1, 2 or 4) whose length keeps the alignment, and the rest are
    one numpy array of blocks with the fields assigned as columns.

    Args:
        typename: the ROS 2 type.
        build: ``build(n, **values)`` makes the message with ``n`` elements, each from
            the element keywords.
        head: ``name -> struct code`` of the message's own keywords.
        element: ``name -> struct code`` of each element's keywords.

    Raises:
        ValueError: the layout does not repeat, or a sentinel is not found exactly once.
    """

    def __init__(
        self,
        typename: str,
        build: Callable[..., Any],
        head: dict[str, str],
        element: dict[str, str],
    ) -> None:
        values = {**_sentinels(head, 0), **_sentinels(element, len(head))}
        ts = ros.typestore()
        data = [bytes(ts.serialize_cdr(build(n, **values), typename)) for n in range(12)]
        prefix = data[0][:-4]
        if data[0][-4:] != struct.pack("<I", 0):
            raise ValueError(f"{typename}: the sequence is not the last field")
        body = [d[len(prefix) + 4 :] for d in data]
        found = next(
            ((a, k) for a in range(3) for k in (1, 2, 4) if _repeats(data, prefix, body, a, k)),
            None,
        )
        if found is None:
            raise ValueError(f"{typename}: the sequence's elements do not repeat byte for byte")
        a, k = found
        self._prefix, self._lead, self._k = prefix, a, k
        self._lead_bytes = body[a]
        #: bytes of the first j (<= lead) elements
        self._lead_ends = [len(body[j]) for j in range(a + 1)]
        self._lead_slots = []
        for j in range(a):
            part = body[j + 1][len(body[j]) :]
            for name, off, code in _slots(part, element, values, typename):
                self._lead_slots.append((j, name, len(body[j]) + off, struct.Struct("<" + code)))
        block = body[a + k][len(body[a]) :]
        self._block = np.frombuffer(block, np.uint8)
        #: byte offset of repeating element j (< k) in a block, and the block's length
        self._offsets = [len(body[a + j]) - len(body[a]) for j in range(k + 1)]
        self._head = [
            (n, off, struct.Struct("<" + c)) for n, off, c in _slots(prefix, head, values, typename)
        ]
        names, formats, offsets = [], [], []
        for j in range(k):
            part = block[self._offsets[j] : self._offsets[j + 1]]
            for name, off, code in _slots(part, element, values, typename):
                names.append(f"{name}{j}")
                formats.append(_NP_CODES[code])
                offsets.append(self._offsets[j] + off)
        self._element = list(element)
        self._dtype = np.dtype(
            {"names": names, "formats": formats, "offsets": offsets, "itemsize": len(block)}
        )
        # fill_rows: the head, and each element by where it falls, packed by struct
        index = {name: i for i, name in enumerate(element)}

        def packer(part: bytes, fields: dict[str, str], idx: dict[str, int]) -> Packer:
            slots = [(idx[n], off, c) for n, off, c in _slots(part, fields, values, typename)]
            return Packer(_pieces(part, slots))

        self._head_packer = packer(prefix, head, {name: i for i, name in enumerate(head)})
        self._row_packers = [
            packer(body[j + 1][len(body[j]) :], element, index) for j in range(a)
        ] + [
            packer(block[self._offsets[j] : self._offsets[j + 1]], element, index) for j in range(k)
        ]

    def fill_rows(self, rows: list[tuple], head: tuple = ()) -> bytes:
        """The serialised message with one element a row: each row the element's values
        in the element keywords' order, ``head`` the message's (the same bytes as
        :meth:`fill`; faster for a few dozen elements, slower for hundreds)."""
        n = len(rows)
        out = [self._head_packer.pack(head), struct.pack("<I", n)]
        pk, a, k = self._row_packers, self._lead, self._k
        for j, row in enumerate(rows[:a]):
            out.append(pk[j].pack(row))
        for j in range(a, n):
            out.append(pk[a + (j - a) % k].pack(rows[j]))
        return b"".join(out)

    def fill(self, n: int, columns: dict[str, Any], **head: float) -> bytes:
        """The serialised message with ``n`` elements: ``columns`` maps each element
        keyword to a scalar or an ``(n,)`` array, ``head`` the message's keywords."""
        buf = bytearray(self._prefix)
        for name, off, st in self._head:
            st.pack_into(buf, off, head[name])
        buf += struct.pack("<I", n)
        a, k = self._lead, self._k
        cols = {name: np.asarray(columns[name]) for name in self._element}
        lead = bytearray(self._lead_bytes)
        for j, name, off, st in self._lead_slots:
            if j < n:
                col = cols[name]
                st.pack_into(lead, off, col.item(j) if col.ndim else col.item())
        if n <= a:  # no more than the irregular lead
            return bytes(buf) + bytes(lead[: self._lead_ends[n]])
        rest = n - a
        raw = np.tile(self._block, -(-rest // k))
        arr = raw.view(self._dtype)
        for name, col in cols.items():
            for j in range(k):
                if col.ndim:
                    part = col[a + j :: k]
                    arr[f"{name}{j}"][: len(part)] = part
                else:
                    arr[f"{name}{j}"] = col
        size = (rest // k) * len(self._block) + self._offsets[rest % k]
        return bytes(buf) + bytes(lead) + raw[:size].tobytes()


def _repeats(data: list[bytes], prefix: bytes, body: list[bytes], a: int, k: int) -> bool:
    """Whether, after ``a`` elements, the elements repeat in blocks of ``k`` for every
    count serialised."""
    if a + 2 * k >= len(data):
        return False
    block = body[a + k][len(body[a]) :]
    if len(block) % 8:
        return False
    offsets = [len(body[a + j]) - len(body[a]) for j in range(k)]
    for n in range(a, len(data)):
        rest = n - a
        size = (rest // k) * len(block) + offsets[rest % k]
        want = body[a] + (block * (rest // k + 1))[:size]
        if data[n] != prefix + struct.pack("<I", n) + want:
            return False
    return True


_STAMP = {"sec": "i", "nanosec": "I"}


@lru_cache(maxsize=8)
def path_template(frame_id: str) -> CdrSeqTemplate:
    """``nav_msgs/Path`` in ``frame_id``: every pose stamped as the path, planar."""
    g = "geometry_msgs/msg/"

    def build(n, sec, nanosec, esec, ensec, x, y, qz, qw):
        msg = ros.path_msg(0.0, frame_id, np.zeros((0, 2)))
        msg.header.stamp = _time(sec, nanosec)
        for _ in range(n):
            pose = ros.T(g + "Pose")(
                position=ros.T(g + "Point")(x=x, y=y, z=0.0),
                orientation=ros.T(g + "Quaternion")(x=0.0, y=0.0, z=qz, w=qw),
            )
            h = ros.T("std_msgs/msg/Header")(stamp=_time(esec, ensec), frame_id=frame_id)
            msg.poses.append(ros.T(g + "PoseStamped")(header=h, pose=pose))
        return msg

    element = {"esec": "i", "ensec": "I", "x": "d", "y": "d", "qz": "d", "qw": "d"}
    return CdrSeqTemplate("nav_msgs/msg/Path", build, _STAMP, element)


def path_bytes(tpl: CdrSeqTemplate, t_s: float, xy_m: np.ndarray) -> bytes:
    """:func:`conesim.io.ros.path_msg` serialised through ``tpl`` (the same bytes)."""
    xy = np.asarray(xy_m, dtype=np.float64).reshape(-1, 2)
    yaw = (
        np.arctan2(np.gradient(xy[:, 1]), np.gradient(xy[:, 0]))
        if len(xy) > 1
        else np.zeros(len(xy))
    )
    q = np.array([ros.yaw_zw(a) for a in yaw.tolist()]).reshape(-1, 2)
    sec, nanosec = ros.sec_nanosec(t_s)
    cols = {
        "esec": sec,
        "ensec": nanosec,
        "x": xy[:, 0],
        "y": xy[:, 1],
        "qz": q[:, 0],
        "qw": q[:, 1],
    }
    return tpl.fill(len(xy), cols, sec=sec, nanosec=nanosec)


@lru_cache(maxsize=16)
def markers_template(frame_id: str, ns: str, diameter_m: float = 0.5) -> CdrSeqTemplate:
    """``visualization_msgs/MarkerArray`` of :func:`conesim.io.ros.cone_markers`."""

    def build(n, esec, ensec, tsec, tnsec, id, action, x, y, r, g, b, a):
        one = ros.cone_markers(0.0, frame_id, ns, np.zeros((1, 2)), ["cone"], diameter_m)
        mk = one.markers[1]
        mk.header.stamp, mk.texture.header.stamp = _time(esec, ensec), _time(tsec, tnsec)
        mk.id, mk.action = id, action
        mk.pose.position.x, mk.pose.position.y = x, y
        mk.color = ros.T("std_msgs/msg/ColorRGBA")(r=r, g=g, b=b, a=a)
        one.markers = [mk] * n
        return one

    element = {
        "esec": "i",
        "ensec": "I",
        "tsec": "i",
        "tnsec": "I",
        "id": "i",
        "action": "i",
        "x": "d",
        "y": "d",
        "r": "f",
        "g": "f",
        "b": "f",
        "a": "f",
    }
    return CdrSeqTemplate("visualization_msgs/msg/MarkerArray", build, {}, element)


def markers_bytes(tpl: CdrSeqTemplate, t_s: float, xy_m: np.ndarray, classes: list[str]) -> bytes:
    """:func:`conesim.io.ros.cone_markers` serialised through ``tpl`` (the same bytes):
    a DELETEALL, then one sphere a cone."""
    M = ros.T("visualization_msgs/msg/Marker")
    xy = np.asarray(xy_m, dtype=np.float64).reshape(-1, 2)
    n = len(xy) + 1
    if len(classes) != len(xy):
        raise ValueError(f"{len(xy)} cones, {len(classes)} classes")
    if n <= ROWS_MAX:  # a few cones: packed one by one (~10x faster than numpy)
        s, ns = ros.sec_nanosec(t_s)
        rows = [(s, ns, s, ns, 0, M.DELETEALL, 0.0, 0.0, *ros.CONE_COLOURS["cone"])]
        colour = ros.CONE_COLOURS
        rows += [
            (s, ns, s, ns, i, M.ADD, x, y, *colour[c])
            for i, ((x, y), c) in enumerate(zip(xy.tolist(), classes, strict=True))
        ]
        return tpl.fill_rows(rows)
    rgba = np.array([ros.CONE_COLOURS["cone"]] + [ros.CONE_COLOURS[c] for c in classes])
    sec, nanosec = ros.sec_nanosec(t_s)
    cols = {
        "esec": sec,
        "ensec": nanosec,
        "tsec": sec,
        "tnsec": nanosec,
        "id": np.r_[0, np.arange(len(xy))],
        "action": np.r_[M.DELETEALL, np.full(len(xy), M.ADD)],
        "x": np.r_[0.0, xy[:, 0]],
        "y": np.r_[0.0, xy[:, 1]],
        **{k: rgba[:, i].reshape(n) for i, k in enumerate("rgba")},
    }
    return tpl.fill(n, cols)


def path_cdr(t_s: float, frame_id: str, xy_m: np.ndarray) -> bytes:
    """:func:`conesim.io.ros.path_msg` serialised (the same bytes, ~20x faster)."""
    return path_bytes(path_template(frame_id), t_s, xy_m)


def cone_markers_cdr(
    t_s: float, frame_id: str, ns: str, xy_m: np.ndarray, classes: list[str]
) -> bytes:
    """:func:`conesim.io.ros.cone_markers` serialised (the same bytes, ~20x faster)."""
    return markers_bytes(markers_template(frame_id, ns), t_s, xy_m, classes)


def fill(tpl: CdrTemplate, values: dict[str, float]) -> bytes:
    """``tpl.fill(**values)`` (a writer-thread job)."""
    return tpl.fill(**values)
