"""Ground-truth pass-through: the estimate is the pose measurement as it arrives."""

from __future__ import annotations

from conesim.msgs import PoseMeasurement
from conesim.stack.estimation.base import Estimator


class GroundTruthEstimator(Estimator):
    """Perfect localisation: passes the ground-truth pose sensor through."""

    name = "ground_truth"
    inputs = frozenset({"pose_truth"})

    def on_pose(self, meas: PoseMeasurement) -> None:
        self._pose = meas.pose
