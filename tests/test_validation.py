"""Validation is the run's contract (issue 17): what ``validate`` accepts, ``run`` runs;
what it refuses is one line per error, naming file and key, with the value shortened."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conesim.loop import ClosedLoop
from conesim.scenario import MAX_VALUE_CHARS, ScenarioError, build_layout, load_scenario

REPO = Path(__file__).resolve().parents[1]
SLALOM = '[course]\ntype = "slalom"\ncount = 2\n'
CONES = '[course]\ntype = "cones"\ncones = [{ x_m = %s, y_m = 0.0 }]\n'

REFUSED = {
    "nan_cone": (CONES % "nan", "course.cones.0.x_m: must be a finite number"),
    "inf_cone": (CONES % "inf", "course.cones.0.x_m: must be a finite number"),
    "huge_cone": (CONES % "1e300", "course.cones.0.x_m: Input should be less than"),
    "huge_start": ("[vehicle.start]\nx_m = 1e300\n" + SLALOM, "vehicle.start.x_m"),
    "nan_speed": ("[controller]\ntarget_speed_mps = nan\n" + SLALOM, "must be a finite"),
    "timestep": ("[physics]\ntimestep_s = 0.0015\n" + SLALOM, "e.g. 0.00153846 or 0.00142857"),
    "lidar_rate": ("[sensors.lidar]\nrate_hz = 7\n" + SLALOM, "sensors.lidar.rate_hz"),
    "gnss_rate": ("[sensors.gnss]\nrate_hz = 7\n" + SLALOM, "e.g. 7.04225 or 6.94444"),
    "encoder_rate": ("[sensors.encoders]\nrate_hz = 33\n" + SLALOM, "sensors.encoders.rate_hz"),
    "input_px_12": ("[perception]\ninput_px = 12\n" + SLALOM, "perception.input_px: must be 32"),
    "input_px_64": ("[perception]\ninput_px = 64\n" + SLALOM, "perception.input_px: must be 32"),
    "string_count": ('[course]\ntype = "slalom"\ncount = "2"\n', "course.count: Input should"),
    "bool_rate": ("[sensors.lidar]\nrate_hz = true\n" + SLALOM, "valid number (got True)"),
    "duplicate_key": ("seed = 1\nseed = 2\n" + SLALOM, "'seed' is given twice (line 2)"),
    "duplicate_table": (SLALOM + SLALOM, "'[course]' is given twice"),
    "deep": ("a = " + "[" * 500 + "]" * 500 + "\n" + SLALOM, "nested deeper than"),
    "hue_min_max": ("[perception.colour]\nhue_min = 30\nhue_max = 10\n" + SLALOM, "hue_min"),
    "lookahead": (
        "[controller.pure_pursuit]\nlookahead_min_m = 20.0\nlookahead_max_m = 5.0\n" + SLALOM,
        "lookahead_min_m: must be <= lookahead_max_m",
    ),
    "candidate_range": (
        "[perception.candidates]\nrange_min_m = 9.0\nrange_max_m = 5.0\n" + SLALOM,
        "perception.candidates.range_min_m",
    ),
    "too_many_cones": (
        '[course]\ntype = "cones"\ncones = ['
        + ", ".join(f"{{ x_m = {i}.0, y_m = 0.0 }}" for i in range(2000))
        + "]\n",
        "course.cones: List should have at most 500",
    ),
    "long_name": ('name = "' + "x" * 100_000 + '"\n' + SLALOM, "name: String should have"),
    "control_char": ('[course]\ntype = "\\u001e"\ncount = 2\n', "Input tag '\\x1e'"),
    "missing_weights": ('[perception]\nweights = "/no/such.pt"\n' + SLALOM, "no such file"),
}


@pytest.mark.parametrize("case", sorted(REFUSED))
def test_refused_in_one_short_line(tmp_path: Path, case: str) -> None:
    text, expected = REFUSED[case]
    f = tmp_path / f"{case}.toml"
    f.write_text(text, encoding="utf-8")
    with pytest.raises(ScenarioError) as e:
        load_scenario(f)
    msg = str(e.value)
    assert msg.startswith(f"{f}: ") and expected in msg and "\n" not in msg, msg
    assert len(msg) < len(str(f)) + 250, msg


def test_every_error_is_listed_and_values_are_shortened(tmp_path: Path) -> None:
    f = tmp_path / "many.toml"
    f.write_text(
        f'name = "{"y" * 5000}"\nseed = -1\n[controller]\ntarget_speed_mps = 99.0\n' + SLALOM
    )
    with pytest.raises(ScenarioError) as e:
        load_scenario(f)
    assert len(e.value.lines) == 3 and "[and 2 more errors]" in str(e.value)
    assert all(len(line) < len(str(f)) + 100 + MAX_VALUE_CHARS for line in e.value.lines)
    r = subprocess.run(
        [sys.executable, "-m", "conesim", "validate", str(f)],
        capture_output=True,
        text=True,
        cwd=REPO,
        env={**os.environ, "COLUMNS": "1000"},
    )
    assert r.returncode == 2 and r.stdout.count("invalid") == 3, r.stdout


SHIPPED = REPO / "assets" / "models" / "cone_cnn.pt"


@pytest.mark.parametrize(
    "content",
    [b"", b"\x00" * 100, os.urandom(256), b"\xef\xbb\xbf", SHIPPED.read_bytes()[:2000]],
    ids=["empty", "zeros", "random", "bom", "truncated"],
)
def test_weights_that_are_not_weights_are_refused(tmp_path: Path, content: bytes) -> None:
    side = REPO / "assets" / "models" / "cone_cnn.json"
    (tmp_path / "w.pt").write_bytes(content)
    (tmp_path / "w.json").write_text(side.read_text())
    f = tmp_path / "s.toml"
    f.write_text(f'[perception]\nweights = "{tmp_path / "w.pt"}"\n' + SLALOM)
    with pytest.raises(ScenarioError) as e:
        load_scenario(f)
    msg = str(e.value)
    assert "perception.weights" in msg and "weights_only=False" not in msg and "\n" not in msg


def test_weights_without_sidecar_name_the_sidecar(tmp_path: Path) -> None:
    w = tmp_path / "w.pt"
    w.write_bytes((REPO / "assets" / "models" / "cone_cnn.pt").read_bytes())
    f = tmp_path / "s.toml"
    f.write_text(f'[perception]\nweights = "{w}"\n' + SLALOM)
    with pytest.raises(ScenarioError, match=r"no sidecar .*w\.json"):
        load_scenario(f)


def test_negative_zero_jitter_runs(tmp_path: Path) -> None:
    """Found by the fuzz: ``-0.0`` passed ``ge=0`` and ``rng.uniform`` then raised."""
    f = tmp_path / "z.toml"
    f.write_text(SLALOM + "lateral_jitter_m = -0.0\nspacing_jitter_m = -0.0\n")
    scenario, p = load_scenario(f)
    assert len(build_layout(scenario, p, np.random.default_rng(0)).cones) == 2


def test_a_bom_is_read(tmp_path: Path) -> None:
    f = tmp_path / "bom.toml"
    f.write_bytes(b"\xef\xbb\xbf" + SLALOM.encode())
    assert load_scenario(f)[0].course.count == 2


def test_what_validates_builds(tmp_path: Path) -> None:
    """Rates that divide the physics step validate and construct."""
    f = tmp_path / "rates.toml"
    f.write_text(
        "[physics]\ntimestep_s = 0.001\n[sensors.lidar]\nrate_hz = 8\n"
        '[estimation]\nsource = "bicycle"\n[sensors.encoders]\nrate_hz = 40\n'
        '[perception]\nsource = "ground_truth"\n' + SLALOM
    )
    scenario, p = load_scenario(f)
    loop = ClosedLoop(scenario, p, seed=0, sensors=True)
    loop.control_step()
    loop.close()


@pytest.mark.parametrize(
    "argv",
    [
        ["run", "slalom_2", "--duration", "nan"],
        ["run", "slalom_2", "--duration", "inf"],
        ["run", "slalom_2", "--duration", "-1"],
        ["run", "slalom_2", "--seed", "-1"],
        ["sweep", "slalom_2", "--min-success-rate", "nan"],
        ["sweep", "slalom_2", "--workers", "0"],
        ["sweep", "slalom_2", "--duration", "nan"],
        ["eval-detection", "slalom_2", "--seed-start", "-1"],
        ["dataset", "--split", "train", "--n", "2", "--seed", "-1", "--out", "x"],
    ],
)
def test_cli_numbers_are_checked(argv: list[str]) -> None:
    from conesim.cli import main

    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2


def test_dev_zero_as_a_scenario_is_one_line() -> None:
    with pytest.raises(ScenarioError, match="not a regular file"):
        load_scenario("/dev/zero")


def test_a_nan_in_a_track_file_never_hangs_a_run(tmp_path: Path) -> None:
    """Track CSV values are the track reader's to refuse (issue 14); whatever it lets
    through, the run ends at once (the watchdog) with exit 1 or is refused with exit 2."""
    (tmp_path / "tracks").mkdir()
    rows = (REPO / "scenarios" / "tracks" / "acceleration.csv").read_text().splitlines()
    rows[2] = "blue,nan,1.5,0.0,0.01,0.01,0.0"
    (tmp_path / "tracks" / "t.csv").write_text("\n".join(rows) + "\n")
    f = tmp_path / "t.toml"
    f.write_text('[course]\ntype = "track"\nfile = "tracks/t.csv"\n')
    r = subprocess.run(
        [sys.executable, "-m", "conesim", "run", str(f), "--perception", "ground_truth",
         "--out", str(tmp_path / "out"), "--quiet"],
        capture_output=True, text=True, cwd=REPO, timeout=120,
    )  # fmt: skip
    assert r.returncode in (1, 2) and "Traceback" not in r.stderr, r.stderr[-2000:]


@pytest.mark.parametrize("select", ["tags = []", "first = 100000"])
def test_a_track_course_with_no_cones_is_one_line(tmp_path: Path, select: str) -> None:
    """Found by the fuzz (a course with zero cones was an IndexError)."""
    (tmp_path / "tracks").mkdir()
    csv = (REPO / "scenarios" / "tracks" / "acceleration.csv").read_text()
    (tmp_path / "tracks" / "t.csv").write_text(csv)
    f = tmp_path / "t.toml"
    f.write_text(f'[course]\ntype = "track"\nfile = "tracks/t.csv"\n{select}\n')
    with pytest.raises(ScenarioError) as e:
        load_scenario(f)
    assert str(e.value).startswith(f"{f}: course") and "\n" not in str(e.value)
