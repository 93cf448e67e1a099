"""Sensor faults (``[faults]``): off by default, each seeded, and the stack survives them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from conesim.loop import ClosedLoop
from conesim.msgs import PointCloud
from conesim.rng import component_rng
from conesim.scenario import load_scenario
from sim.sensors.faults import FaultsConfig, _Episodes, _Fifo, blackout_sector

ALL_FAULTS = """
[faults]
lidar_scan_drop_prob = 0.2
lidar_sector_blackout_prob = 0.5
lidar_latency_s = 0.05
lidar_jitter_s = 0.03
lidar_camera_skew_s = 0.02
camera_frame_drop_prob = 0.2
camera_blackout_prob_per_s = 0.2
camera_latency_s = 0.01
camera_jitter_s = 0.01
odometry_jitter_s = 0.02
gnss_jitter_s = 0.1
gnss_outage_prob_per_s = 0.3
gnss_outage_duration_s = 2.0
odometry_spike_prob = 0.1
cone_remove_at_s = 1.0
cone_add_at_s = 0.5
"""
COURSE = """
[course]
type = "slalom"
count = 3
spacing_m = 10.0
first_cone_m = 10.0
[controller]
target_speed_mps = 3.0
"""


def test_default_is_off_and_the_loop_takes_the_old_path() -> None:
    assert not FaultsConfig().active
    for key in ("lidar_scan_drop_prob", "gnss_jitter_s", "odometry_spike_prob"):
        assert FaultsConfig(**{key: 0.1}).active, key
    assert FaultsConfig(cone_add_at_s=3.0).active
    assert not FaultsConfig(gnss_outage_duration_s=9.0).active  # a size alone is not a fault
    scenario, path = load_scenario("slalom_2")
    assert ClosedLoop(scenario, path, seed=0).faults is None


def test_sector_blackout_removes_only_that_sector() -> None:
    az = np.radians(np.arange(0, 360, 1.0))
    xyz = np.stack([np.cos(az), np.sin(az), np.zeros_like(az)], axis=1).astype(np.float32)
    n = len(az)
    cloud = PointCloud(
        xyz, np.zeros(n, np.uint8), np.zeros(n, np.uint8), np.zeros(n), 0.0, np.eye(4)
    )
    out = blackout_sector(cloud, 0.0, np.radians(90.0))
    kept = np.degrees(np.arctan2(out.xyz_m[:, 1], out.xyz_m[:, 0]))
    assert len(out.xyz_m) == len(out.t_s) == n - 89 and (np.abs(kept) > 44.9).all()


def test_jitter_never_reorders_and_outages_are_seeded() -> None:
    fifo = _Fifo(0.1, 0.5, np.random.default_rng(0))
    for k in range(50):
        fifo.push(0.02 * k, k)
    got = [x for t in np.arange(0, 3, 0.02) for x in fifo.due(float(t))]
    assert got == list(range(50))
    a = _Episodes(0.3, 2.0, component_rng(1, "faults/gnss_outage"))
    b = _Episodes(0.3, 2.0, component_rng(1, "faults/gnss_outage"))
    ta = [a.active(t) for t in np.arange(0, 20, 0.2)]
    assert ta == [b.active(t) for t in np.arange(0, 20, 0.2)] and any(ta) and not all(ta)


def _loop(tmp_path: Path, text: str) -> ClosedLoop:
    f = tmp_path / "faults.toml"
    f.write_text(text)
    scenario, path = load_scenario(f)
    return ClosedLoop(scenario, path, seed=3)


def test_estimation_faults_run_repeatably_on_gnss(tmp_path: Path) -> None:
    text = COURSE + '[perception]\nsource = "ground_truth"\n[estimation]\nsource = "gnss"\n'
    text += ALL_FAULTS
    runs = [_loop(tmp_path, text).run(6.0).metrics for _ in range(2)]
    for m in runs:
        m.pop("wall_time_s"), m.pop("real_time_factor"), m.pop("timing_ms")
    assert runs[0] == runs[1]
    f = runs[0]["faults"]
    assert f["odometry_spikes"] > 0 and f["gnss_fixes_lost"] > 0
    assert "cone_removed" in f and "cone_added" in f and runs[0]["cones_total"] == 4
    assert "aborted" not in runs[0]


def test_perception_faults_do_not_crash_the_stack(tmp_path: Path) -> None:
    loop = _loop(tmp_path, COURSE + ALL_FAULTS)
    m = loop.run(4.0).metrics
    f = m["faults"]
    assert f["lidar_scans_dropped"] > 0 and f["lidar_sectors_blacked_out"] > 0
    assert f["camera_frames_lost"] > 0
    assert "aborted" not in m and m["sim_time_s"] == pytest.approx(4.0, abs=0.03)
