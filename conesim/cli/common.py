"""What every verb of ``conesim`` shares: exit codes, :class:`UserError`, scenario loading
with the ``--perception`` / ``--estimation`` overrides, progress bars and the number
formatter of the summary tables."""

from __future__ import annotations

import argparse
import os
from typing import Any

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


class UserError(Exception):
    """A user's mistake: printed as one line, exit code 2."""


def setup_gl() -> None:
    """Headless by default: EGL (Mesa on a CPU, the GPU elsewhere) where no display exists."""
    if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
        os.environ["MUJOCO_GL"] = "egl"


def load(name: str, args: argparse.Namespace | None = None) -> tuple[Any, Any]:
    """Loads a scenario (a file or a name in ``scenarios/``); ``--perception`` /
    ``--estimation`` in ``args`` override it. A bad scenario raises :class:`UserError`."""
    from conesim.scenario import ScenarioError, load_scenario, with_overrides

    try:
        scenario, path = load_scenario(name)
        if args is not None:
            scenario = with_overrides(scenario, path, **overrides(args))
    except ScenarioError as e:
        raise UserError(str(e)) from None
    return scenario, path


def overrides(args: argparse.Namespace) -> dict[str, str]:
    """The scenario keys the command line replaces: ``perception`` sets
    ``[perception] source``, ``estimation`` sets ``[estimation] source``."""
    keys = ("perception", "estimation")
    return {k: getattr(args, k) for k in keys if getattr(args, k, None) is not None}


def add_override_args(p: argparse.ArgumentParser) -> None:
    """Adds ``--perception`` and ``--estimation``."""
    from conesim.stack.registry import names

    p.add_argument(
        "--perception",
        choices=("full", "ground_truth"),
        default=None,
        help="set [perception] source (full: LiDAR + camera + CNN; ground_truth: a "
        "perfect detector)",
    )
    p.add_argument(
        "--estimation",
        metavar="NAME",
        default=None,
        help=f"set [estimation] source: {', '.join(names('estimator'))}, or a class of "
        "yours as package.module:Class",
    )


def fmt(value: float | None, decimals: int = 2) -> str:
    """A number for a summary table: ``-`` for None, else fixed point."""
    return "-" if value is None else f"{value:.{decimals}f}"


def progress_bar(label: str, quiet: bool = False):
    """A rich progress bar on stderr (count, elapsed, remaining); disabled by ``quiet``."""
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    return Progress(
        TextColumn(f"[bold]{label}[/bold]"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=Console(stderr=True),
        transient=True,
        disable=quiet,
    )
