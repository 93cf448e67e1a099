"""The recorder only reads: a run drives bit for bit the same with and without a bag."""

from __future__ import annotations

import numpy as np

from conesim.io.bag import BagRecorder
from conesim.loop import ClosedLoop
from conesim.scenario import load_scenario


def _run(tmp_path, bag: bool):
    scenario, path = load_scenario("slalom_2")  # default camera: direct crops with noise
    rec = BagRecorder(tmp_path / "r.mcap", scenario.bag) if bag else None
    loop = ClosedLoop(scenario, path, observers=[rec] if rec else [])
    if rec is not None:
        rec.attach(loop)
    loop.run(1.2)
    if rec is not None:
        rec.close()
        assert rec.writer.counts["/camera/image_raw/compressed"] == 2  # 0 and 1.0 s
    return loop


def test_a_run_is_the_same_with_and_without_a_bag(tmp_path):
    a, b = _run(tmp_path, False), _run(tmp_path, True)
    for key in ("true_pose", "est_pose", "cmd_steer_rad", "cmd_speed_mps"):
        np.testing.assert_array_equal(np.array(a.log[key]), np.array(b.log[key]), err_msg=key)
    np.testing.assert_array_equal(
        a.autonomy.cone_map.cones_xy_map_m, b.autonomy.cone_map.cones_xy_map_m
    )
    assert len(a.autonomy.cone_map) == 2 and a.camera.gain == b.camera.gain
