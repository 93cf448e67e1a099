"""VIO pass-through: the estimate is the VIO-like odometry's pose as it arrives.

The VIO stand-in (``sim.sensors.drift.VioDrift``) already publishes a pose in its own
odometry frame, aligned with ``map`` at the start; on the car the stack would subscribe
to ROVIO's odometry topic the same way. Its drift is the sensor's, not this class'.
"""

from __future__ import annotations

from conesim.msgs import PoseMeasurement
from conesim.stack.estimation.base import Estimator


class VioEstimator(Estimator):
    """Passes the VIO pose through."""

    name = "vio_drift"
    inputs = frozenset({"vio"})

    def on_pose(self, meas: PoseMeasurement) -> None:
        self._pose = meas.pose
