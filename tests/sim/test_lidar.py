"""The VLP-16: geometry, ranges, intensity, motion distortion, determinism."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from sim.sensors.lidar import (
    LASER_ELEVATION_DEG,
    LidarConfig,
    Vlp16,
    azimuth_step_rad,
    intensity_model,
    ray_directions,
)
from sim.world import LightingConfig, PhysicsConfig, Placement, World, build_spec, build_world

LIDAR_X_M, LIDAR_Z_M = 1.10, 1.40  # assets/erod/README.md


def _world_with_walls(walls_x_m: list[float], reflectivity: float = 50.0) -> World:
    """The car at the origin and thin static walls (faces at x = walls_x_m), 10 m wide."""
    spec = build_spec([], [], LightingConfig(), PhysicsConfig())
    for i, x in enumerate(walls_x_m):
        half = 0.1
        centre = x + half if x > 0 else x - half
        g = spec.worldbody.add_geom(
            name=f"wall{i}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            pos=[centre, 0.0, 2.0],
            size=[half, 5.0, 2.0],
            group=0,
        )
        g.userdata = [reflectivity]
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    # Reuse build_world's bookkeeping for the ids by building a twin world and swapping.
    twin = build_world([], [])
    refl = m.geom_user[:, 0].astype(np.float64)
    return World(
        model=m,
        data=d,
        vehicle=twin.vehicle,
        cones=[],
        props=[],
        chassis_body_id=m.body("erod").id,
        ego_body_ids=twin.ego_body_ids,
        cone_body_ids=np.zeros(0, np.int32),
        cone_qpos_adr=np.zeros(0, np.int32),
        geom_cone_index=np.full(m.ngeom, -1, np.int32),
        geom_prop_index=np.full(m.ngeom, -1, np.int32),
        geom_reflectivity=refl,
        lidar_site_id=m.site("lidar").id,
        camera_site_id=m.site("camera").id,
        base_site_id=m.site("base").id,
    )


def test_firing_order_and_ring_angles():
    # VLP-16 manual: laser ids 0..15 at -15, 1, -13, 3, ... , -1, 15 degrees.
    assert LASER_ELEVATION_DEG.tolist() == [
        -15, 1, -13, 3, -11, 5, -9, 7, -7, 9, -5, 11, -3, 13, -1, 15,
    ]  # fmt: skip
    dirs, az = ray_directions(10.0)
    # 360 / 0.2 = 1800 azimuths x 16 lasers = 28,800 rays per 10 Hz revolution
    assert dirs.shape == (28800, 3) and len(az) == 1800
    el_deg = np.degrees(np.arcsin(dirs[:, 2]))
    np.testing.assert_allclose(el_deg[:16], LASER_ELEVATION_DEG, atol=1e-9)
    np.testing.assert_allclose(el_deg[16 * 7 : 16 * 8], LASER_ELEVATION_DEG, atol=1e-9)
    # step 0.1 / 0.2 / 0.4 deg at 5 / 10 / 20 Hz; clockwise (azimuth decreasing)
    for rate, step in ((5.0, 0.1), (10.0, 0.2), (20.0, 0.4)):
        assert math.degrees(azimuth_step_rad(rate)) == pytest.approx(step)
    assert math.degrees(az[0] - az[1]) == pytest.approx(0.2)
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=1), 1.0)


def test_mount_transform():
    lidar = Vlp16(build_world([], []), LidarConfig(), np.random.default_rng(0))
    np.testing.assert_allclose(lidar.T_base_from_lidar[:3, 3], [LIDAR_X_M, 0.0, LIDAR_Z_M])
    np.testing.assert_allclose(lidar.T_base_from_lidar[:3, :3], np.eye(3))


def test_wall_range_within_noise():
    # Wall face at x = 10 m; the LiDAR sits at x = 1.10 m: every wall point has
    # x_lidar = 10 - 1.10 = 8.90 m (plus noise of 1.5 cm along the ray).
    world = _world_with_walls([10.0])
    lidar = Vlp16(world, LidarConfig(dropout=False), np.random.default_rng(1))
    cloud = lidar.scan_now()
    wall = lidar.last_labels.geom_id == world.model.geom("wall0").id
    # rays hitting a 10 m wide wall at 8.9 m: |azimuth| < atan(5 / 8.9) = 29.3 deg, all
    # rings above the floor there; 2 * 29.3 / 0.2 = 293 azimuths
    assert wall.sum() > 250 * 8
    # the resting car sits within a few mm of the origin: x_world = x_lidar + site x
    x = cloud.xyz_m[wall, 0].astype(np.float64) + world.data.site_xpos[world.lidar_site_id][0]
    assert abs(np.mean(x) - 10.0) < 0.003
    assert 0.010 < np.std(x) < 0.020  # sigma 1.5 cm times cos(az) cos(el) ~ 0.9..1
    noiseless = Vlp16(
        world, LidarConfig(dropout=False, range_noise_std_m=0.0), np.random.default_rng(1)
    )
    c0 = noiseless.scan_now()
    w0 = noiseless.last_labels.geom_id == world.model.geom("wall0").id
    true_x = 10.0 - world.data.site_xpos[world.lidar_site_id][0]
    np.testing.assert_allclose(c0.xyz_m[w0, 0], true_x, atol=1e-4)
    # nothing inside the 0.9 m minimum range, nothing from the ego vehicle
    assert np.linalg.norm(cloud.xyz_m, axis=1).min() >= 0.9 - 0.1


def test_white_bands_retro_orange_diffuse():
    # Cones 3.5-6.5 m ahead at several lateral offsets so that rings -15..-9 deg cross
    # both white (0.20-0.26, 0.32-0.42 m) and orange bands.
    cones = [
        Placement("thesis_cone", x, y)
        for x, y in ((4.6, 0.0), (5.2, 1.0), (5.8, -1.0), (6.4, 0.5), (7.0, -0.5), (7.6, 1.5))
    ]
    world = build_world(cones, [])
    lidar = Vlp16(world, LidarConfig(), np.random.default_rng(2))
    cloud = lidar.scan_now()
    m = world.model
    names = np.array([m.geom(g).name for g in lidar.last_labels.geom_id])
    white = np.char.find(names, "white_retro") >= 0
    orange = np.char.find(names, "orange") >= 0
    assert white.sum() >= 4 and orange.sum() >= 4
    assert (cloud.intensity[white] > 100).all()
    assert (cloud.intensity[orange] < 100).all()
    assert (lidar.last_labels.cone_index[white | orange] >= 0).all()


def test_intensity_model_hand_numbers():
    refl = np.array([45.0, 220.0, 220.0])
    cos = np.array([0.5, 1.0, 0.5])
    r = np.array([0.0, 0.0, 0.0])
    out = intensity_model(refl, cos, r, 80.0, np.zeros(3))
    # diffuse: 45 * 0.5 = 22.5 -> 22 (round half even); retro: 101 + 119 * 1 = 220;
    # 101 + 119 * 0.5 ** 0.3 = 101 + 119 * 0.8123 = 197.7 -> 198
    assert out.tolist() == [22, 220, 198]


def test_dropout_probability_of_strong_returns_is_one_without_expm1():
    # lidar_model.returns gives p = 1.0 for snr > 40 without calling expm1: 1 - e^-40
    # (e^-40 = 4.2e-18, below half an ulp of 1, 1.1e-16) already rounds to 1.0, and so
    # does everything beyond; at and below 40 the call's values, e.g. 1 - e^-1 = 0.632,
    # and 1 - e^-30 and 1 - e^-36 (9.4e-14 and 2.3e-16 below 1: a shortcut taken that
    # early would give 1.0 for them)
    from sim.sensors import lidar_model

    snr = np.array([40.0, np.nextafter(40.0, 50.0), 41.0, 1e3, 1e300, 1.0, 39.0, 30.0, 36.0])
    assert (-np.expm1(-snr[:5]) == 1.0).all() and (-np.expm1(-snr[7:]) < 1.0).all()
    k = np.full(1, 1.0)  # geom 0's k R_eff: snr = cos * 1 / r^2 with r = 1 m
    n = len(snr)
    idx, p = lidar_model.returns(
        np.zeros(n, np.int32), np.ones(n), snr, 0.5, 100.0, k, True
    )  # fmt: skip
    assert idx.tolist() == list(range(n))
    np.testing.assert_array_equal(p, -np.expm1(-snr))
    assert p[5] == pytest.approx(0.632, abs=1e-3) and p[:5].tolist() == [1.0] * 5


def _flying_car(world: World, speed_mps: float) -> None:
    """Gravity off, the car lifted off the ground, gliding forward at constant speed."""
    m, d = world.model, world.data
    m.opt.gravity[:] = 0.0
    qadr = m.jnt_qposadr[m.body_jntadr[world.chassis_body_id]]
    vadr = m.jnt_dofadr[m.body_jntadr[world.chassis_body_id]]
    d.qpos[qadr + 2] += 0.2
    d.qvel[vadr] = speed_mps
    mujoco.mj_forward(m, d)


@pytest.mark.parametrize("distortion", [True, False])
def test_motion_distortion(distortion: bool):
    # Walls ahead (face x = 15 m) and behind (face x = -12 m), car at 11.1 m/s (40 km/h).
    # A point fired at t has x_lidar = x_face - x_sensor(t). With distortion, mapping all
    # points with the end-of-scan pose misplaces a point by v (t_end - t): behind-wall
    # points (fired at the start and the end of the scan) spread by ~v * 0.1 s = 1.1 m.
    world = _world_with_walls([15.0, -12.0])
    _flying_car(world, 11.1)
    lidar = Vlp16(
        world,
        LidarConfig(motion_distortion=distortion, dropout=False, range_noise_std_m=0.0),
        np.random.default_rng(3),
    )
    m, d = world.model, world.data
    cloud = None
    for _ in range(lidar.ticks_per_scan):
        mujoco.mj_step(m, d)
        cloud = lidar.on_tick() or cloud
    assert cloud is not None and cloud.stamp_s == pytest.approx(0.1)
    x_end = lidar.pose_world()[0][0]
    back = lidar.last_labels.geom_id == m.geom("wall1").id
    front = lidar.last_labels.geom_id == m.geom("wall0").id
    x_world_end_pose = cloud.xyz_m[:, 0] + x_end
    err_back = x_world_end_pose[back] - (-12.0)
    err_front = x_world_end_pose[front] - 15.0
    if distortion:
        # front wall fired mid-scan (t_end - t ~ 0.05 s): ~ +0.555 m; back wall 0 .. 1.1 m
        assert err_back.max() == pytest.approx(1.1, abs=0.06)
        assert err_back.min() == pytest.approx(0.0, abs=0.06)
        assert err_front.mean() == pytest.approx(0.555, abs=0.05)
        # per-point pose at fire time (x0 + v t) places every point on its wall
        x0 = x_end - 11.1 * cloud.stamp_s
        per_point = cloud.xyz_m[front, 0] + x0 + 11.1 * cloud.t_s[front]
        np.testing.assert_allclose(per_point, 15.0, atol=0.03)
    else:
        np.testing.assert_allclose(err_back, 0.0, atol=1e-3)
        np.testing.assert_allclose(err_front, 0.0, atol=1e-3)
        assert (cloud.t_s == cloud.stamp_s).all()


def test_deterministic_per_seed():
    world = build_world([Placement("thesis_cone", 6.0, 0.0)], [])
    a = Vlp16(world, LidarConfig(), np.random.default_rng(7)).scan_now()
    b = Vlp16(world, LidarConfig(), np.random.default_rng(7)).scan_now()
    c = Vlp16(world, LidarConfig(), np.random.default_rng(8)).scan_now()
    for f in ("xyz_m", "intensity", "ring", "t_s"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    assert len(a.xyz_m) != len(c.xyz_m) or not np.array_equal(a.xyz_m, c.xyz_m)
