"""Sweeps: the Wilson interval, the output schema, per-seed determinism across workers."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

from conesim.cli import main
from conesim.tools.sweep import RUN_FIELDS, ray_available, summarise, sweep, wilson_interval

SCENARIO = "slalom_2_vio_drift"
DURATION_S = 2.0  # enough to map both cones and start the slalom; keeps the test short


def test_wilson_interval_hand_values() -> None:
    # k = 1, n = 3, z = 1.96: denom = 1 + 3.8415 / 3 = 2.2805,
    # centre = (0.3333 + 0.6402) / 2.2805 = 0.4269,
    # half = 0.8595 * sqrt(0.07407 + 0.10671) = 0.3654 -> (0.0615, 0.7923).
    lo, hi = wilson_interval(1, 3)
    assert lo == pytest.approx(0.0615, abs=1e-4) and hi == pytest.approx(0.7923, abs=1e-4)
    # All 30 succeed: (30 / 33.84, 1) = (0.8865, 1.0).
    lo, hi = wilson_interval(30, 30)
    assert lo == pytest.approx(0.8865, abs=1e-4) and hi == pytest.approx(1.0)


def test_summary_counts() -> None:
    recs = [
        {"success": True, "cones_hit": 0, "min_clearance_m": 0.5, "clearance_m": [0.5, 0.9],
         "final_position_error_m": 0.1},
        {"success": False, "cones_hit": 2, "min_clearance_m": -0.2, "clearance_m": [-0.2, 0.1],
         "final_position_error_m": 1.1},
    ]  # fmt: skip
    s = summarise("x", recs)
    assert s["runs"] == 2 and s["successes"] == 1 and s["success_rate"] == 0.5
    assert s["cones_hit_per_run_mean"] == 1.0 and s["cones_hit_per_run_hist"] == {0: 1, 2: 1}
    assert s["clearance_m"]["min"] == -0.2 and s["clearance_m"]["max"] == 0.9


def _deterministic(records: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "wall_time_s"} for r in records]


def test_sweep_cli_schema_and_same_results_for_1_and_2_workers(tmp_path: Path) -> None:
    out = tmp_path / "sw"
    r = subprocess.run(
        [sys.executable, "-m", "conesim", "sweep", SCENARIO, "--seeds", "3", "--workers", "2",
         "--duration", str(DURATION_S), "--out", str(out), "--quiet"],
        capture_output=True, text=True,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "95 % interval" in r.stdout
    doc = json.loads((out / "sweep.json").read_text())
    assert set(doc) == {"summary", "meta", "runs"}
    s = doc["summary"]
    for key in ("runs", "successes", "success_rate", "success_rate_ci95", "cones_hit_per_run_mean",
                "cones_hit_per_run_hist", "min_clearance_m", "clearance_m"):  # fmt: skip
        assert key in s
    assert s["runs"] == 3 and [run["seed"] for run in doc["runs"]] == [0, 1, 2]
    assert set(RUN_FIELDS) <= set(doc["runs"][0])
    with (out / "sweep.csv").open() as f:
        rows = list(csv.reader(f))
    assert tuple(rows[0]) == RUN_FIELDS and len(rows) == 4
    # The same seeds in one process, serially: identical per-seed results.
    serial = sweep(SCENARIO, [0, 1, 2], workers=1, duration_s=DURATION_S)
    assert _deterministic(serial.records) == _deterministic(doc["runs"])


def test_sweep_bad_arguments_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    for args in (["--seeds", "0"], ["--workers", "0"], ["--backend", "mpi"]):
        try:  # argparse checks the numbers (SystemExit), the verb the rest
            rc = main(["sweep", SCENARIO, *args, "--out", str(tmp_path)])
        except SystemExit as e:
            rc = e.code
        assert rc == 2, args
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1 and args[0] in lines[0]
    assert main(["sweep", "no_such_scenario", "--out", str(tmp_path)]) == 2
    assert "no such scenario" in capsys.readouterr().err


@pytest.mark.skipif(ray_available(), reason="ray is installed: the missing-ray message is moot")
def test_ray_backend_without_ray_is_a_one_line_error(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    assert main(["sweep", SCENARIO, "--backend", "ray", "--out", str(tmp_path)]) == 2
    assert "ray is not installed" in capsys.readouterr().err


@pytest.mark.skipif(
    not ray_available(), reason="optional extra 'ray' not installed (pip install -e '.[ray]')"
)
def test_ray_backend_gives_the_local_results() -> None:
    local = sweep(SCENARIO, [0, 1], workers=1, duration_s=DURATION_S)
    remote = sweep(SCENARIO, [0, 1], workers=2, backend="ray", duration_s=DURATION_S)
    assert _deterministic(local.records) == _deterministic(remote.records)
