"""Pure pursuit path tracking on the rear-axle reference point.

Source: R. C. Coulter, "Implementation of the Pure Pursuit Path Tracking Algorithm",
Carnegie Mellon University, CMU-RI-TR-92-01, 1992. The goal point is where the path
leaves the circle of radius ``Ld`` (the lookahead) around the rear-axle centre, searched
forward from the last goal; the arc through the goal point has curvature
``2 sin(alpha) / Ld`` and the kinematic bicycle steers ``atan(L * curvature)``. Near the
path's end, where the whole rest of the path is inside the circle, the goal is on the
path's straight extension beyond its end, still ``Ld`` away, so the car stops straight.

Speed (an addition to Coulter, as in Autoware's pure pursuit): the target speed is capped
so that the lateral acceleration on the path curvature ahead stays below
``max_lateral_accel_mps2`` (reachable by braking at ``max_decel_mps2``), and ramps to
zero so the car stops ``stop_distance_m`` before the path end. A path that carries a
speed profile (``Path2D.speed_mps``, a planner's) caps the speed further: the profile's
lowest value between the car and ``profile_preview_s`` of driving ahead.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from conesim.msgs import Path2D, Pose2D, VehicleCommand
from conesim.stack.control.path_cursor import cross_track_error_m, heading_error_rad
from conesim.stack.vehicle_model import VehicleModel

#: segments per step of the forward goal search (a slalom path has ~4 points per metre)
_SEARCH_WINDOW_SEGMENTS = 64


class PurePursuitConfig(BaseModel):
    """Configuration of the pure pursuit controller.

    Attributes:
        lookahead_gain_s: speed gain (s) of the lookahead, ``Ld = gain * v + min``.
        lookahead_min_m: smallest lookahead (m).
        lookahead_max_m: largest lookahead (m).
        max_steer_rad: steering angle limit (rad), both sides.
        max_lateral_accel_mps2: lateral acceleration (m/s^2) allowed on the path ahead.
        max_decel_mps2: braking deceleration (m/s^2) used for the curvature preview and
            the stop ramp.
        stop_distance_m: the car is brought to a stop this far (m) before the path end.
        curvature_stencil_m: half-width (m) of the three-point curvature stencil; wider
            than the point spacing so that single-point kinks do not read as sharp turns.
        profile_preview_s: how far ahead (s at the current speed) a path's speed profile
            is read.
    """

    model_config = ConfigDict(extra="forbid")

    lookahead_gain_s: float = Field(0.3, ge=0.0, le=5.0)
    lookahead_min_m: float = Field(2.5, gt=0.0, le=50.0)
    lookahead_max_m: float = Field(15.0, gt=0.0, le=100.0)
    max_steer_rad: float = Field(0.5, gt=0.0, le=1.5)
    max_lateral_accel_mps2: float = Field(3.0, gt=0.0, le=20.0)
    max_decel_mps2: float = Field(3.0, gt=0.0, le=20.0)
    stop_distance_m: float = Field(0.5, ge=0.0, le=50.0)
    curvature_stencil_m: float = Field(1.5, gt=0.0, le=20.0)
    profile_preview_s: float = Field(0.5, ge=0.0, le=5.0)


def pure_pursuit_steer(pose: Pose2D, target_xy_map_m: np.ndarray, wheelbase_m: float) -> float:
    """Steering angle that puts the rear axle on the arc through the target point.

    Args:
        pose: pose of ``base`` (rear-axle centre) in ``map``.
        target_xy_map_m: (2,) goal point in ``map`` (m).
        wheelbase_m: wheelbase (m).

    Returns:
        Bicycle steering angle (rad, + = left): ``atan(2 L sin(alpha) / Ld)``, ``alpha``
        the bearing of the target in ``base`` and ``Ld`` its distance; 0 at the target.
    """
    tx, ty = np.asarray(target_xy_map_m, dtype=np.float64).reshape(2).tolist()
    c, s = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
    dx, dy = tx - pose.x_m, ty - pose.y_m
    x_m, y_m = c * dx + s * dy, -s * dx + c * dy
    distance_m = math.hypot(x_m, y_m)
    if distance_m < 1e-9:
        return 0.0
    return math.atan(2.0 * wheelbase_m * math.sin(math.atan2(y_m, x_m)) / distance_m)


def find_lookahead_point(
    path_xy: np.ndarray, pose: Pose2D, lookahead_m: float, start_index: int
) -> tuple[np.ndarray, int]:
    """Finds the goal point where the path leaves the lookahead circle.

    The search runs forward from ``start_index`` (never backwards): the goal lies on the
    first segment ``[i, i + 1]``, ``i >= start_index``, that crosses the circle of
    radius ``lookahead_m`` around the pose from inside to outside, interpolated on it.

    Args:
        path_xy: (N, 2) path points in ``map`` (m).
        pose: pose of ``base`` in ``map``.
        lookahead_m: lookahead distance ``Ld`` (m).
        start_index: first path index to consider.

    Returns:
        ``(xy, index)``: the (2,) goal point and the index of the segment start it lies
        on. If the rest of the path is inside the circle (the car is within ``Ld`` of
        the path's end), the goal is where the path's extension beyond its last point,
        along its end tangent, leaves the circle, with index N - 1: the goal stays
        ``Ld`` away, so the steering stays bounded and moves on smoothly as the goal
        passes the end (aiming at the end itself, ever nearer, would swing it to the
        lock). If the rest is all outside (the car is far off the path), the nearest
        remaining point.
    """
    path = np.asarray(path_xy, dtype=np.float64).reshape(-1, 2)
    start = min(max(int(start_index), 0), len(path) - 1)
    center = np.array([pose.x_m, pose.y_m])
    # The first exit crossing, searched in windows of segments forward from ``start``
    # (the goal is usually within a few metres; the whole rest of the path is the
    # fallback, so the result is the same as one search over all of it).
    lo = start
    while lo < len(path) - 1:
        hi = min(lo + _SEARCH_WINDOW_SEGMENTS, len(path) - 1)
        p0 = path[lo:hi]
        d = path[lo + 1 : hi + 1] - p0
        f = p0 - center
        a = np.einsum("ij,ij->i", d, d)
        b = 2.0 * np.einsum("ij,ij->i", f, d)
        c = np.einsum("ij,ij->i", f, f) - lookahead_m**2
        disc = b * b - 4.0 * a * c
        with np.errstate(invalid="ignore", divide="ignore"):
            t_exit = (-b + np.sqrt(np.maximum(disc, 0.0))) / (2.0 * a)
        crossing = (disc >= 0.0) & (a > 0.0) & (t_exit >= 0.0) & (t_exit <= 1.0)
        j = int(np.argmax(crossing))
        if crossing[j]:
            return p0[j] + t_exit[j] * d[j], lo + j
        lo = hi
    rest = path[start:]
    dist = np.hypot(rest[:, 0] - center[0], rest[:, 1] - center[1])
    if np.all(dist <= lookahead_m):
        return _extension_point(path, center, lookahead_m), len(path) - 1
    j = int(np.argmin(dist))
    return rest[j].copy(), start + j


def _extension_point(path_xy: np.ndarray, center_xy: np.ndarray, radius_m: float) -> np.ndarray:
    """Where the ray from the path's last point along its end tangent leaves the circle
    of ``radius_m`` around ``center_xy`` (the last point inside the circle).

    The tangent is the direction from the last point that differs from the end to the
    end. With ``e`` the end, ``u`` the unit tangent and ``f = e - center``, the ray
    ``e + k u`` leaves the circle at ``k = -f.u + sqrt((f.u)^2 - |f|^2 + r^2)``, >= 0 as
    ``|f| <= r``. A path whose points all coincide has no tangent: its last point.
    """
    end = path_xy[-1]
    for before in path_xy[-2::-1]:
        step = end - before
        length_m = math.hypot(float(step[0]), float(step[1]))
        if length_m > 1e-9:
            break
    else:
        return end.copy()
    tangent = step / length_m
    f = end - center_xy
    fu = float(f @ tangent)
    k = -fu + math.sqrt(max(fu * fu - float(f @ f) + radius_m**2, 0.0))
    return end + k * tangent


def _segment_feet(path_xy: np.ndarray, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per segment of a polyline, the nearest point to ``xy``: (t in [0, 1], distance),
    each segment's from its own two points only."""
    p0 = path_xy[:-1]
    d = path_xy[1:] - p0
    length2 = np.maximum(np.einsum("ij,ij->i", d, d), 1e-18)
    t = np.clip(np.einsum("ij,ij->i", xy - p0, d) / length2, 0.0, 1.0)
    foot = p0 + t[:, None] * d
    return t, np.hypot(foot[:, 0] - xy[0], foot[:, 1] - xy[1])


def _nearest_on_segments(path_xy: np.ndarray, xy: np.ndarray) -> tuple[int, float, float]:
    """Nearest point of a polyline to ``xy``: (segment index, t in [0, 1], distance)."""
    t, dist = _segment_feet(path_xy, xy)
    j = int(np.argmin(dist))
    return j, float(t[j]), float(dist[j])


def _nearest_reusing(
    path_xy: np.ndarray, lo: int, hi: int, xy: np.ndarray, feet: tuple | None
) -> tuple[int, float]:
    """:func:`_nearest_on_segments` of ``path_xy[lo:hi]`` (segment index from ``lo``, t),
    with the feet of segments ``c_lo..c_hi - 2`` from ``feet = (c_lo, c_hi, t, dist)``
    (the same ``xy``) taken instead of computed again where ``c_lo <= lo < c_hi - 1``
    and ``c_hi <= hi``: each segment's numbers are its own, so the same answer."""
    if feet is not None:
        c_lo, c_hi, t_c, d_c = feet
        if c_lo <= lo < c_hi - 1 and c_hi <= hi:
            t, dist = t_c[lo - c_lo :], d_c[lo - c_lo :]
            if hi > c_hi:  # the segments from c_hi - 1 on
                t_x, d_x = _segment_feet(path_xy[c_hi - 1 : hi], xy)
                t, dist = np.concatenate([t, t_x]), np.concatenate([dist, d_x])
            j = int(np.argmin(dist))
            return j, float(t[j])
    j, t_j, _ = _nearest_on_segments(path_xy[lo:hi], xy)
    return j, t_j


def path_curvature_1pm(path_xy: np.ndarray, stencil_points: int) -> np.ndarray:
    """Unsigned curvature (1/m) at each path point from a three-point (Menger) stencil.

    Args:
        path_xy: (N, 2) path points (m).
        stencil_points: k, the stencil uses points ``i - k, i, i + k`` (clipped at ends).

    Returns:
        (N,) curvature ``4 * area / (a * b * c)`` of the triangle, 0 where degenerate.
    """
    n = len(path_xy)
    i = np.arange(n)
    a = path_xy[np.clip(i - stencil_points, 0, n - 1)]
    c = path_xy[np.clip(i + stencil_points, 0, n - 1)]
    b = path_xy
    cross = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    lab = np.hypot(*(b - a).T)
    lbc = np.hypot(*(c - b).T)
    lac = np.hypot(*(c - a).T)
    denom = lab * lbc * lac
    return np.where(denom > 1e-12, 2.0 * np.abs(cross) / np.maximum(denom, 1e-12), 0.0)


class PurePursuitController:
    """Pure pursuit with a forward-only path index and a curvature / stop speed limit.

    Args:
        config: controller configuration.
        vehicle: the stack's vehicle model (its wheelbase sets the steering law).
    """

    def __init__(
        self, config: PurePursuitConfig | None = None, vehicle: VehicleModel | None = None
    ) -> None:
        self.config = config if config is not None else PurePursuitConfig()
        self.vehicle = vehicle if vehicle is not None else VehicleModel()
        self._path: Path2D | None = None
        self._index = 0
        #: (pose, path, feet) of the last :meth:`_advance_index`, for the speed limit
        self._feet: tuple | None = None
        self._curvature_1pm = np.zeros(0)
        self._s_m = np.zeros(0)
        self.last_target_xy_map_m = np.zeros(2)
        self.last_lookahead_m = 0.0

    @property
    def path(self) -> Path2D | None:
        """The path being tracked (the last one given to :meth:`step`)."""
        return self._path

    @property
    def path_index(self) -> int:
        """Index of the path segment nearest the car (only moves forward on a path)."""
        return self._index

    def _set_path(self, path: Path2D, pose: Pose2D) -> None:
        self._feet = None
        xy = path.xy_map_m
        s_old_m = self._s_m_old_car(pose)
        self._path = path
        self._s_m = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
        spacing_m = self._s_m[-1] / max(len(xy) - 1, 1)
        k = max(1, int(round(self.config.curvature_stencil_m / max(spacing_m, 1e-9))))
        self._curvature_1pm = path_curvature_1pm(xy, k)
        car = np.array([pose.x_m, pose.y_m])
        self._index = _nearest_on_segments(xy, car)[0]
        if s_old_m is not None:
            # A re-planned global path shares the old one's beginning: look for the car
            # near its old arc length, so that on a closed course, where the path's end
            # comes back past its start, the car does not jump back to the start.
            lo = int(self._s_m.searchsorted(s_old_m - 2.0 * self.config.lookahead_max_m))
            hi = min(
                int(self._s_m.searchsorted(s_old_m + 2.0 * self.config.lookahead_max_m)) + 2,
                len(xy),
            )
            lo = min(max(lo - 1, 0), len(xy) - 2)
            if hi - lo >= 2:
                j, _, dist_m = _nearest_on_segments(xy[lo:hi], car)
                if dist_m < self.config.lookahead_max_m:
                    self._index = lo + j

    def _s_m_old_car(self, pose: Pose2D) -> float | None:
        """The arc length (m) of the path index on the path being replaced, or None."""
        if self._path is None or len(self._s_m) == 0:
            return None
        return float(self._s_m[min(self._index, len(self._s_m) - 1)])

    def _window_end(self) -> int:
        """One past the last path point of the search window ahead of the index."""
        s_window_m = self._s_m[self._index] + 2.0 * self.config.lookahead_max_m
        return min(int(self._s_m.searchsorted(s_window_m)) + 2, len(self._s_m))

    def _advance_index(self, pose: Pose2D) -> None:
        """Moves the nearest-segment index forward within a window of the path (and keeps
        the window's feet for :meth:`_speed_limit_mps` at the same pose)."""
        lo, hi = self._index, self._window_end()
        window = self._path.xy_map_m[lo:hi]
        if len(window) >= 2:
            t, dist = _segment_feet(window, np.array([pose.x_m, pose.y_m]))
            self._index += int(np.argmin(dist))
            self._feet = (pose, self._path, (lo, hi, t, dist))

    def _speed_limit_mps(self, speed_mps: float, pose: Pose2D, lookahead_m: float) -> float:
        cfg = self.config
        xy = self._path.xy_map_m
        # The car's arc length: its nearest point in the window ahead of the index (not
        # the whole rest of the path, which on a closed track passes the car again).
        lo, hi = self._index, self._window_end()
        if hi - lo >= 2:
            f = self._feet
            same = f is not None and f[0] is pose and f[1] is self._path
            feet = f[2] if same else None
            j, t = _nearest_reusing(xy, lo, hi, np.array([pose.x_m, pose.y_m]), feet)
        else:
            j, t = 0, 0.0
        self._feet = None
        i = self._index + j
        s_car_m = self._s_m[i] + t * (self._s_m[min(i + 1, len(xy) - 1)] - self._s_m[i])
        s_remaining_m = self._s_m[-1] - s_car_m
        v_stop = math.sqrt(2.0 * cfg.max_decel_mps2 * max(s_remaining_m - cfg.stop_distance_m, 0.0))
        preview_m = lookahead_m + speed_mps**2 / (2.0 * cfg.max_decel_mps2)
        # Path points with s_car <= s <= s_car + preview (s is sorted).
        lo = int(self._s_m.searchsorted(s_car_m, side="left"))
        hi = int(self._s_m.searchsorted(s_car_m + preview_m, side="right"))
        v_stop = min(v_stop, self._profile_mps(s_car_m, speed_mps))
        kappa = self._curvature_1pm[lo:hi]
        if len(kappa) == 0:
            return float(v_stop)
        v_curve2 = cfg.max_lateral_accel_mps2 / np.maximum(kappa, 1e-9)
        ds_m = self._s_m[lo:hi] - s_car_m
        v_now = np.sqrt(v_curve2 + 2.0 * cfg.max_decel_mps2 * ds_m)
        return float(min(v_stop, float(v_now.min())))

    def _profile_mps(self, s_car_m: float, speed_mps: float) -> float:
        """The path's speed profile's lowest value from the car to the preview ahead
        (inf without a profile)."""
        profile = self._path.speed_mps
        if len(profile) != len(self._s_m) or len(profile) == 0:
            return math.inf
        s_end_m = s_car_m + self.config.profile_preview_s * abs(speed_mps)
        lo = max(int(self._s_m.searchsorted(s_car_m, side="right")) - 1, 0)
        hi = int(self._s_m.searchsorted(s_end_m, side="right")) + 1
        return float(profile[lo:hi].min())

    def step(
        self, pose: Pose2D, speed_mps: float, path: Path2D, target_speed_mps: float, t_s: float
    ) -> VehicleCommand:
        """Computes the command that tracks ``path``.

        Args:
            pose: pose of ``base`` (rear-axle centre) in ``map``.
            speed_mps: current speed (m/s), sets the lookahead.
            path: path in ``map``; a new object resets the index to the nearest point.
            target_speed_mps: wanted speed (m/s) before the curvature and stop limits.
            t_s: time stamp for the command (s).

        Returns:
            The steering angle (rad, clipped to ``max_steer_rad``) and speed (m/s).
        """
        cfg = self.config
        if len(path.xy_map_m) < 2:
            return VehicleCommand(steer_rad=0.0, speed_mps=0.0, t_s=t_s)
        if path is not self._path:
            self._set_path(path, pose)
        else:
            self._advance_index(pose)
        lookahead_m = min(
            max(cfg.lookahead_gain_s * abs(speed_mps) + cfg.lookahead_min_m, cfg.lookahead_min_m),
            cfg.lookahead_max_m,
        )
        target, _ = find_lookahead_point(path.xy_map_m, pose, lookahead_m, self._index)
        self.last_target_xy_map_m = target
        self.last_lookahead_m = lookahead_m
        steer = pure_pursuit_steer(pose, target, self.vehicle.wheelbase_m)
        steer_rad = min(max(steer, -cfg.max_steer_rad), cfg.max_steer_rad)
        speed = min(max(target_speed_mps, 0.0), self._speed_limit_mps(speed_mps, pose, lookahead_m))
        return VehicleCommand(steer_rad=steer_rad, speed_mps=float(speed), t_s=t_s)

    def cross_track_error_m(self, pose: Pose2D, path: Path2D) -> float:
        """Signed distance (m) from the rear axle to ``path``: + when the path lies left
        of the car (:func:`~conesim.stack.control.path_cursor.cross_track_error_m`)."""
        return cross_track_error_m(np.array([pose.x_m, pose.y_m]), path)

    def heading_error_rad(self, pose: Pose2D, path: Path2D) -> float:
        """Path tangent yaw at the nearest segment minus the car's yaw (rad, wrapped)."""
        return heading_error_rad(np.array([pose.x_m, pose.y_m]), pose.yaw_rad, path)
