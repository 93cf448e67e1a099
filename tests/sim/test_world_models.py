"""The physics model leaves out the ego vehicle's visual geoms; the render model has them.

Leaving them out must change nothing but the cost: the physics, bit for bit, and the
front camera's frames, pixel for pixel.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from sim.world import Placement, build_world

ACTUATORS = ("steer_fl", "steer_fr", "drive_rl", "drive_rr")


@pytest.fixture(scope="module")
def world():
    # One cone 8 m dead ahead (the car drives through it) and one off to the left.
    cones = [Placement("thesis_cone", 8.0, 0.0), Placement("fs_small_blue", 6.0, 3.0)]
    return build_world(cones, [])


def _ego_visuals(m: mujoco.MjModel, ego: np.ndarray) -> np.ndarray:
    return np.flatnonzero(
        np.isin(m.geom_bodyid, ego) & (m.geom_contype == 0) & (m.geom_conaffinity == 0)
    )


def test_only_the_ego_visuals_are_left_out(world) -> None:
    m, r = world.model, world.render_model
    assert len(_ego_visuals(m, world.ego_body_ids)) == 0
    visuals = _ego_visuals(r, world.ego_body_ids)
    # assets/erod/model.xml: 22 geoms of class visual and 11 of class erod_bar on the
    # chassis, a fender on each knuckle, tyre + rim + spoke on each wheel:
    # 33 + 2 + 4 * 3 = 47.
    assert len(visuals) == 47
    assert r.ngeom - m.ngeom == len(visuals)
    # Everything else is there, name for name, in the same order.
    keep = np.setdiff1d(np.arange(r.ngeom), visuals)
    assert [r.geom(int(g)).name for g in keep] == [m.geom(g).name for g in range(m.ngeom)]
    assert r.nbody == m.nbody and r.nq == m.nq and r.ncam == m.ncam
    assert np.array_equal(r.body_mass, m.body_mass)  # the visuals have density 0


def test_physics_is_bit_identical_without_the_visuals(world) -> None:
    # The render model stepped as physics is the old single model. Drive both the same
    # way: weaving, then straight through the cone ahead.
    models = (world.model, world.render_model)
    datas = [mujoco.MjData(m) for m in models]
    ids = [world.model.actuator(a).id for a in ACTUATORS]
    for k in range(60):  # 60 x 50 ms = 3 s at 4 m/s (13.9 rad/s on r = 0.288 m)
        steer = 0.05 * np.sin(k / 5) if k < 30 else 0.0
        for m, d in zip(models, datas, strict=True):
            d.ctrl[ids] = (steer, steer, 4.0 / 0.288, 4.0 / 0.288)
            mujoco.mj_step(m, d, 25)
    a, b = datas
    assert np.array_equal(a.qpos, b.qpos) and np.array_equal(a.qvel, b.qvel)
    # The cone ahead was hit (pushed well over 5 cm): contacts took part.
    cone_adr = world.cone_qpos_adr[0]
    assert np.hypot(*(a.qpos[cone_adr : cone_adr + 2] - (8.0, 0.0))) > 0.05


def test_front_camera_frames_are_equal_pixel_for_pixel(world) -> None:
    # The front camera looks ahead from the roof (assets/erod/README.md): no visual geom
    # of the car is in its view, casts a shadow (the sun casts none) or is reflected.
    frames = []
    for m in (world.model, world.render_model):
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        m.vis.global_.offwidth, m.vis.global_.offheight = 1920, 1080
        with mujoco.Renderer(m, 1080, 1920) as r:
            shots = []
            for steer in (0.0, 0.45, -0.45):  # the front wheels at full lock either way
                d.qpos[[m.joint("steer_fl").qposadr[0], m.joint("steer_fr").qposadr[0]]] = steer
                mujoco.mj_forward(m, d)
                r.update_scene(d, camera="front_camera")
                shots.append(r.render().copy())
        frames.append(shots)
    for a, b in zip(*frames, strict=True):
        assert np.array_equal(a, b)
    assert frames[0][0].std() > 10  # a real image: sky, road and cones


def test_render_data_follows_the_physics(world) -> None:
    m, d = world.model, mujoco.MjData(world.model)
    ids = [m.actuator(a).id for a in ACTUATORS]
    d.ctrl[ids] = (0.3, 0.3, 20.0, 20.0)
    mujoco.mj_step(m, d, 500)
    mujoco.mj_forward(m, d)  # after mj_step, xpos is still that of the step's start
    saved, world.data = world.data, d
    try:
        rd = world.render_data()
    finally:
        world.data = saved
    assert rd.time == d.time
    assert np.array_equal(rd.xpos, d.xpos) and np.array_equal(rd.xquat, d.xquat)
    # The chase camera (mode trackcom) follows the subtree centre of mass.
    chase = m.camera("chase").id
    assert np.array_equal(rd.cam_xpos[chase], d.cam_xpos[chase])
