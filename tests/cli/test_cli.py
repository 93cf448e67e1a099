"""Every verb explains itself; bad overrides are one-line errors with exit 2."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from conesim.cli import build_parser, main

VERBS = (
    "run",
    "validate",
    "list",
    "show",
    "replay",
    "sweep",
    "dataset",
    "train",
    "eval-classifiers",
    "eval-detection",
)


@pytest.mark.parametrize("verb", VERBS)
def test_every_verb_has_help(verb: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as e:
        main([verb, "--help"])
    assert e.value.code == 0
    assert len(capsys.readouterr().out) > 100


@pytest.mark.parametrize("verb", ("", *VERBS))
def test_help_shows_no_doubled_percent(verb: str, capsys: pytest.CaptureFixture[str]) -> None:
    # argparse %-formats help= strings but prints description= as written: "95%%" there
    # reaches the reader as "95%%".
    with pytest.raises(SystemExit):
        main([verb, "--help"] if verb else ["--help"])
    out = capsys.readouterr().out
    assert "%%" not in out
    assert "usage: conesim" in out


def test_run_help_names_every_file_it_writes(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    for name in ("results.json", "map.png", "camera.png", "timeline.png"):
        assert name in out, name


def test_version_names_the_package_and_mujoco(capsys: pytest.CaptureFixture[str]) -> None:
    import mujoco

    import conesim

    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"conesim {conesim.__version__} (")
    assert f"mujoco {mujoco.__version__}" in out


def test_top_level_help_lists_every_verb() -> None:
    text = build_parser().format_help()
    for verb in VERBS:
        assert verb in text


def test_bad_override_value_exits_2() -> None:
    r = subprocess.run(
        [sys.executable, "-m", "conesim", "run", "slalom_2", "--perception", "lidar_only"],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "--perception" in r.stderr and "ground_truth" in r.stderr


def test_train_ppo_example_help_is_complete() -> None:
    example = Path(__file__).parents[2] / "examples" / "train_ppo.py"
    r = subprocess.run(
        [sys.executable, str(example), "--help"], capture_output=True, text=True, timeout=120
    )
    assert r.returncode == 0, r.stderr
    description = r.stdout.split("\n\n", 1)[1].split("options:")[0]
    # the whole docstring, not its first line cut mid-sentence
    assert description.rstrip().endswith("this shows the wiring.")
    assert "compares the learned policy's return with pure pursuit's." in description
    for option in ("--scenario", "--timesteps", "--direct", "--eval-seeds", "--seed"):
        line = next(x for x in r.stdout.splitlines() if x.strip().startswith(option))
        assert len(line.split()) > 2 or option == "--timesteps", line  # it has a help text


def test_record_sensors_dir_is_in_the_wrote_line(tmp_path: Path, capsys) -> None:
    sensors = tmp_path / "sensors"
    argv = ["run", "slalom_2", "--duration", "1", "--perception", "ground_truth", "--quiet"]
    argv += ["--out", str(tmp_path / "run"), "--record-sensors", str(sensors)]
    assert main([*argv, "--sensors-every", "0.5"]) == 0
    wrote = " ".join(capsys.readouterr().out.split("\nwrote ")[1].split())
    assert f"{sensors}/ (" in wrote and "scans and frames)" in wrote
    assert sorted(p.name for p in sensors.glob("*_cloud.npz"))
