"""GNSS localisation: fixes alone, or fused with the kinematic bicycle in an EKF.

- ``mode = "fused"`` (default): :class:`~conesim.stack.estimation.ekf.PoseEkf`
  predicted with the bicycle odometry (:func:`~conesim.stack.estimation.bicycle.bicycle_step`)
  and corrected with every fix at its reported ``std_m``. The filter treats the fix
  errors as white; a standalone receiver's error is mostly slowly varying, so the
  estimate is pulled metres towards the biased fixes -- the imprecision the thesis found.
- ``mode = "alone"``: the position is the latest fix; the heading is the direction
  between the current fix and the last one at least ``heading_baseline_m`` away
  (course over ground), 0 until the car has moved that far.

The map frame's origin is the start pose; the fixes are taken to be expressed in it
(the receiver's local tangent frame aligned at the start).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from conesim.msgs import GnssFix, Pose2D, WheelOdometry
from conesim.stack.estimation.base import Estimator
from conesim.stack.estimation.bicycle import BicycleConfig, bicycle_step
from conesim.stack.estimation.ekf import PoseEkf
from conesim.stack.vehicle_model import VehicleModel


class GnssEstimatorConfig(BaseModel):
    """The ``[gnss_estimator]`` table."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    mode: Literal["fused", "alone"] = "fused"
    odo_pos_std_per_sqrt_m: float = Field(0.05, gt=0.0, le=10.0)
    odo_yaw_std_per_sqrt_m: float = Field(0.01, gt=0.0, le=10.0)
    heading_baseline_m: float = Field(2.0, gt=0.0, le=100.0)


class GnssEstimator(Estimator):
    """GNSS alone or GNSS + bicycle odometry.

    Args:
        config: the ``[gnss_estimator]`` table.
        bicycle: the odometry integration settings.
        vehicle: the stack's vehicle model (wheelbase) for the odometry prediction.
    """

    name = "gnss"

    @property
    def inputs(self) -> frozenset[str]:
        """The receiver's fixes, and the encoders when fused."""
        return frozenset({"gnss", "encoders"} if self.config.mode == "fused" else {"gnss"})

    def __init__(
        self,
        config: GnssEstimatorConfig | None = None,
        bicycle: BicycleConfig | None = None,
        vehicle: VehicleModel | None = None,
    ) -> None:
        super().__init__()
        self.config = config if config is not None else GnssEstimatorConfig()
        self.bicycle = bicycle if bicycle is not None else BicycleConfig()
        self.vehicle = vehicle if vehicle is not None else VehicleModel()
        self.ekf = PoseEkf(self.config.odo_pos_std_per_sqrt_m, self.config.odo_yaw_std_per_sqrt_m)
        self._last_odo_t_s = 0.0
        self._anchor_xy: np.ndarray | None = None
        self._yaw_rad = 0.0

    def on_odometry(self, odo: WheelOdometry) -> None:
        dt = odo.t_s - self._last_odo_t_s
        self._last_odo_t_s = odo.t_s
        if self.config.mode != "fused" or not 0.0 < dt <= self.bicycle.max_dt_s:
            return
        d = bicycle_step(np.zeros(3), odo.speed_mps, odo.steer_rad, dt, self.vehicle.wheelbase_m)
        self.ekf.predict(float(d[0]), float(d[1]), float(d[2]))
        self._pose = Pose2D(*(float(v) for v in self.ekf.x), t_s=odo.t_s)

    def on_fix(self, fix: GnssFix) -> None:
        xy = np.array([fix.x_m, fix.y_m])
        if self.config.mode == "fused":
            self.ekf.update_position(xy, fix.std_m)
            self._pose = Pose2D(*(float(v) for v in self.ekf.x), t_s=fix.t_s)
            return
        if self._anchor_xy is None:
            self._anchor_xy = xy
        elif math.dist(xy, self._anchor_xy) >= self.config.heading_baseline_m:
            self._yaw_rad = math.atan2(xy[1] - self._anchor_xy[1], xy[0] - self._anchor_xy[0])
            self._anchor_xy = xy
        self._pose = Pose2D(fix.x_m, fix.y_m, self._yaw_rad, t_s=fix.t_s)
