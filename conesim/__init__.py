"""conesim: a simulation-first closed-loop testbed for LiDAR + camera cone detection."""

__version__ = "0.1.0"


def _register_envs() -> None:
    """Registers ``conesim/Slalom-v0`` with Gymnasium (a string entry point, so the env
    module loads only on ``gymnasium.make``). Importing gymnasium costs ~0.1 s; without
    gymnasium, or when already registered (a worker process), nothing happens."""
    try:
        import gymnasium
    except ImportError:  # pragma: no cover - gymnasium is a dependency
        return
    if "conesim/Slalom-v0" not in gymnasium.registry:
        gymnasium.register(
            id="conesim/Slalom-v0",
            entry_point="conesim.envs.slalom:SlalomEnv",
            max_episode_steps=800,  # 40 s at 20 Hz (conesim.envs.slalom.MAX_EPISODE_STEPS)
        )


_register_envs()
