"""``conesim``: the command line.

Exit codes: 0 success, 1 a failed check (e.g. an unsuccessful run with ``--check``, a
regression), 2 bad input (a malformed scenario, a missing file).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


class UserError(Exception):
    """A user's mistake: printed as one line, exit code 2."""


def _setup_gl() -> None:
    # Headless by default: EGL (Mesa on a CPU, the GPU elsewhere) where no display exists.
    if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
        os.environ["MUJOCO_GL"] = "egl"


def _json_default(o: Any) -> Any:
    import numpy as np

    if isinstance(o, np.integer | np.floating | np.bool_):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o).__name__)


def write_json(path: Path, obj: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(obj, indent=2, default=_json_default) + "\n", encoding="utf-8")


def _load(name: str):
    from conesim.scenario import ScenarioError, load_scenario

    try:
        return load_scenario(name)
    except ScenarioError as e:
        raise UserError(str(e)) from None


def cmd_validate(args: argparse.Namespace) -> int:
    from rich.console import Console

    console = Console(soft_wrap=True)
    bad = 0
    for f in args.files:
        try:
            scenario, path = _load(f)
        except UserError as e:
            console.print(f"[red]invalid[/red] {e}", highlight=False)
            bad += 1
            continue
        console.print(f"[green]ok[/green] {path} ({scenario.name})", highlight=False)
    return EXIT_BAD_INPUT if bad else EXIT_OK


def _summary_table(m: dict[str, Any]):
    from rich.table import Table

    t = Table(title=f"{m['scenario']} - seed {m['seed']}", show_header=True)
    t.add_column("metric")
    t.add_column("value", justify="right")
    verdict = "[green]yes[/green]" if m["success"] else "[red]no[/red]"
    rows = [
        ("success", verdict),
        ("cones passed / total", f"{m['cones_passed']} / {m['cones_total']}"),
        ("cones hit", str(m["cones_hit"])),
        ("wrong side", str(m["wrong_side"])),
        ("cones mapped (false)", f"{m['cones_mapped']} ({m['false_cones_in_map']})"),
        ("min clearance (m)", _fmt(m["min_clearance_m"])),
        (
            "lateral error mean / max (m)",
            f"{_fmt(m['lateral_error_mean_m'])} / {_fmt(m['lateral_error_max_m'])}",
        ),
        ("distance (m)", _fmt(m["distance_m"], 1)),
        ("sim time (s)", _fmt(m["sim_time_s"], 1)),
        ("real-time factor", _fmt(m["real_time_factor"], 1)),
    ]
    for k, v in m["timing_ms"].items():
        rows.append((f"  {k} (ms/call)", _fmt(v, 3)))
    for k, v in rows:
        t.add_row(k, v)
    return t


def _fmt(v: float | None, nd: int = 2) -> str:
    return "-" if v is None else f"{v:.{nd}f}"


def cmd_run(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from conesim.loop import ClosedLoop
    from conesim.viz.map_plot import plot_map

    scenario, path = _load(args.scenario)
    if args.duration is not None and args.duration <= 0:
        raise UserError(f"--duration: must be > 0 seconds (got {args.duration})")
    console = Console(stderr=True)
    loop = ClosedLoop(scenario, path, seed=args.seed)
    duration = scenario.duration_s if args.duration is None else args.duration
    with Progress(
        TextColumn(f"[bold]{scenario.name}[/bold] seed {loop.seed}"),
        BarColumn(),
        TextColumn("{task.completed:.1f}/{task.total:.1f} s sim"),
        TimeElapsedColumn(),
        console=console,
        transient=True,
        disable=args.quiet,
    ) as bar:
        task = bar.add_task("run", total=duration)
        result = loop.run(duration, progress=lambda t, _d: bar.update(task, completed=t))
    out = Path(args.out)
    write_json(out / "results.json", result.metrics)
    plot_map(result, out / "map.png")
    Console().print(_summary_table(result.metrics))
    Console().print(f"wrote {out / 'results.json'} and {out / 'map.png'}", highlight=False)
    return EXIT_OK if (result.metrics["success"] or not args.check) else EXIT_FAILED


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="conesim",
        description="Closed-loop LiDAR + camera cone-slalom testbed on MuJoCo.",
    )
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    r = sub.add_parser(
        "run",
        help="run a scenario headless and write results.json + map.png",
        description="Run one scenario closed loop, headless. SCENARIO is a "
        "file or a name in scenarios/ (e.g. slalom_10).",
    )
    r.add_argument("scenario", metavar="SCENARIO")
    r.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    r.add_argument("--out", default="out/run", help="output folder (default: out/run)")
    r.add_argument("--duration", type=float, default=None, help="override duration_s")
    r.add_argument("--check", action="store_true", help="exit 1 if the run is not a success")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.set_defaults(func=cmd_run)

    v = sub.add_parser(
        "validate",
        help="check scenario files without running them",
        description="Validate scenario files; exit 2 if any is malformed.",
    )
    v.add_argument("files", nargs="+", metavar="FILE")
    v.set_defaults(func=cmd_validate)
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``conesim`` console script."""
    _setup_gl()
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except UserError as e:
        print(f"conesim: error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
