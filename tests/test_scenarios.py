"""Every shipped scenario validates, compiles and steps; malformed ones fail in one line."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from conesim.loop import ClosedLoop
from conesim.scenario import ScenarioError, list_scenarios, load_scenario

SCENARIOS = list_scenarios()


def test_the_required_scenarios_ship() -> None:
    names = {p.stem for p in SCENARIOS}
    assert {"slalom_2", "slalom_10", "slalom_fast", "busy_street"} <= names
    assert any(n.startswith("track_") for n in names)


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_scenario_compiles_and_steps_one_second_without_warnings(path: Path) -> None:
    scenario, p = load_scenario(path)
    loop = ClosedLoop(scenario, p, seed=0)
    while loop.world.data.time < 1.0:
        loop.control_step()
    warnings = [w.number for w in loop.world.data.warning]
    assert sum(warnings) == 0, dict(enumerate(warnings))
    assert np.isfinite(loop.world.data.qpos).all()
    # 1 s at 500 Hz is 500 physics ticks.
    assert loop.tick == 500
    assert loop.world.model.opt.timestep <= 0.002
    assert len(loop.initial_cones_xyz) == len(loop.world.cones) > 0


def test_busy_street_has_props() -> None:
    scenario, p = load_scenario("busy_street")
    kinds = {pr.kind for pr in scenario.props}
    assert {"parked_car", "street_lamp", "facade", "orange_bin", "number_plate"} <= kinds
    loop = ClosedLoop(scenario, p, seed=0)
    assert (loop.world.geom_prop_index >= 0).sum() > 20
    assert mujoco.mj_name2id(loop.world.model, mujoco.mjtObj.mjOBJ_BODY, "prop0_prop") >= 0


BAD = {
    "unknown_key": ('seed = 1\nsped = 2\n[course]\ntype = "slalom"\ncount = 2\n', "sped"),
    "wrong_type": ('[course]\ntype = "slalom"\ncount = "ten"\n', "course.count"),
    "out_of_range": ('[course]\ntype = "slalom"\ncount = 0\n', "course.count"),
    "nested_range": (
        '[vehicle]\ntarget_speed_mps = 99.0\n[course]\ntype = "slalom"\ncount = 2\n',
        "vehicle.target_speed_mps",
    ),
    "bad_enum": ('[course]\ntype = "spiral"\ncount = 2\n', "course"),
    "bad_toml": ("seed = = 1\n", "not valid TOML"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_malformed_scenario_names_file_and_key(tmp_path: Path, case: str) -> None:
    text, key = BAD[case]
    f = tmp_path / f"{case}.toml"
    f.write_text(text)
    with pytest.raises(ScenarioError) as e:
        load_scenario(f)
    msg = str(e.value)
    assert str(f) in msg and key in msg and "\n" not in msg


def test_cli_validate_bad_file_exits_2_with_one_line(tmp_path: Path) -> None:
    f = tmp_path / "bad.toml"
    f.write_text('[course]\ntype = "slalom"\ncount = -3\n')
    r = subprocess.run(
        [sys.executable, "-m", "conesim", "validate", str(f)], capture_output=True, text=True
    )
    assert r.returncode == 2
    out = (r.stdout + r.stderr).strip().splitlines()
    assert len(out) == 1 and "course.count" in out[0] and "greater than or equal to 1" in out[0]
    assert "Traceback" not in r.stderr


def test_cli_run_bad_scenario_exits_2(tmp_path: Path) -> None:
    r = subprocess.run(
        [sys.executable, "-m", "conesim", "run", str(tmp_path / "missing.toml")],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "no such scenario" in r.stderr
