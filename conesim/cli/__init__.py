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


def _load(name: str, args: argparse.Namespace | None = None):
    """Loads a scenario; ``--perception`` / ``--estimation`` in ``args`` override it."""
    from conesim.scenario import ScenarioError, load_scenario, with_overrides

    try:
        scenario, path = load_scenario(name)
        if args is not None:
            scenario = with_overrides(scenario, path, **_overrides(args))
    except ScenarioError as e:
        raise UserError(str(e)) from None
    return scenario, path


def _overrides(args: argparse.Namespace) -> dict[str, str]:
    keys = ("perception", "estimation")
    return {k: getattr(args, k) for k in keys if getattr(args, k, None) is not None}


def _add_override_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--perception",
        choices=("full", "ground_truth"),
        default=None,
        help="override the scenario's perception (full: LiDAR + camera + CNN)",
    )
    p.add_argument(
        "--estimation",
        choices=("ground_truth", "bicycle", "vio_drift", "gnss", "cone_slam"),
        default=None,
        help="override the scenario's pose estimation source",
    )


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
        (
            "cones mapped (false, twice)",
            f"{m['cones_mapped']} ({m['false_cones_in_map']}, {m['duplicate_cones_in_map']})",
        ),
        (
            "map error median / max (m)",
            f"{_fmt(m['map_error_median_m'], 3)} / {_fmt(m['map_error_max_m'], 3)}",
        ),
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

    scenario, path = _load(args.scenario, args)
    if args.duration is not None and args.duration <= 0:
        raise UserError(f"--duration: must be > 0 seconds (got {args.duration})")
    console = Console(stderr=True)
    observers = []
    if args.record_sensors:
        if args.sensors_every <= 0:
            raise UserError(f"--sensors-every: must be > 0 seconds (got {args.sensors_every})")
        observers.append(SensorRecorder(Path(args.record_sensors), args.sensors_every))
    viz = _viz_observers(args, console)
    observers.extend(viz.values())
    want_sensors = bool(args.record_sensors or args.viewer or args.record)
    loop = ClosedLoop(
        scenario, path, seed=args.seed, observers=observers, sensors=True if want_sensors else None
    )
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
    written = [out / "results.json", out / "map.png", *_write_viz(viz, loop, out, console)]
    Console().print(_summary_table(result.metrics))
    Console().print(f"wrote {', '.join(str(w) for w in written)}", highlight=False)
    _keep_viewer_open(viz.get("viewer"), console)
    return EXIT_OK if (result.metrics["success"] or not args.check) else EXIT_FAILED


def _viz_observers(args: argparse.Namespace, console) -> dict[str, Any]:
    """The loop observers for the plots, ``--viewer`` and ``--record`` (issue 7)."""
    from conesim.viz.plots import PlotRecorder

    if args.record_every < 1:
        raise UserError(f"--record-every: must be >= 1 (got {args.record_every})")
    viz: dict[str, Any] = {"plots": PlotRecorder()}
    if args.record:
        from conesim.viz.meshcat_viewer import MeshcatRecorder

        viz["recorder"] = MeshcatRecorder(every=args.record_every, path=args.record)
    if args.viewer:
        from conesim.viz.meshcat_viewer import MeshcatViewer

        viz["viewer"] = MeshcatViewer()
        console.print(f"viewer (127.0.0.1 only): {viz['viewer'].url}", highlight=False)
    return viz


def _write_viz(viz: dict[str, Any], loop: Any, out: Path, console) -> list[Path]:
    """Writes camera.png, timeline.png and the replay; returns what was written."""
    written = [viz["plots"].timeline_png(loop, out / "timeline.png")]
    try:
        cam = viz["plots"].camera_png(loop, out / "camera.png")
    except Exception as e:  # no OpenGL (EGL/OSMesa) here: the run itself is still valid
        console.print(f"camera.png skipped: cannot render ({type(e).__name__}: {e})")
        cam = None
    if cam is not None:
        written.append(cam)
    if "recorder" in viz:
        rec = viz["recorder"].save()
        written.append(rec)
        console.print(f"replay: {rec} ({rec.stat().st_size / 1e6:.1f} MB)", highlight=False)
    return written


def _keep_viewer_open(viewer: Any, console) -> None:
    if viewer is None:
        return
    if sys.stdin.isatty():
        console.print(f"run finished; the viewer stays at {viewer.url} - press Enter to quit")
        try:
            input()
        except (EOFError, KeyboardInterrupt):
            pass
    viewer.close()


class SensorRecorder:
    """An observer writing, every ``every_s`` of sim time, the latest LiDAR scan
    (``NNNNN_cloud.npz``: xyz_m, intensity, ring, t_s, stamp_s, T_base_from_lidar and the
    truth labels geom_id, cone_index, prop_index) and a camera frame (``NNNNN_frame.png``
    with ``NNNNN_frame.json``: K, T_cam_from_lidar, t_s, cone boxes)."""

    def __init__(self, out_dir: Path, every_s: float) -> None:
        self.out_dir = out_dir
        self.every_s = every_s
        self._next_s = 0.0
        self._count = 0
        out_dir.mkdir(parents=True, exist_ok=True)

    def __call__(self, loop: Any) -> None:
        import cv2
        import numpy as np

        cloud, labels = loop.latest_cloud, loop.latest_cloud_labels
        if not loop.new_cloud or cloud is None or cloud.stamp_s < self._next_s - 1e-9:
            return
        self._next_s = cloud.stamp_s + self.every_s
        stem = self.out_dir / f"{self._count:05d}"
        self._count += 1
        np.savez_compressed(
            f"{stem}_cloud.npz",
            xyz_m=cloud.xyz_m,
            intensity=cloud.intensity,
            ring=cloud.ring,
            t_s=cloud.t_s,
            stamp_s=cloud.stamp_s,
            T_base_from_lidar=cloud.T_base_from_lidar,
            geom_id=labels.geom_id,
            cone_index=labels.cone_index,
            prop_index=labels.prop_index,
        )
        if loop.camera is None:
            return
        frame = loop.camera.render()
        cv2.imwrite(f"{stem}_frame.png", frame.rgb[:, :, ::-1])
        boxes = loop.camera.cone_boxes()
        meta = {
            "t_s": frame.t_s,
            "K": frame.K,
            "T_cam_from_lidar": frame.T_cam_from_lidar,
            "cone_index": boxes.cone_index,
            "cone_boxes_px": boxes.boxes_px,
            "cone_range_m": boxes.range_m,
        }
        write_json(Path(f"{stem}_frame.json"), meta)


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
    _add_override_args(r)
    r.add_argument("--out", default="out/run", help="output folder (default: out/run)")
    r.add_argument("--duration", type=float, default=None, help="override duration_s")
    r.add_argument("--check", action="store_true", help="exit 1 if the run is not a success")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.add_argument(
        "--record-sensors",
        metavar="DIR",
        default=None,
        help="turn the LiDAR and camera on and write scans (npz, with truth labels) and "
        "frames (png + json with K and cone boxes) to DIR",
    )
    r.add_argument(
        "--sensors-every",
        type=float,
        default=1.0,
        metavar="S",
        help="with --record-sensors: one scan and one frame every S sim seconds (default 1)",
    )
    r.add_argument(
        "--viewer",
        action="store_true",
        help="show the run live in meshcat (a server on 127.0.0.1 only; prints its URL); "
        "the run is paced to real time",
    )
    r.add_argument(
        "--record",
        metavar="FILE.html",
        default=None,
        help="write a self-contained animated 3D replay (opens in a browser, no server)",
    )
    r.add_argument(
        "--record-every",
        type=int,
        default=5,
        metavar="N",
        help="with --record: one replay frame every N control periods (default 5 = 10 Hz); "
        "larger makes smaller files",
    )
    r.set_defaults(func=cmd_run)

    v = sub.add_parser(
        "validate",
        help="check scenario files without running them",
        description="Validate scenario files; exit 2 if any is malformed.",
    )
    v.add_argument("files", nargs="+", metavar="FILE")
    v.set_defaults(func=cmd_validate)
    _add_sweep_parser(sub)
    from conesim.perception_cli import add_perception_verbs

    add_perception_verbs(sub)  # dataset, train, eval-classifiers, eval-detection (issue 4)
    return p


def _add_sweep_parser(sub) -> None:
    s = sub.add_parser(
        "sweep",
        help="run a scenario over N seeds in parallel; success rate with a 95%% interval",
        description="Run SCENARIO for seeds START..START+N-1 (a local process pool, or Ray "
        "with --backend ray), print the success rate with its Wilson 95%% interval, cones "
        "hit per run and the clearance distribution, and write DIR/sweep.json and "
        "DIR/sweep.csv. Per-seed results do not depend on --workers or --backend. Ray is "
        "only started with --backend ray; a local Ray instance listens on all interfaces.",
    )
    s.add_argument("scenario", metavar="SCENARIO")
    s.add_argument("--seeds", type=int, default=30, help="number of seeds (default 30)")
    _add_override_args(s)
    s.add_argument("--seed-start", type=int, default=0, help="first seed (default 0)")
    s.add_argument("--workers", type=int, default=2, help="parallel runs (default 2)")
    s.add_argument("--backend", default="local", help="local (default) or ray")
    s.add_argument("--out", default="out/sweep", help="output folder (default: out/sweep)")
    s.add_argument("--duration", type=float, default=None, help="override duration_s")
    s.add_argument(
        "--min-success-rate", type=float, default=None, help="exit 1 if the rate is below"
    )
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.set_defaults(func=cmd_sweep)


def _check_sweep_args(args: argparse.Namespace) -> None:
    from conesim.sweep import ray_available

    if args.seeds < 1:
        raise UserError(f"--seeds: must be >= 1 (got {args.seeds})")
    if args.seed_start < 0:
        raise UserError(f"--seed-start: must be >= 0 (got {args.seed_start})")
    if args.workers < 1:
        raise UserError(f"--workers: must be >= 1 (got {args.workers})")
    if args.backend not in ("local", "ray"):
        raise UserError(f"--backend: must be one of local, ray (got {args.backend!r})")
    if args.backend == "ray" and not ray_available():
        raise UserError('--backend ray: ray is not installed (pip install -e ".[ray]")')
    if args.duration is not None and args.duration <= 0:
        raise UserError(f"--duration: must be > 0 seconds (got {args.duration})")


def cmd_sweep(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn
    from rich.table import Table

    from conesim.sweep import sweep, write_outputs

    _check_sweep_args(args)
    scenario, path = _load(args.scenario, args)
    seeds = list(range(args.seed_start, args.seed_start + args.seeds))
    with Progress(
        f"[bold]{scenario.name}[/bold] sweep",
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=Console(stderr=True),
        transient=True,
        disable=args.quiet,
    ) as bar:
        task = bar.add_task("sweep", total=len(seeds))
        result = sweep(
            path,
            seeds,
            args.workers,
            args.backend,
            args.duration,
            lambda: bar.advance(task),
            overrides=_overrides(args),
        )
    meta = {"scenario_file": str(path), "seeds": seeds, "workers": args.workers}
    meta["overrides"] = _overrides(args)
    meta["backend"] = args.backend
    js, cs = write_outputs(result, Path(args.out), meta)
    s = result.summary
    lo, hi = s["success_rate_ci95"]
    t = Table(title=f"{scenario.name} - {s['runs']} seeds")
    t.add_column("metric")
    t.add_column("value", justify="right")
    t.add_row("success", f"{s['successes']} / {s['runs']} = {100 * s['success_rate']:.0f} %")
    t.add_row("95 % interval (Wilson)", f"{100 * lo:.0f} - {100 * hi:.0f} %")
    t.add_row("cones hit per run (mean)", f"{s['cones_hit_per_run_mean']:.2f}")
    hist = s["cones_hit_per_run_hist"]
    t.add_row("runs by cones hit", ", ".join(f"{k}: {v}" for k, v in hist.items()))
    for name in ("min_clearance_m", "final_position_error_m"):
        q = s[name]
        qs = " / ".join(_fmt(q[k]) for k in ("p5", "p50", "p95"))
        t.add_row(f"{name} p5 / p50 / p95", qs)
    Console().print(t)
    Console().print(f"wrote {js} and {cs}", highlight=False)
    low = args.min_success_rate is not None and s["success_rate"] < args.min_success_rate
    return EXIT_FAILED if low else EXIT_OK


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
