"""The writer thread writes the bag the serial path writes, byte for byte."""

from __future__ import annotations

import numpy as np

from conesim.io import cdr, ros
from conesim.io.bag import BagRecorder
from conesim.loop import ClosedLoop
from conesim.scenario import load_scenario, with_overrides


def _record(path, threaded: bool) -> BagRecorder:
    # every topic group: the camera and the GNSS EKF's wheel odometry and fixes
    scenario, scenario_path = load_scenario("slalom_2_gnss")
    scenario = with_overrides(scenario, scenario_path, perception="full")
    rec = BagRecorder(path, scenario.bag, threaded=threaded)
    loop = ClosedLoop(scenario, scenario_path, observers=[rec])
    rec.attach(loop)
    loop.run(2.1)
    rec.close()
    return rec


def test_threaded_and_serial_bags_are_the_same_bytes(tmp_path):
    # the same name in two folders (metadata.yaml, inside the MCAP, names the file)
    a, b = tmp_path / "serial" / "run.mcap", tmp_path / "threaded" / "run.mcap"
    serial, threaded = _record(a, threaded=False), _record(b, threaded=True)
    assert serial.writer.counts == threaded.writer.counts
    # frames at 0, 1 and 2 s; wheel odometry and fixes: the GNSS EKF's inputs
    assert threaded.writer.counts["/camera/image_raw/compressed"] == 3
    assert {"/vehicle/wheel_odometry", "/gnss/fix", "/path"} <= threaded.writer.counts.keys()
    assert a.read_bytes() == b.read_bytes()
    assert sorted(p.name for p in b.parent.iterdir()) == ["run.mcap"]  # no .part left


def test_sequence_templates_match_rosbags_byte_for_byte():
    ts = ros.typestore()
    rng = np.random.default_rng(3)
    classes = list(ros.CONE_COLOURS)
    clouds = []
    # 0-5: the lead element and the first blocks; 401: a long path
    for n in (0, 1, 2, 3, 4, 5, 17, 401):
        t_s, xy = rng.uniform(0, 3000), rng.normal(scale=40, size=(n, 2))
        ref = ts.serialize_cdr(ros.path_msg(t_s, "map", xy), "nav_msgs/msg/Path")
        assert cdr.path_cdr(t_s, "map", xy) == bytes(ref)
        cls = [classes[i] for i in rng.integers(0, len(classes), n)]
        ref = ts.serialize_cdr(
            ros.cone_markers(t_s, "base_link", "detections", xy, cls),
            "visualization_msgs/msg/MarkerArray",
        )
        assert cdr.cone_markers_cdr(t_s, "base_link", "detections", xy, cls) == bytes(ref)
        xyz = rng.normal(scale=20, size=(n, 3)).astype(np.float32)
        inten, ring = rng.integers(0, 256, n).astype(np.uint8), rng.integers(0, 16, n)
        fire_s = t_s + np.sort(rng.uniform(0, 0.1, n))
        ref = ts.serialize_cdr(
            ros.cloud_msg(xyz, inten, ring, fire_s), "sensor_msgs/msg/PointCloud2"
        )
        assert cdr.cloud_cdr(xyz, inten, ring, fire_s) == bytes(ref)
        clouds.append((xyz, inten, ring, fire_s, bytes(ref)))
    buf = bytearray()  # one buffer for every scan, growing and shrinking
    for xyz, inten, ring, fire_s, ref in clouds + clouds[::-1]:
        assert cdr.cloud_cdr(xyz, inten, ring, fire_s, out=buf) is buf
        assert buf == ref


def test_a_failing_writer_thread_is_reported(tmp_path):
    import pytest

    from conesim.io.writer import BagWriter

    w = BagWriter(tmp_path / "x.mcap", threaded=True)

    def broken() -> bytes:
        raise ValueError("boom")

    w.submit("/cmd", 0.0, broken)
    with pytest.raises(RuntimeError, match="bag writer: boom"):
        w.close()
