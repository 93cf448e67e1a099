"""Grid search of pure pursuit's lookahead gain and the target speed on conesim/Slalom-v0.

    python examples/tune_pure_pursuit.py [--gains 0.2 0.3 0.5] [--speeds 4 5 6] [--seeds 3]

Each setting drives the env with a zero residual (``residual=True``: the loop's own pure
pursuit, configured by the setting) on the same scenario seeds, and is scored by its
success rate (no cone hit, every cone passed on its planned side), then its mean return.
Prints a table and the best setting.
"""

from __future__ import annotations

import argparse
import itertools

import gymnasium
import numpy as np

import conesim.envs  # noqa: F401  (registers conesim/Slalom-v0)
from conesim.scenario import load_scenario


def evaluate(scenario, path, gain_s: float, speed_mps: float, seeds: list[int]) -> dict:
    """Success rate, mean return and mean time over ``seeds`` for one setting."""
    c = scenario.controller
    pursuit = c.pure_pursuit.model_copy(update={"lookahead_gain_s": gain_s})
    controller = c.model_copy(update={"target_speed_mps": speed_mps, "pure_pursuit": pursuit})
    sc = scenario.model_copy(update={"controller": controller})
    env = gymnasium.make("conesim/Slalom-v0", scenario=sc, scenario_path=path, residual=True)
    wins, returns, times = 0, [], []
    zero = np.zeros(2, dtype=np.float32)
    for seed in seeds:
        env.reset(options={"loop_seed": seed})
        total, info, done = 0.0, {}, False
        while not done:
            _, r, term, trunc, info = env.step(zero)
            total += r
            done = term or trunc
        wins += bool(info.get("metrics", {}).get("success", False))
        returns.append(total)
        times.append(info["t_s"])
    env.close()
    return {
        "success_rate": wins / len(seeds),
        "return": float(np.mean(returns)),
        "time_s": float(np.mean(times)),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenario", default="slalom_10")
    ap.add_argument("--gains", type=float, nargs="+", default=[0.2, 0.3, 0.5], help="s")
    ap.add_argument("--speeds", type=float, nargs="+", default=[4.0, 5.0, 6.0], help="m/s")
    ap.add_argument("--seeds", type=int, default=3, help="scenario seeds 0..N-1")
    args = ap.parse_args()
    scenario, path = load_scenario(args.scenario)
    seeds = list(range(args.seeds))
    from rich.console import Console
    from rich.progress import track
    from rich.table import Table

    grid = list(itertools.product(args.gains, args.speeds))
    rows = [
        (g, v, evaluate(scenario, path, g, v, seeds))
        for g, v in track(grid, description="settings")
    ]
    table = Table(title=f"pure pursuit on {args.scenario}, seeds 0..{args.seeds - 1}")
    for col in ("lookahead gain (s)", "speed (m/s)", "success", "mean return", "mean time (s)"):
        table.add_column(col, justify="right")
    for g, v, r in rows:
        table.add_row(
            f"{g:.2f}",
            f"{v:.1f}",
            f"{r['success_rate']:.0%}",
            f"{r['return']:.1f}",
            f"{r['time_s']:.1f}",
        )
    console = Console()
    console.print(table)
    g, v, r = max(rows, key=lambda row: (row[2]["success_rate"], row[2]["return"]))
    console.print(
        f"best: lookahead_gain_s = {g:.2f} s, target_speed_mps = {v:.1f} m/s: "
        f"success {r['success_rate']:.0%} over {len(seeds)} seeds, mean return {r['return']:.1f}"
    )


if __name__ == "__main__":
    main()
