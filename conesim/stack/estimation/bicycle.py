"""Kinematic bicycle odometry: rear wheel speed and steering angle integrated to a pose.

Source: the kinematic bicycle model about the rear axle (Rajamani, *Vehicle Dynamics and
Control*, 2nd ed., 2012, sec. 2.2; PythonRobotics ``PathTracking``):
``x' = v cos(yaw)``, ``y' = v sin(yaw)``, ``yaw' = v tan(delta) / L``, with ``v`` the
rear-axle speed and ``delta`` the bicycle-equivalent front steering angle. The reference
point is ``base`` (rear-axle centre), so no slip angle term is needed. The thesis' final
choice of state estimation.

Each :class:`~conesim.msgs.WheelOdometry` message covers the interval since the previous
one (its speed is the encoder's mean over that interval); the motion over it is
integrated exactly as an arc of constant speed and curvature (:func:`bicycle_step`). The
model knows no slip: its error comes from the tyres' slip in the physics, the encoders'
noise and scale error and the steering offset.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from conesim.msgs import Pose2D, WheelOdometry, wrap_angle
from conesim.stack.estimation.base import Estimator
from conesim.stack.vehicle_model import VehicleModel

_STRAIGHT_RAD = 1e-9


class BicycleConfig(BaseModel):
    """The ``[estimation.bicycle]`` table (the wheelbase is the stack's
    :class:`~conesim.stack.vehicle_model.VehicleModel`).

    Attributes:
        max_dt_s: longer gaps between messages are not integrated (a dropped link).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    max_dt_s: float = Field(0.5, gt=0.0, le=10.0)


def bicycle_step(
    pose_xyyaw: np.ndarray, speed_mps: float, steer_rad: float, dt_s: float, wheelbase_m: float
) -> np.ndarray:
    """One exact arc of the kinematic bicycle.

    Args:
        pose_xyyaw: (3,) ``x_m, y_m, yaw_rad`` of the rear axle in ``map``.
        speed_mps: rear-axle speed over the step (+ forward).
        steer_rad: bicycle steering angle over the step (+ left).
        dt_s: step length.
        wheelbase_m: axle distance.

    Returns:
        (3,) the pose after the step; for ``yaw' - yaw = d`` and radius ``R = L / tan(delta)``
        ``x += R (sin yaw' - sin yaw)``, ``y -= R (cos yaw' - cos yaw)``.
    """
    x, y, yaw = (float(v) for v in pose_xyyaw)
    ds = speed_mps * dt_s
    kappa = math.tan(steer_rad) / wheelbase_m
    dyaw = ds * kappa
    if abs(dyaw) < _STRAIGHT_RAD:
        return np.array([x + ds * math.cos(yaw), y + ds * math.sin(yaw), yaw])
    radius = 1.0 / kappa
    yaw2 = yaw + dyaw
    return np.array(
        [
            x + radius * (math.sin(yaw2) - math.sin(yaw)),
            y - radius * (math.cos(yaw2) - math.cos(yaw)),
            float(wrap_angle(yaw2)),
        ]
    )


class BicycleEstimator(Estimator):
    """Dead reckoning from :class:`WheelOdometry` with the kinematic bicycle.

    Args:
        config: the integration settings.
        vehicle: the stack's vehicle model (wheelbase).
    """

    name = "bicycle"
    inputs = frozenset({"encoders"})

    def __init__(
        self, config: BicycleConfig | None = None, vehicle: VehicleModel | None = None
    ) -> None:
        super().__init__()
        self.config = config if config is not None else BicycleConfig()
        self.vehicle = vehicle if vehicle is not None else VehicleModel()
        self._state = np.zeros(3)
        self._last_t_s: float | None = 0.0

    def on_odometry(self, odo: WheelOdometry) -> None:
        dt = odo.t_s - (self._last_t_s if self._last_t_s is not None else odo.t_s)
        self._last_t_s = odo.t_s
        if 0.0 < dt <= self.config.max_dt_s:
            self._state = bicycle_step(
                self._state, odo.speed_mps, odo.steer_rad, dt, self.vehicle.wheelbase_m
            )
        self._pose = Pose2D(*(float(v) for v in self._state), t_s=odo.t_s)
