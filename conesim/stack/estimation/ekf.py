"""A planar pose EKF: odometry increments in, position fixes and landmark ranges out.

State ``[x_m, y_m, yaw_rad]`` of ``base`` in ``map`` with covariance ``P``. Source: the
textbook EKF localisation of Thrun, Burgard & Fox, *Probabilistic Robotics*, 2005,
ch. 7.4 (odometry motion model, range-bearing landmarks), written here with landmark
measurements as Cartesian points in ``base`` (what the cone detector reports).
"""

from __future__ import annotations

import math

import numpy as np

from conesim.msgs import wrap_angle


class PoseEkf:
    """EKF over a planar pose.

    Args:
        pos_std_per_sqrt_m: odometry position noise per square-root metre driven.
        yaw_std_per_sqrt_m: odometry heading noise per square-root metre driven.
    """

    def __init__(self, pos_std_per_sqrt_m: float, yaw_std_per_sqrt_m: float) -> None:
        self.x = np.zeros(3)
        self.P = np.zeros((3, 3))
        self._q = np.array([pos_std_per_sqrt_m**2, pos_std_per_sqrt_m**2, yaw_std_per_sqrt_m**2])

    def predict(self, dx_base_m: float, dy_base_m: float, dyaw_rad: float) -> None:
        """Applies a motion increment given in ``base`` at the start of the step."""
        c, s = math.cos(self.x[2]), math.sin(self.x[2])
        F = np.array(
            [[1.0, 0.0, -s * dx_base_m - c * dy_base_m], [0.0, 1.0, c * dx_base_m - s * dy_base_m],
             [0.0, 0.0, 1.0]]
        )  # fmt: skip
        self.x = self.x + np.array([c * dx_base_m - s * dy_base_m, s * dx_base_m + c * dy_base_m,
                                    dyaw_rad])  # fmt: skip
        self.x[2] = float(wrap_angle(self.x[2]))
        dist = math.hypot(dx_base_m, dy_base_m)
        self.P = F @ self.P @ F.T + np.diag(self._q * dist)

    def _update(self, innovation: np.ndarray, H: np.ndarray, R: np.ndarray) -> None:
        S = H @ self.P @ H.T + R
        K = self.P @ H.T @ np.linalg.inv(S)
        self.x = self.x + K @ innovation
        self.x[2] = float(wrap_angle(self.x[2]))
        I_KH = np.eye(3) - K @ H
        self.P = I_KH @ self.P @ I_KH.T + K @ R @ K.T  # Joseph form: stays symmetric PSD

    def update_position(self, xy_map_m: np.ndarray, std_m: float) -> None:
        """Fuses an absolute position fix in ``map``."""
        H = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
        self._update(np.asarray(xy_map_m, dtype=np.float64) - self.x[:2], H, np.eye(2) * std_m**2)

    def expected_in_base(self, xy_map_m: np.ndarray) -> np.ndarray:
        """(2,) where a landmark at ``xy_map_m`` should appear in ``base``."""
        c, s = math.cos(self.x[2]), math.sin(self.x[2])
        dx, dy = xy_map_m[0] - self.x[0], xy_map_m[1] - self.x[1]
        return np.array([c * dx + s * dy, -s * dx + c * dy])

    def update_landmark(self, z_base_m: np.ndarray, xy_map_m: np.ndarray, std_m: float) -> None:
        """Fuses the observation ``z_base_m`` (in ``base``) of a known landmark in ``map``.

        ``h = R(yaw)^T (m - p)``; ``dh/d(x, y) = -R(yaw)^T``; ``dh/dyaw = (h_y, -h_x)``.
        """
        h = self.expected_in_base(np.asarray(xy_map_m, dtype=np.float64))
        c, s = math.cos(self.x[2]), math.sin(self.x[2])
        H = np.array([[-c, -s, h[1]], [s, -c, -h[0]]])
        self._update(np.asarray(z_base_m, dtype=np.float64) - h, H, np.eye(2) * std_m**2)
