"""Every verb explains itself; bad overrides are one-line errors with exit 2."""

from __future__ import annotations

import subprocess
import sys

import pytest

from conesim.cli import build_parser, main

VERBS = ("run", "validate", "sweep", "dataset", "train", "eval-classifiers", "eval-detection")


@pytest.mark.parametrize("verb", VERBS)
def test_every_verb_has_help(verb: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as e:
        main([verb, "--help"])
    assert e.value.code == 0
    assert len(capsys.readouterr().out) > 100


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
