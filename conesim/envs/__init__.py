"""Gymnasium environments: ``conesim/Slalom-v0`` (:mod:`conesim.envs.slalom`) and
``conesim/Trackdrive-v0`` (:mod:`conesim.envs.trackdrive`).

Importing this package registers them with Gymnasium, with a string entry point: the env
module (and the closed loop behind it) loads only on ``gymnasium.make``. Without an
import first, ``gymnasium.make("conesim.envs:conesim/Slalom-v0")`` imports this package
itself (Gymnasium's ``module:id`` form).
"""

import os

# Headless by default, as the CLI does (conesim.cli.common.setup_gl): EGL where no display
# exists, set before MuJoCo loads (render() would fail with "an OpenGL platform library
# has not been loaded"). A MUJOCO_GL you set is left alone.
if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"

import gymnasium  # noqa: E402

#: the env's time limit, applied by Gymnasium's ``TimeLimit``: 40 s at 20 Hz, the same
#: as :data:`conesim.envs.slalom.MAX_EPISODE_STEPS` (not imported: that loads the loop)
SLALOM_MAX_EPISODE_STEPS = 800

if "conesim/Slalom-v0" not in gymnasium.registry:  # a worker process may have it already
    gymnasium.register(
        id="conesim/Slalom-v0",
        entry_point="conesim.envs.slalom:SlalomEnv",
        max_episode_steps=SLALOM_MAX_EPISODE_STEPS,
    )

#: 220 s at 20 Hz (:data:`conesim.envs.trackdrive.MAX_EPISODE_STEPS`)
TRACKDRIVE_MAX_EPISODE_STEPS = 4400

if "conesim/Trackdrive-v0" not in gymnasium.registry:
    gymnasium.register(
        id="conesim/Trackdrive-v0",
        entry_point="conesim.envs.trackdrive:TrackdriveEnv",
        max_episode_steps=TRACKDRIVE_MAX_EPISODE_STEPS,
    )
