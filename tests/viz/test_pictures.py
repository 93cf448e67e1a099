"""What a reader of the pictures would notice: map.png's props named once in a legend
(no labels on top of each other), the believed path drawn over the true one, whole
numbers on the timeline's count axis, camera.png's score labels apart, and a replay
with a colour key whose camera stays near the car."""

from __future__ import annotations

import numpy as np
import pytest

from conesim.loop import ClosedLoop, RunResult
from conesim.scenario import load_scenario, with_overrides
from conesim.viz import plots
from conesim.viz.map_plot import PROP_STYLE, map_figure
from conesim.viz.meshcat_viewer import LEGEND, MeshcatRecorder, legend_html
from conesim.viz.plots import PlotRecorder, _LabelPlacer, _overlap
from sim.world import PROP_KINDS, Placement


def _result(props: list[Placement]) -> RunResult:
    x = np.linspace(0.0, 30.0, 200)
    traj = np.column_stack([x, np.sin(x / 5.0), np.zeros_like(x)])
    cones = np.array([[10.0, 0.0], [20.0, 0.0]])
    metrics = {"seed": 0, "success": True, "cones_hit": 0, "wrong_side": 0}
    metrics.update(cones_passed=2, cones_total=2, min_clearance_m=1.0)
    return RunResult(
        metrics=metrics,
        true_traj=traj,
        est_traj=traj.copy(),  # a ground-truth pose: belief == truth
        t_s=x / 5.0,
        speed_mps=np.full_like(x, 5.0),
        steer_rad=np.zeros_like(x),
        true_cones_xy_m=cones,
        final_cones_xy_m=cones,
        hit=np.zeros(2, bool),
        map_cones_xy_m=cones,
        path_xy_m=traj[:, :2],
        props=props,
        scenario_name="busy",
    )


def test_map_names_prop_kinds_once_and_draws_belief_over_truth() -> None:
    import matplotlib.pyplot as plt

    # two of every kind, a metre apart: labels at each prop would overlap
    props = [Placement(k, 10.0 + i, 5.0 + j) for i, k in enumerate(PROP_KINDS) for j in (0, 1)]
    fig = map_figure(_result(props))
    try:
        ax = fig.axes[0]
        assert len(ax.texts) == 0  # no label beside any prop
        legend = [t.get_text() for t in ax.get_legend().get_texts()]
        for kind in PROP_KINDS:
            assert legend.count(kind.replace("_", " ")) == 1, kind
        assert set(PROP_KINDS) <= set(PROP_STYLE)
        lines = {ln.get_label(): ln for ln in ax.get_lines()}
        believed, true = lines["driven path (believed)"], lines["driven path (true)"]
        assert believed.get_zorder() > true.get_zorder()
        assert believed.get_linestyle() == "--" and true.get_linewidth() > believed.get_linewidth()
    finally:
        plt.close(fig)


def test_score_labels_of_crowded_far_boxes_do_not_overlap() -> None:
    # nine cones down a straight: boxes shrink towards the horizon and pile up
    boxes = []
    for k, r in enumerate([5, 8, 11, 14, 17, 20, 24, 28, 33]):
        s, u, v = 340.0 / r, 960 + (-1) ** k * 1200 / r, 600 + 1200 / r
        boxes.append([u - s / 2, v - s, u + s / 2, v])
    boxes = np.array(boxes)
    placer = _LabelPlacer(boxes)
    for b in boxes[np.argsort(-(boxes[:, 3] - boxes[:, 1]))]:
        placer.place(b, "0.99")
    rects = placer.taken
    assert len(rects) == len(boxes)
    for i in range(len(rects)):
        for j in range(i):
            assert not _overlap(rects[i], rects[j]), (i, j)


@pytest.fixture(scope="module")
def short_loop():
    scenario, path = load_scenario("slalom_2")
    scenario = with_overrides(scenario, path, perception="ground_truth")
    rec, replay = PlotRecorder(), MeshcatRecorder(every=5)
    loop = ClosedLoop(scenario, path, observers=[rec, replay])
    loop.run(1.5)
    return loop, rec, replay


def test_timeline_count_axis_has_whole_numbers(short_loop, tmp_path, monkeypatch) -> None:
    loop, rec, _ = short_loop
    ticks = {}
    save = plots._save

    def keep(fig, out):
        ticks["count"] = fig.axes[3].get_yticks()
        return save(fig, out)

    monkeypatch.setattr(plots, "_save", keep)
    rec.timeline_png(loop, tmp_path / "timeline.png")
    count = ticks["count"]
    assert len(count) >= 2
    np.testing.assert_array_equal(count, np.round(count))


def test_replay_has_a_colour_key_and_follows_the_car(short_loop) -> None:
    loop, _, replay = short_loop
    html = replay.html()
    assert legend_html() in html
    for _, text in LEGEND:
        assert text in html
    # meshcat aims at the origin; the root moves so that the car stays near it
    clips = {path.lower(): clip for path, clip in replay._sink.anim.clips.items()}
    clip = clips["/meshcat/conesim"]
    assert "position" in clip.tracks
    shift = np.array(clip.tracks["position"].values[-1])[:2]
    car = loop.world.data.xpos[loop.world.chassis_body_id][:2]
    assert np.hypot(*(car + shift)) < 10.0  # the look-at point is within 10 m of the car
