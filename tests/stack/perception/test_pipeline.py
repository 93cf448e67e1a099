"""The perception pipeline on a real MuJoCo world (real ray casting, real rendering),
and its motion compensation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conesim.msgs import Pose2D
from conesim.rng import component_rng
from conesim.stack.perception.config import PerceptionConfig
from conesim.stack.perception.pipeline import PerceptionPipeline, lidar_to_now, pose_at
from sim.sensors.camera import Camera, CameraConfig
from sim.sensors.lidar import LidarConfig, Vlp16
from sim.world import Placement, build_world


def test_cones_detected_and_distractors_rejected():
    cones = [Placement("thesis_cone", 9.0, 0.8), Placement("thesis_cone", 14.0, -1.0)]
    props = [Placement("number_plate", 11.0, -3.0), Placement("orange_bin", 12.0, 3.5)]
    world = build_world(cones, props)
    lidar = Vlp16(world, LidarConfig(), component_rng(0, "lidar"))
    camera = Camera(world, CameraConfig(), component_rng(0, "camera"))
    try:
        pipe = PerceptionPipeline(PerceptionConfig())
        dets = pipe.process(lidar.scan_now(), camera)
    finally:
        camera.close()
    dbg = pipe.last_debug
    assert len(dbg.scores) >= 3  # the cones and at least one distractor were candidates
    got = sorted((round(float(d.xy_base_m[0]), 1), round(float(d.xy_base_m[1]), 1)) for d in dets)
    # base centres in base (the car at the origin): within 5 cm of the truth
    assert len(dets) == 2
    truth = [(9.0, 0.8), (14.0, -1.0)]
    for d, (x, y) in zip(sorted(dets, key=lambda d: d.xy_base_m[0]), truth, strict=True):
        assert math.hypot(d.xy_base_m[0] - x, d.xy_base_m[1] - y) < 0.05, got


def test_pose_at_interpolates_position_and_wrapped_yaw():
    times = np.array([0.0, 1.0])
    poses = np.array([[0.0, 0.0, 3.0], [2.0, 4.0, -3.0]])  # yaw crosses +-pi
    p = pose_at(0.5, times, poses)
    # yaw: 3.0 + 0.5 * wrap(-6.0) = 3.0 + 0.5 * 0.2832 = 3.1416
    assert (p.x_m, p.y_m) == (1.0, 2.0)
    assert p.yaw_rad == pytest.approx(3.0 + 0.5 * (2 * math.pi - 6))
    assert pose_at(-1.0, times, poses).x_m == 0.0 and pose_at(9.0, times, poses).x_m == 2.0


def test_lidar_to_now_moves_candidates_with_the_car():
    # A cone 10 m ahead of the lidar (x = 1.1 m in base) seen at t = 0 from x = 0; at
    # t = 0.1 the car is at x = 0.5 and has turned left by 0.1 rad.
    T = np.eye(4)
    T[:3, 3] = (1.1, 0.0, 1.4)
    times = np.array([0.0, 0.1])
    poses = np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.1]])
    now = Pose2D(0.5, 0.0, 0.1, 0.1)
    got = lidar_to_now(np.array([[10.0, 1.0, -1.4]]), np.array([0.0]), times, poses, now, T)
    # map (11.1, 1.0) - (0.5, 0) = (10.6, 1.0) rotated by -0.1 rad, minus the lidar offset
    c, s = math.cos(0.1), math.sin(0.1)
    want = [c * 10.6 + s * 1.0 - 1.1, -s * 10.6 + c * 1.0, -1.4]
    np.testing.assert_allclose(got[0], want, atol=1e-12)
    # seen at t = 0.1 itself: unchanged
    same = lidar_to_now(np.array([[10.0, 1.0, -1.4]]), np.array([0.1]), times, poses, now, T)
    np.testing.assert_allclose(same[0], [10.0, 1.0, -1.4], atol=1e-12)
