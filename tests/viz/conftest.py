"""One short recorded run shared by the viz tests (the CLI, as a user runs it)."""

from __future__ import annotations

from pathlib import Path

import pytest

from conesim.cli import main

RUN_ARGS = ["run", "slalom_2", "--duration", "3", "--quiet"]


@pytest.fixture(scope="session")
def recorded_run(tmp_path_factory) -> Path:
    """``conesim run slalom_2 --duration 3 --record replay.html``: its output folder."""
    out = tmp_path_factory.mktemp("viz_run")
    rc = main([*RUN_ARGS, "--out", str(out), "--record", str(out / "replay.html")])
    assert rc == 0
    return out
