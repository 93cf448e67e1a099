"""The seams of the car's software: what an estimator, classifier, planner and
controller must offer to plug into :class:`~conesim.stack.autonomy.Autonomy`.

Each is a :class:`typing.Protocol`: a user's class conforms by having the methods (no
base class needed). :mod:`conesim.stack.registry` checks a class named in a scenario
against its protocol before a run starts.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol, runtime_checkable

import numpy as np

from conesim.msgs import (
    ConeDetection,
    GnssFix,
    Path2D,
    Pose2D,
    PoseMeasurement,
    VehicleCommand,
    WheelOdometry,
)


@runtime_checkable
class PoseEstimator(Protocol):
    """Messages in, the pose of ``base`` in ``map`` out.

    ``inputs`` names the sensor streams it consumes (any of ``"pose_truth"``,
    ``"encoders"``, ``"vio"``, ``"gnss"``); the simulator, or a bag, delivers those.
    """

    inputs: frozenset[str]

    def on_odometry(self, odo: WheelOdometry) -> None: ...

    def on_pose(self, meas: PoseMeasurement) -> None: ...

    def on_fix(self, fix: GnssFix) -> None: ...

    def on_detections(
        self, detections: Sequence[ConeDetection], cones_xy_map_m: np.ndarray
    ) -> None: ...

    def pose(self) -> Pose2D: ...


@runtime_checkable
class CropClassifier(Protocol):
    """Cone / not cone for a batch of (N, S, S, 3) uint8 RGB crops."""

    def predict_proba(self, crops_rgb: np.ndarray) -> np.ndarray:
        """(N,) probability that each crop shows a cone."""
        ...

    def classify(self, crops_rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(scores (N,), accepted (N,) bool)``."""
        ...


@runtime_checkable
class Planner(Protocol):
    """The cone map in, a global path (and the side of each cone) out."""

    def update(self, cones_xy_map_m: np.ndarray, pose: Pose2D) -> Path2D:
        """The path for the current map: ``cones_xy_map_m`` (M, 2) in map order (a map
        only appends); ``pose`` the current estimate. Return the same object when nothing
        changed (the controller keeps its place on it).

        A planner that needs the cones' classes (Formula Student colours) takes a third
        keyword argument ``cone_classes``: (M,) indices into
        :data:`~conesim.msgs.CONE_CLASSES`, -1 unknown; :class:`Autonomy` passes it to
        a planner whose ``update`` has that parameter, and only then."""
        ...


@runtime_checkable
class Controller(Protocol):
    """Tracks a path: the pose estimate and speed in, a command out."""

    def step(
        self, pose: Pose2D, speed_mps: float, path: Path2D, target_speed_mps: float, t_s: float
    ) -> VehicleCommand: ...
