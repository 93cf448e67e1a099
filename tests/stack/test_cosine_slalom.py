"""Tests of the cosine slalom planner."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

from conesim.msgs import Pose2D
from conesim.stack.planning.cosine_slalom import (
    CosineSlalomConfig,
    CosineSlalomPlanner,
    order_cones_along_course,
    plan_cosine_slalom,
)

START = Pose2D(0.0, 0.0, 0.0)
LINE = np.array([[10.0 * (i + 1), 0.0] for i in range(5)])


def _distances(xy: np.ndarray, cones: np.ndarray) -> np.ndarray:
    """(N, M) distances from path points to cones."""
    return np.hypot(xy[:, None, 0] - cones[None, :, 0], xy[:, None, 1] - cones[None, :, 1])


def _geometric_sides(xy: np.ndarray, cones: np.ndarray) -> np.ndarray:
    """+1 where a cone lies left of the path (cross product at the nearest point)."""
    sides = []
    for cone in cones:
        i = int(np.argmin(np.hypot(*(xy - cone).T)))
        i = min(i, len(xy) - 2)
        tangent = xy[i + 1] - xy[i]
        rel = cone - xy[i]
        sides.append(int(np.sign(tangent[0] * rel[1] - tangent[1] * rel[0])))
    return np.array(sides)


def _segments_intersect(xy: np.ndarray) -> bool:
    """True if two non-adjacent segments of the polyline cross."""
    p, q = xy[:-1], xy[1:]
    n = len(p)
    for i in range(n - 2):
        a, b = p[i], q[i]
        c, d = p[i + 2 :], q[i + 2 :]

        def orient(u, v, w):
            return (v[..., 0] - u[..., 0]) * (w[..., 1] - u[..., 1]) - (v[..., 1] - u[..., 1]) * (
                w[..., 0] - u[..., 0]
            )

        o1, o2 = orient(a, b, c), orient(a, b, d)
        o3, o4 = orient(c, d, a), orient(c, d, b)
        if np.any((o1 * o2 < 0) & (o3 * o4 < 0)):
            return True
    return False


def test_straight_path_without_cones() -> None:
    config = CosineSlalomConfig(offset_m=1.5)
    # Start at (1, 2) facing +y: 40 m straight ahead ends at (1, 42), 161 points.
    path = plan_cosine_slalom(Pose2D(1.0, 2.0, np.pi / 2), np.zeros((0, 2)), config)
    assert path.xy_map_m.shape == (161, 2)
    np.testing.assert_allclose(path.xy_map_m[:, 0], 1.0, atol=1e-12)
    np.testing.assert_allclose(path.xy_map_m[[0, -1], 1], [2.0, 42.0], atol=1e-12)
    assert path.cone_sides.shape == (0,)


@pytest.mark.parametrize(("first", "expected"), [("right", -1), ("left", 1)])
def test_sides_alternate_from_configured_first(first: str, expected: int) -> None:
    config = CosineSlalomConfig(offset_m=1.5, first_cone_side=first)
    path = plan_cosine_slalom(START, LINE, config)
    np.testing.assert_array_equal(path.cone_sides, expected * np.array([1, -1, 1, -1, 1]))
    # The geometry agrees: "right" -> the first cone lies right of the path (-1).
    np.testing.assert_array_equal(_geometric_sides(path.xy_map_m, LINE), path.cone_sides)
    # Passed at offset_m: the nearest path point to each cone is 1.5 m away.
    np.testing.assert_allclose(_distances(path.xy_map_m, LINE).min(axis=0), 1.5, atol=0.01)


def test_sides_are_in_input_order() -> None:
    shuffled = LINE[[3, 0, 4, 1, 2]]
    path = plan_cosine_slalom(START, shuffled, CosineSlalomConfig(offset_m=1.5))
    # Course order is x order: cone x = 40 is 4th (-1), 10 1st (-1), 50 5th (-1), 20 2nd (+1).
    np.testing.assert_array_equal(path.cone_sides, [1, -1, -1, 1, -1])
    np.testing.assert_array_equal(order_cones_along_course(START, shuffled), [1, 3, 4, 0, 2])


def test_runout_returns_to_axis_and_point_spacing() -> None:
    config = CosineSlalomConfig(offset_m=1.5)
    path = plan_cosine_slalom(START, LINE, config)
    xy = path.xy_map_m
    # Run-out of 15 m after the last cone at x = 50: ends on the cone line at (65, 0).
    np.testing.assert_allclose(xy[-1], [65.0, 0.0], atol=1e-9)
    steps = np.hypot(*np.diff(xy, axis=0).T)
    assert np.all(steps > 0.9 * config.point_spacing_m)
    assert np.all(steps < 1.1 * config.point_spacing_m)
    np.testing.assert_allclose(xy[0], [0.0, 0.0])


def test_start_cosine_leaves_along_start_heading() -> None:
    path = plan_cosine_slalom(START, LINE, CosineSlalomConfig(offset_m=1.5))
    first_step = path.xy_map_m[1] - path.xy_map_m[0]
    # Slope of y = Y (1 - cos(pi/4 u)) / (1 - cos(pi/4)) is 0 at u = 0.
    assert abs(np.arctan2(first_step[1], first_step[0])) < 0.01


def test_curved_course_is_followed_in_order() -> None:
    # Cones on a left-hand arc of radius 30 m: greedy chain keeps the arc order even
    # though projection on the start heading would not (the last cones are behind x).
    angles = np.deg2rad(np.arange(20.0, 200.0, 25.0))
    arc = np.column_stack([30.0 * np.sin(angles), 30.0 * (1.0 - np.cos(angles))])
    shuffled = arc[::-1]
    order = order_cones_along_course(START, shuffled)
    np.testing.assert_array_equal(order, np.arange(len(arc))[::-1])
    path = plan_cosine_slalom(START, shuffled, CosineSlalomConfig(offset_m=1.5))
    assert _distances(path.xy_map_m, arc).min() > 1.5 - 0.05
    assert not _segments_intersect(path.xy_map_m)


def test_gap_is_filled_on_arc_around_shared_cone() -> None:
    # Zig-zag: cone 2 at (20, -4) is passed on its right (side +1), the path turns left
    # there by 2 * atan(4 / 10) = 43.6 deg, so the two pass points are 43.6 deg apart on
    # the 1.5 m circle: a gap of chord 2 * 1.5 * sin(21.8 deg) = 1.11 m, arc 1.14 m.
    config = CosineSlalomConfig(offset_m=1.5)
    cones = np.array([[10.0, 0.0], [20.0, -4.0], [30.0, 0.0], [40.0, -4.0]])
    path = plan_cosine_slalom(START, cones, config)
    xy = path.xy_map_m
    np.testing.assert_array_equal(path.cone_sides, [-1, 1, -1, 1])
    cone = cones[1]
    rel = xy - cone
    dist = np.hypot(rel[:, 0], rel[:, 1])
    phi = np.arctan2(rel[:, 1], rel[:, 0])
    # Pass points: -n of the incoming (yaw -21.8 deg) and outgoing (+21.8 deg) segments,
    # at polar angles -111.8 and -68.2 deg around the cone.
    half_turn = np.arctan2(4.0, 10.0)
    on_arc = (
        (np.abs(dist - config.offset_m) < 0.01)
        & (phi > -np.pi / 2 - half_turn + 0.02)
        & (phi < -np.pi / 2 + half_turn - 0.02)
    )
    assert on_arc.sum() >= 3  # 1.14 m of arc at 0.25 m spacing: about 4 points
    steps = np.hypot(*np.diff(xy, axis=0).T)
    assert steps.max() < 2.0 * config.point_spacing_m
    assert _distances(xy, cones).min() > config.offset_m - 0.05


@pytest.mark.parametrize(
    "cones",
    [
        # Zig-zag the other way: cone 2 (side +1) on the outside of a right turn.
        np.array([[10.0, 0.0], [20.0, 4.0], [30.0, 0.0], [40.0, 4.0]]),
        # A sharp right turn of about 66 deg at cone 2 (side +1, outside of the turn).
        np.array([[10.0, 0.0], [20.0, 0.0], [24.0, -9.0], [28.0, -18.0]]),
    ],
)
def test_overlap_is_removed(cones: np.ndarray) -> None:
    config = CosineSlalomConfig(offset_m=1.5)
    path = plan_cosine_slalom(START, cones, config)
    xy = path.xy_map_m
    steps = np.diff(xy, axis=0)
    # Progress never goes backwards: consecutive steps turn by well under 90 deg.
    cos_turn = np.einsum("ij,ij->i", steps[:-1], steps[1:]) / (
        np.hypot(*steps[:-1].T) * np.hypot(*steps[1:].T)
    )
    assert cos_turn.min() > np.cos(np.deg2rad(30.0))
    assert not _segments_intersect(xy)
    # Around the shared cone (side +1: counter-clockwise) the polar angle only grows.
    cone = cones[1]
    near = np.hypot(*(xy - cone).T) < 3.0
    phi = np.unwrap(np.arctan2(xy[near, 1] - cone[1], xy[near, 0] - cone[0]))
    assert np.all(np.diff(phi) > 0.0)
    assert _distances(xy, cones).min() > config.offset_m - 0.05


@settings(max_examples=40, deadline=None)
@given(
    n_cones=st.integers(1, 6),
    spacing_m=st.floats(8.0, 16.0),
    offset_m=st.floats(1.0, 2.0),
    seed=st.integers(0, 2**31 - 1),
    first=st.sampled_from(["left", "right"]),
)
def test_clearance_on_jittered_slaloms(
    n_cones: int, spacing_m: float, offset_m: float, seed: int, first: str
) -> None:
    rng = np.random.default_rng(seed)
    x_m = spacing_m * np.arange(1, n_cones + 1) + rng.uniform(-1.0, 1.0, n_cones)
    y_m = rng.uniform(-1.0, 1.0, n_cones)
    cones = np.column_stack([x_m, y_m])
    config = CosineSlalomConfig(offset_m=offset_m, first_cone_side=first)
    path = plan_cosine_slalom(START, cones, config)
    xy = path.xy_map_m
    assert _distances(xy, cones).min() >= offset_m - 0.05
    np.testing.assert_array_equal(_geometric_sides(xy, cones), path.cone_sides)
    steps = np.hypot(*np.diff(xy, axis=0).T)
    assert steps.max() < 2.0 * config.point_spacing_m


def test_planner_extends_and_keeps_sides() -> None:
    planner = CosineSlalomPlanner(CosineSlalomConfig(offset_m=1.5))
    straight = planner.update(np.zeros((0, 2)), START)
    assert planner.last_replan_reason == "straight"
    first = planner.update(LINE[:2], Pose2D(3.0, 0.0, 0.0))
    assert planner.last_replan_reason == "initial"
    assert first is not straight
    np.testing.assert_array_equal(first.cone_sides, [-1, 1])
    # Same map again: no re-plan, the same object.
    assert planner.update(LINE[:2], Pose2D(4.0, 0.0, 0.0)) is first
    assert planner.replan_count == 2
    extended = planner.update(LINE[:3], Pose2D(5.0, 0.0, 0.0))
    assert planner.last_replan_reason == "extend"
    assert planner.replan_count == 3
    np.testing.assert_array_equal(extended.cone_sides, [-1, 1, -1])
    # Planned from the original start pose, not the current one.
    np.testing.assert_allclose(extended.xy_map_m[0], [0.0, 0.0])


def test_planner_replans_on_insertion() -> None:
    planner = CosineSlalomPlanner(CosineSlalomConfig(offset_m=1.5), start_pose=START)
    far_apart = np.array([[10.0, 0.0], [40.0, 0.0]])
    before = planner.update(far_apart, START)
    np.testing.assert_array_equal(before.cone_sides, [-1, 1])
    # A cone at x = 25 is mapped later: it lies between the two, course order becomes
    # (10, 25, 40) -> sides re-assigned in order: -1, +1, -1 for map rows 0, 2, 1.
    with_middle = np.vstack([far_apart, [[25.0, 0.3]]])
    after = planner.update(with_middle, Pose2D(6.0, 0.0, 0.0))
    assert planner.last_replan_reason == "insert"
    np.testing.assert_array_equal(after.cone_sides, [-1, -1, 1])
    np.testing.assert_array_equal(_geometric_sides(after.xy_map_m, with_middle), [-1, -1, 1])


def test_config_validation() -> None:
    with pytest.raises(ValidationError):
        CosineSlalomConfig(first_cone_side="up")
    with pytest.raises(ValidationError):
        CosineSlalomConfig(offset=1.0)
    with pytest.raises(ValidationError):
        CosineSlalomConfig(offset_m=-1.0)
