"""The car's software as one component: a user's planner plugs in by import path, and a
recorded run replays into a fresh stack with no simulator, bit for bit."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from conesim.loop import ClosedLoop
from conesim.scenario import load_scenario
from conesim.stack.autonomy import Autonomy
from conesim.stack.config import StackConfig
from conesim.stack.registry import ComponentError
from conesim.stack.replay import MessageLog, replay

HERE = Path(__file__).parent


def test_slalom_2_with_a_planner_from_the_test_suite(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.syspath_prepend(str(HERE))
    f = tmp_path / "byo.toml"
    src = (Path(__file__).parents[2] / "scenarios" / "slalom_2.toml").read_text()
    f.write_text(
        src + '\n[planner]\ntype = "byo_planner:WeavePlanner"\noptions = { offset_m = 2.0 }\n'
    )
    scenario, path = load_scenario(f)
    scenario = scenario.model_copy(
        update={"perception": scenario.perception.model_copy(update={"source": "ground_truth"})}
    )
    loop = ClosedLoop(scenario, path, seed=0)
    assert type(loop.autonomy.planner).__name__ == "WeavePlanner"
    m = loop.run().metrics
    assert loop.autonomy.planner.calls >= 1  # the stack, not the test, called it
    assert m["success"] and m["cones_passed"] == 2 and m["cones_hit"] == 0, m
    # First cone on the car's right (-1), the second on its left (+1), as planned.
    assert m["side_passed"] == [-1, 1] == m["side_planned"], m


def test_a_planner_missing_update_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.syspath_prepend(str(HERE))
    cfg = StackConfig.model_validate({"planner": {"type": "byo_planner:Path2D"}})
    with pytest.raises(ComponentError, match="does not conform to Planner: missing update"):
        Autonomy(cfg)


def test_replay_of_a_closed_loop_run_is_bit_for_bit() -> None:
    # Full perception (LiDAR, camera windows, CNN), 4 s of slalom_2: every message the
    # stack got, and every camera window it read, into a fresh stack with no world.
    scenario, path = load_scenario("slalom_2")
    assert scenario.perception.source == "full"
    loop = ClosedLoop(scenario, path, seed=1)
    log = MessageLog()
    log.attach(loop.autonomy)
    commands = []
    while loop.world.data.time < 4.0:
        commands.append(loop.control_step())
    loop.close()
    assert "mujoco" in sys.modules
    assert len(loop.autonomy.cone_map) == 2 and len(log.windows) > 10
    fresh, replayed = replay(log, scenario.stack_config())
    assert replayed == commands  # frozen dataclasses: every float equal
    a, b = loop.autonomy.state(), fresh.state()
    assert a["pose"] == b["pose"]
    for key in ("cones_xy_map_m", "path_xy_map_m", "cone_sides"):
        np.testing.assert_array_equal(a[key], b[key])
    assert [d.xy_base_m.tolist() for d in fresh.last_detections] == [
        d.xy_base_m.tolist() for d in loop.autonomy.last_detections
    ]
