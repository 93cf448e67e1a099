"""Tiny user components named by import path in scenario tests (``user_components:...``)."""

from __future__ import annotations

import numpy as np

from conesim.msgs import Path2D, Pose2D


class StraightPlanner:
    """Conforms to :class:`~conesim.stack.interfaces.Planner`: a straight path ahead."""

    def __init__(self, length_m: float = 50.0) -> None:
        self.length_m = length_m

    def update(self, cones_xy_map_m: np.ndarray, pose: Pose2D) -> Path2D:
        raise NotImplementedError


class PlannerWithoutUpdate:
    """Does not conform to :class:`~conesim.stack.interfaces.Planner`: no ``update``."""

    def plan(self, cones_xy_map_m: np.ndarray, pose: Pose2D) -> Path2D:
        raise NotImplementedError
