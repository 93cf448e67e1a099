"""Tests of the global cone map."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from conesim.msgs import ConeDetection, Pose2D
from conesim.stack.mapping.cone_map import (
    ConeMap,
    ConeMapConfig,
    _detections_to_map,
    associate_new,
    transform_detections,
)


def _detection(x_m: float, y_m: float, t_s: float = 0.0, range_m: float = 0.0) -> ConeDetection:
    return ConeDetection(xy_base_m=np.array([x_m, y_m]), score=0.9, t_s=t_s, range_m=range_m)


def test_transform_with_rotated_pose() -> None:
    # Pose at (2, 1) facing +y (yaw = 90 deg): base x -> map +y, base y -> map -x.
    # (3, 0.5) -> (2 - 0.5, 1 + 3) = (1.5, 4.0); (0, 0) -> the pose position (2, 1).
    pose = Pose2D(2.0, 1.0, np.pi / 2)
    xy = transform_detections(pose, np.array([[3.0, 0.5], [0.0, 0.0]]))
    np.testing.assert_allclose(xy, [[1.5, 4.0], [2.0, 1.0]], atol=1e-12)


def test_transform_with_30_degree_pose() -> None:
    # yaw = 30 deg, c = 0.8660, s = 0.5: (10, 0) -> (8.660, 5.0); (0, 2) -> (-1.0, 1.732).
    pose = Pose2D(0.0, 0.0, np.deg2rad(30.0))
    xy = transform_detections(pose, np.array([[10.0, 0.0], [0.0, 2.0]]))
    np.testing.assert_allclose(xy, [[8.660254, 5.0], [-1.0, 1.732051]], atol=1e-6)


def test_associate_first_wins_and_batch_duplicates_dropped() -> None:
    mapped = np.array([[0.0, 0.0]])
    candidates = np.array(
        [
            [0.5, 0.0],  # 0.5 m from a mapped cone: same cone, dropped
            [3.0, 0.0],  # new
            [3.4, 0.0],  # 0.4 m from the new candidate above: dropped
            [5.0, 0.0],  # new
            [1.0, 0.0],  # exactly the radius: not farther than it, dropped
        ]
    )
    mask = associate_new(mapped, candidates, radius_m=1.0)
    np.testing.assert_array_equal(mask, [False, True, False, True, False])


def test_associate_with_empty_map() -> None:
    mask = associate_new(np.zeros((0, 2)), np.array([[0.0, 0.0], [0.2, 0.0], [2.0, 0.0]]), 1.0)
    np.testing.assert_array_equal(mask, [True, False, True])
    assert associate_new(np.zeros((0, 2)), np.zeros((0, 2)), 1.0).shape == (0,)


def test_cone_map_keeps_first_detection() -> None:
    cone_map = ConeMap()
    added = cone_map.add(Pose2D(0.0, 0.0, 0.0), [_detection(10.0, 0.0, t_s=1.0, range_m=10.0)])
    np.testing.assert_array_equal(added, [0])
    # Seen again from x = 5 m, 0.3 m off its first position: dropped, the first position
    # (10, 0), time 1 s and range 10 m stay. A second cone in the same batch is new.
    added = cone_map.add(
        Pose2D(5.0, 0.0, 0.0, t_s=2.0),
        [_detection(5.3, 0.0, t_s=2.0, range_m=5.3), _detection(15.0, 2.0, t_s=2.0, range_m=15.1)],
    )
    np.testing.assert_array_equal(added, [1])
    np.testing.assert_allclose(cone_map.cones_xy_map_m, [[10.0, 0.0], [20.0, 2.0]])
    np.testing.assert_allclose(cone_map.first_seen_t_s, [1.0, 2.0])
    np.testing.assert_allclose(cone_map.first_range_m, [10.0, 15.1])
    assert len(cone_map) == 2
    assert cone_map.add(Pose2D(0.0, 0.0, 0.0), []).shape == (0,)


def test_cones_property_is_a_copy() -> None:
    cone_map = ConeMap()
    cone_map.add(Pose2D(0.0, 0.0, 0.0), [_detection(1.0, 1.0)])
    cone_map.cones_xy_map_m[0, 0] = 99.0
    assert cone_map.cones_xy_map_m[0, 0] == 1.0


def test_grid_raster_row_is_y_col_is_x() -> None:
    cone_map = ConeMap(ConeMapConfig(grid_resolution_m=0.1))
    # From (0, 0) facing +x: cones land at map (0.05, 0.05), (1.5, 0.25), (5, 5).
    cone_map.add(
        Pose2D(0.0, 0.0, 0.0), [_detection(0.05, 0.05), _detection(1.5, 0.25), _detection(5, 5)]
    )
    raster, origin = cone_map.grid((0.0, 0.0), (2.0, 0.5))
    # 2.0 / 0.1 = 20 columns (x), 0.5 / 0.1 = 5 rows (y); (5, 5) is outside.
    assert raster.shape == (5, 20)
    assert raster.dtype == np.uint8
    # (1.5, 0.25): col floor(1.5 / 0.1) = 15, row floor(0.25 / 0.1) = 2.
    assert raster[0, 0] == 1 and raster[2, 15] == 1
    assert raster.sum() == 2
    np.testing.assert_allclose(origin, [0.0, 0.0])


def test_config_rejects_unknown_and_out_of_range() -> None:
    with pytest.raises(ValidationError):
        ConeMapConfig(association_radius=1.0)
    with pytest.raises(ValidationError):
        ConeMapConfig(grid_resolution_m=0.0)
    assert ConeMapConfig().model_dump() == {
        "association_radius_m": 1.0,
        "grid_resolution_m": 0.1,
        "follow_moved_cones": False,
    }


def test_last_added_from_names_the_detections_that_made_new_cones() -> None:
    cone_map = ConeMap(ConeMapConfig(association_radius_m=1.0))
    pose = Pose2D(0.0, 0.0, 0.0)
    cone_map.add(pose, [ConeDetection(np.array([10.0, 0.0]), 1.0, 0.0)])
    # detection 0 re-observes the mapped cone (0.3 m away), 1 and 2 are new
    batch = [
        ConeDetection(np.array([10.3, 0.0]), 1.0, 0.1),
        ConeDetection(np.array([20.0, 1.0]), 1.0, 0.1),
        ConeDetection(np.array([30.0, -1.0]), 1.0, 0.1),
    ]
    np.testing.assert_array_equal(cone_map.add(pose, batch), [1, 2])
    np.testing.assert_array_equal(cone_map.last_added_from, [1, 2])
    cone_map.add(pose, [])
    assert cone_map.last_added_from.size == 0


@pytest.mark.parametrize(("follow", "expected"), [(False, 2), (True, 1)])
def test_a_dragged_cone_is_mapped_again_unless_followed(follow: bool, expected: int) -> None:
    # A cone first seen at (10, 0), then pushed 0.8 m per detection: 10.8 (0.8 m from the
    # first position: the same cone), 11.6 (1.6 m > 1 m: a new cone unless the last seen
    # position 10.8 is followed, 0.8 m away), 12.4 (0.8 m from 11.6 either way).
    cmap = ConeMap(ConeMapConfig(follow_moved_cones=follow))
    pose = Pose2D(0.0, 0.0, 0.0)
    for x in (10.0, 10.8, 11.6, 12.4):
        cmap.add(pose, [_detection(x, 0.0)])
    assert len(cmap) == expected
    np.testing.assert_allclose(cmap.cones_xy_map_m[0], [10.0, 0.0])  # first detection kept
    if follow:
        np.testing.assert_allclose(cmap.last_seen_xy_map_m[0], [12.4, 0.0])


def test_following_leaves_a_still_cone_map_unchanged() -> None:
    # Two still cones seen three times with 5 cm noise: the same map with and without.
    rng = np.random.default_rng(0)
    maps = [ConeMap(ConeMapConfig(follow_moved_cones=f)) for f in (False, True)]
    pose = Pose2D(0.0, 0.0, 0.0)
    for _ in range(3):
        dets = [_detection(x + rng.normal(0, 0.05), rng.normal(0, 0.05)) for x in (10.0, 19.0)]
        for m in maps:
            m.add(pose, dets)
    np.testing.assert_array_equal(maps[0].cones_xy_map_m, maps[1].cones_xy_map_m)


def test_batch_to_map_on_floats_is_the_array_transform() -> None:
    rng = np.random.default_rng(1)
    for _ in range(300):
        pose = Pose2D(*rng.normal(0.0, 50.0, 2).tolist(), float(rng.uniform(-4.0, 4.0)))
        xy = rng.normal(0.0, 20.0, (int(rng.integers(1, 12)), 2))
        dets = [ConeDetection(xy_base_m=row, score=1.0, t_s=0.0) for row in xy]
        np.testing.assert_array_equal(
            _detections_to_map(pose, dets), transform_detections(pose, xy)
        )
