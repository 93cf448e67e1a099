"""``conesim run --bag`` then ``conesim replay``, as the README says, in both storages."""

from __future__ import annotations

import json

import pytest
from rosbags.highlevel import AnyReader

from conesim.cli import main


@pytest.mark.parametrize(
    ("name", "storage"),
    [("run.db3", []), ("run_dir", ["--bag-storage", "sqlite3"])],
)
def test_run_with_bag_then_replay(tmp_path, name, storage):
    bag = tmp_path / name
    args = ["run", "slalom_2", "--duration", "1.1", "--out", str(tmp_path / "run"), "--quiet"]
    assert main([*args, "--bag", str(bag), *storage]) == 0
    if bag.is_dir():  # a rosbag2 folder that ros2 bag reads
        assert (bag / "metadata.yaml").exists()
        suffix = ".db3" if storage else ".mcap"
        assert (bag / f"{name}{suffix}").exists()
    with AnyReader([bag]) as r:
        topics = {c.topic for c in r.connections}
    assert {"/velodyne_points", "/camera/image_raw/compressed", "/cmd", "/tf_static"} <= topics
    out = tmp_path / "replay"
    assert main(["replay", str(bag), "--out", str(out), "--quiet"]) == 0
    summary = json.loads((out / "replay.json").read_text())
    # [bag] camera_rate_hz = 1: frames at 0 and 1.0 s; of the scans (0.1 ... 1.0 s) the
    # one at 1.0 s has one, the others are skipped
    assert summary["scans"] == 1 and summary["scans_skipped_no_image"] == 9
    assert summary["stored_config"] is True
    for f in ("map.png", "timeline.png"):
        assert (out / f).stat().st_size > 1000


def test_bag_never_overwrites_and_storage_must_fit_the_suffix(tmp_path, capsys):
    args = ["run", "slalom_2", "--duration", "0.1", "--out", str(tmp_path / "o"), "--quiet"]
    (tmp_path / "x.mcap").write_bytes(b"")
    assert main([*args, "--bag", str(tmp_path / "x.mcap")]) == 2
    assert main([*args, "--bag", str(tmp_path / "y.mcap"), "--bag-storage", "sqlite3"]) == 2
    assert main([*args, "--bag", str(tmp_path / "z.bag")]) == 2
    err = capsys.readouterr().err
    assert "exists" in err and "cannot hold sqlite3" in err and ".bag is ROS 1" in err


def test_replay_help_explains_the_mapping_file(capsys):
    with pytest.raises(SystemExit) as e:
        main(["replay", "--help"])
    text = capsys.readouterr().out
    assert e.value.code == 0
    for key in ("[topics]", "[cloud]", "[extrinsics]", 'time = ""', "uint8"):
        assert key in text
