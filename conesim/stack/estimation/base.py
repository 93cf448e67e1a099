"""The estimator interface: messages in, a pose in ``map`` out.

Every source (ground truth, kinematic bicycle, VIO-like drift, GNSS, cone localisation)
implements :class:`Estimator`; the car's software
(:class:`~conesim.stack.autonomy.Autonomy`) feeds it the messages of the sensors it names
in :attr:`Estimator.inputs` and asks for :meth:`Estimator.pose` when the map or the
controller needs it.
Unused inputs are ignored by the default methods.
"""

from __future__ import annotations

from collections.abc import Sequence

from conesim.msgs import ConeDetection, GnssFix, Pose2D, PoseMeasurement, WheelOdometry


class Estimator:
    """Base class: the pose estimate of ``base`` in ``map`` (the start pose)."""

    name = "base"
    #: the sensor streams this estimator consumes, any of ``"pose_truth"`` (a perfect
    #: pose sensor), ``"encoders"`` (:class:`WheelOdometry`), ``"vio"`` (VIO-like
    #: :class:`PoseMeasurement`), ``"gnss"`` (:class:`GnssFix`); the simulator (or a
    #: bag) provides these and only these
    inputs: frozenset[str] = frozenset()

    def __init__(self) -> None:
        self._pose = Pose2D(0.0, 0.0, 0.0, 0.0)

    def on_odometry(self, odo: WheelOdometry) -> None:
        """Wheel speed and steering angle from the encoders."""

    def on_pose(self, meas: PoseMeasurement) -> None:
        """A pose from an odometry source (truth or VIO-like)."""

    def on_fix(self, fix: GnssFix) -> None:
        """An absolute position fix."""

    def on_detections(self, detections: Sequence[ConeDetection], cones_xy_map_m) -> None:
        """Cone detections in ``base`` and the current map (for cone localisation)."""

    def pose(self) -> Pose2D:
        """The current estimate."""
        return self._pose
