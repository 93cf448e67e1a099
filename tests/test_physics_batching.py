"""Batched physics (``Actuation.plan`` + ``mj_step(nstep=k)``) equals tick-by-tick."""

from __future__ import annotations

import numpy as np
import pytest

from conesim.loop import ClosedLoop
from conesim.msgs import VehicleCommand
from conesim.scenario import load_scenario, with_overrides
from sim.vehicle import Actuation


def test_batched_physics_equals_tick_by_tick_bit_for_bit() -> None:
    scenario, path = load_scenario("slalom_2")
    # Ground-truth detection: the full detector's LiDAR is a tick hook itself.
    scenario = with_overrides(scenario, path, perception="ground_truth")
    batched = ClosedLoop(scenario, path, seed=1, control_rate_hz=20.0)
    ticked = ClosedLoop(scenario, path, seed=1, control_rate_hz=20.0)
    ticked.tick_hooks.append(lambda: None)  # a hook forces the tick-by-tick path
    for _ in range(80):  # 4 s: accelerating, steering into the first cone's bend
        batched.control_step()
        ticked.control_step()
    assert batched.tick == ticked.tick == 80 * 25
    for name in ("qpos", "qvel", "ctrl", "act"):
        a, b = getattr(batched.world.data, name), getattr(ticked.world.data, name)
        assert np.array_equal(a, b), name
    assert batched.actuation.steer_rad == ticked.actuation.steer_rad != 0.0


def test_plan_ramps_and_delays_like_the_servo() -> None:
    scenario, path = load_scenario("slalom_2")
    loop = ClosedLoop(scenario, path, seed=0, control_rate_hz=20.0)
    act = Actuation(loop.world)
    act.command(VehicleCommand(steer_rad=0.3, speed_mps=5.0), now_s=0.0)
    controls, counts = act.plan(25)
    assert sum(counts) == 25
    # The steering waits out the 0.05 s delay (25 ticks of 2 ms): still straight.
    assert act.steer_rad == 0.0
    # Speed ramps at 2.5 m/s^2: 25 * 2.5 * 0.002 = 0.125 m/s after the period.
    assert act.speed_ref_mps == pytest.approx(0.125)
    # Every tick the drive speed changes, so no two ticks share controls.
    assert len(controls) == len(counts) == 25
    # Plan assumes data.time advances by dt per tick; move it on as mj_step would.
    loop.world.data.time = 25 * 0.002
    act.plan(25)
    # Now the servo slews at 0.8 rad/s: 25 * 0.8 * 0.002 = 0.04 rad.
    assert act.steer_rad == pytest.approx(0.04)


def test_plan_applies_a_target_mid_period_and_lands_on_it_exactly() -> None:
    scenario, path = load_scenario("slalom_2")
    loop = ClosedLoop(scenario, path, seed=0, control_rate_hz=20.0)
    act = Actuation(loop.world)
    act.command(VehicleCommand(steer_rad=0.01, speed_mps=0.0), now_s=0.0)
    act.command(VehicleCommand(steer_rad=-0.6, speed_mps=0.0), now_s=0.02)
    controls, counts = act.plan(40)
    ctrl = np.repeat(np.array(controls), counts, axis=0)
    # Ticks at t = 0, 2, ..., 78 ms. The first target (0.01 rad) applies at t = 50 ms,
    # tick 25; the slew is 0.8 rad/s * 2 ms = 1.6 mrad per tick.
    assert np.all(ctrl[:25, :2] == 0.0)
    left = ctrl[25:, 0]
    # Ackermann: the left wheel is the inner one on a left turn, so steers more.
    assert np.all(left > ctrl[25:, 1]) and np.all(ctrl[25:, 1] > 0.0)
    # 0.01 / 0.0016 = 6.25: ticks 25..30 slew, tick 31 lands on 0.01 and holds to 34.
    # The second target (-0.6 rad, clipped to the 0.5 rad lock) applies at t = 70 ms,
    # tick 35, and the angle goes down again by 5 steps.
    assert act.steer_rad == pytest.approx(0.01 - 5 * 0.0016)
    assert np.diff(left[:7]).min() > 0.0 and np.diff(left[9:]).max() < 0.0
    assert np.count_nonzero(left == left[6]) == 4
    # No speed command: the wheels stand still. Runs: 25 equal ticks, 6 slewing, the
    # 4 at 0.01 rad (ticks 31..34), 5 slewing down.
    assert np.all(ctrl[:, 2:] == 0.0)
    assert counts == [25] + [1] * 6 + [4] + [1] * 5


def test_plan_of_a_period_equals_tick_by_tick_plans_bit_for_bit() -> None:
    # plan(25) stops its loop early once the servo and drive are settled; 25 one-tick
    # plans never do. Commands: accelerate and steer, hold (settles mid-period), brake,
    # a target due right at a period end.
    scenario, path = load_scenario("slalom_2")
    loop = ClosedLoop(scenario, path, seed=0, control_rate_hz=20.0)
    d = loop.world.data
    whole, single = Actuation(loop.world), Actuation(loop.world)
    commands = [(0.004, 0.01), (0.004, 0.01), (0.0, 0.0), (-0.3, 3.0), (-0.3, 3.0)] * 3
    runs = []
    for k, (steer, speed) in enumerate(commands):
        t0 = k * 25 * 0.002
        for act in (whole, single):
            act.command(VehicleCommand(steer_rad=steer, speed_mps=speed), now_s=t0)
        d.time = t0
        controls, counts = whole.plan(25)
        runs.append(counts)
        expected = []
        for i in range(25):
            d.time = t0 + i * 0.002
            expected.append(single.plan(1)[0][0])
        assert np.array_equal(np.repeat(np.array(controls), counts, axis=0), expected)
        assert (whole.steer_rad, whole.speed_ref_mps) == (single.steer_rad, single.speed_ref_mps)
    # Period 1: the drive settled at 0.01 m/s in period 0 (2 ticks of 5 mm/s); the
    # servo slews to 0.004 rad in 3 ticks (0.0016, 0.0032, 0.004) and holds for the
    # other 22: runs of 1, 1, 23. The 4th tick repeats the 3rd; the loop stops there.
    assert runs[1] == [1, 1, 23]
