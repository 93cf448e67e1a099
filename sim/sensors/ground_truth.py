"""A ground-truth cone detector: the cones a sensor on the car could see, exactly.

It stands behind the perception seam (``[perception] source = "ground_truth"``): it emits the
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

from conesim.msgs import ConeDetection, Pose2D, PoseMeasurement
from sim.world import WORLD_GEOMGROUP, World

_PROBE_HEIGHT_M = 0.15
#: the class a cone kind is detected as (the thesis' cone has none: a binary detector)
CLASS_OF_KIND = {
    "fs_small_blue": "blue",
    "fs_small_yellow": "yellow",
    "fs_small_orange": "orange",
    "fs_large_orange": "big_orange",
}


class GroundTruthDetectorConfig(BaseModel):
    """Visibility limits of the ground-truth detector."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    rate_hz: float = Field(10.0, gt=0.0, le=100.0)
    range_max_m: float = Field(38.0, gt=0.0, le=200.0)
    fov_horizontal_deg: float = Field(70.42, gt=0.0, le=360.0)


class GroundTruthDetector:
    """Emits true cone positions in ``base`` for the visible cones, with their true
    class (``CLASS_OF_KIND``; ``None`` for the thesis' cone)."""

    def __init__(self, world: World, config: GroundTruthDetectorConfig) -> None:
        self._world = world
        self.config = config
        half_fov_rad = math.radians(config.fov_horizontal_deg) / 2.0
        # Beyond 90 deg either side everything ahead is inside.
        self._tan_half_fov = math.tan(half_fov_rad) if half_fov_rad < math.pi / 2 else 1e300
        self._geomid = np.zeros(1, dtype=np.int32)
        self._classes = [CLASS_OF_KIND.get(c.kind) for c in world.cones]

    def visible_cones(self) -> np.ndarray:
        """Indices of the cones visible from the LiDAR site now."""
        return np.array(self._visible()[0], dtype=np.int64)

    def _visible(self) -> tuple[list[int], list[list[float]]]:
        """The visible cones' indices and all cones' true positions ``[x, y]`` in
        ``map``. The few cones of a course are tested as floats (the same comparisons
        as on arrays, without numpy's cost per call)."""
        w, m, d = self._world, self._world.model, self._world.data
        vec = d.xpos[w.cone_body_ids]  # a copy (fancy indexing)
        cones_xy = vec[:, :2].tolist()
        origin = d.site_xpos[w.lidar_site_id].copy()
        vec[:, 2] += _PROBE_HEIGHT_M
        vec -= origin
        local = vec @ d.site_xmat[w.lidar_site_id].reshape(3, 3)  # rows: R.T @ v
        tan_half_fov, range2 = self._tan_half_fov, self.config.range_max_m**2
        visible = []
        geomid, cone_of_geom = self._geomid, w.geom_cone_index
        ray, group, chassis = mujoco.mj_ray, WORLD_GEOMGROUP, w.chassis_body_id
        for i, (x, y, _) in enumerate(local.tolist()):
            # Ahead, in range, and |atan2(y, x)| <= half the field of view (x > 0 here).
            if not (x > 0.0 and abs(y) <= x * tan_half_fov and x * x + y * y <= range2):
                continue
            # The first geom a ray from the LiDAR to the probe point hits must be the cone.
            ray(m, d, origin, vec[i], group, 1, chassis, geomid)
            if geomid[0] >= 0 and cone_of_geom[geomid[0]] == i:
                visible.append(i)
        return visible, cones_xy

    def detect(self, pose: Pose2D | None = None) -> list[ConeDetection]:
        """Detections of the visible cones, base centre in ``base``; ``pose``: the car's
        true pose now when the caller has it (``world.vehicle_pose()``)."""
        idx, cones = self._visible()
        if not idx:
            return []
        if pose is None:
            pose = self._world.vehicle_pose()
        # Pose2D.transform_to_base on floats (element-wise, the same numbers).
        c, s = float(np.cos(pose.yaw_rad)), float(np.sin(pose.yaw_rad))
        px, py, t_s = pose.x_m, pose.y_m, pose.t_s
        rows = []
        for i in idx:
            dx, dy = cones[i][0] - px, cones[i][1] - py
            rows.append((c * dx + s * dy, -s * dx + c * dy))
        xy_base = np.array(rows)
        classes = self._classes
        return [
            ConeDetection(
                xy_base_m=xy,
                score=1.0,
                t_s=t_s,
                range_m=math.hypot(bx, by),
                cone_class=classes[i],
                class_prob=1.0 if classes[i] is not None else 0.0,
            )
            for xy, (bx, by), i in zip(xy_base, rows, idx, strict=True)
        ]


class GroundTruthPoseSensor:
    """The vehicle's true pose as a :class:`~conesim.msgs.PoseMeasurement` (perfect
    localisation, ``[estimation] source = "ground_truth"``)."""

    def __init__(self, world: World) -> None:
        self._world = world

    def measure(self, pose: Pose2D | None = None) -> PoseMeasurement:
        """The true pose now; ``pose``: it, when the caller has it
        (``world.vehicle_pose()``)."""
        if pose is None:
            pose = self._world.vehicle_pose()
        return PoseMeasurement(pose=pose, t_s=pose.t_s)
