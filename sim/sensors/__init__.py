"""Sensors: components that need the truth to make their output (see DESIGN.md).

:class:`SensorsConfig` is the scenario's ``[sensors]`` table: ``[sensors.lidar]``
(:class:`~sim.sensors.lidar.LidarConfig`), ``[sensors.camera]``
(:class:`~sim.sensors.camera.CameraConfig`), ``[sensors.encoders]``
(:class:`~sim.sensors.encoders.EncoderConfig`), ``[sensors.vio]``
(:class:`~sim.sensors.drift.VioDriftConfig`) and ``[sensors.gnss]``
(:class:`~sim.sensors.drift.GnssConfig`). Which of them run is the stack's choice: the
estimator's inputs and the perception source.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict

from sim.sensors.camera import CameraConfig
from sim.sensors.drift import GnssConfig, VioDriftConfig
from sim.sensors.encoders import EncoderConfig
from sim.sensors.lidar import LidarConfig


class SensorsConfig(BaseModel):
    """The scenario's ``[sensors]`` table."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    lidar: LidarConfig = LidarConfig()
    camera: CameraConfig = CameraConfig()
    encoders: EncoderConfig = EncoderConfig()
    vio: VioDriftConfig = VioDriftConfig()
    gnss: GnssConfig = GnssConfig()


__all__ = [
    "CameraConfig",
    "EncoderConfig",
    "GnssConfig",
    "LidarConfig",
    "SensorsConfig",
    "VioDriftConfig",
]
