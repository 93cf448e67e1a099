"""Kinematic bicycle: exact arcs on a circle of known radius; encoders on the real car."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conesim.msgs import VehicleCommand, WheelOdometry
from conesim.stack.estimation.bicycle import BicycleConfig, BicycleEstimator, bicycle_step
from conesim.stack.vehicle_model import VehicleModel
from sim.sensors.encoders import EncoderConfig, WheelEncoders
from sim.vehicle import Actuation
from sim.world import build_world

L_M = 2.10


def test_bicycle_drives_a_circle_of_radius_l_over_tan_delta() -> None:
    # delta = 0.2 rad: R = L / tan(0.2) = 2.10 / 0.202710 = 10.35963 m, centre (0, R).
    radius = L_M / math.tan(0.2)
    assert radius == pytest.approx(10.35963, abs=1e-5)
    est = BicycleEstimator(BicycleConfig(), VehicleModel(wheelbase_m=L_M))
    # One lap = 2 pi R = 65.0914 m; at 2 m/s and 50 Hz (0.04 m per message) 1627.3 messages.
    dt, v = 0.02, 2.0
    n = int(2 * math.pi * radius / (v * dt))
    xy = []
    for k in range(1, n + 1):
        est.on_odometry(WheelOdometry(speed_mps=v, steer_rad=0.2, t_s=k * dt))
        xy.append((est.pose().x_m, est.pose().y_m))
    xy = np.array(xy)
    dist_to_centre = np.hypot(xy[:, 0], xy[:, 1] - radius)
    np.testing.assert_allclose(dist_to_centre, radius, atol=1e-9)
    # n = 1627 messages: arc 65.08 m, 0.0114 m short of a lap, so the car is back at the
    # origin within that, heading -0.0114 / R = -0.0011 rad.
    p = est.pose()
    assert math.hypot(p.x_m, p.y_m) < 0.012
    assert p.yaw_rad == pytest.approx(-(2 * math.pi * radius - n * v * dt) / radius, abs=1e-9)


def test_bicycle_step_straight_and_quarter_turn() -> None:
    # Straight: 3 m/s for 2 s from (1, 2) heading +y: (1, 8).
    out = bicycle_step(np.array([1.0, 2.0, math.pi / 2]), 3.0, 0.0, 2.0, L_M)
    np.testing.assert_allclose(out, [1.0, 8.0, math.pi / 2], atol=1e-12)
    # Quarter circle: arc length pi R / 2 with R = L / tan(d) ends at (R, R), yaw pi / 2.
    delta = 0.3
    radius = L_M / math.tan(delta)
    out = bicycle_step(np.zeros(3), math.pi * radius / 2, delta, 1.0, L_M)
    np.testing.assert_allclose(out, [radius, radius, math.pi / 2], atol=1e-12)


def test_encoders_and_bicycle_on_the_physics_circle() -> None:
    """Drives the real car on a 0.2 rad circle at 3 m/s; the bicycle on the ideal
    encoders (no noise, offset, scale) follows the truth to within the tyres' slip."""
    world = build_world([], [])
    act = Actuation(world)
    cfg = EncoderConfig(
        latency_s=0.0, radius_scale_std=0.0, speed_noise_std_mps=0.0,
        steer_offset_std_deg=0.0, steer_noise_std_deg=0.0, steer_resolution_deg=0.0,
    )  # fmt: skip
    enc = WheelEncoders(world, cfg, np.random.default_rng(0))
    est = BicycleEstimator()
    act.command(VehicleCommand(0.2, 3.0), 0.0)
    true_xy, est_xy = [], []
    import mujoco

    for _ in range(4000):  # 8 s
        act.step()
        mujoco.mj_step(world.model, world.data)
        enc.on_tick()
        for msg in enc.due(float(world.data.time)):
            est.on_odometry(msg)
        if world.data.time > 3.5:  # steady state: the servo and speed ramps are done
            p = world.vehicle_pose()
            true_xy.append((p.x_m, p.y_m))
            est_xy.append((est.pose().x_m, est.pose().y_m))
    odo = enc.sample()
    # Steering encoder through inverse Ackermann: the servo's 0.2 rad back, less the
    # steer joints' sag under the tyres' aligning torque (measured 0.1964 rad: -1.8 %).
    assert odo.steer_rad == pytest.approx(0.2, abs=5e-3)

    def radius(xy):
        xy = np.array(xy)
        # Algebraic circle fit: x^2 + y^2 + D x + E y + F = 0.
        A = np.column_stack((xy[:, 0], xy[:, 1], np.ones(len(xy))))
        D, E, F = np.linalg.lstsq(A, -(xy**2).sum(1), rcond=None)[0]
        return math.sqrt(D * D / 4 + E * E / 4 - F)

    r_true, r_est = radius(true_xy), radius(est_xy)
    # The bicycle's radius is L / tan(measured steer) = 2.10 / tan(0.1964) = 10.56 m
    # (the speed quantisation averages out on a circle).
    assert r_est == pytest.approx(L_M / math.tan(odo.steer_rad), rel=0.005)
    # The true circle differs by the tyres' slip only: within 3 %.
    assert abs(r_est - r_true) / r_true < 0.03, (r_est, r_true)
