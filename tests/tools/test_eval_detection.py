"""eval-detection on one short closed-loop run (full perception) and its baseline check."""

from __future__ import annotations

import json

import pytest

from conesim.cli import main
from conesim.tools.eval_detection import compare_baseline


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("det")
    impossible = {
        "slalom_2": {
            "bins": {"0-10m": {"candidate_recall": 2.0, "detection_recall": None}},
            "false_cones": -1,
            "map_recall_passed_min": None,
        }
    }
    (d / "impossible.json").write_text(json.dumps(impossible))
    argv = ["eval-detection", "slalom_2", "--duration", "8", "--out", str(d), "--quiet"]
    rc = main([*argv, "--write-baseline", str(d / "base.json"), "--baseline",
               str(d / "impossible.json")])  # fmt: skip
    return rc, d


def test_report_from_truth(short_run):
    rc, d = short_run
    rep = json.loads((d / "detection.json").read_text())
    (run,) = rep["runs"]
    # 8 s at up to 3 m/s: the first cone (15 m ahead) is passed and mapped, nothing false
    assert run["cones_passed"] >= 1 and run["map_recall_passed"] == 1.0
    assert run["false_cones"] == 0
    assert run["map_error_median_m"] < 0.05 and run["sensor_error_median_m"] < 0.05
    assert run["bins"]["0-10m"]["candidate_recall"] >= 0.9
    assert run["timing_ms"]["perception.classify"] > 0
    assert (d / "detection.md").read_text().startswith("| scenario")


def test_baseline_regression_exits_1_and_names_the_bin(short_run, capsys):
    rc, d = short_run
    assert rc == 1  # recall 2.0 and -1 false cones cannot be matched
    base = json.loads((d / "base.json").read_text())
    assert compare_baseline(base, base, 0.0) == []
    worse = json.loads(json.dumps(base))
    worse["slalom_2"]["bins"]["0-10m"]["candidate_recall"] = 0.5
    worse["slalom_2"]["false_cones"] = 2
    fails = compare_baseline(worse, base, 0.05)
    assert any("bin 0-10m: candidate_recall dropped" in f for f in fails)
    assert any("false cones in map rose 0 -> 2" in f for f in fails)


def test_bad_scenario_is_exit_2():
    assert main(["eval-detection", "no_such_scenario", "--quiet"]) == 2


def test_baseline_checks_fail_for_a_missing_scenario_and_for_failed_runs() -> None:
    """A baseline that lacks the scenario, or runs that failed, are not "no regression"."""
    run = {
        "seeds": [0, 1],
        "success": 2,
        "bins": {"0-10m": {"candidate_recall": 1.0, "detection_recall": 1.0, "visible": 5}},
        "false_cones": 0,
        "map_recall_passed_min": 1.0,
    }
    assert compare_baseline({"slalom_2": run}, {"slalom_2": run}, 0.05) == []
    (line,) = compare_baseline({"slalom_10": run}, {"slalom_2": run}, 0.05)
    assert line.startswith("slalom_10: not in the baseline")
    failed = {**run, "success": 0}
    (line,) = compare_baseline({"slalom_2": failed}, {"slalom_2": run}, 0.05)
    assert "2 of 2 runs failed" in line
    aborted = {**run, "aborted": 1}
    assert any(
        "aborted" in f for f in compare_baseline({"slalom_2": aborted}, {"slalom_2": run}, 0.05)
    )


def test_train_default_out_is_not_the_shipped_weights() -> None:
    from conesim.cli import build_parser

    args = build_parser().parse_args(["train", "--data", "d"])
    assert "assets" not in args.out and args.out.endswith(".pt")
