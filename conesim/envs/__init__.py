"""Gymnasium environments: ``conesim/Slalom-v0`` (:mod:`conesim.envs.slalom`).

They are registered with Gymnasium when ``conesim`` is imported; this package itself
imports nothing heavy, so ``gymnasium.make`` loads the env module only when asked.
"""
