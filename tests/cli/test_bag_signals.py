"""A run that is interrupted or killed keeps its bag.

SIGINT and SIGTERM mid-run: the recorder finishes the bag (every message decodes with the
independent mcap reader) and the run exits 130 / 143 with one line. SIGKILL leaves
``FILE.part``, which ``conesim replay`` reads as far as its complete records go.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from conesim.cli import main
from conesim.io.reader import Bag, BagError
from conesim.io.writer import BagWriter


def _start_run(tmp_path: Path) -> tuple[subprocess.Popen, Path]:
    """``conesim run slalom_2 --bag`` for far longer than the test waits; returns once
    the bag's first chunk (~1 MB, written at ~0.4 s simulated) is on disk."""
    bag = tmp_path / "run.mcap"
    out = tmp_path / "out"
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    args = ["run", "slalom_2", "--duration", "60", "--bag", str(bag), "--out", str(out)]
    proc = subprocess.Popen(
        [sys.executable, "-m", "conesim", *args, "--quiet"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    inner = tmp_path / "run.mcap.part" / "run.mcap.part.mcap"
    deadline = time.monotonic() + 120
    while not (inner.exists() and inner.stat().st_size > 2_000_000):
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"the run never got going: {proc.communicate()[1][-2000:]}")
        time.sleep(0.1)
    return proc, bag


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_an_interrupted_run_closes_its_bag(tmp_path, sig, code):
    proc, bag = _start_run(tmp_path)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == code, err
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("interrupted at "), err
    assert str(bag) in lines[0]
    # (failed twice in ~40 runs of the suite on 2026-12-16, not reproduced since: what
    # was on disk then is in the message)
    on_disk = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*"))
    assert bag.is_file() and not (tmp_path / "run.mcap.part").exists(), (on_disk, err)
    with open(bag, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        counts = Counter(ch.topic for _, ch, _, m in reader.iter_decoded_messages() if m)
    assert counts["/velodyne_points"] >= 8 and counts["/cmd"] >= 40
    assert counts["/conesim/stack_config"] == counts["/tf_static"] == 1
    assert json.loads((tmp_path / "out" / "results.json").read_text())["interrupted"] is True


def test_a_killed_runs_part_bag_replays(tmp_path, capsys):
    proc, bag = _start_run(tmp_path)
    proc.kill()
    proc.communicate(timeout=60)
    part = tmp_path / "run.mcap.part"
    assert not bag.exists() and part.is_dir()
    out = tmp_path / "replay"
    assert main(["replay", str(part), "--out", str(out), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "an unfinished bag" in err and len(err.strip().splitlines()) == 1
    summary = json.loads((out / "replay.json").read_text())
    u = summary["unfinished"]
    # the first chunk at least (~1.1 MB); the kill may cut the chunk being written
    assert u["bytes_read"] > 1_000_000
    assert u["bytes_read"] + u["bytes_cut_off"] == (part / "run.mcap.part.mcap").stat().st_size
    assert summary["bag_duration_s"] > 0.3
    assert summary["scans"] + summary["scans_skipped_no_image"] >= 3


def test_an_unfinished_sqlite3_bag_says_why_it_holds_nothing(tmp_path):
    w = BagWriter(tmp_path / "run.db3", threaded=False)
    w.write_raw("/cmd", 0.0, b"\0" * 8)  # never closed, as if killed
    with pytest.raises(BagError, match="unfinished sqlite3 bag") as e:
        Bag(tmp_path / "run.db3.part")
    assert "\n" not in str(e.value) and "MCAP" in str(e.value)
