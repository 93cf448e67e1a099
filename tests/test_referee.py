"""The referee: per-period news add up to the end-of-run figures, on a run that hits one
cone, passes one cleanly and never reaches a third."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from conesim.loop import ClosedLoop
from conesim.msgs import Path2D, Pose2D, VehicleCommand
from conesim.referee import Referee
from conesim.scenario import load_scenario


def test_period_news_sum_to_the_run_metrics(tmp_path: Path) -> None:
    # Straight ahead at 4 m/s for 7 s (~25 m): through the cone at (8, 0), past the cone
    # at (14, 3) with it on the car's left (side +1), never level with (12, 9): 9 m to
    # the side is beyond the 6 m that counts as passing, so it stays 0.
    f = tmp_path / "three.toml"
    f.write_text(
        'duration_s = 7.0\n[perception]\nsource = "ground_truth"\n[course]\ntype = "cones"\n'
        "cones = [{ x_m = 8.0, y_m = 0.0 }, { x_m = 14.0, y_m = 3.0 }, { x_m = 12.0, y_m = 9.0 }]\n"
    )
    scenario, path = load_scenario(f)
    loop = ClosedLoop(scenario, path, seed=0)
    hits = passes = wrong = 0
    while loop.world.data.time < 7.0:
        loop.control_step(VehicleCommand(steer_rad=0.0, speed_mps=4.0))
        hits += loop.news.hits
        passes += loop.news.passes
        wrong += loop.news.wrong_side
    m = loop.result().metrics
    assert m["hit"] == [True, False, False], m
    assert m["side_passed"][1:] == [1, 0], m
    assert (hits, passes, wrong) == (m["cones_hit"], m["cones_passed"], m["wrong_side"])
    assert hits == 1 and passes >= 1
    assert not m["success"]
    # The same news through the env's reward path: the referee is the only judge.
    assert loop.referee.hit.sum() == hits


def test_float_pass_watch_decides_as_the_array_one() -> None:
    # A slalom's ten cones take the float path; the same referee with its previous x
    # as an array takes the numpy one. Random poses near the cones, and poses that put
    # a cone exactly level with the middle of the car (x = 0: the sign BLAS's fused
    # dot and the float sum could disagree on), must give the same news and state.
    scenario, path = load_scenario("slalom_10")
    loop = ClosedLoop(scenario, path, seed=0)
    floats = Referee(loop.world)
    arrays = Referee(loop.world)
    assert isinstance(floats._cone_x_prev_m, list)
    arrays._cone_x_prev_m = np.asarray(arrays._cone_x_prev_m)
    cones = floats.initial_cones_xyz_m[:, :2]
    rng = np.random.default_rng(0)
    plan = Path2D()
    for k in range(4000):
        i = int(rng.integers(len(cones)))
        yaw = float(rng.uniform(-math.pi, math.pi))
        c, s = math.cos(yaw), math.sin(yaw)
        if k % 3 == 0:  # the cone exactly x_ref ahead along the heading: x = 0 or nearly
            ahead, side = floats.x_ref_m, float(rng.uniform(-5.0, 5.0))
        else:
            ahead, side = float(rng.uniform(-3.0, 3.0)), float(rng.uniform(-8.0, 8.0))
        x = float(cones[i, 0]) - c * ahead + s * side
        y = float(cones[i, 1]) - s * ahead - c * side
        pose = Pose2D(x, y, yaw, 0.0)
        assert floats._watch_passes(plan, pose) == arrays._watch_passes(plan, pose)
        np.testing.assert_array_equal(floats.side_passed, arrays.side_passed)
        np.testing.assert_array_equal(
            np.asarray(floats._cone_x_prev_m) > 0, arrays._cone_x_prev_m > 0
        )
        if (floats.side_passed != 0).all():  # start over, so crossings keep coming
            floats.side_passed[:] = arrays.side_passed[:] = 0


def test_counts_follow_the_arrays() -> None:
    scenario, path = load_scenario("slalom_2")
    loop = ClosedLoop(scenario, path, seed=0)
    while loop.world.data.time < 12.0 and not loop.done:
        loop.control_step()
        ref = loop.referee
        assert ref.n_hit == int(ref.hit.sum())
        assert ref.n_passed == int(np.count_nonzero(ref.side_passed))
        assert ref.n_wrong_side == int(ref.wrong_side.sum())
    assert loop.referee.n_passed > 0
