"""What ``conesim run --bag`` costs, and how fast ``conesim replay`` is.

    python benchmarks/bag.py [--scenario slalom_10] [--duration 30] [--rounds 2]

In one process, in turns (the shared machine's speed drifts from one minute to the next,
so only runs side by side compare): the closed loop without a bag, then with
``--bag``'s recorder (the scenario's ``[bag]`` defaults, MCAP), ``--rounds`` times each.
Then the last bag is replayed (``conesim replay``'s work, without the plots). Prints:

- the bag's size (target: < 150 MB for 30 s of slalom_10) and its biggest topics;
- the write overhead: the minimum wall time with the bag over the minimum without
  (target: <= 15 %), and the recorder's own time measured inside the run;
- the replay's wall time against the closed loop's (target: replay at least as fast).
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

from rich.console import Console  # noqa: E402
from rich.table import Table  # noqa: E402

from conesim.cli.common import load  # noqa: E402
from conesim.io.bag import BagRecorder  # noqa: E402
from conesim.io.mapping import TopicMap  # noqa: E402
from conesim.io.reader import replay_bag  # noqa: E402
from conesim.loop import ClosedLoop  # noqa: E402


def run_once(scenario, path, duration: float, bag: Path | None):
    """Wall and CPU time (this process, all its threads: Mesa renders on several) of one
    closed-loop run (construction included), and the recorder."""
    t0, c0 = time.perf_counter(), time.process_time()
    rec = BagRecorder(bag, scenario.bag) if bag is not None else None
    loop = ClosedLoop(scenario, path, observers=[rec] if rec else [], sensors=None)
    if rec is not None:
        rec.attach(loop)
    result = loop.run(duration)
    if rec is not None:
        rec.close()
    return (time.perf_counter() - t0, time.process_time() - c0), result, rec


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="slalom_10")
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--camera-rate-hz", type=float, default=None, help="override [bag]")
    args = ap.parse_args()
    scenario, path = load(args.scenario)
    if args.camera_rate_hz is not None:
        bag_cfg = scenario.bag.model_copy(update={"camera_rate_hz": args.camera_rate_hz})
        scenario = scenario.model_copy(update={"bag": bag_cfg})
    tmp = Path(tempfile.mkdtemp(prefix="conesim_bag_bench_"))
    plain, with_bag, busy, cpu_plain, cpu_bag = [], [], [], [], []
    rec = result = None
    bag = tmp / "run.mcap"
    try:
        for i in range(args.rounds):
            (w, c), result, _ = run_once(scenario, path, args.duration, None)
            plain.append(w)
            cpu_plain.append(c)
            if bag.exists():
                bag.unlink()
            (w, c), _, rec = run_once(scenario, path, args.duration, bag)
            with_bag.append(w)
            cpu_bag.append(c)
            busy.append(rec.busy_s)
            print(
                f"round {i + 1}: without {plain[-1]:.1f} s ({cpu_plain[-1]:.1f} s CPU), "
                f"with bag {with_bag[-1]:.1f} s ({cpu_bag[-1]:.1f} s CPU)"
            )
        size = bag.stat().st_size
        t0 = time.perf_counter()
        rep = replay_bag(bag, TopicMap())
        replay_s = time.perf_counter() - t0
        cpu = (min(cpu_plain), min(cpu_bag))
        table(args, size, plain, with_bag, busy, cpu, replay_s, rep, result, rec)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def table(args, size, plain, with_bag, busy, cpu, replay_s, rep, result, rec) -> None:
    sim_s = result.metrics["sim_time_s"]
    t = Table(title=f"bag of {args.scenario}, {sim_s:.1f} s sim ({args.rounds} rounds, min)")
    t.add_column("what")
    t.add_column("value", justify="right")
    t.add_column("target", justify="right")
    over = min(with_bag) / min(plain) - 1.0
    rows = [
        ("bag size (MB)", f"{size / 1e6:.1f}", "< 150"),
        ("closed loop, no bag (s wall)", f"{min(plain):.1f}", ""),
        ("closed loop, --bag (s wall)", f"{min(with_bag):.1f}", ""),
        ("write overhead (wall)", f"{100 * over:+.1f} %", "<= 15 %"),
        (
            "write overhead (CPU s, without -> with)",
            f"{cpu[0]:.1f} -> {cpu[1]:.1f}: {100 * (cpu[1] / cpu[0] - 1):+.1f} %",
            "<= 15 %",
        ),
        (
            "recorder's own time (s, % of no-bag run)",
            f"{min(busy):.1f} ({100 * min(busy) / min(plain):.1f} %)",
            "",
        ),
        ("replay (s wall)", f"{replay_s:.1f}", ""),
        ("replay speed vs closed loop", f"{min(plain) / replay_s:.1f} x", ">= 1 x"),
        ("replay: scans processed / skipped", f"{len(rep.scans)} / {rep.scans_skipped}", ""),
        (
            "cones mapped: closed loop / replay",
            f"{result.metrics['cones_mapped']} / {len(rep.autonomy.cone_map)}",
            "",
        ),
    ]
    for r in rows:
        t.add_row(*r)
    by_size = sorted(rec.writer.bytes.items(), key=lambda kv: -kv[1])[:5]
    for topic, n in by_size:
        t.add_row(f"  {topic} ({rec.writer.counts[topic]} msgs)", f"{n / 1e6:.1f} MB", "")
    Console().print(t)


if __name__ == "__main__":
    main()
