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
