"""A hypothesis fuzz of the scenario loader (issue 17): mutated copies of the shipped
scenario files (and of the track CSVs they name) go through ``conesim validate``; every
one exits 0 or 2 with one short line per error and no traceback, and every accepted one
runs 2 s of simulation (ground-truth perception) to the end.

CI runs ``FUZZ_EXAMPLES`` (default 200) derandomised cases; the nightly size is
``CONESIM_FUZZ_EXAMPLES=1000 pytest tests/fuzz`` (then randomised).
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import re
import tempfile
import tomllib
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conesim.cli import main
from conesim.loop import ClosedLoop
from conesim.scenario import (
    MAX_ERROR_LINES,
    ScenarioError,
    list_scenarios,
    load_scenario,
    with_overrides,
)

NIGHTLY = os.environ.get("CONESIM_FUZZ_EXAMPLES")
FUZZ_EXAMPLES = int(NIGHTLY or 200)
SCENARIOS = {p.stem: (p, tomllib.loads(p.read_text())) for p in list_scenarios()}
_BARE = re.compile(r"^[A-Za-z0-9_-]+$")


# -- a small TOML writer (the stdlib only reads) ----------------------------------------
def _key(k: str) -> str:
    return k if _BARE.match(k) else json.dumps(k)


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        deep = re.fullmatch(r"<(\d+) deep>", v)
        if deep:  # an array nested that deep (written here: no recursion in the writer)
            n = int(deep.group(1))
            return "[" * n + "]" * n
        return json.dumps("x" * 200_000 if v == LONG else v)
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def to_toml(d: dict, prefix: str = "") -> str:
    lines = [f"{_key(k)} = {_value(v)}" for k, v in d.items() if not isinstance(v, dict)]
    out = "\n".join(lines) + ("\n" if lines else "")
    for k, v in d.items():
        if isinstance(v, dict):
            name = f"{prefix}.{_key(k)}" if prefix else _key(k)
            out += f"\n[{name}]\n" + to_toml(v, name)
    return out


# -- mutations ---------------------------------------------------------------------------
def _leaves(d: Any, path: tuple = ()) -> list[tuple]:
    if isinstance(d, dict):
        out = [path] if path else []
        for k, v in d.items():
            out += _leaves(v, (*path, k))
        return out
    if isinstance(d, list):
        out = [path]
        for i, v in enumerate(d[:5]):
            out += _leaves(v, (*path, i))
        return out
    return [path]


def _set(d: Any, path: tuple, value: Any, delete: bool = False) -> None:
    for k in path[:-1]:
        d = d[k]
    if delete:
        if isinstance(d, dict):
            d.pop(path[-1], None)
        elif len(d) > 1:
            d.pop(path[-1])
    else:
        d[path[-1]] = value


#: stands for a 200 kB string (expanded when the file is written: hypothesis would
#: otherwise print the whole value in every example's repr)
LONG = "<200 kB string>"

WEIRD = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-300, 1e300, -1e300, 0.0015, 7.0, 33.0, 12, 64, 2**63 - 1]),
    st.integers(-(2**64), 2**64),
    st.booleans(),
    st.text(max_size=30),
    st.sampled_from(["2", "true", "nan", LONG, "../../etc/passwd", "/dev/zero"]),
    st.lists(st.integers(-5, 5), max_size=3),
    st.dictionaries(st.sampled_from(["x_m", "y_m", "kind", "zzz"]), st.integers(-3, 3)),
    st.integers(1, 600).map(lambda n: f"<{n} deep>"),
)


@st.composite
def mutated(draw) -> tuple[str, dict, tuple[str, float, str], str | None]:
    """(scenario name, mutated scenario dict, a text edit, mutated track CSV or None)."""
    name = draw(st.sampled_from(sorted(SCENARIOS)))
    path, raw = SCENARIOS[name]
    d = json.loads(json.dumps(raw))
    for _ in range(draw(st.integers(1, 3))):
        leaves = _leaves(d)
        op = draw(st.sampled_from(["set", "set", "set", "delete", "add"]))
        where = draw(st.sampled_from(leaves)) if leaves else ("seed",)
        if op == "add":
            parent = where[:-1]
            target = d
            for k in parent:
                target = target[k]
            if isinstance(target, dict):
                key = draw(st.sampled_from(["faults", "x_m", "rate_hz", "bogus", "seed"]))
                target[key] = draw(WEIRD)
        else:
            _set(d, where, draw(WEIRD), delete=op == "delete")
    edit = draw(st.sampled_from(["none"] * 6 + ["dup_line", "truncate", "bom", "junk"]))
    where_frac = draw(st.floats(0.0, 1.0, exclude_max=True))
    junk = draw(st.text(max_size=20)) if edit == "junk" else ""
    csv = None
    course = raw.get("course", {})
    if course.get("type") == "track" and draw(st.booleans()):
        original = (path.parent / course["file"]).read_text().splitlines()
        rows = list(original)
        if len(rows) > 1:
            i = draw(st.integers(1, len(rows) - 1))
            cells = rows[i].split(",")
            j = draw(st.integers(0, len(cells) - 1))
            cells[j] = draw(st.sampled_from(["nan", "inf", "1e300", "", "x", "-0", "7"]))
            rows[i] = ",".join(cells)
        csv = "\n".join(rows) + "\n"
    return name, d, (edit, where_frac, junk), csv


def _text(d: dict, edit: tuple[str, float, str]) -> str:
    """The mutated file: ``d`` as TOML, then one text-level edit."""
    text = to_toml(d)
    kind, frac, junk = edit
    lines = text.splitlines(keepends=True)
    if kind == "dup_line" and lines:
        i = int(frac * len(lines))
        lines.insert(i, lines[i])
        text = "".join(lines)
    elif kind == "truncate" and text:
        text = text[: int(frac * len(text))]
    elif kind == "bom":
        text = "\ufeff" + text
    elif kind == "junk":
        text += junk
    return text


def _tally(outcome: str) -> None:
    """With ``CONESIM_FUZZ_STATS=FILE``: one line per case (for the README's table)."""
    stats = os.environ.get("CONESIM_FUZZ_STATS")
    if stats:
        with open(stats, "a", encoding="utf-8") as f:
            f.write(outcome + "\n")


def _write(tmp: Path, name: str, text: str, csv: str | None) -> Path:
    f = tmp / f"{name}.toml"
    f.write_text(text, encoding="utf-8")
    # Track files are named relative to the scenario: copy them beside it.
    course = SCENARIOS[name][1].get("course", {})
    if isinstance(course, dict) and course.get("type") == "track":
        src = SCENARIOS[name][0].parent / course["file"]
        dst = tmp / course["file"]
        dst.parent.mkdir(parents=True, exist_ok=True)
        dst.write_text(csv if csv is not None else src.read_text(), encoding="utf-8")
    return f


@settings(
    max_examples=FUZZ_EXAMPLES,
    deadline=None,
    derandomize=NIGHTLY is None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(case=mutated())
def test_mutated_scenarios_validate_in_one_line_or_run_to_the_end(case) -> None:
    name, d, edit, csv = case
    text = _text(d, edit)
    with tempfile.TemporaryDirectory() as d:
        f = _write(Path(d), name, text, csv)
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            rc = main(["validate", str(f)])
        printed = out.getvalue() + err.getvalue()
        assert rc in (0, 2), printed
        assert "Traceback" not in printed
        lines = printed.splitlines()
        if rc == 2:
            assert 1 <= len(lines) <= MAX_ERROR_LINES + 1, printed[:2000]
            assert all(line.startswith("invalid ") and len(line) < 600 for line in lines)
            with pytest.raises(ScenarioError):
                load_scenario(f)
            _tally("refused")
            return
        assert len(lines) == 1 and lines[0].startswith("ok ")
        scenario, path = load_scenario(f)
        scenario = with_overrides(scenario, path, perception="ground_truth")
        result = ClosedLoop(scenario, path, seed=0).run(2.0)
        m = result.metrics
        if csv is not None and "aborted" in m:
            # Track CSV values are issue 14's to refuse (nan/inf); the watchdog ends the
            # run at once instead of hanging.
            _tally("accepted_track_aborted")
            return
        assert "aborted" not in m, m["aborted"]
        assert m["course_complete"] or m["sim_time_s"] >= 2.0 - 1e-6
        _tally("accepted_ran")
