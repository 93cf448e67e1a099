"""map.png of a Formula Student event: cones in their colours, boundaries, laps."""

from __future__ import annotations

import matplotlib.pyplot as plt

from conesim.loop import ClosedLoop
from conesim.scenario import load_scenario
from conesim.viz.map_plot import map_figure


def test_event_run_metrics_and_map() -> None:
    scenario, path = load_scenario("fs_small_track_autocross")
    loop = ClosedLoop(scenario, path)
    for _ in range(150):  # 3 s: past the start line (x = 5.3 m) at ~1.9 s
        loop.control_step()
    result = loop.result()
    m = result.metrics
    assert m["event"] == "autocross" and m["laps_required"] == 1
    assert len(m["line_crossings_t_s"]) == 1 and m["laps_completed"] == 0
    assert m["penalised_time_s"] is None and m["success"] is False
    assert m["doo"] == 0 and m["oc"] == 0 and m["map_class_errors"] == 0
    fig = map_figure(result)
    labels = set(fig.axes[0].get_legend_handles_labels()[1])
    assert {"small blue cones", "small yellow cones", "large orange cones"} <= labels
    assert "laps 0/1" in fig.axes[0].get_title()
    plt.close(fig)
