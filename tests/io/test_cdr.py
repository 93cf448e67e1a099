"""The recorder's fast CDR templates write rosbags' bytes exactly."""

from __future__ import annotations

import numpy as np

from conesim.io import cdr, ros


def test_templates_match_rosbags_byte_for_byte():
    ts = ros.typestore()
    odom, tf, ack = (
        cdr.odometry_template("map", "base_link"),
        cdr.tf_template("odom", "base_link"),
        cdr.ackermann_template(),
    )
    rng = np.random.default_rng(1)
    for _ in range(200):
        t_s, x, y, v = rng.uniform(0, 3000), *rng.normal(scale=50, size=2), rng.normal()
        yaw = rng.uniform(-20, 20)  # unwrapped too
        vals = cdr.pose_values(t_s, x, y, yaw)
        ref = ts.serialize_cdr(
            ros.odometry(t_s, "map", "base_link", x, y, yaw, v), "nav_msgs/msg/Odometry"
        )
        assert odom.fill(**vals, v=v) == bytes(ref)
        T = ros.transform_stamped(t_s, "odom", "base_link", ros.pose2d_matrix(x, y, yaw))
        ref = ts.serialize_cdr(ros.tf_message([T]), "tf2_msgs/msg/TFMessage")
        got = ts.deserialize_cdr(tf.fill(**vals), "tf2_msgs/msg/TFMessage").transforms[0]
        np.testing.assert_allclose(
            ros.matrix_from_transform(got.transform), ros.pose2d_matrix(x, y, yaw), atol=1e-12
        )
        assert got.header.stamp == T.header.stamp and got.child_frame_id == "base_link"
        assert len(tf.fill(**vals)) == len(ref)
        ref = ts.serialize_cdr(ros.ackermann(t_s, x, v), "ackermann_msgs/msg/AckermannDriveStamped")
        sec, ns = vals["sec"], vals["nanosec"]
        assert ack.fill(sec=sec, nanosec=ns, steer=x, speed=v) == bytes(ref)


def test_sensor_templates_match_rosbags_byte_for_byte():
    ts = ros.typestore()
    joints, fix = cdr.joint_state_template(), cdr.navsat_template()
    rng = np.random.default_rng(2)
    for _ in range(200):
        t_s, speed, steer = rng.uniform(0, 3000), rng.normal(scale=10), rng.normal(scale=0.4)
        ns = ros.to_ns(t_s)
        got = joints.fill(
            sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000, steer=steer, speed=speed
        )
        ref = ts.serialize_cdr(ros.wheel_odometry(t_s, speed, steer), "sensor_msgs/msg/JointState")
        assert got == bytes(ref)
        x, y, std = *rng.normal(scale=500, size=2), rng.uniform(0.01, 5)
        ref = ts.serialize_cdr(ros.navsat_fix(t_s, x, y, std), "sensor_msgs/msg/NavSatFix")
        assert fix.fill(**cdr.navsat_values(t_s, x, y, std)) == bytes(ref)


def test_cloud_cdr_takes_any_xyz_layout_and_writes_at_an_offset():
    ts = ros.typestore()
    rng = np.random.default_rng(4)
    n = 37
    xyz = rng.normal(scale=20, size=(n, 3)).astype(np.float32)
    inten, ring = rng.integers(0, 256, n).astype(np.uint8), rng.integers(0, 16, n)
    fire_s = 12.5 + np.sort(rng.uniform(0, 0.1, n))
    ref = bytes(
        ts.serialize_cdr(ros.cloud_msg(xyz, inten, ring, fire_s), "sensor_msgs/msg/PointCloud2")
    )
    # float32 C order (copied as bytes), float64, Fortran order, a strided view
    wide = np.zeros((n, 6), np.float32)
    wide[:, ::2] = xyz
    for x in (xyz, xyz.astype(np.float64), np.asfortranarray(xyz), wide[:, ::2]):
        assert cdr.cloud_cdr(x, inten, ring, fire_s) == ref
    assert cdr.cloud_size(n) == len(ref)
    buf = bytearray(b"\xaa" * (len(ref) + 10))
    cdr.cloud_into(buf, 3, xyz, inten, ring, fire_s)
    assert buf[3 : 3 + len(ref)] == ref and buf[:3] == b"\xaa" * 3 and buf[-7:] == b"\xaa" * 7


def test_cone_markers_need_one_class_a_cone():
    import pytest

    with pytest.raises(ValueError, match="2 cones, 1 classes"):
        cdr.cone_markers_cdr(1.0, "map", "map", np.zeros((2, 2)), ["cone"])
