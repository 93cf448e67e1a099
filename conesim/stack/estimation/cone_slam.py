"""Cone localisation: an EKF that corrects the odometry pose with re-observed mapped cones.

The thesis' outlook ("localise against the computed position of already detected cones
... in combination with ROVIO"), built as EKF localisation against known landmarks
(Thrun, Burgard & Fox, *Probabilistic Robotics*, 2005, ch. 7.4-7.5):

- **predict** with the odometry source the scenario names: the relative motion between
  consecutive VIO poses (``odometry = "vio_drift"``: only VIO's *local* accuracy is
  used, not its drifting global pose), or the kinematic bicycle on the encoders
  (``odometry = "bicycle"``); process noise grows with the distance driven;
- **associate** each detection (in ``base``) with the nearest mapped cone to where the
  current estimate puts it in ``map``, if within ``gate_m``; others are left to the map;
- **update** with every associated detection as a point landmark observation.

It corrects the pose only. The cone map stays the thesis' first-detection map: a cone's
mapped position is never changed, and the map is treated as exact. The loop calls
:meth:`ConeSlamEstimator.on_detections` before the map adds the batch, so a cone seen for
the first time is never used to correct the pose it is about to be placed with. The pose
so becomes consistent with the map rather than with the truth: cones mapped early
anchor the frame, and the error of the estimate relative to the map (what the planner
and controller act on) stays at the detector's noise level while the absolute error can
still be whatever the pose was when the first cones were mapped.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from conesim.msgs import ConeDetection, Pose2D, PoseMeasurement, WheelOdometry, wrap_angle
from conesim.stack.estimation.base import Estimator
from conesim.stack.estimation.bicycle import BicycleConfig, bicycle_step
from conesim.stack.estimation.ekf import PoseEkf
from conesim.stack.vehicle_model import VehicleModel


class ConeSlamConfig(BaseModel):
    """The ``[cone_slam]`` table.

    Attributes:
        odometry: the prediction source.
        gate_m: association gate in ``map`` (the cone map's association radius, 1 m).
        meas_std_m: 1-sigma of a detection's position (a VLP-16 return is good to ~3 cm;
            0.05 m allows for the cone centre estimated from a few points).
        meas_std_per_m: added per metre of range (0.4 deg azimuth step: 0.007 m/m at
            most, ~0.002 m/m after averaging a cone's points).
        pos_std_per_sqrt_m: odometry position noise per square-root metre.
        yaw_std_per_sqrt_m: odometry heading noise per square-root metre (0.03: loose
            enough to follow a VIO yaw-rate bias of ~1 deg/s between detections, which
            would otherwise lag and leak into newly mapped far cones).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    odometry: Literal["vio_drift", "bicycle"] = "vio_drift"
    gate_m: float = Field(1.0, gt=0.0, le=10.0)
    meas_std_m: float = Field(0.05, gt=0.0, le=5.0)
    meas_std_per_m: float = Field(0.002, ge=0.0, le=1.0)
    pos_std_per_sqrt_m: float = Field(0.05, gt=0.0, le=10.0)
    yaw_std_per_sqrt_m: float = Field(0.03, gt=0.0, le=10.0)


def associate_nearest(
    predicted_xy_map_m: np.ndarray, cones_xy_map_m: np.ndarray, gate_m: float
) -> np.ndarray:
    """(N,) index of the nearest mapped cone within ``gate_m`` of each prediction, or -1."""
    pred = np.asarray(predicted_xy_map_m, dtype=np.float64).reshape(-1, 2)
    cones = np.asarray(cones_xy_map_m, dtype=np.float64).reshape(-1, 2)
    out = np.full(len(pred), -1, dtype=np.int64)
    if len(cones) == 0 or len(pred) == 0:
        return out
    d = np.linalg.norm(pred[:, None, :] - cones[None, :, :], axis=-1)
    j = d.argmin(axis=1)
    ok = d[np.arange(len(pred)), j] <= gate_m
    out[ok] = j[ok]
    return out


class ConeSlamEstimator(Estimator):
    """Odometry + re-observed mapped cones in an EKF.

    Args:
        config: the ``[cone_slam]`` table.
        bicycle: the integration settings for ``odometry = "bicycle"``.
        vehicle: the stack's vehicle model (wheelbase) for ``odometry = "bicycle"``.
    """

    name = "cone_slam"

    @property
    def inputs(self) -> frozenset[str]:
        """The odometry source the config names."""
        return frozenset({"vio" if self.config.odometry == "vio_drift" else "encoders"})

    def __init__(
        self,
        config: ConeSlamConfig | None = None,
        bicycle: BicycleConfig | None = None,
        vehicle: VehicleModel | None = None,
    ) -> None:
        super().__init__()
        self.config = config if config is not None else ConeSlamConfig()
        self.bicycle = bicycle if bicycle is not None else BicycleConfig()
        self.vehicle = vehicle if vehicle is not None else VehicleModel()
        self.ekf = PoseEkf(self.config.pos_std_per_sqrt_m, self.config.yaw_std_per_sqrt_m)
        self._last_vio: Pose2D | None = Pose2D(0.0, 0.0, 0.0, 0.0)
        self._last_odo_t_s = 0.0
        self.n_updates = 0

    def _set_pose(self, t_s: float) -> None:
        self._pose = Pose2D(*(float(v) for v in self.ekf.x), t_s=t_s)

    def on_pose(self, meas: PoseMeasurement) -> None:
        if self.config.odometry != "vio_drift":
            return
        prev, now = self._last_vio, meas.pose
        self._last_vio = now
        if prev is None:
            return
        d = prev.transform_to_base(np.array([[now.x_m, now.y_m]]))[0]
        self.ekf.predict(float(d[0]), float(d[1]), float(wrap_angle(now.yaw_rad - prev.yaw_rad)))
        self._set_pose(meas.t_s)

    def on_odometry(self, odo: WheelOdometry) -> None:
        if self.config.odometry != "bicycle":
            return
        dt = odo.t_s - self._last_odo_t_s
        self._last_odo_t_s = odo.t_s
        if not 0.0 < dt <= self.bicycle.max_dt_s:
            return
        d = bicycle_step(np.zeros(3), odo.speed_mps, odo.steer_rad, dt, self.vehicle.wheelbase_m)
        self.ekf.predict(float(d[0]), float(d[1]), float(d[2]))
        self._set_pose(odo.t_s)

    def on_detections(
        self, detections: Sequence[ConeDetection], cones_xy_map_m: np.ndarray
    ) -> None:
        """Corrects the pose with the detections of already-mapped cones."""
        cones = np.asarray(cones_xy_map_m, dtype=np.float64).reshape(-1, 2)
        if len(detections) == 0 or len(cones) == 0:
            return
        z = np.array([np.asarray(d.xy_base_m, dtype=np.float64)[:2] for d in detections])
        match = associate_nearest(self._pose.transform_to_map(z), cones, self.config.gate_m)
        c = self.config
        for k in np.flatnonzero(match >= 0):
            std = c.meas_std_m + c.meas_std_per_m * float(np.hypot(*z[k]))
            self.ekf.update_landmark(z[k], cones[match[k]], std)
            self.n_updates += 1
        self._set_pose(max(self._pose.t_s, float(detections[0].t_s)))
