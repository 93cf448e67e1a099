"""Env steps per second of this checkout against earlier revisions, side by side.

    python benchmarks/env_ab.py REV [REV ...] [--rounds 3] [--steps 1500] [--core 1]
                                [--perception ground_truth|full]

The machine's speed drifts by up to ~1.8x from one minute to the next, so absolute rates
from different runs don't compare; rates measured in turns do. Each REV is checked out
into a temporary ``git worktree``; each round then runs every code once, in turn (the
given order in even rounds, reversed in odd ones), as its own process pinned to one core
(``PYTHONPATH`` = that checkout): ``conesim/Slalom-v0`` on ``--scenario`` with
ground-truth perception (``--perception full``: the LiDAR, camera crops and CNN), driven
by ``benchmarks/env.py``'s scripted pure pursuit (the same function, sent to every
process), whole episodes, resets excluded, after one short uncounted run of each (a fresh
checkout compiles its numba kernels). The table gives each code's rates and its
median ratio to this checkout's rate in the same round.
"""

from __future__ import annotations

import argparse
import inspect
import statistics
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from env import pursuit_action  # noqa: E402  (benchmarks/ is not a package)
from revisions import UnknownRevision, checkouts, in_turn, repo_root, run_python  # noqa: E402

_CHILD = """
import math, os, sys, time
import numpy as np
if {core} >= 0:
    os.sched_setaffinity(0, {{{core}}})
import conesim
from conesim.envs.slalom import SlalomEnv
assert conesim.__file__.startswith({root!r}), conesim.__file__
{policy}
env = SlalomEnv(scenario={scenario!r}, perception={perception!r})
sc = env.scenario
# The speed is [controller] target_speed_mps; revisions before it, [vehicle].
speed = getattr(sc.controller, 'target_speed_mps', None) or sc.vehicle.target_speed_mps
steps, wall_s, seed = 0, 0.0, 0
obs, _ = env.reset(seed=seed)
while steps < {steps}:
    a = pursuit_action(obs, env.max_speed_mps, speed)
    t0 = time.perf_counter()
    obs, _, term, _, _ = env.step(a)
    wall_s += time.perf_counter() - t0
    steps += 1
    if term:
        seed += 1
        obs, _ = env.reset(seed=seed)
print(steps / wall_s)
"""


def _rate(root: Path, args: argparse.Namespace, steps: int | None = None) -> float:
    code = _CHILD.format(
        core=args.core,
        root=str(root),
        policy=inspect.getsource(pursuit_action),
        scenario=args.scenario,
        perception=args.perception,
        steps=args.steps if steps is None else steps,
    )
    return float(run_python(root, code))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("revs", nargs="+", help="git revisions to compare against")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--steps", type=int, default=1500, help="env steps per process")
    ap.add_argument("--scenario", default="slalom_10")
    ap.add_argument("--perception", choices=["ground_truth", "full"], default="ground_truth",
                    help="the env's perception (full: LiDAR, camera crops and CNN)")  # fmt: skip
    ap.add_argument("--core", type=int, default=1, help="CPU core to pin to (-1: no pinning)")
    args = ap.parse_args()
    root = repo_root(HERE)
    try:
        with checkouts(root, args.revs) as trees:
            codes: list[tuple[str, Path]] = [("this checkout", root), *trees]
            rates: dict[str, list[float]] = {label: [] for label, _ in codes}
            # not counted: a fresh checkout's first run compiles its numba kernels (the
            # full perception's LiDAR: 5-8 s, cached in its tree)
            for _, tree in codes:
                _rate(tree, args, steps=20)
            for r in range(args.rounds):
                for label, tree in in_turn(codes, r):
                    rates[label].append(_rate(tree, args))
                    print(f"round {r + 1}: {label} {rates[label][-1]:.0f} steps/s", flush=True)
    except UnknownRevision as e:
        print(f"env_ab.py: unknown git revision {str(e)!r}", file=sys.stderr)
        return 2
    from rich.console import Console
    from rich.table import Table

    ours = rates["this checkout"]
    table = Table(
        title=f"conesim/Slalom-v0, {args.perception}, {args.scenario}, {args.steps} steps x "
        f"{args.rounds} rounds, in turns on core {args.core}"
    )
    for col in ("code", "steps/s per round", "median", "this checkout / it (median)"):
        table.add_column(col, justify="right")
    for label, rs in rates.items():
        ratio = statistics.median(o / x for o, x in zip(ours, rs, strict=True))
        table.add_row(
            label, ", ".join(f"{x:.0f}" for x in rs), f"{statistics.median(rs):.0f}", f"{ratio:.2f}"
        )
    Console().print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
