"""The env refuses a non-finite action without storing it, and renders with no display
and no MUJOCO_GL set (issue 17)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import gymnasium
import numpy as np
import pytest

import conesim.envs  # noqa: F401  (registers the env)

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("bad", [[np.nan, 0.0], [0.0, np.inf], [-np.inf, np.nan]])
def test_non_finite_action_is_refused_and_not_stored(bad: list[float]) -> None:
    env = gymnasium.make("conesim/Slalom-v0", perception="ground_truth")
    env.reset(seed=0)
    inner = env.unwrapped
    with pytest.raises(ValueError, match="action must be finite"):
        env.step(np.array(bad))
    assert inner._ep.actions == []
    obs, *_ = env.step(np.array([0.0, 0.0]))
    assert np.isfinite(obs).all() and np.isfinite(inner._ep.loop.actuation.steer_rad)
    env.close()


def test_render_without_display_or_mujoco_gl() -> None:
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY")}
    env["PYTHONPATH"] = str(REPO)
    code = (
        "import gymnasium, conesim.envs\n"
        "e = gymnasium.make('conesim/Slalom-v0', render_mode='rgb_array', "
        "perception='ground_truth')\n"
        "e.reset(seed=0)\n"
        "img = e.render()\n"
        "assert img.shape[2] == 3 and img.std() > 0, img.shape\n"
        "print('ok')\n"
    )
    r = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=REPO
    )
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr[-2000:]
