"""The ground-truth detector and pose sensor: what they report is the truth, computed
on floats exactly as on arrays."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from conesim.loop import ClosedLoop
from conesim.msgs import VehicleCommand
from conesim.scenario import load_scenario
from sim.sensors.ground_truth import GroundTruthDetector, GroundTruthDetectorConfig
from sim.world import WORLD_GEOMGROUP


def _array_detections(det: GroundTruthDetector) -> tuple[np.ndarray, np.ndarray]:
    """The visible cones and their positions in ``base`` as numpy computes them."""
    w, m, d = det._world, det._world.model, det._world.data
    vec = d.xpos[w.cone_body_ids]
    cones = vec[:, :2].copy()
    origin = d.site_xpos[w.lidar_site_id].copy()
    vec[:, 2] += 0.15
    vec -= origin
    local = vec @ d.site_xmat[w.lidar_site_id].reshape(3, 3)
    x, y = local[:, 0], local[:, 1]
    ok = (x > 0.0) & (np.abs(y) <= x * det._tan_half_fov)
    ok &= x * x + y * y <= det.config.range_max_m**2
    geomid = np.zeros(1, dtype=np.int32)
    visible = []
    for i in np.flatnonzero(ok).tolist():
        mujoco.mj_ray(m, d, origin, vec[i], WORLD_GEOMGROUP, 1, w.chassis_body_id, geomid)
        if geomid[0] >= 0 and w.geom_cone_index[geomid[0]] == i:
            visible.append(i)
    idx = np.array(visible, dtype=np.int64)
    return idx, w.vehicle_pose().transform_to_base(cones[idx])


def test_detections_are_the_array_transform_bit_for_bit() -> None:
    scenario, path = load_scenario("slalom_10")
    loop = ClosedLoop(scenario, path, seed=0)
    det = GroundTruthDetector(loop.world, GroundTruthDetectorConfig())
    seen = 0
    for k in range(200):  # a weave through the slalom: cones enter and leave the view
        loop.control_step(VehicleCommand(steer_rad=0.3 * math.sin(0.05 * k), speed_mps=5.0))
        idx, xy = _array_detections(det)
        np.testing.assert_array_equal(det.visible_cones(), idx)
        got = det.detect()
        assert len(got) == len(idx)
        seen += len(got)
        if got:
            np.testing.assert_array_equal(np.array([g.xy_base_m for g in got]), xy)
            assert [g.range_m for g in got] == [math.hypot(*r) for r in xy.tolist()]
    assert seen > 100
