"""A bag laid out as a car's own drivers record it replays through a mapping file.

The recorded slalom_2 run is rewritten with rosbags as a ROS 1 ``.bag`` the way a
Velodyne and a USB camera driver would have recorded it: the cloud on ``/points_raw`` in
frame ``vlp16`` with ``intensity`` uint8, ``ring`` uint16 and no per-point time (point_step
16 with padding), raw ``bgr8`` images on ``/front_cam/image_raw``, ``/tf_static`` holding
only ``base_link -> vlp16`` (the camera's extrinsic is in the mapping file), and the pose
on ``/localization/odom``.
"""

from __future__ import annotations

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.rosbag1 import Writer as Writer1
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from conesim.io import ros
from conesim.io.inputs import TfTree
from conesim.io.mapping import load_topic_map
from conesim.io.reader import replay_bag

ROS1 = get_typestore(Stores.ROS1_NOETIC)
# rosbags' Noetic store has no tf2_msgs
ROS1.register(
    get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage")
)
DRIVER_DTYPE = np.dtype(
    {
        "names": ["x", "y", "z", "intensity", "ring"],
        "formats": ["<f4", "<f4", "<f4", "u1", "<u2"],
        "offsets": [0, 4, 8, 12, 14],
        "itemsize": 16,
    }
)

MAPPING = """
[topics]
cloud = "/points_raw"
image = "/front_cam/image_raw"
camera_info = "/front_cam/camera_info"
pose = "/localization/odom"

[cloud]
ring = "ring"
time = ""

[extrinsics.lidar_from_camera]
matrix = {matrix}
"""


def _header(h, frame: str):
    return ROS1.types["std_msgs/msg/Header"](seq=0, stamp=h.stamp, frame_id=frame)


def _driver_cloud(msg):
    cols = ros.cloud_array(msg, ["x", "y", "z", "intensity", "ring"])
    pts = np.zeros(len(cols["x"]), DRIVER_DTYPE)
    for k in ("x", "y", "z", "ring"):
        pts[k] = cols[k]
    pts["intensity"] = cols["intensity"].astype(np.uint8)
    PF = ROS1.types["sensor_msgs/msg/PointField"]
    fields = [
        PF(name=n, offset=DRIVER_DTYPE.fields[n][1], datatype=d, count=1)
        for n, d in (("x", 7), ("y", 7), ("z", 7), ("intensity", 2), ("ring", 4))
    ]
    return ROS1.types["sensor_msgs/msg/PointCloud2"](
        header=_header(msg.header, "vlp16"),
        height=1,
        width=len(pts),
        fields=fields,
        is_bigendian=False,
        point_step=16,
        row_step=16 * len(pts),
        data=pts.view(np.uint8).reshape(-1),
        is_dense=True,
    )


def _driver_image(msg):
    bgr = np.ascontiguousarray(ros.decode_image(msg)[:, :, ::-1])
    return ROS1.types["sensor_msgs/msg/Image"](
        header=_header(msg.header, "front_cam_optical"),
        height=msg.height,
        width=msg.width,
        encoding="bgr8",
        is_bigendian=0,
        step=3 * msg.width,
        data=bgr.reshape(-1),
    )


def _driver_info(msg):
    return ROS1.types["sensor_msgs/msg/CameraInfo"](
        header=_header(msg.header, "front_cam_optical"),
        height=msg.height,
        width=msg.width,
        distortion_model="plumb_bob",
        D=np.zeros(5),
        K=msg.k,
        R=msg.r,
        P=msg.p,
        binning_x=0,
        binning_y=0,
        roi=ROS1.types["sensor_msgs/msg/RegionOfInterest"](
            x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
        ),
    )


def _driver_odom(msg):
    O = ROS1.types["nav_msgs/msg/Odometry"]
    return O(
        header=_header(msg.header, "odom"),
        child_frame_id="base_link",
        pose=msg.pose,
        twist=msg.twist,
    )


def _driver_tf(msg):
    keep = [t for t in msg.transforms if t.child_frame_id == "velodyne"]
    T = ROS1.types
    tfs = [
        T["geometry_msgs/msg/TransformStamped"](
            header=_header(t.header, "base_link"), child_frame_id="vlp16", transform=t.transform
        )
        for t in keep
    ]
    return T["tf2_msgs/msg/TFMessage"](transforms=tfs)


def write_driver_bag(src, dst) -> np.ndarray:
    """Rewrites ``src`` as a driver-layout ROS 1 bag; returns ``T_lidar_from_camera``."""
    convert = {
        "/velodyne_points": ("/points_raw", "sensor_msgs/msg/PointCloud2", _driver_cloud),
        "/camera/image_raw": ("/front_cam/image_raw", "sensor_msgs/msg/Image", _driver_image),
        "/camera/camera_info": (
            "/front_cam/camera_info",
            "sensor_msgs/msg/CameraInfo",
            _driver_info,
        ),
        "/ground_truth/odom": ("/localization/odom", "nav_msgs/msg/Odometry", _driver_odom),
        "/tf_static": ("/tf_static", "tf2_msgs/msg/TFMessage", _driver_tf),
    }
    tree = TfTree()
    with AnyReader([src]) as reader, Writer1(dst) as writer:
        conns = {}
        for c in reader.connections:
            if c.topic in convert:
                topic, typ, _ = convert[c.topic]
                conns[c.topic] = writer.add_connection(topic, typ, typestore=ROS1)
        for c, t_ns, raw in reader.messages([c for c in reader.connections if c.topic in conns]):
            msg = reader.deserialize(raw, c.msgtype)
            if c.topic == "/tf_static":
                tree.add(msg)
            _, typ, fn = convert[c.topic]
            writer.write(conns[c.topic], t_ns, ROS1.serialize_ros1(fn(msg), typ))
    return tree.lookup("velodyne", "camera_optical")


def test_a_driver_layout_ros1_bag_replays_through_a_mapping_file(recorded_run, tmp_path):
    bag = tmp_path / "car.bag"
    T_lidar_from_cam = write_driver_bag(recorded_run.bag, bag)
    mapping_file = tmp_path / "car.toml"
    mapping_file.write_text(MAPPING.replace("{matrix}", repr(T_lidar_from_cam.tolist())))
    res = replay_bag(bag, load_topic_map(mapping_file), None)
    assert res.source["stored_config"] is False  # a driver's bag: the default stack
    assert len(res.scans) == 24 and res.scans_skipped == 0
    assert sum(len(s.detections) for s in res.scans) > 10
    # Without per-point times every point is placed at the scan's first firing: at
    # 3 m/s over a 0.1 s revolution the cones move by at most 0.3 m.
    got = res.autonomy.cone_map.cones_xy_map_m
    assert len(got) == len(recorded_run.map_xy_m) == 2
    np.testing.assert_allclose(got, recorded_run.map_xy_m, atol=0.3)
