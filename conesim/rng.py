"""One random stream per named component of a run, all from one seed (numpy + zlib only)."""

from __future__ import annotations

import zlib

import numpy as np


def component_rng(seed: int, name: str) -> np.random.Generator:
    """An independent, reproducible random stream for one named component of a run.

    The stream is ``SeedSequence(seed, spawn_key=(crc32(name),))``: the same seed and
    name give the same stream, different names independent ones, whatever else runs.
    """
    return np.random.default_rng(
        np.random.SeedSequence(seed, spawn_key=(zlib.crc32(name.encode()),))
    )
