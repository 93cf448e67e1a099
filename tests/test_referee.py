"""The referee: per-period news add up to the end-of-run figures, on a run that hits one
cone, passes one cleanly and never reaches a third."""

from __future__ import annotations

from pathlib import Path

from conesim.loop import ClosedLoop
from conesim.msgs import VehicleCommand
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
