"""Trains PPO (stable-baselines3, ``pip install conesim[rl]``) on conesim/Slalom-v0 and
compares the learned policy's return with pure pursuit's.

    python examples/train_ppo.py [--timesteps 20000] [--direct] [--eval-seeds 3]

By default the policy is a residual on top of pure pursuit (``residual=True``); with
``--direct`` it steers and sets the speed itself. Pure pursuit's return is the same env
driven with a zero residual. Both are evaluated deterministically on the same held-out
scenario seeds (1000, 1001, ...). A brief run learns little: this shows the wiring.
"""

from __future__ import annotations

import argparse

import gymnasium
import numpy as np

import conesim.envs  # noqa: F401  (registers conesim/Slalom-v0)


def episode(env: gymnasium.Env, seed: int, policy) -> tuple[float, bool]:
    """Return and success of one episode on scenario seed ``seed``."""
    obs, _ = env.reset(options={"loop_seed": seed})
    total, done, info = 0.0, False, {}
    while not done:
        obs, r, term, trunc, info = env.step(policy(obs))
        total += r
        done = term or trunc
    return total, bool(info.get("metrics", {}).get("success", False))


def main() -> None:
    ap = argparse.ArgumentParser(
        prog="python examples/train_ppo.py",
        description=__doc__.replace("``", ""),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument(
        "--scenario", default="slalom_10", help="scenario name or file (default slalom_10)"
    )
    ap.add_argument(
        "--timesteps", type=int, default=20_000, help="PPO training steps (default 20000)"
    )
    ap.add_argument(
        "--direct",
        action="store_true",
        help="the policy steers and sets the speed itself (default: a residual on top of "
        "pure pursuit)",
    )
    ap.add_argument(
        "--eval-seeds",
        type=int,
        default=3,
        metavar="N",
        help="evaluate both on scenario seeds 1000..1000+N-1 (default 3)",
    )
    ap.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    args = ap.parse_args()
    try:
        import torch
        from stable_baselines3 import PPO
        from stable_baselines3.common.env_util import make_vec_env
    except ImportError:
        raise SystemExit("needs stable-baselines3: pip install 'conesim[rl]'") from None
    torch.set_num_threads(1)
    kwargs = {"scenario": args.scenario, "residual": not args.direct}
    venv = make_vec_env("conesim/Slalom-v0", n_envs=2, seed=args.seed, env_kwargs=kwargs)
    model = PPO("MlpPolicy", venv, n_steps=512, batch_size=128, seed=args.seed, verbose=0)
    model.learn(total_timesteps=args.timesteps, progress_bar=False)
    venv.close()

    learned_env = gymnasium.make("conesim/Slalom-v0", **kwargs)
    pursuit_env = gymnasium.make("conesim/Slalom-v0", scenario=args.scenario, residual=True)
    zero = np.zeros(2, dtype=np.float32)
    seeds = [1000 + i for i in range(args.eval_seeds)]
    learned = [
        episode(learned_env, s, lambda o: model.predict(o, deterministic=True)[0]) for s in seeds
    ]
    pursuit = [episode(pursuit_env, s, lambda o: zero) for s in seeds]
    for name, res in (("PPO", learned), ("pure pursuit", pursuit)):
        rets = [r for r, _ in res]
        wins = sum(ok for _, ok in res)
        print(
            f"{name:>12}: mean return {np.mean(rets):8.1f}  (min {min(rets):.1f}, "
            f"max {max(rets):.1f}), success {wins}/{len(res)}"
        )
    print(f"PPO: {args.timesteps} steps, {'direct' if args.direct else 'residual'} actions")


if __name__ == "__main__":
    main()
