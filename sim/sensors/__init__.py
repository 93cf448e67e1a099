"""Sensors: components that need the truth to make their output (see DESIGN.md).

:class:`SensorsConfig` is the scenario's ``[sensors]`` table: ``[sensors.lidar]``
(:class:`~sim.sensors.lidar.LidarConfig`) and ``[sensors.camera]``
(:class:`~sim.sensors.camera.CameraConfig`).
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict

from sim.sensors.camera import CameraConfig
from sim.sensors.lidar import LidarConfig


class SensorsConfig(BaseModel):
    """The scenario's ``[sensors]`` table."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    lidar: LidarConfig = LidarConfig()
    camera: CameraConfig = CameraConfig()


__all__ = ["CameraConfig", "LidarConfig", "SensorsConfig"]
