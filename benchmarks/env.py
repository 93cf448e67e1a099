"""Env steps per second of ``conesim/Slalom-v0`` on one core.

    python benchmarks/env.py [--steps 3000] [--scenario slalom_10] [--core 0]

Pins itself to one CPU core, drives whole episodes (resets excluded from the step rate,
reported separately) and prints a table per configuration:

- ``ground_truth / direct``: ground-truth perception and pose, a scripted pure-pursuit
  policy computed from the observation (the env's own path points), so no pure pursuit
  runs inside the loop;
- ``ground_truth / residual``: zero residual on top of the loop's pure pursuit;
- ``full / direct``: the full perception stack (LiDAR + camera + classifier), if this
  checkout has it; otherwise the row says why it is missing.

Target (issue 16): >= 2,000 steps/s with ground-truth perception, >= 300 with the full
stack. The machine's other load
shows in wall time; the CPU-time column (``time.process_time``) is the rate this process
got per second of its own CPU.

On these shared machines the same code runs up to ~1.8x faster or slower from one minute
to the next, so the table also measures, before and after the env runs, the bare physics
of the same world on the same core: ``mj_step(m, d, 25)`` in a tight loop (the car on a
gentle circle clear of the cones). ``physics_ceiling_steps_per_s`` is the env step rate
if everything but MuJoCo were free; ``of_ceiling`` is the env's share of it, the figure
to compare across runs.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time

import numpy as np

if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"  # the full stack's camera renders headless

from conesim.envs.slalom import SlalomEnv  # noqa: E402  (after choosing the GL backend)


def pursuit_action(obs: np.ndarray, max_speed_mps: float, speed_mps: float) -> np.ndarray:
    """Pure pursuit on the observation: the path point 4 m ahead, L = 2.1 m."""
    x, y = float(obs[6]), float(obs[7])
    ld = math.hypot(x, y)
    steer = math.atan(2.0 * 2.1 * (y / ld) / ld) if ld > 1e-6 else 0.0
    return np.array(
        [np.clip(steer / 0.5, -1, 1), 2.0 * speed_mps / max_speed_mps - 1.0], dtype=np.float32
    )


def bare_physics_us_per_tick(scenario: str, ticks: int = 2500) -> float:
    """Microseconds per ``mj_step`` of the scenario's world, batched 25 ticks per call."""
    import mujoco

    env = SlalomEnv(scenario=scenario)
    env.reset(seed=0)
    world = env._ep.loop.world
    m, d = world.model, mujoco.MjData(world.model)
    ids = env._ep.loop.actuation.actuator_ids
    # 0.1 rad left (a 21 m circle, clear of the slalom line), 8 m/s on the rear wheels.
    omega = 8.0 / world.vehicle.wheel_radius_m
    d.ctrl[ids] = (0.1, 0.1, omega, omega)
    mujoco.mj_step(m, d, 500)  # 1 s: up to speed, cones asleep
    best = math.inf
    for _ in range(5):
        t0 = time.perf_counter()
        mujoco.mj_step(m, d, ticks)
        best = min(best, (time.perf_counter() - t0) / ticks)
    env.close()
    return 1e6 * best


def run_config(env: SlalomEnv, residual: bool, total_steps: int) -> dict[str, float]:
    """Drives episodes until ``total_steps``; returns rates and per-stage times."""
    steps, wall_s, cpu_s, resets_s, episode_rates = 0, 0.0, 0.0, [], []
    stage_s: dict[str, float] = {}
    seed = 0
    speed = env.scenario.controller.target_speed_mps
    zero = np.zeros(2, dtype=np.float32)
    while steps < total_steps:
        t0 = time.perf_counter()
        obs, _ = env.reset(seed=seed)
        resets_s.append(time.perf_counter() - t0)
        seed += 1
        n, w0, c0 = 0, time.perf_counter(), time.process_time()
        while n < 800 and steps + n < total_steps:
            a = zero if residual else pursuit_action(obs, env.max_speed_mps, speed)
            obs, _, term, _, _ = env.step(a)
            n += 1
            if term:
                break
        dw, dc = time.perf_counter() - w0, time.process_time() - c0
        steps, wall_s, cpu_s = steps + n, wall_s + dw, cpu_s + dc
        episode_rates.append(n / dw)
        for k, v in env._ep.loop.timing.total_s.items():
            stage_s[k] = stage_s.get(k, 0.0) + v
    return {
        "steps": steps,
        "episodes": len(resets_s),
        "steps_per_s": steps / wall_s,
        "steps_per_cpu_s": steps / cpu_s,
        "best_episode_steps_per_s": max(episode_rates),
        "with_resets_steps_per_s": steps / (wall_s + sum(resets_s)),
        "reset_ms": 1e3 * statistics.median(resets_s),
        **{f"{k}_ms": 1e3 * v / steps for k, v in sorted(stage_s.items())},
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=3000, help="env steps per configuration")
    ap.add_argument("--scenario", default="slalom_10")
    ap.add_argument("--core", type=int, default=0, help="CPU core to pin to (-1: no pinning)")
    args = ap.parse_args()
    if args.core >= 0 and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {args.core})
    from rich.console import Console
    from rich.table import Table

    configs = [("ground_truth", False), ("ground_truth", True), ("full", False)]
    results: list[tuple[str, dict[str, float] | str]] = []
    tick_us = [bare_physics_us_per_tick(args.scenario)]
    for perception, residual in configs:
        label = f"{perception} / {'residual' if residual else 'direct'}"
        try:
            env = SlalomEnv(scenario=args.scenario, perception=perception, residual=residual)
            results.append((label, run_config(env, residual, args.steps)))
        except Exception as e:  # noqa: BLE001 - a missing stack is reported, not fatal
            results.append((label, f"not available: {type(e).__name__}: {e}"[:160]))
    tick_us.append(bare_physics_us_per_tick(args.scenario))
    ceiling = 1e6 / (25 * statistics.mean(tick_us))
    for _, r in results:
        if isinstance(r, dict):
            r["physics_us_per_tick_bare"] = statistics.mean(tick_us)
            r["physics_ceiling_steps_per_s"] = ceiling
            r["of_ceiling"] = r["steps_per_s"] / ceiling
    keys = sorted({k for _, r in results if isinstance(r, dict) for k in r})
    table = Table(title=f"conesim/Slalom-v0 on one core ({args.scenario}, 20 Hz, 25 ticks/step)")
    table.add_column("metric (stage times: ms per env step)", no_wrap=True)
    for label, _ in results:
        table.add_column(label, justify="right")
    for k in keys:
        row = []
        for _, r in results:
            v = r.get(k) if isinstance(r, dict) else None
            whole = "steps_per" in k or k in ("steps", "episodes")
            whole = whole or k == "physics_ceiling_steps_per_s"
            row.append("" if v is None else (f"{v:.0f}" if whole else f"{v:.3f}"))
        table.add_row(k, *row)
    console = Console()
    console.print(table)
    for label, r in results:
        if isinstance(r, str):
            console.print(f"{label}: {r}", highlight=False)


if __name__ == "__main__":
    main()
