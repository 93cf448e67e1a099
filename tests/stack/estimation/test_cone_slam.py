"""Cone localisation: EKF algebra, association, and the closed loop on a fixed seed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conesim.loop import ClosedLoop
from conesim.msgs import ConeDetection, Pose2D, PoseMeasurement
from conesim.scenario import load_scenario
from conesim.stack.estimation.cone_slam import (
    ConeSlamConfig,
    ConeSlamEstimator,
    associate_nearest,
)


def test_associate_nearest_with_gate() -> None:
    cones = np.array([[10.0, 0.0], [20.0, 1.0]])
    pred = np.array([[10.3, 0.4], [15.0, 0.0], [19.5, 1.0]])
    # 0.5 m from cone 0; 5 m from both (outside a 1 m gate); 0.5 m from cone 1.
    np.testing.assert_array_equal(associate_nearest(pred, cones, 1.0), [0, -1, 1])


def test_landmarks_pull_an_offset_pose_back() -> None:
    """VIO says the car is at (0.5, -0.4, 0.05 rad) but two mapped cones seen from the
    true pose (0, 0, 0) put it back near the truth."""
    cones = np.array([[10.0, 2.0], [15.0, -2.0]])
    est = ConeSlamEstimator(ConeSlamConfig(pos_std_per_sqrt_m=0.3, yaw_std_per_sqrt_m=0.05))
    # Drive 1 m straight along x with the VIO's offset in it: P grows with distance.
    est.on_pose(PoseMeasurement(Pose2D(0.5 - 1.0, -0.4, 0.05), 0.0))
    est.ekf.x[:] = [0.5, -0.4, 0.05]
    est.ekf.P[:] = np.diag([0.25, 0.25, 0.01])
    true = Pose2D(0.0, 0.0, 0.0)
    for k in range(20):
        dets = [
            ConeDetection(xy_base_m=true.transform_to_base(c[None])[0], score=1.0, t_s=0.1 * k)
            for c in cones
        ]
        est.on_detections(dets, cones)
    p = est.pose()
    # Exact detections and an exact map: the error falls from 0.64 m / 0.05 rad to
    # centimetres (the prior's weight shrinks as 1 / (updates + 1)).
    assert math.hypot(p.x_m, p.y_m) < 0.05
    assert abs(p.yaw_rad) < 0.005
    assert est.n_updates == 40


def _final_errors(loop: ClosedLoop) -> tuple[float, float]:
    true = loop.world.vehicle_pose()
    est = loop.autonomy.pose
    vio = loop.estimation_sensors[0].model.estimate  # the drifting input, same run
    e_out = math.hypot(est.x_m - true.x_m, est.y_m - true.y_m)
    e_in = math.hypot(vio[0] - true.x_m, vio[1] - true.y_m)
    return e_in, e_out


def test_cone_slam_reduces_the_final_pose_error_of_its_vio_input() -> None:
    scenario, path = load_scenario("slalom_10_cone_slam")
    loop = ClosedLoop(scenario, path, seed=1)
    result = loop.run(duration_s=20.0)
    e_in, e_out = _final_errors(loop)
    # Seed 1: after 20 s (~85 m) the VIO is metres off; cone localisation keeps the pose
    # within the error the first-mapped cones were placed with (well under a metre here).
    assert e_in > 2.0, e_in
    assert e_out < 0.5 * e_in, (e_in, e_out)
    assert loop.autonomy.estimator.n_updates > 100
    assert result.metrics["cones_hit"] == 0


def test_cone_slam_config_rejects_unknown_odometry() -> None:
    with pytest.raises(ValueError):
        ConeSlamConfig(odometry="wheels")  # type: ignore[arg-type]
