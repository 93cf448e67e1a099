"""Tests for the MuJoCo assets in assets/ (eRod, cones, props)."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

ASSETS = Path(__file__).resolve().parents[2] / "assets"
FAMILIES = ("erod", "cones", "props")
SCENES = sorted(ASSETS.glob("*/scene.xml"))
MODELS = sorted(
    p for fam in FAMILIES for p in (ASSETS / fam).glob("*.xml") if p.name != "scene.xml"
)
TIMESTEP = 0.002


def _ids(paths: list[Path]) -> list[str]:
    return [str(p.relative_to(ASSETS)) for p in paths]


def _load(path: Path) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(path))


def _warnings(data: mujoco.MjData) -> dict[str, int]:
    return {
        mujoco.mjtWarning(i).name: int(data.warning[i].number)
        for i in range(len(data.warning))
        if data.warning[i].number
    }


def _floor_world(timestep: float = TIMESTEP) -> mujoco.MjSpec:
    return mujoco.MjSpec.from_string(
        f"""<mujoco><compiler angle="radian" autolimits="true"/><size nuser_geom="1"/>
        <option timestep="{timestep}" integrator="implicitfast"/>
        <worldbody><geom name="floor" type="plane" size="0 0 0.05"/></worldbody></mujoco>"""
    )


@pytest.mark.parametrize("family", FAMILIES)
def test_folder_layout(family: str) -> None:
    folder = ASSETS / family
    for name in ("scene.xml", "README.md", "LICENSE"):
        assert (folder / name).is_file(), f"{family}/{name} missing"
    assert [p for p in folder.glob("*.xml") if p.name != "scene.xml"], f"{family}: no model"
    assert "Copyright (c) 2026 conesim authors" in (folder / "LICENSE").read_text()


@pytest.mark.parametrize("path", SCENES + MODELS, ids=_ids(SCENES + MODELS))
def test_compiles_and_steps_without_warnings(path: Path) -> None:
    model = _load(path)
    assert model.opt.timestep == pytest.approx(TIMESTEP)
    data = mujoco.MjData(model)
    for _ in range(500):
        mujoco.mj_step(model, data)
    assert _warnings(data) == {}
    assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))


@pytest.mark.parametrize("path", MODELS, ids=_ids(MODELS))
def test_model_conventions(path: Path) -> None:
    text = path.read_text()
    assert 'angle="radian"' in text and 'autolimits="true"' in text
    model = _load(path)
    assert model.nuser_geom >= 1
    assert model.nlight == 0, "lights belong in scene.xml"
    for i in range(model.ngeom):
        geom = model.geom(i)
        assert geom.name, f"unnamed geom {i}"
        if geom.type == mujoco.mjtGeom.mjGEOM_PLANE:
            assert geom.group == 1, f"{geom.name}: floors belong in scene.xml"
        if geom.group == 0:
            assert 0 <= geom.user[0] <= 255, geom.name
            assert geom.contype == 1 and geom.conaffinity == 1, geom.name
        elif geom.group == 1:
            # decoration: seen by the camera, never cast by the LiDAR, no contact
            assert path.parent.name == "props", geom.name
            assert geom.contype == 0 and geom.conaffinity == 0, geom.name
        else:
            assert path.parent.name == "erod", f"{geom.name}: world things are group 0"
            assert geom.group in (2, 3), geom.name
            if geom.group == 2:
                assert geom.contype == 0 and geom.conaffinity == 0, geom.name
    for objtype, count in (
        (mujoco.mjtObj.mjOBJ_BODY, model.nbody),
        (mujoco.mjtObj.mjOBJ_JOINT, model.njnt),
        (mujoco.mjtObj.mjOBJ_SITE, model.nsite),
        (mujoco.mjtObj.mjOBJ_ACTUATOR, model.nu),
        (mujoco.mjtObj.mjOBJ_MATERIAL, model.nmat),
    ):
        for i in range(1 if objtype == mujoco.mjtObj.mjOBJ_BODY else 0, count):
            assert mujoco.mj_id2name(model, objtype, i), f"unnamed {objtype.name} {i}"


def test_erod_interface() -> None:
    model = _load(ASSETS / "erod" / "model.xml")
    numerics = {
        "erod_wheelbase_m": 1, "erod_track_m": 1, "erod_wheel_radius_m": 1,
        "erod_footprint_m": 4, "erod_steer_lock_rad": 1, "erod_steer_rate_radps": 1,
        "erod_steer_delay_s": 1, "erod_max_speed_mps": 1, "erod_max_accel_mps2": 1,
        "erod_max_decel_mps2": 1, "erod_mass_kg": 1,
    }  # fmt: skip
    for name, size in numerics.items():
        assert model.numeric(name).data.size == size, name
    assert sum(model.body_mass) == pytest.approx(model.numeric("erod_mass_kg").data[0], rel=0.01)
    r = model.numeric("erod_wheel_radius_m").data[0]
    for name in ("base", "lidar", "camera"):
        model.site(name)
    lidar, cam = model.site("lidar").pos, model.site("camera").pos
    assert np.allclose(lidar[:2], cam[:2]) and lidar[2] > cam[2]
    front = model.camera("front_camera")
    assert model.cam_fovy[front.id] == pytest.approx(43.3)
    assert np.allclose(front.pos, cam)
    model.camera("chase")
    model.joint("erod_root")
    for name in ("steer_fl", "steer_fr", "wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr"):
        model.joint(name)
    for name in ("steer_fl", "steer_fr", "drive_rl", "drive_rr"):
        model.actuator(name)
    for name in ("wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr"):
        assert model.body(name).id > 0
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    # wheel centres at z = r when the body origin is on the ground
    for name in ("wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr"):
        assert data.xpos[model.body(name).id][2] == pytest.approx(r, abs=1e-6)


def test_thesis_cone_bands() -> None:
    model = _load(ASSETS / "cones" / "thesis_cone.xml")
    names = [model.geom(i).name for i in range(model.ngeom)]
    whites = [n for n in names if "white" in n]
    oranges = [n for n in names if "orange" in n]
    assert len(whites) == 2 and oranges
    assert all(model.geom(n).user[0] > 100 for n in whites)
    assert all(model.geom(n).user[0] < 100 for n in oranges)
    assert sum(model.body_mass) == pytest.approx(1.5, abs=0.01)


CONES = sorted(p for p in (ASSETS / "cones").glob("*.xml") if p.name != "scene.xml")


def test_cones_attach_into_one_world() -> None:
    world = _floor_world()
    files = [CONES[0], CONES[1], CONES[0], CONES[0]]
    for i, path in enumerate(files):
        frame = world.worldbody.add_frame(pos=[1.0 * i, 0, 0])
        frame.attach_body(mujoco.MjSpec.from_file(str(path)).body("cone"), f"c{i}_", "")
    model = world.compile()
    assert [model.body(i).name for i in range(1, model.nbody)] == [f"c{i}_cone" for i in range(4)]


@pytest.mark.parametrize("path", CONES, ids=_ids(CONES))
def test_cone_stands_still(path: Path) -> None:
    world = _floor_world()
    cone = mujoco.MjSpec.from_file(str(path)).body("cone")
    world.worldbody.add_frame().attach_body(cone, "c_", "")
    model = world.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    body = model.body("c_cone").id
    assert data.xpos[body][2] == pytest.approx(0.0, abs=1e-9)  # origin on the ground
    start = data.xpos[body].copy()
    for _ in range(1000):  # 2 s
        mujoco.mj_step(model, data)
        assert np.linalg.norm(data.xpos[body] - start) < 1e-3
    assert data.xmat[body][8] > 0.9999  # upright
    assert _warnings(data) == {}


@pytest.mark.parametrize("path", CONES, ids=_ids(CONES))
def test_cone_is_knocked_over(path: Path) -> None:
    """A bumper-height box (0.15-0.75 m) pushed into the cone at 5 m/s tips it."""
    world = _floor_world()
    frame = world.worldbody.add_frame(pos=[1.0, 0, 0])
    frame.attach_body(mujoco.MjSpec.from_file(str(path)).body("cone"), "c_", "")
    pusher = world.worldbody.add_body(name="pusher", pos=[0.5, 0, 0.45])
    pusher.add_joint(name="push", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0])
    pusher.add_geom(name="pusher", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.2, 0.4, 0.3], mass=300)
    model = world.compile()
    data = mujoco.MjData(model)
    dof = model.joint("push").dofadr[0]
    tilt = 1.0
    for i in range(1000):
        data.qvel[dof] = 5.0 if i < 200 else 0.0
        mujoco.mj_step(model, data)
        tilt = min(tilt, data.xmat[model.body("c_cone").id][8])
    assert tilt < 0.3  # cone axis tipped more than ~73 deg


def _drive(delta: float, speed: float, duration: float) -> np.ndarray:
    """Drive the eRod scene at constant wheel speed and bicycle steering angle delta.

    Ackermann: R = L / tan(delta) is the radius of the rear-axle centre (the body
    origin); inner/outer front wheels: tan(d_i) = L / (R - t/2), tan(d_o) = L / (R + t/2).
    The rear wheels are commanded like an electronic differential:
    omega_{l,r} = v (R -/+ t/2) / (R r). Returns the body-origin xy track.
    """
    model = _load(ASSETS / "erod" / "scene.xml")
    data = mujoco.MjData(model)
    wheelbase = model.numeric("erod_wheelbase_m").data[0]
    track = model.numeric("erod_track_m").data[0]
    r = model.numeric("erod_wheel_radius_m").data[0]
    if delta == 0.0:
        steer_l = steer_r = 0.0
        w_l = w_r = speed / r
    else:
        radius = wheelbase / np.tan(delta)  # left turn for delta > 0
        steer_l = np.arctan(wheelbase / (radius - track / 2))
        steer_r = np.arctan(wheelbase / (radius + track / 2))
        w_l = speed * (radius - track / 2) / (radius * r)
        w_r = speed * (radius + track / 2) / (radius * r)
    for name, value in (
        ("steer_fl", steer_l), ("steer_fr", steer_r), ("drive_rl", w_l), ("drive_rr", w_r),
    ):  # fmt: skip
        data.ctrl[model.actuator(name).id] = value
    track_xy = []
    for i in range(int(duration / model.opt.timestep)):
        mujoco.mj_step(model, data)
        if i % 10 == 0:
            track_xy.append(data.qpos[:2].copy())
    assert _warnings(data) == {}
    return np.array(track_xy)


def test_erod_drives_ackermann_circle() -> None:
    # L = 2.10 m, delta = 0.2 rad -> R = L / tan(0.2) = 2.10 / 0.2027 = 10.36 m; at 5 m/s
    # lateral acceleration v^2 / R = 2.4 m/s^2, well inside mu = 1, so the rear axle
    # should follow the kinematic circle (measured: 10.49 m, +1.2 %).
    delta = 0.2
    wheelbase = _load(ASSETS / "erod" / "model.xml").numeric("erod_wheelbase_m").data[0]
    expected = wheelbase / np.tan(delta)
    xy = _drive(delta, speed=5.0, duration=12.0)  # 12 s ~ 0.9 laps
    pts = xy[len(xy) // 4 :]  # after the 0 -> 5 m/s run-up
    # algebraic least-squares circle fit: x^2 + y^2 = 2 a x + 2 b y + c
    a, b, c = np.linalg.lstsq(np.c_[2 * pts, np.ones(len(pts))], (pts**2).sum(1), rcond=None)[0]
    radius = np.sqrt(c + a**2 + b**2)
    assert radius == pytest.approx(expected, rel=0.10)


def test_erod_drives_straight() -> None:
    # zero steering, 5 m/s: 20 m of travel is reached after ~5 s (run-up at <= 3 m/s^2)
    xy = _drive(0.0, speed=5.0, duration=6.0)
    assert xy[-1, 0] > 20.0
    upto = xy[: np.argmax(xy[:, 0] >= 20.0) + 1]
    assert np.abs(upto[:, 1]).max() < 0.2
