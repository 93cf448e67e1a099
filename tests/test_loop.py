"""The closed loop on ground truth: slalom_10 succeeds, and runs are deterministic."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conesim.loop import ClosedLoop
from conesim.scenario import load_scenario, with_overrides


@pytest.mark.parametrize("seed", range(5))
def test_slalom_10_at_5_mps_succeeds(seed: int) -> None:
    # The planner and controller on ground-truth detections (the full detector has its
    # own closed-loop test below and its recall tests in tests/perception).
    scenario, path = load_scenario("slalom_10")
    scenario = with_overrides(scenario, path, perception="ground_truth")
    assert scenario.controller.target_speed_mps == 5.0
    m = ClosedLoop(scenario, path, seed=seed).run().metrics
    assert m["cones_hit"] == 0, m
    assert m["wrong_side"] == 0, m
    assert m["cones_passed"] == 10, m
    assert m["success"], m
    # The planner's offset is 1.5 m; the car is 1.62 m wide (0.81 m half width) and the
    # cone base 0.145 m: at best 1.5 - 0.81 - 0.145 = 0.545 m. Demand at least 0.1 m.
    assert m["min_clearance_m"] > 0.1, m


def test_slalom_10_with_the_full_detector_succeeds_with_no_false_cone() -> None:
    # LiDAR candidates -> camera crops -> CNN -> map, closed loop (the scenario default).
    scenario, path = load_scenario("slalom_10")
    assert scenario.perception.source == "full"
    m = ClosedLoop(scenario, path, seed=0).run().metrics
    assert m["success"], m
    assert m["false_cones_in_map"] == 0 and m["cones_mapped"] == 10, m
    assert m["cones_unmapped"] == 0 and m["duplicate_cones_in_map"] == 0, m


def _strip_timing(m: dict) -> dict:
    return {k: v for k, v in m.items() if k not in ("timing_ms", "wall_time_s", "real_time_factor")}


def test_same_seed_same_results_json(tmp_path: Path) -> None:
    outs = []
    for i in range(2):
        out = tmp_path / f"run{i}"
        r = subprocess.run(
            [
                sys.executable,
                "-m",
                "conesim",
                "run",
                "slalom_2",
                "--seed",
                "3",
                "--out",
                str(out),
                "--quiet",
            ],
            capture_output=True,
            text=True,
        )
        assert r.returncode == 0, r.stderr
        outs.append(json.loads((out / "results.json").read_text()))
        assert (out / "map.png").stat().st_size > 10_000
    assert _strip_timing(outs[0]) == _strip_timing(outs[1])
    for key in (
        "success",
        "cones_hit",
        "cones_passed",
        "wrong_side",
        "min_clearance_m",
        "real_time_factor",
        "timing_ms",
    ):
        assert key in outs[0]


def test_different_seed_moves_the_cones() -> None:
    scenario, path = load_scenario("slalom_10")
    a = ClosedLoop(scenario, path, seed=0).referee.initial_cones_xyz_m
    b = ClosedLoop(scenario, path, seed=1).referee.initial_cones_xyz_m
    assert (abs(a - b) > 1e-6).any()


def test_driving_into_a_cone_is_a_hit(tmp_path: Path) -> None:
    from conesim.msgs import VehicleCommand

    f = tmp_path / "one_cone.toml"
    f.write_text('duration_s = 6.0\n[course]\ntype = "cones"\ncones = [{ x_m = 8.0, y_m = 0.0 }]\n')
    scenario, path = load_scenario(f)
    loop = ClosedLoop(scenario, path, seed=0)
    # Ignore the planner: straight ahead at 4 m/s, through the cone 8 m ahead.
    while loop.world.data.time < 6.0:
        loop.control_step(VehicleCommand(steer_rad=0.0, speed_mps=4.0))
    m = loop.result().metrics
    assert m["cones_hit"] == 1 and not m["success"], m
    assert m["min_clearance_m"] < 0.0
    # the cone was knocked: it moved well over the 5 cm threshold
    moved = loop.world.cone_positions_xyz_m()[0, :2] - loop.referee.initial_cones_xyz_m[0, :2]
    assert np.hypot(*moved) > 0.5
