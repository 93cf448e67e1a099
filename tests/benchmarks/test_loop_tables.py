"""benchmarks/loop.py's tables read in an 80-column terminal."""

from __future__ import annotations

import importlib.util
import io
import sys
from pathlib import Path

import pytest

pytest.importorskip("rich")

_LOOP = Path(__file__).resolve().parents[2] / "benchmarks" / "loop.py"
STAGES = (
    "control", "estimation", "lidar", "mapping", "perception", "perception.candidates",
    "perception.classify", "perception.crops", "physics", "planning",
)  # fmt: skip
CASTERS = (
    "scan, embree backend, 2 threads",
    "scan, embree backend, 1 thread",
    "scan, mujoco backend",
    "bare mj_multiRay, 50 per-tick calls",
    "bare embreex casts (float32 first hits)",
)


@pytest.fixture(scope="module")
def loop_py():
    spec = importlib.util.spec_from_file_location("benchmarks_loop", _LOOP)
    module = importlib.util.module_from_spec(spec)
    old_path = list(sys.path)
    try:
        spec.loader.exec_module(module)
    finally:
        sys.path[:] = old_path
    return module


def _render(tables) -> list[str]:
    from rich.console import Console

    out = io.StringIO()
    con = Console(width=80, file=out, color_system=None)
    for t in tables:
        con.print(t)
    return out.getvalue().splitlines()


def test_loop_and_lidar_tables_fit_80_columns(loop_py) -> None:
    # three codes (this checkout and two --compare revisions), a full-perception run's ten
    # stages, two rounds
    codes = ("this checkout", "cfc59a5", "16e24d2")
    run = {"rtf": 1.5, "stages": {s: 0.012345 for s in STAGES}}
    results = {c: {"busy_street": [run, run]} for c in codes}
    # the LiDAR rows of each code (--compare: each its own process, two rounds)
    rows = {k: (0.0123, 0.0119) for k in CASTERS}
    lidar = {c: {"busy_street": [rows, rows]} for c in codes}
    lines = _render(
        loop_py.loop_tables(results, ["busy_street"], 2, 10.0, 2.5) + loop_py.lidar_tables(lidar)
    )
    text = "\n".join(lines)
    assert max(len(line) for line in lines) <= 80
    assert "…" not in text
    # every stage and code whole, the numbers unbroken (12.3 ms per simulated s; a
    # scan's 12.30 ms, 1.00x the bare casts)
    for word in (*STAGES, *codes, "real-time factor", "12", "1.50", "1.00", "12.30 (1.00)"):
        assert word in text
    # a caster's name may wrap, but each of its words is there
    for name in CASTERS:
        for word in name.split():
            assert word in text
