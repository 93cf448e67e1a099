"""Tests of the pure pursuit controller."""

from __future__ import annotations

import numpy as np
import pytest

from conesim.msgs import Path2D, Pose2D
from conesim.stack.control.pure_pursuit import (
    PurePursuitConfig,
    PurePursuitController,
    find_lookahead_point,
    pure_pursuit_steer,
)
from conesim.stack.planning.cosine_slalom import CosineSlalomConfig, plan_cosine_slalom


def _circle_path(radius_m: float, n: int = 20000) -> np.ndarray:
    # A left-turning circle through the origin, tangent to +x there: centre (0, R).
    theta = np.linspace(0.0, 2.0 * np.pi, n)
    return np.column_stack([radius_m * np.sin(theta), radius_m * (1.0 - np.cos(theta))])


def _straight_path(length_m: float = 50.0, spacing_m: float = 0.25) -> np.ndarray:
    x = np.arange(0.0, length_m + 1e-9, spacing_m)
    return np.column_stack([x, np.zeros_like(x)])


def test_steer_straight_ahead_is_zero() -> None:
    assert pure_pursuit_steer(Pose2D(0.0, 0.0, 0.0), np.array([5.0, 0.0]), 2.1) == 0.0


def test_steer_hand_computed() -> None:
    # Target at (4, 3) in base: Ld = 5, sin(alpha) = 3/5,
    # delta = atan(2 * 2.1 * 0.6 / 5) = atan(0.504) = 0.46677 rad.
    # Pose rotated by +90 deg at (1, 1): base (4, 3) -> map (1 - 3, 1 + 4) = (-2, 5).
    pose = Pose2D(1.0, 1.0, np.pi / 2)
    steer = pure_pursuit_steer(pose, np.array([-2.0, 5.0]), 2.1)
    assert steer == pytest.approx(np.arctan(0.504), abs=1e-12)


@pytest.mark.parametrize("radius_m", [8.0, 20.0, 50.0])
@pytest.mark.parametrize("lookahead_m", [2.5, 5.0])
def test_steer_on_circle_is_atan_l_over_r(radius_m: float, lookahead_m: float) -> None:
    # Pose on the circle and tangent to it; the goal on the circle at chord Ld has
    # sin(alpha) = Ld / (2R), so delta = atan(2 L (Ld / 2R) / Ld) = atan(L / R) exactly
    # (up to the polyline's chord error, tiny with 20000 points).
    wheelbase_m = 2.1
    path = _circle_path(radius_m)
    pose = Pose2D(0.0, 0.0, 0.0)
    target, index = find_lookahead_point(path, pose, lookahead_m, 0)
    assert np.hypot(*target) == pytest.approx(lookahead_m, abs=1e-9)
    assert index > 0
    steer = pure_pursuit_steer(pose, target, wheelbase_m)
    assert steer == pytest.approx(np.arctan(wheelbase_m / radius_m), rel=1e-4)


def test_lookahead_interpolates_on_segment() -> None:
    # Path along x with 1 m spacing, car at (0.3, 0): circle of radius 2 leaves the
    # path at x = 2.3, on segment [2, 3] (index 2).
    path = np.column_stack([np.arange(6.0), np.zeros(6)])
    target, index = find_lookahead_point(path, Pose2D(0.3, 0.0, 0.0), 2.0, 0)
    np.testing.assert_allclose(target, [2.3, 0.0], atol=1e-12)
    assert index == 2


def test_lookahead_never_goes_backwards() -> None:
    # A path that comes back past the car: with start_index past the first crossing,
    # the goal must come from the later part of the path.
    path = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 1.0], [0.0, 1.0]])
    pose = Pose2D(5.0, 0.5, np.pi)
    _, index_from_start = find_lookahead_point(path, pose, 2.0, 0)
    target, index = find_lookahead_point(path, pose, 2.0, 2)
    assert index_from_start == 0
    assert index >= 2
    assert target[1] == pytest.approx(1.0)
    assert target[0] < 5.0


def test_lookahead_past_path_end_is_on_its_extension() -> None:
    # Path x = 0..3 on y = 0, car at (2, 0), Ld = 5: the whole path is inside the circle,
    # so the goal is on the extension y = 0 beyond x = 3, 5 m from the car: (7, 0).
    path = _straight_path(3.0)
    target, index = find_lookahead_point(path, Pose2D(2.0, 0.0, 0.0), 5.0, 0)
    np.testing.assert_allclose(target, [7.0, 0.0], atol=1e-12)
    assert index == len(path) - 1
    # A repeated last point does not change the end tangent; a car 3 m left of the end:
    # (x - 3)^2 + 3^2 = 5^2 -> x = 3 + 4 = 7.
    doubled = np.vstack([path, path[-1:]])
    target, _ = find_lookahead_point(doubled, Pose2D(3.0, 3.0, 0.0), 5.0, 0)
    np.testing.assert_allclose(target, [7.0, 0.0], atol=1e-12)


def _steering_along(path: Path2D, poses: list[Pose2D]) -> np.ndarray:
    """Steering (rad) at standstill (Ld = lookahead_min_m = 2.5 m) at each pose, in order."""
    controller = PurePursuitController()
    return np.array([controller.step(p, 0.0, path, 0.0, 0.0).steer_rad for p in poses])


def test_steering_stays_smooth_near_straight_path_end() -> None:
    # Path y = 0, x = 0..10; the car 0.2 m right of it (y = -0.2), yaw 0, moved from
    # x = 7 to 11 (1 m past the end) in 1 cm steps; L = 2.1 m, Ld = 2.5 m.
    # The goal is on the line y = 0, on the path or its extension, Ld away:
    # dx = sqrt(2.5^2 - 0.2^2) = 2.49199, sin(alpha) = 0.2 / 2.5 = 0.08,
    # delta = atan(2 * 2.1 * 0.08 / 2.5) = atan(0.1344) = 0.13360 rad everywhere.
    # (Aiming at the end itself gave at x = 9.9: d = hypot(0.1, 0.2) = 0.2236,
    # sin(alpha) = 0.894, atan(2 * 2.1 * 0.894 / 0.2236) = 1.51 rad, the 0.5 rad lock.)
    path = Path2D(xy_map_m=_straight_path(10.0))
    poses = [Pose2D(x_m, -0.2, 0.0) for x_m in np.arange(7.0, 11.0 + 1e-9, 0.01)]
    steer = _steering_along(path, poses)
    np.testing.assert_allclose(steer, np.arctan(0.1344), atol=1e-9)


def test_steering_stays_smooth_near_curved_path_end() -> None:
    # A left arc of R = 10 m about (0, 10), theta = 0..pi/2, ending at (10, 10) heading +y;
    # the car on the arc, tangent to it, then on the end's tangent x = 10 (1 m past).
    # On the arc with the goal on the arc: sin(alpha) = Ld / 2R, delta = atan(L / R)
    # = atan(0.21) = 0.20697 rad. Within Ld of the end (remaining angle D <
    # 2 asin(Ld / 2R) = 0.25066 rad) the goal is on x = 10, y > 10. At D = 0.125:
    # car (10 cos D, 10 - 10 sin D) = (9.92198, 8.75325), yaw pi/2 - D; f = end - car
    # = (0.07802, 1.24675), k = -1.24675 + sqrt(1.24675^2 - |f|^2 + 2.5^2) = 1.25204,
    # goal (10, 11.25204); its bearing from the car pi/2 - atan2(0.07802, 2.49878)
    # = pi/2 - 0.03121, alpha = 0.125 - 0.03121 = 0.09379, sin(alpha) = 0.09365,
    # delta = atan(2 * 2.1 * 0.09365 / 2.5) = atan(0.15733) = 0.15605 rad. At and past
    # the end the goal is straight ahead: delta = 0. In between it falls monotonically.
    radius_m = 10.0
    # 1 mm spacing: the end tangent, from the last chord, is then 0.05 mrad off +y
    theta = np.linspace(0.0, np.pi / 2, 15709)
    path = Path2D(
        xy_map_m=np.column_stack([radius_m * np.sin(theta), radius_m * (1 - np.cos(theta))])
    )
    remaining = np.concatenate([np.arange(0.6, 0.0, -0.001), [0.125, 0.0]])
    remaining = np.sort(np.unique(np.round(remaining, 6)))[::-1]  # 6 m of arc to the end
    poses = [
        Pose2D(radius_m * np.cos(d), radius_m * (1 - np.sin(d)), np.pi / 2 - d) for d in remaining
    ]
    poses += [Pose2D(radius_m, radius_m + y_m, np.pi / 2) for y_m in np.arange(0.01, 1.0, 0.01)]
    steer = _steering_along(path, poses)
    on_arc = steer[: len(remaining)]
    # far from the end (the polyline's chords make it atan(L/R) to ~1e-5)
    np.testing.assert_allclose(on_arc[remaining > 0.26], np.arctan(0.21), atol=2e-4)
    assert on_arc[np.flatnonzero(remaining == 0.125)[0]] == pytest.approx(0.15605, abs=2e-4)
    np.testing.assert_allclose(steer[len(remaining) - 1 :], 0.0, atol=2e-4)
    # bounded, monotone and continuous: at most 0.002 rad per 1 cm of travel
    assert np.all((steer >= -2e-4) & (steer <= np.arctan(0.21) + 2e-4))
    assert np.all(np.diff(steer) <= 2e-4)
    assert np.max(np.abs(np.diff(steer))) < 2e-3


def test_cross_track_and_heading_error_signs() -> None:
    controller = PurePursuitController()
    path = Path2D(xy_map_m=_straight_path())
    # Car 0.4 m right of the path (y = -0.4): the path lies on its left -> +0.4.
    assert controller.cross_track_error_m(Pose2D(10.0, -0.4, 0.0), path) == pytest.approx(0.4)
    assert controller.cross_track_error_m(Pose2D(10.0, 0.7, 0.0), path) == pytest.approx(-0.7)
    # Car yawed +0.2 rad: the path heads 0.2 rad clockwise of it -> -0.2.
    assert controller.heading_error_rad(Pose2D(10.0, 0.0, 0.2), path) == pytest.approx(-0.2)


def test_speed_ramps_to_zero_at_path_end() -> None:
    config = PurePursuitConfig(stop_distance_m=0.5, max_decel_mps2=3.0)
    controller = PurePursuitController(config)
    path = Path2D(xy_map_m=_straight_path(50.0))
    far = controller.step(Pose2D(0.0, 0.0, 0.0), 5.0, path, 5.0, 0.0)
    assert far.speed_mps == pytest.approx(5.0)
    # 10.5 m left: v = sqrt(2 * 3 * (10.5 - 0.5)) = sqrt(60) = 7.746 > 5 -> still 5.
    # 2.5 m left: v = sqrt(2 * 3 * 2.0) = sqrt(12) = 3.464.
    near = controller.step(Pose2D(47.5, 0.0, 0.0), 5.0, path, 5.0, 1.0)
    assert near.speed_mps == pytest.approx(np.sqrt(12.0), rel=1e-6)
    at_end = controller.step(Pose2D(49.8, 0.0, 0.0), 1.0, path, 5.0, 2.0)
    assert at_end.speed_mps == 0.0


def test_speed_limited_by_curvature() -> None:
    # On a circle of R = 10 m: v = sqrt(a_lat * R) = sqrt(3 * 10) = 5.477 m/s.
    controller = PurePursuitController()
    path = Path2D(xy_map_m=_circle_path(10.0))
    command = controller.step(Pose2D(0.0, 0.0, 0.0), 5.0, path, 20.0, 0.0)
    assert command.speed_mps == pytest.approx(np.sqrt(30.0), rel=0.01)


def test_steering_is_clipped() -> None:
    controller = PurePursuitController(PurePursuitConfig(max_steer_rad=0.3))
    path = Path2D(xy_map_m=np.column_stack([np.zeros(41), np.linspace(0.0, 10.0, 41)]))
    command = controller.step(Pose2D(0.0, 0.0, 0.0), 1.0, path, 1.0, 0.0)
    assert command.steer_rad == pytest.approx(0.3)


def test_new_path_resets_index_to_nearest_point() -> None:
    controller = PurePursuitController()
    path = Path2D(xy_map_m=_straight_path())
    for x_m in (0.1, 10.1, 20.1):
        controller.step(Pose2D(x_m, 0.0, 0.0), 5.0, path, 5.0, 0.0)
    assert controller.path_index == 80  # segment [80, 81] holds x = 20.1 m (0.25 m spacing)
    # The same points in a new object, car back at x = 5.1 m: segment 20.
    controller.step(Pose2D(5.1, 0.0, 0.0), 5.0, Path2D(xy_map_m=path.xy_map_m.copy()), 5.0, 0.0)
    assert controller.path_index == 20
    # On the old object the index would never move backwards.
    controller.step(Pose2D(1.1, 0.0, 0.0), 5.0, controller.path, 5.0, 0.0)
    assert controller.path_index == 20


def _simulate(path: Path2D, speed_mps: float, dt_s: float = 0.02, t_end_s: float = 60.0):
    """Kinematic bicycle on the rear axle, closed loop with the controller at 1/dt Hz."""
    config = PurePursuitConfig(lookahead_gain_s=0.5)
    controller = PurePursuitController(config)
    x_m, y_m, yaw_rad, v_mps = 0.0, 0.0, 0.0, speed_mps
    errors_m, speeds_mps = [], []
    for k in range(int(t_end_s / dt_s)):
        pose = Pose2D(x_m, y_m, yaw_rad, t_s=k * dt_s)
        command = controller.step(pose, v_mps, path, speed_mps, k * dt_s)
        errors_m.append(controller.cross_track_error_m(pose, path))
        speeds_mps.append(v_mps)
        # Speed follows the command within the braking limit; explicit Euler step.
        dv = np.clip(command.speed_mps - v_mps, -3.0 * dt_s, 3.0 * dt_s)
        v_mps += dv
        x_m += v_mps * np.cos(yaw_rad) * dt_s
        y_m += v_mps * np.sin(yaw_rad) * dt_s
        yaw_rad += v_mps * np.tan(command.steer_rad) / controller.vehicle.wheelbase_m * dt_s
        if v_mps <= 0.0 and command.speed_mps == 0.0:
            break
    return np.asarray(errors_m), np.asarray(speeds_mps), np.array([x_m, y_m])


def test_closed_loop_tracks_cosine_slalom() -> None:
    # Five cones 18 m apart with some lateral jitter, default planner (offset 1.5 m).
    # Linearised pure pursuit on y = A cos(k x) lags with gain |H - 1| ~ 0.05..0.15 for
    # wavelength 36 m and Ld = 0.5 * 5 + 2.5 = 5 m, i.e. a few centimetres to ~0.2 m.
    cones = np.array([[18.0, 0.0], [36.0, 0.4], [54.0, -0.3], [72.0, 0.2], [90.0, 0.0]])
    path = plan_cosine_slalom(Pose2D(0.0, 0.0, 0.0), cones, CosineSlalomConfig(offset_m=1.5))
    errors_m, speeds_mps, end_xy = _simulate(path, 5.0)
    assert np.max(np.abs(errors_m)) < 0.3
    assert np.median(speeds_mps) == pytest.approx(5.0, abs=0.1)
    # Stopped near the end of the path (stop_distance_m = 0.5 before it).
    assert np.hypot(*(end_xy - path.xy_map_m[-1])) < 2.0


def test_nearest_reusing_a_window_is_the_nearest_computed_again():
    # The speed limit's nearest segment, from the window the index advance computed
    # (its segments' feet kept) plus the segments past it, must be exactly what a fresh
    # search of its own window gives: random wavy paths, windows and points.
    from conesim.stack.control.pure_pursuit import (
        _nearest_on_segments,
        _nearest_reusing,
        _segment_feet,
    )

    rng = np.random.default_rng(11)
    for _ in range(300):
        n = int(rng.integers(5, 400))
        s = np.cumsum(rng.uniform(0.02, 0.3, n))
        path = np.stack([s, np.sin(s * rng.uniform(0.1, 2.0)) * rng.uniform(0, 5)], axis=1)
        xy = path[rng.integers(0, n)] + rng.normal(0, 1.0, 2)
        c_lo = int(rng.integers(0, n - 2))
        c_hi = int(rng.integers(c_lo + 2, n + 1))
        t, dist = _segment_feet(path[c_lo:c_hi], xy)
        lo = c_lo + int(np.argmin(dist))
        hi = int(rng.integers(max(c_hi, lo + 2), n + 1)) if max(c_hi, lo + 2) <= n else n
        if hi - lo < 2:
            continue
        want_j, want_t, _ = _nearest_on_segments(path[lo:hi], xy)
        assert _nearest_reusing(path, lo, hi, xy, (c_lo, c_hi, t, dist)) == (want_j, want_t)
        assert _nearest_reusing(path, lo, hi, xy, None) == (want_j, want_t)
