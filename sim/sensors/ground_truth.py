"""A ground-truth cone detector: the cones a sensor on the car could see, exactly.

It stands behind the perception seam (``perception = "ground_truth"``): it emits the
:class:`~conesim.msgs.ConeDetection` messages the real perception stack would, but
from the truth. A cone is reported when it is ahead of the LiDAR, within range, inside
the camera's horizontal field of view, and not occluded (a ray from the LiDAR to the
cone's body at 0.15 m height hits that cone first). It lives in ``sim`` because it needs
the truth.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from conesim.msgs import ConeDetection, PoseMeasurement
from sim.world import WORLD_GEOMGROUP, World

_PROBE_HEIGHT_M = 0.15


class GroundTruthDetectorConfig(BaseModel):
    """Visibility limits of the ground-truth detector."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    rate_hz: float = Field(10.0, gt=0.0, le=100.0)
    range_max_m: float = Field(38.0, gt=0.0, le=200.0)
    fov_horizontal_deg: float = Field(70.42, gt=0.0, le=360.0)


class GroundTruthDetector:
    """Emits true cone positions in ``base`` for the visible cones."""

    def __init__(self, world: World, config: GroundTruthDetectorConfig) -> None:
        self._world = world
        self.config = config
        self._half_fov_rad = math.radians(config.fov_horizontal_deg) / 2.0
        self._geomid = np.zeros(1, dtype=np.int32)

    def visible_cones(self) -> np.ndarray:
        """Indices of the cones visible from the LiDAR site now."""
        w, m, d = self._world, self._world.model, self._world.data
        origin = d.site_xpos[w.lidar_site_id].copy()
        R = d.site_xmat[w.lidar_site_id].reshape(3, 3)
        targets = w.cone_positions_xyz()
        targets[:, 2] += _PROBE_HEIGHT_M
        visible = []
        for i, target in enumerate(targets):
            vec = target - origin
            local = R.T @ vec
            horiz = math.hypot(local[0], local[1])
            if local[0] <= 0.0 or horiz > self.config.range_max_m:
                continue
            if abs(math.atan2(local[1], local[0])) > self._half_fov_rad:
                continue
            mujoco.mj_ray(m, d, origin, vec, WORLD_GEOMGROUP, 1, w.chassis_body_id, self._geomid)
            if self._geomid[0] >= 0 and w.geom_cone_index[self._geomid[0]] == i:
                visible.append(i)
        return np.array(visible, dtype=np.int64)

    def detect(self) -> list[ConeDetection]:
        """Detections of the visible cones, base centre in ``base``."""
        w = self._world
        pose = w.vehicle_pose()
        idx = self.visible_cones()
        if idx.size == 0:
            return []
        xy_map = w.cone_positions_xyz()[idx, :2]
        xy_base = pose.transform_to_base(xy_map)
        return [
            ConeDetection(
                xy_base_m=xy_base[k].copy(),
                score=1.0,
                t_s=pose.t_s,
                range_m=float(np.hypot(*xy_base[k])),
            )
            for k in range(len(idx))
        ]


class GroundTruthPoseSensor:
    """The vehicle's true pose as a :class:`~conesim.msgs.PoseMeasurement` (perfect
    localisation, ``estimation = "ground_truth"``)."""

    def __init__(self, world: World) -> None:
        self._world = world

    def measure(self) -> PoseMeasurement:
        pose = self._world.vehicle_pose()
        return PoseMeasurement(pose=pose, t_s=pose.t_s)
